"""Throw and heave: the separation of each horizon's two cut-offs on a fault (docs/STRUCTURE.md)."""

from __future__ import annotations

import numpy as np
from scipy import ndimage as ndi
from scipy.spatial import cKDTree

from cdem_post.analysis.structures import faults as fl
from cdem_post.analysis.structures.rules import MeasuredFault, StructureRules


def cut_width(fault: MeasuredFault, r: float, rules: StructureRules) -> float:
    """How far (m) from a fault its horizons are cut: ``cut_r``·r, or half its zone's width and one r
    more (the horizons inside a shear zone are dragged: its cut-offs lie outside it)."""
    return max(rules.cut_r * r, 0.5 * fault.row.get("zone_width_m", 0.0) + r)


def cutoffs(fault: MeasuredFault, pieces, r: float, rules: StructureRules) -> list[dict]:
    """Throw and heave of each horizon the fault cuts (module docstring).

    On each side of the fault, the cut-off of a horizon is taken on the longest of its pieces that
    ends near the fault and leads away from it; the line fitted to that piece between 2·r and
    (2 + ``extrapolation_r``)·r from its end (beyond the drag of the smoothed layer field) is
    extended to the fault trace."""
    dense = fl.dense(fault.xy, 0.25 * r)
    tree = cKDTree(dense)
    _, normals = fl.wall_normals(dense)
    reach = cut_width(fault, r, rules) + rules.cutoff_search_r * r
    best: dict[int, dict[str, tuple[float, np.ndarray]]] = {}
    if not pieces:
        return []
    ends = np.array([[p[0], p[-1]] for _, p in pieces])  # (pieces, 2 ends, 2)
    dist, nearest = tree.query(ends.reshape(-1, 2), distance_upper_bound=reach)
    dist, nearest = dist.reshape(-1, 2), nearest.reshape(-1, 2)
    for n, (horizon, piece) in enumerate(pieces):
        for end, inner in enumerate((piece, piece[::-1])):  # the piece seen from each of its ends
            d, k = dist[n, end], nearest[n, end]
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


def _extended_end(piece, trace, skip_m: float, until_m: float, min_angle_deg: float = 10.0):
    """Where the line fitted to a piece (given end first) between ``skip_m`` and ``until_m`` of length
    from its end meets the fault trace's nearest stretch; the piece's end itself when that line runs
    within ``min_angle_deg`` of the fault (it meets it anywhere) or meets it more than 4 ``until_m``
    away. (The distance along the line to the fault is the piece end's distance from the fault over
    the sine of their angle: far for a wide zone's cut and a low-angle fault, and still right.)"""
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
    if abs(np.linalg.det(m)) < np.sin(np.radians(min_angle_deg)) * np.hypot(*e):
        return piece[0]
    a, _ = np.linalg.solve(m, q0 - c)
    cut = c + a * direction
    return cut if np.hypot(*(cut - piece[0])) <= 4 * until_m else piece[0]


def agreeing(cuts: list[dict], fault: MeasuredFault, r: float, rules: StructureRules) -> tuple[list[dict], list[dict]]:
    """The horizons whose throw, and those whose heave, agree with the walls' offset beyond the fault's
    zone within ``throw_agreement`` and ``heave_agreement`` of it: the median offset of the trace
    points within ``agreement_window_r``·r or ``agreement_window_share`` of the trace's length
    (whichever is more) of the horizon's cut-offs (a listric fault's throw falls with depth). A
    horizon whose cut-offs carry another fault's offset (near a crossing), a wide zone's drag or a
    cut-off extended along a low-angle fault to the wrong place disagrees with the displacement of the
    walls."""
    points, offsets = fault.walls_offset
    window = max(rules.agreement_window_r * r, rules.agreement_window_share * fault.row["length_m"])
    tree = cKDTree(points) if len(points) else None
    by_throw, by_heave = [], []
    for c in cuts:
        at = 0.5 * np.array([c["x_footwall_m"] + c["x_hanging_wall_m"], c["y_footwall_m"] + c["y_hanging_wall_m"]])
        near = tree.query_ball_point(at, window) if tree is not None else []
        slip_h, slip_t = np.abs(np.median(offsets[near], axis=0)) if near else (fault.row["slip_heave_m"],
                                                                             fault.row["slip_throw_m"])
        if abs(c["throw_m"] - slip_t) <= rules.throw_agreement * slip_t:
            by_throw.append(c)
        if abs(c["heave_m"] - slip_h) <= rules.heave_agreement * slip_h:
            by_heave.append(c)
    return by_throw, by_heave


def spread(values, fallback: float) -> float:
    """The robust spread (1.4826 × the median absolute deviation) of a measure over the horizons a fault
    cuts (it includes the real change of throw with depth of a listric or growing fault); ``fallback``
    (the spread of the walls' offset along the trace) when there are fewer than three."""
    v = np.asarray(values, float)
    if v.size < 3:
        return fallback
    return float(1.4826 * np.median(np.abs(v - np.median(v))))


def fault_throw(cuts: list[dict], fault: MeasuredFault, r: float, rules: StructureRules) -> dict:
    """A fault's throw and heave (m), their spreads and where they come from (docs/STRUCTURE.md).

    The throw: over the horizons whose throw agrees with the walls' offset (:func:`agreeing`), the
    profile of throw against horizon after a running median over three consecutive horizons (one bad
    cut-off does not make the maximum), and the median of the horizons whose throw is within 10 % of
    its maximum (for a planar fault of constant throw all of them; for a growth fault its oldest
    horizons). The heave: the median of the agreeing heaves of those horizons (or of all agreeing
    heaves when none of those agrees). Either, where no horizon agrees (or the fault cuts none), is the
    walls' offset itself (``throw_from`` says which for the throw)."""
    row = fault.row
    by_throw, by_heave = agreeing(cuts, fault, r, rules)
    out = {"horizons_cut": len(cuts), "throw_from": "horizons" if by_throw else "displacement"}
    largest = []  # the horizons of (nearly) the largest throw
    if by_throw:
        rows = sorted(by_throw, key=lambda c: c["horizon"])
        throw = np.array([c["throw_m"] for c in rows])
        if len(rows) >= 3:  # (scipy's mirror padding needs three values)
            throw = ndi.median_filter(throw, size=3, mode="mirror")
        near = throw >= 0.9 * throw.max()
        largest = [c["horizon"] for c, ok in zip(rows, near) if ok]
        out["throw_m"] = float(np.median(throw[near]))
        out["throw_sd_m"] = spread([c["throw_m"] for c in by_throw], row["slip_throw_sd_m"])
    else:
        out["throw_m"], out["throw_sd_m"] = row["slip_throw_m"], row["slip_throw_sd_m"]
    # the heave of the same horizons as the throw where theirs agree (a listric fault's heave grows with depth)
    heaves = [c["heave_m"] for c in by_heave if c["horizon"] in largest] or [c["heave_m"] for c in by_heave]
    if heaves:
        out["heave_m"] = float(np.median(heaves))
        out["heave_sd_m"] = spread([c["heave_m"] for c in by_heave], row["slip_heave_sd_m"])
    else:
        out["heave_m"], out["heave_sd_m"] = row["slip_heave_m"], row["slip_heave_sd_m"]
    return out
