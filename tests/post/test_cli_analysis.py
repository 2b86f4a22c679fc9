"""The analysis commands from the command line."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from cdem_post.analysis.calibration import mohr_coulomb_peak
from cdem_post.cli import main
from cdem_engine.synthetic import SyntheticFault, write_synthetic
from tests.post.test_analysis import synthetic_biaxial


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    folder = tmp_path_factory.mktemp("syn") / "nf"
    write_synthetic(folder, SyntheticFault(width_m=4000, height_m=2000, fault_x_m=1500,
                                                              increments=4, unit_scaling_m=400))
    return folder


@pytest.mark.parametrize("name, column", [("displacement", "u_m"), ("strain", "gamma_max"), ("uplift", "uplift_m")])
def test_analysis_csv(synthetic, tmp_path, capsys, name, column):
    out = tmp_path / f"{name}.csv"
    assert main([name, str(synthetic), "--increment", "last", "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip().endswith(f"{name}.csv")
    df = pd.read_csv(out)
    assert column in df and {"x_m", "y_m", "layer"} <= set(df)
    assert len(df) == int(open(synthetic / "modelresults5.txt").readline().split()[-1])


def test_uplift_of_the_synthetic_fault_is_down_in_the_hanging_wall(synthetic, tmp_path):
    main(["uplift", str(synthetic), "--out", str(tmp_path / "u.csv")])
    main(["displacement", str(synthetic), "--out", str(tmp_path / "d.csv")])
    u, d = pd.read_csv(tmp_path / "u.csv"), pd.read_csv(tmp_path / "d.csv")
    np.testing.assert_array_equal(u["uplift_m"], d["uy_m"])
    inner = d[d["layer"] > 0]
    fault_x = 1500 - inner["y0_m"] / np.tan(np.radians(60))  # the fault dips towards +x
    hanging = inner[inner["x0_m"] > fault_x + 450]  # beyond the logistic shear zone
    foot = inner[inner["x0_m"] < fault_x - 450]
    assert len(hanging) > 100 and len(foot) > 100
    np.testing.assert_allclose(hanging["uy_m"], -4 * 50 * np.sin(np.radians(60)), rtol=1e-3)
    np.testing.assert_allclose(hanging["ux_m"], 4 * 50 * np.cos(np.radians(60)), rtol=1e-3)
    np.testing.assert_allclose(foot["uy_m"], 0.0, atol=1e-2)


def test_strain_to_stdout_and_errors(synthetic, capsys):
    assert main(["strain", str(synthetic), "--reference", "incremental", "--lag", "2"]) == 0
    captured = capsys.readouterr()
    assert captured.out.startswith("element,x_m,y_m") and "elements fitted" in captured.err
    assert main(["stress", str(synthetic)]) == 2
    assert "no stress columns" in capsys.readouterr().err
    assert main(["strain", str(synthetic), "--increment", "40"]) == 2


def test_export_sspx_cli(synthetic, tmp_path, capsys):
    out = tmp_path / "sspx.txt"
    assert main(["export-sspx", str(synthetic), "--layout", "cdem", "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    first = out.read_text().splitlines()[0].split("\t")
    assert len(first) == 6 and int(first[0]) >= 1


def test_biaxial_and_repose_cli(tmp_path, capsys):
    s3 = np.array([0.0, 5e6, 10e6])
    for k, (a, b) in enumerate(zip(s3, mohr_coulomb_peak(s3, 4e6, 25.0))):
        synthetic_biaxial(tmp_path / f"b{k}", a, b)
    out = tmp_path / "cal"
    assert main(["biaxial", *[str(tmp_path / f"b{k}") for k in range(3)], "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "C = 4 MPa" in text and "phi = 25.00" in text
    assert len(pd.read_csv(out / "failure_points.csv")) == 3
    assert len(pd.read_csv(out / "biaxial_curves.csv")) == 3 * 12
    for name in ("stress_strain.png", "mohr_circles.png"):
        assert (out / name).stat().st_size > 10_000
