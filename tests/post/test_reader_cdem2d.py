"""The cdem2D folder reader: conformance, and every tolerance of BRIEF §2."""

from __future__ import annotations

import numpy as np
import pytest

import cdem_post
from cdem_post.errors import CdemInputError
from tests.conftest import write_run
from tests.post.reader_conformance import ReaderConformance


def _stack(cols, names):
    return np.column_stack([np.asarray(cols[n], dtype=float) for n in names])


class TestEngineFolder(ReaderConformance):
    @pytest.fixture
    def reference(self, tmp_path):
        folder = tmp_path / "run"
        cols = write_run(folder, counts=(40, 40, 45, 45))
        names = ("x", "y", "radius", "layer")
        return {"path": folder, "expected": [_stack(c, names) for c in cols], "columns": names,
                "numbers": [0, 1, 2, 3],
                "meta": [{"step": 100 * k, "time": 2.5 * k, "displacement": 10.0 * k} for k in range(4)]}


class TestStressFolder(ReaderConformance):
    @pytest.fixture
    def reference(self, tmp_path):
        folder = tmp_path / "run"
        cols = write_run(folder, counts=(30, 30), stress=True)
        names = ("x", "y", "radius", "layer", "sxx", "syy", "sxy")
        return {"path": folder, "expected": [_stack(c, names) for c in cols], "columns": names,
                "numbers": [0, 1], "meta": [{"step": 100 * k, "time": 2.5 * k, "displacement": 10.0 * k} for k in range(2)]}


class TestForeignFolder(ReaderConformance):
    """A cdem2D-like folder: comma separated, CRLF, a numeric header, D exponents, odd names."""

    @pytest.fixture
    def reference(self, tmp_path):
        folder = tmp_path / "foreign"
        folder.mkdir()
        rng = np.random.default_rng(3)
        expected = []
        for k in (2, 10, 9):
            vals = np.column_stack([rng.uniform(0, 100, 20), rng.uniform(0, 50, 20),
                                    rng.choice([0.5, 1.25], 20), rng.integers(0, 5, 20)])
            text = f"{k} 20 3.5\r\n"  # a numeric header with another field count
            text += "".join(f"{a:.6E},{b:.4f}\t{c:.3f}, {int(d)}\r\n".replace("E", "D") for a, b, c, d in vals)
            (folder / f"inc_{k}.dat").write_bytes(text.encode())
            expected.append((k, np.column_stack([[float(f"{a:.6E}") for a in vals[:, 0]],
                                                 [float(f"{b:.4f}") for b in vals[:, 1]],
                                                 [float(f"{c:.3f}") for c in vals[:, 2]], vals[:, 3]])))
        expected.sort(key=lambda t: t[0])  # natural order: 2, 9, 10
        return {"path": folder, "options": {"pattern": "inc_*.dat"}, "expected": [e for _, e in expected],
                "columns": ("x", "y", "radius", "layer"), "numbers": [2, 9, 10],
                "meta": [{"step": None, "time": None, "displacement": None}] * 3}  # a header without names


class TestColumnMap(ReaderConformance):
    """A layout given by --columns: reordered, with skipped and extra columns."""

    @pytest.fixture
    def reference(self, tmp_path):
        folder = tmp_path / "mapped"
        folder.mkdir()
        rng = np.random.default_rng(4)
        vals = np.column_stack([rng.integers(1, 9, 15), rng.uniform(0, 9, 15), rng.uniform(0, 9, 15),
                                np.arange(15.0), rng.choice([1.0, 2.0], 15), rng.uniform(0, 1, 15)])
        vals[:, 1:3] = np.round(vals[:, 1:3], 6)
        vals[:, 5] = np.round(vals[:, 5], 6)
        text = "".join(" ".join(repr(float(v)) for v in row) + "\n" for row in vals)
        (folder / "modelresults1.txt").write_text(text)
        expected = np.column_stack([vals[:, 1], vals[:, 2], vals[:, 4], vals[:, 0], vals[:, 5]])
        return {"path": folder, "options": {"columns": "layer,x,y,-,radius,porosity"},
                "expected": [expected], "columns": ("x", "y", "radius", "layer", "porosity"), "numbers": [1],
                "meta": [{"step": None, "time": None, "displacement": None}]}


def write(folder, name, text):
    folder.mkdir(exist_ok=True)
    p = folder / name
    p.write_bytes(text.encode() if isinstance(text, str) else text)
    return p


@pytest.mark.parametrize("sep", [" ", "\t", ",", ", ", " \t ", ";"])
def test_separators(tmp_path, sep):
    write(tmp_path / "r", "modelresults0.txt", f"1.5{sep}2{sep}0.1{sep}3\n4{sep}5{sep}0.2{sep}0\n")
    inc = cdem_post.open(tmp_path / "r")[0]
    np.testing.assert_array_equal(inc.values, [[1.5, 2, 0.1, 3], [4, 5, 0.2, 0]])


@pytest.mark.parametrize("header", ["", "# increment 0\n", "x y radius layer\n", "7 2\n",
                                    "31 2000 4.5 1 9\n", "% comment\n\n# more\nx y r l\n"])
def test_header_detection(tmp_path, header):
    write(tmp_path / "r", "modelresults0.txt", header + "1 2 0.1 3\n4 5 0.2 0\n6 7 0.3 1\n")
    inc = cdem_post.open(tmp_path / "r")[0]
    assert len(inc) == 3
    assert inc.x.tolist() == [1, 4, 6]


def test_numeric_header_with_same_count_is_data(tmp_path):
    # a first line with the body's field count is a row, not a header
    write(tmp_path / "r", "modelresults0.txt", "1 2 3 4\n1 2 0.1 3\n")
    assert len(cdem_post.open(tmp_path / "r")[0]) == 2


def test_crlf_and_no_final_newline(tmp_path):
    write(tmp_path / "r", "modelresults0.txt", "1 2 0.1 3\r\n4 5 0.2 0")
    np.testing.assert_array_equal(cdem_post.open(tmp_path / "r")[0].y, [2, 5])


def test_exponents_and_special_values(tmp_path):
    text = "1.5D+02 -2.5d-1 1E-3 1\n+3e2 .5 0.1 2\nnan -nan 0.1 3\ninf -inf 0.2 4\nnan(ind) -INF 0.2 5\nInfinity 1. 0 6\n"
    write(tmp_path / "r", "modelresults0.txt", text)
    inc = cdem_post.open(tmp_path / "r")[0]
    assert inc.x[0] == 150.0 and inc.y[0] == -0.25 and inc.radius[0] == 0.001
    assert inc.x[1] == 300.0 and inc.y[1] == 0.5
    assert np.isnan(inc.x[2]) and np.isnan(inc.y[2])
    assert inc.x[3] == np.inf and inc.y[3] == -np.inf
    assert np.isnan(inc.x[4]) and inc.y[4] == -np.inf
    assert inc.x[5] == np.inf and inc.y[5] == 1.0
    assert not inc.present[2] and not inc.present[5]  # radius 0 or non-finite: absent


def test_natural_sort(tmp_path):
    for k in (10, 9, 100, 1, 0):
        write(tmp_path / "r", f"modelresults{k}.txt", f"{k} 0 1 1\n")
    run = cdem_post.open(tmp_path / "r")
    assert list(run.numbers) == [0, 1, 9, 10, 100]
    assert [inc.x[0] for inc in run] == [0, 1, 9, 10, 100]


def test_temp_files_of_atomic_writers_are_ignored(tmp_path):
    write(tmp_path / "r", "modelresults0.txt", "0 0 1 1\n")
    write(tmp_path / "r", ".modelresults1.txt.abc.tmp", "0 0")
    assert len(cdem_post.open(tmp_path / "r")) == 1


@pytest.mark.parametrize("text, line, words", [
    ("1 2 0.1 3\n4 5 0.2 0\n6 7 0.3\n", 3, "partial row"),
    ("1 2 0.1 3\n4 5 0.2\n6 7 0.3 1\n7 7 0.3 1\n", 2, "expected 4 fields"),
    ("1 2 0.1 3\n4 x 0.2 0\n", 2, "field 2 is 'x'"),
    ("1 2 0.1 3\n4 1.2.3 0.2 0\n", 2, "expected a number"),
    ("1 2 0.1 3.5\n", 1, "whole number"),
    ("1 2 -0.1 3\n", 1, "radius >= 0"),
])
def test_bad_rows_name_file_and_line(tmp_path, text, line, words):
    p = write(tmp_path / "r", "modelresults0.txt", text)
    with pytest.raises(CdemInputError) as err:
        cdem_post.open(tmp_path / "r")[0]
    assert err.value.path == str(p)
    assert err.value.line == line
    assert words in str(err.value)


def test_declared_element_count_must_match(tmp_path):
    write(tmp_path / "r", "modelresults0.txt", "# increment 0 step 0 time 0 displacement 0 elements 3\n1 2 0.1 3\n")
    with pytest.raises(CdemInputError, match="declares 3 elements"):
        cdem_post.open(tmp_path / "r")[0]


@pytest.mark.parametrize("text, words", [("", "no data rows"), ("\x00\x01\x02", "binary"),
                                         ("1 2 3 4 5\n1 2 3 4 5\n", "--columns")])
def test_bad_files(tmp_path, text, words):
    write(tmp_path / "r", "modelresults0.txt", text)
    with pytest.raises(CdemInputError, match=words):
        cdem_post.open(tmp_path / "r")[0]


@pytest.mark.parametrize("spec, words", [("x,y,radius", "missing layer"), ("x,y,radius,layer,x", "twice"),
                                         ("x,y,radius,layer,sxx", "all of sxx"), ("x,,y", "empty"),
                                         ("x,y,radius,layer,1a", "not a valid")])
def test_bad_column_maps(tmp_path, spec, words):
    write(tmp_path / "r", "modelresults0.txt", "1 2 0.1 3\n")
    with pytest.raises(CdemInputError, match=words):
        cdem_post.open(tmp_path / "r", columns=spec)


def test_column_map_count_must_match(tmp_path):
    write(tmp_path / "r", "modelresults0.txt", "1 2 0.1 3\n")
    with pytest.raises(CdemInputError, match="--columns names 5"):
        cdem_post.open(tmp_path / "r", columns="x,y,radius,layer,-")[0]


def test_duplicate_numbers_refused(tmp_path):
    write(tmp_path / "r", "modelresults1.txt", "1 2 0.1 3\n")
    write(tmp_path / "r", "modelresults01.txt", "1 2 0.1 3\n")
    with pytest.raises(CdemInputError, match="number 1"):
        cdem_post.open(tmp_path / "r")


def test_parameters_read_and_equilibration_increment(small_run):
    folder, _ = small_run
    run = cdem_post.open(folder)
    assert run.parameters["display_interval"] == 10.0
    assert run.equilibration_increment == 1


def test_key_value_tolerance(tmp_path):
    write(tmp_path / "r", "modelresults3.txt", "1 2 0.1 3\n")
    write(tmp_path / "r", "model_parameters.txt",
          "Model parameters\n=====\nNumber of elements: 2048\ndt = 1.5D-2 # s\nradii_m = 50, 75, 100\n"
          "stress = yes\nequilibration increment = 3\nboundary: normal-fault\n")
    run = cdem_post.open(tmp_path / "r")
    p = run.parameters
    assert p["number_of_elements"] == 2048 and p["dt"] == 0.015 and p["radii_m"] == [50, 75, 100]
    assert p["stress"] is True and p["boundary"] == "normal-fault"
    assert run.equilibration_increment == 0
    assert run[0].displacement is None
