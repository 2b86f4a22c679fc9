"""Import speed: our import vs pandas.read_csv (C engine) vs a raw read, on the same files.

Writes a folder of 100 increments x 50,000 elements (cdem-engine's format, ~1.8 MB each) into a
temporary folder, then in one run prints MB/s for

- a raw read of the same bytes (the ceiling),
- pandas.read_csv with its C engine, given the layout (single-space separator, '#' comments),
- our full import (tolerant parse + writing the store),

then the store's reopen time against parsing and the store's size against the text's (positions move
every increment, radius and layer stay, as in a run without growth or erosion: the store keeps each
unchanged column once). Last lines: ``store_ratio: X`` (store bytes / text bytes) and
``speedup_vs_pandas: X`` (ours/pandas).

    python bench/import_speed.py [--increments 100] [--elements 50000]
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time

import numpy as np
import pandas as pd

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import cdem_post  # noqa: E402
from cdem_post.shared import runfolder  # noqa: E402  (the bench writes folders as the engine does)


def make_folder(folder: str, increments: int, elements: int) -> list[str]:
    rng = np.random.default_rng(0)
    cols = {"x": rng.uniform(0, 10_000, elements), "y": rng.uniform(0, 5_000, elements),
            "radius": rng.choice([50.0, 75.0, 100.0, 125.0], elements), "layer": rng.integers(0, 25, elements)}
    paths = []
    for k in range(increments):
        cols["x"] = cols["x"] + rng.normal(0, 1, elements)
        cols["y"] = cols["y"] + rng.normal(0, 1, elements)
        paths.append(runfolder.write_increment(folder, k, k * 100, k * 1.0, k * 10.0, cols))
    return paths


def best_of(fn, repeat=3):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--increments", type=int, default=100)
    ap.add_argument("--elements", type=int, default=50_000)
    ap.add_argument("--quick", action="store_true", help="tiny sizes, seconds: the mode tests/test_benches.py runs, so "
                    "that the bench cannot rot")
    args = ap.parse_args()
    if args.quick:
        args.increments, args.elements = 3, 2000
    work = tempfile.mkdtemp(prefix="cdem-import-bench-")
    try:
        folder = os.path.join(work, "run")
        os.makedirs(folder)
        paths = make_folder(folder, args.increments, args.elements)
        mb = sum(os.path.getsize(p) for p in paths) / 1e6
        print(f"folder: {args.increments} increments x {args.elements:,} elements, {mb:.1f} MB")

        # warm the page cache and numba's compiled kernels on a small file
        for p in paths:
            with open(p, "rb") as fh:
                fh.read()
        small = os.path.join(work, "small")
        os.makedirs(small)
        shutil.copy(paths[0], small)
        cdem_post.import_run(small, progress=False)

        def raw():
            for p in paths:
                with open(p, "rb") as fh:
                    fh.read()

        def pandas_c():
            for p in paths:
                pd.read_csv(p, sep=" ", comment="#", header=None, engine="c").to_numpy(np.float64)

        store = os.path.join(work, "bench.cdemstore")

        def ours():
            if os.path.exists(store):
                os.unlink(store)
            cdem_post.import_run(folder, store=store, progress=False)

        t_raw = best_of(raw)
        t_pd = best_of(pandas_c)
        t_ours = best_of(ours)

        def reopen():
            run = cdem_post.open(folder, store=store)
            assert run.stored == len(run)
            for inc in run:
                float(inc.x[-1])

        def reopen_all_data():
            run = cdem_post.open(folder, store=store)
            return sum(float(np.sum(a)) for inc in run for a in inc.arrays)  # every value of every column

        t_reopen = best_of(reopen)
        t_reopen_data = best_of(reopen_all_data)
        print(f"raw read:            {mb / t_raw:9.1f} MB/s  ({t_raw:.3f} s)")
        print(f"pandas.read_csv (C): {mb / t_pd:9.1f} MB/s  ({t_pd:.3f} s)")
        print(f"cdem-post import:    {mb / t_ours:9.1f} MB/s  ({t_ours:.3f} s, parse + store write)")
        print(f"store reopen:        {t_reopen * 1e3:9.2f} ms  ({t_ours / t_reopen:.0f}x faster than importing)")
        print(f"reopen + read every value: {t_reopen_data:.3f} s ({t_ours / t_reopen_data:.1f}x faster than importing)")
        ratio = os.path.getsize(store) / (mb * 1e6)
        print(f"store: {os.path.getsize(store) / 1e6:.1f} MB for {mb:.1f} MB of text")
        print(f"store_ratio: {ratio:.2f}")
        print(f"speedup_vs_pandas: {t_pd / t_ours:.2f}")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
