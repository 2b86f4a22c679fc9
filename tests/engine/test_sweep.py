"""Sweeps and batch post-processing on Dask, and the calibration in one command."""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import pandas as pd
import pytest

import cdem_post
from cdem_engine.cli import main as engine_main
from cdem_engine.sweep import load_sweep, run_sweep
from cdem_post.cli import main as post_main
from cdem_post.errors import CdemInputError

TINY = """[set]
width = 3
height = 1.5
unit_scaling = 100
total_time = {total}
equilibration_time = 15
display_interval = 2
"""


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    from dask.distributed import Client, LocalCluster

    cache = str(tmp_path_factory.getbasetemp() / "assembly-cache")
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                           env={"NUMBA_NUM_THREADS": "1", "CDEM_CACHE_DIR": cache})
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def sweep_file(tmp_path, vary: str, name="name = \"r_mu{friction}_c{cohesion}\"\n", total=30):
    p = tmp_path / "sweep.toml"
    p.write_text(name + TINY.format(total=total) + "[vary]\n" + vary)
    return p


def test_product_sweep_gives_four_runs_with_their_parameters(tmp_path, client):
    sw = load_sweep(sweep_file(tmp_path, "friction = [0.2, 0.4]\ncohesion = [0, 2e7]\n"))
    assert [v.name for v in sw.variants] == ["r_mu0.2_c0", "r_mu0.2_c2e+07", "r_mu0.4_c0", "r_mu0.4_c2e+07"]
    table = run_sweep(sw, tmp_path / "out", client=client, progress=False)
    assert list(table["status"]) == ["done"] * 4
    for _, row in table.iterrows():
        params = cdem_post.open(row["path"], use_store=False).parameters
        assert params["friction"] == float(row["friction"]) and params["cohesion"] == float(row["cohesion"])
        assert (tmp_path / "out" / row["name"] / "run_complete.txt").exists()
    on_disk = pd.read_csv(tmp_path / "out" / "sweep.csv")
    assert len(on_disk) == 4 and set(on_disk["status"]) == {"done"}


def test_a_failing_run_is_recorded_and_the_others_finish(tmp_path, client):
    sw = load_sweep(sweep_file(tmp_path, "width = [3, 1]\n", name="name = \"w{width}\"\n"))
    table = run_sweep(sw, tmp_path / "out", client=client, progress=False).set_index("name")
    assert table.loc["w3", "status"] == "done"
    assert table.loc["w1", "status"] == "failed" and "allowed range" in table.loc["w1", "error"]
    assert (tmp_path / "out" / "w1" / "run_failed.txt").exists()


def test_the_sweep_command_in_a_plain_shell(tmp_path):
    """``cdem-engine sweep`` as a user starts it: a fresh process whose environment has no NUMBA_NUM_THREADS
    (the Dask workers get theirs after numba is imported; every run failed on that before)."""
    import subprocess
    import sys

    sweep = sweep_file(tmp_path, "friction = [0.2, 0.4]\n", name="name = \"f{friction}\"\n")
    env = {"PATH": os.path.dirname(sys.executable) + os.pathsep + "/usr/bin:/bin", "HOME": str(tmp_path),
           "CDEM_CACHE_DIR": os.environ["CDEM_CACHE_DIR"]}
    out = subprocess.run(["cdem-engine", "sweep", str(sweep), "--out", str(tmp_path / "out"), "--workers", "2"],
                         env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    table = pd.read_csv(tmp_path / "out" / "sweep.csv")
    assert list(table["status"]) == ["done", "done"], table["error"].tolist()
    assert out.stdout.strip() == str(tmp_path / "out" / "sweep.csv")


def test_a_cold_numba_cache_is_told_from_a_warm_one(tmp_path):
    """compiled_on_disk: no index before the first call of a cached function, one after it, none again
    once its source changes (numba would compile it anew)."""
    import subprocess
    import sys

    (tmp_path / "mod.py").write_text("from numba import njit\n@njit(cache=True)\ndef f(x):\n    return x + 1\n")
    script = ("import sys; sys.path.insert(0, sys.argv[1]); import mod\n"
              "from cdem_post.shared.cluster import compiled_on_disk\n"
              "print(compiled_on_disk(mod.f)); mod.f(1); print(compiled_on_disk(mod.f))\n")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))

    def run():
        out = subprocess.run([sys.executable, "-c", script, str(tmp_path)], env=env, capture_output=True,
                             text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        return out.stdout.split()

    assert run() == ["False", "True"]
    assert run() == ["True", "True"]  # a new process finds it
    (tmp_path / "mod.py").write_text("from numba import njit\n@njit(cache=True)\ndef f(x):\n    return x + 2\n")
    os.utime(tmp_path / "mod.py", (1, 1))
    assert run() == ["False", "True"]


@pytest.mark.parametrize("cached", [False, True])
def test_a_sweep_on_a_cold_cache_compiles_in_one_process_before_its_workers(tmp_path, monkeypatch, cached):
    import cdem_engine.sweep as sweep_module
    from cdem_engine import compiled

    calls = []

    class Stop(Exception):
        pass

    def no_cluster(*args):
        calls.append("workers")
        raise Stop

    monkeypatch.setattr(compiled, "kernels_compiled", lambda: cached)
    monkeypatch.setattr(compiled.subprocess, "run", lambda args, **kw: calls.append(args[2]))
    monkeypatch.setattr(sweep_module, "make_client", no_cluster)
    sw = load_sweep(sweep_file(tmp_path, "friction = [0.2, 0.4]\n", name="name = \"f{friction}\"\n"))
    with pytest.raises(Stop):
        run_sweep(sw, tmp_path / "out", workers=2, progress=False)
    assert calls == (["workers"] if cached else ["cdem_engine.cli", "workers"])


def test_a_batch_on_a_cold_cache_runs_its_first_task_here_then_the_rest_on_the_workers(client):
    from cdem_post.shared import cluster

    jobs = [(k, os.getpid()) for k in range(5)]
    got = dict(cluster.completed(client, _square_elsewhere, jobs, first_here=True))
    assert got == {job: (job[0] ** 2, job[0] != 0) for job in jobs}  # the first here, the others in the workers
    got = dict(cluster.completed(client, _square_elsewhere, jobs))
    assert got == {job: (job[0] ** 2, True) for job in jobs}


def _square_elsewhere(k, pid):
    """k squared, and whether this ran in another process than ``pid``."""
    return k * k, os.getpid() != pid


def test_zip_and_range_sweeps():
    import tempfile
    from pathlib import Path

    d = Path(tempfile.mkdtemp())
    sw = load_sweep(sweep_file(d, "friction = {start = 0.2, stop = 0.6, step = 0.2}\nfault_dip = [30, 45, 60]\n"
                               "\n", name="mode = \"zip\"\nname = \"f{friction}_d{fault_dip}\"\n"))
    assert [v.overrides["friction"] for v in sw.variants] == ["0.2", "0.4", "0.6"]
    assert [v.name for v in sw.variants] == ["f0.2_d30", "f0.4_d45", "f0.6_d60"]


@pytest.mark.parametrize("text, words", [
    ("[vary\n", "not valid TOML"),
    ("[set]\nwidth = 3\n", r"needs a \[vary\]"),
    ("name = \"same\"\n[vary]\nfriction = [0.1, 0.2]\n", "same folder name"),
    ("[vary]\nfriction = {start = 1, stop = 0, step = 1}\n", "stop >= start"),
    ("colour = 1\n[vary]\nfriction = [0.1]\n", "unknown entries"),
    ("base = \"missing.txt\"\n[vary]\nfriction = [0.1]\n", "no such runtime file"),
])
def test_bad_sweep_files(tmp_path, text, words):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(CdemInputError, match=words):
        load_sweep(p)


def test_killed_worker_and_rerun_lose_and_duplicate_nothing(tmp_path):
    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                           env={"NUMBA_NUM_THREADS": "1", "CDEM_CACHE_DIR": os.environ["CDEM_CACHE_DIR"]})
    client = Client(cluster)
    out = tmp_path / "out"
    sw = load_sweep(sweep_file(tmp_path, "friction = [0.2, 0.3, 0.4]\n", name="name = \"f{friction}\"\n",
                               total=75))
    killed = {}

    def killer():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            for v in sw.variants:
                folder = out / v.name
                if (folder / "modelresults2.txt").exists() and not (folder / "run_complete.txt").exists():
                    # kill every worker process while a run is half done; the nannies restart them
                    killed["run"] = v.name
                    try:
                        client.run(os._exit, 1)
                    except Exception:  # the workers die mid-call: that is the point
                        pass
                    return
            time.sleep(0.02)

    t = threading.Thread(target=killer)
    t.start()
    try:
        table = run_sweep(sw, out, client=client, progress=False)
    finally:
        t.join()
        client.close()
        cluster.close()
    assert killed, "no run was caught half done"
    assert list(table["status"]) == ["done"] * 3, table
    for v in sw.variants:
        run = cdem_post.open(out / v.name, use_store=False)
        assert list(run.numbers) == list(range(len(run))) and len(run) == table.set_index("name").loc[v.name, "increments"]
    mtimes = {v.name: os.path.getmtime(out / v.name / "run_complete.txt") for v in sw.variants}
    again = run_sweep(sw, out, workers=1, progress=False)  # everything is done: nothing runs again
    assert list(again["status"]) == ["done"] * 3 and len(again) == 3
    assert mtimes == {v.name: os.path.getmtime(out / v.name / "run_complete.txt") for v in sw.variants}


def test_batch_strain_equals_per_run_results(tmp_path, client):
    from cdem_post.analysis import strain
    from cdem_post.batch import run_batch

    sw = load_sweep(sweep_file(tmp_path, "friction = [0.2, 0.4]\n", name="name = \"f{friction}\"\n"))
    run_sweep(sw, tmp_path / "out", client=client, progress=False)
    table = run_batch([tmp_path / "out"], "strain", "all", client=client, progress=False)
    assert len(table) == 2 * 3
    for _, row in table.iterrows():
        got = pd.read_csv(row["output"])
        want = strain(cdem_post.open(row["run"], use_store=False), int(row["increment"]))
        np.testing.assert_allclose(got["gamma_max"], want["gamma_max"], rtol=1e-10, equal_nan=True)


def test_calibration_preset_and_calibrate(tmp_path, capsys):
    material = tmp_path / "material.txt"
    material.write_text("width = 3\nheight = 3\nunit_scaling = 100\nfriction = 0.4\ncohesion = 1e7\n")
    out = tmp_path / "cal"
    rc = engine_main(["sweep", str(material), "--preset", "biaxial-calibration", "--out", str(out), "--workers", "2",
                      "--no-progress", "--set", "total_time=45", "--set", "equilibration_time=15",
                      "--set", "display_interval=0.02"])
    assert rc == 0
    names = sorted(os.listdir(out))
    assert [n for n in names if n.startswith("biaxial_")] == ["biaxial_0MPa", "biaxial_10MPa", "biaxial_15MPa",
                                                              "biaxial_20MPa", "biaxial_5MPa"]
    assert cdem_post.open(out / "biaxial_10MPa", use_store=False).parameters["confining_pressure"] == 1e7
    capsys.readouterr()
    assert post_main(["calibrate", str(out)]) == 0
    text = capsys.readouterr().out
    assert "bulk cohesion C =" in text and "friction angle phi =" in text and "(5 tests)" in text
    assert (out / "calibration" / "index.html").exists() and (out / "calibration" / "mohr_circles.png").exists()


@pytest.mark.slow
def test_five_pressure_calibration_at_paper_scale(tmp_path, capsys):
    """The paper's biaxial calibration (1000 m, 800 / 2220 s) and a repose test: minutes of model runs."""
    material = tmp_path / "material.txt"
    material.write_text("friction = 0.25\ncohesion = 5e9\n")
    out = tmp_path / "cal"
    assert engine_main(["sweep", str(material), "--preset", "biaxial-calibration", "--with-repose", "--out",
                        str(out), "--no-progress"]) == 0
    assert post_main(["calibrate", str(out)]) == 0
    text = capsys.readouterr().out
    assert "repose angle" in text
