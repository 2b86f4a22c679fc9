"""Property tests: write -> read round trips at the written precision; fuzzed files never crash."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cdem_post.errors import CdemInputError
from cdem_post.shared import table as _table
from cdem_post.shared import text as _text
from cdem_post.readers.cdem2d import Cdem2DFolderReader

FORMATS = ["%.6f", "%.17g", "%.6e", "%.3E", "%r", "%.4f", "%g", "%.12e"]
floats = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e12, max_value=1e12)


@settings(max_examples=150, deadline=None)
@given(values=st.lists(st.lists(floats, min_size=4, max_size=4), min_size=1, max_size=30),
       fmt=st.sampled_from(FORMATS), sep=st.sampled_from([" ", "\t", ",", "  ", ", "]),
       crlf=st.booleans(), dexp=st.booleans())
def test_round_trip_equals_python_float(tmp_path_factory, values, fmt, sep, crlf, dexp):
    tokens = [[(repr(v) if fmt == "%r" else fmt % v) for v in row] for row in values]
    if dexp:
        tokens = [[t.replace("e", "D").replace("E", "d") for t in row] for row in tokens]
    eol = "\r\n" if crlf else "\n"
    text = eol.join(sep.join(row) for row in tokens) + eol
    path = tmp_path_factory.mktemp("rt") / "t.txt"
    path.write_text(text, newline="")
    table = _table.parse_table(path)
    expect = np.array([[float(t.replace("D", "e").replace("d", "e")) for t in row] for row in tokens])
    np.testing.assert_array_equal(table.values, expect)


@settings(max_examples=300, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False))
def test_any_double_repr_parses_exactly(v):
    b = np.frombuffer(repr(v).encode(), np.uint8)
    out, kinds, nfound, bad = _text.parse_body(b, 0, 1, detail=True)
    assert bad[0] == -1 and nfound[0] == 1 and kinds[0] == _text.DATA and out[0, 0] == v


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet=st.sampled_from(list("0123456789.-+eEdDnaif ,\t\r\n#x")), max_size=200))
def test_token_fuzz_matches_python(s):
    for tok in s.replace(",", " ").split():
        ok = _text.token_is_number(tok)
        assert ok == bool(_table._NUMBER.match(tok)), tok  # header detection agrees with the kernel
        try:
            float(tok.replace("d", "e").replace("D", "e"))
            py_ok = True
        except ValueError:
            py_ok = tok.lower().lstrip("+-") in ("nan", "inf")
        if tok.lower().lstrip("+-") in ("infinity", "nan", "inf"):
            py_ok = True
        # Python accepts '_' separators and 'infinity'; neither occurs in this alphabet except as checked
        assert ok == py_ok, tok


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=400) | st.text(alphabet=st.sampled_from(list("0123456789.-e \t,\n\r#xnaD")), max_size=400))
def test_fuzzed_files_give_input_errors_only(tmp_path, data):
    folder = tmp_path / "fuzz"
    folder.mkdir(exist_ok=True)
    (folder / "modelresults0.txt").write_bytes(data if isinstance(data, bytes) else data.encode())
    reader = Cdem2DFolderReader(folder)
    try:
        raw = reader.read(reader.frames()[0])
    except CdemInputError as exc:
        assert exc.path is not None and str(exc)
    else:
        assert raw.values.shape[1] in (4, 7)


def test_digit_runs_of_every_length_at_every_distance_from_the_end():
    # the scanner takes digits eight bytes at a time where eight remain and one by one near the end
    rng = np.random.default_rng(5)
    for int_digits in range(0, 21):
        for frac_digits in range(0, 21):
            if int_digits + frac_digits == 0:
                continue
            digits = "".join(rng.choice(list("0123456789"), int_digits + frac_digits))
            tok = ("-" if rng.random() < 0.5 else "") + digits[:int_digits] + ("." + digits[int_digits:] if frac_digits else "")
            for pad in range(0, 10):  # bytes after the number: none up to more than eight
                b = np.frombuffer((tok + " " * pad).encode(), np.uint8)
                out, kinds, nfound, bad = _text.parse_body(b, 0, 1, detail=True)
                assert bad[0] == -1 and out[0, 0] == float(tok), (tok, pad)


@settings(max_examples=100, deadline=None)
@given(lines=st.lists(st.sampled_from(["1 2", "3.5 -4", "", "# c", "7 8 9", "x 1"]), min_size=1, max_size=400))
def test_line_counts_and_kinds_over_chunk_boundaries(lines):
    # 64 chunks split the text anywhere: every line must be found once, with its kind and fields
    text = "\n".join(lines) + "\n"
    b = np.frombuffer(text.encode(), np.uint8)
    out, kinds, nfound, bad = _text.parse_body(b, 0, 2, detail=True)
    assert kinds.size == len(lines)
    for k, line in enumerate(lines):
        want = _text.BLANK if not line else _text.COMMENT if line.startswith("#") else _text.DATA
        assert kinds[k] == want and (want != _text.DATA or nfound[k] == len(line.split()))
    clean = all(line and not line.startswith("#") and len(line.split()) == 2 and "x" not in line for line in lines)
    fast = _text.parse_body(b, 0, 2)
    assert (fast[1] is None) == clean  # the fast path is taken exactly when every line is a clean row
    if clean:
        np.testing.assert_array_equal(fast[0], out)
