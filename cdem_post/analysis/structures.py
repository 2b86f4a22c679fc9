"""The structures of a run as numbers through time: horizons, the surface, faults, folds, grabens
and wedges (docs/STRUCTURE.md has the rules, their defaults and their validation).

Per increment, on the free elements present (lengths in metres, angles in degrees):

- **Horizons**: the top of layer L is the contour at L + ½ of the layer numbers painted on the
  element grid and smoothed by a Gaussian of one maximum radius r (:mod:`~cdem_post.analysis.fields`):
  an ordered polyline that follows overhangs and stops at voids, ordered left to right. Where a
  fault cuts it (within ``cut_r``·r of a fault trace) it is cut, so a faulted horizon is several
  pieces; pieces shorter than ``min_piece_r``·r are left out. The top of the highest layer is the
  surface. A run without layer numbers (all elements one layer) has no horizons.
- **Surface**: the top envelope of the free elements (:func:`cdem_post.shared.geometry.envelope`).
- **Faults**: :mod:`cdem_post.analysis.faults` finds traces in γmax since the reference (total) and
  over the last ``lag`` increments (incremental); an incremental trace that does not lie along a
  total one is a fault too (one that has just nucleated). Each is described by its top (where it
  reaches the surface: its upper end carried up its dip to the model's outline when it ends within
  ``surface_r``·r of it; a blind tip otherwise) and its lower tip (carried down to the base in the
  same way), length, dip (the length-weighted mean of the smoothed trace's segments; at
  the top and base: of the line fitted to its upper and lower ``end_fraction`` of length), the
  direction it dips towards, and its sense from the relative motion of its walls (the displacement
  sampled ``side_r``·r on the hanging-wall side minus the footwall side: down the dip is normal).
  Throw and heave are the vertical and horizontal separation of each horizon it cuts, between the
  two cut-offs (the horizon pieces' ends on either side, extended by a line fitted over their last
  ``extrapolation_r``·r to the fault trace); the fault's ``throw_m`` and ``heave_m`` are those of
  the horizon with the largest throw (after a running median over three consecutive horizons,
  :func:`fault_throw`). Without horizons they come from the walls' relative
  displacement (``throw_from`` says which). A fault is active when incremental γmax along it is
  localised (above the incremental field's localisation level).
- **Identity through time**: a fault at one increment is the same fault as one seen at one of the
  ``memory`` increments before when their traces overlap (a share of at least ``min_overlap`` of
  the points of either lie within ``track_r``·r of the other). Two faults that overlap one later
  trace merge into the older one; a fault that overlaps two later traces continues as the longer
  one, the other is new (``split_from``).
- **Folds, grabens, wedges**: the surface slope; for contraction the wedge (surface slope between
  the backstop and the deformation front plus the base's dip towards the backstop), the front (the
  foremost reverse fault's top), the thrusts (reverse faults dipping more than ``flat_dip_deg``
  towards the hinterland, the side material moved away from) and the mean spacing of their tops,
  and the backthrusts (the others); for extension the graben (the pair of normal faults dipping towards each other with
  the largest throw): its width between their tops and its depth (the lowest point of the top
  horizon between them, below that horizon at the two footwall cut-offs); per horizon the dip of
  its steepest limb (chords of ``limb_r``·r) and its structural relief (highest minus lowest point).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import ndimage as ndi
from scipy.spatial import cKDTree

from cdem_post.analysis import faults as fl
from cdem_post.analysis.displacement import paired_displacements, parse_increments, resolve_index
from cdem_post.analysis.fields import ElementGrid, element_grid
from cdem_post.analysis.quantities import values
from cdem_post.analysis.slip import neighbour_slip
from cdem_post.analysis.strain import max_radius_of
from cdem_post.errors import CdemInputError
from cdem_post.run import Run
from cdem_post.shared.geometry import envelope
from cdem_post.shared.defaults import DEFAULT_LAG
from cdem_post.shared.model import PREGROWTH_LAYERS

__all__ = ["StructureRules", "Structure", "structure", "summary_table", "FAULT_COLUMNS"]


@dataclass(frozen=True)
class StructureRules:
    """Every parameter of the structure analysis (module docstring); lengths in maximum element radii r.

    ``faults`` holds the fault rule's (:class:`cdem_post.analysis.faults.FaultRules`).
    """

    faults: fl.FaultRules = field(default_factory=fl.FaultRules)
    pixel_r: float = 0.5
    dilate_r: float = 0.5
    horizon_smoothing_r: float = 1.0
    min_piece_r: float = 4.0
    cut_r: float = 3.0
    surface_r: float = 5.0
    end_fraction: float = 0.2
    extrapolation_r: float = 16.0
    cutoff_search_r: float = 6.0
    flat_dip_deg: float = 15.0
    limb_r: float = 8.0
    track_r: float = 4.0
    min_overlap: float = 0.3
    memory: int = 3
    subvertical_deg: float = 80.0


#: the columns of ``Structure.faults``, in order (docs/STRUCTURE.md explains each)
FAULT_COLUMNS = ("increment", "number", "displacement_m", "fault", "x_top_m", "y_top_m", "x_base_m", "y_base_m",
                 "reaches_surface", "length_m", "dip_deg", "dip_sd_deg", "dip_top_deg", "dip_base_deg", "dips_towards",
                 "sense", "down_to", "throw_m", "throw_sd_m", "heave_m", "heave_sd_m", "throw_from", "horizons_cut", "slip_m", "gamma_max", "active", "found_in")


@dataclass
class Structure:
    """The structures of one or more increments, as tables (each with ``increment``, the 0-based index).

    Attributes
    ----------
    faults : DataFrame
        One row per fault per increment (:data:`FAULT_COLUMNS`), and ``geometry``: the trace as a
        shapely LineString from its top to its base (m).
    fault_history : DataFrame
        One row per fault: when it nucleated and was last active, its final throw, merges, splits.
    offsets : DataFrame
        One row per fault, horizon it cuts and increment: the throw and heave of that horizon and
        its two cut-offs.
    horizons : DataFrame
        ``increment, horizon, piece, x_m, y_m``: the horizons as ordered polylines, point by point.
    surface : DataFrame
        ``increment, x_m, y_m``: the topographic surface.
    folds : DataFrame
        Per increment and horizon: pieces, relief, steepest limb.
    structure : DataFrame
        One row per increment: regime, fault counts, surface slope, wedge, graben and fold figures.
    notes : list of str
        What could not be measured and why (e.g. no layer numbers, so no horizons).
    """

    faults: pd.DataFrame
    fault_history: pd.DataFrame
    offsets: pd.DataFrame
    horizons: pd.DataFrame
    surface: pd.DataFrame
    folds: pd.DataFrame
    structure: pd.DataFrame
    notes: list[str]

    def at(self, increment: int) -> "Structure":
        """The tables of one increment (0-based index) only."""
        pick = lambda df: df[df["increment"] == increment].reset_index(drop=True)  # noqa: E731
        history = self.fault_history[self.fault_history["fault"].isin(pick(self.faults)["fault"])]
        return Structure(pick(self.faults), history.reset_index(drop=True), pick(self.offsets), pick(self.horizons),
                         pick(self.surface), pick(self.folds), pick(self.structure), list(self.notes))


# -- one increment ----------------------------------------------------------------------------------

@dataclass
class _Fault:
    xy: np.ndarray  # the smoothed trace, top to base (m)
    found_in: str
    row: dict


@dataclass
class _Snapshot:
    index: int
    faults: list[_Fault]
    offsets: list[dict]
    horizons: list[tuple[int, np.ndarray]]  # (horizon, polyline)
    surface: np.ndarray  # (m, 2)
    folds: list[dict]
    summary: dict


def _localisation(run: Run, current: int, reference: int, cap: float) -> np.ndarray:
    """The localisation field of the current increment's elements since ``reference``: the larger of
    γmax (where its fit is well conditioned) and the neighbour strain (the largest displacement jump to
    a reference neighbour over their distance, :mod:`cdem_post.analysis.slip`), capped at ``cap``."""
    gamma = values(run, current, "gamma_max", reference)
    jump = neighbour_slip(run, current, reference)["neighbour_strain"]
    return np.minimum(np.fmax(gamma, jump), cap)


def _horizon_lines(grid: ElementGrid, layer, free, x0, y0, r: float, rules: StructureRules, cut, levels=None):
    """The horizons (module docstring) as (horizon, polyline) pairs.

    ``x0, y0``: each element's reference position (NaN for one that did not exist then). A piece is
    a horizon only where it was sub-horizontal in the reference state (dip under 45°), so that the
    boundaries of marker columns (cdem2D's FTB.txt marks its substrate in vertical blocks) are not
    taken for horizons. ``levels`` (:func:`_marker_levels`): where the layer numbers are marker bands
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
            for piece in _split_where(np.column_stack([x, y]), cut(x, y)):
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
        for part, part_ref in zip(_split_where(p, steep), _split_where(ref, steep)):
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


def _marker_levels(run: Run, reference: int, r: float, rules: StructureRules):
    """None when the layer numbers rise upwards in the reference increment (cdem's 24 layers: the top
    of layer L is horizon L); else the reference heights (m, ascending) of the marker bands' boundaries
    (:func:`_horizon_lines`)."""
    ref = run[reference]
    free = ref.present & ~ref.is_wall & (ref.layer > 0)
    if free.sum() < 3 or _rank_correlation(ref.layer[free], ref.y[free]) >= 0.8:
        return None
    grid = element_grid(ref.x, ref.y, ref.radius, free, rules.pixel_r * r, rules.dilate_r * r)
    pieces = _horizon_lines(grid, ref.layer, free, ref.x, ref.y, r, rules, lambda x, y: np.zeros(np.shape(x), bool))
    if not pieces:
        return np.empty(0)
    z = np.sort([float(np.median(p[:, 1])) for _, p in pieces])
    groups = np.split(z, np.flatnonzero(np.diff(z) > 1.5 * r) + 1)
    return np.array([float(np.median(g)) for g in groups])


def _rank_correlation(a, b) -> float:
    """Spearman's rank correlation of two arrays."""
    ra, rb = (pd.Series(v).rank().to_numpy() for v in (a, b))
    return float(np.corrcoef(ra, rb)[0, 1]) if ra.std() > 0 and rb.std() > 0 else 0.0


def _split_where(xy, drop) -> list[np.ndarray]:
    """The runs of consecutive points of a polyline that are not dropped."""
    keep = ~np.asarray(drop)
    if not keep.any():
        return []
    edges = np.flatnonzero(np.diff(np.r_[0, keep.astype(np.int8), 0]))
    return [xy[a:b] for a, b in zip(edges[::2], edges[1::2]) if b - a >= 2]


def _trace_cut(grid: ElementGrid, traces, width_m: float):
    """A function (x, y) -> bool: within ``width_m`` of any trace."""
    if not traces:
        return lambda x, y: np.zeros(np.shape(x), bool)
    pts = np.concatenate([fl.smooth_polyline(t, 0.5 * grid.pixel_m, 0.0) for t in traces])
    tree = cKDTree(pts)
    return lambda x, y: tree.query(np.column_stack([x, y]), distance_upper_bound=width_m)[0] <= width_m


def _to_outline(top, up, grid: ElementGrid, air_distance, r: float, rules: StructureRules):
    """(end, reaches): a fault's end carried along ``up`` (its dip, up at the top, down at the base)
    to the model's outline when it lies within ``surface_r``·r of the outside (a tip inside the model
    otherwise, left where it is). ``air_distance``: each pixel's distance (m) to the nearest pixel
    outside the model."""
    if not grid.sample(air_distance, *top.reshape(2, 1))[0] <= rules.surface_r * r:
        return top, False
    # walk on to the first point within a radius of the outside (the top of the lower wall, where
    # the other wall's face is exposed above: a scarp, or the cave under an overhang)
    steps = np.vstack([top, top + np.outer(np.arange(1, int(4 * rules.surface_r) + 1) * 0.25 * r, up)])
    depth = np.nan_to_num(grid.sample(air_distance, *steps.T), nan=0.0)
    near = np.flatnonzero(depth <= r)
    return steps[near[0] if near.size else int(np.argmin(depth))], True


def _describe(xy, found_in, grid, fields, r, rules) -> _Fault | None:
    """A trace's measures (module docstring), or None when it is not a fault (rule 5)."""
    fr = rules.faults
    xy = fl.unhooked(xy, r)
    if xy[0, 1] < xy[-1, 1]:
        xy = xy[::-1]  # top first
    length = fl.polyline_length(xy)
    if length < fr.min_length_r * r or np.hypot(*(xy[-1] - xy[0])) < fr.min_straightness * length:
        return None
    t, n = fl.wall_normals(xy)
    n_pts = len(xy)  # resampled evenly: the middle 80 % of the points is the middle 80 % of the length
    mid = np.arange(int(0.1 * n_pts), max(int(np.ceil(0.9 * n_pts)), int(0.1 * n_pts) + 2))
    side = fr.side_r * r
    hw = xy[mid] + side * n[mid]
    fw = xy[mid] - side * n[mid]
    du = np.column_stack([grid.sample(fields["ux"], *hw.T) - grid.sample(fields["ux"], *fw.T),
                          grid.sample(fields["uy"], *hw.T) - grid.sample(fields["uy"], *fw.T)])
    ok = np.isfinite(du).all(axis=1)
    if ok.sum() < 2:
        return None
    along = np.median(np.sum(du[ok] * t[mid][ok], axis=1))  # + when the hanging wall went down the dip
    rel = np.median(du[ok], axis=0)
    rel_sd = 1.4826 * np.median(np.abs(du[ok] - rel), axis=0)  # the walls' offset's spread along the trace
    # the side that went down: the hanging wall's (the side the normals point to) when it fell
    hanging_side = np.sign(np.median(n[mid][ok][:, 0])) or 1.0
    down_to = "+x" if (hanging_side > 0) == (rel[1] < 0) else "-x"
    if abs(along) < fr.min_offset_r * r:
        return None
    # localised: the strain on the trace stands above the strain of its walls, in a narrow zone
    gamma_field = fields["gamma_" + found_in]
    width = _width(gamma_field, grid, xy[mid], n[mid], r)
    if width > fr.max_width_r * r:
        return None
    flank = max(fr.contrast_r * r, 0.5 * width + 2.0 * r)  # the walls: beyond the zone
    on = np.nanmedian(grid.sample(gamma_field, *xy[mid].T))
    walls = np.nanmedian(np.fmax(grid.sample(gamma_field, *(xy[mid] + flank * n[mid]).T),
                                 grid.sample(gamma_field, *(xy[mid] - flank * n[mid]).T)))
    if not on >= fr.min_contrast * walls:
        return None
    # the top: extended to the surface when it ends just below it
    top_part = fl.part(xy, 0.0, rules.end_fraction)
    up = top_part[0] - top_part[-1]
    up = up / max(np.hypot(*up), 1e-12)
    top, reaches = _to_outline(xy[0], up, grid, fields["air_distance"], r, rules)
    if reaches and np.hypot(*(top - xy[0])) > 0:
        xy = np.vstack([top, xy])
    base_part = fl.part(xy, 1.0 - rules.end_fraction, 1.0)
    down = base_part[-1] - base_part[0]
    base, floored = _to_outline(xy[-1], down / max(np.hypot(*down), 1e-12), grid, fields["air_distance"], r, rules)
    if floored and np.hypot(*(base - xy[-1])) > 0:
        xy = np.vstack([xy, base])
    towards = "+x" if xy[-1, 0] >= xy[0, 0] else "-x"
    if fl.mean_dip(xy) >= rules.subvertical_deg:  # near vertical: which wall is the hanging one is moot
        along = np.nan
    gamma = grid.sample(fields["gamma_total"], *xy.T)
    row = {"x_top_m": xy[0, 0], "y_top_m": xy[0, 1], "x_base_m": xy[-1, 0], "y_base_m": xy[-1, 1],
           "reaches_surface": reaches, "length_m": fl.polyline_length(xy), "dip_deg": fl.mean_dip(xy),
           "dip_top_deg": fl.dip_of(fl.part(xy, 0.0, rules.end_fraction)),
           "dip_base_deg": fl.dip_of(fl.part(xy, 1.0 - rules.end_fraction, 1.0)),
           "dip_sd_deg": fl.dip_spread(xy, r),
           "dips_towards": towards, "down_to": down_to,
           "sense": "subvertical" if np.isnan(along) else ("normal" if along > 0 else "reverse"),
           "slip_m": float(np.hypot(*rel)), "slip_throw_m": float(abs(rel[1])), "slip_heave_m": float(abs(rel[0])),
           "slip_throw_sd_m": float(rel_sd[1]), "slip_heave_sd_m": float(rel_sd[0]),
           "gamma_max": float(np.nanmedian(gamma)) if np.isfinite(gamma).any() else np.nan}
    return _Fault(xy, found_in, row)


def _width(field, grid: ElementGrid, points, normals, r: float) -> float:
    """The median full width (m) at half maximum of ``field`` across a trace: along each point's
    normal, how far the field stays above half its value on the trace, on both sides (at most 20 r)."""
    offsets = np.arange(0.25, 20.0, 0.25) * r
    centre = grid.sample(field, *points.T)
    width = np.zeros(len(points))
    for sign in (-1.0, 1.0):
        at = points[:, None, :] + sign * offsets[None, :, None] * normals[:, None, :]  # (points, offsets, 2)
        samples = grid.sample(field, at[..., 0].ravel(), at[..., 1].ravel()).reshape(len(points), len(offsets))
        below = ~(samples > 0.5 * centre[:, None])  # NaN (outside the model) ends the zone too
        first = np.where(below.any(axis=1), below.argmax(axis=1), len(offsets) - 1)
        width += offsets[first]
    ok = np.isfinite(centre)
    return float(np.median(width[ok])) if ok.any() else np.inf


def _overlap(a, b, tol: float) -> float:
    """The share of polyline a's points within ``tol`` of polyline b's points."""
    if len(a) == 0 or len(b) == 0:
        return 0.0
    d, _ = cKDTree(b).query(a, distance_upper_bound=tol)
    return float(np.mean(d <= tol))


def _dense(xy, step):
    return fl.smooth_polyline(xy, step, 0.0)


def _cutoffs(fault: _Fault, pieces, r: float, rules: StructureRules) -> list[dict]:
    """Throw and heave of each horizon the fault cuts (module docstring).

    On each side of the fault, the cut-off of a horizon is taken on the longest of its pieces that
    ends near the fault and leads away from it; the line fitted to that piece between 2·r and
    (2 + ``extrapolation_r``)·r from its end (beyond the drag of the smoothed layer field) is
    extended to the fault trace."""
    dense = _dense(fault.xy, 0.25 * r)
    tree = cKDTree(dense)
    _, normals = fl.wall_normals(dense)
    reach = (rules.cut_r + rules.cutoff_search_r) * r
    best: dict[int, dict[str, tuple[float, np.ndarray]]] = {}
    for horizon, piece in pieces:
        for inner in (piece, piece[::-1]):  # the piece seen from each of its ends
            d, k = tree.query(inner[0])
            if d > reach:
                continue
            side = np.sign(np.dot(inner[0] - dense[k], normals[k]))
            far = inner[min(len(inner) - 1, max(len(inner) // 2, 1))]
            if side == 0 or np.sign(np.dot(far - dense[k], normals[k])) != side:
                continue  # the piece runs along or across the fault, not away from it
            length = fl.polyline_length(inner)
            cut = _extended_end(inner, dense, 2.0 * r, (2.0 + rules.extrapolation_r) * r)
            if cut is None:
                continue
            wall = "hanging" if side > 0 else "foot"
            slot = best.setdefault(horizon, {})
            if wall not in slot or length > slot[wall][0]:
                slot[wall] = (length, cut)
    out = []
    for horizon, slot in sorted(best.items()):
        if "hanging" in slot and "foot" in slot:
            (_, h), (_, f) = slot["hanging"], slot["foot"]
            out.append({"horizon": horizon, "throw_m": float(abs(f[1] - h[1])), "heave_m": float(abs(f[0] - h[0])),
                        "x_footwall_m": f[0], "y_footwall_m": f[1], "x_hanging_wall_m": h[0], "y_hanging_wall_m": h[1]})
    return out


def _extended_end(piece, trace, skip_m: float, until_m: float):
    """Where the line fitted to a piece (given end first) between ``skip_m`` and ``until_m`` of length
    from its end meets the fault trace's nearest stretch (the piece's end itself when the line runs
    (nearly) parallel to the fault and meets it more than ``until_m`` away)."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(piece, axis=0).T))])
    seg = piece[(s >= skip_m) & (s <= until_m)]
    if len(seg) < 2:
        seg = piece[s <= until_m] if (s <= until_m).sum() >= 2 else piece[:2]
    c = seg.mean(axis=0)
    _, _, vt = np.linalg.svd(seg - c, full_matrices=False)
    direction = vt[0]
    k = int(np.argmin(np.hypot(*(trace - piece[0]).T)))
    lo, hi = max(k - 8, 0), min(k + 9, len(trace))
    q0, e = trace[lo], trace[hi - 1] - trace[lo]
    m = np.array([[direction[0], -e[0]], [direction[1], -e[1]]])
    if abs(np.linalg.det(m)) < 1e-6 * np.hypot(*e):
        return piece[0]
    a, _ = np.linalg.solve(m, q0 - c)
    cut = c + a * direction
    # a line nearly parallel to the fault meets it far away: the end itself is the better cut-off then
    return cut if np.hypot(*(cut - piece[0])) <= until_m else piece[0]


def _analyse(run: Run, i: int, k_total: int, k_incremental: int | None, rules: StructureRules, r: float,
             levels) -> _Snapshot:
    cur = run[i]
    free = cur.present & ~cur.is_wall
    fr = rules.faults
    grid = element_grid(cur.x, cur.y, cur.radius, free, rules.pixel_r * r, rules.dilate_r * r)
    sigma = fr.smoothing_r * r
    _, _, _, _, ux, uy, _, _ = paired_displacements(run, i, k_total, include_walls=False)
    fields = {"gamma_total": grid.smooth(_localisation(run, i, k_total, fr.gamma_cap), sigma),
              "ux": grid.smooth(ux, sigma), "uy": grid.smooth(uy, sigma)}
    solid = grid.inside
    depth_px = ndi.distance_transform_edt(solid)
    fields["air_distance"] = depth_px * grid.pixel_m
    r_px = r / grid.pixel_m
    level = fl.localised_level(fields["gamma_total"], solid, fr)
    candidates = [(t, "total") for t in _traces(fields["gamma_total"], solid, depth_px, level, r_px, fr)]
    level_inc = np.inf
    if k_incremental is not None:
        fields["gamma_incremental"] = grid.smooth(_localisation(run, i, k_incremental, fr.gamma_cap), sigma)
        level_inc = fl.localised_level(fields["gamma_incremental"], solid, fr)
        candidates += [(t, "incremental")
                       for t in _traces(fields["gamma_incremental"], solid, depth_px, level_inc, r_px, fr)]
    xs, top, _, _ = envelope(cur.x, cur.y, cur.radius, free, "top", spacing_m=0.5 * r)
    surface = np.column_stack([xs, top])
    found: list[_Fault] = []
    pieces = [(piece, kind) for trace_px, kind in candidates
              for piece in fl.split_kinks(fl.smooth_polyline(np.column_stack(grid.to_xy(trace_px[:, 0], trace_px[:, 1])),
                                                             grid.pixel_m, r), r, fr.kink_deg)]
    for xy, kind in pieces:
        f = _describe(xy, kind, grid, fields, r, rules)
        if f is None:
            continue
        if kind == "incremental" and any(_overlap(_dense(f.xy, r), _dense(g.xy, r), rules.track_r * r) >= 0.5
                                         for g in found):
            continue
        found.append(f)
    for f in found:
        if "gamma_incremental" in fields:
            g = grid.sample(fields["gamma_incremental"], *f.xy.T)
            f.row["active"] = bool(np.isfinite(g).any() and np.nanmedian(g) >= level_inc)
        else:
            f.row["active"] = False
    layer = cur.layer
    pieces = _horizon_lines(grid, layer, free, cur.x - ux, cur.y - uy, r, rules,
                            _trace_cut(grid, [f.xy for f in found], rules.cut_r * r), levels)
    offsets = []
    for f in found:
        cuts = _cutoffs(f, pieces, r, rules)
        for c in cuts:
            offsets.append({"fault_ref": f, **c})
        if cuts:
            throw, heave = fault_throw(cuts)
            f.row.update(throw_m=throw, heave_m=heave, throw_from="horizons", horizons_cut=len(cuts),
                         **_spread(cuts, f.row))
        else:
            f.row.update(throw_m=f.row["slip_throw_m"], heave_m=f.row["slip_heave_m"], throw_from="displacement",
                         horizons_cut=0, throw_sd_m=f.row["slip_throw_sd_m"], heave_sd_m=f.row["slip_heave_sd_m"])
        f.row["found_in"] = f.found_in
    folds = _folds(pieces, r, rules)
    summary = _summary(run, i, k_total, found, pieces, surface, folds, r, rules, free, ux)
    return _Snapshot(i, found, offsets, pieces, surface, folds, summary)


def _traces(field, solid, depth_px, level, r_px, fr: fl.FaultRules):
    if not np.isfinite(level):
        return []
    zone = fl.zones(field, solid, level, fr)
    if not zone.any():
        return []
    return fl.skeleton_traces(field, depth_px, zone, level, r_px, fr)


def _folds(pieces, r: float, rules: StructureRules) -> list[dict]:
    """Per horizon: pieces, relief, steepest limb (module docstring)."""
    out = []
    by_horizon: dict[int, list[np.ndarray]] = {}
    for h, p in pieces:
        by_horizon.setdefault(h, []).append(p)
    for h, ps in sorted(by_horizon.items()):
        ys = np.concatenate([p[:, 1] for p in ps])
        steepest, at = 0.0, np.nan
        for p in ps:
            d = fl.smooth_polyline(p, 0.5 * r, 0.0)
            k = max(int(round(rules.limb_r * r / (0.5 * r))), 1)
            if len(d) <= k:
                continue
            chord = d[k:] - d[:-k]
            dip = np.degrees(np.arctan2(np.abs(chord[:, 1]), np.abs(chord[:, 0])))
            j = int(np.argmax(dip))
            if dip[j] > steepest:
                steepest, at = float(dip[j]), float(0.5 * (d[j, 0] + d[j + k, 0]))
        out.append({"horizon": h, "pieces": len(ps), "length_m": float(sum(fl.polyline_length(p) for p in ps)),
                    "relief_m": float(ys.max() - ys.min()), "steepest_limb_dip_deg": steepest,
                    "x_steepest_limb_m": at})
    return out


def _spread(cuts: list[dict], row: dict) -> dict:
    """``throw_sd_m``, ``heave_sd_m``: the robust spread (1.4826 × the median absolute deviation) of the
    throw and heave over the horizons a fault cuts (it includes the real change of throw with depth of a
    listric or growing fault); from the walls' offset along the trace when it cuts fewer than three."""
    if len(cuts) < 3:
        return {"throw_sd_m": row["slip_throw_sd_m"], "heave_sd_m": row["slip_heave_sd_m"]}
    out = {}
    for key in ("throw", "heave"):
        v = np.array([c[f"{key}_m"] for c in cuts])
        out[f"{key}_sd_m"] = float(1.4826 * np.median(np.abs(v - np.median(v))))
    return out


def fault_throw(cuts: list[dict]) -> tuple[float, float]:
    """A fault's (throw, heave) in metres from its horizons' (``cuts``: dicts with ``horizon``,
    ``throw_m``, ``heave_m``): the profile of throw against horizon after a running median over three
    consecutive horizons (one bad cut-off does not make the maximum), and the medians of the throw and
    heave of the horizons whose throw is within 10 % of its maximum (for a planar fault of constant
    throw all of them; for a growth fault its oldest horizons)."""
    rows = sorted(cuts, key=lambda c: c["horizon"])
    throw = np.array([c["throw_m"] for c in rows])
    heave = np.array([c["heave_m"] for c in rows])
    if len(rows) >= 3:  # (scipy's mirror padding needs three values)
        throw = ndi.median_filter(throw, size=3, mode="mirror")
        heave = ndi.median_filter(heave, size=3, mode="mirror")
    near = throw >= 0.9 * throw.max()  # the horizons of (nearly) the largest throw: one of them is noise
    return float(np.median(throw[near])), float(np.median(heave[near]))


def wedge_angles(surface_xy, base_xy, back_x: float, front_x: float) -> tuple[float, float]:
    """(α, β) in degrees: the slope of the line fitted to the surface between the backstop ``back_x``
    and the deformation front ``front_x`` and the dip of the base there, each positive when it closes
    the wedge towards the front (the surface falling towards the front, the base dipping towards the
    backstop); the taper is α + β."""
    towards = 1.0 if front_x >= back_x else -1.0
    lo, hi = sorted((back_x, front_x))

    def between(xy):
        xy = np.asarray(xy)
        return xy[(xy[:, 0] >= lo) & (xy[:, 0] <= hi)]

    return -towards * _slope_deg(between(surface_xy)), towards * _slope_deg(between(base_xy))


def _slope_deg(xy) -> float:
    """Slope (degrees, signed: + rising towards +x) of the least-squares line y(x) through points."""
    if len(xy) < 2 or np.ptp(xy[:, 0]) == 0:
        return np.nan
    return float(np.degrees(np.arctan(np.polyfit(xy[:, 0], xy[:, 1], 1)[0])))


def _summary(run, i, k_total, found, pieces, surface, folds, r, rules, free, ux) -> dict:
    rows = [f.row for f in found]
    normal = sum(f["throw_m"] for f in rows if f["sense"] == "normal")
    reverse = sum(f["throw_m"] for f in rows if f["sense"] == "reverse")
    regime = "none" if not rows else ("contraction" if reverse > normal else "extension")
    out = {"regime": regime, "faults": len(rows), "active_faults": sum(bool(f["active"]) for f in rows),
           "surface_slope_deg": _slope_deg(surface), "surface_relief_m": float(np.ptp(surface[:, 1])) if surface.size else np.nan}
    # wedge
    moved = ux[free & np.isfinite(ux)]
    transport = 1.0 if moved.size == 0 or np.median(moved) >= 0 else -1.0  # the direction material moves
    hinterland = "-x" if transport > 0 else "+x"
    ramps = [f for f in rows if f["sense"] == "reverse" and f["dip_deg"] > rules.flat_dip_deg]
    thrusts = [f for f in ramps if f["dips_towards"] == hinterland]  # forethrusts; the others are backthrusts
    out.update(thrusts=len(thrusts), backthrusts=len(ramps) - len(thrusts), thrust_spacing_m=np.nan, front_x_m=np.nan,
               wedge_surface_slope_deg=np.nan, base_dip_deg=np.nan, taper_deg=np.nan)
    if regime == "contraction" and ramps:
        tops = np.sort([f["x_top_m"] for f in thrusts])
        out["thrust_spacing_m"] = float(np.mean(np.diff(tops))) if tops.size > 1 else np.nan
        every = [f["x_top_m"] for f in ramps]
        front = max(every) if transport > 0 else min(every)
        out["front_x_m"] = float(front)
        cur = run[i]
        x, y, rad = cur.x, cur.y, cur.radius
        back = float(np.min(x[free]) if transport > 0 else np.max(x[free]))
        xs, bottom, _, _ = envelope(x, y, rad, free, "bottom", spacing_m=0.5 * r)
        alpha, beta = wedge_angles(surface, np.column_stack([xs, bottom]), back, front)
        out.update(wedge_surface_slope_deg=alpha, base_dip_deg=beta, taper_deg=alpha + beta)
    # graben
    out.update(graben_width_m=np.nan, graben_depth_m=np.nan, graben_floor_y_m=np.nan)
    normals = [f for f in found if f.row["sense"] == "normal" and f.row["dip_deg"] > rules.flat_dip_deg]
    pairs = [(a, b) for a in normals for b in normals if a.row["dips_towards"] == "+x" and b.row["dips_towards"] == "-x"
             and a.row["x_top_m"] < b.row["x_top_m"]]
    if pairs:
        a, b = max(pairs, key=lambda p: p[0].row["throw_m"] + p[1].row["throw_m"])
        out["graben_width_m"] = float(b.row["x_top_m"] - a.row["x_top_m"])
        depth = _graben_depth(a, b, pieces)
        if depth is not None:
            out["graben_floor_y_m"], out["graben_depth_m"] = depth
    # the fold of the top pre-growth horizon (or the highest there is)
    out.update(horizon=np.nan, limb_dip_deg=np.nan, structural_relief_m=np.nan)
    if folds:
        pre = [f for f in folds if f["horizon"] <= PREGROWTH_LAYERS]
        pick = max(pre or folds, key=lambda f: f["horizon"])
        out.update(horizon=pick["horizon"], limb_dip_deg=pick["steepest_limb_dip_deg"],
                   structural_relief_m=pick["relief_m"])
    return out


def _graben_depth(a: _Fault, b: _Fault, pieces):
    """(floor y, depth) of the graben between faults a (left) and b (right) on the highest horizon that
    lies between them, or None."""
    def x_at(f, y):  # the fault trace's x at height y (nearest point)
        return f.xy[np.argmin(np.abs(f.xy[:, 1] - y)), 0]

    for h in sorted({h for h, _ in pieces}, reverse=True):
        pts = np.concatenate([p for hh, p in pieces if hh == h])
        inside = pts[(pts[:, 0] > np.array([x_at(a, y) for y in pts[:, 1]]))
                     & (pts[:, 0] < np.array([x_at(b, y) for y in pts[:, 1]]))]
        left = pts[pts[:, 0] < np.array([x_at(a, y) for y in pts[:, 1]])]
        right = pts[pts[:, 0] > np.array([x_at(b, y) for y in pts[:, 1]])]
        if len(inside) and len(left) and len(right):
            floor = float(inside[:, 1].min())
            # the footwalls' cut-offs: the horizon's points nearest each fault on the outer sides
            rim = 0.5 * (left[np.argmax(left[:, 0]), 1] + right[np.argmin(right[:, 0]), 1])
            return floor, float(rim - floor)
    return None


# -- through time -------------------------------------------------------------------------------------

def _track(snapshots: list[_Snapshot], r: float, rules: StructureRules):
    """Give every fault of every snapshot an identity (module docstring); returns (ids per snapshot,
    history rows)."""
    tol = rules.track_r * r
    history: dict[int, dict] = {}
    last_seen: dict[int, tuple[int, np.ndarray]] = {}  # id -> (snapshot position, dense trace)
    ids_per = []
    next_id = 1
    for pos, snap in enumerate(snapshots):
        dense = [_dense(f.xy, r) for f in snap.faults]
        alive = {fid: xy for fid, (p, xy) in last_seen.items() if pos - p <= rules.memory}
        score = {(k, fid): max(_overlap(dense[k], xy, tol), _overlap(xy, dense[k], tol))
                 for k in range(len(dense)) for fid, xy in alive.items()}
        claims: dict[int, list[int]] = {}  # new fault -> old ids it overlaps
        for (k, fid), s in score.items():
            if s >= rules.min_overlap:
                claims.setdefault(k, []).append(fid)
        ids = [0] * len(dense)
        taken: set[int] = set()
        order = sorted(range(len(dense)), key=lambda k: -fl.polyline_length(snap.faults[k].xy))
        for k in order:  # longer traces choose first: a split continues as the longer one
            olds = [fid for fid in claims.get(k, []) if fid not in taken]
            if olds:
                keep = min(olds, key=lambda fid: (history[fid]["nucleated"], fid))  # the oldest survives a merge
                ids[k] = keep
                taken.add(keep)
                for other in olds:
                    if other != keep and history[other]["merged_into"] is None:
                        history[other]["merged_into"] = keep
                        taken.add(other)
                        last_seen.pop(other, None)
            else:
                ids[k] = next_id
                split = [fid for fid in claims.get(k, [])]
                history[next_id] = {"fault": next_id, "nucleated": snap.index, "merged_into": None,
                                    "split_from": split[0] if split else None}
                next_id += 1
        for k, fid in enumerate(ids):
            last_seen[fid] = (pos, dense[k])
        ids_per.append(ids)
    return ids_per, history


def structure(run: Run, increment="last", lag: int = DEFAULT_LAG, rules: StructureRules | None = None,
              progress: bool | None = None) -> Structure:
    """Measure the structures of a run (module docstring; docs/STRUCTURE.md).

    Parameters
    ----------
    run : Run
    increment : int, "last", "all" or a selection such as "3,7,last", "2-10" or "2:10:2"
        Which increments (0-based). Fault identities and histories follow the selected increments
        in order: ask for "all" (or a range) to track faults through time.
    lag : int
        Increments back for the incremental strain (activity, nucleating faults); not before the
        end of equilibration.
    rules : StructureRules, optional
        The rule's parameters (defaults documented in docs/STRUCTURE.md).
    progress : bool, optional
        A progress bar (default: when stderr is a terminal and there are several increments).

    Returns
    -------
    Structure
    """
    rules = rules or StructureRules()
    if lag < 1:
        raise CdemInputError(f"lag {lag}: expected at least 1 increment")
    if len(run) == 0:
        raise CdemInputError(f"{run.path}: no increments (is it a run folder, a store or a displacement table?)")
    if isinstance(increment, (int, np.integer)):
        indices = [resolve_index(run, int(increment))]
    else:
        indices = sorted(set(parse_increments(str(increment), len(run))))
    k_total = run.equilibration_increment or 0
    r = max_radius_of(run, run[indices[-1]])
    notes = []
    if not any((np.unique(run[i].layer[run[i].present & ~run[i].is_wall]) > 0).sum() > 1 for i in indices[-1:]):
        notes.append("no horizons: the run's free elements are all of one layer (no layer numbers to follow)")
    levels = _marker_levels(run, k_total, r, rules)
    if levels is not None:
        notes.append(f"the layer numbers are marker bands (they do not rise upwards): horizons 1 to {len(levels)} "
                     "are the bands' boundaries numbered upwards by their reference height")
    from cdem_post.shared.progress import tracked

    show = False if progress is None and len(indices) == 1 else progress
    snapshots = []
    for i in tracked(indices, len(indices), "structure", "increment", show, leave=False):
        k_inc = max(i - lag, k_total) if i > k_total else None
        snapshots.append(_analyse(run, i, k_total, k_inc, rules, r, levels))
    ids_per, history = _track(snapshots, r, rules)
    return _tables(run, snapshots, ids_per, history, notes)


def _tables(run, snapshots, ids_per, history, notes) -> Structure:
    from shapely.geometry import LineString

    fault_rows, offset_rows, horizon_rows, surface_rows, fold_rows, summary_rows = [], [], [], [], [], []
    for snap, ids in zip(snapshots, ids_per):
        inc = run[snap.index]
        meta = {"increment": snap.index, "number": inc.number, "displacement_m": inc.displacement}
        fid_of = {id(f): fid for f, fid in zip(snap.faults, ids)}
        for f, fid in zip(snap.faults, ids):
            fault_rows.append({**meta, "fault": fid, **f.row, "geometry": LineString(f.xy)})
            h = history[fid]
            h["last_seen"] = snap.index
            if f.row["active"]:
                h["last_active"] = snap.index
            h.update(final_throw_m=f.row["throw_m"], final_heave_m=f.row["heave_m"], final_dip_deg=f.row["dip_deg"],
                     sense=f.row["sense"], dips_towards=f.row["dips_towards"], x_top_m=f.row["x_top_m"])
            h.setdefault("nucleated_displacement_m", inc.displacement)
            h["seen"] = h.get("seen", 0) + 1
        for o in snap.offsets:
            rest = {k: v for k, v in o.items() if k != "fault_ref"}
            offset_rows.append({"increment": snap.index, "fault": fid_of[id(o["fault_ref"])], **rest})
        for piece_no, (h, xy) in enumerate(sorted(snap.horizons, key=lambda hp: (hp[0], hp[1][:, 0].mean()))):
            horizon_rows.append(pd.DataFrame({"increment": snap.index, "horizon": h, "piece": piece_no,
                                              "x_m": xy[:, 0], "y_m": xy[:, 1]}))
        surface_rows.append(pd.DataFrame({"increment": snap.index, "x_m": snap.surface[:, 0],
                                          "y_m": snap.surface[:, 1]}))
        fold_rows += [{"increment": snap.index, **f} for f in snap.folds]
        summary_rows.append({**meta, **snap.summary})
    faults = pd.DataFrame(fault_rows, columns=[*FAULT_COLUMNS, "slip_throw_m", "slip_heave_m", "geometry"])
    faults = faults[[*FAULT_COLUMNS, "slip_throw_m", "slip_heave_m", "geometry"]]
    last = snapshots[-1].index if snapshots else None
    hist = pd.DataFrame([{**h, "active_at_end": h.get("last_active") == last} for h in history.values()],
                        columns=["fault", "nucleated", "nucleated_displacement_m", "last_seen", "last_active",
                                 "active_at_end", "seen", "final_throw_m", "final_heave_m", "final_dip_deg", "sense",
                                 "dips_towards", "x_top_m", "merged_into", "split_from"])
    horizons = (pd.concat(horizon_rows, ignore_index=True) if horizon_rows
                else pd.DataFrame(columns=["increment", "horizon", "piece", "x_m", "y_m"]))
    # pieces numbered within each horizon and increment
    if len(horizons):
        horizons["piece"] = horizons.groupby(["increment", "horizon"])["piece"].rank(method="dense").astype(int) - 1
    offsets = pd.DataFrame(offset_rows, columns=["increment", "fault", "horizon", "throw_m", "heave_m", "x_footwall_m",
                                                 "y_footwall_m", "x_hanging_wall_m", "y_hanging_wall_m"])
    folds = pd.DataFrame(fold_rows, columns=["increment", "horizon", "pieces", "length_m", "relief_m",
                                             "steepest_limb_dip_deg", "x_steepest_limb_m"])
    surface = pd.concat(surface_rows, ignore_index=True) if surface_rows else pd.DataFrame(columns=["increment", "x_m", "y_m"])
    return Structure(faults.reset_index(drop=True), hist, offsets, horizons, surface, folds, pd.DataFrame(summary_rows),
                     notes)


def summary_table(result: Structure) -> str:
    """A short text table: the last increment's faults, and the run's structural figures."""
    if result.structure.empty:
        return "no increments"
    last = result.structure.iloc[-1]
    faults = result.faults[result.faults["increment"] == last["increment"]]
    lines = [f"increment {int(last['increment'])} (number {int(last['number'])}): {len(faults)} faults, "
             f"{int(last['active_faults'])} active; regime {last['regime']}"]
    if len(faults):
        lines.append(f"{'fault':>5} {'x_top_m':>9} {'y_top_m':>8} {'dip':>5} {'±':>4} {'top':>5} {'base':>5} "
                     f"{'towards':>7} {'sense':>11} {'down':>4} {'throw_m':>8} {'±':>6} {'heave_m':>8} {'±':>6} "
                     f"{'length_m':>8} active")
        for _, f in faults.sort_values("x_top_m").iterrows():
            lines.append(f"{int(f['fault']):>5} {f['x_top_m']:>9.0f} {f['y_top_m']:>8.0f} {f['dip_deg']:>5.1f} "
                         f"{f['dip_sd_deg']:>4.1f} {f['dip_top_deg']:>5.1f} {f['dip_base_deg']:>5.1f} "
                         f"{f['dips_towards']:>7} {f['sense']:>11} {f['down_to']:>4} {f['throw_m']:>8.0f} "
                         f"{f['throw_sd_m']:>6.0f} {f['heave_m']:>8.0f} {f['heave_sd_m']:>6.0f} {f['length_m']:>8.0f} "
                         f"{'yes' if f['active'] else 'no'}")
    figures = [("surface slope", "surface_slope_deg", "°"), ("wedge taper", "taper_deg", "°"),
               ("deformation front x", "front_x_m", " m"), ("thrusts", "thrusts", ""), ("backthrusts", "backthrusts", ""),
               ("thrust spacing", "thrust_spacing_m", " m"), ("graben width", "graben_width_m", " m"),
               ("graben depth", "graben_depth_m", " m"), ("steepest limb", "limb_dip_deg", "°"),
               ("structural relief", "structural_relief_m", " m")]
    shown = [f"{name} {last[key]:.{0 if unit.strip() == 'm' or key.endswith('thrusts') else 1}f}{unit}"
             for name, key, unit in figures if pd.notna(last[key])]
    if shown:
        horizon = "" if pd.isna(last["horizon"]) else f" (folds of horizon {int(last['horizon'])})"
        lines.append("; ".join(shown) + horizon)
    if len(result.fault_history) and result.structure["increment"].nunique() > 1:
        lines.append(f"{len(result.fault_history)} faults over {result.structure['increment'].nunique()} increments; "
                     "nucleated at increments " + ", ".join(str(int(v)) for v in result.fault_history["nucleated"]))
    return "\n".join(lines)
