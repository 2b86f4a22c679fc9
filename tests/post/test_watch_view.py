"""The watcher against a real engine run and a deliberately bad writer; the viewer's widgets."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

import cdem_post
from cdem_post.shared import runfolder
from cdem_post.store import Store
from cdem_post.watch import Watcher
from tests.conftest import make_elements


def store_matches_files(folder):
    st = Store.open(os.path.join(folder, ".cdem", "run.cdemstore"))
    direct = cdem_post.open(folder, use_store=False)
    assert [e["number"] for e in st.entries] == list(direct.numbers)
    for i, inc in enumerate(direct):
        np.testing.assert_array_equal(st.array(i), inc.values)


def test_watch_a_real_engine_run(tmp_path):
    folder = tmp_path / "live"
    env = dict(os.environ, CDEM_CACHE_DIR=str(tmp_path / "cache"))
    args = [sys.executable, "-m", "cdem_engine.cli", "run", "--out", str(folder), "--no-progress",
            *sum((["--set", s] for s in ["width=3", "height=1.5", "unit_scaling=100", "total_time=45",
                                          "equilibration_time=15", "display_interval=2"]), [])]
    proc = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while not folder.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        lines = []
        w = Watcher(str(folder), poll=0.1, on_import=lambda item: lines.append(item))
        w.watch(until_complete=True, timeout=180)
    finally:
        proc.wait(timeout=180)
    assert proc.returncode == 0, proc.stderr.read()
    numbers = [item.number for item in lines if not item.updated]
    assert numbers == sorted(set(numbers)) == list(cdem_post.open(folder, use_store=False).numbers)
    store_matches_files(folder)
    again = cdem_post.import_run(folder, progress=False)
    assert again.parsed == 0  # the watcher kept the store current


def bad_writer(folder, plan, stop):
    """Write increments non-atomically, in pieces, with pauses, a kill and a restart."""
    rows = {k: make_elements(40 + (k >= 4) * 5, seed=1) for k in range(7)}

    def text(k):
        c = rows[k]
        return "".join(f"{a:.6f} {b:.6f} {r:.6f} {int(l)}\n" for a, b, r, l in zip(c["x"] + k, c["y"], c["radius"], c["layer"]))

    for k in range(7):
        body = text(k)
        path = folder / f"modelresults{k}.txt"
        if k == 3:  # killed while writing: half the file, ending in a partial line, for a while
            with open(path, "w") as fh:
                fh.write(body[: len(body) // 2 + 7])
            time.sleep(plan["pause"])
            # the restarted writer rewrites it in full
        with open(path, "w") as fh:
            cut = len(body) // 3
            fh.write(body[:cut])
            fh.flush()
            time.sleep(plan["gap"])
            fh.write(body[cut:])
        if k == 5:  # a restart that rewrites the last finished file (same content, new mtime)
            time.sleep(plan["pause"])
            with open(path, "w") as fh:
                fh.write(body)
        time.sleep(plan["gap"])
    runfolder.write_complete(folder)
    stop.set()


def test_watch_a_bad_writer(tmp_path):
    folder = tmp_path / "bad"
    folder.mkdir()
    lines = []
    stop = threading.Event()
    w = Watcher(str(folder), poll=0.05, settle=0.3, on_import=lambda item: lines.append(item))
    t = threading.Thread(target=bad_writer, args=(folder, {"pause": 0.8, "gap": 0.15}, stop))
    t.start()
    w.watch(until_complete=True, timeout=60)
    t.join()
    new = [item for item in lines if not item.updated]
    assert [item.number for item in new] == list(range(7))  # each once, in order, none skipped
    final = cdem_post.open(folder, use_store=False)
    for item in new:  # never imported half a file
        assert item.rows == len(final[item.number])
    store_matches_files(folder)


@pytest.mark.parametrize("color", ["layer", "displacement"])
def test_watcher_keeps_a_png_of_the_newest_increment(tmp_path, color):
    """The preview of the newest increment, drawn on the figure kept from the previous frame, is the
    picture a fresh figure gives; no partial file is left."""
    from PIL import Image

    from cdem_post.render.figure import PreviewFile, render_png

    folder = tmp_path / "p"
    folder.mkdir()
    png = str(tmp_path / "newest.png")
    w = Watcher(str(folder), after_scan=PreviewFile(png, color))
    cols = make_elements(200, seed=2)

    def write(k, stretch=1.0):  # moved, the model's size unchanged (stretched: taller)
        moved = {**cols, "x": cols["x"] + 70.0 * k, "y": cols["y"] * stretch + 100.0 * k}
        runfolder.write_increment(folder, k, k, float(k), 500.0 * k, moved)

    write(0)
    write(1)
    assert [item.number for item in w.scan()] == [0, 1]
    first = np.asarray(Image.open(png))
    write(2)
    assert [item.number for item in w.scan()] == [2]
    assert set(os.listdir(tmp_path)) == {"p", "newest.png"}
    run = cdem_post.open(folder, use_store=False)
    shown = np.asarray(Image.open(png))
    for k in (1, 2):
        render_png(run, tmp_path / f"r{k}.png", k, color, compress_level=1, layout="fixed")
    assert np.array_equal(first, np.asarray(Image.open(tmp_path / "r1.png")))
    assert np.array_equal(shown, np.asarray(Image.open(tmp_path / "r2.png")))  # the kept figure, as if fresh
    assert not np.array_equal(shown, first)
    assert w.scan() == [] and np.array_equal(np.asarray(Image.open(png)), shown)  # nothing new: unchanged
    write(3, stretch=1.5)  # a taller model gets a taller figure
    assert [item.number for item in w.scan()] == [3]
    assert np.asarray(Image.open(png)).shape[0] > 1.2 * shown.shape[0]


def test_viewer_widgets(tmp_path):
    from cdem_post.view import Viewer

    folder = tmp_path / "v"
    folder.mkdir()
    for k in range(4):
        runfolder.write_increment(folder, k, k, float(k), 10.0 * k, make_elements(30, seed=k))
    run = cdem_post.open(folder)
    v = Viewer(run, follow=True)
    assert v.index == 3 and "increment 3" in v.counter.get_text()
    v.slider.set_val(1)
    assert v.index == 1 and "increment 1" in v.counter.get_text()
    v.toggle_play()
    v.tick()
    assert v.playing and v.index == 2
    v.rewind()
    assert v.index == 0 and not v.playing
    v.radio.set_active(1)
    assert v.color == "displacement" and v.cax.get_visible()
    v.slider.set_val(3)
    runfolder.write_increment(folder, 4, 4, 4.0, 40.0, make_elements(30, seed=4))
    v.tick()  # follows the live run to the new increment
    assert v.slider.valmax == 4 and v.index == 4
    # zoom is kept while stepping
    v.ax.set_xlim(1000, 2000)
    v.slider.set_val(2)
    assert v.ax.get_xlim() == (1000, 2000)
