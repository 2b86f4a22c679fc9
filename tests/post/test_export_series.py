"""VTK time series (ParaView) and LAMMPS dumps (OVITO), read back with independent readers."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import cdem_post
from cdem_post.shared import runfolder
from cdem_post.cli import main
from cdem_post.errors import CdemInputError
from cdem_post.export import point_data, to_dump, to_vtk
from tests.conftest import write_run

meshio = pytest.importorskip("meshio")


@pytest.fixture
def growth_run(tmp_path):
    """Increments of 50, 50 and 60 rows (growth appended); element 7 eroded in the last one."""
    folder = tmp_path / "run"
    cols = write_run(folder, counts=(50, 50, 60), stress=True,
                     parameters={"equilibration_increment": 1, "max_radius_m": 125.0})
    last = dict(cols[-1], radius=cols[-1]["radius"].copy())
    last["radius"][7] = 0.0
    runfolder.write_increment(folder, 2, step=200, time_s=5.0, displacement=20.0, columns=last)
    return folder


def test_vtk_series_reads_back_with_meshio(growth_run, tmp_path):
    run = cdem_post.open(growth_run, use_store=False)
    res = to_vtk(run, tmp_path / "vtk", quantities="displacement,gamma_max,sigma_1", progress=False)
    pvd, files = res.paths[0], res.paths[1:]
    assert len(files) == len(run) == 3
    for i, path in enumerate(files):
        inc = run[i]
        m = meshio.read(path)
        keep = inc.present
        np.testing.assert_array_equal(m.points[:, 0], inc.x[keep])
        np.testing.assert_array_equal(m.points[:, 1], inc.y[keep])
        assert (m.points[:, 2] == 0).all()
        np.testing.assert_array_equal(m.point_data["radius_m"].ravel(), inc.radius[keep])
        np.testing.assert_array_equal(m.point_data["layer"].ravel(), inc.layer[keep])
        ours = point_data(run, i, quantities="displacement,gamma_max,sigma_1")
        for name in ("ux_m", "gamma_max", "sigma_1_pa", "id"):
            np.testing.assert_array_equal(m.point_data[name].ravel(), ours[name][keep])
    # growth: the last file has the 10 appended rows; the eroded element is left out, ids kept
    last = meshio.read(files[-1])
    assert len(last.points) == 59 and 8 not in last.point_data["id"] and 60 in last.point_data["id"]
    assert res.absent == 1
    # the collection lists every file, with increasing times
    sets = ET.parse(pvd).getroot().find("Collection").findall("DataSet")
    assert [s.get("file") for s in sets] == [os.path.basename(f) for f in files]
    times = [float(s.get("timestep")) for s in sets]
    assert all(b > a for a, b in zip(times, times[1:]))
    assert res.time_axis == "displacement" and times == [0.0, 10.0, 20.0]


def read_dump(path):
    """A minimal reader of LAMMPS text dumps (frames of ITEM blocks)."""
    frames, lines = [], open(path).read().splitlines()
    k = 0
    while k < len(lines):
        assert lines[k] == "ITEM: TIMESTEP"
        step = int(lines[k + 1])
        n = int(lines[k + 3])
        cols = lines[k + 8].split()[2:]
        rows = np.array([list(map(float, ln.split())) for ln in lines[k + 9:k + 9 + n]])
        frames.append((step, {c: rows[:, j] for j, c in enumerate(cols)}))
        k += 9 + n
    return frames


def test_dump_frames_keep_ids_and_leave_absent_elements_out(growth_run, tmp_path):
    run = cdem_post.open(growth_run, use_store=False)
    res = to_dump(run, tmp_path / "run.dump", quantities="uplift", progress=False)
    frames = read_dump(res.paths[0])
    assert [f[0] for f in frames] == [0, 100, 200]  # the engine's steps
    for (step, cols), inc in zip(frames, run):
        keep = inc.present
        np.testing.assert_array_equal(cols["id"], np.flatnonzero(keep) + 1)
        np.testing.assert_allclose(cols["x"], inc.x[keep], atol=5e-7)
        np.testing.assert_array_equal(cols["type"], inc.layer[keep])
        np.testing.assert_allclose(cols["radius"], inc.radius[keep], atol=5e-7)
    assert 8 not in frames[-1][1]["id"]


def test_dump_opens_in_ovito(growth_run, tmp_path):
    ovito_io = pytest.importorskip("ovito.io")
    run = cdem_post.open(growth_run, use_store=False)
    path = to_dump(run, tmp_path / "run.dump", progress=False).paths[0]
    pipeline = ovito_io.import_file(path)
    assert pipeline.source.num_frames == len(run)
    for i, inc in enumerate(run):
        data = pipeline.compute(i)
        keep = inc.present
        np.testing.assert_array_equal(np.asarray(data.particles.identifiers), np.flatnonzero(keep) + 1)
        np.testing.assert_allclose(np.asarray(data.particles.positions)[:, 0], inc.x[keep], atol=5e-7)
        np.testing.assert_allclose(np.asarray(data.particles["Radius"]), inc.radius[keep], atol=5e-7)


def test_clear_errors(growth_run, tmp_path, capsys):
    run = cdem_post.open(growth_run, use_store=False)
    with pytest.raises(CdemInputError, match="unknown quantity 'vorticity'"):
        to_vtk(run, tmp_path / "v", quantities="vorticity")
    plain = tmp_path / "plain"
    write_run(plain, counts=(20, 20))
    assert main(["export-vtk", str(plain), "--out", str(tmp_path / "v2"), "--quantities", "sigma_1"]) == 2
    assert "needs the stress columns" in capsys.readouterr().err
    assert main(["export-dump", str(plain), "--out", str(tmp_path / "nowhere" / "x.dump")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_cli_writes_the_collection_and_prints_it(growth_run, tmp_path, capsys):
    out = tmp_path / "vtk"
    assert main(["export-vtk", str(growth_run), "--out", str(out), "--increments", "1-last", "--no-progress"]) == 0
    printed = capsys.readouterr().out.strip()
    assert printed.endswith("run.pvd") and sorted(os.listdir(out)) == ["run.pvd", "run_1.vtu", "run_2.vtu"]
