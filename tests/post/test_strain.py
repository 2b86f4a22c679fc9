"""Strain: analytic homogeneous deformations, the kernel against a naive reference, edge cases."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from scipy.linalg import polar

import cdem_post
from cdem_post.analysis import strain
from cdem_post.analysis.strain import _GATHER_MAX, fit_strain
from cdem_post.shared import runfolder
from tests.conftest import REPO, write_run
from tests.naive import naive_gradients, naive_strain


def assembly(n_side=14, spacing=200.0, seed=0, jitter=0.3):
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(np.arange(n_side) * spacing, np.arange(n_side) * spacing)
    x = gx.ravel() + rng.uniform(-jitter, jitter, gx.size) * spacing + 5_000.0
    y = gy.ravel() + rng.uniform(-jitter, jitter, gx.size) * spacing + 1_000.0
    radius = np.full(x.size, spacing * 1.0)  # cutoff 2 spacings: about 12 neighbours
    return x, y, radius


def deformed_run(F, t=(123.0, -45.0)):
    X, Y, r = assembly()
    F = np.asarray(F, float)
    x = F[0, 0] * X + F[0, 1] * Y + t[0]
    y = F[1, 0] * X + F[1, 1] * Y + t[1]
    layer = np.ones(X.size, int)
    return cdem_post.from_arrays([dict(x=X, y=Y, radius=r, layer=layer), dict(x=x, y=y, radius=r, layer=layer)],
                                 {"equilibration_increment": 0})


def analytic(F, frame):
    F = np.asarray(F, float)
    C = F.T @ F
    if frame == "lagrangian":
        E = 0.5 * (C - np.eye(2))
    else:
        Finv = np.linalg.inv(F)
        E = 0.5 * (np.eye(2) - Finv.T @ Finv)
    stretches = np.sqrt(np.linalg.eigvalsh(C))[::-1]  # s1 >= s2
    lam = np.array([*stretches ** 2, 1.0])
    gamma = (lam.max() - lam.min()) / (2 * np.sqrt(lam.max() * lam.min()))
    gamma_in = (lam[0] - lam[1]) / (2 * np.sqrt(lam[0] * lam[1]))
    R, _ = polar(F)
    return {"exx": E[0, 0], "eyy": E[1, 1], "exy": E[0, 1], "s1": stretches[0] - 1, "s2": stretches[1] - 1,
            "dilatation": np.linalg.det(F) - 1, "gamma_max": gamma, "gamma_max_inplane": gamma_in,
            "rotation_deg": np.degrees(np.arctan2(R[1, 0], R[0, 0])), "jacobian": np.linalg.det(F)}


c, s = np.cos(np.radians(25)), np.sin(np.radians(25))
DEFORMATIONS = {
    "pure_shear": [[1.25, 0.0], [0.0, 0.8]],
    "simple_shear": [[1.0, 0.6], [0.0, 1.0]],
    "rotation": [[c, -s], [s, c]],
    "dilation": [[1.1, 0.0], [0.0, 1.1]],
    "general": [[1.1, 0.3], [-0.2, 0.9]],
}


@pytest.mark.parametrize("frame", ["eulerian", "lagrangian"])
@pytest.mark.parametrize("name", list(DEFORMATIONS))
def test_homogeneous_deformations(name, frame):
    F = DEFORMATIONS[name]
    df = strain(deformed_run(F), 1, 0, frame=frame)
    assert df["valid"].all() and df["well_conditioned"].all()
    assert (df["neighbours"] >= 3).all()
    exp = analytic(F, frame)
    for key, value in exp.items():
        np.testing.assert_allclose(df[key].to_numpy(), value, rtol=0, atol=1e-10, err_msg=key)


def test_principal_axes_of_pure_shear():
    # shortening along y, extension along x: the s1 (extension) axis is horizontal
    df = strain(deformed_run([[1.25, 0.0], [0.0, 0.8]]), 1, 0)
    np.testing.assert_allclose(df["s1_angle_deg"], 0.0, atol=1e-8)
    np.testing.assert_allclose(np.abs(df["s2_angle_deg"]), 90.0, atol=1e-8)
    # rotate the whole deformation by 30 degrees: the axis turns with it
    a = np.radians(30)
    Q = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    F = Q @ np.diag([1.25, 0.8]) @ Q.T
    df = strain(deformed_run(F), 1, 0)
    np.testing.assert_allclose(df["s1_angle_deg"], 30.0, atol=1e-8)


def test_rigid_translation_is_zero_strain():
    df = strain(deformed_run(np.eye(2), t=(5000.0, 3000.0)), 1, 0)
    for key in ("exx", "eyy", "exy", "gamma_max", "dilatation", "rotation_deg"):
        np.testing.assert_allclose(df[key], 0.0, atol=1e-12)


def random_field(n=400, seed=1):
    rng = np.random.default_rng(seed)
    px = rng.uniform(0, 3000, n)
    py = rng.uniform(0, 2000, n)
    ux = 50 * np.sin(px / 500) + rng.normal(0, 5, n)
    uy = 30 * np.cos(py / 300) + rng.normal(0, 5, n)
    use = rng.random(n) > 0.1
    return px, py, ux, uy, use


def _grad(res):
    return np.column_stack([res["dudx"], res["dudy"], res["dvdx"], res["dvdy"]])


@pytest.mark.parametrize("frame", ["eulerian", "lagrangian"])
def test_kernel_equals_naive_lstsq(frame):
    px, py, ux, uy, use = random_field()
    res = fit_strain(px, py, ux, uy, use, 250.0, frame)
    ref, ref_count = naive_gradients(px, py, ux, uy, use, 250.0)
    np.testing.assert_array_equal(res["neighbours"][use], ref_count[use])
    both = np.isfinite(ref[:, 0])
    assert both.sum() > 200
    grad = _grad(res)
    np.testing.assert_array_equal(np.isfinite(grad[:, 0]), both)
    np.testing.assert_allclose(grad[both], ref[both], rtol=1e-9, atol=1e-12)
    expect = naive_strain(ref, frame)
    for key, value in expect.items():
        if key == "s1_angle_deg":  # an axis: compare modulo 180 degrees
            d = (res[key][both] - value[both] + 90) % 180 - 90
            np.testing.assert_allclose(d, 0.0, atol=1e-6, err_msg=key)
        else:
            np.testing.assert_allclose(res[key][both], value[both], rtol=1e-7, atol=1e-9, err_msg=key)


def test_crowded_blocks_equal_naive_lstsq():
    # a dense cluster in a sparse field: some cells' 3 x 3 blocks hold more candidates than the
    # kernel's local buffer (scanned in place), the others are gathered into it; both must agree
    rng = np.random.default_rng(7)
    px, py, ux, uy, use = random_field(300, seed=7)
    cx = rng.uniform(1000, 1400, 1500)
    cy = rng.uniform(800, 1200, 1500)
    px, py = np.concatenate([px, cx]), np.concatenate([py, cy])
    ux = np.concatenate([ux, 0.02 * cx - 0.01 * cy + rng.normal(0, 0.5, cx.size)])
    uy = np.concatenate([uy, 0.03 * cy + rng.normal(0, 0.5, cx.size)])
    use = np.concatenate([use, np.ones(cx.size, bool)])
    cutoff = 250.0
    cells, _, _ = np.histogram2d(px[use], py[use], bins=[np.arange(px[use].min(), px.max() + cutoff, cutoff),
                                                         np.arange(py[use].min(), py.max() + cutoff, cutoff)])
    padded = np.pad(cells, 1)
    blocks = sum(padded[1 + i:padded.shape[0] - 1 + i, 1 + j:padded.shape[1] - 1 + j]
                 for i in (-1, 0, 1) for j in (-1, 0, 1))
    occupied = blocks[cells > 0]
    assert occupied.max() > _GATHER_MAX and occupied.min() <= _GATHER_MAX
    res = fit_strain(px, py, ux, uy, use, cutoff, "lagrangian")
    ref, ref_count = naive_gradients(px, py, ux, uy, use, cutoff)
    np.testing.assert_array_equal(res["neighbours"][use], ref_count[use])
    both = np.isfinite(ref[:, 0])
    np.testing.assert_array_equal(np.isfinite(res["dudx"]), both)
    np.testing.assert_allclose(_grad(res)[both], ref[both], rtol=1e-9, atol=1e-12)


def test_result_is_independent_of_thread_count():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("this machine has one core: one and two threads cannot be compared")
    px, py, ux, uy, use = random_field(2000, seed=3)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = fit_strain(px, py, ux, uy, use, 250.0)
        numba.set_num_threads(2)
        many = fit_strain(px, py, ux, uy, use, 250.0)
    finally:
        numba.set_num_threads(before)
    for key in one:
        np.testing.assert_array_equal(one[key], many[key], err_msg=key)


def test_cutoff_is_strict():
    # neighbours at exactly the cutoff do not count
    px = np.array([0.0, 100.0, 0.0, -100.0, 0.0])
    py = np.array([0.0, 0.0, 100.0, 0.0, -100.0])
    u = np.zeros(5)
    use = np.ones(5, bool)
    assert fit_strain(px, py, u, u, use, 100.0)["neighbours"][0] == 1
    assert fit_strain(px, py, u, u, use, 100.0 + 1e-9)["neighbours"][0] == 5


def test_too_few_and_collinear_neighbours_are_nan_and_flagged():
    # three isolated pairs (2 neighbours each), and a collinear row of five
    x = np.array([0, 50, 1000, 1050, 2000, 2050, 5000, 5050, 5100, 5150, 5200], float)
    y = np.array([0, 0, 0, 0, 0, 0, 500, 500, 500, 500, 500], float)
    r = np.full(x.size, 40.0)
    lay = np.ones(x.size, int)
    run = cdem_post.from_arrays([dict(x=x, y=y, radius=r, layer=lay), dict(x=x * 1.01, y=y, radius=r, layer=lay)])
    df = strain(run, 1, 0)
    assert not df["valid"].any()
    assert not df["well_conditioned"].any()
    assert df["gamma_max"].isna().all() and df["exx"].isna().all()
    assert (df["neighbours"].iloc[:6] == 2).all()
    assert (df["neighbours"].iloc[7:10] == 3).all()  # three in a line: collinear, not too few
    assert np.isinf(df["condition_number"].iloc[7:10]).all()


def test_element_absent_at_reference_is_nan():
    X, Y, r = assembly()
    lay = np.ones(X.size, int)
    # growth: 5 elements appended in the current increment; one element eroded (radius 0)
    x2 = np.concatenate([X * 1.05, [6000, 6100, 6200, 6300, 6400]])
    y2 = np.concatenate([Y, [4000.0] * 5])
    r2 = np.concatenate([r, [150.0] * 5])
    r2[10] = 0.0
    lay2 = np.concatenate([lay, [25] * 5])
    run = cdem_post.from_arrays([dict(x=X, y=Y, radius=r, layer=lay), dict(x=x2, y=y2, radius=r2, layer=lay2)])
    df = strain(run, 1, 0)
    assert len(df) == X.size + 5
    assert df["exx"].iloc[-5:].isna().all() and not df["valid"].iloc[-5:].any()
    assert np.isnan(df["exx"].iloc[10])
    np.testing.assert_allclose(df["exx"][df["valid"]], 0.5 * (1 - 1 / 1.05 ** 2), atol=1e-10)


def test_walls_are_excluded_by_default():
    X, Y, r = assembly()
    lay = np.ones(X.size, int)
    lay[:14] = 0  # bottom row is wall
    run = cdem_post.from_arrays([dict(x=X, y=Y, radius=r, layer=lay), dict(x=X, y=Y * 0.9, radius=r, layer=lay)])
    df = strain(run, 1, 0)
    assert df["exx"].iloc[:14].isna().all()
    assert strain(run, 1, 0, include_walls=True)["valid"].iloc[:14].all()


def test_points_table_needs_a_cutoff(tmp_path):
    p = tmp_path / "t.txt"
    X, Y, _ = assembly()
    p.write_text("".join(f"{a} {b} {0.01 * a} 0\n" for a, b in zip(X, Y)))
    run = cdem_post.open(p, use_store=False, frame="lagrangian")  # the table's x y are reference positions
    with pytest.raises(cdem_post.CdemInputError, match="cutoff"):
        strain(run, 1, 0)
    df = strain(run, 1, 0, cutoff_m=300.0, frame="lagrangian")
    np.testing.assert_allclose(df["dudx"], 0.01, atol=1e-8)


def test_the_light_kernel_gives_the_full_tables_numbers(tmp_path):
    """Asked for gamma_max (a picture's quantity) the fit computes only what LIGHT lists; γmax and the fit's
    figures are bit for bit those of the full table, the dilatation to rounding."""
    from cdem_post.analysis.strain import LIGHT, strain_arrays

    run = cdem_post.open(REPO / "sample_runs" / "normal-fault", use_store=False)
    for frame in ("eulerian", "lagrangian"):
        _, _, full = strain_arrays(run, -1, "total", frame=frame)
        _, _, light = strain_arrays(run, -1, "total", frame=frame, fields=("gamma_max",))
        assert set(light) == set(LIGHT) | {"valid", "well_conditioned"}
        for c in ("gamma_max", "jacobian", "condition_number", "neighbours", "valid", "well_conditioned"):
            np.testing.assert_array_equal(light[c], full[c])
        np.testing.assert_allclose(light["dilatation"], full["dilatation"], rtol=0, atol=1e-13)


def test_a_run_remembers_its_strain_and_forgets_it_when_a_file_changes(tmp_path, monkeypatch):
    import sys

    strain_mod = sys.modules["cdem_post.analysis.strain"]  # (the package's `strain` is the function)

    cols = write_run(tmp_path / "run", counts=(60, 60, 60))
    run = cdem_post.open(tmp_path / "run", use_store=False)
    calls = []
    real = strain_mod.fit_strain
    monkeypatch.setattr(strain_mod, "fit_strain", lambda *a, **k: calls.append(1) or real(*a, **k))
    a = strain_mod.strain_arrays(run, 2, 0)[2]
    b = strain_mod.strain_arrays(run, 2, 0)[2]
    assert len(calls) == 1 and a is b and not a["gamma_max"].flags.writeable
    strain_mod.strain_arrays(run, 2, 1)  # another reference: computed
    assert len(calls) == 2
    cols[2]["x"] = cols[2]["x"] + 1.0
    runfolder.write_increment(tmp_path / "run", 2, 200, 5.0, 20.0, cols[2])
    run.refresh()
    strain_mod.strain_arrays(run, 2, 0)
    assert len(calls) == 3  # the file changed: computed again
