"""``cdem-post import`` from the command line: JSON keys, summaries, exit codes, no tracebacks."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from cdem_post.cli import main
from tests.conftest import write_run


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "cdem_post.cli", *map(str, args)], capture_output=True, text=True)


def test_json_has_exactly_the_documented_keys(small_run, capsys):
    folder, _ = small_run
    assert main(["import", str(folder), "--json"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1
    doc = json.loads(out[0])
    assert set(doc) == {"increments", "elements_first", "elements_last", "columns", "equilibration_increment", "store"}
    assert doc["increments"] == 3 and doc["elements_first"] == 50 and doc["elements_last"] == 60
    assert doc["columns"] == ["x", "y", "radius", "layer"] and doc["equilibration_increment"] == 1
    assert doc["store"].endswith("run.cdemstore")


def test_json_equilibration_null_when_unknown(tmp_path, capsys):
    write_run(tmp_path / "r", counts=(5,))
    assert main(["import", str(tmp_path / "r"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["equilibration_increment"] is None


def test_summary_text(small_run, capsys):
    folder, _ = small_run
    assert main(["import", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "Increments    3" in out and "display_interval" in out and "3 parsed" in out


@pytest.mark.parametrize("make, words", [
    (lambda p: None, "no such file or folder"),
    (lambda p: p.mkdir(), "holds no increment files"),
    (lambda p: (p.mkdir(), (p / "modelresults0.txt").write_text("1 2 3 4\n1 2 x 4\n")), "line 2"),
])
def test_bad_input_exit_2_without_traceback(tmp_path, make, words):
    target = tmp_path / "r"
    make(target)
    proc = run_cli("import", target)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert words in proc.stderr


def test_version_and_help():
    proc = run_cli("--version")
    assert proc.returncode == 0 and "cdem-post" in proc.stdout
    proc = run_cli("import", "--help")
    assert proc.returncode == 0 and "examples:" in proc.stdout


def test_a_console_command_ends_at_once_with_its_code_output_and_exit_handlers(tmp_path):
    """``exit_now`` (the console scripts' end): the exit code, the buffered output and the exit handlers'
    work arrive; a thread still running (not a daemon) is waited for."""
    import subprocess
    import sys

    code = ("import atexit, sys, threading, time\n"
            "from cdem_post.shared.commands import exit_now\n"
            "atexit.register(lambda: print('handler ran', file=sys.stderr))\n"
            "if len(sys.argv) > 1:\n"
            "    threading.Thread(target=lambda: (time.sleep(0.5), open(sys.argv[1], 'w').write('done'))).start()\n"
            "print('buffered', end='')\n"
            "exit_now(3)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert (out.returncode, out.stdout, out.stderr.strip()) == (3, "buffered", "handler ran")
    marker = tmp_path / "thread.txt"
    out = subprocess.run([sys.executable, "-c", code, str(marker)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 3 and marker.read_text() == "done"
