"""The run: initialisation, the step loop, increments, checkpoints and resume.

One step (velocity Verlet, :func:`cdem_engine.kernels.run_steps`)::

    v += (F/m + g) dt/2, damped implicitly by ν      (half kick; walls take their group velocity)
    x += v dt                                          (drift)
    if some element moved more than skin/2 since the last neighbour build: rebuild the Verlet list
    F = contact forces (+ external forces)           (per element; a pair inside a Newton block once)
    v += (F/m + g) dt/2, damped                       (half kick; one pass with the next step's first)

The run::

    step 0            increment 0 (the packed assembly), model_parameters.txt, runtime.txt, assembly.txt
    0 .. E            equilibration: every wall at rest (biaxial: confining pressure ramped up)
    E                 increment 1 = equilibration_increment; the contacts touching now get their
                      cohesion (frictional-cohesive) or bonds (bonded); repose walls are removed
    E .. end          the boundary moves at v = 25 dt; an increment every display interval,
                      each followed by a checkpoint; inversion (if set) reverses the motion
    end               run_complete.txt (run_failed.txt with the reason if it stopped on an error)

A stop request (``stop_requested.txt`` in the folder, written by ``cdem-engine stop``) is seen
between chunks: during deformation the run writes its current state as a last increment and a
checkpoint, during equilibration a checkpoint only; then ``run_stopped.txt`` and a clean exit.
``--resume`` continues it (the stop increment stays; numbering goes on after it).

Steps run in chunks that end at increments and events; within a chunk everything is in numba.
Chunk ends depend only on step numbers, so a resumed run takes exactly the steps of an
uninterrupted one and writes the same increments.
"""

from __future__ import annotations

import io
import math
import os
import sys
import time as _time

import numpy as np
from tqdm import tqdm

import cdem_post.shared.threads  # noqa: F401  (OpenMP first, before kernels compile)
from cdem_engine import kernels
from cdem_post.shared import runfolder
from cdem_engine.assembly import layers_of, packed_assembly, write_assembly
from cdem_engine.boundaries import Biaxial, confining_forces, make_boundary, overburden_forces
from cdem_engine.constants import Derived, derive
from cdem_engine.runtime import COHESION_LAWS, Parameters, format_runtime
from cdem_post.errors import CdemInputError
from cdem_post.shared.model import PREGROWTH_LAYERS, weak_layers

K_START = 16
UPDATE_CHUNK = 50  # steps between updates of surface/edge forces and erosion
STOP_CHECK = 2000  # at most this many steps between looks for a stop request
SEDIMENT_INCREMENTS = 30  # sediment interval = display interval x 30 (BRIEF §3)
SETTLING_FRACTION = 0.2  # settling time = equilibration time x 0.2
SEA_LEVEL_FACTORS = {"static": 0.0, "low": 0.25, "mid": 0.5, "high": 0.75}
LAYERED_FRICTION_LAYERS = (5, 6, 7, 8, 13, 14, 15, 16, 21, 22, 23, 24)


class StopRequested(Exception):
    """A stop request file appeared in the run folder (raised between chunks of steps)."""


class Simulation:
    """A model run writing its folder (docs/FORMAT.md). See the module docstring for the order."""

    def __init__(self, params: Parameters, folder: str | os.PathLike):
        self.p = params
        self.d: Derived = derive(params)
        self.folder = os.fspath(folder)
        self.boundary = make_boundary(params, self.d)
        self.biaxial = isinstance(self.boundary, Biaxial)
        self.stress = params.calculate_stress or self.biaxial
        self.updates = (self.biaxial or params.overburden_pressure > 0 or params.erosion_base_level is not None
                        or hasattr(self.boundary, "chunk_velocities"))
        self._steps_layout()

    # -- schedule ----------------------------------------------------------------------------
    def _steps_layout(self) -> None:
        p, d = self.p, self.d
        E = d.steps_equilibration
        rate = self.boundary.displacement_rate()
        if p.boundary == "repose-collapse":
            per = p.display_interval / d.dt_s
        elif self.biaxial:  # display interval in axial strain of the W-long sample
            per = p.display_interval * d.width_m / (rate * d.dt_s)
        else:
            per = p.display_interval / (rate * d.dt_s)
        self.steps_per_increment = max(int(round(per)), 1)
        self.increments_after = max((d.steps_total - E) // self.steps_per_increment, 0)
        if self.increments_after == 0:
            raise CdemInputError(f"display_interval = {p.display_interval} is longer than the deformation phase "
                                 f"({p.total_time - p.equilibration_time:g} s): no increment would be written")
        self.deform_total = self.increments_after * self.steps_per_increment
        self.inversion_deform = None
        self.inversion_step = None  # absolute, for a run without settling pauses
        if p.inversion_at is not None:
            self.inversion_deform = int(round(p.inversion_at * self.deform_total))
            self.inversion_step = E + self.inversion_deform
        self.paused = 0  # settling steps so far (boundaries at rest)
        self.sed_events = 0
        self.sea_level0 = None
        self.sed_every = self.settle_steps = self.sed_events_total = 0
        if p.sedimentation:
            if self.biaxial or p.boundary == "repose-collapse":
                raise CdemInputError(f"sedimentation = true: syn-tectonic sedimentation needs a moving boundary, "
                                     f"not boundary = {p.boundary}")
            self.sed_every = SEDIMENT_INCREMENTS * self.steps_per_increment
            self.settle_steps = int(round(SETTLING_FRACTION * p.equilibration_time / d.dt_s))
            between = self.sed_every * d.dt_s
            if self.settle_steps * d.dt_s > between:
                raise CdemInputError(
                    f"sedimentation: the settling time ({SETTLING_FRACTION:g} x equilibration_time = "
                    f"{SETTLING_FRACTION * p.equilibration_time:g} s) exceeds the time between sedimentation events "
                    f"({SEDIMENT_INCREMENTS} x display_interval of boundary displacement = {between:.0f} s): set a "
                    "larger display_interval or a shorter equilibration_time")
            self.sed_events_total = self.deform_total // self.sed_every
        self.steps_run = E + self.deform_total + self.sed_events_total * self.settle_steps

    def deform_steps(self, step: int | None = None) -> int:
        """Steps of boundary motion up to ``step`` (default now): settling pauses do not count."""
        step = self.step if step is None else step
        return max(step - self.d.steps_equilibration - self.paused, 0)

    def displacement_of(self, deform: int) -> float:
        """Net boundary displacement (m), axial strain (biaxial) or 0 (repose) after ``deform`` steps."""
        if deform <= 0:
            return 0.0
        dt = self.d.dt_s
        rate = self.boundary.displacement_rate()
        if self.biaxial:
            return rate * dt * deform / self.sample_length0
        if self.inversion_deform is not None and deform > self.inversion_deform:
            return rate * dt * (self.inversion_deform - (deform - self.inversion_deform))
        return rate * dt * deform

    def displacement_at(self, step: int) -> float:
        """Net boundary displacement at absolute ``step`` (counting the pauses so far)."""
        return self.displacement_of(self.deform_steps(step))

    def sea_level(self, step: int | None = None) -> float:
        """Sea level (m): the top after equilibration + (step − E) |u̇| × factor (BRIEF §3)."""
        step = self.step if step is None else step
        u_dot = self.d.boundary_velocity_m_per_s * self.d.dt_s
        return self.sea_level0 + max(step - self.d.steps_equilibration, 0) * u_dot * SEA_LEVEL_FACTORS[
            self.p.sea_level_rise]

    # -- initialisation ----------------------------------------------------------------------
    def initialise(self, write: bool = True) -> None:
        """Assembly, walls, state, the summary and increment 0 (cdem's Initialize).

        ``write=False`` only rebuilds the in-memory set-up (before loading a checkpoint).
        """
        p, d = self.p, self.d
        os.makedirs(self.folder, exist_ok=True)
        x, y, r, source = packed_assembly(d.width_m, d.height_m, d.radii_m, p.seed, p.assembly_file,
                                            d.kn_n_per_m)
        self.assembly_source = source
        if hasattr(self.boundary, "footwall"):  # a sculpted fault: its footwall is not modelled
            keep = ~self.boundary.footwall(x, y, r)
            x, y, r = x[keep], y[keep], r[keep]
        layer = layers_of(y, d.height_m)
        n_free = x.size
        gx, gy, gid = [], [], []
        self.group_names = [g.name for g in self.boundary.groups]
        for k, g in enumerate(self.boundary.groups):
            gx.append(g.x)
            gy.append(g.y)
            gid.append(np.full(g.x.size, k, np.int32))
        wx, wy = np.concatenate(gx), np.concatenate(gy)
        n = n_free + wx.size
        self.n_free = n_free
        self.x = np.concatenate([x, wx])
        self.y = np.concatenate([y, wy])
        self.radius = np.concatenate([r, np.full(wx.size, self.boundary.rw)])
        self.layer = np.concatenate([layer, np.zeros(wx.size, np.int64)])
        self.wall = np.zeros(n, np.bool_)
        self.wall[n_free:] = True
        self.group = np.concatenate([np.full(n_free, -1, np.int32), *gid]).astype(np.int32)
        self.mu_scale = np.ones(n)
        self.strength_scale = np.ones(n)
        density = np.full(n, p.density)
        self.weak = self.weak_elements()
        if self.weak.any():
            if p.material == "bonded":
                self.strength_scale[self.weak] = p.weak_strength / 100.0
            else:
                self.mu_scale[self.weak] = p.weak_strength / 100.0
            density[self.weak] *= p.weak_density / 100.0
        if p.layered_friction is not None:
            self.mu_scale[np.isin(self.layer, LAYERED_FRICTION_LAYERS) & ~self.wall] = p.layered_friction / p.friction
        mass = density * math.pi * self.radius ** 2
        self.inv_mass = np.where(self.wall, 0.0, 1.0 / mass)
        self.active = np.ones(n, np.bool_)
        self.vx = np.zeros(n)
        self.vy = np.zeros(n)
        self.fx = np.zeros(n)
        self.fy = np.zeros(n)
        self.ex = np.zeros(n)
        self.ey = np.zeros(n)
        self.sxx = np.zeros(n)
        self.syy = np.zeros(n)
        self.sxy = np.zeros(n)
        self.x_ref = self.x.copy()
        self.y_ref = self.y.copy()
        self.K = K_START
        self._alloc_contacts(self.K)
        reach = 0.0  # how far apart a pair still interacts: a bond, or cohesion that holds in tension
        if p.material == "bonded":
            reach = p.breaking_strain * 2 * d.max_radius_m
        elif p.cohesion_law.startswith("tensile"):
            reach = p.cohesion / d.kn_n_per_m
        self.margin = max(0.2 * d.radii_m[0], 1.05 * reach)
        self._rebuild()
        self.step = 0
        self.number = 0
        self.sample_length0 = d.width_m
        self.group_mu = np.array([self._group_friction(nm, g.is_base)[0] for nm, g in
                                  zip(self.group_names, self.boundary.groups)])
        self.group_c = np.array([self._group_friction(nm, g.is_base)[1] for nm, g in
                                 zip(self.group_names, self.boundary.groups)])
        self._forces_now()
        if write:
            self.write_start_files()
            self.write_increment()

    def weak_elements(self) -> np.ndarray:
        """The weak interval: the lowest or highest round(24 × portion / 100) pre-growth layers."""
        return weak_layers(self.layer, self.p.weak_interval, self.p.weak_portion) & ~self.wall

    def _group_friction(self, name, is_base):
        p = self.p
        if is_base:
            mu = p.base_friction if p.base_friction is not None else p.wall_friction
            c = p.base_cohesion if p.base_cohesion is not None else p.wall_cohesion
            return mu, c
        return p.wall_friction, p.wall_cohesion

    def _alloc_contacts(self, K):
        n = self.x.size
        self.nb = np.full((n, K), -1, np.int32)
        self.nbn = np.zeros(n, np.int32)
        self.xs = np.zeros((n, K))
        self.flags = np.zeros((n, K), np.int8)
        self.nb2 = np.full((n, K), -1, np.int32)
        self.nbn2 = np.zeros(n, np.int32)
        self.xs2 = np.zeros((n, K))
        self.flags2 = np.zeros((n, K), np.int8)

    def _rebuild(self):
        """Rebuild the Verlet list now, growing K when needed; history carried over."""
        while True:
            most = kernels.build_neighbours(self.x, self.y, self.radius, self.active, self.wall, self.margin,
                                            self.nb2, self.nbn2, self.xs2, self.flags2,
                                            self.nb, self.nbn, self.xs, self.flags)
            if most <= self.K:
                break
            self._grow(int(most) + 4)
        self.nb[:] = self.nb2
        self.nbn[:] = self.nbn2
        self.xs[:] = self.xs2
        self.flags[:] = self.flags2
        self.x_ref[:] = self.x
        self.y_ref[:] = self.y

    def _grow(self, K):
        old = (self.nb, self.nbn, self.xs, self.flags)
        self.K = K
        self._alloc_contacts(K)
        k0 = old[0].shape[1]
        self.nb[:, :k0], self.nbn[:], self.xs[:, :k0], self.flags[:, :k0] = old

    def _material(self):
        p, d = self.p, self.d
        model = kernels.MODEL_BONDED if p.material == "bonded" else kernels.MODEL_FRICTIONAL
        return (d.kn_n_per_m, d.ks_n_per_m, p.friction, p.cohesion, model, p.breaking_strain, p.first_slip,
                p.flexural_slip, COHESION_LAWS.index(p.cohesion_law))

    def _elements(self):
        return (self.x, self.y, self.vx, self.vy, self.fx, self.fy, self.ex, self.ey, self.radius, self.inv_mass,
                self.wall, self.active, self.group, self.layer, self.mu_scale, self.strength_scale, self.x_ref, self.y_ref,
                self.sxx, self.syy, self.sxy)

    def _contacts(self):
        return (self.nb, self.nbn, self.xs, self.flags, self.nb2, self.nbn2, self.xs2, self.flags2)

    def _forces_now(self, stress: bool = False):
        kernels.contact_forces(self.x, self.y, self.vx, self.vy, self.radius, self.active, self.wall, self.group,
                               self.layer, self.mu_scale, self.strength_scale, self.nb, self.nbn, self.xs, self.flags,
                               self._material(), self.group_mu, self.group_c, 0.0, self.fx, self.fy,
                               self.sxx, self.syy, self.sxy, stress)

    # -- phases ------------------------------------------------------------------------------
    def group_velocities(self, rest: bool = False):
        """Wall group velocities now: at rest during equilibration and settling; reversed after inversion."""
        n = len(self.boundary.groups)
        vx, vy = np.zeros(n), np.zeros(n)
        if rest or self.step < self.d.steps_equilibration:
            return vx, vy
        deform = self.deform_steps()
        sign = -1.0 if self.inversion_deform is not None and deform >= self.inversion_deform else 1.0
        for k, g in enumerate(self.boundary.groups):
            vx[k], vy[k] = sign * g.velocity[0], sign * g.velocity[1]
        return vx, vy

    def end_of_equilibration(self) -> None:
        """Cohesion / bonds for the contacts touching now; removed walls; the biaxial sample height."""
        free = ~self.wall
        for name in self.boundary.removed_after_equilibration:
            k = self.group_names.index(name)
            gone = self.group == k
            self.active[gone] = False
            self.radius[gone] = 0.0
        slots = np.arange(self.K)[None, :] < self.nbn[:, None]
        j = np.where(slots, self.nb, 0)
        d = np.hypot(self.x[j] - self.x[:, None], self.y[j] - self.y[:, None])
        R = self.radius[:, None] + self.radius[j]
        inactive = ~self.active[j] | ~self.active[:, None]
        if self.p.material == "bonded":
            touching = slots & (d <= R * (1 + 1e-3)) & ~inactive & ~self.wall[j] & free[:, None]
            if self.p.flexural_slip:  # flexural slip: no bonds between layers
                touching &= self.layer[j] == self.layer[:, None]
            self.flags[touching] |= kernels.FLAG_BOND
        else:
            touching = slots & (d < R) & ~inactive & ~self.wall[j] & free[:, None]
            if self.p.cohesion > 0:
                self.flags[touching] |= kernels.FLAG_COHESION
        if self.biaxial:
            self.sample_length0 = self.sample_length()
        live = free & self.active
        self.sea_level0 = float(np.max(self.y[live] + self.radius[live]))
        self._rebuild()

    def sample_length(self) -> float:
        """Distance between the faces of the left and right walls (biaxial: the sample's length), m."""
        left = self.group == self.group_names.index("left")
        right = self.group == self.group_names.index("right")
        return float(self.x[right].mean() - self.x[left].mean() - 2 * self.boundary.rw)

    def overburden(self, step: int) -> float:
        """Overburden pressure (Pa) at ``step``: ramped up over the first half of equilibration."""
        P = self.p.overburden_pressure
        ramp_steps = 0.5 * self.d.steps_equilibration
        return P if ramp_steps <= 0 else P * min(step / ramp_steps, 1.0)

    def remove_lost(self) -> int:
        """Elements that left the model — fell below its lowest wall by more than the model's height, over
        a wall with nothing under them — are removed like eroded ones (row kept, radius 0), so none falls
        forever; returns how many (run_complete.txt counts every removed element)."""
        free = ~self.wall & self.active
        floor = float(self.y[self.wall & self.active].min()) - self.d.height_m
        lost = free & (self.y < floor)
        if not lost.any():
            return 0
        self.active[lost] = False
        self.radius[lost] = 0.0
        self.vx[lost] = self.vy[lost] = 0.0
        self._rebuild()
        return int(lost.sum())

    def update_external(self, step: int) -> None:
        """Confining-pressure (biaxial) and overburden forces for the next chunk; erosion."""
        free = ~self.wall & self.active
        if self.p.erosion_base_level is not None and step >= self.d.steps_equilibration:
            gone = free & (self.y > self.p.erosion_base_level)
            if gone.any():
                self.active[gone] = False
                self.radius[gone] = 0.0
                self.vx[gone] = self.vy[gone] = 0.0
                self.eroded = getattr(self, "eroded", 0) + int(gone.sum())
                self._rebuild()
                free = ~self.wall & self.active
        self.ex[:] = 0.0
        self.ey[:] = 0.0
        if self.biaxial:
            self.ey += confining_forces(self.x, self.y, self.radius, free, self.boundary.pressure(step * self.d.dt_s))
        if self.p.overburden_pressure > 0:
            self.ey += overburden_forces(self.x, self.y, self.radius, free, self.overburden(step))

    # -- output ------------------------------------------------------------------------------
    def summary(self) -> dict:
        p, d = self.p, self.d
        walls = int(self.wall.sum())
        return {
            "generator": "cdem-engine", "elements": int(self.x.size), "wall_elements": walls,
            "free_elements": int(self.n_free), "width_m": d.width_m, "height_m": d.height_m,
            "unit_scaling_m": p.unit_scaling, "half_radii": p.half_radii, "radii_m": list(d.radii_m),
            "average_radius_m": d.average_radius_m, "max_radius_m": d.max_radius_m,
            "wall_element_radius_m": self.boundary.rw, "density_kg_per_m3": p.density,
            "min_mass_kg": d.min_mass_kg, "kn_n_per_m": d.kn_n_per_m, "ks_n_per_m": d.ks_n_per_m,
            "constants": "Eq. 5 (unit scaling)" if d.eq5_constants else "Table 1",
            "damping_ns_per_m": d.damping_ns_per_m, "dt_s": d.dt_s, "gravity_m_per_s2": p.gravity,
            "steps_total": int(self.steps_run), "steps_requested": int(d.steps_total),
            "steps_equilibration": int(d.steps_equilibration), "steps_per_increment": int(self.steps_per_increment),
            "boundary_velocity_m_per_s": d.boundary_velocity_m_per_s,
            "boundary_displacement_per_step_m": d.boundary_velocity_m_per_s * d.dt_s,
            "display_interval": p.display_interval, "increments": int(self.increments_after + 2),
            "equilibration_increment": 1,
            "boundary_displacement_total_m": self.displacement_of(self.deform_total) if not self.biaxial else None,
            "axial_strain_total": self.displacement_of(self.deform_total) if self.biaxial else None,
            "material": p.material, "friction": p.friction, "cohesion": p.cohesion, "first_slip": p.first_slip,
            "breaking_strain": p.breaking_strain, "wall_friction": p.wall_friction, "wall_cohesion": p.wall_cohesion,
            "base_friction": p.base_friction if p.base_friction is not None else p.wall_friction,
            "base_cohesion": p.base_cohesion if p.base_cohesion is not None else p.wall_cohesion,
            "boundary": p.boundary, "fault_dip": p.fault_dip, "fault_position": p.fault_position,
            "listric": p.listric, "fault_file": p.fault_file,
            "inversion_at": p.inversion_at, "confining_pressure": p.confining_pressure,
            "loading_axis": self.boundary.axis if self.biaxial else None, "cohesion_law": p.cohesion_law,
            "calculate_stress": self.stress, "wall_groups": ", ".join(self.group_names),
            "verlet_skin_m": self.margin, "assembly_source": self.assembly_source,
            "equilibration_time_s": p.equilibration_time, "total_time_s": self.steps_run * d.dt_s,
            "flexural_slip": p.flexural_slip, "weak_interval": p.weak_interval,
            "weak_portion": p.weak_portion if p.weak_interval != "none" else None,
            "weak_strength": p.weak_strength if p.weak_interval != "none" else None,
            "weak_density": p.weak_density if p.weak_interval != "none" else None,
            "weak_elements": int(self.weak.sum()), "layered_friction": p.layered_friction,
            "overburden_pressure": p.overburden_pressure, "erosion_base_level": p.erosion_base_level,
            "tall_walls": p.tall_walls, "sedimentation": p.sedimentation,
            "lost_elements_rule": "free elements more than height_m below the lowest wall are removed (radius 0)",
            "sea_level_rise": p.sea_level_rise if p.sedimentation else None,
            "sediment_interval_m": SEDIMENT_INCREMENTS * p.display_interval if p.sedimentation else None,
            "settling_time_s": self.settle_steps * d.dt_s if p.sedimentation else None,
            "settling_steps": self.settle_steps, "lower_growth_layers": p.lower_growth_layers,
            "growth_layers": int(self.sed_events_total),
        }

    def write_start_files(self) -> None:
        runfolder.atomic_write(os.path.join(self.folder, runfolder.RUNTIME_FILE),
                             format_runtime(self.p, "runtime of this run (cdem-engine run)"))
        runfolder.write_key_values(os.path.join(self.folder, runfolder.PARAMETERS_FILE), self.summary(),
                                 "Summary (cdem-engine): everything derived at initialisation\n"
                                 "SI units: m, s, kg (per m of thickness), N/m, N s/m, Pa")
        free = ~self.wall
        write_assembly(os.path.join(self.folder, runfolder.ASSEMBLY_FILE), self.x[free], self.y[free], self.radius[free],
                       f"the assembly of this run, from {self.assembly_source}")
        runfolder.remove_markers(self.folder, runfolder.COMPLETE_MARKER, runfolder.FAILED_MARKER, runfolder.STOPPED_MARKER,
                               runfolder.STOP_REQUEST)

    def write_increment(self) -> str:
        cols = {"x": self.x, "y": self.y, "radius": np.where(self.active, self.radius, 0.0), "layer": self.layer}
        if self.stress:
            cols.update(sxx=self.sxx, syy=self.syy, sxy=self.sxy)
        path = runfolder.write_increment(self.folder, self.number, self.step, self.step * self.d.dt_s,
                                       self.displacement_at(self.step), cols)
        if self.biaxial:
            self.write_biaxial_row()
        self.save_checkpoint()
        return path

    def write_biaxial_row(self) -> None:
        """One row of biaxial.csv: the sample's stress over its bulk area (σ1 = the axial load over the
        cross-section), the applied confining pressure and the sample's size (SI units)."""
        from cdem_post.shared.stress import average_stress

        path = os.path.join(self.folder, runfolder.BIAXIAL_TABLE)
        sel = ~self.wall & self.active
        avg = average_stress(self.x, self.y, self.radius, self.sxx, self.syy, self.sxy, sel, "bulk")
        length = self.sample_length()
        height = avg["area_m2"] / avg["length_m"]
        axial, lateral = avg["sxx_pa"], avg["syy_pa"]
        row = (f"{self.number},{self.step},{self.step * self.d.dt_s:.6f},{self.displacement_at(self.step):.8f},"
               f"{length:.6f},{height:.6f},{self.boundary.pressure(self.step * self.d.dt_s):.6e},"
               f"{avg['sxx_pa']:.6e},{avg['syy_pa']:.6e},{avg['sxy_pa']:.6e},{axial:.6e},{lateral:.6e},"
               f"{axial * height:.6e},{axial - lateral:.6e}\n")
        header = ("increment,step,time_s,axial_strain,sample_length_m,sample_height_m,confining_pressure_pa,sxx_pa,"
                  "syy_pa,sxy_pa,axial_stress_pa,lateral_stress_pa,axial_load_n_per_m,differential_stress_pa\n")
        old = open(path).read() if os.path.exists(path) and self.number > 0 else header
        keep = [l for l in old.splitlines(True) if l == header or int(l.split(",")[0]) < self.number]
        runfolder.atomic_write(path, "".join(keep) + row)

    STATE = ("x", "y", "vx", "vy", "fx", "fy", "ex", "ey", "radius", "active", "x_ref", "y_ref", "sxx", "syy",
             "sxy", "nb", "nbn", "xs", "flags", "layer", "wall", "group", "inv_mass", "mu_scale", "strength_scale",
             "weak")

    def save_checkpoint(self) -> None:
        meta = np.array([self.step, self.number, self.K, self.paused, self.sed_events], np.int64)
        buf = io.BytesIO()
        np.savez(buf, meta=meta, sample_length0=self.sample_length0, runtime=format_runtime(self.p, "checkpoint"),
                 sea_level0=np.nan if self.sea_level0 is None else self.sea_level0,
                 **{k: getattr(self, k) for k in self.STATE})
        runfolder.atomic_write(os.path.join(self.folder, runfolder.CHECKPOINT_FILE), buf.getvalue())  # fsync, rename

    def load_checkpoint(self) -> None:
        path = os.path.join(self.folder, runfolder.CHECKPOINT_FILE)
        if not os.path.exists(path):
            raise CdemInputError("has no checkpoint to resume from (start the run without --resume)", self.folder)
        with np.load(path) as ck:
            if str(ck["runtime"]) != format_runtime(self.p, "checkpoint"):
                raise CdemInputError("the runtime differs from the one the checkpoint was made with; resume with "
                                     "the same runtime file and --set values", path)
            self.step, self.number, self.K, self.paused, self.sed_events = (int(v) for v in ck["meta"])
            for k in self.STATE:
                setattr(self, k, np.array(ck[k]))
            self.sample_length0 = float(ck["sample_length0"])
            sea = float(ck["sea_level0"])
            self.sea_level0 = None if np.isnan(sea) else sea
        self.nb2, self.nbn2 = np.full_like(self.nb, -1), np.zeros_like(self.nbn)
        self.xs2, self.flags2 = np.zeros_like(self.xs), np.zeros_like(self.flags)
        if kernels.listed_twice(self.nb, self.nbn, self.wall):  # a checkpoint from before the Newton blocks
            self._rebuild()

    # -- the loop ----------------------------------------------------------------------------
    def advance(self, nsteps: int, stress_at_end: bool, rest: bool = False) -> None:
        d = self.d
        vx, vy = self.group_velocities(rest)
        if hasattr(self.boundary, "chunk_velocities") and self.step >= d.steps_equilibration and not rest:
            rows = np.zeros(len(self.group_names), np.int64)
            rows[self.group[self.wall]] = np.flatnonzero(self.wall)  # single-element groups: their row
            self.boundary.chunk_velocities(vx, vy, self.x, self.y, rows, self.displacement_at(self.step + nsteps),
                                           nsteps * d.dt_s)
        done, mid = 0, False
        while done < nsteps:
            k, most = kernels.run_steps(nsteps - done, mid, self._elements(), self._contacts(), self._material(),
                                        self.group_mu, self.group_c, vx, vy, d.damping_ns_per_m, 0.0,
                                        -self.p.gravity, d.dt_s, self.margin, stress_at_end)
            done += k
            if most:  # a rebuild overflowed K inside the step `done`: grow, rebuild, finish that step
                self._grow(int(most) + 4)
                self._rebuild()
                mid = True
            else:
                mid = False
        self.step += nsteps
        if rest:
            self.paused += nsteps

    def run(self, resume: bool = False, progress: bool | None = None, on_increment=None) -> str:
        """Initialise (or resume) and run to the end; returns the folder."""
        self.stopped = False
        try:
            if resume:
                self.initialise(write=False)
                self.load_checkpoint()
                runfolder.remove_markers(self.folder, runfolder.STOPPED_MARKER, runfolder.STOP_REQUEST)
            else:
                self.initialise()
            self._loop(progress, on_increment)
        except StopRequested:
            self._stop(on_increment)
            return self.folder
        except (CdemInputError, KeyboardInterrupt):
            raise
        except Exception as exc:  # a crash: say so in the folder, keep what was written
            runfolder.write_failed(self.folder, f"{type(exc).__name__}: {exc}")
            raise
        gone = int((~self.wall & ~self.active).sum())
        runfolder.write_complete(self.folder, f"run complete: {self.number + 1} increments, step {self.step}"
                               + (f"; {gone} free elements removed (eroded, or fell out of the model)" if gone else ""))
        return self.folder

    def _stop(self, on_increment) -> None:
        """Honour a stop request: the state as a last increment (not during equilibration) and a checkpoint."""
        self.stopped = True
        self.wall_time_s = _time.perf_counter() - self._t0
        if self.step >= self.d.steps_equilibration and self.number >= 1:
            self.number += 1
            path = self.write_increment()  # with its checkpoint
            if on_increment is not None:
                on_increment(path)
            what = f"increment {self.number} written"
        else:
            self.save_checkpoint()
            what = "in equilibration: checkpoint only, no increment"
        os.unlink(os.path.join(self.folder, runfolder.STOP_REQUEST))
        runfolder.write_stopped(self.folder, f"run stopped at step {self.step} (model time {self.step * self.d.dt_s:.1f} "
                                           f"s), {what}; continue with cdem-engine run ... --resume")

    def _run_to(self, target: int, bar, rest: bool = False, stress_at_target: bool = False) -> None:
        """Advance to absolute step ``target`` in chunks (updates of external forces between them).

        Chunks end at multiples of ``STOP_CHECK`` (and ``UPDATE_CHUNK``) steps, so a resumed run takes
        the same chunks; a stop request raises :class:`StopRequested` between them.
        """
        while self.step < target:
            if os.path.exists(os.path.join(self.folder, runfolder.STOP_REQUEST)):
                raise StopRequested
            self.remove_lost()
            chunk = min(target - self.step, STOP_CHECK - self.step % STOP_CHECK)
            if self.updates:
                chunk = min(chunk, UPDATE_CHUNK - self.step % UPDATE_CHUNK)
                self.update_external(self.step)
            self.advance(chunk, stress_at_end=stress_at_target and self.step + chunk == target, rest=rest)
            bar.update(chunk)
            bar.set_postfix_str(f"t={self.step * self.d.dt_s:.0f} s, disp={self.displacement_at(self.step):.4g}")

    def _loop(self, progress, on_increment) -> None:
        show = sys.stderr.isatty() if progress is None else progress
        E = self.d.steps_equilibration
        S = self.steps_per_increment
        self.start_step = self.step
        t0 = self._t0 = _time.perf_counter()

        def write():
            self.number += 1
            path = self.write_increment()
            if on_increment is not None:
                on_increment(path)

        with tqdm(total=self.steps_run, initial=self.step, unit="step", disable=not show, dynamic_ncols=True,
                  desc="cdem-engine") as bar:
            if self.number == 0:  # equilibration, then increment 1
                self._run_to(E, bar, stress_at_target=self.stress)
                self.end_of_equilibration()
                write()
            while True:
                done = self.deform_steps()
                if self.p.sedimentation and done > 0 and done % self.sed_every == 0 and \
                        self.sed_events < done // self.sed_every:
                    self.deposit()
                    self._run_to(self.step + self.settle_steps, bar, rest=True)
                    self.sed_events += 1
                if done >= self.deform_total:
                    break
                target = (done // S + 1) * S
                if self.inversion_deform is not None and done < self.inversion_deform < target:
                    target = self.inversion_deform
                self._run_to(self.step + (target - done), bar, stress_at_target=self.stress and target % S == 0)
                if target % S == 0:
                    write()
        self.wall_time_s = _time.perf_counter() - t0

    # -- syn-tectonic sedimentation ------------------------------------------------------------
    def deposit(self) -> int:
        """Fill the space between the surface and sea level with new elements (one growth layer).

        New elements come from a dense packing of the region, kept where they lie wholly below sea
        level, above the local surface and clear of every existing element and wall; they are
        appended as rows with layer PREGROWTH_LAYERS (24) + event number. Returns how many were added.
        """
        from scipy.spatial import cKDTree

        from cdem_engine.assembly import relaxed_packing
        from cdem_post.shared.geometry import surface_elements

        sea = self.sea_level()
        free = ~self.wall & self.active
        column = 2 * self.d.max_radius_m
        top = surface_elements(self.x, self.y, self.radius, free, column)
        surf_x = self.x[top]
        surf_y = self.y[top] + self.radius[top]
        order = np.argsort(surf_x)
        surf_x, surf_y = surf_x[order], surf_y[order]
        x0 = float(self.x[free].min() - self.radius[free].max())
        x1 = float(self.x[free].max() + self.radius[free].max())
        y0 = float(surf_y.min()) - column
        if sea <= y0 + self.d.radii_m[0] * 2:
            return 0
        rng = np.random.default_rng([self.p.seed, 1 + self.sed_events])
        # deposit onto the actual surface: a packing settled on the surface profile, below sea level
        floor = lambda px: np.interp(px + x0, surf_x, surf_y) - y0  # noqa: E731  (packing coordinates)
        nx, ny, nr = relaxed_packing(x1 - x0, sea - y0, self.d.radii_m, 0.8, rng, iterations=800, settle=True,
                                     floor=floor)
        nx, ny = nx + x0, ny + y0
        keep = (ny + nr <= sea) & (ny - nr >= np.interp(nx, surf_x, surf_y))
        nx, ny, nr = nx[keep], ny[keep], nr[keep]
        if nx.size:
            existing = self.active
            tree = cKDTree(np.column_stack([self.x[existing], self.y[existing]]))
            er = self.radius[existing]
            reach = nr + er.max()
            clear = np.ones(nx.size, bool)
            for k, near in enumerate(tree.query_ball_point(np.column_stack([nx, ny]), reach)):
                if near and np.any(np.hypot(self.x[existing][near] - nx[k], self.y[existing][near] - ny[k])
                                   < nr[k] + er[near]):
                    clear[k] = False
            nx, ny, nr = nx[clear], ny[clear], nr[clear]
        if nx.size > 1:  # the relaxed packing leaves small overlaps: drop one element of each such pair
            pairs = cKDTree(np.column_stack([nx, ny])).query_pairs(2 * self.d.max_radius_m, output_type="ndarray")
            dropped = np.zeros(nx.size, bool)
            for i, j in pairs[np.argsort(pairs[:, 1], kind="stable")]:
                if not dropped[i] and not dropped[j] and np.hypot(nx[i] - nx[j], ny[i] - ny[j]) < nr[i] + nr[j]:
                    dropped[j] = True
            nx, ny, nr = nx[~dropped], ny[~dropped], nr[~dropped]
        if nx.size == 0:
            return 0
        self.append_elements(nx, ny, nr, PREGROWTH_LAYERS + self.sed_events + 1)
        self.last_deposit = (self.x.size - nx.size, self.x.size, sea)
        return int(nx.size)

    def append_elements(self, x, y, r, layer: int) -> None:
        """Append free elements as new rows (identity: rows are never reordered or removed)."""
        n_new = x.size
        p = self.p
        z = np.zeros(n_new)
        self.x = np.concatenate([self.x, x])
        self.y = np.concatenate([self.y, y])
        self.radius = np.concatenate([self.radius, r])
        self.layer = np.concatenate([self.layer, np.full(n_new, layer, np.int64)])
        self.wall = np.concatenate([self.wall, np.zeros(n_new, bool)])
        self.group = np.concatenate([self.group, np.full(n_new, -1, np.int32)])
        self.inv_mass = np.concatenate([self.inv_mass, 1.0 / (p.density * math.pi * r ** 2)])
        self.active = np.concatenate([self.active, np.ones(n_new, bool)])
        self.weak = np.concatenate([self.weak, np.zeros(n_new, bool)])
        for name in ("vx", "vy", "fx", "fy", "ex", "ey", "sxx", "syy", "sxy"):
            setattr(self, name, np.concatenate([getattr(self, name), z]))
        for name in ("mu_scale", "strength_scale"):
            setattr(self, name, np.concatenate([getattr(self, name), np.ones(n_new)]))
        self.x_ref = self.x.copy()
        self.y_ref = self.y.copy()
        old = (self.nb, self.nbn, self.xs, self.flags)
        self._alloc_contacts(self.K)
        m = old[1].size
        self.nb[:m], self.nbn[:m], self.xs[:m], self.flags[:m] = old
        self._rebuild()
        self._forces_now()
