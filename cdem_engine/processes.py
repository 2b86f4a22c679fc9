"""The operations a run applies to its :class:`~cdem_engine.state.State` between chunks of steps
(HOOMD-blue's operations): removal of elements lost from the model, erosion above a base level,
the external loads (a boundary's confining pressure, an overburden), the cementation of the
contacts at the end of equilibration and syn-tectonic sedimentation (BRIEF §3).

Every chunk starts with :class:`LostElements`; with an operation whose ``updates`` is True the
chunks are at most ``UPDATE_CHUNK`` steps and the others run at each chunk's start, in the order of
:func:`chunk_operations`. Units: metres, seconds, newtons per metre of thickness, pascals.
"""

from __future__ import annotations

import math

import numpy as np

from cdem_engine import kernels
from cdem_engine.state import State
from cdem_post.shared.geometry import edge_load
from cdem_post.shared.model import PREGROWTH_LAYERS

UPDATE_CHUNK = 50  # steps between updates of external forces and erosion
SEDIMENT_INCREMENTS = 30  # sediment interval = display interval x 30 (BRIEF §3)
SETTLING_FRACTION = 0.2  # settling time = equilibration time x 0.2
SEA_LEVEL_FACTORS = {"static": 0.0, "low": 0.25, "mid": 0.5, "high": 0.75}


class LostElements:
    """Free elements that left the model — fell below its lowest wall by more than the model's
    height, over a wall with nothing under them — are removed like eroded ones (row kept, radius
    0), so that none falls forever; run_complete.txt counts every removed element."""

    updates = False
    rule = "free elements more than height_m below the lowest wall are removed (radius 0)"

    def __init__(self, height_m: float):
        self.height_m = height_m

    def apply(self, state: State, step: int) -> None:
        floor = float(state.y[state.wall & state.active].min()) - self.height_m
        lost = state.free & (state.y < floor)
        if lost.any():
            state.remove(lost)
            state.rebuild()


class Erosion:
    """Free elements above the erosion base level (m) are removed, from the end of equilibration on."""

    updates = True

    def __init__(self, base_level_m: float, from_step: int):
        self.base_level_m = base_level_m
        self.from_step = from_step

    def apply(self, state: State, step: int) -> None:
        if step < self.from_step:
            return
        gone = state.free & (state.y > self.base_level_m)
        if gone.any():
            state.remove(gone)
            state.rebuild()


class Overburden:
    """Downward forces of an overburden pressure on the top surface: exactly P per metre of its
    horizontal length (:func:`cdem_post.shared.geometry.edge_load`), ramped up from 0 over the first
    half of equilibration."""

    def __init__(self, pressure_pa: float, steps_equilibration: int):
        self.pressure_pa = pressure_pa
        self.ramp_steps = 0.5 * steps_equilibration

    def pressure(self, step: int) -> float:
        """The overburden pressure (Pa) at ``step``."""
        P = self.pressure_pa
        return P if self.ramp_steps <= 0 else P * min(step / self.ramp_steps, 1.0)

    def load(self, state: State, step: int, free: np.ndarray) -> np.ndarray:
        return edge_load(state.x, state.y, state.radius, free, self.pressure(step), "top")


class ExternalForces:
    """``fx_ext, fy_ext`` for the next chunk: the sum of the loads (each gives vertical forces, N/m,
    for the free elements at ``step``)."""

    updates = True

    def __init__(self, loads):
        self.loads = loads

    def apply(self, state: State, step: int) -> None:
        free = state.free
        state.fx_ext[:] = 0.0
        state.fy_ext[:] = 0.0
        for load in self.loads:
            state.fy_ext += load(state, step, free)


def chunk_operations(params, derived, boundary) -> list:
    """The operations at each chunk's start, in their order: lost elements, erosion, the loads."""
    ops = [LostElements(derived.height_m)]
    if params.erosion_base_level is not None:
        ops.append(Erosion(params.erosion_base_level, derived.steps_equilibration))
    loads = list(boundary.loads())
    if params.overburden_pressure > 0:
        loads.append(Overburden(params.overburden_pressure, derived.steps_equilibration).load)
    if loads:
        ops.append(ExternalForces(loads))
    return ops


def cement(state: State, params, walls=None) -> None:
    """The end of equilibration: the free elements' contacts with free elements touching now get
    their bond (bonded: within 0.1 % of touching; not across layers with flexural slip) or their
    cohesion (frictional-cohesive, when C0 > 0); their contacts with the elements of a wall group
    whose cohesion is > 0 (``walls``, a :class:`cdem_engine.records.Walls`) get its cohesion."""
    free = ~state.wall
    slots = np.arange(state.K)[None, :] < state.nbn[:, None]
    j = np.where(slots, state.nb, 0)
    d = np.hypot(state.x[j] - state.x[:, None], state.y[j] - state.y[:, None])
    R = state.radius[:, None] + state.radius[j]
    inactive = ~state.active[j] | ~state.active[:, None]
    if params.material == "bonded":
        touching = slots & (d <= R * (1 + 1e-3)) & ~inactive & ~state.wall[j] & free[:, None]
        if params.flexural_slip:
            touching &= state.layer[j] == state.layer[:, None]
        state.flags[touching] |= kernels.FLAG_BOND
    else:
        touching = slots & (d < R) & ~inactive & ~state.wall[j] & free[:, None]
        if params.cohesion > 0:
            state.flags[touching] |= kernels.FLAG_COHESION
        if walls is not None:
            state.flags[slots & kernels.touching_walls(state.elements(), state.contacts(), walls)] |= kernels.FLAG_COHESION


class Sedimentation:
    """Syn-tectonic sedimentation (BRIEF §3): every ``SEDIMENT_INCREMENTS`` increments of boundary
    motion the space between the surface and sea level is filled with a growth layer, then the
    model settles with the boundaries at rest for ``SETTLING_FRACTION`` × the equilibration time.

    Sea level starts at the top of the model after equilibration and rises with the boundary
    displacement × the ``sea_level_rise`` factor.
    """

    def __init__(self, params, derived, steps_per_increment: int, deform_total: int):
        from cdem_post.errors import CdemInputError

        self.params, self.derived = params, derived
        self.every = SEDIMENT_INCREMENTS * steps_per_increment
        self.settle_steps = int(round(SETTLING_FRACTION * params.equilibration_time / derived.dt_s))
        between = self.every * derived.dt_s
        if self.settle_steps * derived.dt_s > between:
            raise CdemInputError(
                f"sedimentation: the settling time ({SETTLING_FRACTION:g} x equilibration_time = "
                f"{SETTLING_FRACTION * params.equilibration_time:g} s) exceeds the time between sedimentation events "
                f"({SEDIMENT_INCREMENTS} x display_interval of boundary displacement = {between:.0f} s): set a "
                "larger display_interval or a shorter equilibration_time")
        self.events_total = deform_total // self.every
        self.events = 0  # growth layers deposited so far
        self.sea_level0: float | None = None

    def due(self, deform_steps: int) -> bool:
        """Whether a growth layer is due after ``deform_steps`` steps of boundary motion."""
        return deform_steps > 0 and deform_steps % self.every == 0 and self.events < deform_steps // self.every

    def start(self, state: State) -> None:
        """The end of equilibration: sea level starts at the model's top."""
        live = state.free
        self.sea_level0 = float(np.max(state.y[live] + state.radius[live]))

    def sea_level(self, step: int) -> float:
        """Sea level (m): the top after equilibration + (step − E) × the boundary displacement per step
        × the rise factor."""
        per_step_m = self.derived.boundary_velocity_m_per_s * self.derived.dt_s
        return self.sea_level0 + max(step - self.derived.steps_equilibration, 0) * per_step_m * SEA_LEVEL_FACTORS[
            self.params.sea_level_rise]

    def deposit(self, state: State, step: int) -> int:
        """Fill the space between the surface and sea level with new elements (one growth layer).

        New elements come from a dense packing of the region (:func:`packed_fill`), kept where they lie
        wholly below sea level, above the local surface and clear of every existing element and wall;
        they are appended as rows with layer PREGROWTH_LAYERS (24) + event number. Returns how many
        were added.
        """
        sea = self.sea_level(step)
        free = state.free
        surf_x, surf_y = self._surface(state)
        x0 = float(state.x[free].min() - state.radius[free].max())
        x1 = float(state.x[free].max() + state.radius[free].max())
        rng = np.random.default_rng([self.params.seed, 1 + self.events])
        nx, ny, nr = packed_fill(state, self.derived.radii_m, x0, x1, sea, surf_x, surf_y, rng)
        return self._append(state, nx, ny, nr)

    def _surface(self, state: State):
        """The model's surface: the tops (m) of its highest free elements per column of one largest
        diameter, x ascending."""
        from cdem_post.shared.geometry import surface_elements

        top = surface_elements(state.x, state.y, state.radius, state.free, 2 * self.derived.max_radius_m)
        order = np.argsort(state.x[top])
        return state.x[top][order], (state.y[top] + state.radius[top])[order]

    def _append(self, state: State, nx, ny, nr) -> int:
        """Append new elements as the growth layer of this event (rows at the end); how many."""
        if nx.size == 0:
            return 0
        state.append(x=nx, y=ny, radius=nr, layer=np.full(nx.size, PREGROWTH_LAYERS + self.events + 1, np.int64),
                     inv_mass=1.0 / (self.params.density * math.pi * nr ** 2))
        state.rebuild()
        return int(nx.size)


def packed_fill(state: State, radii, x0: float, x1: float, sea: float, surf_x, surf_y, rng):
    """New elements filling x0..x1 between the surface (``surf_x, surf_y``: its tops, x ascending) and
    ``sea`` (m): a packing settled on the surface profile, kept where each lies wholly below sea level,
    above the surface and clear of every present element and wall, one of each overlapping new pair
    dropped. Returns their x, y, radius (empty when there is no room)."""
    from scipy.spatial import cKDTree

    from cdem_engine.assembly import relaxed_packing

    max_radius = float(np.max(radii))
    y0 = float(np.min(np.interp([x0, x1], surf_x, surf_y), initial=np.inf))
    y0 = min(y0, float(np.min(surf_y[(surf_x >= x0) & (surf_x <= x1)], initial=y0))) - 2 * max_radius
    empty = np.zeros(0)
    if sea <= y0 + 2 * float(np.min(radii)) or x1 <= x0:
        return empty, empty, empty
    # deposit onto the actual surface: a packing settled on the surface profile, below sea level
    floor = lambda px: np.interp(px + x0, surf_x, surf_y) - y0  # noqa: E731  (packing coordinates)
    nx, ny, nr = relaxed_packing(x1 - x0, sea - y0, radii, 0.8, rng, iterations=800, settle=True, floor=floor)
    nx, ny = nx + x0, ny + y0
    keep = (ny + nr <= sea) & (ny - nr >= np.interp(nx, surf_x, surf_y))
    nx, ny, nr = nx[keep], ny[keep], nr[keep]
    if nx.size:
        existing = state.active
        tree = cKDTree(np.column_stack([state.x[existing], state.y[existing]]))
        er = state.radius[existing]
        reach = nr + er.max()
        clear = np.ones(nx.size, bool)
        for k, near in enumerate(tree.query_ball_point(np.column_stack([nx, ny]), reach)):
            if near and np.any(np.hypot(state.x[existing][near] - nx[k], state.y[existing][near] - ny[k])
                               < nr[k] + er[near]):
                clear[k] = False
        nx, ny, nr = nx[clear], ny[clear], nr[clear]
    if nx.size > 1:  # the relaxed packing leaves small overlaps: drop one element of each such pair
        pairs = cKDTree(np.column_stack([nx, ny])).query_pairs(2 * max_radius, output_type="ndarray")
        dropped = np.zeros(nx.size, bool)
        for i, j in pairs[np.argsort(pairs[:, 1], kind="stable")]:
            if not dropped[i] and not dropped[j] and np.hypot(nx[i] - nx[j], ny[i] - ny[j]) < nr[i] + nr[j]:
                dropped[j] = True
        nx, ny, nr = nx[~dropped], ny[~dropped], nr[~dropped]
    return nx, ny, nr


class DeltaSedimentation(Sedimentation):
    """A delta (``sedimentation = delta``): after every increment, ``delta_supply`` m² of new elements
    (per metre of thickness) are delivered at the shoreline and left to find their own slope.

    Sea level starts ``delta_water_depth`` m above the model's top after equilibration and rises as
    for growth strata (``sea_level_rise``). Land is to the left of ``delta_shoreline`` × W (0, the
    default: the left wall is the coast; further in, the first deliveries spread both ways). The
    shoreline is where the delta's top (its topset) ends: the first column seaward of the feeding point
    whose surface lies more than one largest diameter below sea level. The supply is the part of a
    packing of the water column seaward of there (:func:`packed_fill`) nearest to the shoreline at sea
    level, never above it, so the topset builds to sea level and what is delivered at the top of the
    front rolls down it: the front stands at the material's angle of repose, the foresets. Each delivery is a growth layer (a time line: the
    clinoforms), with no settling pause (the boundary keeps moving).
    """

    def __init__(self, params, derived, steps_per_increment: int, deform_total: int):
        self.params, self.derived = params, derived
        self.every = steps_per_increment
        self.settle_steps = 0
        self.events_total = deform_total // self.every
        self.events = 0
        self.sea_level0: float | None = None

    def start(self, state: State) -> None:
        """The end of equilibration: sea level starts delta_water_depth above the model's top."""
        super().start(state)
        self.sea_level0 += self.params.delta_water_depth

    def shoreline_x(self, surf_x, surf_y, sea: float) -> float:
        """The shoreline (m): the first surface column at or seaward of the feeding point deeper than one
        largest diameter below ``sea`` (the feeding point when the sea is deep there)."""
        feed = self.params.delta_shoreline * self.derived.width_m
        deep = (surf_x >= feed) & (surf_y < sea - 2 * self.derived.max_radius_m)
        return float(surf_x[deep][0]) if deep.any() else float(surf_x[-1])

    def deposit(self, state: State, step: int) -> int:
        """One delivery: the supply placed in the water column seaward of the shoreline (class docstring)."""
        d = self.derived
        sea = self.sea_level(step)
        surf_x, surf_y = self._surface(state)
        shore = self.shoreline_x(surf_x, surf_y, sea)
        supply = self.params.delta_supply
        # room for the supply: the water column seaward of the shore, up to twice the supply's area; where the
        # packing found less than the supply clear of the elements already there (a front still falling
        # through the water), twice that room, and so on to the model's end
        grid = np.linspace(shore, float(surf_x[-1]), 400)
        depth = np.clip(sea - np.interp(grid, surf_x, surf_y), 0.0, None)
        room = np.concatenate([[0.0], np.cumsum(0.5 * (depth[1:] + depth[:-1]) * np.diff(grid))])
        x0 = shore - 2 * d.max_radius_m
        rng = np.random.default_rng([self.params.seed, 1 + self.events])
        for times in (2.0, 4.0, 8.0, 16.0):
            reach = float(np.interp(times * supply / 0.8, room, grid)) if room[-1] > 0 else shore
            nx, ny, nr = packed_fill(state, d.radii_m, x0, reach + 2 * d.max_radius_m, sea, surf_x, surf_y, rng)
            if np.sum(np.pi * nr ** 2) >= supply or reach >= grid[-1]:
                break
        if nx.size:  # the nearest to the shoreline at sea level first, up to the supply: they fall from there
            near = np.argsort(np.hypot(nx - shore, sea - ny), kind="stable")
            area = np.cumsum(np.pi * nr[near] ** 2)
            near = near[: int(np.searchsorted(area, supply, side="right"))]
            nx, ny, nr = nx[near], ny[near], nr[near]
        return self._append(state, nx, ny, nr)
