"""Increments held in memory: a run built from numpy arrays (``cdem_post.from_arrays``).

Each increment is a mapping with ``x``, ``y`` (m), ``radius`` (m) and ``layer`` arrays, optional
``sxx``, ``syy``, ``sxy`` (Pa, compression positive) and optional scalars ``number``, ``step``,
``time``, ``displacement``. Arrays are copied; rows follow the identity rules of docs/FORMAT.md.
"""

from __future__ import annotations

import numpy as np

from cdem_post.errors import CdemInputError
from cdem_post.readers.base import CORE_COLUMNS, STRESS_COLUMNS, FrameInfo, RawIncrement, Reader, check_core


class ArrayReader(Reader):
    """Reader over a list of increments given as arrays."""

    format_name = "arrays"

    def __init__(self, increments, parameters: dict | None = None, name: str = "<arrays>"):
        self.path = name
        self.options = {}
        self._params = dict(parameters or {})
        self._raw: list[RawIncrement] = []
        self._frames: list[FrameInfo] = []
        for k, inc in enumerate(increments):
            missing = [c for c in CORE_COLUMNS if c not in inc]
            if missing:
                raise CdemInputError(f"increment {k}: missing {', '.join(missing)}")
            names = list(CORE_COLUMNS) + ([*STRESS_COLUMNS] if "sxx" in inc else [])
            cols = [np.asarray(inc[c], dtype=np.float64).ravel() for c in names]
            if len({c.size for c in cols}) != 1:
                raise CdemInputError(f"increment {k}: columns of different lengths "
                                     f"({', '.join(f'{n}={c.size}' for n, c in zip(names, cols))})")
            values = np.column_stack(cols) if cols[0].size else np.empty((0, len(names)))
            check_core(values, f"{name} increment {k}", None)
            values.flags.writeable = False
            meta = {m: float(inc[m]) for m in ("step", "time", "displacement") if inc.get(m) is not None}
            meta["header"] = []
            number = int(inc.get("number", k))
            self._raw.append(RawIncrement(values=values, columns=tuple(names), meta=meta))
            self._frames.append(FrameInfo(number=number, path=name, size=0, mtime_ns=0, part=k))

    def frames(self) -> list[FrameInfo]:
        return list(self._frames)

    def read(self, frame: FrameInfo) -> RawIncrement:
        return self._raw[frame.part]

    def parameters(self) -> dict:
        return dict(self._params)

    def default_store_path(self) -> str:
        raise CdemInputError("a run made from arrays has no folder to keep a store in")
