"""``cdem-post``: the command-line face of the post-processor (a thin layer over the API)."""

from __future__ import annotations

import argparse
import json
import os
import sys

from cdem_post import __version__
from cdem_post.errors import CdemInputError

EPILOG = """examples:
  cdem-post import sample_runs/normal-fault
  cdem-post import sample_runs/normal-fault --json
  cdem-post import RUN --pattern 'inc_*.dat' --columns x,y,radius,layer,sxx,syy,sxy
  cdem-post import FTB.txt                      (a displacement table: reference + deformed)
"""


def add_reader_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("reading")
    g.add_argument("--pattern", help="glob of increment file names (default 'modelresults*.txt')")
    g.add_argument("--columns", help="column map, e.g. x,y,radius,layer,sxx,syy,sxy ('-' skips a column)")
    g.add_argument("--layout", choices=["points", "cdem"],
                   help="displacement-table layout: points = x y ux uy, cdem = layer x0 y0 ux uy radius")
    g.add_argument("--table-frame", choices=["eulerian", "lagrangian"],
                   help="whether a points table's x y are current (eulerian, default) or reference positions")
    g.add_argument("--match-identity", action="store_true",
                   help="recover element identity by matching when a writer removed rows")
    g.add_argument("--store", help="store file (default PATH/.cdem/run.cdemstore)")


def reader_options(args) -> dict:
    return {"pattern": args.pattern, "columns": args.columns, "layout": args.layout, "frame": args.table_frame}


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="cdem-post", description="Import, analyse and export 2-D DEM runs "
                                 "(cdem2D / cdem-engine run folders, displacement tables).",
                                 epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = sub.add_parser("import", help="read a run once into a compact store and print its summary",
                       description="Parse every increment of a run folder (or a displacement table) once "
                                   "and keep them in a store that reopens in milliseconds. Re-importing a "
                                   "grown folder parses only the new increments.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("path", help="run folder or displacement table")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_reader_options(p)
    p.set_defaults(func=cmd_import)
    return ap


def cmd_import(args) -> int:
    from cdem_post.importer import import_run
    from cdem_post.summary import import_json, summary_text

    res = import_run(args.path, store=args.store, progress=False if args.no_progress else None,
                     identity="match" if args.match_identity else "strict", **reader_options(args))
    if args.json:
        print(json.dumps(import_json(res)))
    else:
        print(summary_text(res))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except CdemInputError as exc:
        print(f"cdem-post: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cdem-post: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1


if __name__ == "__main__":
    sys.exit(main())
