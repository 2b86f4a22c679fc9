"""Engine scale: packing time from a cold cache and the rate per element at 10k, 40k and 130k elements.

The set-up is the normal-fault scenario in cdem's largest box height, 7.5 units of 1000 m with half
radii (25-62.5 m), 7.6, 30.4 and 100 units wide (about 10,000, 40,000 and 131,000 elements; the
last is cdem's largest box). For each: the assembly is packed in a temporary ``CDEM_CACHE_DIR``
(a cold cache, timed), the run is set up, 10 steps warm the kernels, then equilibration: its first
1,000 steps are the set-up's rebound (the pile, cut at the assembly's height, expands; the fastest
elements make the Verlet list be rebuilt almost every step, more often the larger the model, since
one fast element anywhere rebuilds it), timed on their own; after 2,000 more steps, 2,000 steps
are timed as the rate (the run's steady rate, which is most of any run's steps). The rate is
elements × steps / s; the sizes' rates are measured on one machine in one process, side by side (the
sizes advance in turns of 100 steps, so the machine's drift within minutes falls on all of them alike),
and their ratio is what to compare between machines and sessions.

Last lines: ``pack_s_130k: X`` (seconds to pack the largest box) and ``rate_ratio_130k_vs_10k: X``
(the per-element steady rate at 130k over that at 10k; the line before gives the rebound's ratio).

    python bench/engine_scale.py [--steps 2000] [--threads 2] [--quick]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

import cdem_post.shared.threads  # noqa: E402,F401

SIZES = {"10k": 7.6, "40k": 30.4, "130k": 100.0}  # widths (units) at a height of 7.5 units
QUICK_SIZES = {"10k": 2.0, "40k": 3.0, "130k": 4.0}  # --quick: widths at a height of 1.5 units
REBOUND_STEPS = 1000


def set_up(width: float, folder: str, height: float = 7.5):
    """(the run set up ``width`` units wide, packing seconds from the cold cache)."""
    from cdem_engine.runtime import read_runtime
    from cdem_engine.simulation import Simulation

    keys = ["boundary=normal-fault", f"width={width}", f"height={height}", "half_radii=true", "equilibration_time=100",
            "total_time=200", "display_interval=5"]
    sim = Simulation(read_runtime(None, keys), folder)
    t = time.perf_counter()
    sim.initialise(write=False, progress=False)
    pack_s = time.perf_counter() - t
    sim.advance(10, False)  # load the compiled kernels
    return sim, pack_s


def side_by_side(sims: dict, steps: int, chunk: int, timed: bool = True) -> dict[str, float]:
    """Advance every run ``steps`` steps in turns of ``chunk`` steps (each turn the sizes in another order);
    returns each run's element-steps per second over its turns (this shared machine's speed drifts within
    minutes: sizes timed one after the other would compare the machine's moments, not the sizes)."""
    spent = dict.fromkeys(sims, 0.0)
    tags = list(sims)
    for k in range(0, steps, chunk):
        turn = tags if (k // chunk) % 2 == 0 else tags[::-1]
        for tag in turn:
            t = time.perf_counter()
            sims[tag].advance(min(chunk, steps - k), False)
            spent[tag] += time.perf_counter() - t
    return {tag: sims[tag].state.n * steps / spent[tag] for tag in tags} if timed else {}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000, help="steps timed for the steady rate (default 2000)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="tiny sizes, seconds: the mode tests/test_benches.py runs, so that the bench cannot rot")
    args = ap.parse_args()
    from cdem_post.shared.threads import use_threads

    use_threads(args.threads)
    sizes, height, rebound_steps = (QUICK_SIZES, 1.5, 50) if args.quick else (SIZES, 7.5, REBOUND_STEPS)
    steps = 50 if args.quick else args.steps
    chunk = 10 if args.quick else 100
    with tempfile.TemporaryDirectory(prefix="cdem-scale-") as tmp:
        os.environ["CDEM_CACHE_DIR"] = os.path.join(tmp, "cache")  # cold: every size packed here
        sims, pack = {}, {}
        for tag, width in sizes.items():
            sims[tag], pack[tag] = set_up(width, os.path.join(tmp, tag), height)
            print(f"{tag:>5}: {width:g} x {height:g} units, half radii: {sims[tag].state.n:,} elements, packed in "
                  f"{pack[tag]:.1f} s (cold cache)", flush=True)
        rebound = side_by_side(sims, rebound_steps, chunk)
        side_by_side(sims, 2 * rebound_steps, chunk, timed=False)
        rate = side_by_side(sims, steps, chunk)
    for tag in sizes:
        print(f"{tag:>5}: {steps} steps at {rate[tag] / 1e6:.2f} M element-steps/s (the first {rebound_steps}, the "
              f"rebound: {rebound[tag] / 1e6:.2f}); the sizes in turns of {chunk} steps")
    print(f"rebound_rate_ratio_130k_vs_10k: {rebound['130k'] / rebound['10k']:.2f}")
    print(f"pack_s_130k: {pack['130k']:.1f}")
    print(f"rate_ratio_130k_vs_10k: {rate['130k'] / rate['10k']:.2f}")


if __name__ == "__main__":
    main()
