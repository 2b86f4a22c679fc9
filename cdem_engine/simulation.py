"""The run: initialisation, the step loop, increments, checkpoints and resume.

One step (velocity Verlet, :func:`cdem_engine.kernels.run_steps`)::

    v += (F/m + g) dt/2, damped implicitly by ν      (half kick; walls take their group velocity)
    x += v dt                                          (drift)
    if two elements can have closed by the skin since the last neighbour build: rebuild the Verlet list
                                                       (only the rows near the elements that moved, when few did)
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

Steps run in chunks that end at increments and events; within a chunk everything is in numba
(:mod:`cdem_engine.kernels` on the arrays of :mod:`cdem_engine.state`). Each chunk starts with the
operations of :mod:`cdem_engine.processes` (lost elements, erosion, external loads); a boundary's
own behaviour is in its class (:mod:`cdem_engine.boundaries`). Chunk ends depend only on step
numbers, so a resumed run takes exactly the steps of an uninterrupted one and writes the same
increments.
"""

from __future__ import annotations

import io
import math
import os
import tempfile
import time as _time

import numpy as np

import cdem_post.shared.threads  # noqa: F401  (OpenMP first, before kernels compile)
from cdem_post.shared.progress import progress as progress_report
from cdem_engine import base_friction as base_test
from cdem_engine import kernels
from cdem_engine.assembly import layers_of, packed_assembly, stratigraphy, write_assembly
from cdem_engine.boundaries import make_boundary
from cdem_engine.constants import Derived, contact_material, derive
from cdem_engine.records import Walls
from cdem_engine.records import walls as walls_record
from cdem_engine.processes import (SEA_LEVEL_FACTORS, SEDIMENT_INCREMENTS, UPDATE_CHUNK, DeltaSedimentation, LostElements,
                                   Sedimentation, cement, chunk_operations)
from cdem_engine.runtime import Parameters, format_runtime
from cdem_engine.state import State
from cdem_post.errors import CdemInputError
from cdem_post.shared import runfolder

K_START = 16
#: the Verlet skin per smallest radius (at least 1.05 x the reach of a bond or a tensile cohesion). The rows of
#: the list are in the order of their partners' rows (kernels.build_neighbours), so a run's result does not
#: depend on the skin: it is chosen for speed alone. Wider skins list a few more pairs and rebuild the list
#: less often; 0.6 rebuilt the set-up's rebound at 135,588 elements a third as often as 0.2 for 6 % more
#: slots (docs/benchmarks.md)
SKIN_PER_RADIUS = 0.6
STOP_CHECK = 2000  # at most this many steps between looks for a stop request
RENUMBER_STEPS = 5 * STOP_CHECK  # steps between renumberings of the rows in Morton order (state.py)


class StopRequested(Exception):
    """A stop request file appeared in the run folder (raised between chunks of steps)."""


class Simulation:
    """A model run writing its folder (docs/FORMAT.md). See the module docstring for the order.

    ``params`` are the runtime keys, ``derived`` the constants derived from them, ``boundary`` the
    boundary condition, ``state`` the elements and contacts (after :meth:`initialise`),
    ``operations`` what runs at each chunk's start, ``sedimentation`` the growth strata (or None).
    ``renumber``: the rows renumbered in Morton order at the set-up's rebuilds and every
    ``RENUMBER_STEPS`` steps (False only to compare with a run in identity order).
    """

    renumber = True

    def __init__(self, params: Parameters, folder: str | os.PathLike):
        self.params = params
        self.derived: Derived = derive(params)
        self.material = contact_material(params, self.derived)
        self.folder = os.fspath(folder)
        self.boundary = make_boundary(params, self.derived)
        self.stress = params.calculate_stress or self.boundary.records_stress
        self.operations = chunk_operations(params, self.derived, self.boundary)
        self.updates = (self.boundary.updates_between_chunks or any(op.updates for op in self.operations)
                        or params.regional_rotation_deg != 0)
        self._schedule()

    # -- schedule ----------------------------------------------------------------------------
    def _schedule(self) -> None:
        p, d = self.params, self.derived
        E = d.steps_equilibration
        self.steps_per_increment = max(int(round(self.boundary.steps_per_increment())), 1)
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
        self.sedimentation = None
        settling = 0
        if p.sedimentation != "false":
            if not self.boundary.allows_sedimentation:
                raise CdemInputError(f"sedimentation = {p.sedimentation}: syn-tectonic sedimentation needs a geological "
                                     f"model, not boundary = {p.boundary}")
            kind = DeltaSedimentation if p.sedimentation == "delta" else Sedimentation
            self.sedimentation = kind(p, d, self.steps_per_increment, self.deform_total)
            settling = self.sedimentation.events_total * self.sedimentation.settle_steps
            # the walls stand above the highest sea level where they have moved down most (a hanging
            # wall's side), so no growth stratum spills over them
            sea_rise_m = d.boundary_velocity_m_per_s * d.dt_s * (self.deform_total + settling) \
                * SEA_LEVEL_FACTORS[p.sea_level_rise]
            if p.sedimentation == "delta":  # the delta's sea starts deep over the model
                sea_rise_m += p.delta_water_depth
            tilt_m = d.width_m * math.sin(math.radians(abs(p.regional_rotation_deg)))  # a wall far from the hinge
            self.boundary.raise_walls(d.height_m + sea_rise_m + self.boundary.largest_drop_m(self.deform_total * d.dt_s)
                                      + tilt_m + 2 * d.max_radius_m)
        self.steps_run = E + self.deform_total + settling
        self._check_rotation()

    def _check_rotation(self) -> None:
        """A regional rotation whose base sinks faster than the smallest element falls under the damping
        (terminal speed m g / ν) would leave gaps under the model: refuse it, saying what to lower."""
        p, d = self.params, self.derived
        if p.regional_rotation_deg == 0 or p.gravity <= 0:
            return
        omega = abs(self.rotation_angle(1)) / d.dt_s  # rad/s while turning
        reach = max(p.rotation_hinge, 1.0 - p.rotation_hinge) * d.width_m
        sink = omega * reach
        fall = d.min_mass_kg * p.gravity / d.damping_ns_per_m
        if sink > 0.5 * fall:
            raise CdemInputError(f"regional_rotation_deg = {p.regional_rotation_deg:g}: the base's far end would sink at "
                                 f"{sink:.3g} m/s, but the smallest elements fall at most {fall:.3g} m/s under the damping "
                                 "(m g / nu): the model would come away from its base. Turn it at most half that fast: a "
                                 "smaller angle, a slower rotation_rate or a longer total_time")

    def rotation_angle(self, deform: int) -> float:
        """The regional rotation (rad, anticlockwise positive) after ``deform`` steps of motion: at
        ``rotation_rate`` degrees per km of boundary displacement at v (or evenly over the deformation)
        until ``regional_rotation_deg``; clockwise for a positive angle."""
        p, d = self.params, self.derived
        total = abs(p.regional_rotation_deg)
        if total == 0:
            return 0.0
        if p.rotation_rate is None:
            per_step = total / self.deform_total
        else:
            per_step = p.rotation_rate * d.boundary_velocity_m_per_s * d.dt_s / 1000.0
        return -math.copysign(math.radians(min(deform * per_step, total)), p.regional_rotation_deg)

    def spin(self, nsteps: int) -> float:
        """The walls' rate of rotation (rad/s) over the next ``nsteps`` steps of motion: the one that
        brings them to :meth:`rotation_angle` at the chunk's end."""
        k = self.deform_steps()
        return (self.rotation_angle(k + nsteps) - self.rotation_angle(k)) / (nsteps * self.derived.dt_s)

    def deform_steps(self, step: int | None = None) -> int:
        """Steps of boundary motion up to ``step`` (default now): settling pauses do not count."""
        step = self.step if step is None else step
        return max(step - self.derived.steps_equilibration - self.paused, 0)

    def displacement_of(self, deform: int) -> float:
        """What the increments report after ``deform`` steps of motion (the boundary's measure: net
        displacement in m, axial strain for a biaxial test, 0 for a repose collapse)."""
        return self.boundary.displacement(deform, self.inversion_deform)

    def displacement_at(self, step: int) -> float:
        """Net boundary displacement at absolute ``step`` (counting the pauses so far)."""
        return self.displacement_of(self.deform_steps(step))

    @property
    def group_names(self) -> list[str]:
        return self.boundary.group_names

    # -- initialisation ----------------------------------------------------------------------
    def initialise(self, write: bool = True, progress: bool | None = None) -> None:
        """Assembly, walls, state, the summary and increment 0 (cdem's Initialize).

        ``write=False`` only rebuilds the in-memory set-up (before loading a checkpoint); ``progress``:
        the packing's, when the assembly is packed (None: a bar on a terminal, lines in a log).
        """
        p, d = self.params, self.derived
        os.makedirs(self.folder, exist_ok=True)
        x, y, r, source = packed_assembly(d.width_m, d.height_m, d.radii_m, p.seed, p.assembly_file,
                                            d.kn_n_per_m, progress=progress)
        self.assembly_source = source
        keep = ~self.boundary.footwall(x, y, r)
        x, y, r = x[keep], y[keep], r[keep]
        self.boundary.fit_to_assembly(x, y, r)
        wx, wy, wgroup, wrow = self.boundary.wall_elements()
        self.n_free = x.size
        wall = np.concatenate([np.zeros(x.size, np.bool_), np.ones(wx.size, np.bool_)])
        layer = np.concatenate([layers_of(y, d.height_m), np.zeros(wx.size, np.int64)])
        radius = np.concatenate([r, np.full(wx.size, self.boundary.rw)])
        columns = dict(x=np.concatenate([x, wx]), y=np.concatenate([y, wy]), radius=radius, layer=layer, wall=wall,
                       group=np.concatenate([np.full(x.size, -1, np.int32), wgroup]),
                       wall_row=np.concatenate([np.zeros(x.size, np.int8), wrow]),
                       **stratigraphy(p, layer, wall, radius))
        reach = 0.0  # how far apart a pair still interacts: a bond, or cohesion that holds in tension
        if p.material == "bonded":
            reach = p.breaking_strain * 2 * d.max_radius_m
        elif p.cohesion_law.startswith("tensile"):
            # the largest contact's cohesion: with cohesion_size = contact, C0 × 2 r_max / (2 R_ref)
            largest = 2 * d.max_radius_m * d.cohesion_per_size_per_m if d.cohesion_per_size_per_m else 1.0
            reach = p.cohesion * largest / d.kn_n_per_m
        self.state = State(columns, K_START, margin=max(SKIN_PER_RADIUS * d.radii_m[0], 1.05 * reach), renumber=self.renumber)
        self.state.rebuild()
        self.step = 0
        self.number = 0
        self.group_mu = np.array([d.base_friction if g.is_base else p.wall_friction for g in self.boundary.groups])
        self.group_c = np.array([d.base_cohesion_n if g.is_base else p.wall_cohesion for g in self.boundary.groups])
        self.row_shapes = self.boundary.row_shapes()
        self._forces_now()
        self.base_friction = None
        if write and base_test.wanted(p, self.steps_run):
            self.base_friction = effective_base_friction(p, progress=progress)
        if write:
            self.write_start_files()
            self.write_increment()

    def walls(self, vx=None, vy=None, forces: bool = False, spin: float = 0.0) -> Walls:
        """The kernels' wall groups: their contact law, these velocities (None: at rest), their rows'
        shapes, every group turning at ``spin`` (rad/s, anticlockwise) about the rotation's hinge; with
        ``forces`` the force on each group is written (with the stress) into ``self.wall_fx,
        self.wall_fy`` (Newton blocks × groups, N/m)."""
        ux, uy, half = self.row_shapes
        fx = fy = None
        ng = len(self.group_mu)
        if forces:
            shape = (kernels.newton_blocks(self.state.n), ng)
            fx, fy = self.wall_fx, self.wall_fy = np.zeros(shape), np.zeros(shape)
        hinge = self.params.rotation_hinge * self.derived.width_m
        return walls_record(self.group_mu, self.group_c, vx, vy, ux, uy, half, fx, fy, spin=np.full(ng, spin),
                            hinge_x=np.full(ng, hinge), hinge_y=np.zeros(ng))

    def _forces_now(self, stress: bool = False):
        s = self.state
        kernels.contact_forces(s.elements(), s.contacts(), self.material, self.walls(), 0.0, stress)

    # -- phases ------------------------------------------------------------------------------
    def group_velocities(self, rest: bool = False):
        """Wall group velocities now: at rest during equilibration and settling; reversed after inversion."""
        moving = not rest and self.step >= self.derived.steps_equilibration
        reversed_ = self.inversion_deform is not None and self.deform_steps() >= self.inversion_deform
        return self.boundary.velocities(moving, reversed_)

    def end_of_equilibration(self) -> None:
        """The boundary's event (removed walls, the biaxial sample's length), the contacts' cohesion or
        bonds, sea level for sedimentation."""
        self.boundary.end_of_equilibration(self.state)
        cement(self.state, self.params, self.walls())
        if self.sedimentation is not None:
            self.sedimentation.start(self.state)
        self.state.rebuild()

    def apply_operations(self, step: int) -> None:
        """The operations of a chunk's start (lost elements, erosion, external loads), in order."""
        for op in self.operations:
            op.apply(self.state, step)

    def deposit(self) -> int:
        """One growth layer now (:meth:`Sedimentation.deposit`); returns how many elements were added."""
        added = self.sedimentation.deposit(self.state, self.step)
        if added:
            self._forces_now()
        return added

    # -- output ------------------------------------------------------------------------------
    def summary(self) -> dict:
        p, d = self.params, self.derived
        s = self.state
        sed = self.sedimentation
        total = self.displacement_of(self.deform_total)
        measured = self.base_friction  # the base-friction test's figures, when the run measured them
        summary = {
            "generator": "cdem-engine", "elements": int(s.n), "wall_elements": int(s.wall.sum()),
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
            "equilibration_increment": 1, "boundary_displacement_total_m": total, "axial_strain_total": None,
            "material": p.material, "friction": p.friction, "cohesion": p.cohesion, "first_slip": p.first_slip,
            "breaking_strain": p.breaking_strain, "wall_friction": p.wall_friction, "wall_cohesion": p.wall_cohesion,
            "base_friction": d.base_friction, "base_cohesion": d.base_cohesion_n, "base": p.base,
            "side_walls": p.side_walls,
            "effective_base_friction": measured.effective if measured else None,
            "effective_base_friction_sd": measured.sd if measured else None,
            "effective_base_friction_normal_stress_pa": measured.normal_stress_pa if measured else None,
            "boundary": p.boundary, "fault_dip": p.fault_dip,
            "fault_dip_right": p.fault_dip_right if p.boundary == "keystone-graben" else None, "fault_position": p.fault_position,
            "listric": p.listric, "fault_file": p.fault_file,
            "inversion_at": p.inversion_at, "confining_pressure": p.confining_pressure,
            "loading_axis": None, "cohesion_law": p.cohesion_law, "cohesion_size": p.cohesion_size,
            "cohesion_reference_radius_m": d.cohesion_reference_radius_m,
            "calculate_stress": self.stress, "wall_groups": ", ".join(self.group_names),
            "verlet_skin_m": s.margin, "assembly_source": self.assembly_source,
            "equilibration_time_s": p.equilibration_time, "total_time_s": self.steps_run * d.dt_s,
            "flexural_slip": p.flexural_slip, "weak_interval": p.weak_interval,
            "weak_portion": p.weak_portion if p.weak_interval != "none" else None,
            "weak_strength": p.weak_strength if p.weak_interval != "none" else None,
            "weak_density": p.weak_density if p.weak_interval != "none" else None,
            "weak_elements": int(s.weak.sum()), "layered_friction": p.layered_friction,
            "viscous_interval": p.viscous_interval,
            "viscous_portion": p.viscous_portion if p.viscous_interval != "none" else None,
            "viscosity_pa_s": p.viscosity if p.viscous_interval != "none" else None,
            "dashpot_ns_per_m2": d.dashpot_ns_per_m2 if p.viscous_interval != "none" else None,
            "dt_springs_s": d.dt_springs_s, "viscous_elements": int(s.viscous.sum()),
            "boundary_velocity_factor": p.boundary_velocity_factor,
            "regional_rotation_deg": p.regional_rotation_deg, "rotation_rate_deg_per_km": p.rotation_rate,
            "rotation_hinge_x_m": p.rotation_hinge * d.width_m if p.regional_rotation_deg else None,
            "overburden_pressure": p.overburden_pressure, "erosion_base_level": p.erosion_base_level,
            "tall_walls": p.tall_walls, "sedimentation": p.sedimentation,
            "lost_elements_rule": LostElements.rule,
            "sea_level_rise": p.sea_level_rise if sed else None,
            "sediment_interval_m": (p.display_interval if p.sedimentation == "delta" else SEDIMENT_INCREMENTS
                                    * p.display_interval) if sed else None,
            "delta_shoreline_m": p.delta_shoreline * d.width_m if p.sedimentation == "delta" else None,
            "delta_supply_m2": p.delta_supply if p.sedimentation == "delta" else None,
            "delta_water_depth_m": p.delta_water_depth if p.sedimentation == "delta" else None,
            "settling_time_s": sed.settle_steps * d.dt_s if sed else None,
            "settling_steps": sed.settle_steps if sed else 0, "lower_growth_layers": p.lower_growth_layers,
            "growth_layers": int(sed.events_total) if sed else 0,
        }
        summary.update(self.boundary.summary(total))  # its own keys, in their places
        return summary

    def write_start_files(self) -> None:
        s = self.state
        runfolder.atomic_write(os.path.join(self.folder, runfolder.RUNTIME_FILE),
                               format_runtime(self.params, "runtime of this run (cdem-engine run)"))
        runfolder.write_key_values(os.path.join(self.folder, runfolder.PARAMETERS_FILE), self.summary(),
                                   "Summary (cdem-engine): everything derived at initialisation\n"
                                   "SI units: m, s, kg (per m of thickness), N/m, N s/m, Pa")
        x, y, radius, wall = (s.by_identity(v) for v in (s.x, s.y, s.radius, s.wall))
        write_assembly(os.path.join(self.folder, runfolder.ASSEMBLY_FILE), x[~wall], y[~wall], radius[~wall],
                       f"the assembly of this run, from {self.assembly_source}")
        runfolder.remove_markers(self.folder, runfolder.COMPLETE_MARKER, runfolder.FAILED_MARKER,
                                 runfolder.STOPPED_MARKER, runfolder.STOP_REQUEST)

    def write_increment(self) -> str:
        """Increment ``number`` now, the boundary's record of it, then a checkpoint; returns its path."""
        s = self.state
        cols = {"x": s.x, "y": s.y, "radius": np.where(s.active, s.radius, 0.0), "layer": s.layer}
        if self.stress:
            cols.update(sxx=s.sxx, syy=s.syy, sxy=s.sxy)
        cols = {name: s.by_identity(values) for name, values in cols.items()}  # the files' rows
        displacement = self.displacement_at(self.step)
        path = runfolder.write_increment(self.folder, self.number, self.step, self.step * self.derived.dt_s,
                                         displacement, cols)
        self.boundary.after_increment(self.folder, self.number, self.step, s, displacement)
        if self.boundary.wall_force is not None:
            self.write_wall_forces(displacement)
        self.save_checkpoint()
        return path

    def write_wall_forces(self, displacement: float) -> None:
        """A row of wall_forces.csv: the free elements' force on each wall group (N/m; the wall's
        reaction is its opposite: a backstop's push, a base's shear), with the increment's stress."""
        fx, fy = self.boundary.wall_force
        names = self.group_names
        header = ",".join(["increment", "step", "time_s", "displacement"]
                          + [f"{g}_f{a}_n_per_m" for g in names for a in "xy"]) + "\n"
        row = ",".join([str(self.number), str(self.step), f"{self.step * self.derived.dt_s:.6f}", f"{displacement:.8g}"]
                       + [f"{v:.6e}" for k in range(len(names)) for v in (fx[k], fy[k])]) + "\n"
        runfolder.table_row(os.path.join(self.folder, runfolder.WALL_FORCES_TABLE), self.number, header, row)

    def save_checkpoint(self) -> None:
        sed = self.sedimentation
        meta = np.array([self.step, self.number, self.state.K, self.paused, sed.events if sed else 0], np.int64)
        sea = np.nan if sed is None or sed.sea_level0 is None else sed.sea_level0
        buf = io.BytesIO()
        np.savez(buf, meta=meta, runtime=format_runtime(self.params, "checkpoint"), sea_level0=sea,
                 **self.boundary.saved(), **self.state.arrays())
        runfolder.atomic_write(os.path.join(self.folder, runfolder.CHECKPOINT_FILE), buf.getvalue())  # fsync, rename

    def load_checkpoint(self) -> None:
        path = os.path.join(self.folder, runfolder.CHECKPOINT_FILE)
        if not os.path.exists(path):
            raise CdemInputError("has no checkpoint to resume from (start the run without --resume)", self.folder)
        with np.load(path) as ck:
            if str(ck["runtime"]) != format_runtime(self.params, "checkpoint"):
                raise CdemInputError("the runtime differs from the one the checkpoint was made with; resume with "
                                     "the same runtime file and --set values", path)
            self.step, self.number, _, self.paused, events = (int(v) for v in ck["meta"])
            self.state.load(ck)
            self.boundary.restore(ck)
            if self.sedimentation is not None:
                self.sedimentation.events = events
                sea = float(ck["sea_level0"])
                self.sedimentation.sea_level0 = None if np.isnan(sea) else sea
        s = self.state
        if kernels.listed_twice(s.nb, s.nbn, s.wall):  # a checkpoint from before the Newton blocks
            s.rebuild()


    # -- the loop ----------------------------------------------------------------------------
    def advance(self, nsteps: int, stress_at_end: bool, rest: bool = False) -> None:
        """``nsteps`` steps with the walls at their velocities (at rest with ``rest``); the stress in the
        last step when ``stress_at_end``."""
        d, s = self.derived, self.state
        vx, vy = self.group_velocities(rest)
        if not rest and self.step >= d.steps_equilibration:
            self.boundary.chunk_velocities(vx, vy, s, self.displacement_at(self.step + nsteps), nsteps * d.dt_s)
        spin = 0.0
        if not rest and self.step >= d.steps_equilibration and self.params.regional_rotation_deg != 0:
            spin = self.spin(nsteps)
        walls = self.walls(vx, vy, forces=stress_at_end, spin=spin)
        motion = (d.damping_ns_per_m, 0.0, -self.params.gravity, d.dt_s)
        done, mid = 0, False
        while done < nsteps:
            k, most, _ = kernels.run_steps(nsteps - done, mid, s.elements(), s.other_elements(), s.contacts(),
                                           s.spare(), self.material, walls, motion, s.margin, s.slack, stress_at_end)
            done += k
            if most:  # a rebuild overflowed K inside the step `done`: grow, rebuild (rows kept in place), finish that step
                s.grow(int(most) + 4)
                s.rebuild(renumber=False)
                mid = True
            else:
                mid = False
        # the forces on the walls now, or none (they come with the stress)
        self.boundary.wall_force = (self.wall_fx.sum(axis=0), self.wall_fy.sum(axis=0)) if stress_at_end else None
        self.step += nsteps
        if rest:
            self.paused += nsteps

    def run(self, resume: bool = False, progress: bool | None = None, on_increment=None) -> str:
        """Initialise (or resume) and run to the end; returns the folder."""
        self.stopped = False
        try:
            if resume:
                self.initialise(write=False, progress=progress)
                self.load_checkpoint()
                runfolder.remove_markers(self.folder, runfolder.STOPPED_MARKER, runfolder.STOP_REQUEST)
            else:
                self.initialise(progress=progress)
            self._loop(progress, on_increment)
        except StopRequested:
            self._stop(on_increment)
            return self.folder
        except (CdemInputError, KeyboardInterrupt):
            raise
        except Exception as exc:  # a crash: say so in the folder, keep what was written
            runfolder.write_failed(self.folder, f"{type(exc).__name__}: {exc}")
            raise
        gone = int((~self.state.wall & ~self.state.active).sum())
        runfolder.write_complete(self.folder, f"run complete: {self.number + 1} increments, step {self.step}"
                               + (f"; {gone} free elements removed (eroded, or fell out of the model)" if gone else ""))
        return self.folder

    def _stop(self, on_increment) -> None:
        """Honour a stop request: the state as a last increment (not during equilibration) and a checkpoint."""
        self.stopped = True
        self.wall_time_s = _time.perf_counter() - self._t0
        if self.step >= self.derived.steps_equilibration and self.number >= 1:
            self.number += 1
            path = self.write_increment()  # with its checkpoint
            if on_increment is not None:
                on_increment(path)
            what = f"increment {self.number} written"
        else:
            self.save_checkpoint()
            what = "in equilibration: checkpoint only, no increment"
        os.unlink(os.path.join(self.folder, runfolder.STOP_REQUEST))
        runfolder.write_stopped(self.folder, f"run stopped at step {self.step} (model time {self.step * self.derived.dt_s:.1f} "
                                           f"s), {what}; continue with cdem-engine run ... --resume")

    def _run_to(self, target: int, bar, rest: bool = False, stress_at_target: bool = False) -> None:
        """Advance to absolute step ``target`` in chunks (updates of external forces between them).

        Chunks end at multiples of ``STOP_CHECK`` (and ``UPDATE_CHUNK``) steps, so a resumed run takes
        the same chunks; a stop request raises :class:`StopRequested` between them.
        """
        while self.step < target:
            if os.path.exists(os.path.join(self.folder, runfolder.STOP_REQUEST)):
                raise StopRequested
            if self.renumber and self.step % RENUMBER_STEPS == 0 and self.step > 0:
                self.state.rebuild()  # renumbered: neighbours stay close in memory as elements move
            self.apply_operations(self.step)
            chunk = min(target - self.step, STOP_CHECK - self.step % STOP_CHECK)
            if self.updates:
                chunk = min(chunk, UPDATE_CHUNK - self.step % UPDATE_CHUNK)
            self.advance(chunk, stress_at_end=stress_at_target and self.step + chunk == target, rest=rest)
            bar.update(chunk)
            bar.set_postfix_str(f"t={self.step * self.derived.dt_s:.0f} s, disp={self.displacement_at(self.step):.4g}")

    def _loop(self, progress, on_increment) -> None:
        show = progress
        E = self.derived.steps_equilibration
        S = self.steps_per_increment
        self.start_step = self.step
        t0 = self._t0 = _time.perf_counter()

        def write():
            self.number += 1
            path = self.write_increment()
            if on_increment is not None:
                on_increment(path)

        with progress_report(self.steps_run, "cdem-engine equilibration", "step", show, initial=self.step,
                             scale=self.state.n, scaled_unit="element-steps") as bar:
            if self.number == 0:  # equilibration, then increment 1
                self._run_to(E, bar, stress_at_target=self.stress)
                self.end_of_equilibration()
                write()
            bar.set_description("cdem-engine deformation")
            while True:
                done = self.deform_steps()
                sed = self.sedimentation
                if sed is not None and sed.due(done):
                    self.deposit()
                    self._run_to(self.step + sed.settle_steps, bar, rest=True)
                    sed.events += 1
                if done >= self.deform_total:
                    break
                target = (done // S + 1) * S
                if self.inversion_deform is not None and done < self.inversion_deform < target:
                    target = self.inversion_deform
                self._run_to(self.step + (target - done), bar, stress_at_target=self.stress and target % S == 0)
                if target % S == 0:
                    write()
        self.wall_time_s = _time.perf_counter() - t0


def effective_base_friction(params: Parameters, base_friction: float | None = None,
                            normal_stress_pa: float | None = None, base: str | None = None,
                            progress: bool | None = False, use_cache: bool = True) -> base_test.BaseFriction:
    """The effective friction of run ``params``'s base (or with this ``base_friction``, ``base``, at this
    normal stress): a block of its assembly slid along it (:mod:`cdem_engine.base_friction`); from the
    cache when this test was measured before. It runs on one thread: for a block of a few hundred
    elements the threads' start and join each step cost more than they save (5x slower on two busy
    cores); the result does not depend on the thread count."""
    import numba

    test = base_test.test_parameters(params, base_friction, normal_stress_pa, base)
    if use_cache:
        hit = base_test.cached(test)
        if hit is not None:
            return hit
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        result = _slide_block(test, progress)
    finally:
        numba.set_num_threads(threads)
    if use_cache:
        base_test.store(test, result)
    return result


def _slide_block(test: Parameters, progress) -> base_test.BaseFriction:
    """Run the base-shear test ``test`` and reduce its samples of the force on the base."""
    d = derive(test)
    per = max(int(round(2.0 * d.average_radius_m / base_test.SAMPLES_PER_DIAMETER
                        / (d.boundary_velocity_m_per_s * d.dt_s))), 1)
    travel, shear, normal = [], [], []
    with tempfile.TemporaryDirectory(prefix="cdem-base-friction-") as folder:
        sim = Simulation(test, folder)
        sim.initialise(write=False, progress=False)
        E, end = d.steps_equilibration, d.steps_equilibration + sim.deform_total
        with progress_report(end, "cdem-engine base-friction test", "step", progress, scale=sim.state.n,
                             scaled_unit="element-steps") as bar:
            sim._run_to(E, bar)
            sim.end_of_equilibration()
            while sim.step < end:
                sim._run_to(min(sim.step + per, end), bar, stress_at_target=True)
                s, n = sim.boundary.base_force()
                travel.append(sim.displacement_at(sim.step))
                shear.append(s)
                normal.append(n)
    return base_test.reduce(test, travel, shear, normal)
