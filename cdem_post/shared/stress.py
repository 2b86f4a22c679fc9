"""Stress of 2-D tensors and of regions of disks, from arrays (Pa, compression positive).

Both packages use it: the post-processor for the stress of increments and biaxial samples
(:mod:`cdem_post.analysis.stress`), the engine for the biaxial sample's stress it records as the run
goes (``biaxial.csv``).
"""

from __future__ import annotations

import numpy as np

from cdem_post.errors import CdemInputError
from cdem_post.shared.geometry import bulk_area


def principal_stress(sxx, syy, sxy) -> dict[str, np.ndarray]:
    """Principal stresses (compression positive) and the σ1 axis of 2-D stress tensors (Pa)."""
    sxx, syy, sxy = (np.asarray(a, dtype=float) for a in (sxx, syy, sxy))
    m = 0.5 * (sxx + syy)
    r = np.sqrt(0.25 * (sxx - syy) ** 2 + sxy * sxy)
    angle = np.degrees(0.5 * np.arctan2(2 * sxy, sxx - syy))
    angle = np.where(angle <= -90.0, angle + 180.0, angle)
    return {"sigma_1_pa": m + r, "sigma_3_pa": m - r, "sigma_1_angle_deg": angle, "mean_stress_pa": m,
            "differential_stress_pa": 2 * r, "max_shear_stress_pa": r}


AREA_CHOICES = ("bulk", "solid")


def average_stress(x, y, radius, sxx, syy, sxy, mask, area: str = "bulk") -> dict[str, float]:
    """Average stress (Pa, compression positive) of the elements in ``mask``, from arrays.

    ``Σ σ_i π r_i²`` is the region's total force moment (the sum over its boundary loads of force ⊗
    position, for a region in equilibrium); divided by the region's **bulk** area (between the bottom
    and top envelopes of its disks, voids included, :func:`cdem_post.shared.geometry.bulk_area`) it is the
    stress a laboratory measures — for a biaxial sample, the axial load over its cross-section —, and
    divided by the **solid** area ``Σ π r_i²`` it is the average over the disks' material, larger by
    one over the packing fraction. Returns ``sxx_pa, syy_pa, sxy_pa``, the principal values of
    :func:`principal_stress`, ``elements``, ``area_m2`` (the divisor) and ``length_m`` (the region's
    horizontal extent).
    """
    if area not in AREA_CHOICES:
        raise CdemInputError(f"area {area!r}: expected one of {', '.join(AREA_CHOICES)}")
    sel = np.asarray(mask, bool)
    a = np.pi * radius[sel] ** 2
    if sel.sum() == 0 or not np.isfinite(a).all() or a.sum() <= 0:
        raise CdemInputError("the region holds no elements with a radius")
    bulk, length = bulk_area(x, y, radius, sel)
    divisor = bulk if area == "bulk" else float(a.sum())
    avg = {name + "_pa": float(np.sum(col[sel] * a) / divisor) for name, col in (("sxx", sxx), ("syy", syy),
                                                                                ("sxy", sxy))}
    out = {**avg, **{k: float(v) for k, v in principal_stress(avg["sxx_pa"], avg["syy_pa"], avg["sxy_pa"]).items()}}
    out.update(elements=int(sel.sum()), area_m2=divisor, length_m=length)
    return out
