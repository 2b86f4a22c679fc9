"""Parameter sweeps on Dask: many engine runs, one task each, on a laptop or a cluster.

Sweep file (TOML)::

    base = "normal-fault.txt"            # runtime file, relative to the sweep file (optional)
    name = "nf_dip{fault_dip}_mu{friction}"   # run folder names (default: run{index:03d})
    mode = "product"                     # or "zip": the lists varied together

    [set]                                # fixed overrides of the base
    total_time = 2000

    [vary]                               # one list (or range) per key
    fault_dip = [30, 45, 60]
    friction = {start = 0.2, stop = 0.6, step = 0.2}    # 0.2, 0.4, 0.6 (stop included)

Every variant runs as one Dask task (:func:`run_one`) that writes its folder exactly as
``cdem-engine run`` does, with ``threads_per_run`` numba threads so that runs sharing a machine
do not oversubscribe its cores. Faults: a run that fails is recorded with its reason and the
others go on; a task whose worker dies is rescheduled by Dask and resumes from the run's last
checkpoint, so nothing finished is lost; running the same sweep again skips finished runs
(``run_complete.txt``) and resumes unfinished ones. ``DIR/sweep.csv`` (one row per run: its
parameters, status, wall time, path, increments, final displacement, error) is rewritten
atomically after every run.
"""

from __future__ import annotations

import itertools
import math
import os
import re
import time
import tomllib
from dataclasses import dataclass, field

import pandas as pd

from cdem_engine import compiled
from cdem_post.shared import runfolder
from cdem_post.shared.runfolder import FAILED_MARKER, atomic_write
from cdem_post.errors import CdemInputError
from cdem_post.shared.cluster import close_client, make_client

SWEEP_TABLE = "sweep.csv"


@dataclass(frozen=True)
class Variant:
    name: str
    overrides: dict  # the varied keys only
    settings: tuple[str, ...]  # every --set string (fixed + varied)


@dataclass
class Sweep:
    base: str | None
    variants: list[Variant]
    varied_keys: list[str] = field(default_factory=list)


def _values(key: str, spec, where: str) -> list:
    if isinstance(spec, list):
        if not spec:
            raise CdemInputError(f"vary.{key}: an empty list", where)
        return spec
    if isinstance(spec, dict):
        try:
            start, stop, step = float(spec["start"]), float(spec["stop"]), float(spec["step"])
        except (KeyError, TypeError, ValueError):
            raise CdemInputError(f"vary.{key}: a range needs numbers start, stop and step", where) from None
        if step <= 0 or stop < start:
            raise CdemInputError(f"vary.{key}: expected step > 0 and stop >= start", where)
        n = int(math.floor((stop - start) / step + 1e-9)) + 1
        return [round(start + k * step, 12) for k in range(n)]
    return [spec]


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and v.is_integer() and abs(v) < 1e15:
        return str(int(v)) if abs(v) < 1e6 else f"{v:g}"
    return str(v)


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._+-]", "_", name)


def load_sweep(path) -> Sweep:
    """Read and check a sweep file (module docstring); every variant is validated by the engine."""
    from cdem_engine.runtime import read_runtime

    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except FileNotFoundError:
        raise CdemInputError("no such sweep file", path) from None
    except tomllib.TOMLDecodeError as exc:
        raise CdemInputError(f"not valid TOML: {exc}", path) from None
    unknown = set(doc) - {"base", "name", "mode", "set", "vary"}
    if unknown:
        raise CdemInputError(f"unknown entries {', '.join(sorted(unknown))}; expected base, name, mode, set, vary", path)
    base = doc.get("base")
    if base is not None:
        base = os.path.join(os.path.dirname(os.path.abspath(path)), base)
        if not os.path.isfile(base):
            raise CdemInputError(f"base = {doc['base']!r}: no such runtime file", path)
    fixed = {k: _fmt(v) for k, v in doc.get("set", {}).items()}
    vary = doc.get("vary", {})
    if not isinstance(vary, dict) or not vary:
        raise CdemInputError("a sweep needs a [vary] table with at least one key", path)
    lists = {k: _values(k, v, path) for k, v in vary.items()}
    mode = doc.get("mode", "product")
    keys = list(lists)
    if mode == "product":
        combos = list(itertools.product(*(lists[k] for k in keys)))
    elif mode == "zip":
        lengths = {len(v) for v in lists.values()}
        if len(lengths) != 1:
            raise CdemInputError("mode = 'zip' needs lists of the same length", path)
        combos = list(zip(*(lists[k] for k in keys)))
    else:
        raise CdemInputError(f"mode = {mode!r}: expected 'product' or 'zip'", path)
    pattern = doc.get("name", "run{index:03d}")
    variants = []
    for index, combo in enumerate(combos):
        over = {k: _fmt(v) for k, v in zip(keys, combo)}
        try:
            name = _safe(pattern.format(index=index, **over))
        except (KeyError, IndexError, ValueError) as exc:
            raise CdemInputError(f"name = {pattern!r}: cannot fill it ({exc}); use {{index}} and the varied keys", path)
        settings = tuple(f"{k}={v}" for k, v in {**fixed, **over}.items())
        variants.append(Variant(name, over, settings))
    names = [v.name for v in variants]
    if len(set(names)) != len(names):
        raise CdemInputError(f"name = {pattern!r} gives the same folder name to several runs; add {{index}} "
                             "or more keys", path)
    # the fixed settings and the base must be valid on their own; bad varied values fail their run only
    read_runtime(base, list(fixed_settings(fixed)))
    return Sweep(base=base, variants=variants, varied_keys=keys)


def fixed_settings(fixed: dict) -> list[str]:
    return [f"{k}={v}" for k, v in fixed.items()]


def task_status(folder: str) -> str:
    """A sweep task's state, from its folder (:func:`cdem_post.shared.runfolder.run_status`): done, partial
    (a checkpoint to resume from), failed or new."""
    status = runfolder.run_status(folder)
    if status == "complete":
        return "done"
    if runfolder.can_resume(folder):
        return "partial"
    return "failed" if status == "failed" else "new"


def run_one(base: str | None, settings: tuple[str, ...], folder: str, threads: int) -> dict:
    """One run as a Dask task: fresh, or resumed from its checkpoint. Never raises for a bad run."""
    from cdem_engine.runtime import read_runtime
    from cdem_engine.simulation import Simulation
    from cdem_post.shared.threads import use_threads

    t = time.perf_counter()
    try:
        use_threads(threads)
        params = read_runtime(base, list(settings))
        resume = task_status(folder) == "partial"
        if not resume and os.path.isdir(folder):  # a failed or empty earlier attempt: start clean
            for f in runfolder.increment_files(folder) + [FAILED_MARKER, runfolder.CHECKPOINT_FILE]:
                if os.path.exists(os.path.join(folder, f)):
                    os.unlink(os.path.join(folder, f))
        sim = Simulation(params, folder)
        sim.run(resume=resume, progress=False)
        return {"status": "done", "wall_time_s": time.perf_counter() - t, "increments": sim.number + 1,
                "final_displacement": sim.displacement_at(sim.step), "elements": int(sim.state.n),
                "resumed": resume, "error": ""}
    except Exception as exc:  # recorded in sweep.csv; the other runs go on
        os.makedirs(folder, exist_ok=True)
        reason = str(exc) if isinstance(exc, CdemInputError) else f"{type(exc).__name__}: {exc}"
        atomic_write(os.path.join(folder, FAILED_MARKER), reason + "\n")
        return {"status": "failed", "wall_time_s": time.perf_counter() - t, "increments": 0,
                "final_displacement": float("nan"), "elements": 0, "resumed": False, "error": reason}


def write_table(out_dir: str, sweep: Sweep, results: dict) -> str:
    rows = []
    for v in sweep.variants:
        r = results.get(v.name, {"status": "pending"})
        rows.append({"name": v.name, **v.overrides, "status": r.get("status"), "wall_time_s": r.get("wall_time_s"),
                     "increments": r.get("increments"), "final_displacement": r.get("final_displacement"),
                     "elements": r.get("elements"), "path": os.path.abspath(os.path.join(out_dir, v.name)),
                     "error": r.get("error", "")})
    path = os.path.join(out_dir, SWEEP_TABLE)
    atomic_write(path, pd.DataFrame(rows).to_csv(index=False))
    return path


def run_sweep(sweep: Sweep, out_dir, scheduler: str | None = None, workers: int | None = None,
              threads_per_run: int = 1, progress: bool | None = None, client=None, task=run_one) -> pd.DataFrame:
    """Run every variant not yet done; returns the sweep table (also in ``out_dir/sweep.csv``)."""
    from dask.distributed import as_completed

    from cdem_post.shared.progress import progress as progress_report

    out_dir = os.fspath(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    results: dict[str, dict] = {}
    previous = os.path.join(out_dir, SWEEP_TABLE)
    if os.path.exists(previous):
        old = pd.read_csv(previous, keep_default_na=False)
        for _, row in old.iterrows():
            if row["status"] == "done":
                results[row["name"]] = row.to_dict()
    todo = []
    for v in sweep.variants:
        folder = os.path.join(out_dir, v.name)
        if task_status(folder) == "done":
            results.setdefault(v.name, {"status": "done", "error": ""})
            continue
        todo.append(v)
    write_table(out_dir, sweep, results)
    if not todo:
        return pd.read_csv(previous, keep_default_na=False)
    own = client is None
    if own:
        if not scheduler:
            compiled.compile_kernels_once(say=progress is not False)  # on a cold numba cache: before the workers, in one process
        client = make_client(scheduler, workers, threads_per_run)
    futures = {}
    try:
        for v in todo:
            fut = client.submit(task, sweep.base, v.settings, os.path.abspath(os.path.join(out_dir, v.name)),
                                threads_per_run, key=f"cdem-run-{v.name}-{time.time_ns()}", pure=False)
            futures[fut] = v
        failed = 0
        with progress_report(len(todo), "sweep", "run", progress) as bar:
            for fut in as_completed(futures):
                v = futures[fut]
                try:
                    res = fut.result()
                except Exception as exc:  # the task could not run at all (e.g. its workers kept dying)
                    res = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
                results[v.name] = res
                failed += res["status"] != "done"
                write_table(out_dir, sweep, results)
                bar.update(1)
                running = sum(1 for f in futures if f.status == "pending")
                bar.set_postfix_str(f"done {bar.n - failed}, failed {failed}, running/queued {running}")
    except KeyboardInterrupt:
        for fut in futures:
            fut.cancel()
        write_table(out_dir, sweep, results)
        raise
    finally:
        if own:
            close_client(client)
    return pd.read_csv(os.path.join(out_dir, SWEEP_TABLE), keep_default_na=False)


def parse_seeds(spec: str) -> list[int]:
    """Packing seeds from ``1-8``, ``1,3,5`` or ``1-4,10`` (each at least 0, none twice)."""
    seeds: list[int] = []
    for part in str(spec).split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not m or (m.group(2) is not None and int(m.group(2)) < int(m.group(1))):
            raise CdemInputError(f"--seeds {spec!r}: expected seeds such as 1-8, 1,3,5 or 1-4,10 (whole numbers "
                                 "from 0, ranges low-high)")
        low = int(m.group(1))
        seeds += list(range(low, int(m.group(2) or low) + 1))
    if len(set(seeds)) != len(seeds):
        raise CdemInputError(f"--seeds {spec!r}: a seed is given twice")
    if len(seeds) < 2:
        raise CdemInputError(f"--seeds {spec!r}: an ensemble needs at least two seeds")
    return seeds


def seed_sweep(runtime: str | None, seeds: list[int], settings: list[str] | None = None) -> Sweep:
    """The same set-up (a runtime file and ``--set`` overrides) over packing seeds: one run folder
    ``seed<N>`` per seed, run like any sweep (:func:`run_sweep`)."""
    from cdem_engine.runtime import read_runtime

    settings = [s for s in (settings or []) if not s.replace(" ", "").startswith("seed=")]
    read_runtime(runtime, settings)  # fail early on a bad runtime file or setting
    variants = [Variant(f"seed{s}", {"seed": str(s)}, tuple(settings + [f"seed={s}"])) for s in seeds]
    return Sweep(base=os.path.abspath(runtime) if runtime else None, variants=variants, varied_keys=["seed"])


CALIBRATION_PRESSURES_PA = (0.0, 5e6, 10e6, 15e6, 20e6)


def biaxial_calibration_sweep(runtime: str | None, repose: bool = False, extra: list[str] | None = None) -> Sweep:
    """The paper's calibration of one material: biaxial tests at 0-20 MPa (+ a repose test)."""
    from cdem_engine.runtime import read_runtime

    extra = list(extra or [])
    biaxial = ["boundary=biaxial", "gravity=0", "calculate_stress=true", "wall_friction=0"]
    paper_times = ["total_time=2220", "equilibration_time=800", "display_interval=0.01"]
    user = [s.split("=", 1)[0] for s in extra]
    base = [s for s in biaxial + paper_times if s.split("=", 1)[0] not in user]
    variants = []
    for p in CALIBRATION_PRESSURES_PA:
        over = {"confining_pressure": _fmt(p)}
        variants.append(Variant(f"biaxial_{p / 1e6:g}MPa", over, tuple(base + extra + [f"confining_pressure={p:g}"])))
    if repose:
        rep = ["boundary=repose-collapse", "total_time=6000", "equilibration_time=1600", "display_interval=500"]
        rep = [s for s in rep if s.split("=", 1)[0] not in user] + [s for s in extra if not s.startswith(
            ("display_interval=", "gravity=", "confining_pressure="))]
        variants.append(Variant("repose", {"confining_pressure": ""}, tuple(rep)))
    read_runtime(runtime, list(variants[0].settings))  # fail early on a bad material file
    return Sweep(base=os.path.abspath(runtime) if runtime else None, variants=variants,
                 varied_keys=["confining_pressure"])
