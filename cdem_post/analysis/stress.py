"""Stress from the increments' stress columns (BRIEF §4).

The columns ``sxx syy sxy`` are each element's average stress in Pa, compression positive
(``σ_ij = (1/A) Σ_c f_i^c l_j^c``, sign flipped). In the plane:

- ``sigma_1 = m + r`` (most compressive), ``sigma_3 = m − r``, with ``m = (sxx + syy)/2`` and
  ``r = sqrt(((sxx − syy)/2)² + sxy²)``;
- ``sigma_1_angle_deg``: angle of the σ1 axis from +x, counter-clockwise, in (−90, 90];
- ``mean_stress_pa = m`` (the in-plane mean), ``differential_stress_pa = sigma_1 − sigma_3``,
  ``max_shear_stress_pa = r``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from cdem_post.analysis.displacement import element_columns, resolve_index
from cdem_post.errors import CdemInputError
from cdem_post.run import Increment, Run
from cdem_post.shared.stress import AREA_CHOICES, average_stress, principal_stress  # noqa: F401


def _need_stress(inc: Increment) -> None:
    if not inc.has_stress:
        raise CdemInputError(f"increment {inc.number} has no stress columns (sxx syy sxy): run the model "
                             "with calculate_stress = true, or give --columns if they are there", inc.source)


def stress(run: Run, current=-1) -> pd.DataFrame:
    """Stress of every element of increment ``current``.

    Returns
    -------
    DataFrame
        ``element, x_m, y_m, radius_m, layer, sxx_pa, syy_pa, sxy_pa`` and the columns of
        :func:`principal_stress`. NaN for absent elements.
    """
    inc = run[resolve_index(run, current)]
    _need_stress(inc)
    absent = ~inc.present
    sxx, syy, sxy = (np.where(absent, np.nan, inc.column(c)) for c in ("sxx", "syy", "sxy"))
    df = pd.DataFrame(element_columns(inc))
    df["sxx_pa"], df["syy_pa"], df["sxy_pa"] = sxx, syy, sxy
    for k, v in principal_stress(sxx, syy, sxy).items():
        df[k] = v
    df.attrs.update(current=inc.index)
    return df


def region_average_stress(inc: Increment, mask=None, area: str = "bulk") -> dict[str, float]:
    """Average stress of a region of an increment (default: every present non-wall element).

    See :func:`average_stress` for ``area`` (``bulk``: the stress a laboratory measures on the
    region, as used for a biaxial test's sample; ``solid``: the average over the disks' material).
    """
    _need_stress(inc)
    sel = inc.present & ~inc.is_wall
    if mask is not None:
        sel &= np.asarray(mask, dtype=bool)
    try:
        return average_stress(inc.x, inc.y, inc.radius, inc.column("sxx"), inc.column("syy"), inc.column("sxy"),
                              sel, area)
    except CdemInputError as exc:
        raise CdemInputError(exc.reason, inc.source) from None
