"""From elements to a seismic section: the property grid, the reflectivity in depth and the two
imaging methods (docs/SEISMIC.md). Lengths in metres, velocities in m/s, times in seconds; images
are (rows, columns) with row 0 at the top (the shallowest) and one column per trace.

- **Property grid.** Each pixel belongs to the element that covers it (the element grid of
  :mod:`cdem_post.analysis.structures.image`: the smallest power distance, up to half a maximum radius
  beyond a rim); in each column the pixels above the highest element are water, those below the
  lowest are basement, and the pores in between belong to the nearest element. A pixel's layer is its
  element's, or (the default) the layer numbers smoothed over one maximum radius and rounded, so that
  a layer's top is the smooth horizon the structure analysis follows rather than the row of disks
  (whose bumps, an element across, are as large as the wavelength); its velocity and density are its
  layer's, scaled by its element's damage.
- **Reflectivity.** Between rows i and i + 1 of a column, the normal-incidence coefficient
  ``R = (Z₂ − Z₁)/(Z₂ + Z₁)`` of the impedances Z = ρ Vp, placed at their shared edge.
- **convolution** (1-D, per column): each column's depths become two-way times by its own velocities
  (``t = Σ 2 dz / Vp``), and each sample is the sum of the wavelet centred at every interface's time:
  the wavelet stretched by the local velocity, exactly (no resampling).
- **psf** (2-D): the reflectivity convolved with a point-spread function, the image of a point
  scatterer in a medium of one background velocity v illuminated from the surface within
  ``max_angle`` of the vertical (Lecomte 2008; Lecomte et al. 2015). In the wavenumber domain it is
  the wavelet's spectrum at ``f = |k| v / 2`` where the wavenumber's angle from the vertical is below
  ``max_angle`` (tapered from 1 at ``max_angle − taper`` to 0 at ``max_angle``, taper 5°), zero beyond: reflectors
  dipping more than ``max_angle`` are not imaged, the lateral resolution is finite, and fault
  terminations blur as in a survey. Its scale is that of the convolution, so a flat reflector has the
  same amplitude in both.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.fft as sfft
from numba import njit, prange
from scipy import ndimage as ndi

from cdem_post.analysis.seismic.wavelets import Wavelet
from cdem_post.analysis.structures.image import element_grid, smooth_image

METHODS = ("convolution", "psf")
#: codes of the two media around the model in the medium image (elements are their layer number >= 1)
WATER_CODE, BASEMENT_CODE = -1, 0


def _contour_blend(smooth, present):
    """(nearest, other, weight): each pixel's nearest layer of ``present`` (sorted) to the smoothed
    layer field, and where a contour between two consecutive layers crosses the pixel the layer on its
    other side with the share of the pixel it covers (the signed distance to the contour over the
    field's gradient, clipped to the pixel: anti-aliased layer tops, which a staircase of whole pixels
    would not be)."""
    if present.size < 2:
        full = np.full(smooth.shape, present[0] if present.size else 1, np.int64)
        return full, full, np.zeros(smooth.shape)
    levels = 0.5 * (present[1:] + present[:-1])
    k = np.clip(np.searchsorted(levels, smooth), 0, levels.size - 1)  # levels[k] >= smooth > levels[k-1]
    left = np.clip(k - 1, 0, levels.size - 1)
    use_left = np.abs(smooth - levels[left]) < np.abs(levels[k] - smooth)
    k = np.where(use_left, left, k)  # the nearest level
    level = levels[k]
    below, above = present[k], present[k + 1]
    gy, gx = np.gradient(smooth)
    grad = np.hypot(gx, gy)
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.where(grad > 0, (smooth - level) / grad, np.inf * np.sign(smooth - level + 1e-300))
    nearest = np.where(smooth >= level, above, below)
    other = np.where(smooth >= level, below, above)
    weight = np.clip(0.5 - np.abs(d), 0.0, 0.5)
    return nearest, other, weight


def layer_grid(x, y, radius, use, layer, pixel_m: float, top_m: float, bottom_m: float,
               smooth_m: float | None = None):
    """(x_m, y_m, owner, medium, other, weight): the grid of the ``use`` elements (module docstring),
    top-down; ``x_m`` the columns' and ``y_m`` the rows' centres, ``top_m`` of water above the highest
    element and ``bottom_m`` of basement below the lowest. ``owner`` is each pixel's element (-1 in
    water or basement); ``medium`` its layer: the owner's (``smooth_m`` None), or the layer numbers
    smoothed by a Gaussian of ``smooth_m`` over the model and rounded to the nearest layer present (the
    horizons of the structure analysis are the same field's contours), with the surface and the base
    smoothed alike; :data:`WATER_CODE` and :data:`BASEMENT_CODE` around the model. Where a smoothed
    boundary crosses a pixel, ``other`` is the medium on its far side and ``weight`` (0 to ½) the
    share of the pixel it takes (``weight`` 0 elsewhere, and everywhere without smoothing)."""
    x, y, radius = (np.asarray(a, dtype=np.float64) for a in (x, y, radius))
    layer = np.asarray(layer, dtype=np.int64)
    rmax = float(radius[use].max())
    bounds = (float((x - radius)[use].min()), float((x + radius)[use].max()),
              float((y - radius)[use].min()) - bottom_m, float((y + radius)[use].max()) + top_m)
    grid = element_grid(x, y, radius, use, pixel_m, 0.5 * rmax, bounds_m=bounds)
    owner = grid.owner  # rows up in y
    solid = owner >= 0
    ny, nx = owner.shape
    rows = np.arange(ny, dtype=np.float64)[:, None]
    any_solid = solid.any(axis=0)
    # the surface and the base in pixels from the grid's bottom edge (upper edge of the highest element
    # pixel, lower edge of the lowest)
    surface = np.where(any_solid, ny - np.argmax(solid[::-1], axis=0), 0).astype(np.float64)
    base = np.where(any_solid, np.argmax(solid, axis=0), ny).astype(np.float64)
    if smooth_m is not None and any_solid.all():
        surface = ndi.gaussian_filter1d(surface, smooth_m / pixel_m, mode="nearest")
        base = ndi.gaussian_filter1d(base, smooth_m / pixel_m, mode="nearest")
    rock_share = np.clip(surface[None, :] - rows, 0.0, 1.0) * np.clip(rows + 1.0 - base[None, :], 0.0, 1.0)
    rock = rock_share >= 0.5
    water_px = ~rock & (rows + 0.5 >= surface[None, :])
    solid &= rock
    _, (ii, jj) = ndi.distance_transform_edt(~solid, return_indices=True)
    nearest_owner = owner[ii, jj]
    owner = np.where(rock, nearest_owner, -1)
    other = np.zeros((ny, nx), np.int64)
    weight = np.zeros((ny, nx))
    if smooth_m is None:
        nearest = layer[np.maximum(nearest_owner, 0)]
    else:
        painted = np.where(solid, layer[np.maximum(grid.owner, 0)].astype(np.float64), np.nan)
        smooth = np.nan_to_num(smooth_image(painted, smooth_m / pixel_m, rock_share > 0))
        nearest, other, weight = _contour_blend(smooth, np.unique(layer[use]))
    medium = np.where(rock, nearest, np.where(water_px, WATER_CODE, BASEMENT_CODE))
    weight = np.where(rock, weight, 0.0)
    # a pixel the smoothed surface or base crosses: the medium across it takes its share
    edge = (rock_share > 0.0) & (rock_share < 1.0)
    far = np.where(rows + 1.0 > surface[None, :], WATER_CODE, BASEMENT_CODE)
    other = np.where(edge, np.where(rock, far, nearest), other)
    weight = np.where(edge, np.where(rock, 1.0 - rock_share, rock_share), weight)
    medium = medium.astype(np.int32)
    xs, ys = grid.to_xy(np.arange(ny), np.arange(nx))
    flip = slice(None, None, -1)
    return xs, ys[flip], owner[flip], medium[flip], other[flip].astype(np.int32), weight[flip]


def properties_of(medium, owner, table, scale_vp=None, scale_rho=None, other=None, weight=None):
    """(vp, density) images: each pixel's medium's from ``table`` (its layer's; water, basement around
    the model), blended with ``other``'s by ``weight`` where given, times its element's damage ratios
    ``scale_vp``, ``scale_rho`` (one per element) where given."""

    def lookup(codes):
        vp = np.empty(codes.shape)
        rho = np.empty(codes.shape)
        rock = codes > BASEMENT_CODE
        if rock.any():
            vp[rock], rho[rock] = table.element_values(codes[rock])
        for code, (v, d) in ((WATER_CODE, table.water), (BASEMENT_CODE, table.basement)):
            vp[codes == code], rho[codes == code] = v, d
        return vp, rho

    vp, rho = lookup(medium)
    if other is not None and weight is not None and np.any(weight > 0):
        blend = weight > 0
        v2, r2 = lookup(other[blend])
        w = weight[blend]
        vp[blend] = (1.0 - w) * vp[blend] + w * v2
        rho[blend] = (1.0 - w) * rho[blend] + w * r2
    for img, scale in ((vp, scale_vp), (rho, scale_rho)):
        if scale is not None:
            inside = owner >= 0
            img[inside] *= np.asarray(scale, dtype=np.float64)[owner[inside]]
    return vp, rho


def reflectivity(vp, density) -> np.ndarray:
    """(rows, cols) float64: the coefficient at the lower edge of each pixel (0 on the last row)."""
    z = np.asarray(vp, dtype=np.float64) * np.asarray(density, dtype=np.float64)
    out = np.zeros_like(z)
    out[:-1] = (z[1:] - z[:-1]) / (z[1:] + z[:-1])
    return out


@njit(cache=True, parallel=True)
def _convolve_columns(vp, refl, dz, table, dt_table, half_s):
    nz, nx = vp.shape
    out = np.zeros((nz, nx))
    centre = (table.size - 1) // 2
    for j in prange(nx):
        tc = np.empty(nz)
        ti = np.empty(nz)
        t = 0.0
        for i in range(nz):
            step = 2.0 * dz / vp[i, j]
            tc[i] = t + 0.5 * step
            t += step
            ti[i] = t
        for k in range(nz - 1):
            rk = refl[k, j]
            if rk == 0.0:
                continue
            for direction in (-1, 1):
                i = k if direction < 0 else k + 1
                while 0 <= i < nz:
                    lag = tc[i] - ti[k]
                    if abs(lag) > half_s:
                        break
                    u = lag / dt_table + centre
                    m = int(math.floor(u))
                    if 0 <= m < table.size - 1:
                        a = u - m
                        out[i, j] += rk * ((1.0 - a) * table[m] + a * table[m + 1])
                    i += direction
    return out


def convolve(vp, refl, pixel_m: float, wavelet: Wavelet) -> np.ndarray:
    """The convolution image (module docstring) of ``refl`` in a medium of velocities ``vp``."""
    table, dt = wavelet.table()
    return _convolve_columns(np.ascontiguousarray(vp, dtype=np.float64), np.ascontiguousarray(refl, dtype=np.float64),
                             float(pixel_m), table, dt, wavelet.half_length_s)


def psf_spectrum(shape, pixel_m: float, velocity_m_s: float, wavelet: Wavelet, max_angle_deg: float,
                 taper_deg: float = 5.0, shift_px: float = 0.5) -> np.ndarray:
    """The PSF's multiplier for ``scipy.fft.rfft2`` of an image of ``shape`` (module docstring),
    shifted down by ``shift_px`` pixels (the reflectivity lies on the pixels' lower edges)."""
    nz, nx = shape
    kz = sfft.fftfreq(nz, pixel_m)[:, None]
    kx = sfft.rfftfreq(nx, pixel_m)[None, :]
    k = np.hypot(kx, kz)
    angle = np.degrees(np.arctan2(np.abs(kx), np.abs(kz)))
    hi = float(max_angle_deg)
    taper = min(taper_deg, 0.5 * hi)
    lo = hi - taper
    weight = np.where(angle <= lo, 1.0, np.where(angle >= hi, 0.0, 0.5 * (1.0 + np.cos(np.pi * (angle - lo) / taper))))
    m = (velocity_m_s / (2.0 * pixel_m)) * wavelet.spectrum(k * velocity_m_s / 2.0) * weight
    return m * np.exp(-2j * np.pi * kz * shift_px * pixel_m)


def pad_widths(pixel_m: float, velocity_m_s: float, wavelet: Wavelet) -> int:
    """Pixels of padding that hold the PSF's reach (its half length in depth, twice)."""
    return int(math.ceil(2.0 * wavelet.half_length_s * velocity_m_s / 2.0 / pixel_m)) + 2


def psf_image(refl, pixel_m: float, velocity_m_s: float, wavelet: Wavelet, max_angle_deg: float,
              taper_deg: float = 5.0) -> np.ndarray:
    """The PSF image (module docstring) of ``refl`` for a background velocity ``velocity_m_s``. The
    image is padded (zeros above and below, its edge columns repeated at the sides) so nothing wraps."""
    refl = np.asarray(refl, dtype=np.float64)
    p = pad_widths(pixel_m, velocity_m_s, wavelet)
    padded = np.pad(refl, ((p, p), (0, 0)))
    padded = np.pad(padded, ((0, 0), (p, p)), mode="edge")
    shape = (sfft.next_fast_len(padded.shape[0], real=False), sfft.next_fast_len(padded.shape[1], real=True))
    spec = sfft.rfft2(padded, s=shape, workers=-1)
    spec *= psf_spectrum(shape, pixel_m, velocity_m_s, wavelet, max_angle_deg, taper_deg)
    out = sfft.irfft2(spec, s=shape, workers=-1)
    return out[p:p + refl.shape[0], p:p + refl.shape[1]]


def band_limited_noise(shape, pixel_m: float, velocity_m_s: float, wavelet: Wavelet, rms: float,
                       seed: int) -> np.ndarray:
    """Gaussian noise (seeded) filtered along each column by the wavelet's spectrum in depth at
    ``velocity_m_s``, scaled to ``rms``."""
    rng = np.random.default_rng(seed)
    white = rng.standard_normal(shape)
    kz = sfft.rfftfreq(shape[0], pixel_m)[:, None]
    coloured = sfft.irfft(sfft.rfft(white, axis=0) * wavelet.spectrum(kz * velocity_m_s / 2.0), n=shape[0], axis=0)
    scale = float(np.sqrt(np.mean(coloured ** 2)))
    return coloured * (rms / scale) if scale > 0 else coloured
