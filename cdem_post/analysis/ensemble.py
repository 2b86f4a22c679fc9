"""Ensembles: the same set-up over packing seeds, its structures as spreads (docs/ENSEMBLES.md).

The statistics of one measure over an ensemble's members (:func:`summarise`: mean, standard deviation,
range and a 95 % percentile-bootstrap interval of the mean), the difference of two ensembles
(:func:`difference`: B − A with a bootstrap interval and a two-sided permutation p-value), the scalar
measures of one member's structures (:func:`member_measures`), and faults matched across members
(:func:`match_faults`). Nothing here reads folders or writes files (:mod:`cdem_post.ensembles` does).

**When two ensembles differ.** A percentile-bootstrap interval of a difference of means is too
narrow for a handful of members: with three seeds a side, one in five comparisons of two ensembles
drawn from the same population has an interval that excludes zero, with five to eight one in ten
(measured, ``tests/post/test_ensemble.py``). So :func:`difference` says ``differs`` only where the
interval excludes zero **and** the exact (or, beyond 20,000 splits, randomised) permutation test of
the difference of means gives p ≤ ``alpha`` (0.05): the false-positive rate is then at most alpha.
With three members a side the smallest two-sided p-value is 0.1 (20 ways to split six members), so
three seeds can never show a difference at 5 % two-sided; four a side reach 0.029. A statement of a
direction ("steeper", "narrower") is tested one-sided (``alternative``), where three a side reach
0.05 when the two ensembles do not overlap.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats
from scipy.optimize import linear_sum_assignment

#: the interval's level and the test's level
LEVEL = 0.95
ALPHA = 0.05
RESAMPLES = 4999

#: per-increment figures of the structure table (:func:`cdem_post.analysis.structure`) that an ensemble summarises
STRUCTURE_MEASURES = ("faults", "active_faults", "surface_slope_deg", "surface_relief_m", "thrusts", "backthrusts",
                      "thrust_spacing_m", "front_x_m", "wedge_surface_slope_deg", "taper_deg", "graben_width_m",
                      "graben_depth_m", "limb_dip_deg", "structural_relief_m")
#: measures made here from each increment's faults (docs/ENSEMBLES.md defines each)
FAULT_MEASURES = ("normal_faults", "reverse_faults", "normal_dip_deg", "reverse_dip_deg", "max_throw_m",
                  "zone_width_m", "deepest_tip_depth_m", "forward_breaking", "localised_fraction", "graben")
MEASURES = STRUCTURE_MEASURES + FAULT_MEASURES
#: the columns of a measure's summary
SUMMARY = ("n", "mean", "sd", "min", "max", "ci_low", "ci_high")


def _bootstrap_interval(data: tuple, statistic, seed: int) -> tuple[float, float]:
    if any(np.ptp(d) == 0 for d in data) and all(np.ptp(d) == 0 for d in data):
        v = float(statistic(*data, axis=-1))
        return v, v
    res = stats.bootstrap(data, statistic, n_resamples=RESAMPLES, confidence_level=LEVEL, method="percentile",
                          vectorized=True, random_state=seed)
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def _mean(a, axis=-1):
    return np.mean(a, axis=axis)


def _shift(a, b, axis=-1):
    return np.mean(b, axis=axis) - np.mean(a, axis=axis)


def summarise(values, seed: int = 0) -> dict:
    """``n, mean, sd, min, max, ci_low, ci_high`` of the finite values (sd with n − 1; the interval a
    95 % percentile bootstrap of the mean, NaN with fewer than two values)."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    out = dict.fromkeys(SUMMARY, np.nan)
    out["n"] = int(v.size)
    if v.size == 0:
        return out
    out.update(mean=float(v.mean()), min=float(v.min()), max=float(v.max()))
    if v.size >= 2:
        out["sd"] = float(v.std(ddof=1))
        out["ci_low"], out["ci_high"] = _bootstrap_interval((v,), _mean, seed)
    return out


def difference(a, b, seed: int = 0, alpha: float = ALPHA, alternative: str = "two-sided") -> dict:
    """B − A of two ensembles' values of one measure (module docstring): ``n_a, n_b, mean_a, mean_b,
    difference, ci_low, ci_high, p_value, differs``.

    ``alternative`` "greater" or "less" tests a stated direction (B − A > 0 or < 0: one-sided p, and
    ``differs`` only for a difference of that sign), e.g. "sedimentation gives steeper faults"."""
    if alternative not in ("two-sided", "greater", "less"):
        raise ValueError(f"alternative {alternative!r}: expected two-sided, greater or less")
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    out = {"n_a": int(a.size), "n_b": int(b.size), "mean_a": float(a.mean()) if a.size else np.nan,
           "mean_b": float(b.mean()) if b.size else np.nan, "difference": np.nan, "ci_low": np.nan,
           "ci_high": np.nan, "p_value": np.nan, "differs": False}
    if a.size == 0 or b.size == 0:
        return out
    out["difference"] = out["mean_b"] - out["mean_a"]
    if a.size < 2 or b.size < 2:
        return out
    out["ci_low"], out["ci_high"] = _bootstrap_interval((a, b), _shift, seed)
    if np.ptp(np.concatenate([a, b])) == 0:
        out["p_value"] = 1.0
    else:
        test = stats.permutation_test((a, b), _shift, permutation_type="independent", vectorized=True,
                                      n_resamples=20000, alternative=alternative, random_state=seed)
        out["p_value"] = float(test.pvalue)
    excludes = {"two-sided": out["ci_low"] > 0 or out["ci_high"] < 0, "greater": out["ci_low"] > 0,
                "less": out["ci_high"] < 0}[alternative]
    out["differs"] = bool(excludes and out["p_value"] <= alpha)
    return out


def _weighted(values, weights) -> float:
    v, w = np.asarray(values, float), np.asarray(weights, float)
    ok = np.isfinite(v) & np.isfinite(w) & (w > 0)
    if not ok.any():
        return float(np.mean(v[np.isfinite(v)])) if np.isfinite(v).any() else np.nan
    return float(np.average(v[ok], weights=w[ok]))


def _base_depth(row, surface_y: float) -> float:
    return surface_y - row["y_base_m"] if np.isfinite(surface_y) else np.nan


def member_measures(result, flat_dip_deg: float = 15.0, areas: dict | None = None) -> pd.DataFrame:
    """One row per increment of a member's structure analysis (:class:`cdem_post.analysis.Structure`):
    ``increment, number, displacement_m`` and :data:`MEASURES`.

    ``areas`` maps an increment to its free elements' area (m²), for ``localised_fraction``.
    """
    rows = []
    faults = result.faults
    history = result.fault_history.set_index("fault") if len(result.fault_history) else None
    for _, s in result.structure.iterrows():
        f = faults[faults["increment"] == s["increment"]]
        ramp = f[f["dip_deg"] > flat_dip_deg]
        normal = ramp[ramp["sense"] == "normal"]
        reverse = ramp[ramp["sense"] == "reverse"]
        row = {"increment": int(s["increment"]), "number": int(s["number"]), "displacement_m": float(s["displacement_m"])}
        row.update({k: float(s[k]) if pd.notna(s[k]) else np.nan for k in STRUCTURE_MEASURES})
        top = result.surface[result.surface["increment"] == s["increment"]]["y_m"]
        surface_y = float(top.max()) if len(top) else np.nan
        row.update(normal_faults=len(normal), reverse_faults=len(reverse),
                   normal_dip_deg=_weighted(normal["dip_deg"], normal["throw_m"]) if len(normal) else np.nan,
                   reverse_dip_deg=_weighted(reverse["dip_deg"], reverse["throw_m"]) if len(reverse) else np.nan,
                   max_throw_m=float(f["throw_m"].max()) if len(f) else 0.0,
                   zone_width_m=_weighted(f["zone_width_m"], f["throw_m"]) if len(f) else np.nan,
                   deepest_tip_depth_m=float(max(_base_depth(r, surface_y) for _, r in f.iterrows())) if len(f) else np.nan,
                   graben=float(np.isfinite(row["graben_width_m"])))
        row["forward_breaking"] = _forward_breaking(reverse, history, s.get("hinterland", ""))
        loc = result.localised.get(int(s["increment"]))
        area = (areas or {}).get(int(s["increment"]))
        row["localised_fraction"] = (float(loc.mask.sum() * loc.pixel_m ** 2 / area)
                                     if loc is not None and area else np.nan)
        rows.append(row)
    return pd.DataFrame(rows, columns=["increment", "number", "displacement_m", *MEASURES])


def _forward_breaking(reverse: pd.DataFrame, history, hinterland: str) -> float:
    """Spearman's rank correlation of the forethrusts' nucleation (displacement) with their distance
    from the backstop: +1 for a sequence where each new thrust forms in front of the older ones."""
    if history is None or hinterland not in ("+x", "-x"):
        return np.nan
    fore = reverse[reverse["dips_towards"] == hinterland]
    if len(fore) < 3:
        return np.nan
    born = history.loc[fore["fault"], "nucleated_displacement_m"].to_numpy(float)
    towards_front = -fore["x_top_m"].to_numpy(float) if hinterland == "+x" else fore["x_top_m"].to_numpy(float)
    if np.ptp(born) == 0 or np.ptp(towards_front) == 0:
        return np.nan
    return float(stats.spearmanr(born, towards_front).statistic)


def _kind(row) -> tuple:
    """What must agree for two faults to be one: dip direction and sense (sub-vertical: the side down)."""
    if row["sense"] == "subvertical":
        return ("subvertical", row["down_to"])
    return (row["sense"], row["dips_towards"])


def match_faults(faults: pd.DataFrame, gate_m: float) -> pd.Series:
    """Ensemble fault numbers (1, 2, ... from −x to +x) for the faults of several members at one
    displacement (columns ``member, x_top_m, y_top_m, x_base_m, y_base_m, sense, dips_towards,
    down_to``); 0 for none.

    Two faults are one when they agree in dip direction and sense and their tops and bases lie on
    average within ``gate_m`` of each other; each member gives an ensemble fault at most one of its
    faults (one-to-one, Hungarian). Members are taken from the one with most faults, each matched to
    the ensemble faults' mean ends so far; a second pass matches every member again to the final
    means, so that the result does not depend on the order.
    """
    if faults.empty:
        return pd.Series([], dtype=int)
    ends = faults[["x_top_m", "y_top_m", "x_base_m", "y_base_m"]].to_numpy(float)
    kinds = [_kind(r) for _, r in faults.iterrows()]
    members = faults["member"].to_numpy()
    order = sorted(pd.unique(members), key=lambda m: (-(members == m).sum(), str(m)))

    def assign(centres, centre_kinds):
        label = np.full(len(faults), -1)
        for m in order:
            idx = np.flatnonzero(members == m)
            if centres:
                c = np.asarray(centres)
                cost = 0.5 * (np.hypot(*(ends[idx, None, :2] - c[None, :, :2]).transpose(2, 0, 1))
                              + np.hypot(*(ends[idx, None, 2:] - c[None, :, 2:]).transpose(2, 0, 1)))
                same = np.array([[kinds[i] == k for k in centre_kinds] for i in idx])
                cost = np.where(same & (cost <= gate_m), cost, np.inf)
                big = np.where(np.isfinite(cost), cost, 1e18)
                rows, cols = linear_sum_assignment(big)
                for r_, c_ in zip(rows, cols):
                    if np.isfinite(cost[r_, c_]):
                        label[idx[r_]] = c_
            for i in idx:
                if label[i] < 0:
                    label[i] = len(centres)
                    centres.append(ends[i].copy())
                    centre_kinds.append(kinds[i])
            for c_ in set(label[idx]):
                centres[c_] = ends[label == c_].mean(axis=0)
        return label, centres, centre_kinds

    label, centres, centre_kinds = assign([], [])
    label, _, _ = assign([centres[k] for k in sorted(set(label))], [centre_kinds[k] for k in sorted(set(label))])
    used = sorted(set(label), key=lambda k: ends[label == k, 0].mean())
    number = {k: n + 1 for n, k in enumerate(used)}
    return pd.Series([number[k] for k in label], index=faults.index, dtype=int)


def fault_statistics(faults: pd.DataFrame, members: int, seed: int = 0) -> pd.DataFrame:
    """Per ensemble fault (``ensemble_fault`` from :func:`match_faults`) of one displacement: in how
    many members it appears and its frequency, its kind, and the summaries of its top, dip, throw and heave."""
    rows = []
    for k, g in faults.groupby("ensemble_fault"):
        row = {"ensemble_fault": int(k), "members": int(g["member"].nunique()),
               "frequency": g["member"].nunique() / members, "sense": g["sense"].mode().iloc[0],
               "dips_towards": g["dips_towards"].mode().iloc[0], "down_to": g["down_to"].mode().iloc[0]}
        for col in ("x_top_m", "dip_deg", "throw_m", "heave_m"):
            row.update({f"{col}_{k2}": v for k2, v in summarise(g[col], seed).items() if k2 != "n"})
        rows.append(row)
    return pd.DataFrame(rows)


def summary_table(table: pd.DataFrame, by: list[str], seed: int = 0) -> pd.DataFrame:
    """Long table: per group of ``by`` (e.g. set-up and displacement) and per measure, :data:`SUMMARY`."""
    rows = []
    for key, g in table.groupby(by, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        for m in MEASURES:
            if m in g:
                rows.append({**dict(zip(by, key)), "measure": m, **summarise(g[m], seed)})
    return pd.DataFrame(rows, columns=[*by, "measure", *SUMMARY])
