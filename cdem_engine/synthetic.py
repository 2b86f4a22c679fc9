"""Kinematic synthetic runs: a run folder from a prescribed displacement field, no DEM physics.

For testing and demonstrating post-processing on a known deformation: an assembly of
circular elements of cdem's four radii (times the unit scaling), densely packed by overlap
relaxation, in ``width_m`` × ``height_m``, 24 equal layers, a base and two lateral walls (layer 0),
displaced increment by increment by a planar normal fault through the base. The hanging wall
(above a plane of dip ``fault_dip_deg`` through ``(fault_x_m, 0)``, dipping towards +x, so the
fault reaches the top at ``fault_x_m - height_m / tan(dip)``) and the base and right wall under
it move down the dip by the boundary displacement; across a zone of half-width ``zone_m`` the
displacement ramps smoothly (a logistic profile), which gives a localised, known shear zone.
Increment 0 is the initial state, increment 1 ends a short "equilibration" (a uniform vertical
compaction of ``compaction`` strain), then each increment adds ``display_interval_m``.

The folder is written with :mod:`cdem_engine.writers`, exactly like an engine run, and its
``model_parameters.txt`` says ``generator = synthetic-kinematic`` so nobody mistakes it for DEM.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass

import numpy as np

from cdem_engine import writers
from cdem_engine.assembly import relaxed_packing

#: cdem's four element radii, in model units (BRIEF §3)
RADII_UNITS = (0.05, 0.075, 0.1, 0.125)
PREGROWTH_LAYERS = 24


@dataclass(frozen=True)
class SyntheticNormalFault:
    """Parameters of a synthetic normal-fault run (lengths in metres, angles in degrees)."""

    width_m: float = 10_000.0
    height_m: float = 5_000.0
    fault_x_m: float = 4_000.0
    fault_dip_deg: float = 60.0
    zone_m: float = 150.0
    display_interval_m: float = 50.0
    increments: int = 20  # after equilibration
    compaction: float = 0.002
    unit_scaling_m: float = 1000.0  # radii are cdem's 0.05-0.125 units times this
    packing_fraction: float = 0.80
    seed: int = 1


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


def write_synthetic_normal_fault(folder: str | os.PathLike, p: SyntheticNormalFault = SyntheticNormalFault()) -> str:
    """Write the synthetic run folder; returns its path."""
    folder = os.fspath(folder)
    os.makedirs(folder, exist_ok=True)
    rng = np.random.default_rng(p.seed)
    x, y, r = relaxed_packing(p.width_m, p.height_m, np.array(RADII_UNITS) * p.unit_scaling_m,
                              p.packing_fraction, rng)
    layer = np.minimum((y / (p.height_m / PREGROWTH_LAYERS)).astype(np.int64) + 1, PREGROWTH_LAYERS)
    wr = float(r.max())
    wx, wy, side = wall_elements(p.width_m, p.height_m, wr)
    x0 = np.concatenate([x, wx])
    y0 = np.concatenate([y, wy])
    radius = np.concatenate([r, np.full(wx.size, wr)])
    layers = np.concatenate([layer, np.zeros(wx.size, np.int64)])
    is_wall = layers <= 0
    side = np.concatenate([np.full(x.size, np.nan), side])  # 0 base, -1 left, +1 right wall
    dip = np.radians(p.fault_dip_deg)
    direction = np.array([np.cos(dip), -np.sin(dip)])
    # signed distance from the fault plane x = fault_x - y / tan(dip), positive in the hanging wall
    normal = np.array([np.sin(dip), np.cos(dip)])
    dist = (x0 - p.fault_x_m) * normal[0] + y0 * normal[1]
    weight = 1.0 / (1.0 + np.exp(-dist / (p.zone_m / 4)))
    hanging_wall_walls = is_wall & (((side == 0) & (x0 > p.fault_x_m)) | (side == 1))
    weight[is_wall] = hanging_wall_walls[is_wall].astype(float)

    params = asdict(p)
    n_total = p.increments + 2
    summary = {
        "generator": "synthetic-kinematic",
        "elements": int(x0.size), "wall_elements": int(is_wall.sum()),
        "width_m": p.width_m, "height_m": p.height_m,
        "radii_m": sorted({round(float(v), 6) for v in r}), "max_radius_m": wr,
        "boundary": "normal-fault", "fault_dip": p.fault_dip_deg, "fault_x_m": p.fault_x_m,
        "display_interval": p.display_interval_m, "increments": n_total,
        "equilibration_increment": 1,
        "boundary_displacement_total_m": p.display_interval_m * p.increments,
        **{f"synthetic_{k}": v for k, v in params.items()},
    }
    writers.write_key_values(os.path.join(folder, writers.PARAMETERS_FILE), summary,
                             "Summary of a synthetic kinematic run (no DEM physics): cdem-engine synthetic\n"
                             "lengths in metres, angles in degrees")
    for k in range(n_total):
        settle = min(k, 1) * p.compaction
        d = max(k - 1, 0) * p.display_interval_m
        xs = x0 + weight * d * direction[0]
        ys = y0 * (1 - settle * ~is_wall) + weight * d * direction[1]
        writers.write_increment(folder, k, step=k * 1000, time_s=k * 10.0, displacement=d,
                                columns={"x": xs, "y": ys, "radius": radius, "layer": layers})
    writers.write_complete(folder, f"synthetic run complete: {n_total} increments")
    return folder
