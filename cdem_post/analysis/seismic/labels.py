"""Labels on a seismic section's grid, for interpreters and for training fault segmentation: the
fault traces of the structure analysis rasterised (``fault_id``: the fault's identity, 0 elsewhere,
``fault_mask``: 1 within ``width_m`` / 2 of a trace), the horizons (``horizon``: the number of the
horizon a pixel lies on, 0 elsewhere; one pixel wide) and the painted per-element values (``layer``,
``gamma_max``). Rows top down, as the section."""

from __future__ import annotations

import numpy as np
from scipy import ndimage as ndi
from skimage.draw import line as draw_line


def rasterise(lines, values, x_m, y_m, pixel_m: float, width_m: float = 0.0) -> np.ndarray:
    """(rows, cols) int32: each polyline of ``lines`` ((n, 2) arrays in metres) drawn with its value of
    ``values`` on the grid of column centres ``x_m`` and (top-down) row centres ``y_m``; pixels within
    ``width_m`` / 2 of a drawn pixel take the nearest line's value; 0 elsewhere."""
    shape = (len(y_m), len(x_m))
    out = np.zeros(shape, np.int32)
    for xy, value in zip(lines, values):
        xy = np.asarray(xy, dtype=np.float64)
        if xy.shape[0] == 0:
            continue
        cols = np.rint((xy[:, 0] - x_m[0]) / pixel_m).astype(np.int64)
        rows = np.rint((y_m[0] - xy[:, 1]) / pixel_m).astype(np.int64)
        for k in range(max(len(cols) - 1, 1)):
            k1 = min(k + 1, len(cols) - 1)
            rr, cc = draw_line(rows[k], cols[k], rows[k1], cols[k1])
            keep = (rr >= 0) & (rr < shape[0]) & (cc >= 0) & (cc < shape[1])
            out[rr[keep], cc[keep]] = int(value)
    if width_m > pixel_m and out.any():
        dist, (ii, jj) = ndi.distance_transform_edt(out == 0, return_indices=True)
        out = np.where(dist * pixel_m <= 0.5 * width_m, out[ii, jj], 0).astype(np.int32)
    return out


def painted(values, owner) -> np.ndarray:
    """Each pixel's element value (float32), NaN where no element (water, basement)."""
    values = np.asarray(values, dtype=np.float64)
    return np.where(owner >= 0, values[np.maximum(owner, 0)], np.nan).astype(np.float32)
