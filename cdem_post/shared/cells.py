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
