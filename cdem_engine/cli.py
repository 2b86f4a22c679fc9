"""``cdem-engine``: set up and run DEM models that write cdem2D-style run folders."""

from __future__ import annotations

import os
import sys

from cdem_engine import __version__
from cdem_post.errors import CdemInputError
from cdem_post.shared import runfolder
from cdem_post.shared.commands import Commands, exit_now

EPILOG = """examples:
  cdem-engine init --scenario normal-fault > nf.txt      # a fully commented runtime file
  cdem-engine run nf.txt --out runs/nf                    # run it; then: cdem-post import runs/nf
  cdem-engine run nf.txt --out runs/nf30 --set fault_dip=30 --set friction=0.4
  cdem-engine run nf.txt --out runs/nf --summary-only     # initialise and print the summary only
  cdem-engine run nf.txt --out runs/nf --resume           # continue a killed or stopped run from its checkpoint
  cdem-engine stop runs/nf                                # ask the run writing runs/nf to stop (any machine)
  cdem-engine synthetic runs/synthetic-nf                 # a kinematic (non-DEM) run of known deformation
  cdem-engine synthetic runs/graben --kind graben --zone 0 # two sharp faults dipping towards each other
  cdem-engine sweep study.toml --out runs/study --workers 2          # a parameter sweep on Dask
  cdem-engine sweep study.toml --out runs/study --scheduler tcp://head:8786 --threads-per-run 4
  cdem-engine sweep material.txt --preset biaxial-calibration --with-repose --out runs/cal
  cdem-engine ensemble nf.txt --seeds 1-8 --out runs/nf-seeds --workers 2   # one set-up over 8 packings
  cdem-engine ensemble nf.txt --seeds 1-8 --set wall_friction=0 --out runs/nf-wf0 --scheduler tcp://head:8786
  cdem-engine calibrate-base nf.txt --base-friction 0,0.2,0.4 --base disks,smooth --out base.csv   # the friction a base really has
"""


#: the commands, declared below each beside its handler
command = Commands("cdem-engine", "Run 2-D DEM models of tectonic structures "
                   "(the method of cdem/cdem2D) and write run folders (docs/FORMAT.md).", EPILOG, __version__)


def _runtime_arguments(p) -> None:
    """The runtime file and its ``--set`` overrides, as every command that builds a model takes them."""
    p.add_argument("runtime", nargs="?", help="runtime file (default: the default scenario)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a runtime key")


@command
def declare_init(sp) -> None:
    from cdem_engine.scenarios import SCENARIOS

    p = command.sub(sp, "init", "print a fully commented runtime file for a scenario",
                   "Print a runtime file (key = value, every key commented with its meaning and range) for one of "
                   f"the paper's set-ups: {', '.join(SCENARIOS)}.")
    p.add_argument("--scenario", default="default", choices=list(SCENARIOS))
    p.set_defaults(func=cmd_init)


def cmd_init(args) -> int:
    from cdem_engine.runtime import format_runtime
    from cdem_engine.scenarios import SCENARIOS, scenario_parameters

    title, _ = SCENARIOS[args.scenario]
    sys.stdout.write(format_runtime(scenario_parameters(args.scenario),
                                    f"cdem-engine runtime file, scenario '{args.scenario}': {title}"))
    return 0


@command
def declare_run(sp) -> None:
    p = command.sub(sp, "run", "run a model and write its folder", "Run the model of a runtime file and write its "
                   "folder: runtime.txt, model_parameters.txt, assembly.txt, modelresults<N>.txt every display "
                   "interval (each written atomically, with a checkpoint), run_complete.txt at the end.")
    _runtime_arguments(p)
    p.add_argument("--out", required=True, help="run folder to write")
    p.add_argument("--summary-only", action="store_true", help="initialise, write the summary and stop")
    p.add_argument("--resume", action="store_true", help="continue from the folder's checkpoint")
    p.add_argument("--threads", type=int, help="numba threads (default: all cores)")
    command.progress_option(p)
    p.set_defaults(func=cmd_run)


def cmd_run(args) -> int:
    import numba

    from cdem_engine.runtime import read_runtime
    from cdem_engine.simulation import Simulation  # sets the OpenMP threading layer first

    if args.threads is not None:
        if not 1 <= args.threads <= numba.config.NUMBA_NUM_THREADS:
            raise CdemInputError(f"--threads {args.threads}: expected 1 to {numba.config.NUMBA_NUM_THREADS}")
        numba.set_num_threads(args.threads)
    params = read_runtime(args.runtime, args.set)
    if os.path.isdir(args.out) and os.listdir(args.out) and not args.resume and not args.summary_only:
        existing = runfolder.increment_files(args.out)
        if existing:
            raise CdemInputError(f"already holds {len(existing)} increment files: use --resume to continue that run, "
                                 "or give another --out", args.out)
    sim = Simulation(params, args.out)
    if args.summary_only:
        sim.initialise()
        from cdem_post.shared.runfolder import PARAMETERS_FILE

        sys.stdout.write(open(os.path.join(args.out, PARAMETERS_FILE)).read())
        print(os.path.abspath(args.out))
        return 0
    sim.run(resume=args.resume, progress=False if args.no_progress else None)
    if sim.stopped:
        print(f"stopped on request at step {sim.step} ({sim.number + 1} increments); continue with --resume",
              file=sys.stderr)
        print(os.path.abspath(args.out))
        return 0
    if sim.base_friction is not None:
        print(f"base: {describe_base_friction(sim.base_friction)} (model_parameters.txt: effective_base_friction)",
              file=sys.stderr)
    rate = sim.state.n * (sim.steps_run - sim.start_step) / max(sim.wall_time_s, 1e-9)
    print(f"{sim.number + 1} increments, {sim.steps_run} steps, {sim.state.n} elements; {sim.wall_time_s:.1f} s of "
          f"wall time ({rate / 1e6:.2f} M element-steps/s)", file=sys.stderr)
    print(os.path.abspath(args.out))
    return 0


def describe_base_friction(r) -> str:
    return (f"{r.base}, set friction {r.set_friction:g}, effective {r.effective:.3f} ± {r.sd:.3f} at "
            f"{r.normal_stress_pa / 1e6:.3g} MPa normal stress")


@command
def declare_calibrate_base(sp) -> None:
    p = command.sub(sp, "calibrate-base", "measure the friction a base really has",
                    "Slide a block of the runtime's assembly (its radii, material, seed) along its base at its "
                    "boundary velocity, loaded to the normal stress of its own base (or --normal-stress), and report "
                    "the ratio of shear to normal force at steady sliding: the base's effective friction, against "
                    "the set base_friction (docs/VALIDATION.md §7). Each figure is cached with the packings; runs "
                    "write theirs to model_parameters.txt (effective_base_friction).")
    _runtime_arguments(p)
    p.add_argument("--base-friction", help="comma-separated set frictions to test (default: the runtime's)")
    p.add_argument("--base", help="comma-separated bases to test: disks, smooth (default: the runtime's)")
    p.add_argument("--normal-stress", help="comma-separated normal stresses on the base, Pa (default: the run's "
                   "own, rho g H x 0.89)")
    p.add_argument("--out", help="write the table as CSV here")
    p.add_argument("--no-cache", action="store_true", help="measure anew, do not read or write the cache")
    command.progress_option(p)
    p.set_defaults(func=cmd_calibrate_base)


def _numbers(text, what):
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise CdemInputError(f"{what} {text!r}: expected comma-separated numbers") from None


def cmd_calibrate_base(args) -> int:
    from cdem_engine.runtime import WALL_SHAPES, read_runtime
    from cdem_engine.simulation import effective_base_friction
    from cdem_post.shared.files import atomic_write
    from cdem_post.shared.progress import tracked

    params = read_runtime(args.runtime, args.set)
    if params.gravity <= 0:
        raise CdemInputError("gravity = 0: a base carries no load without gravity (set gravity > 0)")
    frictions = _numbers(args.base_friction, "--base-friction") if args.base_friction else [None]
    for mu in frictions:
        if mu is not None and not 0 <= mu <= 2:
            raise CdemInputError(f"--base-friction {mu:g}: allowed range 0 to 2")
    bases = [b.strip() for b in args.base.split(",")] if args.base else [params.base]
    for b in bases:
        if b not in WALL_SHAPES:
            raise CdemInputError(f"--base {b!r}: expected one of {', '.join(WALL_SHAPES)}")
    stresses = _numbers(args.normal_stress, "--normal-stress") if args.normal_stress else [None]
    cases = [(b, mu, s) for b in bases for mu in frictions for s in stresses]
    rows = []
    for b, mu, s in tracked(cases, len(cases), "calibrate-base", "test", False if args.no_progress else None):
        r = effective_base_friction(params, mu, s, b, progress=False, use_cache=not args.no_cache)
        rows.append(r)
        print(describe_base_friction(r), flush=True)
    text = "base,set_friction,normal_stress_pa,effective_friction,effective_friction_sd,travel_m,samples\n" + "".join(
        f"{r.base},{r.set_friction:g},{r.normal_stress_pa:.6e},{r.effective:.5f},{r.sd:.5f},{r.travel_m:.3f},{r.samples}\n"
        for r in rows)
    if args.out:
        atomic_write(args.out, text)
        print(os.path.abspath(args.out))
    return 0


@command
def declare_stop(sp) -> None:
    p = command.sub(sp, "stop", "ask a running model to stop", "Write a stop request into a run folder. The engine "
                   "running there sees it between chunks of steps (within seconds), writes its current state as a "
                   "last increment and a checkpoint, writes run_stopped.txt and exits 0; 'cdem-engine run ... "
                   "--resume' continues it. The request is a file, so it works across a shared file system "
                   "(stop a cluster node's run from the login node).")
    p.add_argument("folder", help="the run folder of the running model")
    p.set_defaults(func=cmd_stop)


def cmd_stop(args) -> int:
    from cdem_post.shared.runfolder import STATUS_MARKERS, run_status

    folder = args.folder
    if not os.path.isfile(os.path.join(folder, runfolder.RUNTIME_FILE)):
        raise CdemInputError("is not a cdem-engine run folder (no runtime.txt)", folder)
    status = run_status(folder)
    if status != "running":
        state = "already stopped" if status == "stopped" else status
        raise CdemInputError(f"the run is {state} ({STATUS_MARKERS[status]}); nothing to stop", folder)
    path = runfolder.request_stop(folder, "requested by cdem-engine stop")
    print("stop requested; the engine stops within one chunk of steps and writes run_stopped.txt", file=sys.stderr)
    print(os.path.abspath(path))
    return 0


@command
def declare_sweep(sp) -> None:
    p = command.sub(sp, "sweep", "run a parameter sweep as Dask tasks", "Run every variant of a sweep file (TOML: base "
                   "runtime, [set] fixed keys, [vary] lists or ranges, name pattern) as one Dask task each, on a "
                   "LocalCluster (--workers) or an existing scheduler (--scheduler), writing each run folder as "
                   "'cdem-engine run' would and DIR/sweep.csv. Running it again skips finished runs and resumes "
                   "unfinished ones.")
    p.add_argument("sweep", help="sweep file (.toml), or with --preset the material's runtime file")
    p.add_argument("--out", required=True, help="folder for the run folders and sweep.csv")
    _cluster_options(p)
    p.add_argument("--preset", choices=["biaxial-calibration"],
                       help="biaxial tests at 0, 5, 10, 15 and 20 MPa of the material in SWEEP")
    p.add_argument("--with-repose", action="store_true", help="with --preset: add a repose-collapse run")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="with --preset: override a key")
    command.progress_option(p)
    p.set_defaults(func=cmd_sweep)


def _cluster_options(p) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("--scheduler", help="address of a running Dask scheduler (e.g. tcp://head:8786)")
    g.add_argument("--workers", type=int, help="local Dask workers (default: cores / threads-per-run)")
    p.add_argument("--threads-per-run", type=int, default=1, help="numba threads of each run (default 1)")


def _check_cluster(args) -> None:
    if args.threads_per_run < 1:
        raise CdemInputError(f"--threads-per-run {args.threads_per_run}: expected at least 1")
    if args.workers is not None and args.workers < 1:
        raise CdemInputError(f"--workers {args.workers}: expected at least 1")


def _finish_sweep(sweep, args) -> int:
    from cdem_engine.sweep import SWEEP_TABLE, run_sweep

    table = run_sweep(sweep, args.out, args.scheduler, args.workers, args.threads_per_run,
                      progress=False if args.no_progress else None)
    counts = table["status"].value_counts().to_dict()
    print(", ".join(f"{n} {k}" for k, n in counts.items()), file=sys.stderr)
    for _, row in table[table["status"] == "failed"].iterrows():
        print(f"failed: {row['name']}: {row['error']}", file=sys.stderr)
    print(os.path.abspath(os.path.join(args.out, SWEEP_TABLE)))
    return 0 if counts.get("failed", 0) == 0 else 1


def cmd_sweep(args) -> int:
    from cdem_engine.sweep import biaxial_calibration_sweep, load_sweep

    _check_cluster(args)
    if args.preset:
        sweep = biaxial_calibration_sweep(args.sweep, args.with_repose, args.set)
    else:
        if args.with_repose or args.set:
            raise CdemInputError("--with-repose and --set go with --preset; put fixed keys in the sweep's [set]")
        sweep = load_sweep(args.sweep)
    return _finish_sweep(sweep, args)


@command
def declare_ensemble(sp) -> None:
    p = command.sub(sp, "ensemble", "run one set-up over packing seeds as Dask tasks",
                   "Run the same set-up (a runtime file and --set overrides) once per packing seed, one Dask task "
                   "each, into DIR/seed<N>/ (each written as 'cdem-engine run' would) and DIR/sweep.csv. Running it "
                   "again skips finished runs and resumes unfinished ones. Then 'cdem-post ensemble DIR' measures "
                   "every member's structures with their spread over the seeds. To vary other keys as well, use a "
                   "sweep file whose [vary] holds seed (set-ups x seeds).")
    _runtime_arguments(p)
    p.add_argument("--seeds", required=True, help="packing seeds: 1-8, 1,3,5 or 1-4,10 (at least two)")
    p.add_argument("--out", required=True, help="folder for the members' run folders and sweep.csv")
    _cluster_options(p)
    command.progress_option(p)
    p.set_defaults(func=cmd_ensemble)


def cmd_ensemble(args) -> int:
    from cdem_engine.sweep import parse_seeds, seed_sweep

    _check_cluster(args)
    return _finish_sweep(seed_sweep(args.runtime, parse_seeds(args.seeds), args.set), args)


@command
def declare_synthetic(sp) -> None:
    from cdem_engine.synthetic import FAULT_KINDS, SyntheticFault

    d = SyntheticFault()
    p = command.sub(sp, "synthetic", "write a kinematic (non-DEM) fault run of known deformation",
                   "Write a run folder whose elements are moved by a prescribed fault displacement field (no DEM "
                   "physics): a known deformation for testing and demonstrating post-processing — a planar normal or "
                   "reverse fault, a graben of two faults dipping towards each other, or a listric fault, sharp "
                   "(--zone 0) or with a shear zone. Lengths in metres, angles in degrees.")
    p.add_argument("out", help="folder to write (created)")
    p.add_argument("--kind", choices=FAULT_KINDS, default=d.kind, help="fault geometry (default normal)")
    p.add_argument("--width", type=float, default=d.width_m, help="assembly width (m)")
    p.add_argument("--height", type=float, default=d.height_m, help="assembly height (m)")
    p.add_argument("--fault-x", type=float, default=d.fault_x_m, help="x where the (left) fault meets the base (m)")
    p.add_argument("--fault-dip", type=float, default=d.fault_dip_deg,
                       help="fault dip (degrees, 1-89; a listric fault's dip at the top)")
    p.add_argument("--graben-width", type=float, default=d.graben_width_m,
                       help="graben: distance between the two faults' tops (m)")
    p.add_argument("--listric-base-dip", type=float, default=d.listric_base_dip_deg,
                       help="listric: the fault's dip at the base (degrees)")
    p.add_argument("--zone", type=float, default=d.zone_m, help="half-width of the shear zone (m; 0: a sharp fault)")
    p.add_argument("--display-interval", type=float, default=d.display_interval_m,
                       help="fault displacement per increment (m)")
    p.add_argument("--increments", type=int, default=d.increments, help="increments after equilibration")
    p.add_argument("--unit-scaling", type=float, default=d.unit_scaling_m,
                       help="metres per model unit: radii are 0.05-0.125 units times this (m)")
    p.add_argument("--seed", type=int, default=d.seed)
    p.set_defaults(func=cmd_synthetic)


def cmd_synthetic(args) -> int:
    from cdem_engine.synthetic import SyntheticFault, write_synthetic

    p = SyntheticFault(kind=args.kind, width_m=args.width, height_m=args.height, fault_x_m=args.fault_x,
                       fault_dip_deg=args.fault_dip, graben_width_m=args.graben_width,
                       listric_base_dip_deg=args.listric_base_dip, zone_m=args.zone,
                       display_interval_m=args.display_interval, increments=args.increments,
                       unit_scaling_m=args.unit_scaling, seed=args.seed)
    print(os.path.abspath(write_synthetic(args.out, p)))
    return 0


def main(argv: list[str] | None = None) -> int:
    return command.main(argv, "interrupted; every increment written so far is complete (continue with --resume)")


def console() -> None:
    """The console script: :func:`main`, then the process ends at once
    (:func:`cdem_post.shared.commands.exit_now`)."""
    exit_now(main())


if __name__ == "__main__":
    console()
