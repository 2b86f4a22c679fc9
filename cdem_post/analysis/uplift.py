"""Uplift and subsidence: the total vertical displacement of each element (BRIEF §4).

Positive up (red on the map), negative down (blue); :func:`symmetric_limits` gives colour limits
centred at 0 for a diverging map.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from cdem_post.analysis.displacement import displacement_arrays, element_columns
from cdem_post.run import Run
from cdem_post.shared.defaults import DEFAULT_LAG


def uplift(run: Run, current=-1, reference="total", lag: int = DEFAULT_LAG) -> pd.DataFrame:
    """Vertical displacement (m) of every element of increment ``current`` since the reference.

    Returns
    -------
    DataFrame
        ``element, x_m, y_m, radius_m, layer, uplift_m`` (``uy``: > 0 uplift, < 0 subsidence;
        NaN where the element did not exist or was absent at the reference).
    """
    cur, ref, ux, uy, valid = displacement_arrays(run, current, reference, lag)
    df = pd.DataFrame(element_columns(cur))
    df["uplift_m"] = uy
    df.attrs.update(current=cur.index, reference=ref.index)
    return df


def symmetric_limits(values, percentile: float = 100.0) -> tuple[float, float]:
    """Colour limits (−v, v) centred at 0: v = the given percentile of |values| (NaN ignored)."""
    a = np.abs(np.asarray(values, dtype=float))
    a = a[np.isfinite(a)]
    if a.size == 0:
        return (-1.0, 1.0)
    v = float(np.percentile(a, percentile))
    if v == 0:
        v = 1.0
    return (-v, v)
