"""Readers, one module per input format, behind :class:`cdem_post.readers.base.Reader`.

:data:`READERS` maps a format name to its reader class; :func:`reader_for` picks one for a path.
"""

from __future__ import annotations

import os

from cdem_post.errors import CdemInputError
from cdem_post.readers.base import Reader
from cdem_post.readers.cdem2d import Cdem2DFolderReader
from cdem_post.readers.displacement_table import DisplacementTableReader

READERS: dict[str, type[Reader]] = {
    Cdem2DFolderReader.format_name: Cdem2DFolderReader,
    DisplacementTableReader.format_name: DisplacementTableReader,
}


def reader_for(path, format: str | None = None, **options) -> Reader:
    """Make the reader for ``path``: a folder → cdem2D folder, a file → displacement table.

    Options a reader does not take are dropped when they are None, refused otherwise.
    """
    path = os.fspath(path)
    if format is None:
        if os.path.isdir(path):
            format = Cdem2DFolderReader.format_name
        elif os.path.isfile(path):
            format = DisplacementTableReader.format_name
        else:
            raise CdemInputError("no such file or folder", path)
    if format not in READERS:
        raise CdemInputError(f"unknown format {format!r}; known: {', '.join(READERS)}")
    cls = READERS[format]
    import inspect
    accepted = set(inspect.signature(cls.__init__).parameters) - {"self", "path"}
    given = {k: v for k, v in options.items() if v is not None}
    extra = sorted(set(given) - accepted)
    if extra:
        raise CdemInputError(f"option {extra[0]!r} does not apply to a {format} ({path})")
    return cls(path, **given)
