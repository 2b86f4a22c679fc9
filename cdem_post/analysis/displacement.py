"""Displacement of elements between a reference increment and the current one (BRIEF §4).

- *total*: current vs the increment that ends equilibration (``run.equilibration_increment``;
  the first increment when the run does not say);
- *incremental*: current vs ``lag`` increments before (default 5, clipped at the first);
- or any chosen increment index.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from numba import njit, prange

from cdem_post.errors import CdemInputError
from cdem_post.shared.defaults import DEFAULT_LAG
from cdem_post.run import Increment, Run, is_present

REFERENCE_KINDS = ("total", "incremental")


def resolve_index(run: Run, index, what: str = "increment") -> int:
    """An increment index from an int (negative allowed) or ``"last"``."""
    if isinstance(index, str):
        text = index.strip().lower()
        if text == "last":
            return len(run) - 1
        try:
            index = int(text)
        except ValueError:
            raise CdemInputError(f"{what} {index!r}: expected a 0-based index or 'last'") from None
    n = len(run)
    i = int(index)
    if not -n <= i < n:
        raise CdemInputError(f"{what} {index}: the run has {n} increments (0 to {n - 1}, or 'last')")
    return i % n


def parse_increments(spec: str | None, n: int) -> list[int]:
    """'last' (default), 'all', '3,7,last', a range 'A-B' (inclusive), a slice 'start:stop:step', or a
    comma list of these ('20::10,last') → increment indices (0-based; negative ones count from the end)."""
    spec = (spec or "last").strip().lower()
    if spec == "all":
        return list(range(n))
    out = []
    for tok in spec.split(","):
        tok = tok.strip()
        if ":" in tok:
            try:
                parts = [int(x) if x.strip() else None for x in tok.split(":")]
            except ValueError:
                parts = []
            if not 2 <= len(parts) <= 3:
                raise CdemInputError(f"--increments {spec!r}: a slice is start:stop[:step] of whole numbers (leave "
                                     "stop out for the end: 20::10)")
            out.extend(list(range(n))[slice(*parts)])
            continue
        if tok == "last":
            out.append(n - 1)
            continue
        if "-" in tok[1:]:  # a range A-B (a leading minus is a negative index)
            a_text, b_text = tok[0] + tok[1:].split("-", 1)[0], tok[1:].split("-", 1)[1]
            lo, hi = (parse_increments(t, n)[0] for t in (a_text, b_text))
            if hi < lo:
                raise CdemInputError(f"--increments {spec!r}: the range {tok} runs backwards")
            out.extend(range(lo, hi + 1))
            continue
        try:
            k = int(tok)
        except ValueError:
            raise CdemInputError(f"--increments {spec!r}: expected last, all, indices like 1,5,last, a range "
                                 "like 3-10 or a slice like 2:10:2") from None
        if not -n <= k < n:
            raise CdemInputError(f"--increments: {k} is out of range for a run of {n} increments")
        out.append(k % n)
    return out


def selected_indices(run: Run, increment) -> list[int]:
    """The increments one index or a selection (:func:`parse_increments`) names: sorted 0-based
    indices, each once."""
    if isinstance(increment, (int, np.integer)):
        return [resolve_index(run, int(increment))]
    return sorted(set(parse_increments(str(increment), len(run))))


def resolve_reference(run: Run, current: int, reference="total", lag: int = DEFAULT_LAG) -> int:
    """The index of the reference increment.

    Parameters
    ----------
    reference : "total", "incremental", int or str of an int
        ``total`` → the end of equilibration (or increment 0 when unknown); ``incremental`` →
        ``current - lag`` (at least 0); an index → that increment.
    """
    current = resolve_index(run, current)
    if isinstance(reference, str) and reference.strip().lower() in REFERENCE_KINDS:
        kind = reference.strip().lower()
        if kind == "total":
            eq = run.equilibration_increment
            return 0 if eq is None else eq
        if lag < 1:
            raise CdemInputError(f"lag {lag}: expected at least 1 increment")
        return max(current - lag, 0)
    return resolve_index(run, reference, what="reference")


def paired_displacements(run: Run, current: int, reference: int, include_walls: bool = True):
    """Current and reference increments with the reference's positions and the displacements on the
    current rows, in one parallel pass.

    Returns (cur, ref, x0, y0, ux, uy, valid, use): ``x0, y0`` (m) are NaN for rows beyond the
    reference's row count or absent at either increment, and so are ``ux, uy`` (m); ``valid`` marks
    rows present in both; ``use`` those of them that are not walls (layer <= 0) unless
    ``include_walls``.
    """
    run.check_pair(reference, current)
    cur, ref = run[current], run[reference]
    n = len(cur)
    x0, y0, ux, uy = (np.empty(n) for _ in range(4))  # numpy's large allocations get huge pages
    valid = np.empty(n, np.bool_)
    use = np.empty(n, np.bool_)
    _paired((cur.x, cur.y, cur.radius, cur.arrays[3]), (ref.x, ref.y, ref.radius), include_walls,
            x0, y0, ux, uy, valid, use)
    return cur, ref, x0, y0, ux, uy, valid, use


@njit(cache=True, parallel=True)
def _paired(current, reference, include_walls, x0, y0, ux, uy, valid, use):
    """The outputs of :func:`paired_displacements`, written in place; ``current`` = (x, y, radius,
    layer), ``reference`` = (x, y, radius). (Inputs only in the tuples: numba loses the writes of a
    prange loop to arrays unpacked from a tuple argument.)"""
    cx, cy, cr, clayer = current
    rx, ry, rr = reference
    n = cx.shape[0]
    m = min(rx.shape[0], n)
    for i in prange(n):
        ok = i < m and is_present(cx[i], cy[i], cr[i]) and is_present(rx[i], ry[i], rr[i])
        valid[i] = ok
        use[i] = ok and (include_walls or clayer[i] > 0.0)
        if ok:
            x0[i] = rx[i]
            y0[i] = ry[i]
            ux[i] = cx[i] - rx[i]
            uy[i] = cy[i] - ry[i]
        else:
            x0[i] = np.nan
            y0[i] = np.nan
            ux[i] = np.nan
            uy[i] = np.nan


def displacement_arrays(run: Run, current, reference="total", lag: int = DEFAULT_LAG):
    """(cur, ref, ux, uy, valid) with ux, uy in metres (NaN where not valid)."""
    i = resolve_index(run, current)
    k = resolve_reference(run, i, reference, lag)
    cur, ref, _, _, ux, uy, valid, _ = paired_displacements(run, i, k)
    return cur, ref, ux, uy, valid


def element_columns(inc: Increment) -> dict:
    return {"element": np.arange(len(inc)), "x_m": inc.x, "y_m": inc.y, "radius_m": inc.radius,
            "layer": inc.layer}


def displacement(run: Run, current=-1, reference="total", lag: int = DEFAULT_LAG) -> pd.DataFrame:
    """Displacement of every element of increment ``current`` since the reference.

    Returns
    -------
    DataFrame
        ``element, x_m, y_m, radius_m, layer`` (current state), ``x0_m, y0_m`` (reference
        positions), ``ux_m, uy_m, u_m`` (displacement and its magnitude, metres). NaN where the
        element did not exist or was absent at the reference.
    """
    cur, ref, ux, uy, valid = displacement_arrays(run, current, reference, lag)
    df = pd.DataFrame(element_columns(cur))
    df["x0_m"] = cur.x - ux
    df["y0_m"] = cur.y - uy
    df["ux_m"] = ux
    df["uy_m"] = uy
    df["u_m"] = np.hypot(ux, uy)
    df.attrs.update(current=cur.index, reference=ref.index)
    return df
