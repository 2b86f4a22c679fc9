"""Displacement tables (points and cdem layouts) as two-increment runs."""

from __future__ import annotations

import numpy as np
import pytest

import cdem_post
from cdem_post.errors import CdemInputError
from cdem_post.shared import table as _table
from cdem_post.shared import scratch as scratch_mod
from tests.conftest import FTB
from tests.post.reader_conformance import ReaderConformance


def _points(tmp_path, frame):
    rng = np.random.default_rng(5)
    xy = np.round(rng.uniform(0, 1000, (25, 2)), 4)
    u = np.round(rng.normal(0, 5, (25, 2)), 4)
    p = tmp_path / "demfault.txt"
    p.write_text("".join(f"{a:.4f}\t{b:.4f}\t{c:.4f}\t{d:.4f}\n" for (a, b), (c, d) in zip(xy, u)))
    if frame == "eulerian":
        cur, ref = xy, xy - u
    else:
        ref, cur = xy, xy + u
    ones, nan = np.ones(25), np.full(25, np.nan)
    return p, [np.column_stack([ref, nan, ones]), np.column_stack([cur, nan, ones])]


#: a displacement table's two increments (the reference and the deformed state) carry no step, time or
#: displacement
NO_META = [{"step": None, "time": None, "displacement": None}] * 2


class TestPointsEulerian(ReaderConformance):
    @pytest.fixture
    def reference(self, tmp_path):
        p, exp = _points(tmp_path, "eulerian")
        return {"path": p, "expected": exp, "columns": ("x", "y", "radius", "layer"), "numbers": [0, 1], "meta": NO_META}


class TestPointsLagrangian(ReaderConformance):
    @pytest.fixture
    def reference(self, tmp_path):
        p, exp = _points(tmp_path, "lagrangian")
        return {"path": p, "options": {"frame": "lagrangian"}, "expected": exp,
                "columns": ("x", "y", "radius", "layer"), "numbers": [0, 1], "meta": NO_META}


class TestCdemLayout(ReaderConformance):
    @pytest.fixture
    def reference(self, tmp_path):
        rng = np.random.default_rng(6)
        n = 30
        layer = rng.integers(0, 25, n).astype(float)
        xy = np.round(rng.uniform(0, 1000, (n, 2)), 4)
        u = np.round(rng.normal(0, 50, (n, 2)), 4)
        r = rng.choice([12.5, 18.75, 25.0, 31.25], n)
        p = tmp_path / "FTB_like.txt"
        rows = [f"{int(l)}\t{a:.4f}\t{b:.4f}\t{c:.4f}\t{d:.4f}\t{e:.4f}" for l, (a, b), (c, d), e in zip(layer, xy, u, r)]
        p.write_text("\n".join(rows))  # no newline after the last row, like FTB.txt
        ref = np.column_stack([xy, r, layer])
        cur = np.column_stack([xy + u, r, layer])
        return {"path": p, "expected": [ref, cur], "columns": ("x", "y", "radius", "layer"), "numbers": [0, 1],
                "meta": NO_META}


def test_equilibration_is_the_reference(tmp_path):
    p, _ = _points(tmp_path, "eulerian")
    assert cdem_post.open(p).equilibration_increment == 0


def test_wrong_column_count(tmp_path):
    p = tmp_path / "t.txt"
    p.write_text("1 2 3\n4 5 6\n")
    with pytest.raises(CdemInputError, match="4 \\(x y ux uy\\) or 6"):
        cdem_post.open(p)[0]


def test_bad_layout_option(tmp_path):
    p, _ = _points(tmp_path, "eulerian")
    with pytest.raises(CdemInputError, match="layout"):
        cdem_post.open(p, layout="grid")


@pytest.mark.skipif(not FTB.exists(), reason="shared/data/FTB.txt not present")
def test_real_ftb_table():
    run = cdem_post.open(FTB, use_store=False)
    ref, cur = run[0], run[1]
    assert len(ref) == len(cur) == 42409
    # first row of the file: 1 15.8133 7.5521 3746.0455 427.8033 12.5000
    assert ref.layer[0] == 1 and ref.x[0] == 15.8133 and ref.y[0] == 7.5521 and ref.radius[0] == 12.5
    assert cur.x[0] == pytest.approx(15.8133 + 3746.0455, abs=1e-9)
    assert set(np.unique(ref.radius)) <= {12.5, 18.75, 25.0, 31.25}


@pytest.mark.parametrize("cap", [1 << 26, 16])
def test_tables_do_not_share_the_reused_read_buffer(tmp_path, monkeypatch, cap):
    # files are read into one reused buffer (or fresh memory above the cap): a parsed table must
    # not change when the next file is read
    monkeypatch.setattr(scratch_mod, "SCRATCH_MAX_BYTES", cap)
    a = tmp_path / "a.txt"
    b = tmp_path / "b.txt"
    a.write_text("# header\n1 2 0.5 1\n3 4 0.5 2\n")
    b.write_text("9 9 9 9\n8 8 8 8\n7 7 7 7\n")
    first = _table.parse_table(a)
    kept = first.values.copy()
    _table.parse_table(b)
    np.testing.assert_array_equal(first.values, kept)
    assert first.header == ["header"] and first.line_of_row(1) == 3
