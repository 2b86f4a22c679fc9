"""Pictures of an ensemble (:mod:`cdem_post.ensembles`): the members' faults over the fraction of
members that localise at each place, the measures against displacement, and two ensembles' differences."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd

TRACE_COLORS = ("#e6194b", "#3cb44b", "#4363d8", "#f58231", "#911eb4", "#42d4f4", "#f032e6", "#9a6324",
                "#000075", "#808000")


def _figure(width_in: float, height_in: float):
    from matplotlib.figure import Figure

    return Figure(figsize=(width_in, height_in), layout="constrained")


def localised_fraction(masks) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """The fraction of the members (their :class:`~cdem_post.analysis.structures.rules.Localised`)
    localised at each pixel of a grid covering all of them (the coarsest member's pixel); returns the
    image and its extent (x0, x1, y0, y1) in metres."""
    pixel = max(m.pixel_m for m in masks)
    x0 = min(m.x0_m for m in masks)
    y0 = min(m.y0_m for m in masks)
    x1 = max(m.x0_m + m.mask.shape[1] * m.pixel_m for m in masks)
    y1 = max(m.y0_m + m.mask.shape[0] * m.pixel_m for m in masks)
    nx, ny = int(np.ceil((x1 - x0) / pixel)), int(np.ceil((y1 - y0) / pixel))
    xc, yc = np.meshgrid(x0 + (np.arange(nx) + 0.5) * pixel, y0 + (np.arange(ny) + 0.5) * pixel)
    fraction = np.mean([m.at(xc, yc) for m in masks], axis=0)
    return fraction, (x0, x0 + nx * pixel, y0, y0 + ny * pixel)


def horizon_envelopes(horizons: list[pd.DataFrame], samples: int = 400) -> dict:
    """Per horizon: (x, lowest y, highest y) over the members (m), where at least half of them have it."""
    every = pd.concat(horizons, ignore_index=True) if horizons else pd.DataFrame()
    if every.empty:
        return {}
    x = np.linspace(every["x_m"].min(), every["x_m"].max(), samples)
    out = {}
    for h in sorted(every["horizon"].unique()):
        ys = []
        for hz in horizons:
            y = np.full(x.size, np.nan)
            for _, piece in hz[hz["horizon"] == h].groupby("piece"):
                px, py = piece["x_m"].to_numpy(), piece["y_m"].to_numpy()
                o = np.argsort(px)
                px, py = px[o], py[o]
                inside = (x >= px[0]) & (x <= px[-1])
                y[inside] = np.fmax(y[inside], np.interp(x[inside], px, py))
            ys.append(y)
        ys = np.array(ys)
        enough = np.isfinite(ys).sum(axis=0) >= max(1, len(horizons) / 2)
        with warnings.catch_warnings():  # columns no member covers are all-NaN
            warnings.simplefilter("ignore", RuntimeWarning)
            lo, hi = np.nanmin(ys, axis=0), np.nanmax(ys, axis=0)
        lo[~enough], hi[~enough] = np.nan, np.nan
        out[int(h)] = (x, lo, hi)
    return out


def draw_ensemble(results, number: int, member_faults: pd.DataFrame, path: str, title: str = "") -> str:
    """Every member's fault traces (a colour per member, each labelled with its ensemble fault) over
    the fraction of members localised at each place, with the horizons' envelopes; writes ``path``."""
    masks = [r.localised[number] for r in results if number in r.localised]
    hz = [r.horizons[r.horizons["number"] == number] for r in results]
    envelopes = horizon_envelopes([h for h in hz if len(h)])
    if masks:
        fraction, extent = localised_fraction(masks)
    else:
        fraction, extent = None, None
    xs = [xy[:, 0] for r in results for (n, _), xy in r.traces.items() if n == number]
    if extent is None:
        allx = np.concatenate(xs) if xs else np.array([0.0, 1.0])
        extent = (allx.min(), allx.max(), 0.0, 1.0)
    width = extent[1] - extent[0]
    height = extent[3] - extent[2]
    fig = _figure(11.0, float(np.clip(11.0 * height / max(width, 1e-9) + 1.2, 2.5, 9.0)))
    ax = fig.add_subplot()
    if fraction is not None:
        im = ax.imshow(np.where(fraction > 0, fraction, np.nan), origin="lower", extent=extent, cmap="YlOrRd",
                       vmin=0, vmax=1, interpolation="nearest", zorder=1)
        fig.colorbar(im, ax=ax, shrink=0.8, label="fraction of members whose γmax localises here")
    for h, (x, lo, hi) in envelopes.items():
        ax.fill_between(x, lo, hi, color="0.35", alpha=0.35, lw=0, zorder=2)
        ax.plot(x, lo, color="0.25", lw=0.3, zorder=2)
        ax.plot(x, hi, color="0.25", lw=0.3, zorder=2)
    labelled = set()
    for k, r in enumerate(results):
        color = TRACE_COLORS[k % len(TRACE_COLORS)]
        first = True
        for (n, fid), xy in r.traces.items():
            if n != number:
                continue
            ax.plot(xy[:, 0], xy[:, 1], color=color, lw=1.4, zorder=4, label=r.name if first else None)
            first = False
            if len(member_faults):
                e = member_faults[(member_faults["member"] == r.name) & (member_faults["fault"] == fid)]
                if len(e) and int(e["ensemble_fault"].iloc[0]) not in labelled:
                    labelled.add(int(e["ensemble_fault"].iloc[0]))
                    ax.annotate(f"E{int(e['ensemble_fault'].iloc[0])}", xy[0], xytext=(3, 5),
                                textcoords="offset points", fontsize=8, zorder=5,
                                bbox={"facecolor": "white", "alpha": 0.8, "pad": 1.2, "edgecolor": "none"})
    ax.set_aspect("equal")
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3] + 0.08 * height)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper right", fontsize=7, ncols=min(len(results), 5), framealpha=0.8)
    ax.set_title(title + " — grey bands: the horizons' envelopes", fontsize=9)
    fig.savefig(path, dpi=110)
    return path


def draw_measures(summary: pd.DataFrame, measures, path: str, title: str = "") -> str:
    """The measures against boundary displacement: the mean, its 95 % interval and the members' range."""
    have = [m for m in measures if (summary["measure"] == m).any() and summary.loc[summary["measure"] == m, "n"].max() > 0]
    cols = 3
    rows = max(1, int(np.ceil(len(have) / cols)))
    fig = _figure(11.0, 2.6 * rows)
    for k, m in enumerate(have):
        ax = fig.add_subplot(rows, cols, k + 1)
        s = summary[summary["measure"] == m].sort_values("displacement_m")
        d = s["displacement_m"].to_numpy()
        ax.fill_between(d, s["min"], s["max"], color="C0", alpha=0.15, lw=0, label="range")
        ax.fill_between(d, s["ci_low"], s["ci_high"], color="C0", alpha=0.35, lw=0, label="95 % interval")
        ax.plot(d, s["mean"], color="C0", lw=1.5, label="mean")
        ax.set_title(m, fontsize=9)
        ax.set_xlabel("boundary displacement (m)", fontsize=8)
        ax.tick_params(labelsize=7)
        if k == 0:
            ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=100)
    return path


def draw_comparison(table: pd.DataFrame, path: str, title: str) -> str:
    """Each measure's B − A with its 95 % interval, in units of the pooled range of the two
    ensembles' means (so that measures of different units share one axis); the values written beside."""
    t = table[np.isfinite(table["difference"])].reset_index(drop=True)
    fig = _figure(9.0, 0.32 * max(len(t), 3) + 1.2)
    ax = fig.add_subplot()
    for k, r in t.iterrows():
        scale = max(abs(r["mean_a"]), abs(r["mean_b"]), 1e-12)
        lo, hi = r["ci_low"] / scale, r["ci_high"] / scale
        color = "C3" if r["differs"] else "0.4"
        if np.isfinite(lo):
            ax.plot([lo, hi], [k, k], color=color, lw=2)
        ax.plot(r["difference"] / scale, k, "o", color=color)
        ax.annotate(f"{r['difference']:+.3g} [{r['ci_low']:+.3g}, {r['ci_high']:+.3g}], p={r['p_value']:.2g}",
                    (1.02, k), xycoords=("axes fraction", "data"), fontsize=7, va="center", color=color)
    ax.axvline(0, color="k", lw=0.8)
    ax.set_yticks(range(len(t)), t["measure"], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("(B − A) / the larger |mean|; red: differs (interval excludes 0, p ≤ 0.05)", fontsize=8)
    ax.set_title(title, fontsize=10)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    return path
