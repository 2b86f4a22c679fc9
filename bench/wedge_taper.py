"""Cohesionless wedges against the exact critical taper (Dahlen 1984), on both bases (docs/VALIDATION.md §7).

1. The bulk friction angle of the wedges' material (cohesionless, μ 0.25, default radii, 1000 m):
   biaxial tests at 5, 15 and 30 MPa confining pressure; φ at the peak (the Mohr-Coulomb fit, C
   free) and at the residual (sin φ = (σ1 − σ3) / (σ1 + σ3) averaged over axial strain 0.15–0.2).
2. Wedges: a 30 × 1.5 km layer of that material shortened 7 km by the right wall over a base of set
   friction 0.2, 0.3, 0.4, each on cdem's row of disks and on the smooth base (``cdem-engine run``,
   as a user runs it). Each run measures its base's effective friction at the start
   (``effective_base_friction`` in model_parameters.txt, at its own normal stress).
3. At the last increment: the wedge read off the surface (:func:`cdem_post.analysis.taper.surface_wedge`:
   a planar slope from the crest meeting the foreland's level at the front), the structure command's
   figures (surface slope α between backstop and front, taper, front), and the critical taper for
   (φ peak, φ residual) and the base's effective friction. From wall_forces.csv the force balance:
   the backstop's push against the base's shear, the far wall's and the viscous damping's share
   (the sum of the forces on all walls is what the damping −ν v takes: the elements are not
   accelerating).

Prints the tables, writes the pictures to --figures (docs/validation/wedges/) and ends on
``wedge_slope_excess_smooth_deg: X`` (the smooth base's mean measured slope minus the critical taper
for the peak φ and the measured base friction).

    python bench/wedge_taper.py [--work DIR] [--figures DIR] [--seeds 1,2,3] [--quick]

About 10 minutes on 2 cores (six set-ups × three seeds, runs of 2,747 elements and 380,000 steps each; the
table gives mean ± sd over the seeds, the pictures seed 1). ``--quick``: one tiny
wedge, no biaxial tests (a fixed φ), no pictures.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)

FRICTIONS = (0.2, 0.3, 0.4)
BASES = ("disks", "smooth")
WEDGE = ["boundary=detachment", "width=30", "height=1.5", "cohesion=0", "friction=0.25", "total_time=10740",
         "equilibration_time=800", "display_interval=500", "calculate_stress=true", "tall_walls=true",
         "first_slip=true"]
QUICK = ["boundary=detachment", "width=6", "height=1", "unit_scaling=100", "cohesion=0", "friction=0.25",
         "total_time=1220", "equilibration_time=20", "display_interval=50", "calculate_stress=true", "tall_walls=true"]
BIAXIAL = ["boundary=biaxial", "gravity=0", "total_time=2220", "equilibration_time=800", "display_interval=0.01",
           "calculate_stress=true", "wall_friction=0", "cohesion=0", "friction=0.25"]
PRESSURES_MPA = (5, 15, 30)
QUICK_PHI_DEG = 30.0


def engine(sets, out):
    """``cdem-engine run`` of these --set values into ``out`` (kept when it completed before with the same
    runtime)."""
    from cdem_engine.runtime import format_runtime, read_runtime

    wanted = format_runtime(read_runtime(None, sets), "")
    done_before = os.path.join(out, "run_complete.txt")
    if os.path.exists(done_before) and format_runtime(read_runtime(os.path.join(out, "runtime.txt")), "") == wanted:
        return out
    exe = os.path.join(os.path.dirname(sys.executable), "cdem-engine")
    cmd = [exe, "run", "--out", out, "--no-progress"] + sum((["--set", s] for s in sets), [])
    subprocess.run(["rm", "-rf", out], check=True)
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode:
        sys.exit(f"{' '.join(cmd)} failed:\n{done.stderr[-2000:]}")
    return out


def friction_angles(work):
    """(φ peak from the Mohr-Coulomb fit, its cohesion in Pa, φ residual) of the cohesionless material."""
    import pandas as pd

    import cdem_post
    from cdem_post.analysis.calibration import biaxial_calibration

    runs = [cdem_post.open(engine(BIAXIAL + [f"confining_pressure={p}e6"], os.path.join(work, f"biaxial_P{p}")))
            for p in PRESSURES_MPA]
    _, points, fit = biaxial_calibration(runs)
    residual = []
    for p in PRESSURES_MPA:
        t = pd.read_csv(os.path.join(work, f"biaxial_P{p}", "biaxial.csv"))
        late = t[t["axial_strain"] >= 0.15]
        s1, s3 = late["axial_stress_pa"], late["confining_pressure_pa"]
        residual.append(float(np.degrees(np.arcsin(np.mean((s1 - s3) / (s1 + s3))))))
    return fit.friction_angle_deg, fit.cohesion_pa, float(np.mean(residual)), residual


def measure(folder):
    """The wedge of a run's last increment: the surface fit, the structure command's row, the forces."""
    import pandas as pd

    import cdem_post
    from cdem_post.analysis.structures import structure
    from cdem_post.analysis.taper import surface_wedge
    from cdem_post.shared.geometry import envelope

    run = cdem_post.open(folder)
    inc = run[-1]
    free = inc.present & ~inc.is_wall
    r = float(inc.radius[free].max())
    xs, top, _, _ = envelope(inc.x, inc.y, inc.radius, free, "top", spacing_m=0.5 * r)
    back = float(inc.x[free].max())
    front, slope, crest_x, crest_y, foreland = surface_wedge(np.column_stack([xs, top]), back, 8 * r, 2 * r)
    row = structure(run, "last", progress=False).structure.iloc[-1]
    forces = pd.read_csv(os.path.join(folder, "wall_forces.csv")).iloc[-1]
    fx = {k[:-len("_fx_n_per_m")]: float(v) for k, v in forces.items() if str(k).endswith("_fx_n_per_m")}
    push = fx["right"]  # the elements push the backstop towards +x
    base_shear = -fx["base"]  # the base holds the elements back (towards +x)
    damping = sum(fx.values())  # −Σ wall forces on the elements = what the damping takes
    params = run.parameters
    mass = np.pi * inc.radius ** 2 * float(params["density_kg_per_m3"])
    lo, hi = sorted((front, back))
    in_wedge = free & (inc.x >= lo) & (inc.x <= hi)
    wedge_weight = float(mass[in_wedge].sum()) * float(params["gravity_m_per_s2"])
    return dict(wedge_weight_n=wedge_weight, folder=folder, surface=np.column_stack([xs, top]), front_x_m=front, slope_deg=slope,
                crest_x_m=crest_x, crest_y_m=crest_y, foreland_y_m=foreland, back_x_m=back,
                structure_slope_deg=float(row["wedge_surface_slope_deg"]), structure_taper_deg=float(row["taper_deg"]),
                structure_front_x_m=float(row["front_x_m"]), structure_thrusts=int(row["thrusts"]),
                push_n=push, base_shear_n=base_shear, far_wall_n=-fx["left"], damping_n=damping,
                effective_base_friction=float(params["effective_base_friction"]),
                effective_base_friction_sd=float(params["effective_base_friction_sd"]),
                base_normal_n=-float(forces["base_fy_n_per_m"]), increment=run[-1], parameters=params)


def picture(m, alpha_c, path, title):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cdem_post.render.elements import draw_elements, layer_colors

    fig, ax = plt.subplots(figsize=(12, 3.4))
    draw_elements(ax, m["increment"], layer_colors(m["increment"], m["parameters"]))
    s = m["surface"]
    ax.plot(s[:, 0], s[:, 1], color="k", lw=0.6)
    t = np.tan(np.radians(m["slope_deg"]))
    xs = np.array([m["front_x_m"], m["crest_x_m"]])
    ax.plot(xs, m["foreland_y_m"] + t * np.abs(xs - m["front_x_m"]), color="tab:blue", lw=2, zorder=5,
            label=f"fitted wedge: {m['slope_deg']:.1f}°, front {m['front_x_m'] / 1e3:.1f} km")
    tc = np.tan(np.radians(alpha_c))
    ax.plot(xs, m["foreland_y_m"] + tc * np.abs(xs - m["front_x_m"]), color="tab:red", lw=2, ls="--", zorder=6,
            label=f"critical taper (φ peak, μb effective): {alpha_c:.1f}°")
    if np.isfinite(m["structure_front_x_m"]):
        ax.axvline(m["structure_front_x_m"], color="tab:green", lw=1, ls=":", zorder=5,
                   label=f"structure: front {m['structure_front_x_m'] / 1e3:.1f} km, α {m['structure_slope_deg']:.1f}°")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_aspect("equal")
    ax.set_xlim(-500, m["back_x_m"] + 500)
    ax.set_ylim(-300, m["crest_y_m"] + 1500)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def summary_plot(rows, phi_peak, phi_res, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cdem_post.analysis.taper import critical_taper_deg

    fig, ax = plt.subplots(figsize=(6, 4.4))
    mu = np.linspace(0.0, 0.5, 101)
    for phi, ls in ((phi_peak, "-"), (phi_res, "--")):
        ok = mu < np.tan(np.radians(phi)) - 1e-3
        ax.plot(mu[ok], [critical_taper_deg(phi, m) for m in mu[ok]], color="k", ls=ls,
                label=f"critical taper, φ = {phi:.1f}° ({'peak' if phi == phi_peak else 'residual'})")
    extra = float(np.nanmean([r["damping_as_friction"] for r in rows]))
    ok = mu + extra < np.tan(np.radians(phi_peak)) - 1e-3
    ax.plot(mu[ok], [critical_taper_deg(phi_peak, m + extra) for m in mu[ok]], color="tab:red", ls=":",
            label=f"critical taper, φ peak, μb + {extra:.3f} (the damping as if on the base)")
    for base, mark in (("disks", "o"), ("smooth", "s")):
        g = [r for r in rows if r["base"] == base]  # every seed
        ax.errorbar([r["effective_base_friction"] for r in g], [r["slope_deg"] for r in g],
                    xerr=[r["effective_base_friction_sd"] for r in g], fmt=mark, ms=7, capsize=2,
                    label=f"wedges on the {base} base (fitted surface slope)")
    ax.set_xlabel("the base's effective friction (measured)")
    ax.set_ylabel("surface slope α (°)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(path)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", default=os.path.join(HERE, "_work", "wedge_taper"))
    ap.add_argument("--figures", default=os.path.join(ROOT, "docs", "validation", "wedges"))
    ap.add_argument("--seeds", default="1,2,3", help="packing seeds of each wedge (comma-separated)")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    os.makedirs(args.work, exist_ok=True)
    from cdem_post.analysis.taper import critical_taper_deg

    seeds = [int(v) for v in args.seeds.split(",")]
    if args.quick:
        phi_peak = phi_res = QUICK_PHI_DEG
        cases, seeds = [("smooth", 0.2, QUICK)], seeds[:1]
    else:
        phi_peak, c_peak, phi_res, each = friction_angles(args.work)
        print(f"bulk friction angle (cohesionless, mu 0.25): peak {phi_peak:.1f}° (C {c_peak / 1e6:.2f} MPa), "
              f"residual {phi_res:.1f}° ({', '.join(f'{v:.1f}' for v in each)} at {PRESSURES_MPA} MPa)")
        cases = [(b, mu, WEDGE) for b in BASES for mu in FRICTIONS]
        os.makedirs(args.figures, exist_ok=True)
    rows = []
    for base, mu, sets in cases:
        for seed in seeds:
            folder = engine(sets + [f"base={base}", f"base_friction={mu}", "measure_base_friction=true", f"seed={seed}"],
                            os.path.join(args.work, f"{base}_{mu}_s{seed}"))
            m = measure(folder)
            mu_eff = m["effective_base_friction"]
            share = m["damping_n"] / m["wedge_weight_n"] if m["wedge_weight_n"] > 0 else np.nan  # no wedge: nan
            with_damping = mu_eff + share  # the damping as if it acted on the base
            m.update(base=base, set_friction=mu, seed=seed, damping_as_friction=share,
                     critical_with_damping_deg=critical_taper_deg(phi_peak, with_damping)
                     if with_damping < np.tan(np.radians(phi_peak)) else np.nan,  # (nan too when no wedge)
                     critical_peak_deg=critical_taper_deg(phi_peak, mu_eff),
                     critical_residual_deg=critical_taper_deg(phi_res, mu_eff)
                     if mu_eff < np.tan(np.radians(phi_res)) else np.nan)
            rows.append(m)
            if not args.quick and seed == seeds[0]:
                picture(m, m["critical_peak_deg"], os.path.join(args.figures, f"{base}_{mu}.png"),
                        f"cohesionless wedge, {base} base, base_friction {mu} (effective {mu_eff:.3f}), 7 km "
                        f"shortening, seed {seed}")

    def ms(group, key, digits=1):
        v = np.array([g[key] for g in group], float)
        return f"{np.mean(v):.{digits}f} ± {np.std(v, ddof=1):.{digits}f}" if v.size > 1 else f"{v[0]:.{digits}f}"

    print(f"over seeds {', '.join(map(str, seeds))} (mean ± sd):")
    print("| base | set μb | effective μb | fitted α (°) | front (km) | structure α (°) | structure front (km) | "
          "critical α, φ peak (°) | φ residual (°) | damping / push | damping / wedge weight | critical α, damping on the base (°) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for base, mu, _ in cases:
        g = [m for m in rows if m["base"] == base and m["set_friction"] == mu]
        for m in g:
            m["front_km"], m["structure_front_km"] = m["front_x_m"] / 1e3, m["structure_front_x_m"] / 1e3
            m["damping_share"] = m["damping_n"] / m["push_n"]
        print(f"| {base} | {mu:g} | {ms(g, 'effective_base_friction', 3)} | {ms(g, 'slope_deg')} | {ms(g, 'front_km')} | "
              f"{ms(g, 'structure_slope_deg')} | {ms(g, 'structure_front_km')} | {ms(g, 'critical_peak_deg')} | "
              f"{ms(g, 'critical_residual_deg')} | {ms(g, 'damping_share', 2)} | {ms(g, 'damping_as_friction', 3)} | "
              f"{ms(g, 'critical_with_damping_deg')} |")
    if not args.quick:
        summary_plot(rows, phi_peak, phi_res, os.path.join(args.figures, "slopes.png"))
    smooth = [m["slope_deg"] - m["critical_peak_deg"] for m in rows if m["base"] == "smooth"]
    disks = [m["slope_deg"] - m["critical_peak_deg"] for m in rows if m["base"] == "disks"]
    if disks:
        print(f"wedge_slope_excess_disks_deg: {np.mean(disks):+.1f}")
    print(f"wedge_slope_excess_smooth_deg: {np.mean(smooth):+.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
