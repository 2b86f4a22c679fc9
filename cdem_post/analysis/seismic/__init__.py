"""Synthetic seismic of a run: what its structures look like in a survey, with labels on the same grid
(docs/SEISMIC.md has the method, the defaults and their validation).

Per increment: the free elements' P velocity and density from their layers
(:mod:`~cdem_post.analysis.seismic.properties`, optionally lowered where the model is damaged),
painted on a regular grid of square pixels with water above the model and basement below it; the
normal-incidence reflectivity in depth; the image, by 1-D ``convolution`` with the wavelet stretched
by each column's velocities or by a 2-D ``psf`` (point-spread function) of a background velocity and
a maximum illumination angle (:mod:`~cdem_post.analysis.seismic.imaging`); optional band-limited
noise. Labels (:mod:`~cdem_post.analysis.seismic.labels`) from the structure analysis: the faults'
traces, the horizons, the layers and γmax.

>>> from cdem_post.analysis.seismic import SeismicSettings, seismic
>>> sections = seismic(run, "last", SeismicSettings(method="psf"))      # doctest: +SKIP
>>> s = sections[0]; s.amplitude.shape, s.x_m[:2], s.y_m[:2], s.labels["fault_mask"].sum()  # doctest: +SKIP
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace

import numpy as np

from cdem_post.analysis.displacement import resolve_index, selected_indices
from cdem_post.analysis.seismic import imaging, labels as lb
from cdem_post.analysis.seismic.properties import DAMAGES, PropertyTable, damaged, default_table, read_table
from cdem_post.analysis.seismic.wavelets import WAVELETS, Wavelet
from cdem_post.analysis.strain import strain_values
from cdem_post.errors import CdemInputError
from cdem_post.run import Run

__all__ = ["SeismicSettings", "Section", "seismic", "section", "Wavelet", "PropertyTable", "read_table",
           "default_table", "METHODS", "WAVELETS", "DAMAGES", "LAYERS", "default_pixel", "pixel_for", "image"]

METHODS = imaging.METHODS
LAYERS = ("smoothed", "elements")
#: pixel sizes the default chooses among (m): 1, 2, 2.5 and 5 times a power of ten
_NICE = (1.0, 2.0, 2.5, 5.0)


def default_pixel(wavelet: Wavelet, slowest_m_s: float, smallest_radius_m: float) -> float:
    """The largest "nice" pixel (1, 2, 2.5 or 5 × 10^k m) that samples the wavelet's highest frequency
    in the slowest rock at the Nyquist rate (``v / (4 f_max)`` in depth) and is at most half the
    smallest element's radius."""
    limit = min(slowest_m_s / (4.0 * wavelet.highest_hz), 0.5 * smallest_radius_m)
    exp = math.floor(math.log10(limit))
    return max(n * 10.0 ** e for e in (exp - 1, exp) for n in _NICE if n * 10.0 ** e <= limit * (1 + 1e-9))


@dataclass(frozen=True)
class SeismicSettings:
    """How a section is made (defaults in docs/SEISMIC.md).

    Attributes
    ----------
    wavelet : Wavelet
        Ricker 25 Hz unless told.
    method : "convolution" or "psf"
    max_angle_deg : float
        The PSF's maximum illumination angle from the vertical (degrees).
    pixel_m : float, optional
        The grid's pixel (m); default :func:`default_pixel`.
    properties : PropertyTable, path or None
        The velocity and density table (a CSV ``layer,vp_m_s,density_kg_m3``); None: the default.
    damage : "none", "dilatation" or "gamma_max"
        Lower the velocity where the model is damaged (:mod:`~cdem_post.analysis.seismic.properties`).
    damage_factor : float, optional
        R (dilatation, default 5) or D (gamma_max, default 0.3).
    noise : float, optional
        Signal-to-noise ratio (RMS amplitudes) of added band-limited noise; None for none.
    seed : int
        The noise's random seed.
    water_m : float, optional
        Water above the highest element and basement below the lowest (m); default twice the
        wavelet's half length in depth in each medium.
    fault_width_m : float, optional
        The fault mask's width (m); default the largest element diameter.
    background_velocity_m_s : float, optional
        The PSF's velocity; default the median velocity of the model's pixels.
    layers : "smoothed" or "elements"
        A pixel's layer: the layer numbers smoothed over one maximum radius (default; the layers' tops
        are the structure analysis's horizons), or its element's (the rows of disks, as cdem paints).
    """

    wavelet: Wavelet = field(default_factory=Wavelet)
    method: str = "convolution"
    max_angle_deg: float = 45.0
    pixel_m: float | None = None
    properties: object = None
    damage: str = "none"
    damage_factor: float | None = None
    noise: float | None = None
    seed: int = 0
    water_m: float | None = None
    fault_width_m: float | None = None
    background_velocity_m_s: float | None = None
    layers: str = "smoothed"

    def __post_init__(self):
        if self.layers not in LAYERS:
            raise CdemInputError(f"--layers {self.layers!r}: expected one of {', '.join(LAYERS)}")
        if self.method not in METHODS:
            raise CdemInputError(f"--method {self.method!r}: expected one of {', '.join(METHODS)}")
        if not (0.0 < self.max_angle_deg <= 90.0):
            raise CdemInputError(f"--max-angle {self.max_angle_deg}: expected an angle from the vertical above 0 and "
                                 "at most 90 degrees")
        for name in ("pixel_m", "water_m", "fault_width_m", "background_velocity_m_s", "noise"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                option = name.removesuffix("_m_s").removesuffix("_m").replace("_", "-")
                raise CdemInputError(f"--{option} {v}: expected a number above 0")
        if self.damage not in DAMAGES:
            raise CdemInputError(f"--damage {self.damage!r}: expected one of {', '.join(DAMAGES)}")

    def table_for(self, run: Run, layers) -> PropertyTable:
        if isinstance(self.properties, PropertyTable):
            return self.properties
        if self.properties is not None:
            return read_table(self.properties)
        return default_table(layers, run.parameters)

    def describe(self) -> dict:
        """The settings as plain values (for file headers and dataset attributes)."""
        return {"wavelet": self.wavelet.label, "method": self.method,
                "max_angle_deg": self.max_angle_deg if self.method == "psf" else None,
                "layers": self.layers, "damage": self.damage, "damage_factor": self.damage_factor, "noise_snr": self.noise,
                "seed": self.seed,
                "properties": (self.properties.source if isinstance(self.properties, PropertyTable)
                               else os.path.abspath(self.properties) if self.properties else "default")}


@dataclass(eq=False)
class Section:
    """One increment's synthetic seismic section and its labels (rows top down, one column per trace).

    Attributes
    ----------
    index, number : int
        The increment's 0-based index and its number in the run.
    displacement_m : float
    x_m : (nx,) float64
        The traces' x (m), the columns' centres.
    y_m : (nz,) float64
        The samples' elevation (m), the rows' centres, decreasing (the top first).
    pixel_m : float
        The sample interval in depth and the trace spacing (m).
    amplitude : (nz, nx) float32
        The image: reflection amplitude (a flat interface of coefficient R peaks at R).
    reflectivity, vp_m_s, density_kg_m3 : (nz, nx) float32
    labels : dict of (nz, nx) arrays
        ``fault_mask`` (uint8), ``fault_id`` (int32, the structure analysis's fault number, 0 none),
        ``horizon`` (int16, 0 none), ``layer`` (int16: the element's layer, -1 water, 0 basement),
        ``gamma_max`` (float32, NaN outside the model).
    settings : SeismicSettings
    table : PropertyTable
    background_velocity_m_s : float
    """

    index: int
    number: int
    displacement_m: float
    x_m: np.ndarray
    y_m: np.ndarray
    pixel_m: float
    amplitude: np.ndarray
    reflectivity: np.ndarray
    vp_m_s: np.ndarray
    density_kg_m3: np.ndarray
    labels: dict
    settings: SeismicSettings
    table: PropertyTable
    background_velocity_m_s: float

    @property
    def depth_m(self) -> np.ndarray:
        """The samples' depth below the section's first sample (m)."""
        return self.y_m[0] - self.y_m

    def sample(self, x, y) -> np.ndarray:
        """The amplitude at points (m), bilinear; NaN outside the section."""
        from scipy import ndimage as ndi

        rows = (self.y_m[0] - np.atleast_1d(np.asarray(y, dtype=np.float64))) / self.pixel_m
        cols = (np.atleast_1d(np.asarray(x, dtype=np.float64)) - self.x_m[0]) / self.pixel_m
        return ndi.map_coordinates(self.amplitude.astype(np.float64), [rows, cols], order=1, mode="constant",
                                   cval=np.nan)


def _default_pixel_of(inc, free, vp, scale_vp, wavelet: Wavelet) -> float:
    slowest = float((vp[free] * (scale_vp[free] if scale_vp is not None else 1.0)).min())
    return default_pixel(wavelet, slowest, float(inc.radius[free].min()))


def _elements(run: Run, i: int, settings: SeismicSettings, gamma: bool):
    """(increment, free, layers, table, vp, density, γmax, vp ratio, density ratio) of increment ``i``'s
    elements: their layers' undamaged velocity and density (1 for the walls), γmax when ``gamma`` or
    the damage needs it (else None), and the damage's ratios (None without damage)."""
    inc = run[i]
    free = inc.present & ~inc.is_wall
    if not free.any():
        raise CdemInputError(f"increment {inc.number} has no free elements to image", run.path)
    layer = inc.layer.astype(np.int64)
    table = settings.table_for(run, layer[free])
    vp0 = np.ones(len(inc))
    rho0 = np.ones(len(inc))
    vp0[free], rho0[free] = table.element_values(layer[free], f"{run.path} increment {inc.number}")
    g = strain_values(run, i, "gamma_max") if gamma or settings.damage == "gamma_max" else None
    scale_vp = scale_rho = None
    if settings.damage != "none":
        strain = strain_values(run, i, "dilatation") if settings.damage == "dilatation" else None
        vp, rho = damaged(vp0, rho0, settings.damage, settings.damage_factor, dilatation=strain, gamma_max=g)
        scale_vp, scale_rho = vp / vp0, rho / rho0
    return inc, free, layer, table, vp0, g, scale_vp, scale_rho


def pixel_for(run: Run, current=-1, settings: SeismicSettings | None = None) -> float:
    """The pixel (m) :func:`section` uses for an increment: the settings' ``pixel_m``, or
    :func:`default_pixel` for its slowest (damaged) rock and smallest element."""
    settings = settings or SeismicSettings()
    if settings.pixel_m:
        return float(settings.pixel_m)
    inc, free, _, _, vp0, _, scale_vp, _ = _elements(run, resolve_index(run, current), settings, gamma=False)
    return _default_pixel_of(inc, free, vp0, scale_vp, settings.wavelet)


def image(vp, density, pixel_m: float, settings: SeismicSettings, background_m_s: float, rock=None):
    """(amplitude, reflectivity) of a property grid (top-down) by the settings' method, with noise."""
    refl = imaging.reflectivity(vp, density)
    if settings.method == "convolution":
        amp = imaging.convolve(vp, refl, pixel_m, settings.wavelet)
    else:
        amp = imaging.psf_image(refl, pixel_m, background_m_s, settings.wavelet, settings.max_angle_deg)
    if settings.noise:
        where = rock if rock is not None and rock.any() else np.ones(amp.shape, bool)
        rms = float(np.sqrt(np.mean(amp[where] ** 2))) / settings.noise
        amp = amp + imaging.band_limited_noise(amp.shape, pixel_m, background_m_s, settings.wavelet, rms,
                                               settings.seed)
    return amp, refl


def section(run: Run, current=-1, settings: SeismicSettings | None = None, structure=None) -> Section:
    """The seismic section of one increment (module docstring). ``structure``: a
    :class:`~cdem_post.analysis.structures.Structure` holding this increment, for the fault and horizon
    labels (without it those labels are empty)."""
    settings = settings or SeismicSettings()
    i = resolve_index(run, current)
    inc, free, layer, table, vp0, gamma, scale_vp, scale_rho = _elements(
        run, i, settings, gamma=structure is not None or settings.damage != "none")
    wave = settings.wavelet
    rmax = float(inc.radius[free].max())
    pixel = settings.pixel_m or _default_pixel_of(inc, free, vp0, scale_vp, wave)
    half_depth = lambda v: wave.half_length_s * v / 2.0  # noqa: E731
    top = settings.water_m or max(2.0 * half_depth(table.water[0]), 2.0 * pixel)
    bottom = settings.water_m or max(2.0 * half_depth(table.basement[0]), 2.0 * pixel)
    x_m, y_m, owner, medium, other, weight = imaging.layer_grid(
        inc.x, inc.y, inc.radius, free, layer, pixel, top, bottom, rmax if settings.layers == "smoothed" else None)
    vp_img, rho_img = imaging.properties_of(medium, owner, table, scale_vp, scale_rho, other, weight)
    rock = owner >= 0
    background = settings.background_velocity_m_s or float(np.median(vp_img[rock]))
    amp, refl = image(vp_img, rho_img, pixel, settings, background, rock)
    labels = {"layer": medium.astype(np.int16)}
    labels["gamma_max"] = (lb.painted(gamma, owner) if gamma is not None
                           else np.full(owner.shape, np.nan, np.float32))
    width = settings.fault_width_m or 2.0 * rmax
    faults_id = np.zeros(owner.shape, np.int32)
    horizon = np.zeros(owner.shape, np.int16)
    if structure is not None:
        now = structure.at(i)
        if len(now.faults):
            faults_id = lb.rasterise([np.asarray(g.coords) for g in now.faults["geometry"]], now.faults["fault"],
                                     x_m, y_m, pixel, width)
        if len(now.horizons):
            groups = now.horizons.groupby(["horizon", "piece"], sort=True)
            lines = [g[["x_m", "y_m"]].to_numpy() for _, g in groups]
            horizon = lb.rasterise(lines, [h for h, _ in groups.groups.keys()], x_m, y_m, pixel).astype(np.int16)
    labels.update(fault_id=faults_id, fault_mask=(faults_id > 0).astype(np.uint8), horizon=horizon)
    moved = float("nan") if inc.displacement is None else float(inc.displacement)
    return Section(i, int(inc.number), moved, x_m, y_m, float(pixel), amp.astype(np.float32), refl.astype(np.float32), vp_img.astype(np.float32), rho_img.astype(np.float32), labels,
                   replace(settings, pixel_m=float(pixel)), table, background)


def seismic(run: Run, increment="last", settings: SeismicSettings | None = None, labels: bool = True,
            progress: bool | None = None) -> list[Section]:
    """The seismic sections of the selected increments ("last", "all", an index or a selection such as
    "3,7,last"), with the structure analysis's labels unless ``labels`` is False (faults are then
    followed through the selected increments, so ``fault_id`` is one fault's number in every image)."""
    from cdem_post.shared.progress import tracked

    if len(run) == 0:
        raise CdemInputError(f"{run.path}: no increments to image")
    indices = selected_indices(run, increment)
    found = None
    if labels:
        from cdem_post.analysis.structures import structure

        found = structure(run, ",".join(str(i) for i in indices), progress=progress)
    show = False if progress is None and len(indices) == 1 else progress
    return [section(run, i, settings, found) for i in tracked(indices, len(indices), "seismic", "increment", show,
                                                               leave=False)]
