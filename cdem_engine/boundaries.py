"""Boundary conditions: which wall elements exist and how each group of them moves (BRIEF §3).

Walls are rows of wall elements (layer 0) of the smallest radius, touching. Each boundary class
lays out named wall groups and gives each group's velocity in the two phases (equilibration:
everything at rest; deformation: the moving groups at the boundary speed v = 25 dt m/s). Geometry
and interaction are apart: the contact law (friction, cohesion) of a group is set by the
simulation from the runtime keys.

Conventions: x to the right, y up, the base at y = 0, the assembly in 0..W × 0..H. A planar fault
dips towards +x and cuts the base at ``fault_position × W``; its hanging wall is to the right.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cdem_engine.assembly import wall_line
from cdem_engine.setup import Derived, Parameters


@dataclass
class WallGroup:
    name: str
    x: np.ndarray
    y: np.ndarray
    is_base: bool = False
    velocity: tuple[float, float] = (0.0, 0.0)  # during deformation (m/s)


@dataclass
class Boundary:
    """Base: a box with base, left and right walls, none moving."""

    p: Parameters
    d: Derived
    groups: list[WallGroup] = field(default_factory=list)

    #: groups removed (made absent) at the end of equilibration
    removed_after_equilibration: tuple[str, ...] = ()

    def __post_init__(self):
        W, H = self.d.width_m, self.d.height_m
        self.rw = self.d.radii_m[0]
        self.top = (2 * H if self.p.tall_walls else H) + 2 * self.d.max_radius_m
        self.build(W, H)

    # -- geometry helpers --------------------------------------------------------------------
    def base(self, name, x0, x1, moving=(0.0, 0.0)):
        x, y = wall_line(x0, -self.rw, x1, -self.rw, self.rw)
        self.groups.append(WallGroup(name, x, y, True, moving))

    def side(self, name, x, moving=(0.0, 0.0), bottom=None, top=None):
        bottom = self.rw if bottom is None else bottom
        top = self.top if top is None else top
        xs, ys = wall_line(x, bottom, x, top, self.rw)
        self.groups.append(WallGroup(name, xs, ys, False, moving))

    def build(self, W, H):
        self.base("base", -self.rw, W + self.rw)
        self.side("left", -self.rw)
        self.side("right", W + self.rw)

    # -- motion ------------------------------------------------------------------------------
    def direction_sign(self, deform_fraction: float) -> float:
        """+1 for the forward motion, -1 after an inversion."""
        inv = self.p.inversion_at
        return -1.0 if inv is not None and deform_fraction >= inv else 1.0

    def displacement_rate(self) -> float:
        """Net boundary displacement per second of deformation (m/s), for the increment header."""
        return self.d.boundary_velocity_m_per_s

    def moving(self) -> bool:
        return any(g.velocity != (0.0, 0.0) for g in self.groups)


class PlanarFault(Boundary):
    """Normal or reverse fault through the base; the hanging-wall base and right wall move along it.

    A ramp of wall elements lies along the fault plane below the base: the footwall's for a normal
    fault (the hanging wall slides down it), the hanging wall's for a reverse fault (it rises with
    the hanging wall and pushes the cover up).
    """

    def build(self, W, H):
        v = self.d.boundary_velocity_m_per_s
        dip = math.radians(self.p.fault_dip)
        xf = self.p.fault_position * W
        normal = self.p.boundary == "normal-fault"
        down_dip = (v * math.cos(dip), -v * math.sin(dip))
        motion = down_dip if normal else (-down_dip[0], -down_dip[1])
        total = v * max(self.p.total_time - self.p.equilibration_time, 0.0) + 2 * self.d.max_radius_m
        self.base("base_footwall", -self.rw, xf)
        self.base("base_hanging_wall", xf, W + self.rw, motion)
        self.side("left", -self.rw)
        self.side("right", W + self.rw, motion)
        depth = total * math.sin(dip) + self.rw
        x, y = wall_line(xf, -self.rw, xf + depth / math.tan(dip), -self.rw - depth, self.rw)
        self.groups.append(WallGroup("fault_ramp", x, y, False, (0.0, 0.0) if normal else motion))


class CentralBlock(Boundary):
    """Caldera (central base block down) or piston (up) between two vertical faults."""

    def build(self, W, H):
        v = self.d.boundary_velocity_m_per_s
        half = 0.5 * self.p.caldera_width * W
        x1, x2 = 0.5 * W - half, 0.5 * W + half
        caldera = self.p.boundary == "caldera"
        motion = (0.0, -v if caldera else v)
        total = v * max(self.p.total_time - self.p.equilibration_time, 0.0) + 2 * self.d.max_radius_m
        self.base("base_left", -self.rw, x1)
        self.base("base_block", x1, x2, motion)
        self.base("base_right", x2, W + self.rw)
        self.side("left", -self.rw)
        self.side("right", W + self.rw)
        for name, x in (("fault_left", x1), ("fault_right", x2)):
            xs, ys = wall_line(x, -3 * self.rw, x, -3 * self.rw - total, self.rw)
            self.groups.append(WallGroup(name, xs, ys, False, (0.0, 0.0) if caldera else motion))


class Detachment(Boundary):
    """Lateral wall(s) move inwards over a fixed base (the base's friction is the detachment's)."""

    def build(self, W, H):
        v = self.d.boundary_velocity_m_per_s
        both = self.p.moving_walls == "both"
        self.base("base", -self.rw - W, 2 * W + self.rw)  # long enough for the walls to travel over
        self.side("left", -self.rw, (v, 0.0) if self.p.moving_walls in ("left", "both") else (0.0, 0.0))
        self.side("right", W + self.rw, (-v, 0.0) if self.p.moving_walls in ("right", "both") else (0.0, 0.0))
        self._rate = 2 * v if both else v

    def displacement_rate(self) -> float:
        return self._rate


class ReposeCollapse(Boundary):
    """After equilibration one or both lateral walls are removed; nothing moves."""

    def build(self, W, H):
        self.base("base", -self.rw - W, 2 * W + self.rw)  # room for the pile to spread
        self.side("left", -self.rw)
        self.side("right", W + self.rw)
        self.removed_after_equilibration = {"left": ("left",), "right": ("right",),
                                            "both": ("left", "right")}[self.p.removed_walls]

    def displacement_rate(self) -> float:
        return 0.0


class Biaxial(Boundary):
    """Sample between a base and a top wall, free lateral edges under a confining pressure.

    The top wall moves down at v after equilibration; axial strain = shortening / sample height
    at the end of equilibration. The confining pressure acts on the elements of the free edges
    (the outermost element of each horizontal band, one maximum diameter thick), as a force
    ``P × 2r`` per metre of thickness pointing inwards, ramped from 0 at mid-equilibration to full
    at its end.
    """

    def build(self, W, H):
        self.base("base", -W, 2 * W)
        x, y = wall_line(-W, H + self.rw, 2 * W, H + self.rw, self.rw)
        self.groups.append(WallGroup("top", x, y, False, (0.0, -self.d.boundary_velocity_m_per_s)))

    def pressure(self, time_s: float) -> float:
        """Confining pressure (Pa) at model time ``time_s``."""
        teq = self.p.equilibration_time
        ramp = 0.0 if time_s <= 0.5 * teq else min((time_s - 0.5 * teq) / (0.5 * teq), 1.0)
        return self.p.confining_pressure * ramp


BOUNDARY_CLASSES = {"normal-fault": PlanarFault, "reverse-fault": PlanarFault, "caldera": CentralBlock,
                    "piston": CentralBlock, "detachment": Detachment, "repose-collapse": ReposeCollapse,
                    "biaxial": Biaxial}


def make_boundary(p: Parameters, d: Derived) -> Boundary:
    return BOUNDARY_CLASSES[p.boundary](p, d)


def edge_forces(x, y, radius, free, pressure_pa: float, band_m: float):
    """Inward forces (N/m) on the outermost free element of each horizontal band (biaxial).

    Returns (ex, ey) arrays of the size of x.
    """
    ex = np.zeros(x.size)
    ey = np.zeros(x.size)
    if pressure_pa == 0 or not free.any():
        return ex, ey
    idx = np.flatnonzero(free)
    band = np.floor((y[idx] - y[idx].min()) / band_m).astype(np.int64)
    order = np.lexsort((x[idx], band))
    b_sorted = band[order]
    first = np.r_[True, b_sorted[1:] != b_sorted[:-1]]
    last = np.r_[b_sorted[1:] != b_sorted[:-1], True]
    left = idx[order[first]]
    right = idx[order[last]]
    ex[left] += pressure_pa * 2 * radius[left]
    ex[right] -= pressure_pa * 2 * radius[right]
    return ex, ey


def surface_elements(x, y, radius, mask, column_m: float) -> np.ndarray:
    """Indices of the highest element top (y + r) in each column of width ``column_m`` (among ``mask``)."""
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return idx
    col = np.floor((x[idx] - x[idx].min()) / column_m).astype(np.int64)
    top = y[idx] + radius[idx]
    order = np.lexsort((-top, col))
    first = np.r_[True, col[order][1:] != col[order][:-1]]
    return idx[order[first]]


def overburden_forces(x, y, radius, mask, pressure_pa: float, column_m: float):
    """Downward forces (N/m): ``P × column width`` on the surface element of each column, so they sum
    to the pressure times the surface's horizontal length (columns × width)."""
    ey = np.zeros(x.size)
    if pressure_pa == 0:
        return ey
    top = surface_elements(x, y, radius, mask, column_m)
    ey[top] = -pressure_pa * column_m
    return ey
