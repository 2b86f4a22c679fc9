"""Engine speed: our contact kernels vs LAMMPS GRANULAR on the same settled disk packings.

1. LAMMPS (``pip install "lammps[mpi]"``, its own ``bin/lmp`` and ``bin/mpirun``) settles a
   polydisperse bed (bench/lammps/in.disk_settle; radii 0.05-0.125, LJ units) of about 10,000,
   40,000 and 160,000 disks, once, cached in bench/_work/, and dumps it (in.disk_dump).
2. In one run: LAMMPS times N steps on it (N / 4 on the 160,000 disks) (in.disk_bench: gran/hooke/history Kn 1e4, Kt 2/7 Kn,
   Coulomb mu 0.5, gravity 10, fix viscous 0.0005, dt 1e-4, walls by wall/gran) with 2 MPI ranks;
   ours runs the same N steps on the same disks with the same Hookean normal and tangential
   springs, Coulomb limit, viscous damping, gravity and time step (walls as rows of wall
   elements) with 2 numba threads. LAMMPS's contact damping (gamma_n) has no counterpart in the
   cdem method and is left in LAMMPS; ours counts only the free disks, not its wall elements.
3. Each side is timed ``--rounds`` times, alternating LAMMPS and ours (the machine's speed drifts:
   alternating gives both the same conditions); prints the median element-steps per second of
   each and their ratio per packing, the wall time and element-steps per second of the sample
   normal-fault run, and last ``speedup_vs_lammps: X``, the smallest of the three packings' ratios.
   Our rows are renumbered in Morton order at the neighbour list's first build (the State does it),
   as LAMMPS sorts its atoms spatially.

    python bench/engine_vs_lammps.py [--lammps-bin DIR] [--steps 10000] [--rounds 3] [--beds n10k,n40k] [--quick]

``--quick``: the 10k bed only, 100 steps, one round, a tiny sample run; without LAMMPS, our side alone on
a jittered lattice of the same radii (the last line then says that no ratio was measured).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

import cdem_post.shared.threads  # noqa: E402,F401
from cdem_engine import kernels  # noqa: E402
from cdem_engine.records import material, walls as walls_record  # noqa: E402
from cdem_engine.state import State  # noqa: E402

PACKINGS = {"n10k": (20, 34.4), "n40k": (40, 68.8), "n160k": (80, 137.6)}
STEPS_FRACTION = {"n10k": 1, "n40k": 1, "n160k": 4}  # the 160k bed runs N / 4 steps (the same rate, less time)
WORK = os.path.join(HERE, "_work")


def find_lammps(bin_dir: str | None) -> tuple[str, str]:
    candidates = [bin_dir] if bin_dir else []
    candidates += [os.path.dirname(sys.executable), os.environ.get("LAMMPS_BIN", "")]
    for d in candidates:
        if d and os.path.exists(os.path.join(d, "lmp")) and os.path.exists(os.path.join(d, "mpirun")):
            return os.path.join(d, "lmp"), os.path.join(d, "mpirun")
    return None


LAMMPS_MISSING = "LAMMPS not found: pip install 'lammps[mpi]' in a venv and give --lammps-bin VENV/bin"


def lattice_bed(width: float, rows: int, seed: int = 0) -> np.ndarray:
    """(id, x, y, radius): disks of the packings' radii (0.05-0.125) on a jittered square lattice of
    0.25 spacing, none overlapping; the bed our side runs on when LAMMPS is absent (--quick)."""
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(np.arange(0.125, width - 0.125, 0.25), 0.125 + 0.25 * np.arange(rows))
    r = rng.uniform(0.05, 0.125, gx.size)
    slack = 0.125 - r
    x = gx.ravel() + rng.uniform(-1, 1, gx.size) * slack
    y = gy.ravel() + rng.uniform(-1, 1, gx.size) * slack
    return np.column_stack([np.arange(1, gx.size + 1), x, y, r])


def lammps(lmp, mpirun, args, ranks=2, cwd=WORK) -> str:
    cmd = [mpirun, "-np", str(ranks), lmp, *args, "-log", "none"]
    out = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"LAMMPS failed ({' '.join(cmd)}):\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}")
    return out.stdout


def settled(lmp, mpirun, tag) -> np.ndarray:
    """(id, x, y, radius) of the settled packing ``tag``, made once."""
    os.makedirs(WORK, exist_ok=True)
    for name in ("in.disk_settle", "in.disk_bench", "in.disk_dump"):
        if not os.path.exists(os.path.join(WORK, name)):
            shutil.copyfile(os.path.join(HERE, "lammps", name), os.path.join(WORK, name))
    dump = os.path.join(WORK, f"settled_{tag}.dump")
    if not os.path.exists(os.path.join(WORK, f"settled_{tag}.restart")):
        W, H = PACKINGS[tag]
        print(f"settling {tag} with LAMMPS (once; cached in {WORK}) ...", flush=True)
        lammps(lmp, mpirun, ["-in", "in.disk_settle", "-var", "W", str(W), "-var", "H", str(H), "-var", "tag", tag,
                             "-screen", "none"])
    if not os.path.exists(dump):
        lammps(lmp, mpirun, ["-in", "in.disk_dump", "-var", "tag", tag, "-screen", "none"], ranks=1)
    rows = [line.split() for line in open(dump).read().split("ITEM: ATOMS")[1].splitlines()[1:] if line.strip()]
    return np.array(rows, dtype=float)


def time_lammps(lmp, mpirun, tag, steps) -> float:
    out = lammps(lmp, mpirun, ["-in", "in.disk_bench", "-var", "tag", tag, "-var", "N", str(steps)])
    m = re.search(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", out)
    if not m:
        sys.exit("could not read LAMMPS's loop time:\n" + out[-2000:])
    return float(m.group(1))


def time_ours(disks: np.ndarray, steps: int, width: float) -> float:
    """Run ``steps`` steps of our kernels on the disks inside walls of wall elements; returns seconds."""
    x, y, r = disks[:, 1], disks[:, 2], disks[:, 3]
    n_free = x.size
    rw = 0.05
    bx = np.arange(-rw, width + 2 * rw, 2 * rw)
    top = y.max() + 1.0
    ly = np.arange(rw, top, 2 * rw)
    wx = np.concatenate([bx, np.full(ly.size, -rw), np.full(ly.size, width + rw)])
    wy = np.concatenate([np.full(bx.size, -rw), ly, ly])
    X = np.concatenate([x, wx])
    Y = np.concatenate([y, wy])
    R = np.concatenate([r, np.full(wx.size, rw)])
    wall = np.r_[np.zeros(n_free, bool), np.ones(wx.size, bool)]
    mass = np.pi * R ** 2  # density/disc 1
    state = State(dict(x=X, y=Y, radius=R, wall=wall, layer=np.ones(X.size, np.int64),
                       inv_mass=np.where(wall, 0.0, 1.0 / mass), group=np.where(wall, 0, -1)), K=16, margin=0.05)
    state.rebuild()
    kn = 1.0e4
    frictional = material(kn=kn, ks=2.0 / 7.0 * kn, friction=0.5, breaking_strain=0.01, first_slip=True)
    walls = walls_record(np.array([0.5]), np.array([0.0]))  # one group at rest: friction, cohesion
    args = (state.elements(), state.other_elements(), state.contacts(), state.spare(), frictional, walls, (0.0005, 0.0, -10.0, 1e-4),
            state.margin, state.slack, False)
    kernels.run_steps(10, False, *args)  # compile / warm
    t = time.perf_counter()
    done, over, _ = kernels.run_steps(steps, False, *args)
    elapsed = time.perf_counter() - t
    assert over == 0 and done == steps
    return elapsed


def sample_run(overrides=()) -> tuple[float, float]:
    from cdem_engine.runtime import read_runtime
    from cdem_engine.simulation import Simulation

    params = read_runtime(os.path.join(os.path.dirname(HERE), "sample_runs", "normal-fault.txt"), list(overrides))
    folder = tempfile.mkdtemp(prefix="cdem-bench-nf-")
    try:
        sim = Simulation(params, folder)
        t = time.perf_counter()
        sim.run(progress=False)
        wall = time.perf_counter() - t
        return wall, sim.state.n * sim.steps_run / wall
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lammps-bin", help="folder with LAMMPS's lmp and mpirun (a venv's bin)")
    ap.add_argument("--steps", type=int, default=10_000)
    ap.add_argument("--rounds", type=int, default=3, help="timings of each side per packing (median)")
    ap.add_argument("--beds", default=",".join(PACKINGS), help="the packings to run, of "
                    f"{', '.join(PACKINGS)} (default: all; the last line is the smallest of their ratios)")
    ap.add_argument("--quick", action="store_true", help="tiny sizes, seconds: the mode tests/test_benches.py runs, so that the bench cannot rot")
    args = ap.parse_args()
    from cdem_post.shared.threads import use_threads

    use_threads(2)
    found = find_lammps(args.lammps_bin)
    if found is None and not args.quick:
        sys.exit(LAMMPS_MISSING)
    tags = ["n10k"] if args.quick else [tag.strip() for tag in args.beds.split(",")]
    if any(tag not in PACKINGS for tag in tags):
        sys.exit(f"--beds {args.beds}: each must be one of {', '.join(PACKINGS)}")
    n_steps, rounds = (100, 1) if args.quick else (args.steps, args.rounds)
    ratios = []
    for tag in tags:
        width = PACKINGS[tag][0]
        steps = n_steps // STEPS_FRACTION[tag]
        if found is None:
            disks = lattice_bed(width, 40)
            t = time_ours(disks, steps, width)
            print(f"{disks.shape[0]:>7,} disks (a lattice; {LAMMPS_MISSING}), {steps} steps: ours (2 threads) "
                  f"{disks.shape[0] * steps / t / 1e6:6.2f} M element-steps/s", flush=True)
            continue
        lmp, mpirun = found
        disks = settled(lmp, mpirun, tag)
        t_lmp, t_ours = [], []
        for _ in range(rounds):
            t_lmp.append(time_lammps(lmp, mpirun, tag, steps))
            t_ours.append(time_ours(disks, steps, width))
        rate_lmp = disks.shape[0] * steps / np.median(t_lmp)
        rate_ours = disks.shape[0] * steps / np.median(t_ours)
        ratios.append(rate_ours / rate_lmp)
        print(f"{disks.shape[0]:>7,} disks, {steps} steps, median of {rounds}: LAMMPS (2 MPI ranks) "
              f"{rate_lmp / 1e6:6.2f} M atom-steps/s ({min(t_lmp):.2f}-{max(t_lmp):.2f} s); ours (2 threads) "
              f"{rate_ours / 1e6:6.2f} M element-steps/s ({min(t_ours):.2f}-{max(t_ours):.2f} s); "
              f"ratio {ratios[-1]:.2f}", flush=True)
    tiny = ["width=3", "height=1.5", "unit_scaling=100", "total_time=30", "equilibration_time=15",
            "display_interval=2"]
    wall, rate = sample_run(tiny if args.quick else ())
    print(f"sample normal-fault run (sample_runs/normal-fault.txt{', tiny' if args.quick else ''}): {wall:.1f} s "
          f"wall time, {rate / 1e6:.2f} M element-steps/s")
    print(f"speedup_vs_lammps: {min(ratios):.2f}" if ratios else "speedup_vs_lammps: not measured (no LAMMPS)")


if __name__ == "__main__":
    main()
