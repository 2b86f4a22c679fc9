"""Fast, tolerant parsing of whitespace/comma separated numeric text (numba kernels).

The increment files of cdem2D are written by C ``fprintf``; files from other tools use tabs or
commas, Windows line ends, Fortran ``D`` exponents, and C's spellings of special values
(``nan``, ``-nan``, ``inf``, ``-inf``, ``infinity``, ``nan(ind)``). pandas' C parser handles
only some of these, so we scan the bytes ourselves:

:func:`parse_lines` finds and converts every line after the header into a float64 array in
one pass, in parallel over chunks of the buffer, counting the fields of every line. Digits are
read eight bytes at a time (one unaligned 64-bit load; the digit bytes found and converted with
carry-free byte arithmetic), and so are the newlines that number the lines. A file whose every line
is a clean row keeps nothing per line; one with blank, comment or bad lines is parsed again with
per-line results for the table reader's checks and messages. Numbers
whose decimal significand fits in 2**53 with a power of ten of at most 22 are converted exactly
there (Clinger's fast path: one correctly rounded multiply or divide); the rare others are copied
out and converted by numpy's correctly rounded ``strtod``, so every value equals what Python's
``float()`` gives for the same text.

Separators: any run of spaces, tabs, commas, semicolons and ``\\r`` separates fields.
Comment lines start (after optional blanks) with ``#``, ``%``, ``!`` or ``//``.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, prange, types
from numba.core.extending import intrinsic
from numba.cpython.unsafe.numbers import trailing_zeros

#: a token converted outside numba is copied into a slot of this many bytes
SLOW_TOKEN_BYTES = 48

_POW10 = np.array([10.0**k for k in range(23)])
_POW10_INT = np.array([10**k for k in range(9)], np.int64)

# SWAR constants: eight ASCII bytes are read as one little-endian uint64 (first byte lowest)
_ZEROS8 = np.uint64(0x3030303030303030)
_LOW7 = np.uint64(0x7F7F7F7F7F7F7F7F)
_ADD_TEN = np.uint64(0x7676767676767676)
_HIGH = np.uint64(0x8080808080808080)
_BYTE_PAIRS = np.uint64(0x000000FF000000FF)
_MUL_HI = np.uint64(100 + (1000000 << 32))
_MUL_LO = np.uint64(1 + (10000 << 32))
_TEN = np.uint64(10)
_U8 = np.uint64(8)
_U16 = np.uint64(16)
_U32 = np.uint64(32)
_U64 = np.uint64(64)
_NEWLINES8 = np.uint64(0x0A0A0A0A0A0A0A0A)
_ONES8 = np.uint64(0x0101010101010101)
_U7 = np.uint64(7)
_U56 = np.uint64(56)

# line kinds
BLANK = 0
COMMENT = 1
DATA = 2

# token status codes from _parse_token
_OK = 0
_SLOW = 1
_BAD = 2


def _separator_table() -> np.ndarray:
    table = np.zeros(256, np.bool_)
    # space, tab, comma, semicolon, carriage return, form feed, vertical tab
    for c in (32, 9, 44, 59, 13, 12, 11):
        table[c] = True
    return table


#: byte -> is a field separator; passed to the kernels as an argument
SEPARATORS = _separator_table()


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
def _special(buf, a, b, sign):
    """buf[a:b] as nan/inf in C's spellings (case-insensitive). Returns (status, value)."""
    if a >= b:
        return _BAD, 0.0
    if _match_word(buf, a, b, _INF) or _match_word(buf, a, b, _INFINITY):
        return _OK, sign * np.inf
    if b - a >= 3 and _match_word(buf, a, a + 3, _NAN):
        # nan, nan(ind), nan(snan), nan(0x...) as various C libraries print them
        if b - a == 3 or (buf[a + 3] == 40 and buf[b - 1] == 41):
            return _OK, np.nan
    return _BAD, 0.0


@intrinsic
def _load_u64(typingctx, arr, index):
    """The eight bytes ``arr[index:index + 8]`` as one little-endian uint64 (an unaligned load;
    the caller guarantees they are inside the array)."""
    sig = types.uint64(arr, index)

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        idx = context.cast(builder, args[1], signature.args[1], types.intp)
        ptr = builder.bitcast(builder.gep(ary.data, [idx]), ir.IntType(64).as_pointer())
        return builder.load(ptr, align=1)

    return sig, codegen


@njit(cache=True, inline="always")
def _eight_digits(x):
    """The value of eight decimal digits held one per byte of ``x`` (0-9, first digit in the
    lowest byte): two multiply-and-shift rounds instead of eight dependent multiply-adds."""
    x = x * _TEN + (x >> _U8)
    return (((x & _BYTE_PAIRS) * _MUL_HI) + (((x >> _U16) & _BYTE_PAIRS) * _MUL_LO)) >> _U32


@njit(cache=True, inline="always")
def _digits(buf, i, n, mant):
    """Append the run of decimal digits at ``buf[i:]`` to ``mant``; returns (mant, end).

    Eight bytes at a time where eight remain: the bytes that are digits are found with
    carry-free byte arithmetic, and up to eight of them are converted at once.
    """
    while i + 8 <= n:
        x = _load_u64(buf, i) ^ _ZEROS8  # digit bytes become 0-9
        stops = (((x & _LOW7) + _ADD_TEN) | x) & _HIGH  # high bit of each byte that is not a digit
        if stops == 0:
            mant = mant * 100000000 + np.int64(_eight_digits(x))
            i += 8
            continue
        k = np.int64(trailing_zeros(stops)) >> 3  # digits before the first non-digit
        if k > 0:
            # move the k digits to the top: the bytes shifted in are zeros, i.e. leading zero digits
            mant = mant * _POW10_INT[k] + np.int64(_eight_digits(x << (_U64 - _U8 * np.uint64(k))))
        return mant, i + k
    while i < n:
        d = np.int64(buf[i]) - 48
        if d < 0 or d > 9:
            break
        mant = mant * 10 + d
        i += 1
    return mant, i


@njit(cache=True)
def _count_newlines(buf, a, b):
    """The number of ``\\n`` bytes in ``buf[a:b]``, eight bytes at a time."""
    k = 0
    i = a
    while i + 8 <= b:
        y = _load_u64(buf, i) ^ _NEWLINES8  # newline bytes become 0
        zero = ~(((y & _LOW7) + _LOW7) | y | _LOW7)  # high bit of each zero byte, exactly
        k += np.int64(((zero >> _U7) * _ONES8) >> _U56)
        i += 8
    while i < b:
        if buf[i] == 10:
            k += 1
        i += 1
    return k


@njit(cache=True, inline="always")
def _field_end(buf, i, n, cls):
    while i < n and cls[buf[i]] == 0:
        i += 1
    return i


@njit(cache=True, inline="always")
def _scan_number(buf, a, n, cls):
    """Read the field that starts at ``a`` (not a separator) as a number, in one pass.

    Returns ``(status, value, end)``: status _OK, _SLOW (valid, but left for numpy's strtod)
    or _BAD; ``end`` is the position after the field.
    """
    i = a
    sign = 1.0
    c = buf[i]
    if c == 45:  # '-'
        sign = -1.0
        i += 1
    elif c == 43:  # '+'
        i += 1
    # all digits go into one int64; more than 18 could overflow and go to the slow path
    d0 = i
    mant, i = _digits(buf, i, n, np.int64(0))
    ndig = i - d0
    exp10 = 0
    if i < n and buf[i] == 46:  # '.'
        i += 1
        f0 = i
        mant, i = _digits(buf, i, n, mant)
        ndig += i - f0
        exp10 = f0 - i
    if ndig == 0:
        end = _field_end(buf, i, n, cls)
        if i > d0:  # a lone '.'
            return _BAD, 0.0, end
        status, value = _special(buf, i, end, sign)
        return status, value, end
    if i < n and cls[buf[i]] == 0:
        c = buf[i] | 32  # lower case
        if c != 101 and c != 100:  # 'e' or 'd'
            return _BAD, 0.0, _field_end(buf, i, n, cls)
        i += 1
        esign = 1
        if i < n and (buf[i] == 45 or buf[i] == 43):
            if buf[i] == 45:
                esign = -1
            i += 1
        e0 = i
        e = 0
        while i < n:
            d = np.int64(buf[i]) - 48
            if d < 0 or d > 9:
                break
            if e < 100000:
                e = e * 10 + d
            i += 1
        if i == e0 or (i < n and cls[buf[i]] == 0):
            return _BAD, 0.0, _field_end(buf, i, n, cls)
        exp10 += esign * e
    if ndig > 18:
        return _SLOW, 0.0, i
    if mant == 0:
        return _OK, sign * 0.0, i
    if mant > 9007199254740992 or exp10 > 22 or exp10 < -22:
        return _SLOW, 0.0, i
    m = float(mant)
    if exp10 >= 0:
        return _OK, sign * (m * _POW10[exp10]), i
    return _OK, sign * (m / _POW10[-exp10]), i


@njit(cache=True)
def _parse_token(buf, a, b, cls):
    """Parse the whole of buf[a:b] as one number. Returns (status, value)."""
    if a >= b or cls[buf[a]] != 0:
        return _BAD, 0.0
    status, value, end = _scan_number(buf, a, b, cls)
    if end != b:
        return _BAD, 0.0
    return status, value


@njit(cache=True)
def _parse_chunk(buf, a, b, body_start, row, ncols, cls, detail, out_t, kinds, nfound, bad, slow, starts, ends):
    """Parse the lines that start in ``buf[a:b]`` into their rows from ``row`` on (one chunk of
    :func:`parse_lines`); returns how many are not a clean row. A kernel of its own, not the body of
    the parallel loop: numba compiles the loop then in about 9 s, not 13 (the first import of a fresh
    install, the engine's first read of an assembly), and it parses as fast (bench/import_speed.py)."""
    n = buf.shape[0]
    trouble = 0
    p = a
    while p < b:
        if not (p == body_start or buf[p - 1] == 10):
            p += 1
            continue
        # a line starts at p
        if detail:
            starts[row] = p
        pos = p
        col = 0
        kind = BLANK
        clean = True
        while pos < n:
            ch = cls[buf[pos]]
            if ch == 2:
                break
            if ch == 1:
                pos += 1
                continue
            t0 = pos
            if col == 0:
                c0 = buf[t0]
                if c0 == 35 or c0 == 37 or c0 == 33 or (c0 == 47 and t0 + 1 < n and buf[t0 + 1] == 47):
                    kind = COMMENT
                    while pos < n and buf[pos] != 10:
                        pos += 1
                    break
                kind = DATA
            if col >= ncols:
                pos = _field_end(buf, pos, n, cls)
            else:
                status, value, pos = _scan_number(buf, t0, n, cls)
                if status == _OK:
                    out_t[col, row] = value
                else:
                    out_t[col, row] = np.nan
                    clean = False
                    if detail:
                        if status == _SLOW:
                            slow[row] += 1
                        elif bad[row] < 0:
                            bad[row] = col
            col += 1
        if detail:
            ends[row] = pos
            kinds[row] = kind
            nfound[row] = col
        if not clean or kind != DATA or col != ncols:
            trouble += 1
        for j in range(col, ncols):
            out_t[j, row] = np.nan
        row += 1
        p = pos + 1
    return trouble


@njit(cache=True, parallel=True)
def parse_lines(buf, body_start, ncols, cls, detail):
    """Parse every line of ``buf[body_start:]`` into an (nlines, ncols) float64 array.

    One pass, in parallel over 64 chunks of the buffer: a chunk first counts the lines that
    start in it (so each knows its first row), then parses them. ``cls`` maps a byte to 0
    (part of a field), 1 (separator) or 2 (line end).

    With ``detail`` False only the values and the number of lines that are not a clean row are
    kept (a clean row: data, ``ncols`` fields, every one converted here): the common case
    allocates and writes nothing per line but the values. With ``detail`` True the per-line
    arrays below say what each line holds (they have length 0 otherwise).

    Returns
    -------
    out : (nlines, ncols) float64, column-major (Fortran order)
    trouble : int
        Lines that are blank, comments, of another field count, or hold a field that is not a
        number or was left for :func:`collect_slow`.
    kinds : (nlines,) int8
        BLANK, COMMENT or DATA; only DATA rows of ``out`` are meaningful.
    nfound : (nlines,) int32
        Fields found on the line; a DATA row is valid only when this equals ``ncols``.
    bad : (nlines,) int32
        -1, or the 0-based column of the first field that is not a number.
    slow : (nlines,) int32
        Fields of the line left for :func:`collect_slow` (left as NaN in ``out`` until filled).
    starts, ends : (nlines,) int64
        Byte range of each line without its line end.
    """
    n = buf.shape[0]
    nchunks = 64
    span = n - body_start
    size = (span + nchunks - 1) // nchunks
    counts = np.zeros(nchunks + 1, np.int64)
    for c in prange(nchunks):
        a = min(body_start + c * size, n)
        b = min(a + size, n)
        # lines starting in [a, b): the first line, and one after each newline in [a-1, b-1)
        k = 1 if (c == 0 and a < n) else 0
        counts[c + 1] = k + _count_newlines(buf, max(a - 1, body_start), b - 1)
    first = np.cumsum(counts)
    nlines = first[nchunks]
    # column-major: each column is contiguous, so the store and the Increment take it without a copy
    out_t = np.empty((ncols, nlines), np.float64)
    m = nlines if detail else 0
    kinds = np.zeros(m, np.int8)
    nfound = np.zeros(m, np.int32)
    bad = np.full(m, -1, np.int32)
    slow = np.zeros(m, np.int32)
    starts = np.empty(m, np.int64)
    ends = np.empty(m, np.int64)
    troubles = np.zeros(nchunks, np.int64)
    for c in prange(nchunks):
        a = min(body_start + c * size, n)
        b = min(a + size, n)
        troubles[c] = _parse_chunk(buf, a, b, body_start, first[c], ncols, cls, detail, out_t, kinds, nfound, bad,
                                   slow, starts, ends)
    return out_t.T, troubles.sum(), kinds, nfound, bad, slow, starts, ends


@njit(cache=True)
def collect_slow(buf, starts, ends, ncols, rows, nslow, sep, cls):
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
            while pos < end and sep[buf[pos]]:
                pos += 1
            a = pos
            while pos < end and not sep[buf[pos]]:
                pos += 1
            if a == pos:
                break
            status, value = _parse_token(buf, a, pos, cls)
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


def _class_table() -> np.ndarray:
    table = np.where(SEPARATORS, 1, 0).astype(np.int8)
    table[10] = 2
    return table


#: byte -> 0 field character, 1 separator, 2 line end
BYTE_CLASSES = _class_table()


def read_only(a: np.ndarray) -> np.ndarray:
    """A read-only view (no copy): the kernels see one array type whether the bytes came from a file
    read into memory or a read-only buffer, so each compiles once, not once per kind (seconds each)."""
    if a.flags.writeable:
        a = a.view()
        a.flags.writeable = False
    return a


def parse_body(buf: np.ndarray, body_start: int, ncols: int, detail: bool = False):
    """Parse the lines from ``body_start`` on, slow tokens included.

    Returns (values, kinds, nfound, bad) as :func:`parse_lines` does; when every line is a clean
    row of ``ncols`` numbers and ``detail`` is False, kinds, nfound and bad are None (the lines
    are then the rows, one for one).
    """
    buf = read_only(buf)
    if not detail:
        out, trouble, *_ = parse_lines(buf, body_start, ncols, BYTE_CLASSES, False)
        if trouble == 0:
            return out, None, None, None
    # something to look at line by line: parse (again), keeping what each line holds
    out, _, kinds, nfound, bad, slow, starts, ends = parse_lines(buf, body_start, ncols, BYTE_CLASSES, True)
    nslow = int(slow.sum())
    if nslow:
        rows = np.flatnonzero(slow).astype(np.int64)
        slots, where = collect_slow(buf, starts, ends, ncols, rows, nslow, SEPARATORS, BYTE_CLASSES)
        values = slots.view(f"S{SLOW_TOKEN_BYTES}").ravel().astype(np.float64)
        out[where // ncols, where % ncols] = values  # flat row-major indices into the column-major array
    return out, kinds, nfound, bad


def token_is_number(token: str) -> bool:
    """True when ``token`` is a number in any spelling the parser accepts."""
    data = np.frombuffer(token.encode("ascii", "replace"), np.uint8)
    if data.size == 0:
        return False
    status, _ = _parse_token(data, 0, data.size, BYTE_CLASSES)
    return status != _BAD
