"""Every benchmark runs: ``python bench/NAME.py --quick`` as a user starts it (a fresh process), so that no
bench rots unseen (bench/engine_vs_lammps.py once crashed on a material the kernels no longer took).

The quick modes use tiny sizes; a peer that is not installed (LAMMPS, OVITO: the ``bench`` extra) is
left out there, and the bench still runs its own side and ends on its ``name: value`` line.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench"
BENCHES = sorted(p.name for p in BENCH.glob("*.py"))


def test_there_are_benches():
    assert len(BENCHES) >= 10


@pytest.mark.parametrize("name", BENCHES)
def test_the_bench_runs_quick(name, tmp_path):
    env = dict(os.environ, CDEM_CACHE_DIR=os.environ.get("CDEM_CACHE_DIR", str(tmp_path / "cache")), MPLBACKEND="Agg")
    env.pop("NUMBA_NUM_THREADS", None)
    out = subprocess.run([sys.executable, str(BENCH / name), "--quick"], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=240)
    assert out.returncode == 0, (out.stdout[-2000:], out.stderr[-3000:])
    last = out.stdout.strip().splitlines()[-1]
    assert re.match(r"^[a-z0-9_\-]+: \S", last), last
