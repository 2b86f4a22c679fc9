"""The measured structures drawn over an increment: fault traces labelled with dip and throw, the
horizons and the surface (:func:`cdem_post.analysis.structure`)."""

from __future__ import annotations

import numpy as np
from matplotlib.collections import LineCollection

FAULT_COLOR = "#00e5ff"
INACTIVE_COLOR = "#7f8c8d"


def fault_label(row) -> str:
    """'F3 62° 410 m': identity, mean dip and throw of a fault row."""
    throw = row["throw_m"]
    return f"F{int(row['fault'])} {row['dip_deg']:.0f}°" + (f" {throw:,.0f} m" if np.isfinite(throw) else "")


def draw_faults(ax, faults, labels: bool = True, linewidth: float = 2.5):
    """Fault traces (the ``geometry`` of rows of ``Structure.faults``) as lines with a dark casing so
    they read over any colouring; active faults in cyan, inactive grey; each labelled at its top.
    Returns the artists added."""
    import matplotlib.patheffects as pe

    artists = []
    if len(faults) == 0:
        return artists
    for _, row in faults.iterrows():
        xy = np.asarray(row["geometry"].coords)
        color = FAULT_COLOR if row["active"] else INACTIVE_COLOR
        (line,) = ax.plot(xy[:, 0], xy[:, 1], color=color, lw=linewidth, solid_capstyle="round", zorder=6,
                          path_effects=[pe.Stroke(linewidth=linewidth + 2, foreground="k"), pe.Normal()])
        artists.append(line)
        if labels:
            artists.append(ax.annotate(fault_label(row), xy[0], xytext=(4, 6), textcoords="offset points", fontsize=8,
                                       color="k", zorder=7, bbox={"facecolor": "white", "alpha": 0.8,
                                                                  "edgecolor": color, "pad": 1.5}))
    return artists


def draw_horizons(ax, horizons, color="k", linewidth: float = 0.9):
    """The horizons (rows of ``Structure.horizons``) as thin lines, one per piece; returns the artist."""
    if len(horizons) == 0:
        return []
    segs = [g[["x_m", "y_m"]].to_numpy() for _, g in horizons.groupby(["horizon", "piece"], sort=False)]
    lc = LineCollection(segs, colors=color, linewidths=linewidth, zorder=5, alpha=0.8)
    ax.add_collection(lc)
    return [lc]


def plot_throw_history(ax, result, x: str = "displacement_m"):
    """Each fault's throw (m) against the boundary displacement (or increment, when the run does not
    give displacements) as lines with markers, one per fault identity; returns the lines."""
    faults = result.faults
    if len(faults) == 0 or faults[x].isna().all():
        x = "increment"
    lines = []
    for fid, g in faults.groupby("fault"):
        g = g.sort_values("increment")
        (line,) = ax.plot(g[x].astype(float), g["throw_m"], "o-", ms=3, label=f"F{int(fid)}")
        lines.append(line)
    ax.set_xlabel("boundary displacement (m)" if x == "displacement_m" else "increment")
    ax.set_ylabel("throw (m)")
    if lines:
        ax.legend(fontsize=8, ncol=max(1, len(lines) // 8 + 1))
    ax.grid(alpha=0.3)
    return lines
