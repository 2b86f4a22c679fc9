"""The tutorial notebooks of docs/tutorials run from top to bottom (a failing cell fails the suite), and
what they print says what they are about: the numbers are checked against the runs they read."""

from __future__ import annotations

import re

import pytest

from tests.conftest import REPO

NOTEBOOKS = sorted((REPO / "docs" / "tutorials").glob("*.ipynb"))
NUMBER = r"(-?[\d,]+(?:\.\d+)?)"


def _value(text: str) -> float:
    return float(text.replace(",", ""))


def _check_01(out: str) -> None:
    fitted, flagged = map(_value, re.search(rf"{NUMBER} elements fitted, {NUMBER} flagged", out).groups())
    assert fitted > 1000 and 0 <= flagged < 0.1 * fitted
    n, last = re.search(r"(\d+) increments; the last: (\d+) at", out).groups()
    assert int(n) == 13 and int(last) == 12  # the normal-fault sample
    down, up = map(_value, re.search(rf"largest subsidence {NUMBER} m, largest uplift {NUMBER} m", out).groups())
    assert down > 100 and down > up  # a normal fault: the hanging wall sinks


def _check_02(out: str) -> None:
    c, phi, tests = re.search(rf"C = {NUMBER} MPa, phi = {NUMBER} degrees \((\d+) tests\)", out).groups()
    assert int(tests) == 3 and _value(c) >= 0 and 10 < _value(phi) < 50
    angle = _value(re.search(rf"repose angle {NUMBER} ±", out).group(1))
    # the repose sample (cohesionless, contact friction 0.4): a slope steeper than the contact friction
    # angle, atan 0.4 = 21.8°, that still fell (the sample reads 46°)
    assert 21.8 < angle < 60


def _check_03(out: str) -> None:
    assert "0 ['run_stopped.txt']" in out  # the stop: exit 0 and the marker
    stopped = int(re.search(r"(\d+) increments when it stopped", out).group(1))
    assert "0 ['run_complete.txt']" in out  # the resume ran to the end
    total = int(re.search(r"(\d+) increments; the last at", out).group(1))
    assert 3 <= stopped < total


def _check_04(out: str) -> None:
    n, sense, dip, towards = re.search(r"(\d+) faults at the last increment; the largest throw: (\w+), dip (\d+)° "
                                       r"towards ([+-]x)", out).groups()
    assert int(n) >= 1 and sense == "normal" and towards == "+x" and 50 <= int(dip) <= 75  # the sample's 60° fault


def _check_05(out: str) -> None:
    mean, sd, n = re.search(rf"normal-fault dip {NUMBER} ± {NUMBER}° \(95 % interval .*\) over (\d+) members", out).groups()
    assert int(n) == 6 and 55 <= _value(mean) <= 63 and 0.5 <= _value(sd) <= 5  # dips drawn about 60°
    shift, low, high = map(_value, re.search(rf"B - A: dip \+{NUMBER}° \[\+?{NUMBER}, \+?{NUMBER}\], p = [\d.]+: differs",
                                            out).groups())
    assert 3 <= shift <= 10 and low < 6.0 < high  # B was made 6° steeper
    assert re.search(r"C - A: dip .*: does not differ", out)
    assert "3 v 3: two-sided p = 0.10, one-sided p = 0.05" in out


def _check_06(out: str) -> None:
    traces, samples, faults, horizons = map(int, re.search(r"(\d+) traces of (\d+) samples at [\d.]+ m; (\d+) fault\(s\) "
                                                           r"labelled, (\d+) horizons", out).groups())
    assert traces > 500 and samples > 300 and faults >= 1 and horizons >= 20
    assert _value(re.search(rf"horizon pixels' \|amplitude\| is {NUMBER} times", out).group(1)) > 2
    assert "the same as the .npy: True" in out


CHECKS = {"01-read-a-cdem2d-run": _check_01, "02-calibrate-a-material": _check_02,
          "03-watch-a-running-model": _check_03, "04-measure-the-structures": _check_04,
          "05-how-robust-is-my-fault": _check_05, "06-synthetic-seismic": _check_06}


def _printed(nb) -> str:
    return "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs
                     if o.get("output_type") == "stream")


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_tutorial_runs(path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "notebooks are stored without outputs"
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(path.parent)}})
    client.execute()  # raises CellExecutionError, naming the cell, when one fails
    images = sum(1 for c in nb.cells if c.cell_type == "code" for o in c.outputs if "image/png" in o.get("data", {}))
    assert images > 0, "a tutorial shows its figures"
    CHECKS[path.stem](_printed(nb))


def test_there_are_the_six_tutorials():
    assert [p.stem for p in NOTEBOOKS] == list(CHECKS)
