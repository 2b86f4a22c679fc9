"""Horizons: the tops of the layers as polylines, cut where faults cut them (docs/STRUCTURE.md)."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from cdem_post.analysis.structures import faults as fl
from cdem_post.analysis.structures.image import ElementGrid, element_grid
from cdem_post.analysis.structures.rules import StructureRules
from cdem_post.run import Run


def horizon_lines(grid: ElementGrid, layer, free, x0, y0, r: float, rules: StructureRules, cut, levels=None):
    """The horizons (module docstring) as (horizon, polyline) pairs.

    ``x0, y0``: each element's reference position (NaN for one that did not exist then). A piece is
    a horizon only where it was sub-horizontal in the reference state (dip under 45°), so that the
    boundaries of marker columns (cdem2D's FTB.txt marks its substrate in vertical blocks) are not
    taken for horizons. ``levels`` (:func:`marker_levels`): where the layer numbers are marker bands
    (1, 2, 1, 2, ... upwards), the reference heights of their boundaries; a piece is then the horizon
    whose level its elements came from (numbered 1 from the lowest), and left out when it came from
    none (within 1.5 r)."""
    from skimage.measure import find_contours

    layers = np.unique(layer[free])
    layers = layers[layers > 0]
    if layers.size < 2:
        return []
    level_field = grid.smooth(np.where(free, layer, np.nan).astype(np.float64), rules.horizon_smoothing_r * r)
    finite = np.isfinite(level_field)
    lo_row = np.where(finite, level_field, np.inf).min(axis=1)
    hi_row = np.where(finite, level_field, -np.inf).max(axis=1)
    pieces = []
    min_len = rules.min_piece_r * r
    for lower, upper in zip(layers[:-1], layers[1:]):
        level = 0.5 * (lower + upper)
        rows = np.flatnonzero((lo_row < level) & (hi_row > level))  # crop to the rows the level crosses
        if rows.size == 0:
            continue
        r0, r1 = max(rows[0] - 1, 0), min(rows[-1] + 2, level_field.shape[0])
        for contour in find_contours(level_field[r0:r1], level):
            x, y = grid.to_xy(contour[:, 0] + r0, contour[:, 1])
            for piece in split_where(np.column_stack([x, y]), cut(x, y)):
                if fl.polyline_length(piece) >= min_len:
                    pieces.append((int(lower), piece if piece[0, 0] <= piece[-1, 0] else piece[::-1]))
    if not pieces:
        return []
    ny, nx = grid.shape

    def reference(piece):  # the reference positions of the elements under a piece's points (NaN: none)
        rows, cols = (np.clip(np.rint(v).astype(int), 0, n - 1) for v, n in zip(grid.to_rc(*piece.T), (ny, nx)))
        k = grid.owner[rows, cols]
        return np.where((k >= 0)[:, None], np.column_stack([x0[k], y0[k]]), np.nan)

    kept = []
    step = max(int(round(2 * r / grid.pixel_m)), 1)
    for h, p in pieces:
        ref = reference(p)
        # drop the stretches that were steep before deformation (over 2 r either side): the sides of a
        # marker column, not a horizon
        a, b = np.r_[ref[:1].repeat(step, 0), ref][:len(ref)], np.r_[ref, ref[-1:].repeat(step, 0)][step:]
        d = b - a
        steep = np.degrees(np.arctan2(np.abs(d[:, 1]), np.abs(d[:, 0]))) > 45.0
        for part, part_ref in zip(split_where(p, steep), split_where(ref, steep)):
            if fl.polyline_length(part) >= min_len:
                z = part_ref[np.isfinite(part_ref[:, 1]), 1]
                kept.append((h, part, float(np.median(z)) if z.size else np.nan))
    if levels is not None:
        out = []
        for _, p, z in kept:
            k = int(np.argmin(np.abs(levels - z))) if np.isfinite(z) and len(levels) else -1
            if k >= 0 and abs(levels[k] - z) <= 1.5 * r:
                out.append((k + 1, p))
        return out
    return [(h, p) for h, p, _ in kept]


def marker_levels(run: Run, reference: int, r: float, rules: StructureRules):
    """None when the layer numbers rise upwards in the reference increment (cdem's 24 layers: the top
    of layer L is horizon L); else the reference heights (m, ascending) of the marker bands' boundaries
    (:func:`horizon_lines`)."""
    ref = run[reference]
    free = ref.present & ~ref.is_wall & (ref.layer > 0)
    if free.sum() < 3 or _rank_correlation(ref.layer[free], ref.y[free]) >= 0.8:
        return None
    grid = element_grid(ref.x, ref.y, ref.radius, free, rules.pixel_r * r, rules.dilate_r * r)
    pieces = horizon_lines(grid, ref.layer, free, ref.x, ref.y, r, rules, lambda x, y: np.zeros(np.shape(x), bool))
    if not pieces:
        return np.empty(0)
    z = np.sort([float(np.median(p[:, 1])) for _, p in pieces])
    groups = np.split(z, np.flatnonzero(np.diff(z) > 1.5 * r) + 1)
    return np.array([float(np.median(g)) for g in groups])


def _rank_correlation(a, b) -> float:
    """Spearman's rank correlation of two arrays."""
    ra, rb = (pd.Series(v).rank().to_numpy() for v in (a, b))
    return float(np.corrcoef(ra, rb)[0, 1]) if ra.std() > 0 and rb.std() > 0 else 0.0


def split_where(xy, drop) -> list[np.ndarray]:
    """The runs of consecutive points of a polyline that are not dropped."""
    keep = ~np.asarray(drop)
    if not keep.any():
        return []
    edges = np.flatnonzero(np.diff(np.r_[0, keep.astype(np.int8), 0]))
    return [xy[a:b] for a, b in zip(edges[::2], edges[1::2]) if b - a >= 2]


def trace_cut(grid: ElementGrid, traces, widths_m):
    """A function (x, y) -> bool: within ``widths_m`` (one per trace) of any trace."""
    if not traces:
        return lambda x, y: np.zeros(np.shape(x), bool)
    dense = [fl.smooth_polyline(t, 0.5 * grid.pixel_m, 0.0) for t in traces]
    pts = np.concatenate(dense)
    reach = np.concatenate([np.full(len(t), w) for t, w in zip(dense, widths_m)])
    tree = cKDTree(pts)
    far = float(reach.max())

    def cut(x, y):
        d, k = tree.query(np.column_stack([x, y]), distance_upper_bound=far)
        return d <= reach[np.minimum(k, len(reach) - 1)]

    return cut
