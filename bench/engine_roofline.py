"""A roofline of the engine's step: bytes and floating-point work per element-step against this machine's limits.

1. Runs a scenario (default: the fold-and-thrust belt, Fig. 12A) through its equilibration and the
   first 5 % of its deformation under cProfile (the profile: where the run's wall time went, the
   Python between chunks included), so that the contacts are those of a deforming model, and loads
   its checkpoint (or ``--from FOLDER``, a run folder with a checkpoint).
2. Measures this machine's copy bandwidth, STREAM-like (``a[:] = b`` in a numba ``prange`` on the
   same threads): at the size of the step's working set (in cache when it fits) and at 512 MB (memory).
3. Counts the bytes each kernel must move per element-step (every array it touches, once; written
   arrays twice: read for ownership and written back; a contact row by the cache lines its listed
   slots occupy) and the floating-point operations (from the kernels' source: a listed slot's test,
   an engaged pair's law, an element's kicks), and times each kernel from the checkpoint on as the
   run calls it, on a model that moves on (a kernel called again and again on the same positions
   meets branches the processor has learned, and reads up to twice as fast as in a run): the forces
   and the kicks one after the other, as the engine did before issue 35, the one pass of a step that
   does both, the rebuilds of the Verlet list, and ``run_steps`` itself.
4. Prints, per kernel, its time per element-step, the bandwidth it reaches and the rate the copy
   bandwidth would allow it (its roofline), and last ``step_vs_bandwidth_limit: X``, the step's rate
   over the rate its bytes allow at the working set's copy bandwidth (1 would be bound by memory).

    python bench/engine_roofline.py [--scenario fold-thrust-belt] [--from FOLDER] [--steps 2000] [--threads 2] [--quick]

``--quick``: a tiny model and a few steps (seconds; the mode tests/test_benches.py runs, so that the
bench cannot rot): its figures mean nothing.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import shutil
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

import cdem_post.shared.threads  # noqa: E402,F401
from numba import njit, prange  # noqa: E402

from cdem_engine import kernels  # noqa: E402

QUICK = ["width=3", "height=1.5", "unit_scaling=100", "total_time=30", "equilibration_time=15", "display_interval=2"]
LINE = 64  # bytes in a cache line
DEFORMED = 0.05  # the share of the scenario's deformation run before the measurements
# floating-point operations, counted in kernels.py (a square root and a division count one each)
FLOPS_SLOT = 9  # a listed slot: dx, dy, d², R, the reach and its comparison
FLOPS_PAIR = 40  # an engaged frictional pair: d, n, fn, vt, the spring, the limit, the force, its sums
FLOPS_KICK = 22  # an element: the acceleration, two damped half kicks, the drift, its displacement


@njit(parallel=True, cache=True)
def _copy(dst, src):
    for k in prange(src.size):
        dst[k] = src[k]


def _one_pass(code: int):
    """``kernels.forces_kick_drift`` for a material of ``plain_material`` code ``code``, as ``run_steps`` calls
    it (its literal argument fixed here: a literal from Python is typed anew at every call)."""

    @njit
    def one_pass(now, nxt, c, material, walls, motion, kicks, drift):
        return kernels.forces_kick_drift(now, nxt, c, material, walls, motion, kicks, drift, code,
                                         kernels.any_scaled(now), kernels.any_external(now))

    return one_pass


def copy_bandwidth(nbytes: int, total: float = 4e9) -> float:
    """Bytes per second of ``a[:] = b`` (read b, write a: counted as 3 × size with the read for ownership),
    the best of copies moving ``total`` bytes in all (a thread descheduled on this shared machine slows one)."""
    n = max(nbytes // 16, 1024)  # two arrays of float64 make up nbytes
    a, b = np.zeros(n), np.ones(n)
    _copy(a, b)
    best = np.inf
    for _ in range(max(int(total / (16 * n)), 3)):
        t = time.perf_counter()
        _copy(a, b)
        best = min(best, time.perf_counter() - t)
    return 3 * 8 * n / best


def traffic(s) -> dict[str, float]:
    """Bytes per element-step each kernel must move (module docstring, 3.)."""
    n = s.n
    b = lambda *names: sum(getattr(s, k).itemsize for k in names)  # noqa: E731  per element, one pass
    listed = s.nbn[:n]
    slots = (listed > 0).astype(float)
    nb_lines = slots * LINE  # a row of K = 16 int32 is one line; the slots a row lists are at its start
    xs_lines = np.ceil(listed * 8 / LINE) * LINE
    flag_bytes = s.flags.shape[1]  # the flags rows are packed: the array streams
    contacts_read = float(np.mean(nb_lines + xs_lines)) + flag_bytes
    contacts_written = float(np.mean(xs_lines)) + flag_bytes
    forces = (b("x", "y", "vx", "vy", "radius", "active", "wall", "group", "layer", "mu_scale", "strength_scale",
                "wall_row", "nbn") + contacts_read + 2 * contacts_written + 3 * b("fx", "fy"))
    kick_own = b("fx_ext", "fy_ext", "inv_mass", "x_ref", "y_ref")
    kicks = b("x", "y", "vx", "vy", "fx", "fy", "active", "wall", "group") + kick_own + 2 * b("x", "y", "vx", "vy")
    # one pass: the kicks read the block's forces and positions while they are in cache; x, y, vx, vy
    # are written to the other half of the double buffer (read for ownership and written back)
    step = forces + kick_own + 2 * b("x", "y", "vx", "vy")
    working_set = sum(getattr(s, k).nbytes for k in ("x", "y", "vx", "vy", "fx", "fy", "fx_ext", "fy_ext", "radius",
                                                     "inv_mass", "active", "wall", "group", "layer", "mu_scale",
                                                     "strength_scale", "x_ref", "y_ref", "wall_row", "nb", "nbn",
                                                     "xs", "flags")) + 4 * s.x.nbytes
    return {"forces": forces, "kicks": kicks, "step": step, "working_set": working_set}


def engaged_pairs(s) -> float:
    """Engaged (touching) pairs per element now, listed once each."""
    n, K = s.nb.shape
    j = np.where(s.nb >= 0, s.nb, 0)
    d = np.hypot(s.x[j] - s.x[:, None], s.y[j] - s.y[:, None])
    on = (s.nb >= 0) & (d < s.radius[:, None] + s.radius[j]) & ~s.wall[:, None]
    return float(on.sum()) / n


#: the parts of a run's wall time: (label, source file's name, function name, cumulative time?)
PARTS = (("the steps (run_steps: numba)", "kernels.py", "run_steps", False),
         ("set-up (assembly, walls, the first list)", "simulation.py", "initialise", True),
         ("increments written", "runfolder.py", "write_increment", True),
         ("checkpoints written", "simulation.py", "save_checkpoint", True),
         ("renumbering and rebuilds between chunks", "state.py", "rebuild", True))


def print_profile(stats: pstats.Stats, wall: float) -> None:
    """Where a run's wall time went (PARTS), the rest being the Python between chunks."""
    found = {}
    for (filename, _, name), (_, _, tottime, cumtime, _) in stats.stats.items():
        for label, file, function, cumulative in PARTS:
            if name == function and filename.endswith(file):
                found[label] = found.get(label, 0.0) + (cumtime if cumulative else tottime)
    print("profile of the run (cProfile):")
    for label, *_ in PARTS:
        print(f"  {label:<44}{found.get(label, 0.0):>8.2f} s {found.get(label, 0.0) / wall:>7.1%}")
    rest = wall - sum(found.values())
    print(f"  {'the rest: Python between chunks':<44}{rest:>8.2f} s {rest / wall:>7.1%}")


def prepared_run(scenario: str, folder: str, quick: bool):
    """A Simulation at the checkpoint of ``folder`` (run first when it has none)."""
    from cdem_engine.runtime import format_runtime, read_runtime
    from cdem_engine.scenarios import scenario_parameters
    from cdem_engine.simulation import Simulation

    runtime = os.path.join(folder, "runtime.txt")
    if not os.path.exists(os.path.join(folder, "checkpoint.npz")):
        p = scenario_parameters(scenario)
        keys = QUICK if quick else [f"total_time={p.equilibration_time + DEFORMED * (p.total_time - p.equilibration_time)}"]
        os.makedirs(folder, exist_ok=True)
        with open(os.path.join(folder, "scenario.txt"), "w") as fh:
            fh.write(format_runtime(p, scenario))
        sim = Simulation(read_runtime(os.path.join(folder, "scenario.txt"), keys), folder)
        profile = cProfile.Profile()
        t = time.perf_counter()
        profile.runcall(sim.run, progress=False)
        wall = time.perf_counter() - t
        print(f"ran {scenario} to {DEFORMED:.0%} of its deformation: {sim.state.n:,} elements, {sim.step:,} steps, {wall:.1f} s "
              f"({sim.state.n * sim.step / wall / 1e6:.1f} M element-steps/s)", flush=True)
        print_profile(pstats.Stats(profile), wall)
    sim = Simulation(read_runtime(runtime), folder)
    sim.initialise(write=False, progress=False)
    sim.load_checkpoint()
    return sim


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="fold-thrust-belt")
    ap.add_argument("--from", dest="source", help="a run folder with a checkpoint (default: run the scenario)")
    ap.add_argument("--steps", type=int, default=2000, help="steps per timing")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="tiny sizes, seconds: the mode tests/test_benches.py "
                    "runs, so that the bench cannot rot")
    args = ap.parse_args(argv)
    from cdem_post.shared.threads import use_threads

    threads = use_threads(args.threads)
    steps = 20 if args.quick else args.steps
    tmp = tempfile.mkdtemp(prefix="cdem_roofline_")
    try:
        sim = prepared_run(args.scenario, args.source or os.path.join(tmp, "run"), args.quick)
        s, d = sim.state, sim.derived
        vx, vy = sim.group_velocities(False)
        walls = sim.walls(vx, vy)
        motion = (d.damping_ns_per_m, 0.0, -sim.params.gravity, d.dt_s)
        e, other, c, spare = s.elements(), s.other_elements(), s.contacts(), s.spare()
        two, yes = np.int64(2), True
        one_pass = _one_pass(kernels.plain_material(sim.material))
        limit = s.margin  # kick_drift returns how far a pair can have closed (kernels.closing)
        t_kicks = t_forces = t_pass = t_build = t_run = 0.0
        rebuilds = 0
        chunk = 100 if steps >= 200 else 2
        rounds = max(steps // chunk, 1)
        # each kernel once first (it compiles, or loads from numba's cache)
        kernels.run_steps(2, False, e, other, c, spare, sim.material, walls, motion, s.margin, s.slack, False)
        kernels.kick_drift(e, walls, motion, two, yes)
        kernels.contact_forces(e, c, sim.material, walls, d.dt_s, False)
        one_pass(e, other, c, sim.material, walls, motion, two, yes)  # e stays as it was
        # the three ways in alternating chunks: this shared machine's speed drifts within seconds
        for _ in range(rounds):
            for _ in range(chunk):  # the two kernels one after the other (as run_steps did before issue 35)
                t0 = time.perf_counter()
                moved = kernels.kick_drift(e, walls, motion, two, yes)
                t1 = time.perf_counter()
                if moved > limit - 2.0 * s.slack[0]:
                    kernels.rebuild_list(e, c, spare, s.margin, s.slack)
                    rebuilds += 1
                t2 = time.perf_counter()
                kernels.contact_forces(e, c, sim.material, walls, d.dt_s, False)
                t3 = time.perf_counter()
                t_kicks += t1 - t0
                t_build += t2 - t1
                t_forces += t3 - t2
            now, nxt = e, other
            for _ in range(chunk):  # the one pass of a step (an even count: the result is back in e)
                t0 = time.perf_counter()
                moved = one_pass(now, nxt, c, sim.material, walls, motion, two, yes)
                t_pass += time.perf_counter() - t0
                now, nxt = nxt, now
                if moved > limit - 2.0 * s.slack[0]:
                    kernels.rebuild_list(now, c, spare, s.margin, s.slack)
            t0 = time.perf_counter()
            kernels.run_steps(chunk, False, e, other, c, spare, sim.material, walls, motion, s.margin, s.slack, False)
            t_run += time.perf_counter() - t0
        done = rounds * chunk
        t_kicks, t_forces, t_build, t_pass, t_run = (t / done for t in (t_kicks, t_forces, t_build, t_pass, t_run))
        n = s.n
        pairs = engaged_pairs(s)
        listed = float(s.nbn.mean())
        tr = traffic(s)
        bw_set = copy_bandwidth(int(tr["working_set"]), 4e8 if args.quick else 4e9)
        big = (64 if args.quick else 512) << 20
        bw_mem = copy_bandwidth(big, 4e8 if args.quick else 4e9)
        print(f"{args.scenario}{' (quick)' if args.quick else ''}: {n:,} elements ({int(s.wall.sum()):,} wall), "
              f"{listed:.2f} listed slots and {pairs:.2f} engaged pairs per element, K = {s.K}, {threads} threads; "
              f"working set {tr['working_set'] / 1e6:.1f} MB")
        print(f"copy bandwidth ({threads} threads): {bw_set / 1e9:.1f} GB/s at the working set's size, "
              f"{bw_mem / 1e9:.1f} GB/s at {big >> 20} MB")
        flops = {"forces": FLOPS_SLOT * listed + FLOPS_PAIR * pairs, "kicks": FLOPS_KICK,
                 "step": FLOPS_SLOT * listed + FLOPS_PAIR * pairs + FLOPS_KICK}
        print(f"{'kernel':<26}{'ns/element-step':>16}{'bytes':>8}{'flops':>7}{'GB/s':>7}{'GFLOP/s':>9}"
              f"{'roofline M/s':>14}{'M/s':>8}{'of roofline':>13}")
        rows = [("contact_forces", "forces", t_forces), ("kick_drift (2 kicks)", "kicks", t_kicks),
                ("forces_kick_drift", "step", t_pass)]
        for label, key, t in rows:
            per = t / n
            roof = bw_set / tr[key]
            print(f"{label:<26}{per * 1e9:>16.2f}{tr[key]:>8.0f}{flops[key]:>7.0f}{tr[key] / per / 1e9:>7.1f}"
                  f"{flops[key] / per / 1e9:>9.2f}{roof / 1e6:>14.0f}{1 / per / 1e6:>8.1f}{(1 / per) / roof:>13.2f}")
        print(f"{'build_neighbours':<26}{t_build / n * 1e9:>16.2f}  ({rebuilds} rebuilds in {done} steps, "
              f"{t_build * done / max(rebuilds, 1) / n * 1e9:.0f} ns per element each)")
        rate = 1 / (t_run / n)
        print(f"{'run_steps':<26}{t_run / n * 1e9:>16.2f}  ({rate / 1e6:.1f} M element-steps/s; the one pass "
              f"{t_pass / t_run:.0%} of it, the rebuilds {t_build / t_run:.0%})")
        print(f"step_vs_bandwidth_limit: {rate / (bw_set / tr['step']):.2f}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
