"""Checks of a model's shape that no rock could form: tall steep scarps, open voids, and elements
that got through a lateral wall.

A material of bulk cohesion C and friction angle φ stands in a vertical cliff only up to the
critical height ``Hc = 4 C / (ρ g) · tan(45° + φ/2)`` (Terzaghi); an assembly whose hanging wall
tears away from its footwall leaves an open void inside the model. Both are read off one increment:

- **scarps**: the top envelope of the free elements (:func:`cdem_post.shared.geometry.envelope`), smoothed
  over two maximum element diameters (single protruding elements are not scarps); every contiguous
  stretch steeper than ``min_dip_deg`` (default 60°) is a scarp, its height the vertical relief of
  that stretch (m). A lateral end of the outline that no wall holds drops to the floor (the lowest
  element bottom), so the free side of a block is a cliff as a step in its surface is;
- **voids**: the free elements rasterised on a grid of cells of half the smallest radius; empty
  cells more than one smallest radius inside the top, bottom, left and right envelopes (exact
  outlines, :func:`~cdem_post.shared.geometry.envelope` with no bridging, x and y swapped for the sides) that connect (8-neighbour) into a
  region larger than one maximum element's area are a void (pores between touching disks are
  smaller). Each void's area (m²) and its equivalent diameter ``2 sqrt(A/π)`` (m);
- **through walls**: free elements beyond the outermost lateral walls (the leftmost and rightmost
  vertical columns of wall elements), at the heights the column spans: an element squeezed
  through or under a wall, which no rock does.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import ndimage

from cdem_post.analysis.displacement import resolve_index
from cdem_post.errors import CdemInputError
from cdem_post.shared.geometry import envelope
from cdem_post.run import Run


def critical_height(cohesion_pa: float, friction_angle_deg: float, density_kg_per_m3: float = 2500.0,
                    gravity_m_per_s2: float = 9.81) -> float:
    """Critical height (m) of a vertical cliff in a Mohr–Coulomb material: 4C/(ρg)·tan(45° + φ/2)."""
    return 4 * cohesion_pa / (density_kg_per_m3 * gravity_m_per_s2) * np.tan(np.radians(45 + friction_angle_deg / 2))


def _free(inc):
    sel = inc.present & ~inc.is_wall
    if sel.sum() < 3:
        raise CdemInputError("too few elements for an outline", inc.source)
    return sel


def scarps(run: Run, current=-1, min_dip_deg: float = 60.0) -> pd.DataFrame:
    """Steep stretches of the top surface of increment ``current`` (module docstring).

    Returns
    -------
    DataFrame, tallest first: ``x_start_m, x_end_m, height_m, mean_dip_deg``.
    """
    inc = run[resolve_index(run, current)]
    sel = _free(inc)
    xs, top, _, ds = envelope(inc.x, inc.y, inc.radius, sel, "top")
    rmax = float(inc.radius[sel].max())
    window = max(int(round(4 * rmax / ds)), 1)
    # a free end of the outline drops to the floor (the lowest element bottom): pad it with the floor, so
    # the free side of a block is a cliff like a step in its surface; an end held by a wall is not free
    floor = float(np.min(inc.y[sel] - inc.radius[sel]))
    walls = inc.present & inc.is_wall
    pad = np.full(2 * window, floor)
    ends = []
    for end_x, side in ((xs[0] - 0.5 * ds, -1), (xs[-1] + 0.5 * ds, 1)):
        held = np.any(walls & (np.abs(inc.x - end_x) < 2 * rmax + inc.radius) & (inc.y > floor))
        ends.append(not held)
    if ends[0]:
        xs = np.r_[xs[0] - ds * np.arange(pad.size, 0, -1), xs]
        top = np.r_[pad, top]
    if ends[1]:
        xs = np.r_[xs, xs[-1] + ds * np.arange(1, pad.size + 1)]
        top = np.r_[top, pad]
    smooth = ndimage.uniform_filter1d(top, window, mode="nearest")
    slope = np.gradient(smooth, ds)
    steep = np.abs(slope) > np.tan(np.radians(min_dip_deg))
    labels, count = ndimage.label(steep)
    rows = []
    for k in range(1, count + 1):
        idx = np.flatnonzero(labels == k)
        a, b = idx[0], idx[-1]
        height = float(abs(smooth[min(b + 1, smooth.size - 1)] - smooth[max(a - 1, 0)]))
        run_m = float((b - a + 1) * ds)
        rows.append({"x_start_m": float(xs[a] - 0.5 * ds), "x_end_m": float(xs[b] + 0.5 * ds), "height_m": height,
                     "mean_dip_deg": float(np.degrees(np.arctan2(height, run_m)))})
    df = pd.DataFrame(rows, columns=["x_start_m", "x_end_m", "height_m", "mean_dip_deg"])
    return df.sort_values("height_m", ascending=False, ignore_index=True)


def voids(run: Run, current=-1) -> pd.DataFrame:
    """Open voids inside the outline of increment ``current`` (module docstring).

    Returns
    -------
    DataFrame, largest first: ``x_m, y_m`` (centroid), ``area_m2, diameter_m``.
    """
    inc = run[resolve_index(run, current)]
    sel = _free(inc)
    x, y, r = inc.x[sel], inc.y[sel], inc.radius[sel]
    cell = 0.5 * float(r.min())
    x0, y0 = float((x - r).min()), float((y - r).min())
    nx = int(np.ceil((float((x + r).max()) - x0) / cell)) + 1
    ny = int(np.ceil((float((y + r).max()) - y0) / cell)) + 1
    filled = np.zeros((ny, nx), bool)
    # mark the cells whose centre lies in a disk, disk by disk over its bounding box (vectorised per class)
    for rad in np.unique(r):
        k = int(np.ceil(rad / cell))
        oy, ox = np.mgrid[-k:k + 1, -k:k + 1]
        members = np.flatnonzero(r == rad)
        ci = np.floor((x[members] - x0) / cell).astype(np.int64)
        cj = np.floor((y[members] - y0) / cell).astype(np.int64)
        gi = ci[:, None, None] + ox[None]
        gj = cj[:, None, None] + oy[None]
        px = x0 + (gi + 0.5) * cell - x[members][:, None, None]
        py = y0 + (gj + 0.5) * cell - y[members][:, None, None]
        inside = (px * px + py * py <= rad * rad) & (gi >= 0) & (gi < nx) & (gj >= 0) & (gj < ny)
        filled[gj[inside], gi[inside]] = True
    # the exact outline (no bridging), moved in by one smallest radius: the scallops and chinks of the
    # surface are outside it, so only gaps inside the assembly count
    xs_env, top, _, _ = envelope(x, y, r, None, "top", bridge_m=0.0)
    _, bottom, _, _ = envelope(x, y, r, None, "bottom", bridge_m=0.0)
    top = top - float(r.min())
    bottom = bottom + float(r.min())
    cx = x0 + (np.arange(nx) + 0.5) * cell
    cy = y0 + (np.arange(ny) + 0.5) * cell
    top_c = np.interp(cx, xs_env, top)
    bot_c = np.interp(cx, xs_env, bottom)
    # and inside the lateral outlines (the same envelopes with x and y swapped)
    ys_env, right, _, _ = envelope(y, x, r, None, "top", bridge_m=0.0)
    _, left, _, _ = envelope(y, x, r, None, "bottom", bridge_m=0.0)
    right_c = np.interp(cy, ys_env, right - float(r.min()))
    left_c = np.interp(cy, ys_env, left + float(r.min()))
    inside_outline = (cy[:, None] < top_c[None, :]) & (cy[:, None] > bot_c[None, :]) & \
        (cx[None, :] < right_c[:, None]) & (cx[None, :] > left_c[:, None])
    empty = inside_outline & ~filled
    labels, count = ndimage.label(empty, structure=np.ones((3, 3), bool))
    if count == 0:
        return pd.DataFrame(columns=["x_m", "y_m", "area_m2", "diameter_m"])
    sizes = np.bincount(labels.ravel())[1:] * cell * cell
    big = np.flatnonzero(sizes > np.pi * float(r.max()) ** 2) + 1
    rows = []
    for lab in big:
        jj, ii = np.nonzero(labels == lab)
        area = float(sizes[lab - 1])
        rows.append({"x_m": float(cx[ii].mean()), "y_m": float(cy[jj].mean()), "area_m2": area,
                     "diameter_m": 2 * float(np.sqrt(area / np.pi))})
    df = pd.DataFrame(rows, columns=["x_m", "y_m", "area_m2", "diameter_m"])
    return df.sort_values("area_m2", ascending=False, ignore_index=True)


def through_walls(run: Run, current=-1) -> pd.DataFrame:
    """Free elements of increment ``current`` beyond its outermost lateral walls (module docstring).

    A lateral wall is a vertical column of wall elements: at least 5 of them with one x (within a
    quarter of the smallest wall radius) spanning 8 radii or more. An element counts when its centre
    lies left of the leftmost column (right of the rightmost) at a height within the column's span;
    a column bounds the left side only if it stands left of the free elements' median x (and the
    right side only right of it), so a run whose other wall was removed is judged on one side.

    Returns
    -------
    DataFrame: ``element, x_m, y_m, radius_m, side`` ("left" or "right"); empty when none (or no
    lateral wall).
    """
    inc = run[resolve_index(run, current)]
    cols = ["element", "x_m", "y_m", "radius_m", "side"]
    walls = np.flatnonzero(inc.present & inc.is_wall)
    free = np.flatnonzero(inc.present & ~inc.is_wall)
    if walls.size < 5 or free.size == 0:
        return pd.DataFrame(columns=cols)
    rw = float(inc.radius[walls].min())
    key = np.round(inc.x[walls] / (0.25 * rw)).astype(np.int64)
    groups = pd.DataFrame({"key": key, "x": inc.x[walls], "y": inc.y[walls]}).groupby("key")
    stats = groups.agg(n=("y", "size"), x=("x", "mean"), y0=("y", "min"), y1=("y", "max"))
    stats = stats[(stats["n"] >= 5) & (stats["y1"] - stats["y0"] >= 8 * rw)]
    if stats.empty:
        return pd.DataFrame(columns=cols)
    x, y = inc.x[free], inc.y[free]
    middle = float(np.median(x))
    parts = []
    for side, col in (("left", stats.loc[stats["x"].idxmin()]), ("right", stats.loc[stats["x"].idxmax()])):
        if (col["x"] > middle) if side == "left" else (col["x"] < middle):
            continue  # a single column (the other wall removed) bounds one side only
        span = (y >= col["y0"] - rw) & (y <= col["y1"] + rw)
        i = free[span & ((x < col["x"]) if side == "left" else (x > col["x"]))]
        parts.append(pd.DataFrame({"element": i, "x_m": inc.x[i], "y_m": inc.y[i], "radius_m": inc.radius[i],
                                   "side": side}, columns=cols))
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=cols)
