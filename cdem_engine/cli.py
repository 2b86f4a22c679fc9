"""``cdem-engine``: write run folders."""

from __future__ import annotations

import argparse
import sys

from cdem_engine import __version__
from cdem_engine.synthetic import SyntheticNormalFault, write_synthetic_normal_fault

EPILOG = """examples:
  cdem-engine synthetic runs/synthetic-nf
  cdem-engine synthetic runs/nf45 --fault-dip 45 --increments 40 --display-interval 25
"""


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="cdem-engine", description="Write cdem2D-style run folders.",
                                 epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    d = SyntheticNormalFault()
    s = sub.add_parser("synthetic", help="write a kinematic (non-DEM) normal-fault run of known deformation",
                       description="Write a run folder whose elements are moved by a prescribed normal-fault "
                                   "displacement field (no DEM physics): a known deformation for testing and "
                                   "demonstrating post-processing. Lengths in metres, angles in degrees.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("out", help="folder to write (created)")
    s.add_argument("--width", type=float, default=d.width_m, help="assembly width (m)")
    s.add_argument("--height", type=float, default=d.height_m, help="assembly height (m)")
    s.add_argument("--fault-x", type=float, default=d.fault_x_m, help="x where the fault meets the base (m)")
    s.add_argument("--fault-dip", type=float, default=d.fault_dip_deg, help="fault dip (degrees, 1-89)")
    s.add_argument("--zone", type=float, default=d.zone_m, help="half-width of the shear zone (m)")
    s.add_argument("--display-interval", type=float, default=d.display_interval_m,
                   help="fault displacement per increment (m)")
    s.add_argument("--increments", type=int, default=d.increments, help="increments after equilibration")
    s.add_argument("--unit-scaling", type=float, default=d.unit_scaling_m,
                   help="metres per model unit: radii are 0.05-0.125 units times this (m)")
    s.add_argument("--seed", type=int, default=d.seed)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "synthetic":
        problems = []
        if not 1 <= args.fault_dip <= 89:
            problems.append(f"--fault-dip {args.fault_dip}: expected 1 to 89 degrees")
        for name in ("width", "height", "zone", "display_interval", "unit_scaling"):
            if getattr(args, name) <= 0:
                problems.append(f"--{name.replace('_', '-')} {getattr(args, name)}: expected a length > 0 m")
        if args.increments < 1:
            problems.append(f"--increments {args.increments}: expected at least 1")
        if 0.125 * args.unit_scaling * 6 > min(args.width, args.height):
            problems.append(f"--unit-scaling {args.unit_scaling}: elements too large for a "
                            f"{args.width} x {args.height} m box")
        if problems:
            for p in problems:
                print(f"cdem-engine: error: {p}", file=sys.stderr)
            return 2
        p = SyntheticNormalFault(width_m=args.width, height_m=args.height, fault_x_m=args.fault_x,
                                 fault_dip_deg=args.fault_dip, zone_m=args.zone,
                                 display_interval_m=args.display_interval, increments=args.increments,
                                 unit_scaling_m=args.unit_scaling, seed=args.seed)
        out = write_synthetic_normal_fault(args.out, p)
        print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
