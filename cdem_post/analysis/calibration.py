"""Calibration of a material: biaxial tests → Mohr–Coulomb envelope; repose angle (BRIEF §4).

**Biaxial tests.** Per increment of a biaxial run, the sample's average stress over its bulk area
(:func:`~cdem_post.analysis.stress.region_average_stress` with ``area="bulk"``: the sample's total
force moment over the area enclosed by its outline, voids included) gives the axial stress σa — the
axial load over the sample's cross-section — and the lateral stress σl (Pa, compression positive);
the axial strain is the increment's ``displacement`` (our engine's biaxial header,
docs/FORMAT.md). The loading axis is the run's ``loading_axis`` parameter (our engine: ``x``, the
lateral walls); for a folder without one it is the axis of the larger stress at the last increment.

**Failure.** σ3 at failure is, by default, the applied confining pressure P (as the paper draws its
Mohr circles, at 0, 5, 10, 15 and 20 MPa), and the failure point is the peak of σa; with
``sigma_3="measured"`` it is the measured σl and the peak of σa − σl. σ1 = σa there.

**Failure envelope.** Mohr–Coulomb ``τ = C + σ tan φ`` is tangent to the failure circles exactly
when ``q = C cos φ + p sin φ`` with ``p = (σ1 + σ3)/2``, ``q = (σ1 − σ3)/2``. A least-squares line
``q = a + b p`` through the failure points gives ``φ = asin b`` and ``C = a / cos φ``; their
standard errors come from the fit's covariance (needs at least 3 tests).

**Repose angle.** The surface of the final increment (the highest element top in each column of
width 2 × max radius), split at the crest into flanks; on each flank, the surface points between
10 % and 90 % of the relief are fitted with a line; the angle is atan |slope|, its standard error
from the slope's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats as sstats

from cdem_post.analysis.displacement import resolve_index
from cdem_post.analysis.stress import region_average_stress
from cdem_post.analysis.strain import max_radius_of
from cdem_post.errors import CdemInputError
from cdem_post.run import Run


def loading_axis(run: Run) -> str:
    """The biaxial loading axis, ``x`` or ``y`` (module docstring)."""
    axis = run.parameters.get("loading_axis")
    if axis in ("x", "y"):
        return axis
    last = region_average_stress(run[-1], area="solid")
    return "x" if last["sxx_pa"] >= last["syy_pa"] else "y"


def biaxial_curve(run: Run) -> pd.DataFrame:
    """Axial strain and sample stresses per increment of a biaxial run.

    Returns
    -------
    DataFrame
        ``increment, axial_strain, sigma_axial_pa, sigma_lateral_pa, differential_stress_pa,
        mean_stress_pa, sample_area_m2``; ``attrs["loading_axis"]``.
    """
    axis = loading_axis(run)
    along, across = ("sxx_pa", "syy_pa") if axis == "x" else ("syy_pa", "sxx_pa")
    rows = []
    for inc in run:
        if inc.displacement is None:
            raise CdemInputError(f"increment {inc.number} gives no axial strain (the header's displacement); "
                                 "is this a biaxial run?", inc.source)
        avg = region_average_stress(inc, area="bulk")
        rows.append({"increment": inc.index, "axial_strain": float(inc.displacement),
                     "sigma_axial_pa": avg[along], "sigma_lateral_pa": avg[across],
                     "differential_stress_pa": avg[along] - avg[across],
                     "mean_stress_pa": 0.5 * (avg[along] + avg[across]), "sample_area_m2": avg["area_m2"]})
    curve = pd.DataFrame(rows)
    curve.attrs["loading_axis"] = axis
    return curve


def failure_point(curve: pd.DataFrame, after_increment: int | None = None,
                  confining_pressure_pa: float | None = None) -> dict:
    """The failure point after ``after_increment`` (e.g. the end of equilibration).

    With ``confining_pressure_pa`` σ3 is that pressure and failure is the peak of σa; without, σ3 is
    the measured lateral stress and failure the peak of σa − σl.
    """
    c = curve if after_increment is None else curve[curve["increment"] >= after_increment]
    if c.empty:
        raise CdemInputError("no increments after equilibration to find a failure point in")
    if confining_pressure_pa is None:
        row = c.loc[c["differential_stress_pa"].idxmax()]
        s3 = float(row["sigma_lateral_pa"])
    else:
        row = c.loc[c["sigma_axial_pa"].idxmax()]
        s3 = float(confining_pressure_pa)
    s1 = float(row["sigma_axial_pa"])
    return {"increment": int(row["increment"]), "axial_strain": float(row["axial_strain"]),
            "sigma_1_pa": s1, "sigma_3_pa": s3, "sigma_lateral_measured_pa": float(row["sigma_lateral_pa"]),
            "differential_stress_pa": s1 - s3}


@dataclass(frozen=True)
class MohrCoulombFit:
    """Bulk cohesion (Pa) and friction angle (degrees) with standard errors (NaN below 3 points)."""

    cohesion_pa: float
    friction_angle_deg: float
    cohesion_err_pa: float
    friction_angle_err_deg: float
    points: int
    r_squared: float

    def tangent_points(self, sigma_1, sigma_3) -> tuple[np.ndarray, np.ndarray]:
        """(σn, τ) where the envelope touches each circle (Pa)."""
        p = 0.5 * (np.asarray(sigma_1) + np.asarray(sigma_3))
        q = 0.5 * (np.asarray(sigma_1) - np.asarray(sigma_3))
        phi = np.radians(self.friction_angle_deg)
        return p - q * np.sin(phi), q * np.cos(phi)


def fit_mohr_coulomb(sigma_1, sigma_3) -> MohrCoulombFit:
    """Fit the Mohr–Coulomb envelope tangent to failure circles (module docstring).

    Parameters
    ----------
    sigma_1, sigma_3 : array-like
        Principal stresses at failure (Pa, compression positive), one pair per test.
    """
    s1 = np.asarray(sigma_1, dtype=float)
    s3 = np.asarray(sigma_3, dtype=float)
    if s1.size < 2 or s1.size != s3.size:
        raise CdemInputError(f"a failure envelope needs at least 2 tests with sigma_1 and sigma_3, got {s1.size}")
    p = 0.5 * (s1 + s3)
    q = 0.5 * (s1 - s3)
    if np.ptp(p) == 0:
        raise CdemInputError("all tests failed at the same mean stress: vary the confining pressure")
    X = np.column_stack([np.ones_like(p), p])
    coef, *_ = np.linalg.lstsq(X, q, rcond=None)
    a, b = coef
    if not -1 < b < 1:
        raise CdemInputError(f"the failure points give sin(phi) = {b:.3f}, outside (-1, 1): not a Mohr-Coulomb material")
    phi = np.arcsin(b)
    cos = np.sqrt(1 - b * b)
    C = a / cos
    resid = q - X @ coef
    n = p.size
    ss_tot = float(np.sum((q - q.mean()) ** 2))
    r2 = 1.0 - float(resid @ resid) / ss_tot if ss_tot > 0 else 1.0
    if n > 2:
        s2 = float(resid @ resid) / (n - 2)
        cov = s2 * np.linalg.inv(X.T @ X)
        dphi = np.sqrt(cov[1, 1]) / cos
        dC_da = 1 / cos
        dC_db = a * b / cos ** 3
        varC = dC_da ** 2 * cov[0, 0] + dC_db ** 2 * cov[1, 1] + 2 * dC_da * dC_db * cov[0, 1]
        dC = float(np.sqrt(max(varC, 0.0)))
    else:
        dphi, dC = np.nan, np.nan
    return MohrCoulombFit(cohesion_pa=float(C), friction_angle_deg=float(np.degrees(phi)), cohesion_err_pa=dC,
                          friction_angle_err_deg=float(np.degrees(dphi)), points=n, r_squared=r2)


def mohr_coulomb_peak(sigma_3, cohesion_pa: float, friction_angle_deg: float):
    """σ1 at failure for a Mohr–Coulomb material: σ3 tan²(45° + φ/2) + 2 C tan(45° + φ/2)."""
    t = np.tan(np.radians(45 + friction_angle_deg / 2))
    return np.asarray(sigma_3, dtype=float) * t * t + 2 * cohesion_pa * t


SIGMA_3_CHOICES = ("confining", "measured")


def biaxial_calibration(runs: list[Run], sigma_3: str = "confining") -> tuple[pd.DataFrame, pd.DataFrame, MohrCoulombFit]:
    """Curves, failure points and the envelope of a set of biaxial runs.

    Parameters
    ----------
    sigma_3 : "confining" or "measured"
        σ3 at failure: the applied confining pressure (default, as the paper; ``confining_pressure``
        of each run's parameters), or the sample's measured lateral stress.

    Returns
    -------
    curves : DataFrame
        :func:`biaxial_curve` of every run, with a ``run`` column; their ``differential_stress_pa``
        is σa − σ3 with the σ3 chosen.
    points : DataFrame
        The failure points, one row per run.
    fit : MohrCoulombFit
        The envelope: bulk cohesion and friction angle.
    """
    if sigma_3 not in SIGMA_3_CHOICES:
        raise CdemInputError(f"sigma_3 {sigma_3!r}: expected 'confining' or 'measured'")
    curves, points = [], []
    for k, run in enumerate(runs):
        c = biaxial_curve(run)
        c.insert(0, "run", k)
        curves.append(c)
        cp = run.parameters.get("confining_pressure")
        cp = float(cp) if isinstance(cp, (int, float)) and not isinstance(cp, bool) else None
        if sigma_3 == "confining" and cp is None:
            raise CdemInputError("sigma_3 = confining needs confining_pressure in the run's parameters (or use "
                                 "sigma_3 = measured)", run.path)
        if sigma_3 == "confining":  # the curve drawn and tabled is then σa − P, the same σ3 as the circles
            c["differential_stress_pa"] = c["sigma_axial_pa"] - cp
        fp = failure_point(c, run.equilibration_increment, cp if sigma_3 == "confining" else None)
        points.append({"run": k, "path": run.path, "confining_pressure_pa": np.nan if cp is None else cp, **fp})
    pts = pd.DataFrame(points)
    fit = fit_mohr_coulomb(pts["sigma_1_pa"], pts["sigma_3_pa"])
    return pd.concat(curves, ignore_index=True), pts, fit


@dataclass(frozen=True)
class ReposeAngle:
    """Repose angle (degrees) with its standard error; per flank as well."""

    angle_deg: float
    angle_err_deg: float
    flanks: pd.DataFrame  # flank, angle_deg, angle_err_deg, points, slope
    surface: pd.DataFrame  # x_m, y_m of the surface points


def surface_profile(x, y, radius, column_m: float) -> pd.DataFrame:
    """The highest element top (y + r) in each column of width ``column_m``."""
    from cdem_post.shared.geometry import surface_elements

    top = surface_elements(x, y, radius, np.ones(x.size, bool), column_m)
    df = pd.DataFrame({"x_m": x[top], "y_m": y[top] + radius[top]})
    return df.sort_values("x_m").reset_index(drop=True)


def repose_angle(run: Run, current=-1, min_points: int = 5) -> ReposeAngle:
    """The repose angle of the final slope of a repose-collapse run (module docstring)."""
    inc = run[resolve_index(run, current)]
    sel = inc.present & ~inc.is_wall
    if sel.sum() < 10:
        raise CdemInputError("too few elements for a surface", inc.source)
    rmax = max_radius_of(run, inc)
    surf = surface_profile(inc.x[sel], inc.y[sel], inc.radius[sel], 2 * rmax)
    ys = surf["y_m"].to_numpy()
    xs = surf["x_m"].to_numpy()
    crest = int(np.argmax(ys))
    low, high = ys.min(), ys.max()
    band_lo, band_hi = low + 0.1 * (high - low), low + 0.9 * (high - low)
    rows = []
    for name, part in (("left", slice(0, crest + 1)), ("right", slice(crest, None))):
        px, py = xs[part], ys[part]
        m = (py >= band_lo) & (py <= band_hi)
        if m.sum() < min_points:
            continue
        fit = sstats.linregress(px[m], py[m])
        angle = np.degrees(np.arctan(abs(fit.slope)))
        err = np.degrees(fit.stderr / (1 + fit.slope ** 2))
        rows.append({"flank": name, "angle_deg": angle, "angle_err_deg": err, "points": int(m.sum()),
                     "slope": fit.slope})
    if not rows:
        raise CdemInputError("found no slope on the surface (is the final increment a collapsed pile?)", inc.source)
    flanks = pd.DataFrame(rows)
    w = 1 / np.maximum(flanks["angle_err_deg"].to_numpy(), 1e-9) ** 2
    angle = float(np.sum(w * flanks["angle_deg"]) / w.sum())
    err = float(np.sqrt(1 / w.sum()))
    return ReposeAngle(angle_deg=angle, angle_err_deg=err, flanks=flanks, surface=surf)
