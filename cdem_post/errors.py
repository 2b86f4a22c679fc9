"""Errors raised for bad user input.

Every error a user can cause by handing us a file or an option is a :class:`CdemInputError`:
it names the file, the line (1-based) where known, what was found and what was expected. The
command-line tools print its message and exit with status 2, never a traceback.
"""

from __future__ import annotations

from os import PathLike


class CdemInputError(ValueError):
    """A file or option the user gave is not what we can read.

    Parameters
    ----------
    message : str
        What is wrong and how to fix it.
    path : path-like, optional
        The file concerned.
    line : int, optional
        1-based line number in ``path``.
    """

    def __init__(self, message: str, path: str | PathLike | None = None, line: int | None = None):
        self.path = None if path is None else str(path)
        self.line = line
        self.reason = message
        where = ""
        if self.path is not None:
            where = self.path + (f", line {line}" if line is not None else "") + ": "
        super().__init__(where + message)


class IdentityError(CdemInputError):
    """Two increments cannot be paired element by element (rows were removed in between)."""
