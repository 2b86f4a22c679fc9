"""The command lines' frame, shared by ``cdem-post`` and ``cdem-engine``: each command declares its
sub-parser and its handler in one place, beside each other (:class:`Commands`)."""

from __future__ import annotations

import argparse
import os
import sys

from cdem_post.errors import CdemInputError


def exit_now(code: int):
    """End a console command's process with ``code`` without the interpreter's teardown of every module and
    object it loaded (0.7-1.2 s after ``cdem-post report``, an eighth of it; a share of every short command):
    the exit handlers run and the standard streams are flushed first. While a thread that is not a daemon
    still runs, the normal exit waits for it instead."""
    import atexit
    import threading

    main = threading.main_thread()
    if any(t is not main and t.is_alive() and not t.daemon for t in threading.enumerate()):
        sys.exit(code)
    atexit._run_exitfuncs()  # logging's shutdown, multiprocessing's joins, temporary folders' removal
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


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

    @staticmethod
    def progress_option(p) -> None:
        """``--no-progress``: no progress bar (nor the plain lines written to a log)."""
        p.add_argument("--no-progress", action="store_true", help="no progress bar (nor the plain progress lines "
                       "written when stderr is not a terminal)")

    def main(self, argv: list[str] | None = None, interrupted: str = "interrupted") -> int:
        """Parse ``argv`` and run the command's handler: its exit code; a user's mistake (a
        :class:`CdemInputError`) is one line on stderr and exit 2, never a traceback; Ctrl-C exits 130."""
        args = self.parser().parse_args(argv)
        try:
            return args.func(args)
        except CdemInputError as exc:
            print(f"{self.prog}: error: {exc}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print(f"{self.prog}: {interrupted}", file=sys.stderr)
            return 130
        except BrokenPipeError:  # the reader of our output went away (| head): quietly
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 1

    def parser(self) -> argparse.ArgumentParser:
        ap = argparse.ArgumentParser(prog=self.prog, description=self.description, epilog=self.epilog,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
        ap.add_argument("--version", action="version", version=f"%(prog)s {self.version}")
        sp = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
        for declare in self.declarations:
            declare(sp)
        return ap
