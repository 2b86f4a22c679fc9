"""Kinematic synthetic runs: a run folder from a prescribed displacement field, no DEM physics.

For testing and demonstrating post-processing on a known deformation: an assembly of circular
elements of cdem's four radii (times the unit scaling), densely packed by overlap relaxation, in
``width_m`` × ``height_m``, 24 equal layers, a base and two lateral walls (layer 0), displaced
increment by increment by one of four fault geometries (``kind``):

- ``normal``: a planar fault of dip ``fault_dip_deg`` through ``(fault_x_m, 0)``, dipping towards
  +x (it reaches the top at ``fault_x_m - height_m / tan(dip)``); the hanging wall (+x side) slides
  down the dip by the boundary displacement D: throw ``D sin(dip)``, heave ``D cos(dip)``;
- ``reverse``: the same plane, the hanging wall slides *up* the dip;
- ``graben``: that fault and a second one of the same dip dipping towards −x, whose top lies
  ``graben_width_m`` to the right of the first one's; the keystone block between them slides down
  both (D along each), the right footwall moves right by ``2 D cos(dip)``. The faults must meet at
  or below the base;
- ``listric``: a circular arc reaching the top at ``fault_x_m - height_m / tan(dip)`` (the planar
  fault's top) with dip ``fault_dip_deg`` there and ``listric_base_dip_deg`` at the base; the
  hanging wall (inside the circle) rotates rigidly about the arc's centre so that it slides down
  the arc by D (each horizon's throw then depends on its depth, see :func:`expected_offsets`).

Across a zone of half-width ``zone_m`` the displacement ramps smoothly (a logistic profile of the
signed distance from the fault): a localised, known shear zone; ``zone_m = 0`` gives a sharp fault
(a step). Increment 0 is the initial state, increment 1 ends a short "equilibration" (a uniform
vertical compaction of ``compaction`` strain), then each increment adds ``display_interval_m`` of D.

The folder is written with :mod:`cdem_post.shared.runfolder`, exactly like an engine run, and its
``model_parameters.txt`` says ``generator = synthetic-kinematic`` so nobody mistakes it for DEM.
:func:`expected_faults` gives what a structure analysis should measure on it.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from cdem_post.shared import runfolder
from cdem_engine.assembly import cached_relaxed_packing
from cdem_engine.constants import RADII_UNITS
from cdem_post.errors import CdemInputError
from cdem_post.shared.model import PREGROWTH_LAYERS

FAULT_KINDS = ("normal", "reverse", "graben", "listric")


@dataclass(frozen=True)
class SyntheticFault:
    """Parameters of a synthetic fault run (lengths in metres, angles in degrees; module docstring)."""

    kind: str = "normal"
    width_m: float = 10_000.0
    height_m: float = 5_000.0
    fault_x_m: float = 4_000.0
    fault_dip_deg: float = 60.0
    graben_width_m: float = 6_000.0
    listric_base_dip_deg: float = 20.0
    zone_m: float = 150.0
    display_interval_m: float = 50.0
    increments: int = 20  # after equilibration
    compaction: float = 0.002
    unit_scaling_m: float = 1000.0  # radii are cdem's 0.05-0.125 units times this
    packing_fraction: float = 0.80
    seed: int = 1

    def problems(self) -> list[str]:
        """What is wrong with these parameters (empty when they make a run)."""
        out = []
        if self.kind not in FAULT_KINDS:
            out.append(f"kind {self.kind!r}: expected one of {', '.join(FAULT_KINDS)}")
        if not 1 <= self.fault_dip_deg <= 89:
            out.append(f"fault dip {self.fault_dip_deg}: expected 1 to 89 degrees")
        for name in ("width_m", "height_m", "display_interval_m", "unit_scaling_m"):
            if not getattr(self, name) > 0:
                out.append(f"{name} {getattr(self, name)}: expected a length > 0 m")
        if self.zone_m < 0:
            out.append(f"zone_m {self.zone_m}: expected a half-width >= 0 m (0: a sharp fault)")
        if self.increments < 1:
            out.append(f"increments {self.increments}: expected at least 1")
        if 0.125 * self.unit_scaling_m * 6 > min(self.width_m, self.height_m):
            out.append(f"unit scaling {self.unit_scaling_m}: elements too large for a {self.width_m} x "
                       f"{self.height_m} m box")
        if self.kind == "listric" and not 0 < self.listric_base_dip_deg < self.fault_dip_deg:
            out.append(f"listric base dip {self.listric_base_dip_deg}: expected more than 0 and less than the "
                       f"top dip {self.fault_dip_deg} degrees")
        if self.kind == "graben" and self.fault_dip_deg <= 89:
            apex = self.height_m - 0.5 * self.graben_width_m * np.tan(np.radians(self.fault_dip_deg))
            if apex > 0:
                out.append(f"graben width {self.graben_width_m} m: the two faults would meet {apex:.0f} m above "
                           "the base; widen the graben or lower the dip so that they meet at or below it")
        return out



def wall_elements(width_m: float, height_m: float, radius_m: float):
    """A base row and two lateral columns of wall elements just outside the box."""
    d = 2 * radius_m
    bx = np.arange(-radius_m, width_m + d, d)
    by = np.full(bx.size, -radius_m)
    ly = np.arange(radius_m, height_m, d)
    x = np.concatenate([bx, np.full(ly.size, -radius_m), np.full(ly.size, width_m + radius_m)])
    y = np.concatenate([by, ly, ly])
    side = np.concatenate([np.zeros(bx.size), -np.ones(ly.size), np.ones(ly.size)])
    return x, y, side


def _ramp(distance, zone_m):
    """0 on the footwall side, 1 on the hanging-wall side: logistic over the zone, a step when it is 0."""
    if zone_m == 0:
        return (distance > 0).astype(float)
    with np.errstate(over="ignore"):
        return 1.0 / (1.0 + np.exp(-distance / (zone_m / 4)))


def listric_circle(p: SyntheticFault):
    """(xc, yc, R): the centre and radius (m) of the listric fault's arc (module docstring)."""
    top, base = np.radians(p.fault_dip_deg), np.radians(p.listric_base_dip_deg)
    radius = p.height_m / (np.cos(base) - np.cos(top))
    x_top = p.fault_x_m - p.height_m / np.tan(top)
    return x_top + radius * np.sin(top), radius * np.cos(base), radius


def displacement_field(p: SyntheticFault, x, y, d_m: float):
    """(ux, uy) in metres of points (x, y) of the initial state after a boundary displacement ``d_m``."""
    dip = np.radians(p.fault_dip_deg)
    down = np.array([np.cos(dip), -np.sin(dip)])  # down the dip of a fault dipping towards +x
    plane = (x - p.fault_x_m) * np.sin(dip) + y * np.cos(dip)  # signed distance, + in the hanging wall
    if p.kind in ("normal", "reverse"):
        w = _ramp(plane, p.zone_m) * (d_m if p.kind == "normal" else -d_m)
        return w * down[0], w * down[1]
    if p.kind == "graben":
        # the right fault dips towards -x: it meets the base height / tan(dip) left of its top
        x_right_base = p.fault_x_m + p.graben_width_m - 2 * p.height_m / np.tan(dip)
        mirror = (x_right_base - x) * np.sin(dip) + y * np.cos(dip)  # + on the keystone's side
        a, b = _ramp(plane, p.zone_m), _ramp(mirror, p.zone_m)
        block = d_m * down  # the keystone slides down both faults; the right footwall moves right
        return a * b * block[0] + a * (1 - b) * 2 * d_m * np.cos(dip), a * b * block[1]
    xc, yc, radius = listric_circle(p)
    dx, dy = x - xc, y - yc
    w = _ramp(radius - np.hypot(dx, dy), p.zone_m)
    theta = d_m / radius  # counter-clockwise: down the arc towards its flatter base
    c, s = np.cos(theta) - 1.0, np.sin(theta)
    return w * (c * dx - s * dy), w * (s * dx + c * dy)


def expected_faults(p: SyntheticFault, horizons=None, end_fraction: float = 0.2) -> list[dict]:
    """What a structure analysis should find at the run's end, per fault: its top (where the two walls'
    contact ends at the surface: the hanging wall's top corner for a normal fault, the footwall's for
    a reverse one, whose hanging wall overhangs it), its dips (the length-weighted mean of the
    contact, and the mean over its upper and lower ``end_fraction`` of length), the direction it dips
    towards, its sense, and its throw and heave (m) at each horizon height in ``horizons`` (m of the
    initial state; default the tops of layers 1 to 23)."""
    d = p.display_interval_m * p.increments
    hs = np.asarray(horizons if horizons is not None else np.arange(1, PREGROWTH_LAYERS) * p.height_m / PREGROWTH_LAYERS)
    dip = p.fault_dip_deg
    rad = np.radians(dip)
    x_top = p.fault_x_m - p.height_m / np.tan(rad)
    planar = {"dip_deg": dip, "dip_top_deg": dip, "dip_base_deg": dip, "horizons_m": hs,
              "throw_m": np.full(hs.size, d * np.sin(rad)), "heave_m": np.full(hs.size, d * np.cos(rad))}
    if p.kind == "normal":
        return [{"x_top_m": x_top + d * np.cos(rad), "y_top_m": p.height_m - d * np.sin(rad), "dips_towards": "+x",
                 "sense": "normal", **planar}]
    if p.kind == "reverse":
        return [{"x_top_m": x_top, "y_top_m": p.height_m, "dips_towards": "+x", "sense": "reverse", **planar}]
    if p.kind == "graben":
        return [{"x_top_m": x_top + d * np.cos(rad), "y_top_m": p.height_m - d * np.sin(rad), "dips_towards": "+x",
                 "sense": "normal", **planar},
                {"x_top_m": x_top + p.graben_width_m + d * np.cos(rad), "y_top_m": p.height_m - d * np.sin(rad),
                 "dips_towards": "-x", "sense": "normal", **planar}]
    xc, yc, radius = listric_circle(p)
    theta = d / radius
    c, s = np.cos(theta), np.sin(theta)

    def rotated(px, py):
        return xc + c * (px - xc) - s * (py - yc), yc + s * (px - xc) + c * (py - yc)

    # the footwall cut-off of a horizon at height h lies on the arc; its hanging-wall twin is that point
    # rotated by theta about the centre (it stays on the arc)
    ang = np.arcsin(np.clip((yc - hs) / radius, -1, 1))  # angle below the centre's horizontal
    fx, fy = xc - radius * np.cos(ang), yc - radius * np.sin(ang)
    hx, hy = rotated(fx, fy)
    # the contact runs down the arc from the hanging wall's top corner (the top rotated: its dip is the
    # top dip less theta) to the base; along it the dip falls linearly with length
    top_dip, base_dip = dip - np.degrees(theta), p.listric_base_dip_deg
    tx, ty = rotated(x_top, p.height_m)
    span = top_dip - base_dip
    return [{"x_top_m": tx, "y_top_m": ty, "dips_towards": "+x", "sense": "normal", "horizons_m": hs,
             "dip_deg": 0.5 * (top_dip + base_dip), "dip_top_deg": top_dip - 0.5 * end_fraction * span,
             "dip_base_deg": base_dip + 0.5 * end_fraction * span, "throw_m": fy - hy, "heave_m": hx - fx}]


@lru_cache(maxsize=4)
def _packing(width_m: float, height_m: float, unit_scaling_m: float, fraction: float, seed: int):
    """The packing of a synthetic run, kept for the next run of the same box (faults of several kinds
    over one packing: each takes seconds to pack)."""
    return cached_relaxed_packing(width_m, height_m, np.array(RADII_UNITS) * unit_scaling_m, fraction, seed)


def write_synthetic(folder: str | os.PathLike, p: SyntheticFault = SyntheticFault()) -> str:
    """Write the synthetic run folder; returns its path."""
    problems = p.problems()
    if problems:
        raise CdemInputError("synthetic run: " + "; ".join(problems))
    folder = os.fspath(folder)
    os.makedirs(folder, exist_ok=True)
    x, y, r = (a.copy() for a in _packing(p.width_m, p.height_m, p.unit_scaling_m, p.packing_fraction, p.seed))
    layer = np.minimum((y / (p.height_m / PREGROWTH_LAYERS)).astype(np.int64) + 1, PREGROWTH_LAYERS)
    wr = float(r.max())
    wx, wy, side = wall_elements(p.width_m, p.height_m, wr)
    x0 = np.concatenate([x, wx])
    y0 = np.concatenate([y, wy])
    radius = np.concatenate([r, np.full(wx.size, wr)])
    layers = np.concatenate([layer, np.zeros(wx.size, np.int64)])
    is_wall = layers <= 0

    params = asdict(p)
    n_total = p.increments + 2
    summary = {
        "generator": "synthetic-kinematic",
        "elements": int(x0.size), "wall_elements": int(is_wall.sum()),
        "width_m": p.width_m, "height_m": p.height_m,
        "radii_m": sorted({round(float(v), 6) for v in r}), "max_radius_m": wr,
        "boundary": "reverse-fault" if p.kind == "reverse" else "normal-fault", "fault_dip": p.fault_dip_deg,
        "fault_x_m": p.fault_x_m,
        "display_interval": p.display_interval_m, "increments": n_total,
        "equilibration_increment": 1,
        "boundary_displacement_total_m": p.display_interval_m * p.increments,
        **{f"synthetic_{k}": v for k, v in params.items()},
    }
    runfolder.write_key_values(os.path.join(folder, runfolder.PARAMETERS_FILE), summary,
                             "Summary of a synthetic kinematic run (no DEM physics): cdem-engine synthetic\n"
                             "lengths in metres, angles in degrees")
    for k in range(n_total):
        settle = min(k, 1) * p.compaction
        d = max(k - 1, 0) * p.display_interval_m
        ux, uy = displacement_field(p, x0, y0, d)
        xs = x0 + ux
        ys = y0 * (1 - settle * ~is_wall) + uy
        runfolder.write_increment(folder, k, step=k * 1000, time_s=k * 10.0, displacement=d,
                                columns={"x": xs, "y": ys, "radius": radius, "layer": layers})
    runfolder.write_complete(folder, f"synthetic run complete: {n_total} increments")
    return folder



def compare_faults(faults, offsets, expected: list[dict]) -> list[dict]:
    """Measured faults (rows of a structure analysis' ``faults`` and ``offsets`` tables, one increment)
    against :func:`expected_faults`: per expected fault, the measured one of the same dip direction
    whose top lies nearest, and the differences. Throw and heave compare the fault's with the
    largest expected throw (the expected maximum) and, per horizon, the median relative error.
    """
    out = []
    for e in expected:
        cand = faults[faults["dips_towards"] == e["dips_towards"]]
        if len(cand) == 0:
            out.append({"expected_x_top_m": e["x_top_m"], "found": False})
            continue
        dist = np.hypot(cand["x_top_m"] - e["x_top_m"], cand["y_top_m"] - e["y_top_m"])
        f = cand.loc[dist.idxmin()]
        throw, heave = float(np.max(e["throw_m"])), float(e["heave_m"][int(np.argmax(e["throw_m"]))])
        per = offsets[offsets["fault"] == f["fault"]]
        heights = np.asarray(e["horizons_m"])
        rel = []
        for _, o in per.iterrows():
            k = int(o["horizon"]) - 1
            if 0 <= k < heights.size and e["throw_m"][k] > 0:
                rel.append(abs(o["throw_m"] - e["throw_m"][k]) / e["throw_m"][k])
        out.append({"found": True, "fault": int(f["fault"]), "sense": f["sense"], "expected_sense": e["sense"],
                    "top_error_m": float(dist.min()), "dip_deg": f["dip_deg"], "expected_dip_deg": e["dip_deg"],
                    "dip_top_deg": f["dip_top_deg"], "expected_dip_top_deg": e["dip_top_deg"],
                    "dip_base_deg": f["dip_base_deg"], "expected_dip_base_deg": e["dip_base_deg"],
                    "throw_m": f["throw_m"], "expected_throw_m": throw, "heave_m": f["heave_m"],
                    "expected_heave_m": heave, "horizon_throw_error": float(np.median(rel)) if rel else np.nan,
                    "length_m": f["length_m"]})
    return out
