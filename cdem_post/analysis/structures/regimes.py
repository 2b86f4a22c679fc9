"""Folds, wedges and grabens: the figures of an increment's structures (docs/STRUCTURE.md)."""

from __future__ import annotations

import numpy as np

from cdem_post.analysis.structures import faults as fl
from cdem_post.analysis.structures.rules import MeasuredFault, StructureRules
from cdem_post.shared.geometry import envelope
from cdem_post.shared.model import PREGROWTH_LAYERS


def fold_measures(pieces, r: float, rules: StructureRules) -> list[dict]:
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

    return -towards * slope_deg(between(surface_xy)), towards * slope_deg(between(base_xy))


def slope_deg(xy) -> float:
    """Slope (degrees, signed: + rising towards +x) of the least-squares line y(x) through points."""
    if len(xy) < 2 or np.ptp(xy[:, 0]) == 0:
        return np.nan
    return float(np.degrees(np.arctan(np.polyfit(xy[:, 0], xy[:, 1], 1)[0])))


def _wedge_front(run, k_total, surface, back: float, r: float, rules: StructureRules):
    """The deformation front on the surface (:func:`cdem_post.analysis.taper.surface_wedge`), or None: where
    a slope falling from a crest meets the foreland's level, the crest standing ``rules.wedge_relief_r`` r
    above the foreland and above the reference increment's surface (a thickened wedge, not a footwall)."""
    from cdem_post.analysis.taper import surface_wedge

    relief = rules.wedge_relief_r * r
    front, _, _, crest_y, _ = surface_wedge(surface, back, rules.wedge_smoothing_r * r, relief)
    if not np.isfinite(front):
        return None
    ref = run[k_total]
    keep = ref.present & ~ref.is_wall
    if not keep.any():
        return None
    _, top, _, _ = envelope(ref.x, ref.y, ref.radius, keep, "top", spacing_m=0.5 * r)
    return front if crest_y >= float(np.median(top)) + relief else None


def figures(run, i, k_total, found, pieces, surface, folds, r, rules, free, ux) -> dict:
    rows = [f.row for f in found]
    normal = sum(f["throw_m"] for f in rows if f["sense"] == "normal")
    reverse = sum(f["throw_m"] for f in rows if f["sense"] == "reverse")
    regime = "none" if not rows else ("contraction" if reverse > normal else "extension")
    out = {"regime": regime, "faults": len(rows), "active_faults": sum(bool(f["active"]) for f in rows),
           "surface_slope_deg": slope_deg(surface), "surface_relief_m": float(np.ptp(surface[:, 1])) if surface.size else np.nan}
    # wedge
    moved = ux[free & np.isfinite(ux)]
    transport = 1.0 if moved.size == 0 or np.median(moved) >= 0 else -1.0  # the direction material moves
    hinterland = "-x" if transport > 0 else "+x"
    ramps = [f for f in rows if f["sense"] == "reverse" and f["dip_deg"] > rules.flat_dip_deg]
    thrusts = [f for f in ramps if f["dips_towards"] == hinterland]  # forethrusts; the others are backthrusts
    out.update(hinterland=hinterland, thrusts=len(thrusts), backthrusts=len(ramps) - len(thrusts),
               thrust_spacing_m=np.nan, front_x_m=np.nan,
               wedge_surface_slope_deg=np.nan, base_dip_deg=np.nan, taper_deg=np.nan)
    if regime == "contraction" and ramps:
        tops = np.sort([f["x_top_m"] for f in thrusts])
        out["thrust_spacing_m"] = float(np.mean(np.diff(tops))) if tops.size > 1 else np.nan
    if regime != "extension":
        cur = run[i]
        x, y, rad = cur.x, cur.y, cur.radius
        back = float(np.min(x[free]) if transport > 0 else np.max(x[free]))
        front = _wedge_front(run, k_total, surface, back, r, rules)
        tops = [f["x_top_m"] for f in ramps] if regime == "contraction" else []
        if front is None and tops:  # no wedge on the surface: the foremost ramp
            front = max(tops) if transport > 0 else min(tops)
        elif front is not None and tops:  # an emergent frontal thrust near the surface's toe is the front
            near = [t for t in tops if abs(t - front) <= rules.front_thrust_share * abs(front - back)]
            if near:
                front = min(near, key=lambda t: abs(t - front))
        if front is not None:
            out["front_x_m"] = float(front)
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
        depth = _graben_depth(a, b, pieces)
        if depth is None or depth[1] > 0:  # a block between the faults that stands as high as its rims is no graben
            out["graben_width_m"] = float(b.row["x_top_m"] - a.row["x_top_m"])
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


def _graben_depth(a: MeasuredFault, b: MeasuredFault, pieces):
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
