"""The command lines' frame, shared by ``cdem-post`` and ``cdem-engine``: each command declares its
sub-parser and its handler in one place, beside each other (:class:`Commands`)."""

from __future__ import annotations

import argparse


class Commands:
    """A command line's commands, in the order of ``--help``.

    ``@commands`` registers a declaration: a function that adds its sub-parser (arguments, help, and its
    handler as ``func``) to the sub-parsers it is given, with :meth:`sub`."""

    def __init__(self, prog: str, description: str, epilog: str, version: str):
        self.prog, self.description, self.epilog, self.version = prog, description, epilog, version
        self.declarations = []

    def __call__(self, declare):
        self.declarations.append(declare)
        return declare

    def sub(self, subparsers, name: str, help: str, description: str) -> argparse.ArgumentParser:
        """A command's sub-parser, with the tool's examples below its help."""
        return subparsers.add_parser(name, help=help, description=description, epilog=self.epilog,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)

    def parser(self) -> argparse.ArgumentParser:
        ap = argparse.ArgumentParser(prog=self.prog, description=self.description, epilog=self.epilog,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
        ap.add_argument("--version", action="version", version=f"%(prog)s {self.version}")
        sp = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
        for declare in self.declarations:
            declare(sp)
        return ap
