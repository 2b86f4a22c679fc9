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


#: zlib level of the report's PNGs: 1 writes them about four times faster than 6 (PIL's default); the
#: sample's report is 2.82 MB of PNGs either way (flat colours compress at any level)
PNG_LEVEL = 1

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
               structure=res, compress_level=PNG_LEVEL)
    paths.append(os.path.abspath(os.path.join(out_dir, "faults.png")))
    render_png(run, os.path.join(out_dir, "slip.png"), -1, color="neighbour_slip", faults=True, structure=res,
               compress_level=PNG_LEVEL)
    paths.append(os.path.abspath(os.path.join(out_dir, "slip.png")))
    fig = Figure(figsize=(7, 4), layout="constrained")
    plot_throw_history(fig.add_subplot(), res)
    fig.savefig(os.path.join(out_dir, "throw.png"), dpi=110, pil_kwargs={"compress_level": PNG_LEVEL})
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


def _ensemble_section(run: Run, folder: str, out_dir: str, paths: list[str]) -> str:
    """The report's ensemble section: this run's measures beside its ensemble's spread (the ensemble
    written by ``cdem-post ensemble``), its faults with how many members share them, the ensemble's
    picture. Its table and picture are appended to ``paths``."""
    import shutil

    from cdem_post.ensembles import member_standing
    from cdem_post.shared.files import write_csv

    st = member_standing(folder, run.path)
    paths.append(write_csv(st.measures, os.path.join(out_dir, "ensemble_standing.csv")))
    figure = ""
    if st.picture:
        shutil.copyfile(st.picture, os.path.join(out_dir, "ensemble.png"))
        paths.append(os.path.abspath(os.path.join(out_dir, "ensemble.png")))
        figure = ("<figure><img src='ensemble.png' alt='ensemble'><figcaption>Every member's fault traces over the "
                  "fraction of members whose γmax localises there, with the horizons' envelopes</figcaption></figure>")

    def fmt(v):
        return "–" if not np.isfinite(v) else f"{v:,.0f}" if abs(v) >= 100 else f"{v:.2f}"

    rows = "".join(
        f"<tr><td>{html.escape(r.measure)}</td><td>{fmt(r.value)}</td><td>{int(r.n)}</td><td>{fmt(r.mean)} ± "
        f"{fmt(r.sd)}</td><td>[{fmt(r.ci_low)}, {fmt(r.ci_high)}]</td><td>{fmt(r.min)} – {fmt(r.max)}</td>"
        f"<td>{fmt(r.z)}</td></tr>" for r in st.measures.itertuples() if r.n > 0)
    faults = "<p>This run has no fault there.</p>"
    if len(st.faults):
        faults = "<table><tr><th>fault</th><th>ensemble fault</th><th>in members</th><th>kind</th><th>top x (m)</th>" \
                 "<th>dip</th><th>throw (m)</th></tr>" + "".join(
                     f"<tr><td>F{int(r.fault)}</td><td>E{int(r.ensemble_fault)}</td><td>{int(r.members)} of "
                     f"{st.members} ({r.frequency:.0%})</td><td>{html.escape(str(r.sense))}, to "
                     f"{html.escape(str(r.dips_towards))}</td><td>{fmt(r.x_top_m)}</td><td>{fmt(r.dip_deg)}°</td>"
                     f"<td>{fmt(r.throw_m)}</td></tr>" for r in st.faults.itertuples()) + "</table>"
    return f"""<h2>Ensemble</h2>
<p>This run is one of {st.members} members of the ensemble in {html.escape(st.folder)} (set-up
{html.escape(st.setup)}): its measures at increment {st.number} (boundary displacement {fmt(st.displacement_m)} m),
beside the members' mean ± sd, the 95 % bootstrap interval of the mean, the range, and z = (this run − mean) / sd
(docs/ENSEMBLES.md).</p>
{figure}
<table><tr><th>measure</th><th>this run</th><th>N</th><th>mean ± sd</th><th>95 % interval</th><th>range</th>
<th>z</th></tr>{rows}</table>
<h3>This run's faults in the ensemble</h3>{faults}
<p>Table: <a href='ensemble_standing.csv'>ensemble_standing.csv</a></p>"""


def make_report(run: Run, out_dir, animation: bool = True, progress: bool | None = None,
                ensemble: str | None = None) -> list[str]:
    """Write the report's figures and ``index.html`` into ``out_dir``; returns the paths (index last).

    ``ensemble``: a written ensemble (``cdem-post ensemble``'s output) that holds this run; by default
    the run's parent folder's ``ensemble/`` when it holds the run. Its section shows where this run
    stands in the ensemble's spread."""
    from cdem_post.ensembles import find_ensemble_output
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
        render_png(run, path, -1, compress_level=PNG_LEVEL, **kw)
        paths.append(os.path.abspath(path))
        items.append((name, title))
    structure_html = _structure_section(run, out_dir, paths)
    folder = ensemble if ensemble is not None else find_ensemble_output(run.path)
    if folder is not None:
        structure_html += _ensemble_section(run, os.fspath(folder), out_dir, paths)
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
