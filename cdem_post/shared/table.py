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
from cdem_post.shared import text as _text
from cdem_post.shared.scratch import scratch


@dataclass(frozen=True)
class TextTable:
    """A parsed numeric table.

    Attributes
    ----------
    values : (nrows, ncols) float64
    header : list of str
        Header and comment lines found before the body (without comment markers).
    path : str
    first_line : int
        1-based line number of the first body row in the file.
    lines : int64 array or None
        1-based line number of each body row, when blank or comment lines sit between rows;
        None when the rows are consecutive lines from ``first_line``.
    """

    values: np.ndarray
    header: list[str]
    path: str
    first_line: int
    lines: np.ndarray | None = None

    def line_of_row(self, row: int) -> int:
        """1-based line number of body row ``row`` in the file (for error messages)."""
        return int(self.lines[row]) if self.lines is not None else self.first_line + int(row)


_COMMENT_MARK = re.compile(r"^\s*(#|%|!|//)\s?")


def _decode(raw: bytes) -> str:
    return raw.decode("utf-8", "replace").rstrip("\r")


def read_bytes(path: str | os.PathLike) -> np.ndarray:
    """The bytes of a file as a uint8 array: a view of this thread's scratch buffer
    (:func:`cdem_post.shared.scratch.scratch`), valid only until the thread reads the next file."""
    try:
        with open(path, "rb") as fh:
            room = os.fstat(fh.fileno()).st_size + 4096
            buf = scratch(room, np.uint8)
            n = fh.readinto(memoryview(buf))
            if n < room:
                return buf[:n]
            rest = fh.read()  # it grew while we read it
            return np.concatenate([buf[:n], np.frombuffer(rest, np.uint8)])
    except FileNotFoundError:
        raise CdemInputError("no such file", path) from None
    except IsADirectoryError:
        raise CdemInputError("is a folder, expected a text file", path) from None
    except PermissionError:
        raise CdemInputError("permission denied", path) from None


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
        buf = read_bytes(path)  # a reused buffer: nothing parsed below keeps a view of it
    if buf.size and (buf[:1024] == 0).any():
        raise CdemInputError("looks like a binary file, expected a text table", path)
    lead = max_header_lines + 10
    head_lines, head_offsets = _split_lines(buf, 0, lead, 4096)
    if len(head_lines) < lead and buf.size > 4096:
        head_lines, head_offsets = _split_lines(buf, 0, lead, 1 << 16)
    infos = [_line_info(t) for t in head_lines[:12]]  # more are looked at below when needed
    tail_start = max(0, buf.size - 2048)
    tail_lines, _ = _split_lines(buf, tail_start, None, drop_first=tail_start > 0)
    tail_infos = [_line_info(t) for t in tail_lines[-12:]]
    data_counts = [n for kind, n, _ in infos + tail_infos if kind == _text.DATA]
    if not data_counts:
        raise CdemInputError("holds no data rows (empty file?)", path)
    if expect_fields is not None:
        ncols = int(expect_fields)
    else:
        hist = np.bincount(data_counts)
        best = hist.max()
        tied = set(np.flatnonzero(hist == best).tolist())
        ncols = [n for n in data_counts if n in tied][-1]  # ties: the latest line's count
    # header: leading lines before the first row of ncols numbers
    body_line = None
    header_data = 0
    for k in range(len(head_lines)):
        if k >= len(infos):
            infos.append(_line_info(head_lines[k]))
        kind, count, numeric = infos[k]
        if kind != _text.DATA:
            continue
        if count == ncols and numeric:
            body_line = k
            break
        header_data += 1
        if header_data > max_header_lines:
            break
    if body_line is None:
        if header_data > max_header_lines:
            raise CdemInputError(f"more than {max_header_lines} header lines before the first row of "
                                 f"{ncols} numbers; is this a numeric table?", path)
        raise CdemInputError(f"no row with {ncols} numeric fields found", path)
    values, kinds, nfound, bad = _text.parse_body(buf, head_offsets[body_line], ncols)
    lines = None
    if kinds is not None:  # not every line is a clean row: find the one to name, or the rows to keep
        is_data = kinds == _text.DATA
        body_lines = np.flatnonzero(is_data) + body_line + 1
        wrong = np.flatnonzero(is_data & (nfound != ncols))
        if wrong.size:
            r = int(wrong[0])
            found = int(nfound[r])
            last = r == int(np.flatnonzero(is_data)[-1])
            hint = " (the file ends in a partial row: is it still being written?)" if last and found < ncols else ""
            raise CdemInputError(f"expected {ncols} fields like the rows above, found {found}{hint}",
                                 path, body_line + r + 1)
        if not is_data.all():
            values, bad = values[is_data], bad[is_data]
            lines = body_lines.astype(np.int64)
        bad_rows = np.flatnonzero(bad >= 0)
        if bad_rows.size:
            r = int(bad_rows[0])
            line = int(body_lines[r])
            col = int(bad[r])
            start = _line_offset(buf, head_offsets[body_line], line - body_line - 1)
            end = buf.size if (nl := np.flatnonzero(buf[start:] == 10)).size == 0 else start + int(nl[0])
            token = _tokens(_decode(bytes(buf[start:end])))[col]
            raise CdemInputError(f"field {col + 1} is {token!r}, expected a number "
                                 "(digits with optional sign, decimal point and E/e/D exponent, or nan/inf)",
                                 path, line)
    header_lines = [_COMMENT_MARK.sub("", _decode(t)).strip() for t, (kind, _, _) in
                    zip(head_lines[:body_line], infos[:body_line]) if kind != _text.BLANK]
    return TextTable(values=values, header=header_lines, path=path, first_line=body_line + 1, lines=lines)


#: the spellings of a number that the kernels accept (kept in step with _text._parse_token)
_NUMBER = re.compile(r"[-+]?(?:(?:\d+\.?\d*|\.\d+)(?:[eEdD][-+]?\d+)?|nan(?:\([^)]*\))?|inf(?:inity)?)$",
                     re.IGNORECASE)


def _tokens(text: str) -> list[str]:
    return [t for t in re.split(r"[\s,;]+", text.strip()) if t]


def _line_info(raw: bytes) -> tuple[int, int, bool]:
    """(kind, field count, all fields numeric) of one line."""
    tokens = _tokens(_decode(raw))
    if not tokens:
        return _text.BLANK, 0, False
    t = tokens[0]
    if t[0] in "#%!" or t.startswith("//"):
        return _text.COMMENT, 0, False
    return _text.DATA, len(tokens), all(_NUMBER.match(x) for x in tokens)


def _split_lines(buf: np.ndarray, start: int, limit: int | None, nbytes: int = 1 << 16,
                 drop_first: bool = False):
    """Up to ``limit`` lines of ``buf`` within ``nbytes`` from byte ``start``, with their offsets."""
    chunk = bytes(buf[start:start + nbytes]) if limit is not None else bytes(buf[start:])
    pieces = chunk.split(b"\n")
    offsets = []
    pos = start
    for piece in pieces:
        offsets.append(pos)
        pos += len(piece) + 1
    if limit is not None and start + len(chunk) < buf.size:
        pieces, offsets = pieces[:-1], offsets[:-1]  # the last piece may be cut off
    if drop_first:
        pieces, offsets = pieces[1:], offsets[1:]
    if pieces and pieces[-1] == b"" and (start + len(chunk) == buf.size):
        pieces, offsets = pieces[:-1], offsets[:-1]  # after the final newline
    if limit is not None:
        pieces, offsets = pieces[:limit], offsets[:limit]
    return pieces, offsets


def _line_offset(buf: np.ndarray, start: int, k: int) -> int:
    """Byte offset of the k-th line after the line starting at ``start``."""
    if k == 0:
        return start
    nl = np.flatnonzero(buf[start:] == 10)
    return start + int(nl[k - 1]) + 1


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
