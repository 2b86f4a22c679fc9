"""One increment as a figure: the Results view of cdem in matplotlib (BRIEF §5)."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from cdem_post.analysis.displacement import displacement, resolve_index
from cdem_post.analysis.quantities import COLOR_QUANTITIES, display_values, label
from cdem_post.errors import CdemInputError
from cdem_post.render import elements as el
from cdem_post.run import Run

#: --color choices: "layer" or a per-element quantity (:mod:`cdem_post.analysis.quantities`)
COLOR_CHOICES = ("layer", *COLOR_QUANTITIES)


@dataclass
class Scene:
    """What one call of :func:`draw_increment` drew (for updating frames)."""

    elements: object
    colorbar_mappable: object | None
    overlays: list
    counter: object


def element_colors(run: Run, inc, color: str = "layer", reference="total", norm=None, band_layers: int = 2,
                   highlight=None):
    """(rgba, cmap, norm): one colour per element of increment ``inc`` of ``run``, by cdem's layer bands
    (cmap and norm None) or by a quantity of :data:`COLOR_CHOICES` through its colour map (``norm``
    given, or fitted to the values)."""
    if color == "layer":
        return el.layer_colors(inc, run.parameters, band_layers, highlight), None, None
    if color not in COLOR_CHOICES:
        raise CdemInputError(f"--color {color!r}: expected one of {', '.join(COLOR_CHOICES)}")
    values = display_values(run, inc.index, color, reference)
    cmap, auto = el.quantity_norm(color, values)
    norm = norm or auto
    return el.value_colors(inc, values, cmap, norm), cmap, norm


def draw_increment(ax, run: Run, current=-1, color: str = "layer", reference="total", vectors: bool = False,
                   extension_axes: bool = False, stress_axes: bool = False, highlight=None, band_layers: int = 2,
                   norm=None, with_scale_bar: bool = True, faults: bool = False, horizons: bool = False,
                   structure=None) -> Scene:
    """Draw increment ``current`` of ``run`` on ``ax`` (elements, overlays, counter, scale bar).

    Parameters
    ----------
    color : "layer" or a quantity of :data:`COLOR_CHOICES`
    reference : reference for displacement/strain/uplift ("total", "incremental" or an index)
    vectors, extension_axes, stress_axes : overlays (displacement vectors at true length; s1 axes
        of the strain; σ1 axes of the stress)
    faults, horizons : the measured structures (:func:`cdem_post.analysis.structure`): fault traces
        labelled with identity, dip and throw; the horizons and their pieces
    structure : a :class:`~cdem_post.analysis.structures.Structure` that holds this increment, to draw
        instead of measuring it again
    norm : a fixed colour normalisation (animations keep one for all frames)
    """
    i = resolve_index(run, current)
    inc = run[i]
    params = run.parameters
    fc, cmap, norm = element_colors(run, inc, color, reference, norm, band_layers, highlight)
    mappable = None
    if cmap is not None:
        import matplotlib.cm as cm

        mappable = cm.ScalarMappable(norm=norm, cmap=cmap)
    coll = el.draw_elements(ax, inc, fc)
    el.frame_limits(ax, inc)
    overlays = []
    if vectors:
        d = displacement(run, i, reference)
        overlays += el.draw_vectors(ax, inc.x, inc.y, d["ux_m"].to_numpy(), d["uy_m"].to_numpy())
    if extension_axes:
        from cdem_post.analysis import strain

        s = strain(run, i, reference)
        ok = s["well_conditioned"].to_numpy()
        length = np.where(ok & (s["s1"] > 0), 2 * inc.radius * np.clip(s["s1"].to_numpy() / 0.5, 0.2, 1.0), np.nan)
        overlays.append(el.draw_axes(ax, inc.x, inc.y, s["s1_angle_deg"].to_numpy(), length))
    if stress_axes:
        from cdem_post.analysis import stress

        st = stress(run, i)
        diff = st["differential_stress_pa"].to_numpy()
        ref = np.nanpercentile(diff, 95) if np.isfinite(diff).any() else 1.0
        length = 2 * inc.radius * np.clip(diff / ref, 0.15, 1.0)
        overlays.append(el.draw_axes(ax, inc.x, inc.y, st["sigma_1_angle_deg"].to_numpy(), length, color="navy"))
    if faults or horizons:
        from cdem_post.analysis.structures import structure as measure
        from cdem_post.render.structures import draw_faults, draw_horizons

        found = (structure or measure(run, i)).at(i)
        if horizons:
            overlays += draw_horizons(ax, found.horizons, color="k" if color == "layer" else "w")
        if faults:
            overlays += draw_faults(ax, found.faults)
    if with_scale_bar:
        overlays.append(el.scale_bar(ax))
    counter = el.draw_counter(ax, el.counter_text(inc, params))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return Scene(elements=coll, colorbar_mappable=mappable, overlays=overlays, counter=counter)


def figure_size(run: Run, index: int, width_in: float = 10.0) -> tuple[float, float]:
    inc = run[index]
    m = inc.present & ~inc.is_wall
    if not m.any():
        m = inc.present
    w = float(np.ptp(inc.x[m])) or 1.0
    h = float(np.ptp(inc.y[m])) or 1.0
    return width_in, max(2.5, min(width_in * h / w * 1.15 + 0.8, 12.0))


def fixed_axes(fig, colorbar: bool = False):
    """(ax, cax): axes at margins fixed in inches (room for tick labels, axis labels and, with
    ``colorbar``, a labelled colour bar at the right; cax None without), so drawing needs no
    layout pass. Live previews and animation frames use it; :func:`render_png` by default lays
    out with matplotlib's constrained layout instead."""
    w, h = fig.get_size_inches()
    left, bottom, top = 0.85, 0.55, 0.45  # top: the scale bar stands above the axes
    right = 1.3 if colorbar else 0.2
    ax = fig.add_axes((left / w, bottom / h, max(1 - (left + right) / w, 0.1), max(1 - (bottom + top) / h, 0.1)))
    cax = fig.add_axes((1 - 1.05 / w, 0.15, 0.12 / w, 0.7)) if colorbar else None
    return ax, cax


def _savefig(fig, path, dpi: int, compress_level: int) -> None:
    png = str(path).lower().endswith(".png")  # other formats (PDF, SVG, JPEG) by matplotlib's own defaults
    fig.savefig(path, dpi=dpi, **({"pil_kwargs": {"compress_level": int(compress_level)}} if png else {}))


class Preview:
    """A live preview: one figure with :func:`fixed_axes`, kept from frame to frame.

    Each :meth:`write` replaces the elements, overlays, counter and colour bar of the previous
    frame and saves the figure, so a frame pays for no layout pass and no new figure, axes or
    ticks; the picture is the one a fresh figure would give. A new figure is made when the model's
    :func:`figure_size` height moves by more than ``resize`` (a fraction) from the kept one.
    """

    def __init__(self, color: str = "layer", reference="total", dpi: int = 120, compress_level: int = 1,
                 resize: float = 0.05, **draw_kw):
        self.color, self.reference, self.dpi, self.compress_level = color, reference, dpi, compress_level
        self.resize, self.draw_kw = resize, draw_kw
        self._fig = self._size = self._scene = None

    def draw(self, run: Run, current=-1, size=None, view=None):
        """Draw increment ``current`` of ``run`` on the kept figure and return the figure. ``size``: the
        figure's size in inches (default the model's :func:`figure_size`); ``view``: an increment whose
        frame the axes show (an animation shows every frame in its last one's)."""
        from matplotlib.figure import Figure

        i = resolve_index(run, current)
        size = size or figure_size(run, i)
        if self._fig is None or abs(size[1] - self._size[1]) > self.resize * self._size[1]:
            self._fig, self._size, self._scene = Figure(figsize=size), size, None
            self._ax, self._cax = fixed_axes(self._fig, colorbar=self.color != "layer")
        elif self._scene is not None:
            old = self._scene
            for artist in (old.elements, old.counter, *old.overlays):
                artist.remove()
            if self._cax is not None:
                self._cax.clear()
        self._scene = draw_increment(self._ax, run, i, self.color, self.reference, **self.draw_kw)
        if view is not None:
            el.frame_limits(self._ax, view, pad_m=0.0)
        if self._scene.colorbar_mappable is not None:
            self._fig.colorbar(self._scene.colorbar_mappable, cax=self._cax, label=label(self.color))
        self._fig.set_dpi(self.dpi)
        return self._fig

    def write(self, run: Run, path, current=-1) -> str:
        """Draw increment ``current`` of ``run`` and save it to ``path``; returns the path."""
        _savefig(self.draw(run, current), path, self.dpi, self.compress_level)
        return str(path)


class PreviewFile:
    """A PNG of a watched run's newest increment at ``path``, replaced atomically (a
    :class:`cdem_post.watch.Watcher`'s ``after_scan``): one :class:`Preview` figure for every frame,
    a fast zlib level."""

    def __init__(self, path, color: str = "layer"):
        self.path, self._preview = os.fspath(path), Preview(color)

    def __call__(self, run: Run, current: int) -> str:
        tmp = self.path + ".part.png"
        self._preview.write(run, tmp, current)
        os.replace(tmp, self.path)
        return self.path


def render_png(run: Run, path, current=-1, color: str = "layer", reference="total", dpi: int = 120,
               compress_level: int = 6, layout: str = "constrained", **kw) -> str:
    """Render one increment to a PNG (Agg, no window); returns the path.

    ``compress_level``: zlib level of the PNG, 0-9 (6, PIL's default; live previews use 1: about
    four times faster to write, a somewhat larger file).
    ``layout``: "constrained" (matplotlib's constrained layout: tight margins for any labels) or
    "fixed" (:func:`fixed_axes`, as a :class:`Preview` draws it: no layout pass, about twice as fast).
    """
    from matplotlib.figure import Figure

    if layout not in ("constrained", "fixed"):
        raise CdemInputError(f"layout {layout!r}: expected 'constrained' or 'fixed'")
    if layout == "fixed":
        return Preview(color, reference, dpi, compress_level, **kw).write(run, path, current)
    i = resolve_index(run, current)
    fig = Figure(figsize=figure_size(run, i), layout="constrained")
    ax = fig.add_subplot()
    scene = draw_increment(ax, run, i, color, reference, **kw)
    if scene.colorbar_mappable is not None:
        fig.colorbar(scene.colorbar_mappable, ax=ax, label=label(color), shrink=0.8)
    _savefig(fig, path, dpi, compress_level)
    return str(path)
