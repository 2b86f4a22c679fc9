"""Text and JSON summaries of a run (what ``cdem-post import`` prints)."""

from __future__ import annotations


import numpy as np

from cdem_post.importer import ImportResult
from cdem_post.run import Run


def run_facts(run: Run) -> dict:
    """Counts and columns of a run; cheap when the run is stored."""
    n = len(run)
    first = run[0] if n else None
    last = run[-1] if n else None
    return {
        "increments": n,
        "elements_first": len(first) if first is not None else 0,
        "elements_last": len(last) if last is not None else 0,
        "columns": list(last.columns) if last is not None else [],
        "equilibration_increment": run.equilibration_increment,
    }


def import_json(res: ImportResult) -> dict:
    """The one JSON object of ``cdem-post import --json``."""
    return {**run_facts(res.run), "store": res.store_path}


def summary_text(res: ImportResult) -> str:
    """A readable summary like cdem's Summary view."""
    run = res.run
    f = run_facts(run)
    lines = [f"Run           {run.path}  ({run.format})"]
    n = f["increments"]
    if n:
        nums = run.numbers
        lines.append(f"Increments    {n}  (numbers {nums[0]}-{nums[-1]})")
        eq = f["equilibration_increment"]
        lines.append("Equilibration " + (f"ends at increment index {eq} (number {nums[eq]})" if eq is not None
                                         else "unknown (no equilibration_increment in model_parameters.txt)"))
        last = run[-1]
        walls = int(last.is_wall.sum())
        absent = int((~last.present).sum())
        lines.append(f"Elements      {f['elements_first']:,} first, {f['elements_last']:,} last "
                     f"({walls:,} wall, {absent:,} absent)")
        lines.append(f"Columns       {' '.join(f['columns'])}"
                     + ("  (stress in Pa, compression positive)" if last.has_stress else ""))
        x, y, r = last.x[last.present], last.y[last.present], last.radius[last.present]
        if x.size:
            lines.append(f"Extent        x {x.min():.1f} to {x.max():.1f} m, y {y.min():.1f} to {y.max():.1f} m")
            if np.isfinite(r).any():
                lines.append(f"Radii         {np.nanmin(r):.3f} to {np.nanmax(r):.3f} m")
        first, lastd = run[0].displacement, last.displacement
        if lastd is not None:
            lines.append(f"Displacement  {first if first is not None else 0:.3f} to {lastd:.3f} (boundary, m)")
    status = "complete" if run.is_complete() else "running or stopped (no run_complete.txt)"
    if run.reader is not None and run.reader.failure():
        status = "failed: " + run.reader.failure()
    lines.append(f"Status        {status}")
    lines.append(f"Store         {res.store_path}  ({res.parsed} parsed, {res.reused} already stored)")
    if res.pending:
        lines.append(f"Pending       {res.pending}")
    params = run.parameters
    if params:
        lines.append("Model parameters")
        width = max(len(k) for k in params)
        for k, v in params.items():
            if isinstance(v, list):
                v = ", ".join(str(x) for x in v)
            lines.append(f"  {k:<{width}} = {v}")
    return "\n".join(lines)
