"""Browser latency of ``cdem-post serve``: an increment's rename until the page shows it.

A run folder of 60,000 elements (cdem-engine's format, positions moving by a metre per increment)
is served (``--poll 0.25``); Debian's Chromium, driven by Playwright, opens the page; then, five
times, a new increment is written atomically (temporary file + rename) and we time until the page's
counter names it with every element drawn (the browser's own Bokeh document is asked), once with the
page drawing by WebGL (the default) and once by the 2-D canvas (``--backend canvas``). This browser has
no GPU, so its WebGL is software-emulated. Prints each latency and the medians; the last line,
``serve_latency_s: X``, is the faster backend's (target ≤ 1 s).

    python bench/serve_latency.py [--elements 60000] [--repeat 5]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

from cdem_post.shared import runfolder  # noqa: E402  (writes the folder as the engine does)
from tests.post.test_serve import BROWSER_ARGS, CHROMIUM, COUNTER, DRAWN, Server  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--elements", type=int, default=60_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="tiny sizes, seconds: the mode tests/test_benches.py runs, so "
                    "that the bench cannot rot")
    args = ap.parse_args()
    if args.quick:
        args.elements, args.repeat = 2000, 1
    if CHROMIUM is None:
        sys.exit("needs Chromium (apt-get install chromium) and playwright (pip install playwright)")
    from playwright.sync_api import sync_playwright

    work = tempfile.mkdtemp(prefix="cdem-serve-bench-")
    folder = os.path.join(work, "runs", "big")
    os.makedirs(folder)
    rng = np.random.default_rng(0)
    n = args.elements
    cols = {"x": rng.uniform(0, 50_000, n), "y": rng.uniform(0, 7_500, n),
            "radius": rng.choice([12.5, 18.75, 25.0, 31.25], n), "layer": rng.integers(1, 25, n)}
    for k in range(2):
        runfolder.write_increment(folder, k, k * 100, k * 1.0, k * 10.0, cols)
    medians = {}
    k = 2
    for backend in ("webgl",) if args.quick else ("webgl", "canvas"):
        server = Server(os.path.dirname(folder), poll=0.25, backend=backend)
        latencies = []
        try:
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=CHROMIUM, args=BROWSER_ARGS)
                page = browser.new_page(viewport={"width": 1500, "height": 1000})
                page.goto(server.base + "/")
                page.wait_for_function(f"() => ({DRAWN})(0) == {n}", timeout=120_000)
                for _ in range(args.repeat):
                    cols["x"] = cols["x"] + 1.0
                    t0 = time.perf_counter()
                    runfolder.write_increment(folder, k, k * 100, k * 1.0, k * 10.0, cols)  # temp file + rename
                    page.wait_for_function(f"() => ({COUNTER})().includes('increment {k} ') && ({DRAWN})(0) == {n}",
                                           polling=10, timeout=30_000)
                    latencies.append(time.perf_counter() - t0)
                    print(f"{backend}: increment {k} shown {latencies[-1]:.3f} s after its rename", flush=True)
                    k += 1
                    time.sleep(0.5)
                browser.close()
        finally:
            server.close()
        medians[backend] = statistics.median(latencies)
    shutil.rmtree(work, ignore_errors=True)
    print(f"{n:,} elements, {args.repeat} increments per backend; median: "
          + ", ".join(f"{b} {m:.3f} s" for b, m in medians.items()))
    print(f"serve_latency_s: {min(medians.values()):.3f}")


if __name__ == "__main__":
    main()
