"""The paper's long runs as a user starts them: the wall time of the fold-and-thrust belt and the rate of Fig. 7A.

Runs ``cdem-engine run`` of two scenarios, each in a fresh process with ``--threads 2``, after a
``--summary-only`` run that packs its assembly into the cache and a tiny run that compiles the
kernels (so both sides are timed as a user's second run), and times the whole command:

- ``fold-thrust-belt``: the Fig. 12A set-up without sedimentation (25 x 2.5 units, half radii,
  flexural slip, 1600 s of equilibration and 21,290 s of shortening; 11,969 elements, 1.62 M steps);
- ``normal-fault``: the Fig. 7A set-up (10 x 5 units, half radii; 8,956 elements, 0.56 M steps).

With ``--against REV`` the same runs are made by an earlier revision of the engine (a temporary git
worktree), one after the other with this tree's, so that the ratio of wall times is measured on the
same machine at the same time. Prints each run's wall time and element-steps per second, and last

    ftb_wall_s: the fold-and-thrust belt's wall time (s) with this tree

    python bench/paper_runs.py [--against REV] [--only fold-thrust-belt] [--keep DIR] [--quick]

``--keep DIR``: the run folders are written under DIR and kept (to measure their structures), not in a
temporary folder.

``--quick``: both scenarios shrunk to 3 x 1.5 units at 100 m for 30 s (seconds; the mode
tests/test_benches.py runs, so that the bench cannot rot): its figures mean nothing.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)

from cdem_post.readers.parameters import read_key_values  # noqa: E402
from cdem_post.shared import runfolder  # noqa: E402
SCENARIOS = ("normal-fault", "fold-thrust-belt")
LABELS = {"normal-fault": "Fig. 7A", "fold-thrust-belt": "Fig. 12A (fold-and-thrust belt)"}
QUICK = ["width=3", "height=1.5", "unit_scaling=100", "total_time=30", "equilibration_time=15", "display_interval=2"]


def run(tree: str, scenario: str, work: str, overrides: list[str]) -> tuple[float, float]:
    """Wall time (s) of ``cdem-engine run`` of ``scenario`` with the engine of ``tree``, and its element-steps/s."""
    env = {"PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME", "/tmp"), "PYTHONPATH": tree,
           "CDEM_CACHE_DIR": os.environ.get("CDEM_CACHE_DIR", os.path.join(os.path.expanduser("~"), ".cache", "cdem"))}
    engine = [sys.executable, "-c", "import sys; from cdem_engine.cli import main; sys.exit(main())"]
    runtime = os.path.join(work, f"{scenario}.txt")
    with open(runtime, "w") as fh:
        subprocess.run([*engine, "init", "--scenario", scenario], env=env, stdout=fh, check=True, cwd=work)
    folder = os.path.join(work, scenario)
    args = [*engine, "run", runtime, "--out", folder, "--threads", "2", "--no-progress"]
    for key in overrides:
        args += ["--set", key]
    if overrides != QUICK:  # a timed run: packed (cached) and compiled before it starts, as a user's second run
        packing = [a if a != folder else folder + "_packing" for a in args]
        subprocess.run([*packing, "--summary-only"], env=env, check=True, cwd=work, capture_output=True)
        # a tiny run first: numba compiles (or loads from its cache) every kernel
        warm = [a if a != folder else folder + "_warm" for a in args] + sum((["--set", k] for k in QUICK), [])
        subprocess.run(warm, env=env, check=True, cwd=work, capture_output=True)
    t0 = time.perf_counter()
    done = subprocess.run(args, env=env, cwd=work, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        sys.exit(f"{scenario} failed with {tree}:\n{done.stderr[-3000:]}")
    summary = read_key_values(os.path.join(folder, runfolder.PARAMETERS_FILE))
    return wall, summary["elements"] * summary["steps_total"] / wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--against", help="an earlier git revision run side by side (default: none)")
    ap.add_argument("--only", choices=SCENARIOS, action="append", help="this scenario only (repeatable)")
    ap.add_argument("--keep", metavar="DIR", help="write the run folders under DIR and keep them")
    ap.add_argument("--quick", action="store_true", help="tiny sizes, seconds: the mode tests/test_benches.py "
                    "runs, so that the bench cannot rot")
    args = ap.parse_args(argv)
    scenarios = args.only or list(SCENARIOS)
    overrides = QUICK if args.quick else []
    results: dict[tuple[str, str], tuple[float, float]] = {}
    with tempfile.TemporaryDirectory(prefix="cdem_paper_runs_") as tmp:
        trees = [("this tree", ROOT)]
        if args.against:
            old = os.path.join(tmp, "tree")
            subprocess.run(["git", "-C", ROOT, "worktree", "add", "--detach", "-q", old, args.against], check=True)
            trees.insert(0, (args.against, old))
        try:
            for scenario in scenarios:
                for label, tree in trees:
                    work = os.path.join(args.keep or tmp, label.replace(" ", "_"))
                    os.makedirs(work, exist_ok=True)
                    wall, rate = results[label, scenario] = run(tree, scenario, work, overrides)
                    print(f"{LABELS[scenario]} ({scenario}{', quick' if args.quick else ''}), {label}: "
                          f"{wall:.1f} s wall time, {rate / 1e6:.2f} M element-steps/s (2 threads)", flush=True)
        finally:
            if args.against:
                subprocess.run(["git", "-C", ROOT, "worktree", "remove", "--force", old], check=False)
    if args.against:
        for scenario in scenarios:
            print(f"{scenario}_speedup_vs_{args.against}: "
                  f"{results[args.against, scenario][0] / results['this tree', scenario][0]:.2f}")
    if "normal-fault" in scenarios:
        print(f"fig7a_rate_m_element_steps_per_s: {results['this tree', 'normal-fault'][1] / 1e6:.2f}")
    if "fold-thrust-belt" in scenarios:
        print(f"ftb_wall_s: {results['this tree', 'fold-thrust-belt'][0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
