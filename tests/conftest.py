"""Shared factories for the tests."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from cdem_post.shared import runfolder

if int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")) > 1:
    # Several pytest workers fill the cores already: each runs its kernels on one numba thread (the
    # tests that compare thread counts set theirs), and OpenMP threads of the processes the tests start
    # sleep instead of spinning while they wait (spinning threads of one process take the cores the
    # other worker needs: the engine's tests took 104 s on 2 cores spinning, 80 s passive, 65 s on one
    # thread). A process a test starts with a plain environment of its own behaves as a user's does.
    import numba

    from cdem_post.shared import threads  # noqa: F401  (the threading layer is chosen before the pool starts)

    os.environ.setdefault("OMP_WAIT_POLICY", "passive")
    numba.set_num_threads(1)

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"
FTB = SHARED_DATA / "FTB.txt"


def round6(a):
    """Values as they come back from the writer's %.6f text."""
    return np.array([float("%.6f" % v) for v in np.asarray(a, dtype=float)])


def make_elements(n: int, seed: int = 0, stress: bool = False) -> dict:
    rng = np.random.default_rng(seed)
    cols = {"x": round6(rng.uniform(0, 10_000, n)), "y": round6(rng.uniform(0, 5_000, n)),
            "radius": rng.choice([50.0, 75.0, 100.0, 125.0], n), "layer": rng.integers(0, 25, n)}
    if stress:
        for k in ("sxx", "syy", "sxy"):
            cols[k] = np.array([float("%.6e" % v) for v in rng.normal(0, 1e7, n)])
    return cols


def write_run(folder: Path, counts=(50, 50, 60), seed: int = 0, stress: bool = False,
              parameters: dict | None = None) -> list[dict]:
    """Write a run folder with increments of the given row counts (growth appended)."""
    folder.mkdir(parents=True, exist_ok=True)
    base = make_elements(max(counts), seed, stress)
    out = []
    for k, n in enumerate(counts):
        cols = {c: v[:n].copy() for c, v in base.items()}
        cols["x"] = round6(cols["x"] + 10.0 * k)
        runfolder.write_increment(folder, k, step=100 * k, time_s=2.5 * k, displacement=10.0 * k, columns=cols)
        out.append(cols)
    if parameters is not None:
        runfolder.write_key_values(folder / runfolder.PARAMETERS_FILE, parameters, "test parameters")
    return out


@pytest.fixture
def small_run(tmp_path):
    folder = tmp_path / "run"
    cols = write_run(folder, parameters={"equilibration_increment": 1, "display_interval": 10.0,
                                         "max_radius_m": 125.0})
    return folder, cols


#: the test files that take longest, longest first (their tests' seconds on 2 cores with Chromium, as CI runs
#: them, ``--durations=0`` on 2026-12-25: 140, 122, 121, 116, 47, 36, 28, 21, 17 s of 665 s), started first.
#: With ``--dist loadfile`` a file runs whole on one worker and xdist hands the files out in order (its own
#: order: most tests first); when a long one goes out last, the suite ends waiting on it alone.
LONGEST_FIRST = ("test_serve.py", "test_benches.py", "test_tutorials.py", "test_ensemble.py", "test_sweep.py",
                 "test_viscous.py", "test_seismic.py", "test_cli_render.py", "test_structure.py")


def pytest_configure(config):
    if hasattr(config.option, "loadscopereorder"):  # xdist's own order (files with the most tests first)
        config.option.loadscopereorder = False
    if getattr(config.option, "numprocesses", None) and not hasattr(config, "workerinput"):
        from cdem_engine.compiled import compile_kernels_once

        compile_kernels_once(report=True)  # the controller, on a cold numba cache, before its workers start


def pytest_collection_modifyitems(session, config, items):
    """The files of LONGEST_FIRST first, in its order; the rest after them, in their order."""
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
