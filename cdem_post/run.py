"""A run: a lazy, immutable sequence of increments with element identity.

``run = cdem_post.open(path)`` gives a :class:`Run`; ``run[i]`` an :class:`Increment`.

Element identity (BRIEF §2): row k of every increment is the same element. Elements created
later are appended, so an increment may have more rows than an earlier one; for a quantity that
needs a reference, the rows beyond the reference's row count are NaN. Elements with radius 0 (our
engine's eroded elements) or non-finite positions are *absent*.

Foreign writers may drop rows. With ``identity="strict"`` (the default) a run whose row count
shrinks can still be read increment by increment, but pairing two increments across the shrink
raises :class:`~cdem_post.errors.IdentityError`. With ``identity="match"`` identity is recovered
by matching each element to the nearest element of the previous increment with the same layer and
radius (within one maximum radius); the increment is then re-ordered to the previous one's rows,
with removed elements absent. An ambiguous match is refused, never guessed.
"""

from __future__ import annotations

import os
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pandas as pd
from numba import njit
from scipy.spatial import cKDTree

from cdem_post.errors import CdemInputError, IdentityError
from cdem_post.readers import reader_for
from cdem_post.readers.base import FrameInfo, RawIncrement, Reader
from cdem_post.store import MAGIC, Store

IDENTITY_MODES = ("strict", "match")


@njit(cache=True, inline="always")
def is_present(x, y, radius):
    """An element exists at an increment: a finite position and a radius that is not 0."""
    return np.isfinite(x) and np.isfinite(y) and radius != 0.0


@njit(cache=True)
def _present(x, y, radius):
    """:func:`is_present` of every element, in one pass."""
    out = np.empty(x.shape[0], np.bool_)
    for i in range(x.shape[0]):
        out[i] = is_present(x[i], y[i], radius[i])
    return out


@dataclass(frozen=True, eq=False)
class Increment:
    """One increment: per-element arrays (read-only) and metadata.

    Attributes
    ----------
    index : int
        0-based position in the run.
    number : int
        The increment number N of ``modelresults<N>.txt``.
    step, time, displacement : float or None
        Solver step, model time (s) and net boundary displacement (m; axial strain for a
        biaxial test) when the writer gave them.
    source : str
        The file it came from.
    columns : tuple of str
        Column names; always ``x y radius layer`` (metres, metres, metres, integer), then
        ``sxx syy sxy`` (Pa, compression positive) when present, then any extras.
    """

    index: int
    number: int
    step: float | None
    time: float | None
    displacement: float | None
    source: str
    columns: tuple[str, ...]
    arrays: tuple[np.ndarray, ...]  # one read-only array per column (views: no copy from the store)

    def __post_init__(self):
        for a in self.arrays:
            if a.flags.writeable:
                a.flags.writeable = False

    @cached_property
    def values(self) -> np.ndarray:
        """The increment as one (rows, columns) float64 matrix (read-only; assembled on first use)."""
        v = np.column_stack(self.arrays) if self.arrays else np.empty((0, 0))
        v.flags.writeable = False
        return v

    def __len__(self) -> int:
        return self.arrays[0].shape[0]

    def column(self, name: str) -> np.ndarray:
        """A column by name (read-only view)."""
        try:
            j = self.columns.index(name)
        except ValueError:
            raise AttributeError(f"increment {self.number} has no column {name!r} "
                                 f"(it has {', '.join(self.columns)})") from None
        return self.arrays[j]

    def __getattr__(self, name: str):
        if name.startswith("_") or name in ("values", "columns", "arrays"):
            raise AttributeError(name)
        return self.column(name)

    @property
    def x(self) -> np.ndarray:
        """x of element centres (m)."""
        return self.arrays[0]

    @property
    def y(self) -> np.ndarray:
        """y of element centres (m), up positive."""
        return self.arrays[1]

    @property
    def radius(self) -> np.ndarray:
        """Element radii (m); 0 for absent (eroded) elements, NaN when the format has none."""
        return self.arrays[2]

    @cached_property
    def layer(self) -> np.ndarray:
        """Layer numbers (int64); ``<= 0`` marks wall elements."""
        a = self.arrays[3].astype(np.int64)
        a.flags.writeable = False
        return a

    @property
    def has_stress(self) -> bool:
        return "sxx" in self.columns

    @cached_property
    def present(self) -> np.ndarray:
        """True for elements that exist in this increment."""
        m = _present(self.x, self.y, self.radius)
        m.flags.writeable = False
        return m

    @cached_property
    def is_wall(self) -> np.ndarray:
        """True for wall (boundary) elements (layer <= 0)."""
        m = self.arrays[3] <= 0  # layers are whole numbers (the readers check): no int copy needed
        m.flags.writeable = False
        return m

    @property
    def table(self) -> pd.DataFrame:
        """The increment as a DataFrame (a copy), one row per element."""
        df = pd.DataFrame(np.array(self.values), columns=list(self.columns))
        df["layer"] = self.layer
        return df

    def __repr__(self) -> str:
        extra = f", displacement={self.displacement}" if self.displacement is not None else ""
        return f"<Increment {self.index} (number {self.number}): {len(self)} elements{extra}>"


class Run(Sequence):
    """A lazy, immutable sequence of :class:`Increment` (see the module docstring).

    Made by :func:`cdem_post.open`; not usually constructed directly.
    """

    def __init__(self, reader: Reader | None, store: Store | None = None, identity: str = "strict",
                 cache_size: int = 4):
        if identity not in IDENTITY_MODES:
            raise CdemInputError(f"identity {identity!r}: expected 'strict' or 'match'")
        if reader is None and store is None:
            raise ValueError("a run needs a reader or a store")
        self.reader = reader
        self.identity = identity
        self._store = store
        self._store_stat = _stat(store.path) if store is not None else None
        self._cache: OrderedDict[int, RawIncrement] = OrderedDict()
        self._cache_size = cache_size
        self._maps: dict[int, np.ndarray | None] = {}
        self._row_counts: dict[int, int] = {}  # increments parsed once: their row counts, for check_pair
        self._results: OrderedDict[tuple, tuple[dict, int]] = OrderedDict()  # remembered(): key -> (value, bytes)
        self._frames: list[FrameInfo] = []
        self._stored = 0
        self._params: dict | None = None
        self.refresh()


    # -- discovery -------------------------------------------------------------------------
    @property
    def path(self) -> str:
        return self.reader.path if self.reader is not None else self._store.info["source"]

    @property
    def format(self) -> str:
        return self.reader.format_name if self.reader is not None else self._store.info["options"]["format"]

    @property
    def store(self) -> Store | None:
        return self._store

    @property
    def stored(self) -> int:
        """How many leading increments are read from the store."""
        return self._stored

    def _store_frames(self) -> list[FrameInfo]:
        return [FrameInfo(number=e["number"], path=os.path.join(self._store.info["source_dir"], e["file"]),
                          size=e["size"], mtime_ns=e["mtime_ns"], part=e["part"]) for e in self._store.entries]

    def refresh(self) -> int:
        """Look for new increments (and a newer store); returns how many increments were added.

        Increments whose file changed since they were read (a writer that rewrote its last
        file) are read again.
        """
        if self._store is not None and _stat(self._store.path) != self._store_stat:
            try:
                self._store = Store.open(self._store.path)
                self._store_stat = _stat(self._store.path)
            except CdemInputError:
                self._store = None
        old = self._frames
        frames = self.reader.frames() if self.reader is not None else self._store_frames()
        # how many leading frames the store holds unchanged
        stored = self._store.current_prefix(frames) if self._store is not None else 0
        same = 0
        for a, b in zip(old, frames):
            if a.key != b.key:
                break
            same += 1
        for i in [k for k in self._cache if k >= same]:
            del self._cache[i]
        for i in [k for k in self._maps if k >= same]:
            del self._maps[i]
        for i in [k for k in self._row_counts if k >= same]:
            del self._row_counts[i]
        for key in [k for k in self._results if any(isinstance(v, int) and v >= same for v in k[1:3])]:
            del self._results[key]  # a result of an increment that changed
        self._frames = frames
        self._stored = stored
        self._params = None
        self.__dict__.pop("numbers", None)
        return max(len(frames) - len(old), 0)

    def __len__(self) -> int:
        return len(self._frames)

    #: the most that :meth:`remembered` keeps (bytes of arrays)
    RESULTS_MAX_BYTES = 256 * 2 ** 20

    def remembered(self, key: tuple, compute) -> dict:
        """``compute()`` (a dict of arrays) the first time for ``key``, its remembered value afterwards.

        ``key`` = (kind, current index, reference index, options...): an analysis' result of one pair
        of increments, kept for the life of the run (least recently used first out beyond
        :attr:`RESULTS_MAX_BYTES`; dropped when one of its increments' files changes). The arrays are
        made read-only: callers share them."""
        if key in self._results:
            self._results.move_to_end(key)
            return self._results[key][0]
        value = compute()
        size = 0
        for a in value.values():
            if isinstance(a, np.ndarray):
                a.flags.writeable = False
                size += a.nbytes
        self._results[key] = (value, size)
        total = sum(n for _, n in self._results.values())
        while total > self.RESULTS_MAX_BYTES and len(self._results) > 1:
            _, (_, n) = self._results.popitem(last=False)
            total -= n
        return value

    @cached_property
    def numbers(self) -> np.ndarray:
        """Increment numbers N, in run order."""
        return np.array([f.number for f in self._frames], dtype=np.int64)

    @property
    def frames(self) -> list[FrameInfo]:
        return list(self._frames)

    @property
    def parameters(self) -> dict:
        """Model parameters (``model_parameters.txt`` / ``runtime.txt``), possibly empty."""
        if self._params is None:
            if self.reader is not None:
                self._params = self.reader.parameters()
            else:
                self._params = dict(self._store.info.get("parameters", {}))
        return self._params

    @property
    def equilibration_increment(self) -> int | None:
        """0-based index of the increment that ends equilibration, or None when unknown."""
        n = self.parameters.get("equilibration_increment")
        if not isinstance(n, (int, float)) or isinstance(n, bool):
            return None
        hits = np.flatnonzero(self.numbers == int(n))
        return int(hits[0]) if hits.size else None

    def is_complete(self) -> bool:
        """True when the writer left its completion (or failure) marker."""
        return self.reader.is_complete() if self.reader is not None else True

    # -- reading ---------------------------------------------------------------------------
    def _index(self, i) -> int:
        n = len(self)
        if isinstance(i, (np.integer,)):
            i = int(i)
        if not isinstance(i, int):
            raise TypeError(f"increment index must be an integer, not {type(i).__name__}")
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError(f"increment index {i} out of range: the run has {n} increments")
        return i

    def raw(self, i: int) -> RawIncrement:
        """The increment as parsed (before identity matching)."""
        i = self._index(i)
        if i < self._stored:
            e = self._store.entries[i]
            return RawIncrement(values=self._store.array(i), columns=tuple(e["columns"]), meta=e["meta"])
        if i in self._cache:
            self._cache.move_to_end(i)
            return self._cache[i]
        raw = self.reader.read(self._frames[i])
        raw.values.flags.writeable = False
        self._cache[i] = raw
        while len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return raw

    def rows(self, i: int) -> int:
        """Row count of increment ``i`` as written (cheap when stored)."""
        i = self._index(i)
        if i < self._stored:
            return int(self._store.entries[i]["shape"][0])
        if i not in self._row_counts:
            self._row_counts[i] = int(self.raw(i).values.shape[0])
        return self._row_counts[i]

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        i = self._index(i)
        rowmap = self._row_map(i)
        if i < self._stored and rowmap is None:  # straight from the store's column blocks, no copy
            e = self._store.entries[i]
            columns, meta = tuple(e["columns"]), e["meta"]
            arrays = self._store.columns(i)
        else:
            raw = self.raw(i)
            values = raw.values if rowmap is None else self._apply_map(i, rowmap, raw)
            columns, meta = raw.columns, raw.meta
            arrays = tuple(values[:, j] for j in range(values.shape[1]))
        disp = meta.get("displacement")
        if disp is None:
            disp = self._displacement_from_parameters(self._frames[i].number)
        return Increment(index=i, number=self._frames[i].number, step=meta.get("step"), time=meta.get("time"),
                         displacement=disp, source=self._frames[i].path, columns=columns, arrays=arrays)

    def _displacement_from_parameters(self, number: int) -> float | None:
        p = self.parameters
        interval, eq = p.get("display_interval"), p.get("equilibration_increment")
        if isinstance(interval, (int, float)) and isinstance(eq, (int, float)) and not isinstance(interval, bool):
            return max(number - int(eq), 0) * float(interval)
        return None

    # -- identity --------------------------------------------------------------------------
    def check_pair(self, reference: int, current: int) -> None:
        """Raise :class:`IdentityError` when rows of the two increments are not the same elements."""
        a, b = sorted((self._index(reference), self._index(current)))
        if self.identity == "match":
            return
        prev = self.rows(a)
        for k in range(a + 1, b + 1):
            n = self.rows(k)
            if n < prev:
                raise IdentityError(
                    f"increment {k} (number {self._frames[k].number}) has {n} rows, fewer than the "
                    f"{prev} of increment {k - 1}: the writer removed elements, so rows no longer pair "
                    "the same elements. Open with identity='match' (cdem-post --match-identity) to "
                    "recover identity by matching positions, layers and radii.", self._frames[k].path)
            prev = n

    def _row_map(self, i: int) -> np.ndarray | None:
        if self.identity != "match" or i == 0:
            return None
        if i in self._maps:
            return self._maps[i]
        start = max([k for k in self._maps if k < i], default=0)
        for k in range(start + 1, i + 1):
            if k not in self._maps:
                self._maps[k] = self._match(k)
        return self._maps[i]

    def _canonical_values(self, k: int) -> np.ndarray:
        raw = self.raw(k)
        m = self._row_map(k)
        return raw.values if m is None else self._apply_map(k, m, raw)

    def _apply_map(self, k: int, rowmap: np.ndarray, raw: RawIncrement) -> np.ndarray:
        prev = self._canonical_values(k - 1)
        out = np.full((rowmap.size, raw.values.shape[1]), np.nan)
        have = rowmap >= 0
        out[have] = raw.values[rowmap[have]]
        lost = np.flatnonzero(~have)
        out[lost, 2] = 0.0
        out[lost, 3] = prev[lost, 3]
        out.flags.writeable = False
        return out

    def _match(self, k: int) -> np.ndarray | None:
        prev_map = self._maps.get(k - 1)
        prev = self._canonical_values(k - 1)
        raw = self.raw(k).values
        if prev_map is None and raw.shape[0] >= prev.shape[0]:
            return None
        path = self._frames[k].path
        pres = np.isfinite(prev[:, 0]) & np.isfinite(prev[:, 1]) & (prev[:, 2] != 0)
        rmax = np.nanmax(np.concatenate([prev[:, 2], raw[:, 2]]))
        if not np.isfinite(rmax) or rmax <= 0:
            raise IdentityError("cannot match elements without radii", path)
        cand = np.flatnonzero(pres)
        tree = cKDTree(prev[cand, :2])
        kq = min(8, cand.size)
        dist, idx = tree.query(raw[:, :2], k=kq, distance_upper_bound=rmax)
        dist = dist.reshape(raw.shape[0], kq)
        idx = idx.reshape(raw.shape[0], kq)
        ok = np.isfinite(dist)
        safe = np.where(ok, idx, 0)
        p = cand[safe]
        ok &= (prev[p, 3] == raw[:, None, 3]) & (prev[p, 2] == raw[:, None, 2])
        first = np.argmax(ok, axis=1)
        found = ok[np.arange(raw.shape[0]), first]
        partner = np.where(found, p[np.arange(raw.shape[0]), first], -1)
        matched = partner[partner >= 0]
        if np.unique(matched).size != matched.size:
            raise IdentityError(f"cannot recover element identity at increment {k}: "
                                f"{matched.size - np.unique(matched).size} elements match the same "
                                "element of the previous increment", path)
        unmatched = np.flatnonzero(partner < 0)
        rowmap = np.full(prev.shape[0] + unmatched.size, -1, np.int64)
        rowmap[partner[partner >= 0]] = np.flatnonzero(partner >= 0)
        rowmap[prev.shape[0]:] = unmatched
        return rowmap

    def __repr__(self) -> str:
        return f"<Run {self.path!r}: {len(self)} increments, {self.format}>"


def _stat(path: str) -> tuple | None:
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return None
    return (st.st_size, st.st_mtime_ns)


def is_store_file(path: str) -> bool:
    if not os.path.isfile(path):
        return False
    with open(path, "rb") as fh:
        return fh.read(len(MAGIC)) == MAGIC


def open_run(path, *, store: str | os.PathLike | None = None, use_store: bool = True,
             identity: str = "strict", format: str | None = None, pattern: str | None = None,
             columns=None, layout: str | None = None, frame: str | None = None) -> Run:
    """Open a run folder, a store file or a displacement table.

    Parameters
    ----------
    path : path-like
        A run folder (cdem2D or ``cdem-engine``), a store written by ``cdem-post import``, or a
        displacement table (``x y ux uy`` or ``layer x0 y0 ux uy radius``).
    store : path-like, optional
        The store to use (default ``PATH/.cdem/run.cdemstore``). While it is current its
        increments are memory-mapped instead of parsed; newer files are parsed.
    use_store : bool
        False ignores any store.
    identity : {"strict", "match"}
        How to treat a writer that removes rows (module docstring).
    format, pattern, columns, layout, frame
        Reader options: see :mod:`cdem_post.readers`.
    """
    path = os.fspath(path)
    if is_store_file(path):
        st = Store.open(path)
        src = st.info.get("source")
        reader = None
        if src and os.path.exists(src):
            opts = {k: v for k, v in st.info["options"].items() if k != "format"}
            reader = reader_for(src, format=st.info["options"]["format"], **opts)
        return Run(reader, st, identity=identity)
    reader = reader_for(path, format=format, pattern=pattern, columns=columns, layout=layout, frame=frame)
    st = None
    if use_store:
        spath = os.fspath(store) if store is not None else reader.default_store_path()
        if os.path.exists(spath):
            try:
                candidate = Store.open(spath)
            except CdemInputError:
                candidate = None  # a damaged store is ignored; import rewrites it
            if candidate is not None and candidate.info.get("options") == reader.store_options():
                st = candidate
    return Run(reader, st, identity=identity)
