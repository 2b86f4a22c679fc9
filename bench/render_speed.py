"""Render speed: our renderer vs a matplotlib PatchCollection of Circle patches; watch latency.

Frames per second, building and drawing one frame (a 10 x 5 in figure at 100 dpi, Agg) of a
packing of 10,000 and 60,000 elements coloured by layer, for

- ours: cdem_post.render.elements.draw_elements (true-size disks painted into the pixels, numba),
- the usual way: a PatchCollection of matplotlib.patches.Circle.

Then the watch latency at 60,000 elements: a writer renames a finished increment into a watched
folder (native events); the time until it is imported into the store and the newest-increment PNG
is rendered. Last lines: ``speedup_vs_patchcollection: X`` at 60,000 elements (medians of 3 frames
against 2) and ``watch_latency_s: X`` (median of 3 increments).

    python bench/render_speed.py [--quick]     (--quick: 2,000 elements, one watched increment)
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import threading
import time

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import cdem_post  # noqa: E402
from cdem_post.shared import runfolder  # noqa: E402
from cdem_post.render import elements as el  # noqa: E402
from cdem_post.render.figure import PreviewFile  # noqa: E402
from cdem_post.watch import Watcher  # noqa: E402


def packing(n: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    aspect = 2.0
    side = int(np.sqrt(n / aspect))
    gx, gy = np.meshgrid(np.arange(int(n / side) + 1), np.arange(side))
    x = (gx.ravel()[:n] + rng.uniform(-0.1, 0.1, n)) * 100.0
    y = (gy.ravel()[:n] + rng.uniform(-0.1, 0.1, n)) * 100.0
    r = rng.choice([30.0, 40.0, 45.0, 50.0], n)
    layer = np.clip((y / y.max() * 24).astype(int) + 1, 1, 24)
    return {"x": x, "y": y, "radius": r, "layer": layer}


def frame_ours(inc, colours) -> None:
    fig = Figure(figsize=(10, 5), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    el.draw_elements(ax, inc, colours)
    el.frame_limits(ax, inc)
    canvas.draw()


def frame_patches(inc, colours) -> None:
    fig = Figure(figsize=(10, 5), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    patches = [Circle((a, b), r) for a, b, r in zip(inc.x, inc.y, inc.radius)]
    ax.add_collection(PatchCollection(patches, facecolors=colours, edgecolors="none"))
    el.frame_limits(ax, inc)
    canvas.draw()


def fps(fn, inc, colours, repeat=3) -> float:
    fn(inc, colours)  # warm
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn(inc, colours)
        times.append(time.perf_counter() - t)
    return 1.0 / float(np.median(times))


def watch_latency(n: int, repeats: int = 3) -> list[float]:
    work = tempfile.mkdtemp(prefix="cdem-watch-bench-")
    try:
        folder = os.path.join(work, "run")
        os.makedirs(folder)
        cols = packing(n)
        png = os.path.join(work, "newest.png")
        done = {}
        w = Watcher(folder, after_scan=PreviewFile(png))
        runfolder.write_increment(folder, 0, 0, 0.0, 0.0, cols)
        w.scan()  # warm: the reader, the store and the renderer

        original = w.scan

        def timed_scan():
            items = original()
            for item in items:
                done[item.number] = time.perf_counter()
            return items

        w.scan = timed_scan
        thread = threading.Thread(target=w.watch, kwargs={"timeout": 60})
        thread.start()
        time.sleep(0.5)
        latencies = []
        for k in range(1, repeats + 1):
            data = runfolder.format_increment(k, k, float(k), float(k), {**cols, "x": cols["x"] + k})
            tmp = os.path.join(folder, f".modelresults{k}.txt.tmp")
            with open(tmp, "wb") as fh:
                fh.write(data)
            t0 = time.perf_counter()
            os.replace(tmp, os.path.join(folder, f"modelresults{k}.txt"))
            while k not in done and time.perf_counter() - t0 < 30:
                time.sleep(0.002)
            latencies.append(done.get(k, np.inf) - t0)
            time.sleep(0.3)
        w.stop()
        thread.join()
        return latencies
    finally:
        shutil.rmtree(work, ignore_errors=True)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny sizes, seconds: the mode tests/test_benches.py runs, so "
                    "that the bench cannot rot")
    args = ap.parse_args(argv)
    sizes, watched = ((2000,), 2000) if args.quick else ((10_000, 60_000), 60_000)
    ratio = None
    for n in sizes:
        cols = packing(n)
        inc = cdem_post.from_arrays([cols])[0]
        colours = el.layer_colors(inc)
        ours = fps(frame_ours, inc, colours)
        theirs = fps(frame_patches, inc, colours, repeat=2)
        ratio = ours / theirs
        print(f"{n:>6,} elements: ours {ours:6.2f} frames/s, PatchCollection of Circles {theirs:6.2f} frames/s, "
              f"ratio {ratio:.1f}", flush=True)
    lat = watch_latency(watched, repeats=1 if args.quick else 3)
    print(f"watch latency at {watched:,} elements (rename -> imported into the store and PNG rendered): "
          f"{', '.join(f'{v:.2f}' for v in lat)} s (worst {max(lat):.2f} s)")
    print(f"speedup_vs_patchcollection: {ratio:.1f}")
    print(f"watch_latency_s: {float(np.median(lat)):.2f}")


if __name__ == "__main__":
    main()
