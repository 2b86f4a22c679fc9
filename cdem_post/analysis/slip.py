"""Slip between neighbours: the displacement jump across pairs of elements that touched in the
reference (docs/STRUCTURE.md §2).

Two free elements are **reference neighbours** when their centres lay within ``reach`` (1.25) times
the sum of their radii in the reference increment (contact, or nearly). For each such pair present
in both increments, the relative displacement Δu = u_j − u_i (m) splits into its component along
the reference line between them (``along_m``: + when they moved apart) and across it (``across_m``:
+ counter-clockwise about i). A pair on either side of a sharp fault slips past its partner by the
fault's slip, whatever its size — where the least-squares strain of an element whose neighbourhood
straddles the fault turns inside out (det F ≤ 0) or is ill conditioned.

Per element:

- ``neighbour_slip_m``: the largest |Δu| (m) to its reference neighbours;
- ``neighbour_strain``: the largest |Δu| / d over them (d: the pair's reference distance), a strain:
  about γ in a homogeneous simple shear γ, the slip over the element size across a sharp fault.

NaN where an element has no reference neighbour present in both increments. (An element on a face
that its neighbours left, a fault scarp, has a jump too: the structure analysis leaves out the
elements on the model's outline.)
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from cdem_post.analysis.displacement import paired_displacements, resolve_index, resolve_reference
from cdem_post.run import Run

REACH = 1.25


def reference_pairs(run: Run, reference: int, reach: float = REACH) -> np.ndarray:
    """(n, 2) row indices of the reference neighbours among the free elements of increment
    ``reference`` (module docstring), remembered by the run."""

    def compute():
        ref = run[reference]
        use = np.flatnonzero(ref.present & ~ref.is_wall)
        if use.size < 2:
            return {"pairs": np.empty((0, 2), np.int64)}
        r = ref.radius[use]
        pts = np.column_stack([ref.x[use], ref.y[use]])
        pairs = cKDTree(pts).query_pairs(reach * 2.0 * float(r.max()), output_type="ndarray")
        d = np.hypot(*(pts[pairs[:, 1]] - pts[pairs[:, 0]]).T)
        keep = d <= reach * (r[pairs[:, 0]] + r[pairs[:, 1]])
        return {"pairs": use[pairs[keep]].astype(np.int64)}

    return run.remembered(("reference_pairs", reference, reference, reach), compute)["pairs"]


def pair_slip(run: Run, current: int, reference: int, reach: float = REACH) -> dict:
    """The pairs (``i``, ``j``: rows) of reference neighbours present at both increments, and their
    ``along_m``, ``across_m`` and reference distance ``distance_m`` (module docstring)."""
    pairs = reference_pairs(run, reference, reach)
    _, _, x0, y0, ux, uy, _, use = paired_displacements(run, current, reference, include_walls=False)
    i, j = pairs[:, 0], pairs[:, 1]
    both = use[i] & use[j]
    i, j = i[both], j[both]
    bx, by = x0[j] - x0[i], y0[j] - y0[i]
    d = np.hypot(bx, by)
    dux, duy = ux[j] - ux[i], uy[j] - uy[i]
    return {"i": i, "j": j, "distance_m": d, "along_m": (dux * bx + duy * by) / d,
            "across_m": (duy * bx - dux * by) / d}


def neighbour_slip(run: Run, current=-1, reference="total", lag: int | None = None, reach: float = REACH) -> dict:
    """Per element of the current increment: ``neighbour_slip_m`` and ``neighbour_strain`` (module
    docstring), remembered by the run."""
    from cdem_post.shared.defaults import DEFAULT_LAG

    i = resolve_index(run, current)
    k = resolve_reference(run, i, reference, DEFAULT_LAG if lag is None else lag)

    def compute():
        p = pair_slip(run, i, k, reach)
        n = len(run[i])
        jump = np.hypot(p["along_m"], p["across_m"])
        slip = np.full(n, -np.inf)
        strain = np.full(n, -np.inf)
        for rows in (p["i"], p["j"]):
            np.maximum.at(slip, rows, jump)
            np.maximum.at(strain, rows, jump / p["distance_m"])
        return {"neighbour_slip_m": np.where(slip >= 0, slip, np.nan),
                "neighbour_strain": np.where(strain >= 0, strain, np.nan)}

    return run.remembered(("neighbour_slip", i, k, reach), compute)
