"""How fast the structure analysis measures a run (issue targets: one 100,000-element increment in
<= 1.5 s, the 62 increments of sample_runs/growth-fold-thrust-belt in <= 5 s, on 2 cores; issue 32).

The 100,000-element increment is cdem2D's real fold-and-thrust belt FTB.txt (42,409 elements, from
../shared/data) laid side by side with itself until it has 100,000 elements: real deformation
(thrusts, a weak substrate, marker bands), at the size asked for. Each figure is the median of
``--repeat`` runs after one warm-up (numba and skan compile on first use; their caches are warm in a
long-lived process such as a notebook or ``cdem-post serve``, and a first call in a fresh process
pays about 3 s more, printed as ``*_first_call_s``).

    python bench/structure_speed.py [--ftb ../shared/data/FTB.txt] [--repeat 3] [--quick]

Last lines: ``structure_s_100k: S`` and ``structure_s_growth_ftb: S``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

import cdem_post  # noqa: E402
from cdem_post.analysis.structures import structure  # noqa: E402

TARGET_ELEMENTS = 100_000


def tiled_ftb(path: str, n: int = TARGET_ELEMENTS):
    """FTB.txt repeated along x (each copy shifted by the table's width) until it has ``n`` elements;
    a run of two increments (reference, deformed)."""
    layer, x0, y0, ux, uy, r = np.loadtxt(path).T
    width = float(x0.max() - x0.min()) + 2 * float(r.max())
    copies, parts = 0, []
    while sum(p.size for p in parts) < n:
        parts.append(np.arange(layer.size))
        copies += 1
    keep = np.concatenate([k + i * layer.size for i, k in enumerate(parts)])[:n]
    tile = keep // layer.size
    k = keep % layer.size
    shift = tile * width
    ref = {"x": x0[k] + shift, "y": y0[k], "radius": r[k], "layer": layer[k]}
    cur = {"x": x0[k] + ux[k] + shift, "y": y0[k] + uy[k], "radius": r[k], "layer": layer[k]}
    return cdem_post.from_arrays([ref, cur], {"max_radius_m": float(r.max())})


def timed(fn, repeat: int):
    first = time.perf_counter()
    out = fn()
    first = time.perf_counter() - first
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), first, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ftb", default=os.path.join(HERE, "..", "..", "shared", "data", "FTB.txt"))
    ap.add_argument("--growth", default=os.path.join(HERE, "..", "sample_runs", "growth-fold-thrust-belt"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="FTB.txt untiled, the growth belt's first 6 increments, one "
                    "repeat: the mode tests/test_benches.py runs, so that the bench cannot rot")
    args = ap.parse_args(argv)
    increments = "0:6" if args.quick else "all"
    if args.quick:
        args.repeat = 1
    if args.quick and not os.path.exists(args.ftb):  # a clone without ../shared: the growth belt's last increment
        g = cdem_post.open(args.growth)
        big = cdem_post.from_arrays([dict(zip(("x", "y", "radius", "layer"), g[k].arrays[:4])) for k in (1, -1)],
                                    {"max_radius_m": float(g[-1].radius.max())})
    elif not os.path.exists(args.ftb):
        print(f"FTB.txt not found at {args.ftb}: give --ftb", file=sys.stderr)
        return 2
    else:
        big = tiled_ftb(args.ftb, 1 if args.quick else TARGET_ELEMENTS)
    t_big, first_big, res = timed(lambda: structure(big, 1, progress=False), args.repeat)
    print(f"{'FTB.txt' if args.quick else '100k'} increment: {len(big[1]):,} elements, {len(res.faults)} faults, "
          f"{res.horizons.groupby('horizon').ngroups} horizons")
    growth = cdem_post.open(args.growth)
    t_growth, first_growth, res = timed(lambda: structure(growth, increments, progress=False), args.repeat)
    print(f"growth fold-and-thrust belt: {increments} of {len(growth)} increments, {len(res.fault_history)} faults tracked")
    print(f"structure_s_100k_first_call_s: {first_big:.2f}")
    print(f"structure_s_growth_ftb_first_call_s: {first_growth:.2f}")
    print(f"structure_s_100k: {t_big:.2f}   (target <= 1.5 s, issue 32)")
    print(f"structure_s_growth_ftb: {t_growth:.2f}   (target <= 5 s, issue 32)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
