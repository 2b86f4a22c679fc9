"""Synthetic seismic: the analytic checks of docs/SEISMIC.md (a flat interface, a wedge's tuning, the
PSF's dip limit), the files (SEG-Y read back by segyio and obspy), the labels on the image, the CLI,
the training set and the seismic colouring."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from cdem_post.analysis.seismic import SeismicSettings, Wavelet, default_pixel, image, section, seismic
from cdem_post.analysis.seismic.properties import damaged, default_table, gardner_density, read_table
from cdem_post.cli import main
from cdem_post.errors import CdemInputError
from cdem_post.run import open_run
from tests.conftest import REPO

RICKER = Wavelet("ricker", 25.0)


def _numerical_spectrum(wavelet, f):
    t = np.linspace(-0.5, 0.5, 200001)
    return np.trapezoid(wavelet.time(t) * np.cos(2 * np.pi * f * t), t)


def test_wavelets_peak_at_one_and_their_spectra_are_their_fourier_transforms():
    ormsby = Wavelet("ormsby", corners_hz=(5.0, 10.0, 40.0, 60.0))
    for w in (RICKER, ormsby):
        assert w.time(0.0) == pytest.approx(1.0, abs=1e-3)
    for f in (10.0, 25.0, 50.0):
        assert _numerical_spectrum(RICKER, f) == pytest.approx(float(RICKER.spectrum(f)), rel=1e-4)
    # the Ormsby's time function is cut by a Hann taper: its spectrum is the trapezoid to a few per cent
    for f in (20.0, 30.0):
        assert _numerical_spectrum(ormsby, f) == pytest.approx(float(ormsby.spectrum(f)), rel=0.05)
    assert float(ormsby.spectrum(3.0)) == 0.0 and float(ormsby.spectrum(70.0)) == 0.0
    # the Ricker's troughs at ±√(3/2)/(π f): the tuning thickness is v √(3/2) / (2 π f)
    t = np.linspace(0, 0.05, 50001)
    trough = t[np.argmin(RICKER.time(t))]
    assert trough == pytest.approx(math.sqrt(1.5) / (math.pi * 25.0), rel=1e-4)
    assert RICKER.tuning_thickness_m(2400.0) == pytest.approx(2400.0 * trough / 2.0, rel=1e-4)
    with pytest.raises(CdemInputError, match="f1 < f2"):
        Wavelet("ormsby", corners_hz=(10.0, 5.0, 40.0, 60.0))
    with pytest.raises(CdemInputError, match="peak frequency"):
        Wavelet("ricker", 0.0)


def test_a_flat_interface_gives_the_wavelet_scaled_by_its_reflection_coefficient():
    dz, nz = 1.0, 600
    vp = np.full((nz, 4), 2500.0)
    rho = np.full((nz, 4), 2200.0)
    vp[300:], rho[300:] = 3000.0, 2300.0
    amp, refl = image(vp, rho, dz, SeismicSettings(RICKER), 2500.0)
    r = (3000 * 2300 - 2500 * 2200) / (3000 * 2300 + 2500 * 2200)
    assert refl[299, 0] == pytest.approx(r) and np.count_nonzero(refl[:, 0]) == 1
    z = (np.arange(nz) + 0.5) * dz
    # stretched by the local velocity: above the interface at 2500 m/s, below at 3000 m/s
    lag = np.where(z < 300.0, 2 * (z - 300.0) / 2500.0, 2 * (z - 300.0) / 3000.0)
    assert np.abs(amp[:, 0] - r * RICKER.time(lag)).max() <= 0.01 * r
    # the PSF image of a flat density interface (one velocity): the same wavelet, 1 % of its peak
    rho = np.full((nz, 64), 2200.0)
    rho[300:] = 2500.0
    amp, _ = image(np.full((nz, 64), 2500.0), rho, dz, SeismicSettings(RICKER, method="psf"), 2500.0)
    r = 300.0 / 4700.0
    assert np.abs(amp[:, 32] - r * RICKER.time(2 * (z - 300.0) / 2500.0)).max() <= 0.01 * r


def test_a_wedge_tunes_at_a_quarter_of_the_dominant_wavelength():
    dz = 0.25
    nz, nx = int(300 / dz), int(60 / dz)
    vp = np.full((nz, nx), 3000.0)
    rho = np.full((nz, nx), 2300.0)
    top = int(100 / dz)
    for j in range(nx):  # a slow bed thickening by one pixel per column
        vp[top:top + j, j] = 2400.0
    amp, _ = image(vp, rho, dz, SeismicSettings(RICKER), 3000.0)
    thickness = np.arange(nx) * dz
    tuned = thickness[np.argmax(np.abs(amp).max(axis=0))]
    assert tuned == pytest.approx(RICKER.tuning_thickness_m(2400.0), rel=0.05)


def _dipping(dip_deg, n=400, dz=5.0):
    """A density interface through the grid's centre dipping ``dip_deg``, anti-aliased (each pixel
    takes the share of it below the interface)."""
    ys, xs = (np.mgrid[0:n, 0:n] + 0.5) * dz
    t = math.radians(dip_deg)
    d = ((ys - n * dz / 2) * math.cos(t) - (xs - n * dz / 2) * math.sin(t)) / dz
    return np.full((n, n), 2500.0), 2200.0 + 300.0 * np.clip(d + 0.5, 0.0, 1.0)


def test_the_psf_does_not_image_reflectors_steeper_than_its_maximum_angle():
    def peak(dip):
        vp, rho = _dipping(dip)
        amp, _ = image(vp, rho, 5.0, SeismicSettings(RICKER, method="psf", max_angle_deg=45.0), 2500.0)
        c = slice(100, 300)  # away from the grid's edges
        return np.abs(amp[c, c]).max()

    flat = peak(0.0)
    assert peak(30.0) > 0.8 * flat  # within the aperture: imaged (vertical reflectivity: cos 30° of it)
    for dip in (55.0, 60.0, 75.0):
        assert peak(dip) < 0.05 * flat
    # the convolution sees every dip
    vp, rho = _dipping(60.0)
    amp, _ = image(vp, rho, 5.0, SeismicSettings(RICKER), 2500.0)
    assert np.abs(amp[100:300, 100:300]).max() > 0.3 * flat


def test_noise_has_the_asked_signal_to_noise_ratio_and_its_seed():
    vp = np.full((400, 50), 2500.0)
    rho = np.full((400, 50), 2200.0)
    rho[200:] = 2500.0
    clean, _ = image(vp, rho, 2.0, SeismicSettings(RICKER), 2500.0)
    noisy, _ = image(vp, rho, 2.0, SeismicSettings(RICKER, noise=4.0, seed=3), 2500.0)
    again, _ = image(vp, rho, 2.0, SeismicSettings(RICKER, noise=4.0, seed=3), 2500.0)
    np.testing.assert_array_equal(noisy, again)
    ratio = np.sqrt(np.mean(clean ** 2)) / np.sqrt(np.mean((noisy - clean) ** 2))
    assert ratio == pytest.approx(4.0, rel=1e-6)


def test_properties_default_table_reads_and_errors(tmp_path):
    table = default_table(np.arange(1, 27), {"weak_interval": "lower", "weak_portion": 10.0})
    z = {n: table.layers[n][0] * table.layers[n][1] for n in table.layers}
    assert (z[4] - z[3]) / (z[4] + z[3]) == pytest.approx(0.10, abs=0.01)  # sand over shale
    assert table.layers[1][0] == table.layers[2][0] == 2400.0  # the weak interval (2 of 24 layers)
    assert table.layers[25][0] == 2300.0 and table.layers[26][0] == 2700.0  # growth strata
    assert table.layers[3][1] == pytest.approx(float(gardner_density(2700.0)), abs=0.1)
    path = tmp_path / "p.csv"
    path.write_text("layer,vp_m_s,density_kg_m3\n# comment\n1-24,3000,2400\n25,2500,2200\nwater,1480,1030\n")
    t = read_table(path)
    assert t.layers[7] == (3000.0, 2400.0) and t.water == (1480.0, 1030.0) and 26 not in t.layers
    assert read_table(_write(tmp_path, t.to_csv())).layers == t.layers
    with pytest.raises(CdemInputError, match="layer 26"):
        t.element_values(np.array([1, 26]), "the run")
    for body, match in (("layer,vp\n1,2", "header"), ("layer,vp_m_s,density_kg_m3\n1,fast,2000", "line 2"),
                        ("layer,vp_m_s,density_kg_m3\n1,-5,2000", "above 0"),
                        ("layer,vp_m_s,density_kg_m3\nsalt,4500,2100", "water"),
                        ("layer,vp_m_s,density_kg_m3\n9-3,4500,2100", "backwards")):
        with pytest.raises(CdemInputError, match=match):
            read_table(_write(tmp_path, body))


def _write(tmp_path, text):
    p = tmp_path / "t.csv"
    p.write_text(text)
    return p


def test_damage_lowers_the_velocity_as_documented():
    vp, rho = np.array([3000.0, 3000.0]), np.array([2300.0, 2300.0])
    v, r = damaged(vp, rho, "dilatation", None, dilatation=np.array([0.02, np.nan]))
    np.testing.assert_allclose(v, [3000.0 * (1 - 5 * 0.02), 3000.0])
    np.testing.assert_allclose(r, [2300.0 / 1.02, 2300.0])
    v, _ = damaged(vp, rho, "gamma_max", 0.3, gamma_max=np.array([0.0, 50.0]))
    np.testing.assert_allclose(v, [3000.0, 3000.0 * 0.7])


def test_default_pixel_is_nyquist_in_the_slowest_rock_and_nice():
    assert default_pixel(RICKER, 2700.0, 50.0) == 10.0  # 2700 / (4 × 62.5) = 10.8 m
    assert default_pixel(RICKER, 2300.0, 50.0) == 5.0  # 9.2 m
    assert default_pixel(RICKER, 2700.0, 4.0) == 2.0  # half the smallest radius
    assert default_pixel(Wavelet("ricker", 60.0), 3000.0, 50.0) == 5.0


@pytest.fixture(scope="module")
def nf_section():
    run = open_run(REPO / "sample_runs" / "normal-fault")
    return run, seismic(run, "last", SeismicSettings(method="psf"))[0]


def test_the_labels_lie_on_the_image(nf_section):
    run, s = nf_section
    lab = s.labels
    assert s.amplitude.shape == lab["fault_mask"].shape == lab["horizon"].shape == (s.y_m.size, s.x_m.size)
    assert np.all(np.diff(s.y_m) < 0) and np.allclose(np.diff(s.x_m), s.pixel_m)
    rock = lab["layer"] > 0
    # the horizons are the reflectors: |amplitude| on their pixels is several times the model's mean
    on = np.abs(s.amplitude[lab["horizon"] > 0]).mean()
    assert on > 2.5 * np.abs(s.amplitude[rock]).mean()
    # layers go up: layer 1 lowest, water above, basement below
    col = s.labels["layer"][:, s.x_m.size // 2]
    assert col[0] == -1 and col[-1] == 0 and np.all(np.diff(col[(col > 0)]) <= 0)
    # the fault mask follows the measured fault's trace, within half its width
    from cdem_post.analysis.structures import structure

    trace = np.asarray(structure(run, "last").faults["geometry"].iloc[0].coords)
    rows = np.rint((s.y_m[0] - trace[:, 1]) / s.pixel_m).astype(int)
    cols = np.rint((trace[:, 0] - s.x_m[0]) / s.pixel_m).astype(int)
    assert lab["fault_mask"][rows, cols].all()
    assert lab["fault_mask"].sum() * s.pixel_m ** 2 == pytest.approx(
        np.hypot(*np.diff(trace, axis=0).T).sum() * 2 * 125.0, rel=0.25)  # length × width (the largest diameter)
    # γmax is painted inside the model only, and highest in the fault zone
    assert np.isnan(lab["gamma_max"][lab["layer"] < 1]).all()
    assert np.nanmedian(lab["gamma_max"][lab["fault_mask"] > 0]) > 3 * np.nanmedian(lab["gamma_max"][rock])


def test_seismic_command_writes_segy_that_segyio_and_obspy_read_back(tmp_path, capsys):
    out = tmp_path / "seis"
    assert main(["seismic", str(REPO / "sample_runs" / "normal-fault"), "--increment", "last", "--frequency", "20",
                 "--cmap", "rwb", "--out", str(out), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "traces x" in printed and str(out / "seismic_12.sgy") in printed
    names = {p.name for p in out.iterdir()}
    assert {"seismic_12.sgy", "seismic_12.npy", "seismic_12.png", "labels_12.npz", "labels_12.png",
            "properties.csv", "seismic.json"} <= names
    from cdem_post.seismic import read_segy

    amp = np.load(out / "seismic_12.npy")
    back = read_segy(out / "seismic_12.sgy")
    with np.load(out / "labels_12.npz") as z:
        x_m, y_m, pixel = z["x_m"], z["y_m"], float(z["pixel_m"])
    np.testing.assert_array_equal(back["amplitude"], amp)
    np.testing.assert_allclose(back["x_m"], x_m, atol=0.005)
    assert back["pixel_m"] == pixel == 10.0 and back["top_elevation_m"] == pytest.approx(y_m[0], abs=0.005)
    obspy = pytest.importorskip("obspy")
    stream = obspy.read(str(out / "seismic_12.sgy"), format="SEGY")
    np.testing.assert_array_equal(np.stack([tr.data for tr in stream]).T, amp)
    assert stream[0].stats.delta == pytest.approx(pixel / 1000.0)  # the depth interval in mm where μs go
    header = stream[5].stats.segy.trace_header
    assert header.x_coordinate_of_ensemble_position_of_this_trace / 100.0 == pytest.approx(x_m[5], abs=0.005)
    assert read_table(out / "properties.csv").layers == default_table(np.arange(1, 25)).layers


def test_seismic_command_errors_are_one_line(tmp_path, capsys):
    run = str(REPO / "sample_runs" / "normal-fault")
    assert main(["seismic", run, "--wavelet", "ormsby", "--out", str(tmp_path / "o")]) == 2
    assert "--ormsby f1,f2,f3,f4" in capsys.readouterr().err
    assert main(["seismic", run, "--max-angle", "0", "--out", str(tmp_path / "o")]) == 2
    assert "--max-angle" in capsys.readouterr().err
    assert main(["seismic", run, "--method", "psf", "--background-velocity", "-1", "--out", str(tmp_path / "o")]) == 2
    assert "--background-velocity -1" in capsys.readouterr().err
    bad = tmp_path / "p.csv"
    bad.write_text("layer,vp_m_s,density_kg_m3\n1-20,3000,2400\n")
    assert main(["seismic", run, "--properties", str(bad), "--no-labels", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "layer 21" in err and "p.csv" in err and "Traceback" not in err
    assert not (tmp_path / "o" / "seismic_12.npy").exists()


def test_batch_writes_a_training_set_of_patches(tmp_path):
    xr = pytest.importorskip("xarray")
    for name in ("normal-fault", "growth-normal-fault"):
        shutil.copytree(REPO / "sample_runs" / name, tmp_path / "runs" / name)
    out = tmp_path / "train.zarr"
    assert main(["batch", str(tmp_path / "runs"), "--analysis", "seismic", "--increments", "last", "--dataset",
                 str(out), "--patch", "200x300", "--frequency", "15", "--workers", "2", "--no-progress"]) == 0
    ds = xr.open_zarr(out)
    nf = np.load(tmp_path / "runs" / "normal-fault" / "seismic" / "seismic_12.npy")
    gnf = np.load(tmp_path / "runs" / "growth-normal-fault" / "seismic" / "seismic_61.npy")
    tiles = lambda a: math.ceil(a.shape[0] / 200) * math.ceil(a.shape[1] / 300)  # noqa: E731
    assert ds.sizes == {"sample": tiles(nf) + tiles(gnf), "z": 200, "x": 300}
    assert ds["seismic"].encoding["chunks"] == (1, 200, 300)
    first = ds.isel(sample=int(np.flatnonzero((ds.run_index.values == 1) & (ds.row0.values == 0)
                                              & (ds.col0.values == 0))[0]))
    runs = __import__("json").loads(ds.attrs["runs"])
    assert runs[1].endswith("normal-fault") and ds.attrs["wavelet"] == "Ricker 15 Hz"
    np.testing.assert_array_equal(first["seismic"].values, nf[:200, :300])
    assert set(np.unique(ds["fault_mask"].values)) == {0, 1} and ds["valid"].values.all()


def test_the_seismic_colouring_samples_the_section_at_the_elements(nf_section):
    from cdem_post.analysis.quantities import values
    from cdem_post.render.figure import COLOR_CHOICES
    from cdem_post.serve.drawing import COLORS

    run, _ = nf_section
    v = values(run, -1, "seismic")
    inc = run[-1]
    s = section(run, -1)
    assert np.isnan(v[inc.is_wall]).all() and np.isfinite(v[~inc.is_wall]).all()
    np.testing.assert_allclose(v[~inc.is_wall][:50], s.sample(inc.x[~inc.is_wall][:50], inc.y[~inc.is_wall][:50]))
    assert "seismic" in COLOR_CHOICES and "seismic" in COLORS
