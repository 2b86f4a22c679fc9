"""Runs in Jupyter: rich displays of a Run and an Increment, and :func:`show`, an interactive viewer
drawn inline with the browser page's own drawing code (:mod:`cdem_post.serve.drawing`).

- ``run`` (a :class:`~cdem_post.run.Run`) as the last line of a cell shows a summary table and a
  thumbnail of its last increment; ``run[i]`` shows that increment's.
- ``cdem_post.show(run)`` (or ``show(run_a, run_b)``) draws the runs side by side at true
  proportions with a slider over their increments, a colour-by choice with a colour bar (or the
  layer legend), zoom, pan, hover and Bokeh's save tool. No server runs: the chosen increments' data
  travel with the page (at most ``max_increments`` of each run, evenly chosen, the last among them),
  and BokehJS is embedded, so it works offline on a cluster node's notebook too.
"""

from __future__ import annotations

import base64
import html
import io
import os
from dataclasses import dataclass

import numpy as np

#: what the viewer colours by unless told
SHOW_COLORS = ("layer", "gamma_max", "displacement", "uplift")


def thumbnail_png(inc, parameters: dict | None = None, width_in: float = 4.0, dpi: int = 80) -> bytes:
    """A small PNG of an increment coloured by layer (true size, equal aspect)."""
    from matplotlib.figure import Figure

    from cdem_post.render import elements as el

    m = inc.present & ~inc.is_wall
    m = m if m.any() else inc.present
    w = float(np.ptp(inc.x[m])) or 1.0
    h = float(np.ptp(inc.y[m])) or 1.0
    fig = Figure(figsize=(width_in, max(1.2, min(width_in * h / w + 0.3, 4.0))))
    ax = fig.add_axes((0.01, 0.01, 0.98, 0.98))
    el.draw_elements(ax, inc, el.layer_colors(inc, parameters or {}))
    el.frame_limits(ax, inc)
    ax.set_axis_off()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def _table(rows) -> str:
    return "<table>" + "".join(f"<tr><th style='text-align:left;padding-right:1em'>{html.escape(str(k))}</th>"
                               f"<td style='text-align:left'>{html.escape(str(v))}</td></tr>" for k, v in rows) + "</table>"


def _image(png: bytes, alt: str) -> str:
    return (f"<img alt='{html.escape(alt)}' style='max-width:420px' "
            f"src='data:image/png;base64,{base64.b64encode(png).decode()}'>")


def run_html(run) -> str:
    """The rich display of a run: a summary table and a thumbnail of its last increment."""
    if len(run) == 0:
        return f"<b>Run</b> {html.escape(run.path)}: no increments yet"
    first, last = run[0], run[-1]
    params = run.parameters
    rows = [("run", run.path), ("format", run.format), ("increments", f"{len(run)} (numbers {run.numbers[0]} to "
                                                                      f"{run.numbers[-1]})"),
            ("elements", f"{int(first.present.sum()):,} at the first, {int(last.present.sum()):,} at the last "
                         f"({int((last.present & ~last.is_wall).sum()):,} free)"),
            ("columns", " ".join(last.columns)), ("equilibration increment", run.equilibration_increment)]
    if last.displacement is not None:
        rows.append(("last displacement", f"{last.displacement:,.4g}"))
    for key in ("boundary", "material", "width_m", "height_m", "max_radius_m"):
        if key in params:
            rows.append((key, params[key]))
    return (f"<div style='display:flex;gap:1.5em;align-items:flex-start'><div>{_table(rows)}</div>"
            f"<div>{_image(thumbnail_png(last, params), 'the last increment')}"
            f"<div style='font-size:smaller'>increment {last.number} (the last), by layer</div></div></div>")


def increment_html(inc, parameters: dict | None = None) -> str:
    """The rich display of an increment: its metadata and a thumbnail."""
    rows = [("increment", f"{inc.index} (number {inc.number})"), ("source", inc.source),
            ("elements", f"{len(inc):,} rows, {int(inc.present.sum()):,} present, {int(inc.is_wall.sum()):,} walls"),
            ("columns", " ".join(inc.columns)), ("step", inc.step), ("time (s)", inc.time),
            ("displacement", inc.displacement)]
    return (f"<div style='display:flex;gap:1.5em;align-items:flex-start'><div>{_table(rows)}</div>"
            f"<div>{_image(thumbnail_png(inc, parameters), 'the increment')}</div></div>")


@dataclass
class Viewer:
    """What :func:`show` made: the Bokeh ``layout`` (drawn inline by Jupyter through its HTML), the
    ``sources`` drawn now (one per run), ``shapes[run]``: the chosen increments' positions, radii, rows
    and layers, and ``frames[run][colour]``: their colours and values."""

    layout: object
    sources: list
    shapes: list
    frames: list

    def html(self) -> str:
        """The viewer as a standalone HTML page (BokehJS embedded: works offline)."""
        from bokeh.embed import file_html
        from bokeh.resources import INLINE

        return file_html(self.layout, INLINE, "cdem-post viewer")

    def _repr_html_(self) -> str:
        # an iframe keeps BokehJS and the page's scripts to themselves, once per viewer
        page = html.escape(self.html(), quote=True)
        height = 200 + max((getattr(c, "height", 400) or 400 for c in _drawings(self.layout)), default=400)
        return f"<iframe srcdoc=\"{page}\" style='width:100%;height:{height}px;border:none'></iframe>"

    def save(self, path) -> str:
        """Write the viewer as an HTML file; returns its path."""
        from cdem_post.shared.files import atomic_write

        atomic_write(path, self.html())
        return str(path)


def _drawings(layout):
    """The drawing figures of a viewer's layout (at any depth)."""
    out = []
    for c in getattr(layout, "children", []):
        if (getattr(c, "name", "") or "").startswith("drawing-"):
            out.append(c)
        out += _drawings(c)
    return out


def _picks(run, max_increments: int) -> list[int]:
    first = run.equilibration_increment or 0
    if len(run) - first <= max_increments:
        return list(range(first, len(run))) if first < len(run) else [len(run) - 1]
    return sorted(set(np.linspace(first, len(run) - 1, max_increments).round().astype(int).tolist()))


def show(*runs, colors=SHOW_COLORS, reference="total", max_increments: int = 20, backend: str = "canvas") -> Viewer:
    """An interactive viewer of one or more runs, inline in Jupyter (module docstring).

    Parameters
    ----------
    runs : Run
        One or more runs (side by side, linked zoom and slider, one colour range per quantity).
    colors : tuple of str
        What the colour-by choice offers ("layer" and quantities of :data:`cdem_post.render.figure.COLOR_CHOICES`);
        those a run cannot give (σ1 without stress columns) are left out.
    reference : "total", "incremental" or an index
        Reference of the quantities.
    max_increments : int
        At most this many increments of each run go into the page (evenly chosen; the last always).
    backend : "canvas" or "webgl"

    Returns
    -------
    Viewer
        Displayed by Jupyter; ``.layout`` is the Bokeh layout, ``.save(path)`` writes it as HTML.
    """
    from bokeh.layouts import column, row
    from bokeh.models import ColumnDataSource, CustomJS, Div, LinearColorMapper, Range1d, Select, Slider

    from cdem_post.errors import CdemInputError
    from cdem_post.render import elements as el
    from cdem_post.analysis.quantities import QUANTITIES, display_values, label
    from cdem_post.serve.drawing import (drawing_figure, element_data, empty_faults, fit_data, free_box, keep_scale,
                                         layer_legend, palette, view_source)

    if not runs:
        raise CdemInputError("show() needs at least one run")
    if any(len(r) == 0 for r in runs):
        raise CdemInputError("a run to show has no increments")
    picks = [_picks(r, max_increments) for r in runs]
    usable = []
    for name in colors:
        if name == "layer":
            usable.append(name)
            continue
        try:
            values = np.concatenate([display_values(r, i, name, reference) for r, p in zip(runs, picks) for i in p])
        except CdemInputError:
            continue  # e.g. sigma_1 of a run without stress columns
        usable.append((name, values))
    names = [u if isinstance(u, str) else u[0] for u in usable]
    norms = {u[0]: el.quantity_norm(u[0], u[1]) for u in usable if not isinstance(u, str)}
    # per run: the positions of each chosen increment, and per colouring its colours and values (positions
    # are not sent once per colouring)
    frames, shapes = [], []
    for r, p in zip(runs, picks):
        per, pos = {}, []
        for name in names:
            norm = norms[name][1] if name in norms else None
            cols = [element_data(r, i, name, reference, norm) for i in p]
            per[name] = [ColumnDataSource({"color": d["color"], "value": d["value"]}) for d in cols]
            if not pos:
                pos = [ColumnDataSource({c: d[c] for c in ("x", "y", "r", "row", "layer")}) for d in cols]
        frames.append(per)
        shapes.append(pos)
    start = names[0]
    mapper = LinearColorMapper(palette=palette("viridis"), low=0, high=1)
    x_range, y_range = Range1d(0, 1), Range1d(0, 1)
    view = view_source(name=None)
    view.data = fit_data(view, [free_box(r[picks[k][-1]]) for k, r in enumerate(runs)])
    x_range.update(start=view.data["x0"][0], end=view.data["x1"][0])
    y_range.update(start=view.data["y0"][0], end=view.data["y1"][0])
    figures, bars, sources = [], [], []
    for k, r in enumerate(runs):
        src = ColumnDataSource({**shapes[k][-1].data, **frames[k][start][-1].data})
        fig, bar = drawing_figure(x_range, y_range, src, empty_faults(), mapper, backend, f"drawing-{k}",
                                  height=int(np.clip(900 / len(runs) * (view.data["y1"][0] - view.data["y0"][0])
                                                     / max(view.data["x1"][0] - view.data["x0"][0], 1e-9) + 90, 260, 560)))
        fig.title.text = os.path.basename(os.path.normpath(r.path)) or r.path
        figures.append(fig)
        bars.append(bar)
        sources.append(src)
    keep_scale(figures[0], x_range, y_range, view)
    n = max(len(p) for p in picks)
    counters = [[f"increment {r[i].number}" + ("" if r[i].displacement is None else f" · displacement "
                                               f"{r[i].displacement:,.4g}") for i in p] for r, p in zip(runs, picks)]
    keys = {name: {"low": float(norms[name][1].vmin), "high": float(norms[name][1].vmax),
                   "palette": palette(QUANTITIES[name].cmap), "title": f"{label(name)}, {reference}"} for name in norms}
    legend = Div(text=layer_legend(runs[0].parameters, list(runs)) if start == "layer" else "")
    legend_html = layer_legend(runs[0].parameters, list(runs))
    counter = Div(text="<br>".join(c[-1] for c in counters))
    slider = Slider(start=0, end=max(n - 1, 1), value=n - 1, step=1, title="increment", disabled=n < 2)
    select = Select(title="colour by", value=start, options=names, width=160)
    update = CustomJS(args={"slider": slider, "select": select, "sources": sources, "frames": frames,
                            "shapes": shapes, "bars": bars,
                            "mapper": mapper, "keys": keys, "counter": counter, "counters": counters,
                            "legend": legend, "legend_html": legend_html, "n": n}, code="""
const c = select.value;
const texts = [];
for (let k = 0; k < sources.length; k++) {
  const fr = frames[k][c];
  const i = Math.min(Math.round(slider.value * (fr.length - 1) / Math.max(n - 1, 1)), fr.length - 1);
  sources[k].data = Object.assign({}, shapes[k][i].data, fr[i].data);
  texts.push(counters[k][i]);
}
counter.text = texts.join('<br>');
const key = keys[c];
if (key) {
  mapper.setv({low: key.low, high: key.high, palette: key.palette});
  for (const b of bars) { b.setv({title: key.title, visible: true}); }
  legend.text = '';
} else {
  for (const b of bars) { b.visible = false; }
  legend.text = legend_html;
}
""")
    slider.js_on_change("value", update)
    select.js_on_change("value", update)
    if start in keys:
        mapper.update(low=keys[start]["low"], high=keys[start]["high"], palette=keys[start]["palette"])
        for b in bars:
            b.update(title=keys[start]["title"], visible=True)
    layout = column(row(select, slider), counter, legend, row(*figures, sizing_mode="stretch_width"),
                    sizing_mode="stretch_width")
    return Viewer(layout=layout, sources=sources, shapes=shapes, frames=frames)
