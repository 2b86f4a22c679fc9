"""The paper's set-ups run with our engine, measured against the paper (docs/VALIDATION.md).

Runs, each once (a finished run folder with the same runtime is reused; --fresh reruns):

- Fig. 4A: biaxial tests of the default material (1000 m, default radii, mu 0.25, C0 5e9 N, first
  slip on) at 0, 5, 10, 15 and 20 MPa, 800 / 2220 s to axial strain 0.2 -> C, phi, E50;
- the same with first slip off (the mode of the extensional set-ups); Fig. 4B, half radii (1600 /
  4440 s); Fig. 5A and 5B, 200 m unit scaling with C0 = 1e7 N and Table 1 (800 / 2220 s) or Eq. 5
  constants (400 s, then to axial strain 0.2), at 0-4 MPa;
- the repose test (10 x 5 units, 6000 s, the right wall removed) -> repose angle;
- Fig. 7: the scenarios normal-fault (30 degrees), reverse-fault (50 degrees), caldera, detachment
  (15 x 3 units), and the fold-and-thrust belt (25 x 2.5 units, flexural slip).

For every structural run: the tallest steep scarp, the largest open void and the elements through a
lateral wall of its last increment
(cdem_post.analysis.outline); its measured structures through time (cdem_post.analysis.structure:
the faults' dips, senses and throws, the graben's width and depth, the wedge's taper, thrusts and
their spacing); and pictures (layers; gamma_max total; the faults and horizons) written to
--figures. Prints a Markdown table, paper vs ours, a table of the measured structures and the
targets of issue 25 (docs/VALIDATION.md §3: met or not), and writes them with all figures as JSON to
OUT/validation.json. ``--set KEY=VALUE`` (repeatable) adds a runtime setting to every run: a
candidate model, run into its own --out.

    python bench/paper_validation.py [--out DIR] [--jobs 2] [--only fig4a,repose,...] [--figures DIR]
                                     [--set cohesion_size=fixed]

About 35 minutes on 2 cores (the fold-and-thrust belt and the half-radii runs dominate). Not part of CI;
``--quick`` (what tests/test_benches.py runs) takes the groups fig4a and normal-fault in tiny boxes, seconds
each, into a temporary --out and --figures. Last line: ``paper_validation_wall_s: X``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

PRESSURES_MPA = (0, 5, 10, 15, 20)
BIAXIAL = ["boundary=biaxial", "gravity=0", "calculate_stress=true", "wall_friction=0", "display_interval=0.005"]
#: the paper's figures (Cardozo & Hardy 2023) as BRIEF §3 and the issue give them
PAPER = {
    "fig4a": "C ≈ 4 MPa, φ ≈ 34°; 2,121 elements",
    "fig4a_first_slip_off": "not given (the paper calibrates with first slip on)",
    "fig4b": "like 4A (C ≈ 4 MPa, φ ≈ 34°) but stiffer: lower axial strain at failure; 8,342 elements",
    "fig5a": "C ≈ 1 MPa, φ ≈ 34°",
    "fig5b": "φ ≈ 25°; weaker and more ductile than 5A (lower peaks, larger strain at peak)",
    "repose": "close to the biaxial φ",
    "normal-fault": "graben bounded by synthetic and antithetic faults",
    "reverse-fault": "monocline with a triangular zone widening upwards",
    "caldera": "caldera bounded by two high-angle faults splaying outwards",
    "detachment": "two thrust-related anticlines of opposite vergence",
    "fold-thrust-belt": "a forward-breaking thrust wedge",
}
STRUCTURES = ("normal-fault", "reverse-fault", "caldera", "detachment", "fold-thrust-belt")
#: --quick: the groups it runs and the tiny boxes it runs them in
QUICK = {"fig4a": ["width=3", "height=3", "unit_scaling=100", "total_time=45", "equilibration_time=15",
                   "display_interval=0.02"],
         "normal-fault": ["width=3", "height=1.5", "unit_scaling=100", "half_radii=false", "total_time=30",
                          "equilibration_time=15", "display_interval=2"]}


def cases() -> dict[str, list[tuple[str, str, list[str]]]]:
    """Group name -> [(run name, scenario, --set overrides)]."""
    from cdem_engine.constants import derive
    from cdem_engine.runtime import read_runtime

    out: dict[str, list] = {}
    out["fig4a"] = [(f"fig4a_P{p}", "biaxial", BIAXIAL + ["total_time=2220", "equilibration_time=800",
                                                          f"confining_pressure={p * 1e6:g}"]) for p in PRESSURES_MPA]
    # the extensional set-ups run with first slip off: the same calibration in that mode
    out["fig4a_first_slip_off"] = [(f"fig4a_fso_P{p}", "biaxial",
                                    BIAXIAL + ["total_time=2220", "equilibration_time=800", "first_slip=false",
                                               f"confining_pressure={p * 1e6:g}"]) for p in PRESSURES_MPA]
    # Fig. 4B: half radii, the same material, 1600 / 4440 s
    out["fig4b"] = [(f"fig4b_P{p}", "biaxial", BIAXIAL + ["half_radii=true", "total_time=4440",
                                                          "equilibration_time=1600",
                                                          f"confining_pressure={p * 1e6:g}"])
                    for p in PRESSURES_MPA]
    # Fig. 5: 200 m, C0 = 1e7 N; confining pressures scaled with the unit (0-4 MPa: the same stress per
    # unit of depth as 0-20 MPa at 1000 m); 5A with Table 1 constants (800 / 2220 s), 5B with Eq. 5's
    # (400 s of equilibration as the paper, then to axial strain 0.2: 1075 s, the paper's 1050 s ends at 0.193)
    for tag, eq5, teq in (("fig5a", "false", 800.0), ("fig5b", "true", 400.0)):
        over = BIAXIAL + ["unit_scaling=200", "cohesion=1e7", f"modify_constants_by_unit_scaling={eq5}"]
        d = derive(read_runtime(None, over))
        tdef = 0.2 * d.width_m / (2 * d.boundary_velocity_m_per_s)
        out[tag] = [(f"{tag}_P{p}", "biaxial", over + [f"equilibration_time={teq:g}",
                                                      f"total_time={teq + tdef * 1.0001:.4f}",
                                                      f"confining_pressure={p * 1e6 / 5:g}"])
                    for p in PRESSURES_MPA]
    out["repose"] = [("repose", "repose-collapse", [])]
    for name in STRUCTURES:
        out[name] = [(name, name, ["display_interval=100"] if name != "fold-thrust-belt" else [])]
    return out


def run_case(folder: str, scenario: str, overrides: list[str], fresh: bool) -> dict:
    """Run one case in this (worker) process; returns its folder and wall time."""
    from cdem_post.shared.threads import use_threads

    use_threads(1)
    from cdem_engine.runtime import format_runtime, read_runtime
    from cdem_engine.scenarios import scenario_parameters
    from cdem_engine.simulation import Simulation

    base = scenario_parameters(scenario)
    tmp = folder + ".runtime.txt"
    os.makedirs(os.path.dirname(folder), exist_ok=True)
    with open(tmp, "w") as fh:
        fh.write(format_runtime(base, scenario))
    params = read_runtime(tmp, overrides)
    os.unlink(tmp)
    want = format_runtime(params, "runtime of this run (cdem-engine run)")
    done = os.path.join(folder, "run_complete.txt")
    timing = os.path.join(folder, "wall_time_s.txt")
    if not fresh and os.path.exists(done) and os.path.exists(timing) and \
            open(os.path.join(folder, "runtime.txt")).read() == want:
        return {"folder": folder, "wall_s": float(open(timing).read()), "reused": True}
    shutil.rmtree(folder, ignore_errors=True)
    t0 = time.perf_counter()
    Simulation(params, folder).run(progress=False)
    wall = time.perf_counter() - t0
    with open(timing, "w") as fh:
        fh.write(f"{wall:.1f}\n")
    return {"folder": folder, "wall_s": wall, "reused": False}


def counts(folder: str) -> dict:
    import cdem_post

    params = cdem_post.open(folder, use_store=False).parameters
    return {"free_elements": int(params["free_elements"]), "wall_elements": int(params["wall_elements"])}


def calibration(folders: list[str], figures: str, tag: str) -> dict:
    import cdem_post
    from cdem_post.analysis.calibration import biaxial_calibration
    from cdem_post.render.calibration import write_calibration

    runs = [cdem_post.open(f, use_store=False) for f in folders]
    out = {}
    for mode in ("confining", "measured"):
        curves, points, fit = biaxial_calibration(runs, mode)
        out[mode] = {"C_MPa": fit.cohesion_pa / 1e6, "phi_deg": fit.friction_angle_deg,
                     "peaks_MPa": [p / 1e6 for p in points["sigma_1_pa"]],
                     "peak_strain": list(points["axial_strain"]),
                     "e50_GPa": [secant_modulus(curves[curves["run"] == k], q) / 1e9
                                 for k, q in enumerate(points["differential_stress_pa"])]}
        if mode == "confining":
            sub = os.path.join(figures, tag)
            os.makedirs(sub, exist_ok=True)
            write_calibration(curves, points, fit, sub)
    return out


def secant_modulus(curve, peak_pa: float) -> float:
    """E50 (Pa): half the peak differential stress over the axial strain at which the loading first
    reaches it (the stiffness the paper compares: a stiffer assembly fails at a lower axial strain)."""
    import numpy as np

    c = curve[curve["axial_strain"] > 0]
    q, e = c["differential_stress_pa"].to_numpy(), c["axial_strain"].to_numpy()
    k = int(np.argmax(q >= 0.5 * peak_pa))
    if k == 0:
        return 0.5 * peak_pa / e[0]
    e_half = np.interp(0.5 * peak_pa, [q[k - 1], q[k]], [e[k - 1], e[k]])
    return 0.5 * peak_pa / e_half


def targets(results: dict) -> list[str]:
    """The targets of issue 25 (docs/VALIDATION.md §3) on the groups run: one line each, met or not."""
    lines = []
    mark = lambda ok: "met" if ok else "NOT met"  # noqa: E731
    for g, c0, dc, p0, dp in (("fig4a", 4, 1.2, 34, 3), ("fig4b", 4, 1.2, 34, 3), ("fig5a", 1, 0.8, 34, 4)):
        if g in results:
            c = results[g]["confining"]
            ok = abs(c["C_MPa"] - c0) <= dc and abs(c["phi_deg"] - p0) <= dp
            lines.append(f"{g}: C {c['C_MPa']:.2f} MPa (paper {c0} ± {dc}), φ {c['phi_deg']:.1f}° ({p0} ± {dp}): {mark(ok)}")
    pairs = (("fig4b", "fig4a", "stiffer than 4A"), ("fig5b", "fig5a", "weaker and more ductile than 5A"))
    for g, ref, what in pairs:
        if g in results and ref in results:
            a, b = results[g]["confining"], results[ref]["confining"]
            lower = sum(x < y for x, y in zip(a["peak_strain"], b["peak_strain"]))
            higher = sum(x > y for x, y in zip(a["peak_strain"], b["peak_strain"]))
            stiffer = sum(x > y for x, y in zip(a["e50_GPa"], b["e50_GPa"]))
            weaker = sum(x < y for x, y in zip(a["peaks_MPa"], b["peaks_MPa"]))
            n = len(a["peaks_MPa"])
            if g == "fig4b":
                ok = stiffer == n
                lines.append(f"{g} {what}: E50 higher at {stiffer}/{n} pressures, strain at peak lower at {lower}/{n}: "
                             f"{mark(ok)}")
            else:
                ok = weaker == n and higher == n and abs(a["phi_deg"] - 25) <= 4
                lines.append(f"{g} {what}: φ {a['phi_deg']:.1f}° (paper 25 ± 4), peak lower at {weaker}/{n} "
                             f"pressures, strain at peak larger at {higher}/{n}: {mark(ok)}")
    if "fig4a" in results and "repose" in results:
        d = results["repose"]["repose_angle_deg"] - results["fig4a"]["confining"]["phi_deg"]
        lines.append(f"repose - Fig. 4A φ: {d:+.1f}° (within 5°): {mark(abs(d) <= 5)}")
    return lines


def structure(folder: str, figures: str, name: str) -> dict:
    import cdem_post
    from cdem_post.analysis.outline import scarps, through_walls, voids
    from cdem_post.render.figure import render_png

    run = cdem_post.open(folder, use_store=False)
    sc, vo = scarps(run), voids(run)
    os.makedirs(figures, exist_ok=True)
    pictures = []
    for color in ("layer", "gamma_max"):
        path = os.path.join(figures, f"{name}_{color}.png")
        render_png(run, path, color=color, dpi=70)
        pictures.append(path)
    last = run[-1]
    measured = measure(run, folder, figures, name)
    pictures.append(measured.pop("picture"))
    return {"displacement_m": last.displacement, "structure": measured,
            "max_scarp_m": float(sc["height_m"].max()) if len(sc) else 0.0,
            "max_scarp_dip_deg": float(sc["mean_dip_deg"].iloc[0]) if len(sc) else None,
            "voids": int(len(vo)), "largest_void_diameter_m": float(vo["diameter_m"].max()) if len(vo) else 0.0,
            "through_walls": int(len(through_walls(run))),
            "pictures": pictures}


def measure(run, folder: str, figures: str, name: str) -> dict:
    """The structure analysis of every increment (faults tracked through time), its tables in
    FOLDER/structure, and the figures of the last increment: faults, graben, wedge (see
    docs/STRUCTURE.md)."""
    from cdem_post.analysis.structures import structure as analyse
    from cdem_post.export import write_structure
    from cdem_post.render.figure import render_png

    res = analyse(run, "all", progress=False)
    write_structure(res, os.path.join(folder, "structure"))
    last = int(res.structure["increment"].iloc[-1])
    picture = os.path.join(figures, f"{name}_faults.png")
    render_png(run, picture, color="gamma_max", dpi=70, faults=True, horizons=True, structure=res)
    faults = res.faults[res.faults["increment"] == last].sort_values("x_top_m")
    row = res.structure.iloc[-1]
    pick = lambda key: None if row[key] != row[key] else float(row[key])  # noqa: E731  (NaN -> None)
    return {"picture": picture, "faults": [
        {"fault": int(f["fault"]), "x_top_m": float(f["x_top_m"]), "dip_deg": float(f["dip_deg"]),
         "dip_top_deg": float(f["dip_top_deg"]), "dip_base_deg": float(f["dip_base_deg"]),
         "dips_towards": f["dips_towards"], "sense": f["sense"], "throw_m": float(f["throw_m"]),
         "heave_m": float(f["heave_m"]), "length_m": float(f["length_m"]), "active": bool(f["active"])}
        for _, f in faults.iterrows()],
        "faults_tracked": int(len(res.fault_history)), "regime": row["regime"],
        **{k: pick(k) for k in ("graben_width_m", "graben_depth_m", "taper_deg", "wedge_surface_slope_deg",
                                "front_x_m", "thrusts", "backthrusts", "thrust_spacing_m", "limb_dip_deg",
                                "structural_relief_m", "surface_slope_deg")}}


def structure_row(name: str, s: dict) -> str:
    """One Markdown row of the measured structures of a set-up."""
    fmt = lambda v, unit="", digits=0: "–" if v is None else f"{v:,.{digits}f}{unit}"  # noqa: E731
    faults = "; ".join(f"F{f['fault']} {f['sense'][0].upper()} {f['dip_deg']:.0f}° (top {f['dip_top_deg']:.0f}°, base "
                       f"{f['dip_base_deg']:.0f}°) to {f['dips_towards']}, throw {f['throw_m']:,.0f} m"
                       for f in s["faults"]) or "none"
    return (f"| {name} | {faults} | {fmt(s['graben_width_m'], ' m')} / {fmt(s['graben_depth_m'], ' m')} | "
            f"{fmt(s['taper_deg'], '°', 1)} | {fmt(s['thrusts'])} + {fmt(s['backthrusts'])} back, spacing "
            f"{fmt(s['thrust_spacing_m'], ' m')} | {fmt(s['limb_dip_deg'], '°')} / {fmt(s['structural_relief_m'], ' m')} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=os.path.join(HERE, "_work", "validation"), help="folder for the run folders")
    ap.add_argument("--figures", default=os.path.join(os.path.dirname(HERE), "docs", "validation"),
                    help="folder for the pictures (default docs/validation)")
    ap.add_argument("--jobs", type=int, default=2, help="runs at a time (one numba thread each)")
    ap.add_argument("--only", help="comma-separated groups: " + ", ".join(cases()))
    ap.add_argument("--fresh", action="store_true", help="rerun even where a finished run exists")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a runtime setting added to every run (a candidate model; use its own --out)")
    ap.add_argument("--quick", action="store_true", help="tiny boxes of two groups: the mode tests/test_benches.py "
                    "runs, so that the bench cannot rot")
    args = ap.parse_args(argv)
    if args.quick:
        import tempfile

        args.out = tempfile.mkdtemp(prefix="cdem-validation-quick-")
        args.figures, args.only, args.fresh = os.path.join(args.out, "figures"), ",".join(QUICK), True
    groups = {g: [(n, sc, over + args.set + (QUICK.get(g, []) if args.quick else [])) for n, sc, over in runs]
              for g, runs in cases().items()}
    chosen = list(groups) if not args.only else [g.strip() for g in args.only.split(",")]
    unknown = [g for g in chosen if g not in groups]
    if unknown:
        ap.error(f"unknown groups {unknown}; known: {', '.join(groups)}")
    jobs = [(g, name, scen, over) for g in chosen for name, scen, over in groups[g]]
    # the longest first, so two workers finish together
    order = {"fold-thrust-belt": 0, "fig4b": 1}
    jobs.sort(key=lambda j: order.get(j[0], 2))
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as pool:
        futures = {j[1]: pool.submit(run_case, os.path.join(args.out, j[1]), j[2], j[3], args.fresh) for j in jobs}
        done = {name: f.result() for name, f in futures.items()}
    results = {}
    for g in chosen:
        folders = [done[name]["folder"] for name, _, _ in groups[g]]
        entry = {"paper": PAPER.get(g), "wall_s": sum(done[name]["wall_s"] for name, _, _ in groups[g]),
                 **counts(folders[0])}
        if g.startswith("fig"):
            entry.update(calibration(folders, args.figures, g))
        elif g == "repose":
            import cdem_post
            from cdem_post.analysis.calibration import repose_angle

            ra = repose_angle(cdem_post.open(folders[0], use_store=False))
            entry.update(repose_angle_deg=ra.angle_deg, repose_angle_err_deg=ra.angle_err_deg)
            entry.update(structure(folders[0], args.figures, g))
        else:
            entry.update(structure(folders[0], args.figures, g))
        results[g] = entry
    path = os.path.join(args.out, "validation.json")
    merged = {}
    if os.path.exists(path):  # --only updates its groups and keeps the others
        with open(path) as fh:
            merged = json.load(fh)
    merged.update(results)
    with open(path, "w") as fh:
        json.dump(merged, fh, indent=1, default=float)
    print(f"\n{len(jobs)} runs in {time.perf_counter() - t0:.0f} s (reused where finished); figures in {args.figures}\n")
    print("| set-up | paper | ours | elements (free + walls) | wall time (s, 1 thread) |")
    print("|---|---|---|---|---|")
    for g, e in results.items():
        if g.startswith("fig"):
            c, m = e["confining"], e["measured"]
            ours = (f"C = {c['C_MPa']:.1f} MPa, φ = {c['phi_deg']:.1f}° (σ3 = P); "
                    f"C = {m['C_MPa']:.1f} MPa, φ = {m['phi_deg']:.1f}° (σ3 measured)")
        elif g == "repose":
            ours = f"repose angle {e['repose_angle_deg']:.1f} ± {e['repose_angle_err_deg']:.1f}°"
        else:
            ours = (f"tallest steep scarp {e['max_scarp_m']:.0f} m"
                    + (f" ({e['max_scarp_dip_deg']:.0f}°)" if e["max_scarp_dip_deg"] else "")
                    + f"; {e['voids']} voids, largest {e['largest_void_diameter_m']:.0f} m across"
                    + f"; {e['through_walls']} elements through a wall"
                    + f"; displacement {e['displacement_m']:.0f} m")
        print(f"| {g} | {e['paper']} | {ours} | {e['free_elements']} + {e['wall_elements']} | {e['wall_s']:.0f} |")
    measured = {g: e["structure"] for g, e in results.items() if "structure" in e}
    if measured:
        print("\n| set-up | faults (last increment: sense, mean dip, top, base, dip direction, throw) | graben width / "
              "depth | wedge taper | thrusts | steepest limb / relief |")
        print("|---|---|---|---|---|---|")
        for g, s in measured.items():
            print(structure_row(g, s))
    lines = targets({**merged, **results})
    if lines:
        print("\ntargets (issue 25; groups not run this time are taken from OUT/validation.json):")
        print("\n".join("- " + line for line in lines))
    print(f"paper_validation_wall_s: {time.perf_counter() - t0:.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
