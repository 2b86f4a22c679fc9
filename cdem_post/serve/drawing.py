"""The drawing of a run in Bokeh that the browser page (:mod:`cdem_post.serve.app`) and the notebook
viewer (:func:`cdem_post.show`) share: one figure per run at true proportions, true-size disks with
hover, the fault layer, the colour bar, the layer legend, and the browser-side callback that keeps
one metre the same number of pixels along x and y."""

from __future__ import annotations

import html

import numpy as np

from cdem_post.render import elements as el
from cdem_post.analysis.quantities import display_values
from cdem_post.render.figure import element_colors
from cdem_post.shared.model import has_weak_interval

COLORS = ("layer", "displacement", "gamma_max", "uplift", "sigma_1", "seismic")
BACKENDS = ("webgl", "canvas")
#: the drawing frame's fraction of padding around the free elements in the first view
FIT_PADDING = 0.03

#: keeps one metre the same number of pixels along x and y: on a new fit request (``view.data.fit``
#: grows) or when the frame's size changes while the view is the fitted one, the ranges are set to
#: contain the free elements' box at equal scale; otherwise y is re-spanned to the x scale. Reset
#: returns to the fit (reset_start / reset_end).
FIT_JS = """
const w = fig.inner_width, h = fig.inner_height;
if (!(w > 0 && h > 0)) { return; }
const v = view.data;
const home = isFinite(v.home_x0[0]) && Math.abs(xr.start - v.home_x0[0]) < 1e-6 * Math.abs(v.home_x1[0] - v.home_x0[0])
             && Math.abs(xr.end - v.home_x1[0]) < 1e-6 * Math.abs(v.home_x1[0] - v.home_x0[0]);
const refit = cb_obj === view || home || v.fitted[0] !== v.fit[0];
if (refit) {
  const pad = v.pad[0];
  const sx = (v.x1[0] - v.x0[0]) * (1 + 2 * pad), sy = (v.y1[0] - v.y0[0]) * (1 + 2 * pad);
  const scale = Math.max(sx / w, sy / h);
  const cx = 0.5 * (v.x0[0] + v.x1[0]), cy = 0.5 * (v.y0[0] + v.y1[0]);
  const x0 = cx - 0.5 * scale * w, x1 = cx + 0.5 * scale * w, y0 = cy - 0.5 * scale * h, y1 = cy + 0.5 * scale * h;
  xr.setv({start: x0, end: x1, reset_start: x0, reset_end: x1});
  yr.setv({start: y0, end: y1, reset_start: y0, reset_end: y1});
  v.home_x0 = [x0]; v.home_x1 = [x1]; v.fitted = [v.fit[0]];
} else {
  const scale = (xr.end - xr.start) / w, cy = 0.5 * (yr.start + yr.end);
  yr.setv({start: cy - 0.5 * scale * h, end: cy + 0.5 * scale * h});
}
"""


def rgba_uint32(rgba: np.ndarray) -> np.ndarray:
    """RGBA floats (n, 4) in 0..1 → Bokeh's packed 0xRRGGBBAA colours (sent as one binary array)."""
    c = np.clip(np.round(np.asarray(rgba) * 255), 0, 255).astype(np.uint32)
    return (c[:, 0] << 24) | (c[:, 1] << 16) | (c[:, 2] << 8) | c[:, 3]


def element_data(run, index: int, color: str, reference: str, norm=None) -> dict[str, np.ndarray]:
    """Columns of one increment for the page: present elements' x, y, radius (m), colour, and for the
    hover their row, layer and coloured value (the layer number when coloured by layer).

    float32 for drawing (a millimetre at 50 km) halves what goes over the websocket."""
    inc = run[index]
    rgba, _, _ = element_colors(run, inc, color, reference, norm)
    keep = inc.present
    value = inc.layer if color == "layer" else display_values(run, index, color, reference)
    return {"x": np.asarray(inc.x[keep], np.float32), "y": np.asarray(inc.y[keep], np.float32),
            "r": np.asarray(inc.radius[keep], np.float32), "color": rgba_uint32(rgba[keep]),
            "row": np.flatnonzero(keep).astype(np.int32), "layer": np.asarray(inc.layer[keep], np.int32),
            "value": np.asarray(np.asarray(value, dtype=float)[keep], np.float32)}


def free_box(inc) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1) of the free elements' disks (m): what the first view fits."""
    m = inc.present & ~inc.is_wall
    if not m.any():
        m = inc.present
    x, y, r = inc.x[m], inc.y[m], inc.radius[m]
    return float(np.min(x - r)), float(np.max(x + r)), float(np.min(y - r)), float(np.max(y + r))


def fault_data(run, index: int) -> tuple[dict, dict]:
    """(traces, labels): the measured faults of one increment as Bokeh multi-line columns (xs, ys,
    colour: cyan active, grey inactive) and label columns (x, y, text) at their tops."""
    from cdem_post.analysis.structures import structure
    from cdem_post.render.structures import FAULT_COLOR, INACTIVE_COLOR, fault_label

    faults = structure(run, index).faults
    xs, ys, colors, lx, ly, text = [], [], [], [], [], []
    hover = {key: [] for key in FAULT_HOVER}
    for _, f in faults.iterrows():
        xy = np.asarray(f["geometry"].coords)
        xs.append(xy[:, 0])
        ys.append(xy[:, 1])
        colors.append(FAULT_COLOR if f["active"] else INACTIVE_COLOR)
        lx.append(float(xy[0, 0]))
        ly.append(float(xy[0, 1]))
        text.append(fault_label(f))
        for key, value in fault_hover(f).items():
            hover[key].append(value)
    return {"xs": xs, "ys": ys, "color": colors, **hover}, {"x": lx, "y": ly, "text": text}


#: the fault layer's hover: what each fault's measures and their spreads read
FAULT_HOVER = ("fault", "dip", "sense", "throw", "heave")


def fault_hover(f) -> dict[str, str]:
    """One fault row's hover texts: 'F3', '62.1 ± 1.4° to +x', 'normal (down to +x)', '410 ± 12 m'."""
    def pm(value, sd, unit, digits=0):
        if not np.isfinite(value):
            return "-"
        spread = f" ± {sd:,.{digits}f}" if np.isfinite(sd) else ""
        return f"{value:,.{digits}f}{spread}{unit}"

    return {"fault": f"F{int(f['fault'])}", "dip": pm(f["dip_deg"], f["dip_sd_deg"], "°", 1) + f" to {f['dips_towards']}",
            "sense": f"{f['sense']} (down to {f['down_to']})", "throw": pm(f["throw_m"], f["throw_sd_m"], " m"),
            "heave": pm(f["heave_m"], f["heave_sd_m"], " m")}


def palette(cmap_name: str, n: int = 256) -> list[str]:
    """A matplotlib colour map as Bokeh's list of hex colours."""
    import matplotlib
    import matplotlib.colors as mcolors

    cmap = matplotlib.colormaps[cmap_name]
    return [mcolors.to_hex(cmap(k / (n - 1))) for k in range(n)]


def layer_legend(params: dict, runs) -> str:
    """HTML legend of cdem's layer colours (the bands, growth sequences, weak interval, walls)."""
    def swatch(rgba, text, alpha=1.0):
        r, g, b = (int(round(255 * c)) for c in rgba[:3])
        return (f"<span style='display:inline-block;margin-right:14px'><span style='display:inline-block;width:14px;"
                f"height:14px;background:rgba({r},{g},{b},{alpha});border:1px solid #555;vertical-align:middle'>"
                f"</span> {html.escape(text)}</span>")

    items = [swatch(el.YELLOW, "pre-growth layers 1–2, 5–6, … (2 per band)"),
             swatch(el.RED, "layers 3–4, 7–8, …")]
    layers = np.concatenate([r[-1].layer for r in runs]) if runs else np.zeros(0, int)
    if (layers > el.PREGROWTH_LAYERS).any():
        items += [swatch(el.GROWTH_LOWER[0], "growth strata, lower sequence"),
                  swatch(el.GROWTH_UPPER[0], "upper sequence")]
    if has_weak_interval(params.get("weak_interval", "none")):
        items.append(swatch(el.YELLOW, f"weak interval ({params.get('weak_interval')}, translucent)", 0.45))
    items.append(swatch(el.WALL, "walls (layer ≤ 0)"))
    return "<div style='font-size:12px'><b>layers</b>: " + "".join(items) + "</div>"




def view_source(name: str = "view"):
    """The source of the free elements' box that the first view fits (:data:`FIT_JS`)."""
    from bokeh.models import ColumnDataSource

    return ColumnDataSource({"x0": [0.0], "x1": [1.0], "y0": [0.0], "y1": [1.0], "pad": [FIT_PADDING], "fit": [0],
                             "fitted": [-1], "home_x0": [np.nan], "home_x1": [np.nan]}, name=name)


def fit_data(view, boxes) -> dict:
    """The view source's data asking for a fit of the union of ``boxes`` ((x0, x1, y0, y1) each, m)."""
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 4)
    return {"x0": [float(boxes[:, 0].min())], "x1": [float(boxes[:, 1].max())], "y0": [float(boxes[:, 2].min())],
            "y1": [float(boxes[:, 3].max())], "pad": [FIT_PADDING], "fit": [int(view.data["fit"][0]) + 1],
            "fitted": list(view.data["fitted"]), "home_x0": [np.nan], "home_x1": [np.nan]}


def keep_scale(fig, x_range, y_range, view) -> None:
    """Attach :data:`FIT_JS` to ``fig`` (whose frame every panel shares) and to the view source."""
    from bokeh.models import CustomJS

    fit = CustomJS(args={"fig": fig, "xr": x_range, "yr": y_range, "view": view}, code=FIT_JS)
    fig.js_on_change("inner_width", fit)
    fig.js_on_change("inner_height", fit)
    view.js_on_change("data", fit)


def empty_elements(name: str | None = None):
    from bokeh.models import ColumnDataSource

    return ColumnDataSource({"x": [], "y": [], "r": [], "color": np.zeros(0, np.uint32), "row": [], "layer": [],
                             "value": []}, name=name)


def empty_faults(k: int | None = None):
    """(traces, labels) sources of a panel's fault layer."""
    from bokeh.models import ColumnDataSource

    return (ColumnDataSource({"xs": [], "ys": [], "color": [], **{key: [] for key in FAULT_HOVER}},
                             name=None if k is None else f"faults-{k}"),
            ColumnDataSource({"x": [], "y": [], "text": []}, name=None if k is None else f"fault-labels-{k}"))


def drawing_figure(x_range, y_range, elements, faults, mapper, backend: str = "webgl", name: str | None = None,
                   colorbar_name: str | None = None, height: int = 480):
    """(figure, colour bar): a run's drawing — true-size disks of ``elements`` (element_data's
    columns) with a hover of row, layer, radius and value, the fault layer (``faults``: traces and
    labels), and a colour bar of ``mapper`` (hidden until a quantity colours the disks)."""
    from bokeh.models import BoxZoomTool, ColorBar, HoverTool
    from bokeh.plotting import figure

    fig = figure(x_range=x_range, y_range=y_range, output_backend=backend, sizing_mode="stretch_width", height=height,
                 min_width=300, name=name, tools="pan,wheel_zoom,reset,save", active_scroll="wheel_zoom",
                 x_axis_label="x (m)", y_axis_label="y (m)")
    fig.add_tools(BoxZoomTool(match_aspect=True))
    disks = fig.circle(x="x", y="y", radius="r", fill_color="color", line_color=None, source=elements)
    fig.add_tools(HoverTool(renderers=[disks], tooltips=[("row", "@row"), ("layer", "@layer"),
                                                          ("radius", "@r{0.0} m"), ("value", "@value{0.000}")]))
    traces, labels = faults
    casing = fig.multi_line(xs="xs", ys="ys", line_color="black", line_width=5, source=traces)
    fig.multi_line(xs="xs", ys="ys", line_color="color", line_width=3, source=traces)
    fig.add_tools(HoverTool(renderers=[casing], line_policy="interp",
                            tooltips=[(key, f"@{key}") for key in FAULT_HOVER]))
    fig.text(x="x", y="y", text="text", source=labels, text_font_size="9pt", x_offset=4, y_offset=-6,
             background_fill_color="white", background_fill_alpha=0.8)
    bar = ColorBar(color_mapper=mapper, title="", name=colorbar_name, width=14, visible=False)
    fig.add_layout(bar, "right")
    return fig, bar
