"""Wedges: the exact critical taper of a cohesionless wedge (Dahlen 1984) and a wedge read off a surface.

**Critical taper.** A dry, cohesionless, subaerial wedge of internal friction angle φ on a base of
friction coefficient μb = tan φb dipping at β towards the backstop is critical — on the verge of
failure everywhere, sliding on its base — when its surface slope α satisfies (Dahlen 1984, Eq. 31–33,
with no pore fluid and no water load)::

    α + β = ψb − ψ0
    ψb = ½ arcsin(sin φb / sin φ) − ½ φb          (σ1's angle to the base)
    ψ0 = ½ arcsin(sin α / sin φ) − ½ α            (σ1's angle to the surface)

the compressive branch; it needs φb < φ (a base stronger than the wedge is no detachment).

**A wedge on a surface.** The wedge a geologist reads off the topography of a shortened model: from the
backstop the surface falls, from its crest, to the undeformed foreland's level, and runs flat from the
deformation front on. :func:`surface_wedge` fits exactly that (a planar slope from the crest meeting
the foreland's level at the front; the front where the sum of squares over crest and foreland is
least) — a measure that needs no fault, so it holds for a wedge that deforms by distributed shear.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import median_filter
from scipy.optimize import brentq

from cdem_post.errors import CdemInputError


def critical_taper_deg(internal_friction_deg: float, base_friction: float, base_dip_deg: float = 0.0) -> float:
    """The surface slope α (degrees) of a critical cohesionless dry wedge (module docstring).

    Parameters
    ----------
    internal_friction_deg : the wedge's internal friction angle φ (degrees)
    base_friction : the base's friction coefficient μb (its angle φb = arctan μb must be below φ)
    base_dip_deg : β, the base's dip towards the backstop (degrees)
    """
    phi = math.radians(internal_friction_deg)
    phib = math.atan(base_friction)
    beta = math.radians(base_dip_deg)
    if not 0 < phi < math.pi / 2:
        raise CdemInputError(f"internal friction angle {internal_friction_deg:g}°: expected 0 to 90°")
    if not 0 <= phib < phi:
        raise CdemInputError(f"base friction {base_friction:g} (φb = {math.degrees(phib):.1f}°) must be below the "
                             f"internal friction angle {internal_friction_deg:g}°: the wedge would slide within itself")
    psib = 0.5 * math.asin(math.sin(phib) / math.sin(phi)) - 0.5 * phib

    def f(alpha):
        return alpha + beta - psib + 0.5 * math.asin(min(math.sin(alpha) / math.sin(phi), 1.0)) - 0.5 * alpha

    if f(0.0) >= 0:
        return 0.0
    return math.degrees(brentq(f, 0.0, phi, xtol=1e-12))


def surface_wedge(surface_xy, back_x: float, smooth_m: float, min_relief_m: float):
    """(front_x, slope_deg, crest_x, crest_y, foreland_y): the wedge on a surface (module docstring), or NaNs.

    ``surface_xy`` the surface's points (m), ``back_x`` the backstop's x (the wedge lies on the side of
    the surface away from it), ``smooth_m`` the running median's width that smooths the disks' bumps,
    ``min_relief_m`` how far the crest must stand above the foreland for a wedge to be there. The
    slope is positive when the surface falls towards the front; the crest's height is the smoothed one.
    """
    nan = (np.nan,) * 5
    xy = np.asarray(surface_xy, float)
    if len(xy) < 8:
        return nan
    xy = xy[np.argsort(xy[:, 0])]
    towards = 1.0 if np.median(xy[:, 0]) >= back_x else -1.0
    s = towards * (xy[:, 0] - back_x)  # distance from the backstop
    order = np.argsort(s)
    s, y = s[order], xy[order, 1]
    step = np.median(np.diff(s)) if s.size > 1 else 1.0
    y = median_filter(y, size=max(int(round(smooth_m / max(step, 1e-9))) | 1, 1), mode="nearest")
    foreland = float(np.median(y[s >= s[0] + 0.75 * (s[-1] - s[0])]))
    k = int(np.argmax(y))
    if y[k] - foreland < min_relief_m:
        return nan
    ss, yy = s[k:], y[k:] - foreland
    best = (np.inf, np.nan, np.nan)
    for sf in np.linspace(ss[0], ss[-1], 256)[1:]:
        on = ss <= sf
        run = sf - ss[on]
        a = float(np.dot(yy[on], run) / max(np.dot(run, run), 1e-12))
        sse = float(np.sum((yy[on] - a * run) ** 2) + np.sum(yy[~on] ** 2))
        if sse < best[0]:
            best = (sse, sf, a)
    _, sf, a = best
    return (float(back_x + towards * sf), float(np.degrees(np.arctan(a))), float(back_x + towards * s[k]), float(y[k]),
            foreland)
