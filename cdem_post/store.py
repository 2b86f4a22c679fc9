"""The simulation store: one compact binary file holding every parsed increment.

Layout (little-endian)::

    0   16 bytes  magic  b"CDEMSTORE\\x00v2\\x00\\x00\\x00\\x00"
    16  24 bytes  superblock: index offset (u64), index length (u64), CRC-32 of the index (u32),
                  CRC-32 of the first 20 superblock bytes (u32)
    64  ...       data: column blocks, each ``rows`` float64 values at an offset that is a multiple
                  of 64
    ...           index: UTF-8 JSON — store options, run parameters, and per increment its file
                  name, size, mtime, shape, column names, the offset of each column's block and
                  metadata

A column is stored once for as long as it does not change: an increment whose column is bit for bit
the previous increment's (radius and layer, until elements are added or eroded; stress columns of a
run at rest) points at the earlier block. Values are exact float64; reading an increment assembles
its matrix from its blocks.

Growing a store appends the new matrices and a new index after the old index, flushes them to
disk, then rewrites the 24-byte superblock and flushes again. Until the superblock is rewritten the
old one still points at the old, untouched index, so an import that is interrupted at any moment
leaves the previous store valid; what was written after the last commit is truncated away when
the writer closes (:class:`StoreWriter`). Reopening reads the superblock and the index and
memory-maps the data: it costs milliseconds whatever the size.
"""

from __future__ import annotations

import json
import os
import struct
import tempfile
import zlib

import numpy as np
from numba import njit

from cdem_post.errors import CdemInputError

MAGIC = b"CDEMSTORE\x00v2\x00\x00\x00\x00"
_SUPER = struct.Struct("<QQII")
_DATA_START = 64
_ALIGN = 64
VERSION = 2


def _align(n: int) -> int:
    return (n + _ALIGN - 1) // _ALIGN * _ALIGN


class Store:
    """An open store (read-only view).

    Attributes
    ----------
    path : str
    info : dict
        ``options`` (the reader options it was made with), ``source`` (the path it was imported
        from), ``parameters``.
    entries : list of dict
        One per increment, in order.
    """

    def __init__(self, path: str, info: dict, entries: list[dict], index_end: int):
        self.path = path
        self.info = info
        self.entries = entries
        self._index_end = index_end
        self._map: np.ndarray | None = None

    @classmethod
    def open(cls, path: str | os.PathLike) -> "Store":
        """Open a store; raises :class:`CdemInputError` when it is not a valid store."""
        path = os.fspath(path)
        try:
            with open(path, "rb") as fh:
                head = fh.read(_DATA_START)
                if len(head) >= 16 and head[:9] == MAGIC[:9] and head[:16] != MAGIC:
                    raise CdemInputError(f"store format {head[10:12].decode(errors='replace')} is not this "
                                         f"version's ({MAGIC[10:12].decode()}); re-import the run", path)
                if len(head) < 16 + _SUPER.size or head[:16] != MAGIC:
                    raise CdemInputError("is not a cdem store (wrong magic bytes)", path)
                off, length, crc_index, crc_super = _SUPER.unpack(head[16:16 + _SUPER.size])
                if zlib.crc32(head[16:16 + 20]) != crc_super:
                    raise CdemInputError("store superblock is damaged; re-import the run "
                                         "(cdem-post import FOLDER)", path)
                fh.seek(off)
                raw = fh.read(length)
        except FileNotFoundError:
            raise CdemInputError("no such store", path) from None
        if len(raw) != length or zlib.crc32(raw) != crc_index:
            raise CdemInputError("store index is damaged; re-import the run", path)
        doc = json.loads(raw.decode("utf-8"))
        if doc.get("version") != VERSION:
            raise CdemInputError(f"store version {doc.get('version')} is not supported "
                                 f"(this is version {VERSION}); re-import the run", path)
        return cls(path, doc["info"], doc["entries"], off + length)

    @staticmethod
    def entry_key(e: dict) -> tuple:
        """The (file, part, size, mtime_ns) an entry was parsed from, comparable to ``FrameInfo.key``."""
        return (e["file"], e["part"], e["size"], e["mtime_ns"])

    def current_prefix(self, frames) -> int:
        """How many leading ``frames`` this store holds unchanged (same file, size and mtime)."""
        n = 0
        for f, e in zip(frames, self.entries):
            if f.key != self.entry_key(e):
                break
            n += 1
        return n

    def _block(self, offset: int, rows: int) -> np.ndarray:
        if self._map is None:
            self._map = np.memmap(self.path, dtype=np.uint8, mode="r")
        return self._map[offset:offset + rows * 8].view(np.float64)

    def column(self, i: int, j: int) -> np.ndarray:
        """Column ``j`` of increment ``i`` (a read-only memory map, no copy)."""
        e = self.entries[i]
        rows = e["shape"][0]
        return self._block(e["blocks"][j], rows) if rows else np.empty(0)

    def columns(self, i: int) -> tuple[np.ndarray, ...]:
        """Every column of increment ``i`` (read-only memory maps, no copy)."""
        return tuple(self.column(i, j) for j in range(len(self.entries[i]["blocks"])))

    def array(self, i: int) -> np.ndarray:
        """The (rows, columns) float64 matrix of increment ``i``, assembled from its column blocks."""
        out = np.empty(tuple(self.entries[i]["shape"]))
        for j, col in enumerate(self.columns(i)):
            out[:, j] = col
        return out

    def live_bytes(self, upto: int | None = None) -> int:
        """Bytes of the distinct column blocks the first ``upto`` increments use."""
        seen = {}
        for e in self.entries[:upto]:
            for offset in e["blocks"]:
                seen[offset] = e["shape"][0] * 8
        return sum(seen.values())

    def close(self) -> None:
        self._map = None


def _fsync(fh) -> None:
    fh.flush()
    os.fsync(fh.fileno())


def _index_bytes(info: dict, entries: list[dict]) -> bytes:
    return json.dumps({"version": VERSION, "info": info, "entries": entries},
                      separators=(",", ":")).encode("utf-8")


def _superblock(offset: int, index: bytes) -> bytes:
    head = struct.pack("<QQI", offset, len(index), zlib.crc32(index))
    return head + struct.pack("<I", zlib.crc32(head))


@njit(cache=True)
def _equal_words(a, b):
    # stops at the first difference: a column that moved is told apart at its first element
    for i in range(a.shape[0]):
        if a[i] != b[i]:
            return False
    return True


def _same(a: np.ndarray, b: np.ndarray | None) -> bool:
    """Bit-for-bit equal (NaNs and signed zeros included)."""
    return b is not None and a.shape == b.shape and bool(_equal_words(a.view(np.uint64), b.view(np.uint64)))


class StoreWriter:
    """Writes increments into a store as they are parsed.

    Each increment's column blocks go to the file at once, so an import holds one parsed increment
    in memory, not a batch; a column bit for bit equal to the previous increment's is not written
    again but points at that block. :meth:`commit` makes everything added so far the store's content
    (crash-safe as described in the module doc); :meth:`close` drops what was added since the last
    commit.

    Parameters
    ----------
    path : path-like
        The store file.
    store : Store or None
        The store now at ``path`` (None: none yet, or not one to keep).
    keep : int
        How many of its first increments stay. When more than half of the file would be dead space,
        they are copied into a new, compact file that replaces the old one at the first commit.
    """

    def __init__(self, path: str | os.PathLike, store: Store | None = None, keep: int = 0):
        self.path = os.fspath(path)
        self.entries: list[dict] = []
        self.pending = 0  # increments added since the last commit
        self._prev: tuple[dict, list[np.ndarray]] | None = None
        self._temp: str | None = None
        size = os.path.getsize(store.path) if store is not None else 0
        if store is not None and size <= 2 * store.live_bytes(keep) + (64 << 10):
            self.entries = [dict(e) for e in store.entries[:keep]]
            if keep:
                last = self.entries[-1]
                self._prev = (last, [np.array(store.column(keep - 1, j)) for j in range(len(last["columns"]))])
            start = _align(max(size, store._index_end))
            store.close()
            self._fh = open(self.path, "r+b")
            self._committed_end = size
        else:  # a new file, written under a temporary name until the first commit
            folder = os.path.dirname(os.path.abspath(self.path))
            os.makedirs(folder, exist_ok=True)
            fd, self._temp = tempfile.mkstemp(prefix=".tmp-", suffix=".cdemstore", dir=folder)
            self._fh = os.fdopen(fd, "w+b")
            self._fh.write(MAGIC + b"\x00" * (_DATA_START - len(MAGIC)))
            start = _DATA_START
            self._committed_end = 0
        self._pos = start
        if self._temp is not None and store is not None:
            try:
                for i in range(keep):  # compaction: the kept increments, each unchanged column once
                    self.add(store.array(i), store.entries[i])
            except BaseException:
                self.close()
                raise
            store.close()

    def add(self, values: np.ndarray, entry: dict) -> None:
        """Write one increment: its (rows, columns) float64 values and its index entry (``columns``
        names its columns; ``shape`` and ``blocks`` are filled in here)."""
        arr = np.asarray(values, dtype="<f8")  # parsed increments are column-major: columns copy-free
        e = dict(entry)
        names = list(e["columns"])
        prev_entry, prev_cols = self._prev if self._prev is not None else (None, [])
        prev_names = list(prev_entry["columns"]) if prev_entry is not None else []
        blocks, cols = [], []
        for j, name in enumerate(names):
            col = np.ascontiguousarray(arr[:, j])
            k = prev_names.index(name) if name in prev_names else -1
            if k >= 0 and _same(col, prev_cols[k]):
                blocks.append(prev_entry["blocks"][k])
            else:
                self._pos = _align(self._pos)
                self._fh.seek(self._pos)
                self._fh.write(memoryview(col).cast("B"))
                blocks.append(self._pos)
                self._pos += col.nbytes
            cols.append(col)
        e["shape"] = list(arr.shape)
        e["blocks"] = blocks
        self.entries.append(e)
        self._prev = (e, cols)
        self.pending += 1

    def commit(self, info: dict) -> Store:
        """Make the increments added so far, and ``info``, the store's content; returns it opened.

        Data and index are flushed to disk before the superblock points at the new index (one more
        flush after it), so a crash at any moment leaves the previous store valid."""
        index = _index_bytes(info, self.entries)
        off = _align(self._pos)
        self._fh.seek(off)
        self._fh.write(index)
        if self._temp is not None:  # nothing points at this file yet: one flush, then the rename
            self._fh.seek(16)
            self._fh.write(_superblock(off, index))
            _fsync(self._fh)
            os.replace(self._temp, self.path)
            self._temp = None
        else:
            _fsync(self._fh)
            self._fh.seek(16)
            self._fh.write(_superblock(off, index))
            _fsync(self._fh)
        self._pos = self._committed_end = off + len(index)  # later data goes after this index
        self.pending = 0
        return Store.open(self.path)

    def close(self) -> None:
        """Close the file, dropping what was added since the last commit."""
        if self._fh.closed:
            return
        try:
            if self._temp is None and self.pending:
                self._fh.truncate(self._committed_end)  # past the index the superblock points at
        finally:
            self._fh.close()
            if self._temp is not None and os.path.exists(self._temp):
                os.unlink(self._temp)
            self._temp = None
