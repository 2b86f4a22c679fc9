"""Element identity across increments: growth, absence, shrinking rows."""

from __future__ import annotations

import numpy as np
import pytest

import cdem_post
from cdem_post.errors import IdentityError
from cdem_post.shared import runfolder
from tests.conftest import make_elements, round6, write_run


def test_growth_is_appended_and_pairs(tmp_path):
    folder = tmp_path / "run"
    write_run(folder, counts=(30, 30, 40))
    run = cdem_post.open(folder)
    run.check_pair(0, 2)
    assert len(run[0]) == 30 and len(run[2]) == 40


def test_radius_zero_is_absent(tmp_path):
    folder = tmp_path / "run"
    cols = make_elements(10)
    cols["radius"] = cols["radius"].copy()
    cols["radius"][3] = 0.0
    runfolder.write_increment(folder.mkdir() or folder, 0, 0, 0.0, 0.0, cols)
    inc = cdem_post.open(folder)[0]
    assert inc.present.tolist() == [k != 3 for k in range(10)]


def _shrinking(tmp_path, permute):
    folder = tmp_path / "run"
    folder.mkdir()
    rng = np.random.default_rng(1)
    # elements on a grid so matching is unambiguous
    gx, gy = np.meshgrid(np.arange(6) * 300.0, np.arange(5) * 300.0)
    base = {"x": gx.ravel(), "y": gy.ravel(), "radius": np.full(30, 100.0),
            "layer": np.repeat(np.arange(1, 6), 6)}
    runfolder.write_increment(folder, 0, 0, 0.0, 0.0, base)
    moved = {k: v.copy() for k, v in base.items()}
    moved["x"] = round6(moved["x"] + rng.uniform(-20, 20, 30))
    runfolder.write_increment(folder, 1, 1, 1.0, 1.0, moved)
    keep = np.array([k for k in range(30) if k not in (4, 17)])
    order = rng.permutation(keep) if permute else keep
    shrunk = {k: v[order] for k, v in moved.items()}
    runfolder.write_increment(folder, 2, 2, 2.0, 2.0, shrunk)
    return folder, moved, order


def test_shrinking_rows_are_refused_in_strict_mode(tmp_path):
    folder, _, _ = _shrinking(tmp_path, permute=False)
    run = cdem_post.open(folder)
    assert len(run[2]) == 28  # each increment still reads
    run.check_pair(0, 1)
    with pytest.raises(IdentityError, match="identity='match'"):
        run.check_pair(0, 2)


@pytest.mark.parametrize("permute", [False, True])
def test_match_mode_recovers_identity(tmp_path, permute):
    folder, moved, order = _shrinking(tmp_path, permute)
    run = cdem_post.open(folder, identity="match")
    inc = run[2]
    assert len(inc) == 30
    assert not inc.present[4] and not inc.present[17]
    assert inc.present.sum() == 28
    np.testing.assert_array_equal(inc.x[order], moved["x"][order])
    assert inc.layer[4] == moved["layer"][4]
    run.check_pair(0, 2)


def test_ambiguous_match_is_refused(tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    base = {"x": np.array([0.0, 50.0, 1000.0]), "y": np.zeros(3), "radius": np.full(3, 100.0),
            "layer": np.ones(3, int)}
    runfolder.write_increment(folder, 0, 0, 0.0, 0.0, base)
    two = {"x": np.array([25.0, 26.0]), "y": np.zeros(2), "radius": np.full(2, 100.0), "layer": np.ones(2, int)}
    runfolder.write_increment(folder, 1, 1, 1.0, 1.0, two)
    with pytest.raises(IdentityError, match="match the same element"):
        cdem_post.open(folder, identity="match")[1]
