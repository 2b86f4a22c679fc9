"""Facts of the model that the engine and the post-processor share (BRIEF §3).

- 24 pre-growth layers of equal thickness, numbered 1 (bottom) to 24 (top); growth strata continue
  the numbering above them; walls are layer 0 (any layer <= 0 is a wall).
- The weak interval: the lowest (``lower``) or highest (``upper``) round(24 × portion / 100)
  pre-growth layers.
"""

from __future__ import annotations

import numpy as np

PREGROWTH_LAYERS = 24
WEAK_INTERVALS = ("none", "lower", "upper")


def weak_layers(layer, where: str, portion_percent: float) -> np.ndarray:
    """True for elements of the weak interval ``where`` (none | lower | upper) of ``portion_percent``
    % of the pre-growth layers, from their layer numbers."""
    layer = np.asarray(layer)
    if where not in ("lower", "upper"):
        return np.zeros(layer.shape, bool)
    n = int(round(PREGROWTH_LAYERS * float(portion_percent) / 100.0))
    if where == "lower":
        return (layer >= 1) & (layer <= n)
    return (layer > PREGROWTH_LAYERS - n) & (layer <= PREGROWTH_LAYERS)
