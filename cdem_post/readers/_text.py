"""Fast, tolerant parsing of whitespace/comma separated numeric text (numba kernels).

The increment files of cdem2D are written by C ``fprintf``; files from other tools use tabs or
commas, Windows line ends, Fortran ``D`` exponents, and C's spellings of special values
(``nan``, ``-nan``, ``inf``, ``-inf``, ``infinity``, ``nan(ind)``). pandas' C parser handles
only some of these, so we scan the bytes ourselves:

1. :func:`index_lines` finds every line, its field count and whether it is blank or a comment.
2. :func:`parse_rows` converts the chosen body lines into a float64 array, in parallel over
   rows. Numbers whose decimal significand fits in 2**53 with a power of ten of at most 22 are
   converted exactly here (Clinger's fast path: one correctly rounded multiply or divide);
   the rare others are copied out and converted by numpy's correctly rounded ``strtod``, so every
   value equals what Python's ``float()`` gives for the same text.

Separators: any run of spaces, tabs, commas, semicolons and ``\\r`` separates fields.
Comment lines start (after optional blanks) with ``#``, ``%``, ``!`` or ``//``.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

#: a token converted outside numba is copied into a slot of this many bytes
SLOW_TOKEN_BYTES = 48

_POW10 = np.array([10.0**k for k in range(23)])

# line kinds
BLANK = 0
COMMENT = 1
DATA = 2

# token status codes from _parse_token
_OK = 0
_SLOW = 1
_BAD = 2


@njit(cache=True, inline="always")
def _is_sep(c):
    # space, tab, comma, semicolon, carriage return, form feed, vertical tab
    return c == 32 or c == 9 or c == 44 or c == 59 or c == 13 or c == 12 or c == 11


@njit(cache=True)
def index_lines(buf):
    """Find each line of ``buf`` (uint8).

    Returns
    -------
    starts, ends : int64 arrays
        Byte range of each line, without its line end.
    nfields : int32 array
        Number of fields on the line.
    kinds : int8 array
        BLANK, COMMENT or DATA.
    """
    n = buf.shape[0]
    nlines = 0
    for i in range(n):
        if buf[i] == 10:
            nlines += 1
    if n > 0 and buf[n - 1] != 10:
        nlines += 1
    starts = np.empty(nlines, np.int64)
    ends = np.empty(nlines, np.int64)
    nfields = np.zeros(nlines, np.int32)
    kinds = np.zeros(nlines, np.int8)
    line = 0
    pos = 0
    while pos < n:
        start = pos
        while pos < n and buf[pos] != 10:
            pos += 1
        end = pos
        starts[line] = start
        ends[line] = end
        # fields
        count = 0
        in_field = False
        first = -1
        for j in range(start, end):
            c = buf[j]
            if _is_sep(c):
                in_field = False
            else:
                if first < 0:
                    first = j
                if not in_field:
                    count += 1
                    in_field = True
        nfields[line] = count
        if count == 0:
            kinds[line] = BLANK
        else:
            c = buf[first]
            if c == 35 or c == 37 or c == 33 or (c == 47 and first + 1 < end and buf[first + 1] == 47):
                kinds[line] = COMMENT
            else:
                kinds[line] = DATA
        line += 1
        pos += 1  # skip the newline
    return starts, ends, nfields, kinds


@njit(cache=True, inline="always")
def _lower(c):
    if 65 <= c <= 90:
        return c + 32
    return c


@njit(cache=True)
def _match_word(buf, a, b, word):
    # case-insensitive match of buf[a:b] against the ASCII codes in word
    if b - a != word.shape[0]:
        return False
    for k in range(word.shape[0]):
        if _lower(buf[a + k]) != word[k]:
            return False
    return True


_NAN = np.array([ord(c) for c in "nan"], np.uint8)
_INF = np.array([ord(c) for c in "inf"], np.uint8)
_INFINITY = np.array([ord(c) for c in "infinity"], np.uint8)


@njit(cache=True)
def _parse_token(buf, a, b):
    """Parse buf[a:b] as a float. Returns (status, value)."""
    sign = 1.0
    if buf[a] == 45:  # '-'
        sign = -1.0
        a += 1
    elif buf[a] == 43:  # '+'
        a += 1
    if a >= b:
        return _BAD, 0.0
    c0 = _lower(buf[a])
    if c0 == 110 or c0 == 105:  # 'n' or 'i'
        if _match_word(buf, a, b, _INF) or _match_word(buf, a, b, _INFINITY):
            return _OK, sign * np.inf
        if b - a >= 3 and _match_word(buf, a, a + 3, _NAN):
            # nan, nan(ind), nan(snan), nan(0x...) as various C libraries print them
            if b - a == 3 or (buf[a + 3] == 40 and buf[b - 1] == 41):
                return _OK, np.nan
        return _BAD, 0.0
    mant = np.uint64(0)
    nsig = 0  # significant digits kept in mant
    ndig = 0  # digits seen
    dropped = False  # non-zero digits beyond what mant holds
    exp10 = 0
    seen_point = False
    i = a
    while i < b:
        c = buf[i]
        if 48 <= c <= 57:
            ndig += 1
            d = c - 48
            if nsig < 19:
                if nsig > 0 or d != 0:
                    mant = mant * np.uint64(10) + np.uint64(d)
                    nsig += 1
                if seen_point:
                    exp10 -= 1
            else:
                if d != 0:
                    dropped = True
                if not seen_point:
                    exp10 += 1
        elif c == 46 and not seen_point:  # '.'
            seen_point = True
        else:
            break
        i += 1
    if ndig == 0:
        return _BAD, 0.0
    if i < b:
        c = _lower(buf[i])
        if c != 101 and c != 100:  # 'e' or 'd'
            return _BAD, 0.0
        i += 1
        esign = 1
        if i < b and (buf[i] == 45 or buf[i] == 43):
            if buf[i] == 45:
                esign = -1
            i += 1
        if i >= b:
            return _BAD, 0.0
        e = 0
        while i < b:
            c = buf[i]
            if not (48 <= c <= 57):
                return _BAD, 0.0
            if e < 100000:
                e = e * 10 + (c - 48)
            i += 1
        exp10 += esign * e
    if mant == 0 and not dropped:
        return _OK, sign * 0.0
    if dropped or mant > np.uint64(9007199254740992) or exp10 > 22 or exp10 < -22:
        return _SLOW, 0.0
    m = float(mant)
    if exp10 >= 0:
        return _OK, sign * (m * _POW10[exp10])
    return _OK, sign * (m / _POW10[-exp10])


@njit(cache=True, parallel=True)
def parse_rows(buf, starts, ends, ncols):
    """Parse the given lines into an (nrows, ncols) float64 array.

    Every line must hold exactly ``ncols`` fields (the caller checked the counts).

    Returns
    -------
    out : (nrows, ncols) float64
    bad : (nrows,) int32
        -1, or the 0-based column of the first field of that row that is not a number.
    slow : (nrows,) int32
        Number of fields of that row left for :func:`finish_slow` (NaN placeholders in out).
    """
    nrows = starts.shape[0]
    out = np.empty((nrows, ncols), np.float64)
    bad = np.full(nrows, -1, np.int32)
    slow = np.zeros(nrows, np.int32)
    for r in prange(nrows):
        pos = starts[r]
        end = ends[r]
        col = 0
        while pos < end and col < ncols:
            while pos < end and _is_sep(buf[pos]):
                pos += 1
            a = pos
            while pos < end and not _is_sep(buf[pos]):
                pos += 1
            if a == pos:
                break
            status, value = _parse_token(buf, a, pos)
            if status == _BAD:
                if bad[r] < 0:
                    bad[r] = col
                out[r, col] = np.nan
            elif status == _SLOW:
                slow[r] += 1
                out[r, col] = np.nan
            else:
                out[r, col] = value
            col += 1
    return out, bad, slow


@njit(cache=True)
def collect_slow(buf, starts, ends, ncols, rows, nslow):
    """Copy the slow tokens of the given rows into fixed-width slots (``D`` exponents as ``e``).

    Returns the slots (nslow, SLOW_TOKEN_BYTES) uint8 and the flat index of each token in the
    (nrows, ncols) output.
    """
    slots = np.zeros((nslow, SLOW_TOKEN_BYTES), np.uint8)
    where = np.empty(nslow, np.int64)
    k = 0
    for ri in range(rows.shape[0]):
        r = rows[ri]
        pos = starts[r]
        end = ends[r]
        col = 0
        while pos < end and col < ncols:
            while pos < end and _is_sep(buf[pos]):
                pos += 1
            a = pos
            while pos < end and not _is_sep(buf[pos]):
                pos += 1
            if a == pos:
                break
            status, value = _parse_token(buf, a, pos)
            if status == _SLOW:
                length = min(pos - a, SLOW_TOKEN_BYTES)
                for j in range(length):
                    c = buf[a + j]
                    if c == 100 or c == 68:  # d/D exponent
                        c = 101
                    slots[k, j] = c
                where[k] = r * ncols + col
                k += 1
            col += 1
    return slots, where


def parse_body(buf: np.ndarray, starts: np.ndarray, ends: np.ndarray, ncols: int):
    """Parse body lines; returns (values, bad) with slow tokens already converted.

    ``bad`` is the per-row column index of the first non-numeric field (-1 where none).
    """
    out, bad, slow = parse_rows(buf, starts, ends, ncols)
    nslow = int(slow.sum())
    if nslow:
        rows = np.flatnonzero(slow).astype(np.int64)
        slots, where = collect_slow(buf, starts, ends, ncols, rows, nslow)
        values = slots.view(f"S{SLOW_TOKEN_BYTES}").ravel().astype(np.float64)
        out.reshape(-1)[where] = values
    return out, bad


def token_is_number(token: str) -> bool:
    """True when ``token`` is a number in any spelling the parser accepts."""
    data = np.frombuffer(token.encode("ascii", "replace"), np.uint8)
    if data.size == 0:
        return False
    status, _ = _parse_token(data, 0, data.size)
    return status != _BAD
