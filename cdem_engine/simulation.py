"""The run: initialisation, the step loop, increments, checkpoints and resume.

One step (velocity Verlet, :func:`cdem_engine.kernels.run_steps`)::

    v += (F/m + g) dt/2, damped implicitly by ν      (half kick; walls take their group velocity)
    x += v dt                                          (drift)
    if some element moved more than skin/2 since the last neighbour build: rebuild the Verlet list
    F = contact forces (+ external forces)           (per element, full neighbour list)
    v += (F/m + g) dt/2, damped                       (half kick)

The run::

    step 0            increment 0 (the packed assembly), model_parameters.txt, runtime.txt, assembly.txt
    0 .. E            equilibration: every wall at rest (biaxial: confining pressure ramped up)
    E                 increment 1 = equilibration_increment; the contacts touching now get their
                      cohesion (frictional-cohesive) or bonds (bonded); repose walls are removed
    E .. end          the boundary moves at v = 25 dt; an increment every display interval,
                      each followed by a checkpoint; inversion (if set) reverses the motion
    end               run_complete.txt (run_failed.txt with the reason if it stopped on an error)

Steps run in chunks that end at increments and events; within a chunk everything is in numba.
Chunk ends depend only on step numbers, so a resumed run takes exactly the steps of an
uninterrupted one and writes the same increments.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import time as _time

import numpy as np
from tqdm import tqdm

import cdem_post._threading  # noqa: F401  (OpenMP first, before kernels compile)
from cdem_engine import kernels, writers
from cdem_engine.assembly import layers_of, packed_assembly, write_assembly
from cdem_engine.boundaries import Biaxial, edge_forces, make_boundary, overburden_forces
from cdem_engine.setup import Derived, Parameters, derive, format_runtime
from cdem_post.errors import CdemInputError

CHECKPOINT = "checkpoint.npz"
BIAXIAL_TABLE = "biaxial.csv"
ASSEMBLY_FILE = "assembly.txt"
K_START = 16
UPDATE_CHUNK = 50  # steps between updates of surface/edge forces and erosion
LAYERED_FRICTION_LAYERS = (5, 6, 7, 8, 13, 14, 15, 16, 21, 22, 23, 24)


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
        elif self.biaxial:
            per = p.display_interval * d.height_m / (d.boundary_velocity_m_per_s * d.dt_s)
        else:
            per = p.display_interval / (rate * d.dt_s)
        self.steps_per_increment = max(int(round(per)), 1)
        self.increments_after = max((d.steps_total - E) // self.steps_per_increment, 0)
        if self.increments_after == 0:
            raise CdemInputError(f"display_interval = {p.display_interval} is longer than the deformation phase "
                                 f"({p.total_time - p.equilibration_time:g} s): no increment would be written")
        self.steps_run = E + self.increments_after * self.steps_per_increment
        self.inversion_step = None
        if p.inversion_at is not None:
            self.inversion_step = E + int(round(p.inversion_at * (self.steps_run - E)))

    def increment_step(self, number: int) -> int:
        E = self.d.steps_equilibration
        return 0 if number == 0 else E + (number - 1) * self.steps_per_increment

    def displacement_at(self, step: int) -> float:
        """Net boundary displacement (m), axial strain (biaxial) or 0 (repose) at ``step``."""
        E = self.d.steps_equilibration
        if step <= E:
            return 0.0
        dt, v = self.d.dt_s, self.d.boundary_velocity_m_per_s
        if self.biaxial:
            return v * dt * (step - E) / self.sample_height0
        rate = self.boundary.displacement_rate()
        if self.inversion_step is not None and step > self.inversion_step:
            forward = self.inversion_step - E
            return rate * dt * (forward - (step - self.inversion_step))
        return rate * dt * (step - E)

    # -- initialisation ----------------------------------------------------------------------
    def initialise(self, write: bool = True) -> None:
        """Assembly, walls, state, the summary and increment 0 (cdem's Initialize).

        ``write=False`` only rebuilds the in-memory set-up (before loading a checkpoint).
        """
        p, d = self.p, self.d
        os.makedirs(self.folder, exist_ok=True)
        x, y, r, source = packed_assembly(d.width_m, d.height_m, d.radii_m, p.seed, p.assembly_file)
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
        self.margin = max(0.2 * d.radii_m[0], 1.05 * p.breaking_strain * 2 * d.max_radius_m
                          if p.material == "bonded" else 0.0)
        self._rebuild()
        self.step = 0
        self.number = 0
        self.sample_height0 = d.height_m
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
        p = self.p
        if p.weak_interval == "none":
            return np.zeros(self.layer.size, bool)
        k = int(round(24 * p.weak_portion / 100.0))
        if p.weak_interval == "lower":
            sel = (self.layer >= 1) & (self.layer <= k)
        else:
            sel = (self.layer > 24 - k) & (self.layer <= 24)
        return sel & ~self.wall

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
                p.flexural_slip)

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
    def group_velocities(self, step: int):
        n = len(self.boundary.groups)
        vx, vy = np.zeros(n), np.zeros(n)
        E = self.d.steps_equilibration
        if step >= E:
            sign = -1.0 if self.inversion_step is not None and step >= self.inversion_step else 1.0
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
            self.sample_height0 = self.sample_height()
        self._rebuild()

    def sample_height(self) -> float:
        """Distance between the base and the top wall surfaces (biaxial), m."""
        base = self.group == self.group_names.index("base")
        top = self.group == self.group_names.index("top")
        return float(self.y[top].mean() - self.y[base].mean() - 2 * self.boundary.rw)

    def overburden(self, step: int) -> float:
        """Overburden pressure (Pa) at ``step``: ramped up over the first half of equilibration."""
        P = self.p.overburden_pressure
        ramp_steps = 0.5 * self.d.steps_equilibration
        return P if ramp_steps <= 0 else P * min(step / ramp_steps, 1.0)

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
            ex, ey = edge_forces(self.x, self.y, self.radius, free, self.boundary.pressure(step * self.d.dt_s),
                                 2 * self.d.max_radius_m)
            self.ex[:], self.ey[:] = ex, ey
        if self.p.overburden_pressure > 0:
            self.ey += overburden_forces(self.x, self.y, self.radius, free, self.overburden(step),
                                         2 * self.d.max_radius_m)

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
            "boundary_displacement_total_m": self.displacement_at(self.steps_run) if not self.biaxial else None,
            "axial_strain_total": self.displacement_at(self.steps_run) if self.biaxial else None,
            "material": p.material, "friction": p.friction, "cohesion": p.cohesion, "first_slip": p.first_slip,
            "breaking_strain": p.breaking_strain, "wall_friction": p.wall_friction, "wall_cohesion": p.wall_cohesion,
            "base_friction": p.base_friction if p.base_friction is not None else p.wall_friction,
            "base_cohesion": p.base_cohesion if p.base_cohesion is not None else p.wall_cohesion,
            "boundary": p.boundary, "fault_dip": p.fault_dip, "fault_position": p.fault_position,
            "listric": p.listric, "fault_file": p.fault_file,
            "inversion_at": p.inversion_at, "confining_pressure": p.confining_pressure,
            "calculate_stress": self.stress, "wall_groups": ", ".join(self.group_names),
            "verlet_skin_m": self.margin, "assembly_source": self.assembly_source,
            "equilibration_time_s": p.equilibration_time, "total_time_s": self.steps_run * d.dt_s,
            "flexural_slip": p.flexural_slip, "weak_interval": p.weak_interval,
            "weak_portion": p.weak_portion if p.weak_interval != "none" else None,
            "weak_strength": p.weak_strength if p.weak_interval != "none" else None,
            "weak_density": p.weak_density if p.weak_interval != "none" else None,
            "weak_elements": int(self.weak.sum()), "layered_friction": p.layered_friction,
            "overburden_pressure": p.overburden_pressure, "erosion_base_level": p.erosion_base_level,
            "tall_walls": p.tall_walls, "sedimentation": False, "growth_layers": 0,
        }

    def write_start_files(self) -> None:
        writers.atomic_write(os.path.join(self.folder, writers.RUNTIME_FILE),
                             format_runtime(self.p, "runtime of this run (cdem-engine run)"))
        writers.write_key_values(os.path.join(self.folder, writers.PARAMETERS_FILE), self.summary(),
                                 "Summary (cdem-engine): everything derived at initialisation\n"
                                 "SI units: m, s, kg (per m of thickness), N/m, N s/m, Pa")
        free = ~self.wall
        write_assembly(os.path.join(self.folder, ASSEMBLY_FILE), self.x[free], self.y[free], self.radius[free],
                       f"the assembly of this run, from {self.assembly_source}")
        for marker in (writers.COMPLETE_MARKER, writers.FAILED_MARKER):
            path = os.path.join(self.folder, marker)
            if os.path.exists(path):
                os.unlink(path)

    def write_increment(self) -> str:
        cols = {"x": self.x, "y": self.y, "radius": np.where(self.active, self.radius, 0.0), "layer": self.layer}
        if self.stress:
            cols.update(sxx=self.sxx, syy=self.syy, sxy=self.sxy)
        path = writers.write_increment(self.folder, self.number, self.step, self.step * self.d.dt_s,
                                       self.displacement_at(self.step), cols)
        if self.biaxial:
            self.write_biaxial_row()
        self.save_checkpoint()
        return path

    def write_biaxial_row(self) -> None:
        path = os.path.join(self.folder, BIAXIAL_TABLE)
        sel = ~self.wall & self.active
        area = np.pi * self.radius[sel] ** 2
        avg = [float(np.sum(a[sel] * area) / area.sum()) for a in (self.sxx, self.syy, self.sxy)]
        row = (f"{self.number},{self.step},{self.step * self.d.dt_s:.6f},{self.displacement_at(self.step):.8f},"
               f"{self.sample_height():.6f},{self.boundary.pressure(self.step * self.d.dt_s):.6e},"
               f"{avg[0]:.6e},{avg[1]:.6e},{avg[2]:.6e},{avg[1] - avg[0]:.6e}\n")
        header = ("increment,step,time_s,axial_strain,sample_height_m,confining_pressure_pa,sxx_pa,syy_pa,sxy_pa,"
                  "differential_stress_pa\n")
        old = open(path).read() if os.path.exists(path) and self.number > 0 else header
        keep = [l for l in old.splitlines(True) if l == header or int(l.split(",")[0]) < self.number]
        writers.atomic_write(path, "".join(keep) + row)

    STATE = ("x", "y", "vx", "vy", "fx", "fy", "ex", "ey", "radius", "active", "x_ref", "y_ref", "sxx", "syy",
             "sxy", "nb", "nbn", "xs", "flags")

    def save_checkpoint(self) -> None:
        fd, tmp = tempfile.mkstemp(prefix=".checkpoint.", suffix=".npz", dir=self.folder)
        os.close(fd)
        meta = np.array([self.step, self.number, self.K], np.int64)
        np.savez(tmp, meta=meta, sample_height0=self.sample_height0, runtime=format_runtime(self.p, "checkpoint"),
                 **{k: getattr(self, k) for k in self.STATE})
        os.replace(tmp, os.path.join(self.folder, CHECKPOINT))

    def load_checkpoint(self) -> None:
        path = os.path.join(self.folder, CHECKPOINT)
        if not os.path.exists(path):
            raise CdemInputError("has no checkpoint to resume from (start the run without --resume)", self.folder)
        with np.load(path) as ck:
            if str(ck["runtime"]) != format_runtime(self.p, "checkpoint"):
                raise CdemInputError("the runtime differs from the one the checkpoint was made with; resume with "
                                     "the same runtime file and --set values", path)
            self.step, self.number, K = (int(v) for v in ck["meta"])
            if K != self.K:
                self._grow(K)
            for k in self.STATE:
                getattr(self, k)[...] = ck[k]
            self.sample_height0 = float(ck["sample_height0"])

    # -- the loop ----------------------------------------------------------------------------
    def events(self) -> list[int]:
        E = self.d.steps_equilibration
        out = {self.increment_step(k) for k in range(1, self.increments_after + 2)}
        out.add(E)
        if self.inversion_step is not None:
            out.add(self.inversion_step)
        return sorted(s for s in out if s > 0)

    def advance(self, nsteps: int, stress_at_end: bool) -> None:
        d = self.d
        vx, vy = self.group_velocities(self.step)
        if hasattr(self.boundary, "chunk_velocities") and self.step >= d.steps_equilibration:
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

    def run(self, resume: bool = False, progress: bool | None = None, on_increment=None) -> str:
        """Initialise (or resume) and run to the end; returns the folder."""
        try:
            if resume:
                self.initialise(write=False)
                self.load_checkpoint()
            else:
                self.initialise()
            self._loop(progress, on_increment)
        except (CdemInputError, KeyboardInterrupt):
            raise
        except Exception as exc:  # a crash: say so in the folder, keep what was written
            writers.write_failed(self.folder, f"{type(exc).__name__}: {exc}")
            raise
        writers.write_complete(self.folder, f"run complete: {self.number + 1} increments, step {self.step}")
        return self.folder

    def _loop(self, progress, on_increment) -> None:
        show = sys.stderr.isatty() if progress is None else progress
        E = self.d.steps_equilibration
        events = [s for s in self.events() if s > self.step]
        t0 = _time.perf_counter()
        with tqdm(total=self.steps_run, initial=self.step, unit="step", disable=not show, dynamic_ncols=True,
                  desc="cdem-engine") as bar:
            for target in events:
                while self.step < target:
                    chunk = target - self.step
                    if self.updates:
                        chunk = min(chunk, UPDATE_CHUNK - self.step % UPDATE_CHUNK)
                        self.update_external(self.step)
                    self.advance(chunk, stress_at_end=self.stress and self.step + chunk == target)
                    bar.update(chunk)
                    bar.set_postfix_str(f"t={self.step * self.d.dt_s:.0f} s, disp={self.displacement_at(self.step):.4g}")
                if self.step == E:
                    self.end_of_equilibration()
                if target in self.increment_steps():
                    self.number += 1
                    path = self.write_increment()
                    if on_increment is not None:
                        on_increment(path)
        self.wall_time_s = _time.perf_counter() - t0

    def increment_steps(self) -> set[int]:
        return {self.increment_step(k) for k in range(1, self.increments_after + 2)}
