"""Sweep scaling: eight small runs sequentially in one process vs the same eight on Dask.

The runs: the default set-up (10 x 5 km, 1,900 elements) for 2,000 s of model time (71,000
steps), eight frictions. Sequentially, one after the other in this process, one numba thread
each; then through a Dask LocalCluster of two single-threaded worker processes (both cores), the
cluster's start-up included. Prints both wall times and the scheduling overhead per run (Dask's
wall time beyond the ideal sequential / 2, divided by the runs). Last line:
``sweep_speedup: X`` (sequential / Dask).

    python bench/sweep_scaling.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from cdem_engine.sweep import Sweep, Variant, run_one, run_sweep  # noqa: E402

SETTINGS = ["total_time=2000", "equilibration_time=200", "display_interval=100"]
FRICTIONS = [0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny sizes, seconds: the mode tests/test_benches.py runs, so that the bench cannot rot")
    args = ap.parse_args(argv)
    settings, frictions = SETTINGS, FRICTIONS
    warm_settings = ["total_time=30", "equilibration_time=10", "display_interval=5"]
    if args.quick:  # two tiny runs, warmed by a third
        settings = ["width=3", "height=1.5", "unit_scaling=100", "total_time=30", "equilibration_time=15",
                    "display_interval=2"]
        frictions, warm_settings = FRICTIONS[:2], settings
    work = tempfile.mkdtemp(prefix="cdem-sweep-bench-")
    try:
        variants = [Variant(f"mu{f}", {"friction": str(f)}, tuple(settings + [f"friction={f}"])) for f in frictions]
        sweep = Sweep(base=None, variants=variants, varied_keys=["friction"])
        # the packed assembly of the runs' box, and numba's cache
        warm = run_one(None, tuple(warm_settings), os.path.join(work, "warm"), 1)
        assert warm["status"] == "done", warm
        t = time.perf_counter()
        seq = [run_one(None, v.settings, os.path.join(work, "seq", v.name), 1) for v in variants]
        t_seq = time.perf_counter() - t
        assert all(r["status"] == "done" for r in seq), seq
        t = time.perf_counter()
        table = run_sweep(sweep, os.path.join(work, "dask"), workers=2, threads_per_run=1, progress=False)
        t_dask = time.perf_counter() - t
        assert list(table["status"]) == ["done"] * len(variants), table
        n = len(variants)
        print(f"{n} runs sequentially (1 thread each): {t_seq:.1f} s ({t_seq / n:.2f} s a run)")
        print(f"{n} runs on a Dask LocalCluster of 2 workers (start-up included): {t_dask:.1f} s")
        print(f"scheduling overhead per run: {(t_dask - t_seq / 2) / n:.2f} s")
        print(f"sweep_speedup: {t_seq / t_dask:.2f}")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
