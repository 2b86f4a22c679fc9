"""Displacement tables: a reference and a displacement per element, read as two increments.

Two layouts (BRIEF §2), both without header (a header or comment lines are tolerated):

``points`` — 4 columns ``x y ux uy`` in metres, whitespace or tab separated (the point tables of
SSPX's DEM and GPS examples, nfcd/compGeo ``demfault.txt``). With ``frame="eulerian"`` (the
default) ``x, y`` are the current (deformed) positions and the reference is ``x - ux, y - uy``;
with ``frame="lagrangian"`` ``x, y`` are the reference positions. The layout has no radius and
no layer: radius is NaN (unknown) and every element gets layer 1.

``cdem`` — 6 columns ``layer x0 y0 ux uy radius`` (tab separated, 4 decimals in cdem2D's public
``FTB.txt``): reference positions, displacement and radius in metres.

Increment 0 is the reference state, increment 1 the deformed state (``x0 + ux``); both have the
same rows in the same order.
"""

from __future__ import annotations

import os

import numpy as np

from cdem_post.errors import CdemInputError
from cdem_post.shared import table as _table
from cdem_post.readers.base import CORE_COLUMNS, FrameInfo, RawIncrement, Reader, check_core, stat_frame

LAYOUTS = {4: "points", 6: "cdem"}
FRAMES = ("eulerian", "lagrangian")


class DisplacementTableReader(Reader):
    """Reader for a displacement table file (``points`` or ``cdem`` layout).

    Parameters
    ----------
    path : file
    layout : {"points", "cdem"}, optional
        Default: from the field count (4 → points, 6 → cdem).
    frame : {"eulerian", "lagrangian"}
        What the ``x y`` of a ``points`` table are (ignored for ``cdem``, which holds x0 y0).
    """

    format_name = "displacement-table"

    def __init__(self, path, layout: str | None = None, frame: str = "eulerian"):
        if layout not in (None, "points", "cdem"):
            raise CdemInputError(f"layout {layout!r}: expected 'points' (x y ux uy) or "
                                 "'cdem' (layer x0 y0 ux uy radius)")
        if frame not in FRAMES:
            raise CdemInputError(f"frame {frame!r}: expected 'eulerian' or 'lagrangian'")
        super().__init__(path, layout=layout, frame=frame)
        if not os.path.isfile(self.path):
            raise CdemInputError("no such file", self.path)
        self.layout = layout
        self.frame = frame
        self._cache: tuple | None = None

    def frames(self) -> list[FrameInfo]:
        return [stat_frame(0, self.path, part=0), stat_frame(1, self.path, part=1)]

    def _parse(self, key) -> tuple[np.ndarray, np.ndarray]:
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1]
        want = {"points": 4, "cdem": 6}.get(self.layout)
        table = _table.parse_table(self.path, expect_fields=want)
        ncols = table.values.shape[1]
        layout = self.layout or LAYOUTS.get(ncols)
        if layout is None:
            raise CdemInputError(f"has {ncols} columns; a displacement table has 4 (x y ux uy) or 6 "
                                 "(layer x0 y0 ux uy radius). For a single increment file, open its folder.",
                                 self.path)
        v = table.values
        n = v.shape[0]
        if layout == "points":
            x, y, ux, uy = v.T
            if self.frame == "eulerian":
                x0, y0 = x - ux, y - uy
            else:
                x0, y0 = x, y
            radius = np.full(n, np.nan)
            layer = np.ones(n)
        else:
            layer, x0, y0, ux, uy, radius = v.T
        ref = np.column_stack([x0, y0, radius, layer])
        cur = np.column_stack([x0 + ux, y0 + uy, radius, layer])
        if layout == "points" and self.frame == "eulerian":
            cur[:, 0], cur[:, 1] = v[:, 0], v[:, 1]  # keep the file's values exactly
        check_core(ref, self.path, table.line_of_row)
        result = (ref, cur)
        self._cache = (key, result)
        return result

    def read(self, frame: FrameInfo) -> RawIncrement:
        ref, cur = self._parse((frame.size, frame.mtime_ns))
        values = ref if frame.part == 0 else cur
        return RawIncrement(values=values, columns=CORE_COLUMNS,
                            meta={"header": [], "state": "reference" if frame.part == 0 else "deformed"})

    def parameters(self) -> dict:
        return {"equilibration_increment": 0}

    def default_store_path(self) -> str:
        folder, name = os.path.split(self.path)
        return os.path.join(folder, ".cdem", name + ".cdemstore")
