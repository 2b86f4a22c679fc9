"""The cell list: a counting sort of points into square cells (numba), shared by the engine's
neighbour lists and the strain analysis's neighbourhoods."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def cell_list(x, y, active, x0, y0, cell, nx, ny):
    """Counting sort of the active elements into square cells; returns (cell_start, order)."""
    n = x.shape[0]
    ncell = nx * ny
    counts = np.zeros(ncell + 1, np.int64)
    cid = np.full(n, -1, np.int64)
    for i in range(n):
        if active[i]:
            cx = min(max(int((x[i] - x0) / cell), 0), nx - 1)
            cy = min(max(int((y[i] - y0) / cell), 0), ny - 1)
            c = cy * nx + cx
            cid[i] = c
            counts[c + 1] += 1
    start = np.cumsum(counts)
    fill = start[:-1].copy()
    order = np.empty(start[ncell], np.int64)
    for i in range(n):
        c = cid[i]
        if c >= 0:
            order[fill[c]] = i
            fill[c] += 1
    return start, order


@njit(cache=True)
def masked_bounds(x, y, mask):
    """(x_min, y_min, x_max, y_max, count) of the masked points, in one pass (no temporaries)."""
    x0 = np.inf
    y0 = np.inf
    x1 = -np.inf
    y1 = -np.inf
    count = 0
    for i in range(x.shape[0]):
        if mask[i]:
            count += 1
            if x[i] < x0:
                x0 = x[i]
            if x[i] > x1:
                x1 = x[i]
            if y[i] < y0:
                y0 = y[i]
            if y[i] > y1:
                y1 = y[i]
    return x0, y0, x1, y1, count


def _spread_bits(v: np.ndarray) -> np.ndarray:
    """The bits of 32-bit ``v`` spaced out to the even bits of a 64-bit word (for Morton keys)."""
    v = v.astype(np.uint64) & np.uint64(0xFFFFFFFF)
    for shift, mask in ((16, 0x0000FFFF0000FFFF), (8, 0x00FF00FF00FF00FF), (4, 0x0F0F0F0F0F0F0F0F),
                        (2, 0x3333333333333333), (1, 0x5555555555555555)):
        v = (v | (v << np.uint64(shift))) & np.uint64(mask)
    return v


def morton_order(x: np.ndarray, y: np.ndarray, cell: float) -> np.ndarray:
    """The permutation that puts points in Morton (Z-curve) order of square cells of side ``cell``.

    Points in one cell keep their order (a stable sort), so the result depends on the positions
    only. Non-finite positions sort last.
    """
    finite = np.isfinite(x) & np.isfinite(y)
    if not finite.any():
        return np.arange(x.size)
    x0, y0 = np.min(x[finite]), np.min(y[finite])
    ix = np.where(finite, np.floor((np.where(finite, x, x0) - x0) / cell), 0).astype(np.int64)
    iy = np.where(finite, np.floor((np.where(finite, y, y0) - y0) / cell), 0).astype(np.int64)
    key = _spread_bits(ix) | (_spread_bits(iy) << np.uint64(1))
    key[~finite] = np.iinfo(np.uint64).max
    return np.argsort(key, kind="stable")
