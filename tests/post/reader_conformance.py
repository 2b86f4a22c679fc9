"""The reader conformance suite: every reader's test module fills in a reference and inherits.

A reference is a dict with ``path`` (what to open), ``options`` (keyword arguments of
``cdem_post.open``), ``expected`` (a list of (rows, columns) arrays, one per increment, in the
standard column order), ``columns`` (tuple), ``numbers`` (list) and optionally ``meta`` (a list of
dicts with step/time/displacement).
"""

from __future__ import annotations

import numpy as np
import pytest

import cdem_post
from cdem_post.readers.base import CORE_COLUMNS


class ReaderConformance:
    def open(self, ref, **kw):
        return cdem_post.open(ref["path"], **{**ref.get("options", {}), **kw})

    def test_length_and_numbers(self, reference):
        run = self.open(reference)
        assert len(run) == len(reference["expected"])
        assert list(run.numbers) == list(reference["numbers"])

    def test_values_equal_written(self, reference):
        run = self.open(reference)
        for inc, exp in zip(run, reference["expected"]):
            assert inc.values.shape == exp.shape
            np.testing.assert_array_equal(inc.values, exp)

    def test_columns(self, reference):
        run = self.open(reference)
        for inc in run:
            assert inc.columns[:4] == CORE_COLUMNS
            assert inc.columns == tuple(reference["columns"])
            assert inc.layer.dtype == np.int64

    def test_increments_are_immutable(self, reference):
        inc = self.open(reference)[0]
        with pytest.raises(ValueError):
            inc.x[0] = 1.0
        with pytest.raises(ValueError):
            inc.values[0, 0] = 1.0
        with pytest.raises(Exception):
            inc.number = 5

    def test_negative_index_and_range(self, reference):
        run = self.open(reference)
        np.testing.assert_array_equal(run[-1].values, run[len(run) - 1].values)
        with pytest.raises(IndexError):
            run[len(run)]
        with pytest.raises(IndexError):
            run[-len(run) - 1]

    def test_reading_twice_in_any_order_is_equal(self, reference):
        run = self.open(reference)
        order = list(range(len(run)))[::-1] + list(range(len(run)))
        seen = {}
        for i in order:
            v = np.array(run[i].values)
            if i in seen:
                np.testing.assert_array_equal(v, seen[i])
            seen[i] = v

    def test_table(self, reference):
        inc = self.open(reference)[-1]
        df = inc.table
        assert list(df.columns) == list(inc.columns)
        assert len(df) == len(inc)
        np.testing.assert_array_equal(df["x"].to_numpy(), inc.x)
        assert df["layer"].dtype == np.int64

    def test_store_reopens_equal(self, reference, tmp_path):
        opts = reference.get("options", {})
        res = cdem_post.import_run(reference["path"], store=tmp_path / "s.cdemstore", progress=False, **opts)
        assert res.parsed == len(reference["expected"])
        again = cdem_post.open(reference["path"], store=tmp_path / "s.cdemstore", **opts)
        assert again.stored == len(again)
        direct = cdem_post.open(tmp_path / "s.cdemstore")
        for a, b, c in zip(again, direct, self.open(reference, use_store=False)):
            np.testing.assert_array_equal(a.values, c.values)
            np.testing.assert_array_equal(b.values, c.values)
            assert (a.number, a.step, a.time, a.displacement) == (c.number, c.step, c.time, c.displacement)

    def test_metadata(self, reference):
        """Every reference says what each increment's step, time and displacement are (None where the
        format gives none), and the reader gives exactly that."""
        run = self.open(reference)
        assert len(reference["meta"]) == len(run)
        for inc, meta in zip(run, reference["meta"]):
            for key in ("step", "time", "displacement"):
                value = getattr(inc, key)
                assert value is None or isinstance(value, float)
                if meta[key] is None:
                    assert value is None, (inc.number, key)
                else:
                    assert value == pytest.approx(meta[key]), (inc.number, key)
