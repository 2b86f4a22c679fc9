"""The friction a base really has: the base-friction test over set frictions, loads, radii and bases.

For each base (``disks``: cdem's row of touching wall disks; ``smooth``: its line) a block of the
default assembly (cohesionless, μ 0.25) is slid along the base (``cdem-engine calibrate-base``,
cdem_engine/base_friction.py) at set base frictions 0-0.6, under two normal stresses (the block's own
weight, 6 mean diameters of rock; the 5 km column of the default set-up), with the default and the
half radii. Prints the table (set against measured, and their difference), writes it as CSV and the
picture docs/validation/base_friction.png, and ends on
``base_friction_smooth_worst_error: X`` (the largest |effective − set| over the smooth base's tests with a
set friction below the block's own strength, 0–0.4; at 0.6 the block shears just above the base, and the
ratio is then the strength of that layer).
Two tests run at a time, one thread each.

    python bench/base_friction.py [--work DIR] [--figures DIR] [--quick]

``--quick``: two tests in a tiny box (what tests/test_benches.py runs), no picture.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from concurrent.futures import ProcessPoolExecutor

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)

FRICTIONS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.6)
SLIDING_LIMIT = 0.45  # below the block's own strength (tan φ ≈ 0.58): the block slides on the base
BASES = ("disks", "smooth")


def measure(case):
    from cdem_engine.runtime import read_runtime
    from cdem_engine.simulation import effective_base_friction

    sets, base, mu, stress = case
    r = effective_base_friction(read_runtime(None, sets), mu, stress, base, use_cache=False)
    return dataclasses.asdict(r)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", default=os.path.join(HERE, "_work", "base_friction"))
    ap.add_argument("--figures", default=os.path.join(ROOT, "docs", "validation"))
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    os.makedirs(args.work, exist_ok=True)
    if args.quick:
        setups = {"default radii": ["width=3", "height=1.5", "unit_scaling=100", "cohesion=0"]}
        frictions, stresses = (0.3,), {"the run's": None}
    else:
        setups = {"default radii": ["cohesion=0"], "half radii": ["cohesion=0", "half_radii=true"]}
        frictions, stresses = FRICTIONS, {"the block's own": "own", "a 5 km column": None}
    from cdem_engine import base_friction as bt
    from cdem_engine.constants import derive
    from cdem_engine.runtime import read_runtime

    cases, labels = [], []
    for radii, sets in setups.items():
        p = read_runtime(None, sets)
        d = derive(p)
        own = p.density * p.gravity * bt.BLOCK_HEIGHT_DIAMETERS * 2 * d.average_radius_m * bt.COVERAGE
        for load, stress in stresses.items():
            for base in BASES:
                for mu in frictions:
                    cases.append((sets, base, mu, own if stress == "own" else stress))
                    labels.append((radii, load))
    with ProcessPoolExecutor(2) as pool:
        results = list(pool.map(measure, cases))
    rows = [dict(radii=radii, load=load, **r) for (radii, load), r in zip(labels, results)]
    import pandas as pd

    table = pd.DataFrame(rows)
    table["difference"] = table["effective"] - table["set_friction"]
    table.to_csv(os.path.join(args.work, "base_friction.csv"), index=False)
    print("| radii | normal stress | base | set | effective ± sd | effective − set |")
    print("|---|---|---|---|---|---|")
    for r in table.itertuples():
        print(f"| {r.radii} | {r.normal_stress_pa / 1e6:.0f} MPa | {r.base} | {r.set_friction:g} | "
              f"{r.effective:.3f} ± {r.sd:.3f} | {r.difference:+.3f} |")
    if not args.quick:
        figure(table, os.path.join(args.figures, "base_friction.png"))
    smooth = table[table["base"] == "smooth"]
    disks = table[table["base"] == "disks"]
    print(f"disk_row_excess_max: {disks['difference'].max():+.3f}; disk_row_excess_mean: {disks['difference'].mean():+.3f}")
    weaker = smooth[smooth["set_friction"] <= SLIDING_LIMIT]
    print(f"smooth base at set 0.6 (the block shears above the base, tan φ ≈ 0.58): effective "
          f"{', '.join(f'{v:.3f}' for v in smooth[smooth['set_friction'] > SLIDING_LIMIT]['effective'])}")
    print(f"base_friction_smooth_worst_error: {weaker['difference'].abs().max():.3f}")
    return 0


def figure(table, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    radii = list(dict.fromkeys(table["radii"]))
    fig, axes = plt.subplots(1, len(radii), figsize=(5.2 * len(radii), 4.6), sharey=True, squeeze=False)
    marks = {"disks": "o", "smooth": "s"}
    colours = dict(zip(dict.fromkeys(table["load"]), ("tab:orange", "tab:blue")))
    for ax, rad in zip(axes[0], radii):
        ax.plot([0, 0.65], [0, 0.65], color="0.6", lw=1, label="effective = set")
        for (base, load), g in table[table["radii"] == rad].groupby(["base", "load"], sort=False):
            ax.errorbar(g["set_friction"], g["effective"], yerr=g["sd"], fmt=marks[base], ms=6, capsize=2,
                        mfc="none" if base == "disks" else colours[load], color=colours[load],
                        label=f"{base}, {g['normal_stress_pa'].mean() / 1e6:.0f} MPa ({load})")
        ax.set_title(f"base-friction test, {rad}")
        ax.set_xlabel("set base_friction")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    axes[0][0].set_ylabel("effective friction (shear / normal force on the base)")
    fig.tight_layout()
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fig.savefig(path, dpi=110)
    print(path)


if __name__ == "__main__":
    sys.exit(main())
