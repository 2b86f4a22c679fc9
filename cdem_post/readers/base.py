"""The common reader interface.

A reader knows one input format and nothing else. It lists the increments (frames) it can see
now — cheaply, without parsing them — and parses one on request into a :class:`RawIncrement`.
Readers hold no cursor: reading frame 7 twice gives equal results, in any order.
"""

from __future__ import annotations

import os
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numba import njit

from cdem_post.errors import CdemInputError

#: the per-element columns every increment has, in this order
CORE_COLUMNS = ("x", "y", "radius", "layer")
#: stress columns, N/m² (Pa for the unit thickness), compression positive
STRESS_COLUMNS = ("sxx", "syy", "sxy")
#: default layouts of increment files by field count (BRIEF §2)
DEFAULT_LAYOUTS = {4: CORE_COLUMNS, 7: CORE_COLUMNS + STRESS_COLUMNS}
#: names that drop a column in a ``--columns`` map
SKIP_NAMES = ("-", "_", "skip")


@dataclass(frozen=True)
class FrameInfo:
    """One increment as a reader sees it, before parsing.

    Attributes
    ----------
    number : int
        The increment number N (from ``modelresults<N>.txt``, or the position).
    path : str
        The file holding it.
    size, mtime_ns : int
        The file's size and modification time when listed: the store uses them to know
        whether its copy is current.
    part : int
        Which increment of a multi-increment file (displacement tables hold two).
    """

    number: int
    path: str
    size: int
    mtime_ns: int
    part: int = 0

    @property
    def key(self) -> tuple:
        return (os.path.basename(self.path), self.part, self.size, self.mtime_ns)


@dataclass(frozen=True)
class RawIncrement:
    """A parsed increment: a float64 matrix with named columns and what the header said.

    ``values`` has one row per element and the columns named by ``columns``; it always holds
    at least :data:`CORE_COLUMNS` (radius NaN where the format has no radius).
    """

    values: np.ndarray
    columns: tuple[str, ...]
    meta: dict = field(default_factory=dict)


def parse_column_map(spec: str | None) -> tuple[str, ...] | None:
    """Validate a ``--columns`` map such as ``x,y,radius,layer,sxx,syy,sxy``.

    ``-`` (or ``_``/``skip``) drops a column; names other than the standard ones are kept as
    extra per-element columns.
    """
    if spec is None:
        return None
    if isinstance(spec, (list, tuple)):
        names = tuple(str(n).strip() for n in spec)
    else:
        names = tuple(n.strip() for n in str(spec).split(","))
    if not names or any(not n for n in names):
        raise CdemInputError(f"--columns {spec!r}: empty column name; expected a comma-separated list "
                             "such as x,y,radius,layer,sxx,syy,sxy")
    kept = [n for n in names if n not in SKIP_NAMES]
    for n in kept:
        if not n.replace("_", "a").isalnum() or n[0].isdigit():
            raise CdemInputError(f"--columns {spec!r}: {n!r} is not a valid column name "
                                 "(letters, digits and _; '-' skips a column)")
    dup = sorted({n for n in kept if kept.count(n) > 1})
    if dup:
        raise CdemInputError(f"--columns {spec!r}: column {dup[0]!r} given twice")
    missing = [n for n in ("x", "y", "radius", "layer") if n not in kept]
    if missing:
        raise CdemInputError(f"--columns {spec!r}: missing {', '.join(missing)}; every increment needs "
                             "x, y, radius and layer (use - to skip columns you do not need)")
    stress = [n for n in STRESS_COLUMNS if n in kept]
    if stress and len(stress) != 3:
        raise CdemInputError(f"--columns {spec!r}: give all of sxx, syy, sxy or none of them")
    return names


def layout_for(ncols: int, columns: tuple[str, ...] | None, path: str) -> tuple[str, ...]:
    """The column names for a file with ``ncols`` fields."""
    if columns is not None:
        if len(columns) != ncols:
            raise CdemInputError(f"has {ncols} columns but --columns names {len(columns)} "
                                 f"({','.join(columns)})", path)
        return columns
    if ncols in DEFAULT_LAYOUTS:
        return DEFAULT_LAYOUTS[ncols]
    hint = ""
    if ncols == 5:
        hint = (" A 3-D cdem3D file has x y z radius layer: this toolkit is 2-D, use "
                "--columns x,-,y,radius,layer for the x-z section or x,y,-,radius,layer for x-y.")
    raise CdemInputError(f"has {ncols} columns; the default layouts are 4 (x y radius layer) and 7 "
                         f"(x y radius layer sxx syy sxy). Give the layout with --columns, e.g. "
                         f"--columns x,y,radius,layer,{','.join(['-'] * max(ncols - 4, 1))}.{hint}", path)


def select_columns(values: np.ndarray, names: tuple[str, ...], path: str,
                   line_of_row: Callable[[int], int] | None) -> tuple[np.ndarray, tuple[str, ...]]:
    """Reorder parsed columns to the standard order and check what they hold."""
    keep = [i for i, n in enumerate(names) if n not in SKIP_NAMES]
    kept = [names[i] for i in keep]
    order = [kept.index(n) for n in CORE_COLUMNS]
    order += [kept.index(n) for n in STRESS_COLUMNS if n in kept]
    order += [i for i, n in enumerate(kept) if n not in CORE_COLUMNS + STRESS_COLUMNS]
    cols = np.asarray(keep)[order]
    if np.array_equal(cols, np.arange(values.shape[1])):
        out = values  # already in the standard order: no copy
    else:
        out = np.ascontiguousarray(values[:, cols])
    out_names = tuple(kept[i] for i in order)
    check_core(out, path, line_of_row)
    return out, out_names


@njit(cache=True, inline="always")
def _bad_layer(v):
    return (not np.isfinite(v)) | (v != np.floor(v))


@njit(cache=True)
def _first_bad_core(values):
    """(row, 0) for the first non-integral layer, (row, 1) for the first negative radius, else (-1, -1)."""
    n = values.shape[0]
    radius = values[:, 2]
    layer = values[:, 3]
    # a branch-free pass over each column first (it vectorises); the row is looked for only on failure
    wrong = False
    for r in range(n):
        wrong |= _bad_layer(layer[r]) | (radius[r] < 0)
    if not wrong:
        return -1, -1
    for r in range(n):
        if _bad_layer(layer[r]):
            return r, 0
        if radius[r] < 0:
            return r, 1
    return -1, -1


def check_core(values: np.ndarray, path: str, line_of_row: Callable[[int], int] | None) -> None:
    """Layers must be whole numbers and radii non-negative (or NaN when unknown).

    ``line_of_row`` gives the file line of a row for the message (None: no line to name)."""
    r, what = _first_bad_core(values)
    if r < 0:
        return
    line = None if line_of_row is None else line_of_row(r)
    if what == 0:
        raise CdemInputError(f"layer is {values[r, 3]!r}, expected a whole number (layer <= 0 marks wall "
                             "elements); if the columns are in another order, give --columns", path, line)
    raise CdemInputError(f"radius is {values[r, 2]!r}, expected a radius >= 0 in metres", path, line)


class Reader(ABC):
    """Base of all readers.

    Subclasses set :attr:`format_name` and implement :meth:`frames` and :meth:`read`.
    """

    format_name: ClassVar[str]

    def __init__(self, path: str | os.PathLike, **options):
        self.path = os.path.abspath(os.fspath(path))
        self.options = options

    @abstractmethod
    def frames(self) -> list[FrameInfo]:
        """List the increments present now, in order (cheap: no parsing)."""

    @abstractmethod
    def read(self, frame: FrameInfo) -> RawIncrement:
        """Parse one increment."""

    def parameters(self) -> dict:
        """Model parameters known for the run (``model_parameters.txt``), possibly empty."""
        return {}

    def is_complete(self) -> bool:
        """True when the writer says the run has ended."""
        return True

    def failure(self) -> str | None:
        """The writer's reason when the run stopped on an error, else None."""
        return None

    def store_options(self) -> dict:
        """Options that change what is parsed: a store made with other options is not current."""
        return {"format": self.format_name, **{k: v for k, v in sorted(self.options.items())
                                               if v is not None}}

    def default_store_path(self) -> str:
        return os.path.join(self.path, ".cdem", "run.cdemstore")


def stat_frame(number: int, path: str, part: int = 0) -> FrameInfo:
    st = os.stat(path)
    return FrameInfo(number=number, path=path, size=st.st_size, mtime_ns=st.st_mtime_ns, part=part)
