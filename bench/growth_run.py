"""The cost of sedimentation and erosion: the growth fold-and-thrust-belt sample, with and without.

Runs sample_runs/growth-fold-thrust-belt.txt three ways in temporary folders — as is
(sedimentation), without sedimentation, and without sedimentation but with erosion above the
initial top — and prints each one's wall time, steps, and element-steps per second (elements
averaged over the increments), so the cost of the processes is visible.

    python bench/growth_run.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np  # noqa: E402

import cdem_post  # noqa: E402
from cdem_engine.runtime import read_runtime  # noqa: E402
from cdem_engine.simulation import Simulation  # noqa: E402

RUNTIME = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "sample_runs",
                       "growth-fold-thrust-belt.txt")


def one(label: str, overrides: list[str], work: str) -> float:
    folder = os.path.join(work, label.replace(" ", "_"))
    # the base-friction test the sample's runtime asks for is not the processes' cost: left out
    sim = Simulation(read_runtime(RUNTIME, overrides + ["measure_base_friction=false"]), folder)
    t = time.perf_counter()
    sim.run(progress=False)
    wall = time.perf_counter() - t
    run = cdem_post.open(folder, use_store=False)
    mean_elements = float(np.mean([inc.present.sum() for inc in run]))
    rate = mean_elements * sim.steps_run / wall
    print(f"{label:<34} {wall:6.1f} s wall, {sim.steps_run:,} steps, {mean_elements:,.0f} elements on average, "
          f"{rate / 1e6:5.2f} M element-steps/s", flush=True)
    return rate


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny sizes, seconds: the mode tests/test_benches.py runs, so that the bench cannot rot")
    args = ap.parse_args(argv)
    # quick: a 4-unit-wide belt to its first sedimentation event (display interval 30 m x 30)
    size = ["width=4", "total_time=1400"] if args.quick else []
    work = tempfile.mkdtemp(prefix="cdem-growth-bench-")
    try:
        one("warm-up (compile, assembly cache)", size + ["total_time=500", "sedimentation=false"], work)
        with_sed = one("growth FTB (sedimentation)", size, work)
        without = one("same, no sedimentation", size + ["sedimentation=false"], work)
        one("same, erosion above 1500 m", size + ["sedimentation=false", "erosion_base_level=1500"], work)
        print(f"sedimentation_cost_percent: {100 * (1 - with_sed / without):.0f}")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
