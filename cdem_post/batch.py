"""Batch post-processing of many runs on Dask, and the calibration of a sweep in one command.

``cdem-post batch DIR... --analysis strain|stress|uplift|report|seismic [--increments SPEC]``
computes per-increment results for many runs in parallel (one Dask task per run and increment) and
writes them next to each run: ``RUN/analysis/<analysis>_<N>.csv`` (N the increment number),
``RUN/report/`` for ``report``, ``RUN/seismic/`` for ``seismic`` (the files of ``cdem-post seismic``;
each task measures its increment's structures alone, so a label's fault number is that image's).
With ``--dataset OUT.zarr`` the seismic sections become one training set (:func:`cdem_post.seismic.
training_set`), on one pixel (``--pixel``, or the smallest default among the runs). Each run is
imported into its store first, so the tasks reopen it in milliseconds. DIR is a run folder or a
folder of run folders (a sweep).
"""

from __future__ import annotations

import os

import pandas as pd

from cdem_post.analysis.displacement import parse_increments
from cdem_post.errors import CdemInputError
from cdem_post.shared import defaults
from cdem_post.shared.model import BIAXIAL, REPOSE, boundary_of
from cdem_post.shared.runfolder import find_runs

ANALYSES = (*defaults.TABLES, "report", "seismic")  # a per-element table, a report, or seismic sections


def analysis_task(run_path: str, analysis: str, index: int | None, reference="total", settings=None):
    """One batch task: compute and write one analysis of one increment (or a report, or a seismic
    section with ``settings``, :func:`seismic_task`)."""
    import multiprocessing

    import matplotlib

    if multiprocessing.parent_process() is not None:  # a worker's process (not the caller's, on a cold cache)
        matplotlib.use("Agg")
    from cdem_post import analysis as an
    from cdem_post.run import open_run
    from cdem_post.shared.files import write_csv
    from cdem_post.shared.threads import use_threads

    use_threads(1)  # a worker of make_client's cluster runs one task at a time on one core
    run = open_run(run_path)
    if analysis == "seismic":
        return seismic_task(run, index, settings)
    if analysis == "report":
        from cdem_post.report import make_report

        return make_report(run, os.path.join(run_path, "report"), progress=False)[-1]
    fn = an.TABLES[analysis]
    df = fn(run, index, reference) if an.NEEDS_REFERENCE[analysis] else fn(run, index)
    folder = os.path.join(run_path, "analysis")
    os.makedirs(folder, exist_ok=True)
    return write_csv(df, os.path.join(folder, f"{analysis}_{run.numbers[index]}.csv"))


def seismic_task(run, index: int, settings) -> dict:
    """One seismic task: an increment's section with its labels, written to RUN/seismic/; returns what
    :func:`cdem_post.seismic.training_set` needs of it."""
    from cdem_post.analysis.seismic import section
    from cdem_post.analysis.structures import structure
    from cdem_post.seismic import write_section

    s = section(run, index, settings, structure(run, index, progress=False))
    folder = os.path.join(str(run.path), "seismic")
    os.makedirs(folder, exist_ok=True)
    paths = write_section(s, folder, os.path.basename(os.path.normpath(str(run.path))))
    return {"run": str(run.path), "number": s.number, "displacement_m": s.displacement_m, "paths": paths,
            "npy": os.path.abspath(os.path.join(folder, f"seismic_{s.number}.npy")),
            "npz": os.path.abspath(os.path.join(folder, f"labels_{s.number}.npz"))}


def run_batch(paths, analysis: str, increments: str | None = None, reference="total", scheduler: str | None = None,
              workers: int | None = None, progress: bool | None = None, client=None, seismic=None,
              dataset=None, patch=None) -> pd.DataFrame:
    """Run an analysis over many runs/increments as Dask tasks; returns (run, increment, output) rows
    (for seismic, one row per file written, and with ``dataset`` the training set's path last).
    ``seismic``: the :class:`~cdem_post.analysis.seismic.SeismicSettings` of a seismic batch."""
    from cdem_post.importer import import_run
    from cdem_post.shared.progress import tracked

    if analysis not in ANALYSES:
        raise CdemInputError(f"--analysis {analysis!r}: expected one of {', '.join(ANALYSES)}")
    if dataset is not None and analysis != "seismic":
        raise CdemInputError("--dataset gathers seismic sections: give it with --analysis seismic")
    runs = find_runs(paths)
    jobs = []
    for r in runs:
        res = import_run(r, progress=False)  # once, here: the tasks then reopen the store
        if analysis == "report":
            jobs.append((r, None))
        else:
            jobs += [(r, i) for i in sorted(set(parse_increments(increments, len(res.run))))]
    if analysis == "seismic":
        from dataclasses import replace

        from cdem_post.analysis.seismic import SeismicSettings, pixel_for
        from cdem_post.run import open_run

        seismic = seismic or SeismicSettings()
        if dataset is not None and seismic.pixel_m is None:  # one pixel for every sample
            seismic = replace(seismic, pixel_m=min(pixel_for(open_run(r), -1, seismic) for r in runs))
    from cdem_post.analysis import kernels_compiled
    from cdem_post.shared.cluster import close_client, completed, make_client

    own = client is None
    if own:
        client = make_client(scheduler, workers, 1)
    rows = []
    try:
        tasks = [(r, analysis, i, reference, seismic) for r, i in jobs]
        done = completed(client, analysis_task, tasks, first_here=own and not scheduler and not kernels_compiled())
        for (r, _, i, _, _), output in tracked(done, len(tasks), analysis, "task", progress):
            rows.append({"run": r, "increment": i, "output": output})
    finally:
        if own:
            close_client(client)
    table = pd.DataFrame(rows).sort_values(["run", "increment"], na_position="first").reset_index(drop=True)
    if analysis != "seismic":
        return table
    sections = list(table["output"])
    table = pd.DataFrame([{"run": s["run"], "increment": i, "output": p}
                          for s, i in zip(sections, table["increment"]) for p in s["paths"]])
    if dataset is not None:
        from cdem_post.seismic import training_set

        made = training_set(sections, dataset, patch, attrs=seismic.describe())
        table = pd.concat([table, pd.DataFrame([{"run": None, "increment": None, "output": made["path"]}])],
                          ignore_index=True)
    return table


def calibrate(sweep_dir, out_dir, sigma_3: str = "confining") -> dict:
    """Biaxial runs (and a repose run) of a sweep → curves, Mohr circles, C, φ, repose angle, a page."""
    import html

    from cdem_post.run import open_run
    from cdem_post.shared.files import atomic_write
    from cdem_post.analysis.calibration import biaxial_calibration, repose_angle
    from cdem_post.render.calibration import write_calibration

    runs = [open_run(p) for p in find_runs([sweep_dir])]
    biaxial = [r for r in runs if boundary_of(r.parameters) == BIAXIAL]
    repose = [r for r in runs if boundary_of(r.parameters) == REPOSE]
    if len(biaxial) < 2:
        raise CdemInputError(f"found {len(biaxial)} biaxial runs; a calibration needs biaxial tests at two or more "
                             "confining pressures (cdem-engine sweep --preset biaxial-calibration)", sweep_dir)
    os.makedirs(out_dir, exist_ok=True)
    curves, points, fit = biaxial_calibration(biaxial, sigma_3)
    write_calibration(curves, points, fit, out_dir)
    result = {"cohesion_pa": fit.cohesion_pa, "cohesion_err_pa": fit.cohesion_err_pa,
              "friction_angle_deg": fit.friction_angle_deg, "friction_angle_err_deg": fit.friction_angle_err_deg,
              "tests": fit.points, "repose_angle_deg": None, "repose_angle_err_deg": None}
    if repose:
        ra = repose_angle(repose[0])
        result["repose_angle_deg"], result["repose_angle_err_deg"] = ra.angle_deg, ra.angle_err_deg
    rows = [("bulk cohesion C", f"{fit.cohesion_pa / 1e6:.4g} ± {fit.cohesion_err_pa / 1e6:.2g} MPa"),
            ("friction angle φ", f"{fit.friction_angle_deg:.2f} ± {fit.friction_angle_err_deg:.2f}°"),
            ("tests", f"{fit.points} (R² = {fit.r_squared:.4f})"),
            ("σ3 at failure", "measured sample lateral stress" if sigma_3 == "measured" else "confining pressure")]
    if repose:
        rows.append(("repose angle", f"{result['repose_angle_deg']:.2f} ± {result['repose_angle_err_deg']:.2f}°"))
    table = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in rows)
    atomic_write(os.path.join(out_dir, "index.html"), f"""<!doctype html><html lang="en"><head><meta charset="utf-8">
<title>cdem calibration</title><style>body{{font-family:sans-serif;max-width:1000px;margin:2em auto}}
img{{max-width:100%}}th{{text-align:left;padding-right:1em}}</style></head><body>
<h1>Calibration: {html.escape(os.path.abspath(sweep_dir))}</h1><table>{table}</table>
<figure><img src="stress_strain.png"><figcaption>Differential stress against axial strain</figcaption></figure>
<figure><img src="mohr_circles.png"><figcaption>Mohr circles at failure and the envelope</figcaption></figure>
<p>Tables: <a href="failure_points.csv">failure_points.csv</a>, <a href="biaxial_curves.csv">biaxial_curves.csv</a></p>
</body></html>
""")
    result["index"] = os.path.abspath(os.path.join(out_dir, "index.html"))
    return result
