"""Every benchmark runs: ``python bench/NAME.py --quick`` as a user starts it (a fresh process), so that no
bench rots unseen (bench/engine_vs_lammps.py once crashed on a material the kernels no longer took).

The quick modes use tiny sizes; a peer that is not installed (LAMMPS, OVITO: the ``bench`` extra) is
left out there, and the bench still runs its own side and ends on its ``name: value`` line.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench"
BENCHES = sorted(p.name for p in BENCH.glob("*.py"))


def _run_quick(name: str, folder: Path) -> subprocess.CompletedProcess:
    folder.mkdir()
    env = dict(os.environ, CDEM_CACHE_DIR=os.environ.get("CDEM_CACHE_DIR", str(folder.parent / "cache")), MPLBACKEND="Agg")
    env.pop("NUMBA_NUM_THREADS", None)
    # as `.venv/bin/python bench/X.py` runs in a plain shell: the environment's scripts are not on PATH
    here = os.path.abspath(os.path.dirname(sys.executable))
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep) if p and os.path.abspath(p) != here)
    return subprocess.run([sys.executable, str(BENCH / name), "--quick"], cwd=folder, env=env,
                          capture_output=True, text=True, timeout=240)


#: the benches that run the DEM engine: one after the other, so that on a cold numba cache (a fresh clone) the
#: first compiles the engine's kernels (about 40 s of one core) and the rest load them, while the other lane
#: runs the rest; two at a time, several of them compiled the same kernels at once
ENGINE_BENCHES = ("base_friction.py", "engine_cache.py", "engine_revision.py", "engine_roofline.py", "engine_scale.py",
                  "engine_vs_lammps.py", "growth_run.py", "paper_ensembles.py", "paper_runs.py",
                  "paper_validation.py", "sweep_scaling.py", "wedge_taper.py")


@pytest.fixture(scope="module")
def quick_runs(tmp_path_factory):
    """Every bench's quick run, in two lanes (most of each is starting a process and waiting on it)."""
    from concurrent.futures import ThreadPoolExecutor

    root = tmp_path_factory.mktemp("benches")
    lanes = [[n for n in BENCHES if n in ENGINE_BENCHES], [n for n in BENCHES if n not in ENGINE_BENCHES]]
    with ThreadPoolExecutor(max_workers=2) as pool:
        done = pool.map(lambda names: {n: _run_quick(n, root / n.removesuffix(".py")) for n in names}, lanes)
        return {name: out for lane in done for name, out in lane.items()}


def test_there_are_benches():
    assert len(BENCHES) >= 10 and set(ENGINE_BENCHES) <= set(BENCHES)


@pytest.mark.parametrize("name", BENCHES)
def test_the_bench_runs_quick(name, quick_runs):
    if name == "serve_latency.py" and not (shutil.which("chromium") or shutil.which("chromium-browser")):
        pytest.skip("serve_latency measures the page in Chromium, which is not installed (as the browser tests)")
    out = quick_runs[name]
    assert out.returncode == 0, (out.stdout[-2000:], out.stderr[-3000:])
    last = out.stdout.strip().splitlines()[-1]
    assert re.match(r"^[a-z0-9_\-]+: \S", last), last


def test_structure_validation_keeps_each_synthetic_run_under_its_own_parameters():
    """The quick run's 4 x 2 km box was once kept under the full run's name, which then measured it."""
    sys.path.insert(0, str(BENCH))
    import structure_validation as sv
    from cdem_engine.synthetic import SyntheticFault

    full = SyntheticFault(zone_m=0.0, **sv.CASES[0][1], **sv.SIZE)
    quick = SyntheticFault(zone_m=0.0, **sv.CASES[0][1], **dict(sv.SIZE, width_m=4000.0, height_m=2000.0))
    assert sv.kept_folder("w", full) != sv.kept_folder("w", quick)
    assert sv.kept_folder("w", full) == sv.kept_folder("w", SyntheticFault(zone_m=0.0, **sv.CASES[0][1], **sv.SIZE))


def test_engine_cache_tiles_a_model_into_twins_with_its_forces(tmp_path, monkeypatch):
    """bench/engine_cache.py's tiled model: every element has the contact force of its twin in the model it
    repeats (to the last digits: the sums' order follows the Newton blocks of its own size)."""
    sys.path.insert(0, str(BENCH))
    import copy

    import numpy as np

    import engine_cache
    import engine_scale
    from cdem_engine import kernels

    monkeypatch.setenv("CDEM_CACHE_DIR", str(tmp_path / "cache"))
    sim, _ = engine_scale.set_up(2.0, str(tmp_path / "run"), 1.5)
    sim.advance(200, False)
    one, many = copy.deepcopy(sim.state), engine_cache.tiled(sim.state, 3)
    assert many.n == 3 * one.n and not kernels.listed_twice(many.nb, many.nbn, many.wall)
    walls = sim.walls(*sim.group_velocities(True), forces=False, spin=0.0)
    for s in (one, many):
        kernels.contact_forces(s.elements(), s.contacts(), sim.material, walls, sim.derived.dt_s, False)
    scale = np.abs(one.fx).max()
    for f in ("fx", "fy"):
        mine, theirs = one.by_identity(getattr(one, f)), many.by_identity(getattr(many, f)).reshape(3, one.n)
        assert np.abs(theirs - mine).max() < 1e-9 * scale
