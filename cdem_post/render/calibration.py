"""Plots of a biaxial calibration: stress–strain curves and Mohr circles with the envelope."""

from __future__ import annotations

import numpy as np
import pandas as pd

from cdem_post.analysis.calibration import MohrCoulombFit

MPA = 1e6


def plot_stress_strain(ax, curves: pd.DataFrame, points: pd.DataFrame):
    """Differential stress (MPa) against axial strain, one line per run, peaks marked."""
    artists = []
    for k, c in curves.groupby("run"):
        cp = points.loc[points["run"] == k, "confining_pressure_pa"]
        label = f"{cp.iloc[0] / MPA:g} MPa" if len(cp) and np.isfinite(cp.iloc[0]) else f"run {k}"
        (line,) = ax.plot(c["axial_strain"], c["differential_stress_pa"] / MPA, label=label)
        artists.append(line)
    artists.append(ax.scatter(points["axial_strain"], points["differential_stress_pa"] / MPA, color="k",
                              zorder=3, s=18, label="failure (peak)"))
    ax.set_xlabel("axial strain")
    ax.set_ylabel("differential stress σ1 − σ3 (MPa)")
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    return artists


def plot_mohr(ax, points: pd.DataFrame, fit: MohrCoulombFit):
    """Mohr circles at failure and the fitted tangent envelope (MPa)."""
    from matplotlib.patches import Circle

    s1 = points["sigma_1_pa"].to_numpy() / MPA
    s3 = points["sigma_3_pa"].to_numpy() / MPA
    artists = []
    for a, b in zip(s1, s3):
        c = Circle(((a + b) / 2, 0), (a - b) / 2, fill=False, lw=1.2)
        ax.add_patch(c)
        artists.append(c)
    sn = np.linspace(min(0.0, s3.min()), s1.max() * 1.05, 50)
    phi = np.radians(fit.friction_angle_deg)
    (env,) = ax.plot(sn, fit.cohesion_pa / MPA + sn * np.tan(phi), "r-",
                     label=f"C = {fit.cohesion_pa / MPA:.3g} MPa, φ = {fit.friction_angle_deg:.1f}°")
    tn, tt = fit.tangent_points(s1 * MPA, s3 * MPA)
    artists += [env, ax.scatter(tn / MPA, tt / MPA, color="r", s=12, zorder=3)]
    ax.set_aspect("equal")
    ax.set_xlim(min(0.0, s3.min()) - 0.5, s1.max() * 1.08)
    ax.set_ylim(0, (s1 - s3).max() / 2 * 1.3 + 0.5)
    ax.set_xlabel("normal stress σn (MPa)")
    ax.set_ylabel("shear stress τ (MPa)")
    ax.legend(fontsize="small", loc="upper left")
    ax.grid(alpha=0.3)
    return artists


def write_calibration(curves: pd.DataFrame, points: pd.DataFrame, fit: MohrCoulombFit, out_dir) -> list[str]:
    """Write the tables (CSV) and the two plots (PNG) of a biaxial calibration; returns the paths."""
    import os

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from cdem_post.shared.files import write_csv

    paths = [write_csv(curves, os.path.join(out_dir, "biaxial_curves.csv")),
             write_csv(points, os.path.join(out_dir, "failure_points.csv"))]
    for name, plot, args, size in (("stress_strain.png", plot_stress_strain, (curves, points), (7, 5)),
                                   ("mohr_circles.png", plot_mohr, (points, fit), (8, 5))):
        fig = Figure(figsize=size)
        FigureCanvasAgg(fig)
        plot(fig.add_subplot(), *args)
        path = os.path.abspath(os.path.join(out_dir, name))
        fig.savefig(path, dpi=120, bbox_inches="tight")
        paths.append(path)
    return paths
