"""Reading one numeric text table: header detection, field-count checks, error messages.

Shared by the readers; it knows nothing about what the columns mean.

Header rule (BRIEF §2): blank lines and comment lines (``#``, ``%``, ``!``, ``//``) are
skipped anywhere. The body's field count is the most common field count of the data lines
(ties go to the later line). Data lines *before* the first body line whose field count differs
from the body's, or that hold a non-numeric field, are header lines — even when they are all
numbers. After the first body line, every data line must have the body's field count: a line
that does not is an error naming the file and line, never silently dropped.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass

import numpy as np

from cdem_post.errors import CdemInputError
from cdem_post.readers import _text


@dataclass(frozen=True)
class TextTable:
    """A parsed numeric table.

    Attributes
    ----------
    values : (nrows, ncols) float64
    header : list of str
        Header and comment lines found before the body (without comment markers).
    body_lines : int64 array
        1-based line number of each body row in the file (for error messages).
    path : str
    """

    values: np.ndarray
    header: list[str]
    body_lines: np.ndarray
    path: str

    def line_of_row(self, row: int) -> int:
        return int(self.body_lines[row])


_COMMENT_MARK = re.compile(r"^\s*(#|%|!|//)\s?")


def _decode(raw: bytes) -> str:
    return raw.decode("utf-8", "replace").rstrip("\r")


def read_bytes(path: str | os.PathLike) -> np.ndarray:
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except FileNotFoundError:
        raise CdemInputError("no such file", path) from None
    except IsADirectoryError:
        raise CdemInputError("is a folder, expected a text file", path) from None
    except PermissionError:
        raise CdemInputError("permission denied", path) from None
    return np.frombuffer(data, np.uint8)


def parse_table(path: str | os.PathLike, buf: np.ndarray | None = None,
                expect_fields: int | None = None, max_header_lines: int = 50) -> TextTable:
    """Parse a whitespace/comma separated numeric table.

    Parameters
    ----------
    path : path-like
        Used for reading (when ``buf`` is None) and for error messages.
    buf : uint8 array, optional
        The file's bytes, if already read.
    expect_fields : int, optional
        Required body field count (e.g. from a ``--columns`` map); header detection still
        applies.
    """
    path = str(path)
    if buf is None:
        buf = read_bytes(path)
    if buf.size and (buf[:1024] == 0).any():
        raise CdemInputError("looks like a binary file, expected a text table", path)
    starts, ends, nfields, kinds = _text.index_lines(buf)
    data_idx = np.flatnonzero(kinds == _text.DATA)
    if data_idx.size == 0:
        raise CdemInputError("holds no data rows (empty file?)", path)
    counts = nfields[data_idx]
    if expect_fields is None:
        hist = np.bincount(counts)
        best = hist.max()
        candidates = np.flatnonzero(hist == best)
        if candidates.size == 1:
            ncols = int(candidates[0])
        else:  # tie: the count of the latest data line among the tied counts
            is_cand = np.isin(counts, candidates)
            ncols = int(counts[np.flatnonzero(is_cand)[-1]])
    else:
        ncols = int(expect_fields)

    # header: leading data lines that do not look like body rows
    header_count = 0
    for k in range(min(data_idx.size, max_header_lines + 1)):
        li = data_idx[k]
        if counts[k] == ncols and _line_is_numeric(buf, starts[li], ends[li]):
            break
        header_count += 1
    if header_count >= data_idx.size:
        raise CdemInputError(f"no row with {ncols} numeric fields found", path)
    if header_count > max_header_lines:
        raise CdemInputError(f"more than {max_header_lines} header lines before the first row of "
                             f"{ncols} numbers; is this a numeric table?", path)
    body_idx = data_idx[header_count:]
    body_counts = counts[header_count:]
    wrong = np.flatnonzero(body_counts != ncols)
    if wrong.size:
        li = int(body_idx[wrong[0]])
        found = int(body_counts[wrong[0]])
        last = li == int(data_idx[-1])
        hint = " (the file ends in a partial row: is it still being written?)" if last and found < ncols else ""
        raise CdemInputError(f"expected {ncols} fields like the rows above, found {found}{hint}",
                             path, li + 1)
    values, bad = _text.parse_body(buf, starts[body_idx], ends[body_idx], ncols)
    bad_rows = np.flatnonzero(bad >= 0)
    if bad_rows.size:
        r = int(bad_rows[0])
        li = int(body_idx[r])
        col = int(bad[r])
        token = _decode(bytes(buf[starts[li]:ends[li]])).replace(",", " ").replace(";", " ").split()[col]
        raise CdemInputError(f"field {col + 1} is {token!r}, expected a number "
                             "(digits with optional sign, decimal point and E/e/D exponent, or nan/inf)",
                             path, li + 1)
    header_lines = []
    for li in range(int(body_idx[0])):
        if kinds[li] == _text.BLANK:
            continue
        header_lines.append(_COMMENT_MARK.sub("", _decode(bytes(buf[starts[li]:ends[li]]))).strip())
    return TextTable(values=values, header=header_lines, body_lines=body_idx.astype(np.int64) + 1,
                     path=path)


def _line_is_numeric(buf: np.ndarray, start: int, end: int) -> bool:
    tokens = re.split(r"[\s,;]+", _decode(bytes(buf[start:end])).strip())
    return all(_text.token_is_number(t) for t in tokens if t)


_PAIR = re.compile(r"([A-Za-z_][A-Za-z0-9_\-]*)\s*[=:]?\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eEdD][-+]?\d+)?|nan|inf)")


def header_metadata(header: list[str]) -> dict[str, float]:
    """Pull ``name value`` / ``name = value`` pairs out of header lines.

    ``# increment 12 step 48000 time 1200.0 displacement 600.0 elements 2048`` gives
    ``{"increment": 12, "step": 48000, "time": 1200.0, "displacement": 600.0, "elements": 2048}``.
    """
    meta: dict[str, float] = {}
    for line in header:
        for name, value in _PAIR.findall(line):
            try:
                meta[name.lower()] = float(value.replace("d", "e").replace("D", "e"))
            except ValueError:
                continue
    return meta
