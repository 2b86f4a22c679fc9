"""The page of ``cdem-post serve``: a Bokeh document per browser session.

Why Bokeh: its server keeps a Python document in sync with the browser over a websocket, so the run
list, the slider and the Stop button are Python callbacks on the same objects the rest of the
toolkit uses, and its WebGL canvas draws tens of thousands of circles with radii in data units
(true size under zoom) — no hand-written JavaScript.

Layout: a table of the served runs (status, increments, elements, displacement, increments per
minute, ETA, error) — select one run to view it, several to compare them side by side (one figure
each, linked pan/zoom, one slider linked by increment or by displacement); the colour choice
(cdem's layer bands, displacement, γmax, uplift, σ1; total or incremental); slider, play/pause,
rewind; a counter; a "faults" toggle that draws the measured fault traces (cdem-post structure),
labelled with identity, dip and throw; a Stop button for a running run (it writes the engine's stop request). The
session follows the newest increment while its slider is at the end; new increments are picked up
from the registry (imported once, by the server's thread) within the poll interval.
"""

from __future__ import annotations

import numpy as np

from cdem_post.render import elements as el
from cdem_post.render.compare import displacements, nearest_increment
from cdem_post.render.figure import element_colors, quantity
from cdem_post.shared.markers import request_stop

COLORS = ("layer", "displacement", "gamma_max", "uplift", "sigma_1")
MAX_PANELS = 4
SESSION_POLL_MS = 1000
PLAY_MS = 350


def rgba_uint32(rgba: np.ndarray) -> np.ndarray:
    """RGBA floats (n, 4) in 0..1 → Bokeh's packed 0xRRGGBBAA colours (sent as one binary array)."""
    c = np.clip(np.round(np.asarray(rgba) * 255), 0, 255).astype(np.uint32)
    return (c[:, 0] << 24) | (c[:, 1] << 16) | (c[:, 2] << 8) | c[:, 3]


def fault_data(run, index: int) -> tuple[dict, dict]:
    """(traces, labels): the measured faults of one increment as Bokeh multi-line columns (xs, ys,
    colour: cyan active, grey inactive) and label columns (x, y, text) at their tops."""
    from cdem_post.analysis.structures import structure
    from cdem_post.render.structures import FAULT_COLOR, INACTIVE_COLOR, fault_label

    faults = structure(run, index).faults
    xs, ys, colors, lx, ly, text = [], [], [], [], [], []
    for _, f in faults.iterrows():
        xy = np.asarray(f["geometry"].coords)
        xs.append(xy[:, 0])
        ys.append(xy[:, 1])
        colors.append(FAULT_COLOR if f["active"] else INACTIVE_COLOR)
        lx.append(float(xy[0, 0]))
        ly.append(float(xy[0, 1]))
        text.append(fault_label(f))
    return {"xs": xs, "ys": ys, "color": colors}, {"x": lx, "y": ly, "text": text}


def element_data(run, index: int, color: str, reference: str, norm=None) -> dict[str, np.ndarray]:
    """Columns of one increment for the page: present elements' x, y, radius (m) and colour.

    float32 for drawing (a millimetre at 50 km) halves what goes over the websocket."""
    inc = run[index]
    rgba, _, _ = element_colors(run, inc, color, reference, norm)
    keep = inc.present
    return {"x": np.asarray(inc.x[keep], np.float32), "y": np.asarray(inc.y[keep], np.float32),
            "r": np.asarray(inc.radius[keep], np.float32), "color": rgba_uint32(rgba[keep])}


BACKENDS = ("webgl", "canvas")


def make_document(doc, registry, backend: str = "webgl") -> None:
    """Build one session's page (module docstring) on ``doc``; ``backend`` draws with WebGL (fast with a
    GPU) or the 2-D canvas (faster where the browser has only software GL, as a headless one)."""
    from bokeh.layouts import column, row
    from bokeh.models import (Button, ColumnDataSource, DataTable, Div, NumberFormatter, RadioButtonGroup, Range1d,
                              Select, Slider, TableColumn, Toggle)
    from bokeh.plotting import figure

    table_src = ColumnDataSource(_table_data(registry.snapshot()), name="runs")
    table = DataTable(source=table_src, name="run-table", width=760, height=170, index_position=None,
                      selectable=True, columns=[
                          TableColumn(field="name", title="run"), TableColumn(field="status", title="status"),
                          TableColumn(field="increments", title="increments"),
                          TableColumn(field="elements_last", title="elements"),
                          TableColumn(field="displacement_last", title="displacement",
                                      formatter=NumberFormatter(format="0,0.[000]")),
                          TableColumn(field="per_min", title="inc/min", formatter=NumberFormatter(format="0.[0]")),
                          TableColumn(field="eta", title="ETA"), TableColumn(field="error", title="error")])
    color = Select(title="colour by", value="layer", options=list(COLORS), width=140)
    reference = RadioButtonGroup(labels=["total", "incremental"], active=0, width=170)
    link = RadioButtonGroup(labels=["link by increment", "link by displacement"], active=1, width=280)
    slider = Slider(start=0, end=1, value=1, step=1, title="increment", width=560, name="slider")
    play = Toggle(label="play", width=80, name="play")
    rewind = Button(label="rewind", width=90, name="rewind")
    stop = Button(label="stop run", button_type="danger", width=100, name="stop", disabled=True)
    show_faults = Toggle(label="faults", width=80, name="faults")
    counter = Div(text="", width=760, name="counter")
    message = Div(text="", width=760, name="message")
    x_range, y_range = Range1d(0, 1), Range1d(0, 1)
    panels = row(name="panels")
    # one source per panel slot for the whole session: rebuilding the panels keeps their names unique
    pool = [ColumnDataSource({"x": [], "y": [], "r": [], "color": np.zeros(0, np.uint32)}, name=f"elements-{k}")
            for k in range(MAX_PANELS)]
    fault_pool = [(ColumnDataSource({"xs": [], "ys": [], "color": []}, name=f"faults-{k}"),
                   ColumnDataSource({"x": [], "y": [], "text": []}, name=f"fault-labels-{k}")) for k in range(MAX_PANELS)]
    fault_cache: dict = {}
    state = {"names": [], "versions": {}, "sources": [], "follow": True, "ranged": False}

    def selected_names() -> list[str]:
        """The selected runs that have increments; with none selected, the first run that has."""
        listed = table_src.data["name"]
        idx = table_src.selected.indices or [i for i, k in enumerate(table_src.data["increments"]) if k > 0][:1]
        names = [listed[i] for i in idx if i < len(listed)]
        return [n for n in names if registry.run_of(n) is not None and registry.row(n).increments > 0][:MAX_PANELS]

    def frames_for(runs):
        """For the slider's value, the increment shown of each run (linked by increment or displacement)."""
        counts = [registry.row(n).increments for n in state["names"]]
        clock = int(np.argmax(counts))
        k = min(int(slider.value), counts[clock] - 1)
        if link.active == 0 or len(runs) == 1:
            return [min(k, c - 1) for c in counts]
        target = runs[clock][k].displacement
        return [nearest_increment(displacements(r, c), target, k) for r, c in zip(runs, counts)]

    def build_panels() -> None:
        names = selected_names()
        state["names"] = names
        state["sources"] = []
        figs = []
        for k, name in enumerate(names):
            src = pool[k]
            fig = figure(title=name, x_range=x_range, y_range=y_range, match_aspect=True, output_backend=backend,
                         width=900 if len(names) == 1 else max(320, 1200 // len(names)), height=480,
                         tools="pan,wheel_zoom,box_zoom,reset,save", active_scroll="wheel_zoom",
                         x_axis_label="x (m)", y_axis_label="y (m)" if k == 0 else None)
            fig.circle(x="x", y="y", radius="r", fill_color="color", line_color=None, source=src)
            traces, labels = fault_pool[k]
            fig.multi_line(xs="xs", ys="ys", line_color="black", line_width=5, source=traces)
            fig.multi_line(xs="xs", ys="ys", line_color="color", line_width=3, source=traces)
            fig.text(x="x", y="y", text="text", source=labels, text_font_size="9pt", x_offset=4, y_offset=-6,
                     background_fill_color="white", background_fill_alpha=0.8)
            state["sources"].append(src)
            figs.append(fig)
        panels.children = figs
        state["ranged"] = False
        refresh_slider(jump_to_end=True)

    def refresh_slider(jump_to_end: bool = False) -> None:
        if not state["names"]:
            counter.text = "no run with increments yet"
            return
        n = max(registry.row(nm).increments for nm in state["names"])
        slider.end = max(n - 1, 1)
        slider.disabled = n < 2
        if jump_to_end or state["follow"]:
            if slider.value != n - 1:
                slider.value = n - 1  # redraw() runs through the slider's callback
                return
        redraw()

    def redraw() -> None:
        runs = [registry.run_of(n) for n in state["names"]]
        if not runs or any(r is None for r in runs):
            return
        frames = frames_for(runs)
        ref = "total" if reference.active == 0 else "incremental"
        norm = None
        if color.value != "layer" and len(runs) > 1:  # one colour normalisation across compared runs
            values = np.concatenate([quantity(r, i, ref, color.value) for r, i in zip(runs, frames)])
            _, norm = el.quantity_norm(color.value, values)
        texts = []
        try:
            for src, r, i in zip(state["sources"], runs, frames):
                new = element_data(r, i, color.value, ref, norm)
                old = src.data
                same = len(old["x"]) == len(new["x"]) and all(
                    np.array_equal(np.asarray(old[c]), new[c]) for c in ("r", "color"))
                if same:  # only positions changed (a new increment, layer colours): send x and y alone
                    src.data.update(x=new["x"], y=new["y"])
                else:
                    src.data = new
                texts.append(el.counter_text(r[i], r.parameters) + f"  ·  {src.data['x'].size:,} elements drawn")
            for (traces, labels), name, r, i in zip(fault_pool, state["names"], runs, frames):
                if show_faults.active:
                    key = (name, registry.row(name).version, i)
                    if key not in fault_cache:
                        if len(fault_cache) > 64:
                            fault_cache.clear()
                        fault_cache[key] = fault_data(r, i)
                    traces.data, labels.data = fault_cache[key]
                elif traces.data["xs"]:
                    traces.data, labels.data = {"xs": [], "ys": [], "color": []}, {"x": [], "y": [], "text": []}
            message.text = ""
        except Exception as exc:  # a quantity that cannot be computed (no stress columns, ...)
            message.text = f"<b>cannot draw {color.value}:</b> {exc}"
            return
        counter.text = "<br>".join(f"<b>{n}</b>: {t}" for n, t in zip(state["names"], texts))
        if not state["ranged"]:
            xs = np.concatenate([s.data["x"] for s in state["sources"]])
            ys = np.concatenate([s.data["y"] for s in state["sources"]])
            rs = np.concatenate([s.data["r"] for s in state["sources"]])
            if xs.size:
                pad = 0.03 * float(max(np.ptp(xs), np.ptp(ys))) + float(rs.max())
                x_range.start, x_range.end = float((xs - rs).min() - pad), float((xs + rs).max() + pad)
                y_range.start, y_range.end = float((ys - rs).min() - pad), float((ys + rs).max() + pad)
                state["ranged"] = True
        main = registry.row(state["names"][0])
        stop.disabled = main is None or main.status != "running"

    def on_slider(attr, old, new) -> None:
        state["follow"] = int(new) >= int(slider.end)
        redraw()

    def on_play() -> None:
        if not play.active or not state["names"]:
            return
        if slider.value >= slider.end:
            play.active = False
            return
        slider.value = slider.value + 1

    def on_rewind() -> None:
        play.active = False
        slider.value = 0

    def on_stop() -> None:
        main = registry.row(state["names"][0]) if state["names"] else None
        if main is None or main.status != "running":
            message.text = "the selected run is not running"
            return
        request_stop(main.path, "requested from cdem-post serve")
        message.text = f"stop requested for <b>{main.name}</b>: the engine writes its state and stops"
        stop.disabled = True

    def poll() -> None:
        rows = registry.snapshot()
        key = tuple((r.name, r.status, r.increments, r.elements_last, r.displacement_last, r.error,
                     None if r.eta_s is None else int(r.eta_s)) for r in rows)
        if key != state.get("table_key"):
            state["table_key"] = key
            listed = table_src.data["name"]
            selected = [listed[i] for i in table_src.selected.indices if i < len(listed)]
            table_src.data = _table_data(rows)
            # the selection follows its runs by name (rows come and go: a deleted run, an empty folder)
            table_src.selected.indices = [k for k, r in enumerate(rows) if r.name in selected]
        versions = {r.name: r.version for r in rows}
        changed = any(versions.get(n) != state["versions"].get(n) for n in state["names"])
        state["versions"] = versions
        if not state["names"] and any(r.increments for r in rows):
            build_panels()
        elif changed:
            refresh_slider()

    slider.on_change("value", on_slider)
    rewind.on_click(on_rewind)
    stop.on_click(on_stop)
    color.on_change("value", lambda attr, old, new: redraw())
    reference.on_change("active", lambda attr, old, new: redraw())
    link.on_change("active", lambda attr, old, new: redraw())
    show_faults.on_change("active", lambda attr, old, new: redraw())
    table_src.selected.on_change("indices", lambda attr, old, new: build_panels())
    doc.add_periodic_callback(poll, SESSION_POLL_MS)
    # and at once when the registry imports something (the callback runs on this document's loop)
    def wake() -> None:
        doc.add_next_tick_callback(poll)

    registry.subscribe(wake)
    doc.on_session_destroyed(lambda ctx: registry.unsubscribe(wake))
    doc.add_periodic_callback(on_play, PLAY_MS)
    controls = row(color, reference, link, show_faults)
    player = row(rewind, play, slider, stop)
    doc.add_root(column(Div(text="<h3 style='margin:4px 0'>cdem-post serve</h3>"), table, controls, player, counter,
                        message, panels))
    doc.title = "cdem-post serve"
    state["versions"] = {r.name: r.version for r in registry.snapshot()}
    build_panels()


def _eta(seconds) -> str:
    if seconds is None:
        return ""
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}"


def _table_data(rows) -> dict[str, list]:
    return {"name": [r.name for r in rows], "status": [r.status for r in rows],
            "increments": [r.increments for r in rows], "elements_last": [r.elements_last for r in rows],
            "displacement_last": [np.nan if r.displacement_last is None else r.displacement_last for r in rows],
            "per_min": [np.nan if r.increments_per_minute is None else r.increments_per_minute for r in rows],
            "eta": [_eta(r.eta_s) for r in rows], "error": [r.error or "" for r in rows]}
