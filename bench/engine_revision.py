"""The engine's speed against an earlier revision of itself, side by side on this machine.

Checks out REV (default: HEAD's parent) into a temporary git worktree, then runs the same model —
the Fig. 7A set-up (normal-fault scenario, half radii, 8,956 elements), 1600 s of equilibration
and 800 s of deformation — with that revision's engine and with this tree's, one after the other,
ROUNDS times, each in its own process with one numba thread. The first run of each process
compiles (numba's cache) and is left out. Prints each side's element-steps per second and

    rate_ratio_vs_REV: this tree's median rate / REV's median rate

    python bench/engine_revision.py [--against REV] [--rounds 2] [--quick]

``--quick``: a tiny model (3 x 1.5 units at 100 m, 30 s), one round, and this tree on both sides (no
worktree: an earlier revision's kernels would compile for a minute).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

#: one process: the model run three times with the engine found first on sys.path; prints the rates
CHILD = r"""
import os, shutil, sys, time
sys.path.insert(0, sys.argv[1])
from cdem_engine.runtime import format_runtime, read_runtime
from cdem_engine.scenarios import scenario_parameters
from cdem_engine.simulation import Simulation
out = sys.argv[2]
runtime = out + ".runtime.txt"
keys = sys.argv[3].split()
with open(runtime, "w") as fh:
    fh.write(format_runtime(scenario_parameters("normal-fault"), "normal-fault"))
rates = []
for _ in range(3):
    shutil.rmtree(out, ignore_errors=True)
    sim = Simulation(read_runtime(runtime, keys), out)
    t0 = time.perf_counter()
    sim.run(progress=False)
    rates.append(sim.steps_run * sim.state.n / (time.perf_counter() - t0) / 1e6)
print(" ".join(f"{r:.3f}" for r in rates[1:]))
"""


MODEL = "total_time=2400 equilibration_time=1600 display_interval=200"
QUICK_MODEL = "width=3 height=1.5 unit_scaling=100 half_radii=false total_time=30 equilibration_time=15 display_interval=2"


def side(tree: str, work: str, model: str = MODEL) -> list[float]:
    env = dict(os.environ, NUMBA_NUM_THREADS="1", PYTHONPATH=tree)
    done = subprocess.run([sys.executable, "-c", CHILD, tree, os.path.join(work, "run"), model], env=env,
                          capture_output=True, text=True, check=True)
    return [float(v) for v in done.stdout.split()]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--against", default="HEAD~1", help="the git revision to compare with (default HEAD~1)")
    ap.add_argument("--rounds", type=int, default=2, help="alternating rounds of both sides")
    ap.add_argument("--quick", action="store_true", help="tiny sizes, seconds: the mode tests/test_benches.py "
                    "runs, so that the bench cannot rot")
    args = ap.parse_args(argv)
    if args.quick:
        args.against = "this-tree"
    with tempfile.TemporaryDirectory(prefix="cdem_rev_") as tmp:
        old = ROOT if args.quick else os.path.join(tmp, "tree")
        if not args.quick:
            subprocess.run(["git", "-C", ROOT, "worktree", "add", "--detach", "-q", old, args.against], check=True)
        try:
            rates = {"old": [], "new": []}
            for _ in range(1 if args.quick else args.rounds):
                for name, tree in (("old", old), ("new", ROOT)):
                    work = os.path.join(tmp, name)
                    os.makedirs(work, exist_ok=True)
                    rates[name] += side(tree, work, QUICK_MODEL if args.quick else MODEL)
        finally:
            if not args.quick:
                subprocess.run(["git", "-C", ROOT, "worktree", "remove", "--force", old], check=False)
    for name, label in (("old", args.against), ("new", "this tree")):
        print(f"{label}: " + " ".join(f"{r:.1f}" for r in rates[name]) + " M element-steps/s")
    print(f"rate_ratio_vs_{args.against}: {statistics.median(rates['new']) / statistics.median(rates['old']):.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
