"""``cdem-post report``: the figures a user wants from a run, and an index page that shows them."""

from __future__ import annotations

import html
import os

import numpy as np

from cdem_post.shared.files import atomic_write
from cdem_post.errors import CdemInputError
from cdem_post.render.animate import animate
from cdem_post.render.figure import render_png
from cdem_post.run import Run

FIGURES = (
    ("geometry.png", "Final geometry (layers)", {"color": "layer"}),
    ("gamma_max.png", "Total maximum shear strain γmax (ill-conditioned fits grey)", {"color": "gamma_max",
                                                                                   "extension_axes": True}),
    ("uplift.png", "Uplift (red) and subsidence (blue) since the end of equilibration", {"color": "uplift"}),
    ("displacement.png", "Total displacement, with vectors", {"color": "displacement", "vectors": True}),
)


#: at most this many increments are measured for the report's structure section (evenly spaced, the last
#: one always among them)
STRUCTURE_INCREMENTS = 60


def _structure_section(run: Run, out_dir: str, paths: list[str]) -> str:
    """The report's structure section (faults over γmax and over the neighbour slip, throw against
    displacement, the tables);
    its figures and tables are appended to ``paths``. Returns the section's HTML."""
    from matplotlib.figure import Figure

    from cdem_post.analysis.structures import structure, summary_table
    from cdem_post.export import write_structure
    from cdem_post.render.structures import plot_throw_history

    first = run.equilibration_increment or 0
    picks = np.unique(np.linspace(first, len(run) - 1, min(STRUCTURE_INCREMENTS, len(run) - first)).round().astype(int))
    res = structure(run, ",".join(str(i) for i in picks), progress=False)
    folder = os.path.join(out_dir, "structure")
    paths += write_structure(res, folder)
    render_png(run, os.path.join(out_dir, "faults.png"), -1, color="gamma_max", faults=True, horizons=True,
               structure=res)
    paths.append(os.path.abspath(os.path.join(out_dir, "faults.png")))
    render_png(run, os.path.join(out_dir, "slip.png"), -1, color="neighbour_slip", faults=True, structure=res)
    paths.append(os.path.abspath(os.path.join(out_dir, "slip.png")))
    fig = Figure(figsize=(7, 4), layout="constrained")
    plot_throw_history(fig.add_subplot(), res)
    fig.savefig(os.path.join(out_dir, "throw.png"), dpi=110)
    paths.append(os.path.abspath(os.path.join(out_dir, "throw.png")))
    last = res.faults[res.faults["increment"] == picks[-1]].drop(columns=["geometry"])
    cols = ["fault", "x_top_m", "y_top_m", "dip_deg", "dip_sd_deg", "dip_top_deg", "dip_base_deg", "dips_towards",
            "sense", "down_to", "throw_m", "throw_sd_m", "heave_m", "heave_sd_m", "length_m", "active"]
    table = last[cols].round(1).to_html(index=False, border=0) if len(last) else "<p>No faults found.</p>"
    notes = "".join(f"<p>{html.escape(n)}</p>" for n in res.notes)
    return f"""<h2>Structures</h2>
<figure><img src='faults.png' alt='faults'><figcaption>Faults (cyan: active, grey: inactive; label: identity, mean
dip, throw) and horizons over total γmax</figcaption></figure>
<figure><img src='slip.png' alt='neighbour slip'><figcaption>The same faults over the slip past reference
neighbours (m): where the walls of a sharp fault slide past each other, the least-squares strain has no
value (its fits turn inside out) and the jump is the fault's slip</figcaption></figure>
<figure><img src='throw.png' alt='throw'><figcaption>Throw of each fault against the boundary displacement
</figcaption></figure>
<pre>{html.escape(summary_table(res))}</pre>
{table}{notes}
<p>Tables: <a href='structure/faults.csv'>faults</a>, <a href='structure/fault_history.csv'>fault history</a>,
<a href='structure/offsets.csv'>offsets per horizon</a>, <a href='structure/structure.csv'>per increment</a>,
<a href='structure/horizons.csv'>horizons</a> (docs/STRUCTURE.md explains them).</p>"""


def make_report(run: Run, out_dir, animation: bool = True, progress: bool | None = None) -> list[str]:
    """Write the report's figures and ``index.html`` into ``out_dir``; returns the paths (index last)."""
    from cdem_post.summary import run_facts

    if len(run) < 2:
        raise CdemInputError("a report needs at least two increments (a reference and a deformed state)", run.path)
    os.makedirs(out_dir, exist_ok=True)
    paths, items = [], []
    stress = run[-1].has_stress
    figures = list(FIGURES) + ([("sigma_1.png", "Maximum principal stress σ1", {"color": "sigma_1",
                                                                             "stress_axes": True})] if stress else [])
    for name, title, kw in figures:
        path = os.path.join(out_dir, name)
        render_png(run, path, -1, **kw)
        paths.append(os.path.abspath(path))
        items.append((name, title))
    structure_html = _structure_section(run, out_dir, paths)
    if animation:
        name = "animation.gif"
        animate(run, os.path.join(out_dir, name), odd_only=len(run) > 40, quality=4, fps=4, progress=progress)
        paths.append(os.path.abspath(os.path.join(out_dir, name)))
        items.append((name, "All increments (layers)"))
    facts = run_facts(run)
    rows = [("run", run.path), ("increments", facts["increments"]), ("elements (first, last)",
            f"{facts['elements_first']:,}, {facts['elements_last']:,}"), ("columns", " ".join(facts["columns"])),
            ("equilibration increment", facts["equilibration_increment"]),
            ("final displacement", run[-1].displacement)]
    params = run.parameters
    for key in ("boundary", "material", "friction", "cohesion", "fault_dip", "width_m", "height_m", "dt_s"):
        if key in params:
            rows.append((key, params[key]))
    table = "\n".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>" for k, v in rows)
    body = "\n".join(f"<figure><img src='{n}' alt='{html.escape(t)}'><figcaption>{html.escape(t)}</figcaption></figure>"
                     for n, t in items)
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>cdem report: {html.escape(os.path.basename(run.path))}</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto}}img{{max-width:100%}}
th{{text-align:left;padding-right:1em}}figure{{margin:2em 0}}</style></head>
<body><h1>Run {html.escape(os.path.basename(run.path))}</h1>
<table>{table}</table>
{body}
{structure_html}
</body></html>
"""
    index = os.path.join(out_dir, "index.html")
    atomic_write(index, page)
    paths.append(os.path.abspath(index))
    return paths
