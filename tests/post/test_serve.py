"""``cdem-post serve`` in a real browser (Debian's Chromium driven by Playwright), and over HTTP."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

import cdem_post
from cdem_engine import writers

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
BROWSER_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                "--disable-sync", "--no-first-run", "--disable-quic"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def http(url: str, method: str = "GET"):
    req = urllib.request.Request(url, method=method, data=b"" if method == "POST" else None)
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


class Server:
    """``cdem-post serve`` in a subprocess."""

    def __init__(self, *paths, host="127.0.0.1", token=None, poll=0.3, backend="webgl"):
        self.port = free_port()
        self.host = host
        cmd = [sys.executable, "-c", "import sys; from cdem_post.cli import main; sys.exit(main())", "serve",
               *map(str, paths), "--host", host, "--port", str(self.port), "--poll", str(poll), "--backend", backend]
        if token:
            cmd += ["--token", token]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.base = f"http://127.0.0.1:{self.port}"
        self.query = f"?token={token}" if token else ""
        deadline = time.time() + 60
        while time.time() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"serve exited: {self.proc.stdout.read()}")
            try:
                code, _ = http(self.base + "/api/runs" + self.query)
                if code == 200:
                    return
            except OSError:
                pass
            time.sleep(0.2)
        raise RuntimeError("serve did not start")

    def runs(self) -> list[dict]:
        return json.loads(http(self.base + "/api/runs" + self.query)[1])

    def close(self):
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


@pytest.fixture
def served(tmp_path):
    root = tmp_path / "runs"
    root.mkdir()
    shutil.copytree(ROOT / "sample_runs" / "normal-fault", root / "normal-fault",
                    ignore=shutil.ignore_patterns(".cdem"))
    shutil.copytree(ROOT / "sample_runs" / "reverse-fault", root / "reverse-fault",
                    ignore=shutil.ignore_patterns(".cdem"))
    server = Server(root)
    yield server, root
    server.close()


@pytest.fixture
def browser():
    if CHROMIUM is None:
        pytest.skip("Chromium is not installed (.ci/run installs Debian's package)")
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=BROWSER_ARGS)
        yield b
        b.close()


DRAWN = "(k) => { const d = window.Bokeh && Bokeh.documents[0]; const s = d && d.get_model_by_name('elements-' + k); " \
        "return s ? s.data.x.length : -1 }"
COUNTER = "() => { const d = window.Bokeh && Bokeh.documents[0]; const c = d && d.get_model_by_name('counter'); " \
          "return c ? c.text : '' }"


def open_page(browser, server):
    page = browser.new_page(viewport={"width": 1500, "height": 1100})
    page.goto(server.base + "/" + server.query)
    page.wait_for_function(f"() => ({DRAWN})(0) > 0", timeout=60_000)  # generous: CI shares 2 cores
    return page


def select_rows(page, *names):
    for k, name in enumerate(names):
        page.get_by_text(name, exact=True).first.click(modifiers=["Control"] if k else [])


def test_page_lists_the_runs_and_draws_every_element(served, browser):
    server, root = served
    page = open_page(browser, server)
    assert page.get_by_text("normal-fault", exact=True).count() >= 1
    assert page.get_by_text("reverse-fault", exact=True).count() >= 1
    select_rows(page, "normal-fault")
    page.wait_for_function(f"() => ({COUNTER})().includes('normal-fault')", timeout=10_000)
    last = cdem_post.open(root / "normal-fault")[-1]
    page.wait_for_function(f"() => ({DRAWN})(0) == {int(last.present.sum())}", timeout=10_000)
    assert f"increment {last.number}" in page.evaluate(COUNTER)


def test_a_new_increment_shows_within_3_seconds(served, browser):
    server, root = served
    page = open_page(browser, server)
    select_rows(page, "normal-fault")
    folder = root / "normal-fault"
    run = cdem_post.open(folder)
    last = run[-1]
    page.wait_for_function(f"() => ({COUNTER})().includes('increment {last.number}')", timeout=10_000)
    cols = {"x": np.asarray(last.x) + 5.0, "y": np.asarray(last.y), "radius": np.asarray(last.radius),
            "layer": np.asarray(last.layer)}
    t0 = time.perf_counter()
    writers.write_increment(folder, last.number + 1, int(last.step) + 100, float(last.time) + 10.0,
                            float(last.displacement) + 100.0, cols)
    page.wait_for_function(f"() => ({COUNTER})().includes('increment {last.number + 1}')", timeout=3_000)
    assert time.perf_counter() - t0 < 3.0
    assert page.evaluate(f"({DRAWN})(0)") == int(last.present.sum())


def test_stop_button_stops_a_real_engine_run_and_resume_finishes_it(tmp_path, browser):
    root = tmp_path / "runs"
    root.mkdir()
    folder = root / "live"
    sets = ["width=3", "height=1.5", "unit_scaling=100", "total_time=6000", "equilibration_time=15",
            "display_interval=5", "cohesion=2e7"]
    engine = [sys.executable, "-c", "import sys; from cdem_engine.cli import main; sys.exit(main())", "run",
              "--out", str(folder), "--no-progress", "--threads", "1", *sum((["--set", s] for s in sets), [])]
    # one engine thread: the other core serves the page and runs the browser (CI has two)
    proc = subprocess.Popen(engine, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    server = Server(root)
    try:
        deadline = time.time() + 180  # the engine may compile its kernels first (a cold numba cache)
        while time.time() < deadline and not any(r["name"] == "live" and r["increments"] >= 3 for r in server.runs()):
            assert proc.poll() is None, proc.stdout.read()
            time.sleep(0.2)
        assert any(r["name"] == "live" and r["increments"] >= 3 for r in server.runs()), "the engine wrote no increments"
        page = open_page(browser, server)
        select_rows(page, "live")
        stop = page.get_by_role("button", name="stop run")
        stop.wait_for(state="visible")
        page.wait_for_function("() => !Bokeh.documents[0].get_model_by_name('stop').disabled", timeout=10_000)
        stop.click()
        rc = proc.wait(60)
        out = proc.stdout.read()
        assert rc == 0, out
        assert (folder / "run_stopped.txt").exists() and not (folder / "run_complete.txt").exists(), out
        page.wait_for_function("() => Bokeh.documents[0].get_model_by_name('runs').data.status[0] == 'stopped'",
                               timeout=10_000)  # the page's run list shows it
        assert [r["status"] for r in server.runs() if r["name"] == "live"] == ["stopped"]
    finally:
        if proc.poll() is None:
            proc.kill()
        server.close()
    resumed = subprocess.run(engine + ["--resume"], capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    assert (folder / "run_complete.txt").exists() and not (folder / "run_stopped.txt").exists()


def test_compare_view_draws_two_runs_side_by_side(served, browser, tmp_path):
    server, root = served
    page = open_page(browser, server)
    select_rows(page, "normal-fault", "reverse-fault")
    page.wait_for_function(f"() => ({DRAWN})(1) > 0", timeout=10_000)
    counts = [int(cdem_post.open(root / n)[-1].present.sum()) for n in ("normal-fault", "reverse-fault")]
    assert [page.evaluate(f"({DRAWN})({k})") for k in (0, 1)] == counts
    shot = tmp_path / "compare.png"
    page.screenshot(path=str(shot), full_page=True)
    assert shot.stat().st_size > 10_000


def test_api_lists_runs_and_stops_only_served_running_ones(served):
    server, root = served
    runs = {r["name"]: r for r in server.runs()}
    assert set(runs) == {"normal-fault", "reverse-fault"}
    nf = runs["normal-fault"]
    assert nf["status"] == "complete" and nf["path"] == str(root / "normal-fault")
    assert nf["increments"] == len(cdem_post.open(root / "normal-fault"))
    assert nf["elements_last"] > 0 and nf["displacement_last"] > 0
    assert http(server.base + "/api/runs/normal-fault/stop", "POST")[0] == 409  # complete: nothing to stop
    for bad in ("/api/runs/../x", "/api/runs/..%2Fnormal-fault", "/api/runs/nope", "/api/runs/%2E%2E/stop",
                "/api/nothing"):
        assert http(server.base + bad)[0] == 404, bad
    assert not (root / "normal-fault" / "stop_requested.txt").exists()


def test_a_bad_folder_is_an_error_row_and_the_server_keeps_going(tmp_path):
    root = tmp_path / "runs"
    (root / "empty").mkdir(parents=True)
    broken = root / "broken"
    broken.mkdir()
    (broken / "modelresults0.txt").write_text("# increment 0 step 0 time 0 displacement 0 elements 2\n1 2 3\n")
    server = Server(root)
    try:
        rows = {r["name"]: r for r in server.runs()}
        deadline = time.time() + 15  # an unparseable file is an error once it has stopped changing
        while time.time() < deadline and rows["broken"]["status"] != "error":
            time.sleep(0.3)
            rows = {r["name"]: r for r in server.runs()}
        assert rows["broken"]["status"] == "error" and "modelresults0.txt" in rows["broken"]["error"]
        shutil.copytree(ROOT / "sample_runs" / "normal-fault", root / "late", ignore=shutil.ignore_patterns(".cdem"))
        deadline = time.time() + 10
        while time.time() < deadline and "late" not in {r["name"] for r in server.runs()}:
            time.sleep(0.2)
        assert {r["name"]: r["status"] for r in server.runs()}["late"] == "complete"
        assert server.proc.poll() is None
    finally:
        server.close()


def test_an_empty_folder_row_gives_way_to_the_runs_that_appear_in_it(tmp_path):
    """Serving a folder before any run exists in it: its error row goes once a run appears (and comes
    back when the run is deleted), so the page's first row is a run."""
    from cdem_post.serve.registry import Registry

    root = tmp_path / "runs"
    root.mkdir()
    reg = Registry([str(root)], settle=0.0)
    reg.update()
    assert [(r.name, r.status) for r in reg.snapshot()] == [("runs", "error")]
    shutil.copytree(ROOT / "sample_runs" / "normal-fault", root / "late", ignore=shutil.ignore_patterns(".cdem"))
    reg.update()
    assert [(r.name, r.status) for r in reg.snapshot()] == [("late", "complete")]
    shutil.rmtree(root / "late")
    reg.update()
    assert [(r.name, r.status) for r in reg.snapshot()] == [("runs", "error")]


def test_a_page_opened_before_a_run_exists_draws_it_when_it_comes(tmp_path, browser):
    """The engine may create its folder only after the server started (a cold numba cache)."""
    root = tmp_path / "runs"
    root.mkdir()
    server = Server(root)
    try:
        page = browser.new_page(viewport={"width": 1500, "height": 1100})
        page.goto(server.base + "/" + server.query)
        shutil.copytree(ROOT / "sample_runs" / "normal-fault", root / "late", ignore=shutil.ignore_patterns(".cdem"))
        last = cdem_post.open(root / "late", use_store=False)[-1]
        page.wait_for_function(f"() => ({DRAWN})(0) == {int(last.present.sum())}", timeout=30_000)
        assert [r["name"] for r in server.runs()] == ["late"]
    finally:
        server.close()


def test_other_hosts_need_the_token(tmp_path):
    root = tmp_path / "runs"
    shutil.copytree(ROOT / "sample_runs" / "normal-fault", root / "nf", ignore=shutil.ignore_patterns(".cdem"))
    server = Server(root, host="0.0.0.0", token="s3cret-token")
    try:
        for path in ("/", "/api/runs", "/api/runs/nf", "/static/js/bokeh.min.js"):
            assert http(server.base + path)[0] == 403, path
            assert http(server.base + path + "?token=wrong")[0] == 403, path
        assert http(server.base + "/api/runs/nf/stop", "POST")[0] == 403
        assert http(server.base + "/api/runs?token=s3cret-token")[0] == 200
        assert http(server.base + "/?token=s3cret-token")[0] == 200
        assert http(server.base + "/api/runs/../x?token=s3cret-token")[0] == 404
    finally:
        server.close()


def test_serve_refuses_another_host_without_a_token_in_the_api(tmp_path):
    from cdem_post.errors import CdemInputError
    from cdem_post.serve import make_server

    with pytest.raises(CdemInputError, match="token"):
        make_server([str(tmp_path)], host="0.0.0.0", port=free_port())
