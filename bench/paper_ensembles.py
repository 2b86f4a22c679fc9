"""The paper's comparative statements (Fig. 10, 11 and 12 against Fig. 7A) tested over packing seeds
(docs/VALIDATION.md §6, docs/ENSEMBLES.md).

Each set-up is run over the seeds as a user runs it (``cdem-engine ensemble RUNTIME --seeds S --set
...``, resumable: finished runs are kept), measured (``cdem_post.ensemble``), and compared with Fig.
7A's ensemble (``cdem_post.compare_ensembles``) at the same boundary displacement, each statement's
measure tested one-sided in the direction the paper states:

- Fig. 10A (no friction between the layers, nor against the walls: ``flexural_slip = true``,
  ``wall_friction = 0``): narrower fault zones (``zone_width_m`` less), a better-defined graben
  (``graben_depth_m`` greater);
- Fig. 10B (the lower half frictionless: ``weak_interval = lower``, ``weak_portion = 50``,
  ``weak_strength = 0``): more distributed deformation (``localised_fraction`` greater), no graben
  (``graben``, the members with one, less), normal faults of 60-70° (``normal_dip_deg``: the mean in
  the range), that tip out in the lower part (``deepest_tip_depth_m`` less);
- Fig. 11A (syn-tectonic sedimentation, static sea level, display interval 5 m, 16 lower growth
  layers): steeper normal faults (``normal_dip_deg`` greater), a narrower graben (``graben_width_m``
  less);
- Fig. 12A (the fold-and-thrust belt, 25 x 2.5 units, flexural slip, 7.5 km of shortening): a
  forward-breaking sequence (``forward_breaking``, the rank correlation of the forethrusts'
  nucleation with their distance from the backstop: its interval above 0). Every increment is
  measured (the order of nucleation needs them); about 17 minutes a run on one thread, so it is
  left out unless ``--only`` names it.

    python bench/paper_ensembles.py [--out DIR] [--seeds 1-3] [--workers 2] [--only fig7a,fig10a,...]
                                    [--figures DIR] [--scheduler ADDRESS]

Prints the statements as a Markdown table (7A's mean and interval, the set-up's, the difference,
the one-sided p, agrees or not) and the wall times, writes OUT/paper_ensembles.json and the
pictures (each set-up's ensemble, each comparison) to --figures. ``--quick`` (what
tests/test_benches.py runs): 7A and 10A in tiny boxes, two seeds, into a temporary folder.
Last line: ``paper_ensembles_wall_s: X``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))

#: name -> (title, the runtime keys set over Fig. 7A's, increments measured)
SETUPS = {
    "fig7a": ("Fig. 7A: normal fault 30°, first slip off", [], "last"),
    "fig10a": ("Fig. 10A: 7A without friction between layers and walls",
               ["flexural_slip=true", "wall_friction=0"], "last"),
    "fig10b": ("Fig. 10B: 7A with the lower half frictionless",
               ["weak_interval=lower", "weak_portion=50", "weak_strength=0"], "last"),
    "fig11a": ("Fig. 11A: 7A with syn-tectonic sedimentation, static sea level",
               ["sedimentation=true", "sea_level_rise=static", "display_interval=5", "lower_growth_layers=16"],
               "last"),
    "fig12a": ("Fig. 12A: fold-and-thrust belt, 25 x 2.5 units, flexural slip", None, "all"),
}
#: the runs of the default selection (fig12a only when --only names it)
DEFAULT = ("fig7a", "fig10a", "fig10b", "fig11a")

#: (set-up, the paper's statement, measure, the direction against 7A: less, greater, or a (low, high) range)
STATEMENTS = (
    ("fig10a", "narrower fault zones", "zone_width_m", "less"),
    ("fig10a", "a better-defined graben (deeper)", "graben_depth_m", "greater"),
    ("fig10b", "more distributed deformation", "localised_fraction", "greater"),
    ("fig10b", "no graben (members with one)", "graben", "less"),
    ("fig10b", "normal faults of 60-70°", "normal_dip_deg", (60.0, 70.0)),
    ("fig10b", "the faults tip out in the lower part", "deepest_tip_depth_m", "less"),
    ("fig11a", "steeper normal faults", "normal_dip_deg", "greater"),
    ("fig11a", "a narrower graben", "graben_width_m", "less"),
    ("fig12a", "a forward-breaking sequence", "forward_breaking", (0.0, 1.0)),
)

#: tiny boxes for --quick (seconds a run)
QUICK = ["width=3", "height=1.5", "unit_scaling=100", "total_time=45", "equilibration_time=15", "display_interval=2"]


def cdem_engine_command() -> str:
    """The ``cdem-engine`` of this interpreter's environment (beside it in ``.venv/bin``), so that
    ``.venv/bin/python bench/paper_ensembles.py`` works without an activated environment."""
    beside = os.path.join(os.path.dirname(sys.executable), "cdem-engine")
    found = beside if os.access(beside, os.X_OK) else shutil.which("cdem-engine")
    if not found:
        sys.exit("cdem-engine is not installed in this environment: pip install -e . first")
    return found


def runtime_file(folder: str, name: str) -> str:
    """The set-up's base runtime file (``cdem-engine init --scenario``): Fig. 7A's normal fault, or the
    fold-and-thrust belt."""
    scenario = "fold-thrust-belt" if name == "fig12a" else "normal-fault"
    path = os.path.join(folder, f"{scenario}.txt")
    if not os.path.isfile(path):
        text = subprocess.run([cdem_engine_command(), "init", "--scenario", scenario], capture_output=True, text=True,
                              check=True).stdout
        with open(path, "w") as fh:
            fh.write(text)
    return path


def run_ensemble(out: str, name: str, seeds: str, extra: list[str], scheduler: str) -> float:
    """``cdem-engine ensemble`` of one set-up on the Dask scheduler at ``scheduler``, as a user starts it;
    returns its wall time (s)."""
    sets = SETUPS[name][1] or []
    cmd = [cdem_engine_command(), "ensemble", runtime_file(out, name), "--seeds", seeds, "--out", os.path.join(out, name),
           "--no-progress", *sum((["--set", s] for s in [*sets, *extra]), [])]
    cmd += ["--scheduler", scheduler]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{done.stderr[-3000:]}")
    return time.perf_counter() - t0


def run_seconds(out: str, name: str) -> list[float]:
    """Each member's engine wall time (sweep.csv)."""
    import pandas as pd

    table = pd.read_csv(os.path.join(out, name, "sweep.csv"))
    return [float(t) for t in table["wall_time_s"] if np.isfinite(t)]


def _interval(mean: float, low: float, high: float) -> str:
    from cdem_post.ensembles import format_value

    return f"{format_value(mean)} [{format_value(low)}, {format_value(high)}]"


def verdicts(out: str, names: list[str], seed: int = 0) -> list[dict]:
    """Each statement of :data:`STATEMENTS` whose set-up ran: both means with their intervals, the
    difference with its interval and the one-sided p, and whether the ensembles agree with the paper."""
    import pandas as pd

    from cdem_post.ensembles import compare_ensembles

    def last_summary(name: str, measure: str) -> pd.Series:  # the measure's summary at the set-up's last increment
        summary = pd.read_csv(os.path.join(out, name, "ensemble", "summary.csv"))
        return summary[summary["number"] == summary["number"].max()].set_index("measure").loc[measure]

    rows = []
    for name, statement, measure, direction in STATEMENTS:
        if name not in names:
            continue
        row = {"setup": name, "statement": statement, "measure": measure}
        if isinstance(direction, tuple):  # a range of the set-up's own mean
            last = last_summary(name, measure)
            low, high = direction
            row.update(expected=f"{low:g} to {high:g}" if name != "fig12a" else "> 0", n_b=int(last["n"]),
                       mean_b=float(last["mean"]), ci_low_b=float(last["ci_low"]), ci_high_b=float(last["ci_high"]))
            ok = (last["ci_low"] > low) if name == "fig12a" else (low <= last["mean"] <= high)
            row["agrees"] = bool(ok)
        else:
            if "fig7a" not in names:
                continue
            table = compare_ensembles(os.path.join(out, "fig7a", "ensemble"), os.path.join(out, name, "ensemble"),
                                      os.path.join(out, f"{name}-vs-fig7a"), seed, expect={measure: direction})
            r = table.set_index("measure").loc[measure]
            sa, sb = last_summary("fig7a", measure), last_summary(name, measure)
            row.update(expected=f"{direction} than 7A", n_a=int(r["n_a"]), mean_a=float(r["mean_a"]),
                       ci_low_a=float(sa["ci_low"]), ci_high_a=float(sa["ci_high"]), n_b=int(r["n_b"]), mean_b=float(r["mean_b"]),
                       ci_low_b=float(sb["ci_low"]), ci_high_b=float(sb["ci_high"]), difference=float(r["difference"]),
                       ci_low=float(r["ci_low"]), ci_high=float(r["ci_high"]), p_value=float(r["p_value"]),
                       displacement_m=float(r["displacement_b_m"]), agrees=bool(r["differs"]))
        rows.append(row)
    return rows


def markdown(rows: list[dict]) -> str:
    from cdem_post.ensembles import format_value

    lines = ["| set-up | the paper says | measure | Fig. 7A: mean [95 % interval] (N) | set-up: mean [95 % interval] "
             "(N) | difference [95 % interval] | p (one-sided) | agrees |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        a = f"{_interval(r['mean_a'], r['ci_low_a'], r['ci_high_a'])} ({r['n_a']})" if "mean_a" in r else "–"
        b = f"{_interval(r['mean_b'], r['ci_low_b'], r['ci_high_b'])} ({r['n_b']})"
        d = _interval(r["difference"], r["ci_low"], r["ci_high"]) if "difference" in r else f"expected {r['expected']}"
        p = format_value(r["p_value"]) if "p_value" in r else "–"
        lines.append(f"| {r['setup']} | {r['statement']} | `{r['measure']}` | {a} | {b} | {d} | {p} | "
                     f"{'yes' if r['agrees'] else 'no'} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=os.path.join(HERE, "_work", "ensembles"), help="folder for the ensembles")
    ap.add_argument("--figures", default=os.path.join(os.path.dirname(HERE), "docs", "validation", "ensembles"),
                    help="folder for the pictures ('' writes none)")
    ap.add_argument("--seeds", default="1-3", help="packing seeds of every set-up (default 1-3)")
    ap.add_argument("--workers", type=int, default=2, help="local Dask workers (runs at a time, one thread each)")
    ap.add_argument("--scheduler", help="a running Dask scheduler's address (a cluster) instead of local workers")
    ap.add_argument("--only", help="comma-separated set-ups: " + ", ".join(SETUPS) + f" (default {','.join(DEFAULT)})")
    ap.add_argument("--quick", action="store_true", help="fig7a and fig10a in tiny boxes, into a temporary folder")
    args = ap.parse_args(argv)
    t_all = time.perf_counter()
    names = [n.strip() for n in args.only.split(",")] if args.only else list(DEFAULT)
    unknown = [n for n in names if n not in SETUPS]
    if unknown:
        ap.error(f"--only: unknown set-up(s) {', '.join(unknown)}; expected {', '.join(SETUPS)}")
    extra = []
    if args.quick:
        names, extra, args.seeds = ["fig7a", "fig10a"], QUICK, "1-2"
        args.out, args.figures = tempfile.mkdtemp(prefix="cdem-paper-ensembles-"), ""
    os.makedirs(args.out, exist_ok=True)
    import cdem_post
    from cdem_post.shared.cluster import close_client, make_client

    times = {}
    client = make_client(args.scheduler, args.workers, 1)  # one cluster runs and measures every set-up
    try:
        for name in names:
            wall = run_ensemble(args.out, name, args.seeds, extra, client.scheduler.address)
            times[name] = {"ensemble_wall_s": wall}
        for name in names:
            t0 = time.perf_counter()
            cdem_post.ensemble(os.path.join(args.out, name), SETUPS[name][2],
                               out=os.path.join(args.out, name, "ensemble"), client=client, progress=False)
            times[name]["analysis_wall_s"] = time.perf_counter() - t0
    finally:
        close_client(client)
    for name in names:
        wall = times[name]["ensemble_wall_s"]
        runs = run_seconds(args.out, name)
        times[name]["runs_s"] = runs
        print(f"{name}: {SETUPS[name][0]}: {len(runs)} runs of {np.mean(runs):.0f} s each (one thread), the ensemble "
              f"{wall:.0f} s of wall time ({'kept runs' if wall < 0.5 * np.mean(runs) else 'run now'}); analysis "
              f"{times[name]['analysis_wall_s']:.0f} s", flush=True)
    rows = verdicts(args.out, names)
    print()
    print(markdown(rows))
    if args.figures:
        os.makedirs(args.figures, exist_ok=True)
        for name in names:
            shutil.copyfile(os.path.join(args.out, name, "ensemble", "ensemble.png"),
                            os.path.join(args.figures, f"{name}.png"))
            cmp = os.path.join(args.out, f"{name}-vs-fig7a", "comparison.png")
            if os.path.isfile(cmp):
                shutil.copyfile(cmp, os.path.join(args.figures, f"{name}-vs-fig7a.png"))
    with open(os.path.join(args.out, "paper_ensembles.json"), "w") as fh:
        json.dump({"statements": rows, "times": times, "seeds": args.seeds}, fh, indent=1, default=float)
    if args.quick:
        shutil.rmtree(args.out, ignore_errors=True)
    print(f"paper_ensembles_wall_s: {time.perf_counter() - t_all:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
