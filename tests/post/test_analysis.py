"""Displacement, stress, uplift, SSPX export, calibration: facts from known inputs."""

from __future__ import annotations

import numpy as np
import pytest

import cdem_post
from cdem_post.analysis import displacement, principal_stress, region_average_stress, stress, symmetric_limits, uplift
from cdem_post.analysis.calibration import (biaxial_calibration, fit_mohr_coulomb, mohr_coulomb_peak,
                                            repose_angle)
from cdem_post.analysis.displacement import resolve_reference
from cdem_post.errors import CdemInputError
from cdem_post.export import export_sspx
from cdem_post.shared import runfolder


def translating_run(n_inc=8, n=20, eq=2, growth_at=5):
    rng = np.random.default_rng(0)
    x0 = rng.uniform(0, 1000, n)
    y0 = rng.uniform(0, 500, n)
    incs = []
    for k in range(n_inc):
        m = n + (3 if k >= growth_at else 0)
        x = np.concatenate([x0, [100.0, 200.0, 300.0]])[:m] + 10.0 * k
        y = np.concatenate([y0, [600.0] * 3])[:m] - 2.0 * k
        incs.append(dict(x=x, y=y, radius=np.full(m, 10.0), layer=np.ones(m, int), displacement=10.0 * k))
    return cdem_post.from_arrays(incs, {"equilibration_increment": eq})


def test_total_displacement_is_against_equilibration():
    run = translating_run()
    d = displacement(run, 7, "total")
    np.testing.assert_allclose(d["ux_m"].iloc[:20], 50.0)
    np.testing.assert_allclose(d["uy_m"].iloc[:20], -10.0)
    np.testing.assert_allclose(d["u_m"].iloc[:20], np.hypot(50, 10))
    assert d["ux_m"].iloc[20:].isna().all()  # appended after the reference


def test_incremental_and_chosen_references():
    run = translating_run()
    assert resolve_reference(run, 7, "incremental") == 2
    assert resolve_reference(run, 3, "incremental") == 0
    assert resolve_reference(run, 7, "incremental", lag=1) == 6
    assert resolve_reference(run, 7, "4") == 4
    assert resolve_reference(run, "last", "total") == 2
    d = displacement(run, "last", "incremental", lag=1)
    np.testing.assert_allclose(d["ux_m"], 10.0)  # growth elements existed at 6
    with pytest.raises(CdemInputError, match="reference 9"):
        displacement(run, 7, 9)
    with pytest.raises(CdemInputError, match="expected a 0-based index"):
        displacement(run, "first")


def test_total_without_equilibration_uses_first_increment():
    run = cdem_post.from_arrays([dict(x=[0.0], y=[0.0], radius=[1.0], layer=[1]),
                                 dict(x=[3.0], y=[4.0], radius=[1.0], layer=[1])])
    assert displacement(run, 1)["u_m"].iloc[0] == 5.0


def test_absent_elements_have_no_displacement():
    run = cdem_post.from_arrays([dict(x=[0.0, 1.0], y=[0.0, 0.0], radius=[1.0, 1.0], layer=[1, 1]),
                                 dict(x=[3.0, 1.0], y=[0.0, 0.0], radius=[1.0, 0.0], layer=[1, 1])])
    d = displacement(run, 1, 0)
    assert d["ux_m"].iloc[0] == 3.0 and np.isnan(d["ux_m"].iloc[1])


def test_uplift_sign_and_limits():
    run = cdem_post.from_arrays([dict(x=[0.0, 1.0, 2.0], y=[0.0, 0.0, 0.0], radius=[1.0] * 3, layer=[1] * 3),
                                 dict(x=[0.0, 1.0, 2.0], y=[5.0, -3.0, 0.0], radius=[1.0] * 3, layer=[1] * 3)])
    u = uplift(run, 1, 0)["uplift_m"].to_numpy()
    assert u.tolist() == [5.0, -3.0, 0.0]
    assert symmetric_limits(u) == (-5.0, 5.0)
    assert symmetric_limits([np.nan, 0.0]) == (-1.0, 1.0)


@pytest.mark.parametrize("sxx, syy, sxy, s1, s3, angle", [
    (10.0, 2.0, 0.0, 10.0, 2.0, 0.0),
    (2.0, 10.0, 0.0, 10.0, 2.0, 90.0),
    (0.0, 0.0, 5.0, 5.0, -5.0, 45.0),
    (0.0, 0.0, -5.0, 5.0, -5.0, -45.0),
])
def test_principal_stress_of_known_tensors(sxx, syy, sxy, s1, s3, angle):
    p = principal_stress(sxx, syy, sxy)
    assert p["sigma_1_pa"] == pytest.approx(s1) and p["sigma_3_pa"] == pytest.approx(s3)
    assert p["sigma_1_angle_deg"] == pytest.approx(angle)
    assert p["mean_stress_pa"] == pytest.approx((s1 + s3) / 2)
    assert p["differential_stress_pa"] == pytest.approx(s1 - s3)


def test_principal_stress_of_a_rotated_tensor():
    a = np.radians(30)
    Q = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    S = Q @ np.diag([20e6, 5e6]) @ Q.T
    p = principal_stress(S[0, 0], S[1, 1], S[0, 1])
    assert p["sigma_1_pa"] == pytest.approx(20e6) and p["sigma_3_pa"] == pytest.approx(5e6)
    assert p["sigma_1_angle_deg"] == pytest.approx(30.0)
    # invariants: trace and determinant
    assert p["sigma_1_pa"] + p["sigma_3_pa"] == pytest.approx(np.trace(S))
    assert p["sigma_1_pa"] * p["sigma_3_pa"] == pytest.approx(np.linalg.det(S))


def stress_run(sxx, syy, sxy, radius, layer=None):
    n = len(sxx)
    layer = np.ones(n, int) if layer is None else layer
    return cdem_post.from_arrays([dict(x=np.arange(n, dtype=float), y=np.zeros(n), radius=radius, layer=layer,
                                       sxx=sxx, syy=syy, sxy=sxy)])


def test_stress_table_and_region_average():
    run = stress_run([1e6, 3e6, 9e9], [2e6, 2e6, 9e9], [0.0, 0.0, 9e9], [1.0, 2.0, 1.0], layer=[1, 1, 0])
    df = stress(run, 0)
    assert df["sigma_1_pa"].iloc[1] == 3e6
    avg = region_average_stress(run[0], area="solid")  # the wall element is not part of the sample
    assert avg["elements"] == 2
    assert avg["sxx_pa"] == pytest.approx((1e6 * 1 + 3e6 * 4) / 5)
    assert avg["syy_pa"] == pytest.approx(2e6)


def test_bulk_average_stress_is_the_force_moment_over_the_sample_area():
    # a 10 x 20 block of touching disks, every element at the same stress: the sample's stress is that
    # stress times the solid fraction of the block (its total force moment over its bulk area)
    from cdem_post.shared.geometry import bulk_area

    gx, gy = np.meshgrid(np.arange(10) * 10.0 + 5, np.arange(20) * 10.0 + 5)
    n = gx.size
    run = cdem_post.from_arrays([dict(x=gx.ravel(), y=gy.ravel(), radius=np.full(n, 5.0), layer=np.ones(n, int),
                                      sxx=np.full(n, 4e6), syy=np.full(n, 1e6), sxy=np.zeros(n))])
    area, length = bulk_area(gx.ravel(), gy.ravel(), np.full(n, 5.0))
    avg = region_average_stress(run[0])
    assert avg["area_m2"] == pytest.approx(area) and avg["length_m"] == pytest.approx(100.0)
    assert avg["sxx_pa"] == pytest.approx(4e6 * n * np.pi * 25 / area)
    assert avg["syy_pa"] == pytest.approx(1e6 * n * np.pi * 25 / area)
    assert 0.78 < n * np.pi * 25 / area < 0.83  # touching disks fill pi/4 of a square lattice (plus the edges)


def test_stress_needs_stress_columns():
    run = cdem_post.from_arrays([dict(x=[0.0], y=[0.0], radius=[1.0], layer=[1])])
    with pytest.raises(CdemInputError, match="no stress columns"):
        stress(run, 0)


@pytest.mark.parametrize("layout, frame", [("points", "eulerian"), ("points", "lagrangian"), ("cdem", "eulerian")])
def test_sspx_export_import_round_trip(tmp_path, layout, frame):
    rng = np.random.default_rng(2)
    n = 50
    x0, y0 = rng.uniform(0, 5000, n), rng.uniform(0, 2000, n)
    ux, uy = rng.normal(0, 100, n), rng.normal(0, 50, n)
    lay = rng.integers(0, 5, n)
    r = rng.choice([50.0, 75.0], n)
    run = cdem_post.from_arrays([dict(x=x0, y=y0, radius=r, layer=lay), dict(x=x0 + ux, y=y0 + uy, radius=r, layer=lay)])
    out = tmp_path / "sspx.txt"
    res = export_sspx(run, out, 1, 0, layout=layout, frame=frame)
    walls = lay <= 0
    assert res.rows == (~walls).sum() and res.skipped_walls == walls.sum()
    back = cdem_post.open(out, use_store=False, frame=frame)
    ref, cur = back[0], back[1]
    tol = 1e-6 if layout == "points" else 1e-4
    np.testing.assert_allclose(ref.x, x0[~walls], atol=tol)
    np.testing.assert_allclose(ref.y, y0[~walls], atol=tol)
    np.testing.assert_allclose(cur.x - ref.x, ux[~walls], atol=2 * tol)
    np.testing.assert_allclose(cur.y - ref.y, uy[~walls], atol=2 * tol)
    if layout == "cdem":
        np.testing.assert_array_equal(ref.layer, lay[~walls])
        np.testing.assert_array_equal(ref.radius, r[~walls])
        assert "\t" in out.read_text().splitlines()[0]


def test_mohr_coulomb_fit_recovers_c_and_phi():
    s3 = np.array([0, 5, 10, 15, 20]) * 1e6
    s1 = mohr_coulomb_peak(s3, 12e6, 28.0)
    fit = fit_mohr_coulomb(s1, s3)
    assert fit.cohesion_pa == pytest.approx(12e6, rel=1e-9)
    assert fit.friction_angle_deg == pytest.approx(28.0, rel=1e-9)
    assert fit.cohesion_err_pa == pytest.approx(0.0, abs=1e-3) and fit.r_squared == pytest.approx(1.0)
    # the envelope touches each circle: distance from centre to the line equals the radius
    tn, tt = fit.tangent_points(s1, s3)
    np.testing.assert_allclose(tt, fit.cohesion_pa + tn * np.tan(np.radians(28.0)), rtol=1e-9)
    # noisy peaks: the estimate stays close and the uncertainty covers it
    rng = np.random.default_rng(0)
    noisy = s1 * (1 + rng.normal(0, 0.01, s1.size))
    fit = fit_mohr_coulomb(noisy, s3)
    assert abs(fit.friction_angle_deg - 28.0) < 4 * fit.friction_angle_err_deg + 1e-9
    assert abs(fit.cohesion_pa - 12e6) < 4 * fit.cohesion_err_pa + 1e-3


def test_mohr_coulomb_needs_two_distinct_tests():
    with pytest.raises(CdemInputError, match="at least 2"):
        fit_mohr_coulomb([10e6], [0.0])
    with pytest.raises(CdemInputError, match="same mean stress"):
        fit_mohr_coulomb([10e6, 10e6], [1e6, 1e6])


def synthetic_biaxial(folder, confining, peak, n_inc=12, eq=2):
    """Increments of a sample (a block of touching disks and three wall elements) whose bulk stress is
    uniform: lateral (x) = confining, axial (y) rising to a peak then softening."""
    from cdem_post.shared.geometry import bulk_area

    folder.mkdir(parents=True)
    gx, gy = np.meshgrid(np.arange(10) * 10.0 + 5, np.arange(20) * 10.0 + 5)
    x, y = np.r_[gx.ravel(), -5.0, -5.0, -5.0], np.r_[gy.ravel(), 50.0, 100.0, 150.0]
    n = x.size
    lay = np.ones(n, int)
    lay[-3:] = 0
    r = np.full(n, 5.0)
    area, _ = bulk_area(x[:-3], y[:-3], r[:-3])
    per_element = area / (np.pi * 25.0 * (n - 3))  # element stress that averages to the bulk stress
    for k in range(n_inc):
        strain = max(k - eq, 0) * 0.02
        frac = min(strain / 0.1, 1.0) - max(strain - 0.1, 0) * 2
        axial = confining + (peak - confining) * frac
        cols = {"x": x, "y": y, "radius": r, "layer": lay, "sxx": np.full(n, confining * per_element),
                "syy": np.full(n, axial * per_element), "sxy": np.zeros(n)}
        runfolder.write_increment(folder, k, k, float(k), strain, cols)
    runfolder.write_key_values(folder / "model_parameters.txt", {"equilibration_increment": eq, "boundary": "biaxial",
                                                               "confining_pressure": confining}, "biaxial")


def test_biaxial_calibration_from_runs(tmp_path):
    s3 = np.array([0.0, 5e6, 10e6, 15e6, 20e6])
    s1 = mohr_coulomb_peak(s3, 8e6, 30.0)
    runs = []
    for k, (a, b) in enumerate(zip(s3, s1)):
        synthetic_biaxial(tmp_path / f"b{k}", a, b)
        runs.append(cdem_post.open(tmp_path / f"b{k}"))
    curves, points, fit = biaxial_calibration(runs)
    assert len(points) == 5 and set(curves["run"]) == set(range(5))
    np.testing.assert_allclose(points["axial_strain"], 0.1)
    np.testing.assert_allclose(points["sigma_1_pa"], s1, rtol=1e-6)
    assert fit.cohesion_pa == pytest.approx(8e6, rel=1e-5)
    assert fit.friction_angle_deg == pytest.approx(30.0, rel=1e-5)


def test_repose_angle_of_a_synthetic_pile():
    # a pile: flat top against the left wall, a 30-degree slope, a flat toe
    rng = np.random.default_rng(0)
    xs, ys = [], []
    for x in np.arange(0, 8000, 40.0):
        top = 3000.0 if x < 2000 else max(3000.0 - (x - 2000) * np.tan(np.radians(30)), 200.0)
        col = np.arange(20.0, top - 20.0, 40.0)
        xs.append(np.full(col.size, x) + rng.uniform(-1, 1, col.size))
        ys.append(col)
    x, y = np.concatenate(xs), np.concatenate(ys)
    run = cdem_post.from_arrays([dict(x=x, y=y, radius=np.full(x.size, 20.0), layer=np.ones(x.size, int))])
    res = repose_angle(run)
    assert res.angle_deg == pytest.approx(30.0, abs=0.5)
    assert 0 < res.angle_err_deg < 0.5
    assert list(res.flanks["flank"]) == ["right"]


def test_biaxial_calibration_with_the_confining_pressure_as_sigma_3(tmp_path):
    s3 = np.array([0.0, 5e6, 10e6])
    s1 = mohr_coulomb_peak(s3, 8e6, 30.0)
    runs = []
    for k, (a, b) in enumerate(zip(s3, s1)):
        synthetic_biaxial(tmp_path / f"b{k}", a, b)
        runs.append(cdem_post.open(tmp_path / f"b{k}"))
    _, points, fit = biaxial_calibration(runs, sigma_3="confining")
    np.testing.assert_allclose(points["sigma_3_pa"], s3)
    assert fit.friction_angle_deg == pytest.approx(30.0, rel=1e-5)
    with pytest.raises(CdemInputError, match="measured"):
        biaxial_calibration(runs, sigma_3="guess")


def test_increment_selections_mix_slices_lists_and_ranges():
    from cdem_post.analysis.displacement import parse_increments

    assert parse_increments("2:10:2", 20) == [2, 4, 6, 8]
    assert parse_increments("20::30,last", 92) == [20, 50, 80, 91]
    assert parse_increments("1-3,last", 10) == [1, 2, 3, 9]
    for bad in ("20:last:10", "1:2:3:4", "two"):
        with pytest.raises(CdemInputError, match="--increments"):
            parse_increments(bad, 92)
