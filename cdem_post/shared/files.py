"""Files written whole or not at all: a temporary name in the same folder, fsync, then a rename.

A reader (the importer, the watcher, a user's script) never sees a half-written file, and a process
killed while writing loses nothing it had finished writing. Used by the engine's folder writer and by
every file the post-processor writes (exports, reports, calibration pages).
"""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager

from cdem_post.errors import CdemInputError


@contextmanager
def atomic_path(path: str | os.PathLike):
    """A temporary path beside ``path`` to write to (for writers that take a path, such as segyio);
    renamed to ``path`` when the block ends, removed if it raises."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp", dir=folder)
    os.close(fd)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write(path: str | os.PathLike, data: bytes | str) -> str:
    """Write ``data`` to ``path`` via a temporary file (fsync) and a rename; returns the path."""
    path = os.fspath(path)
    if isinstance(data, str):
        data = data.encode("utf-8")
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    return path


def in_existing_folder(path) -> str:
    """The absolute path, after checking that the folder it goes into exists."""
    path = os.path.abspath(os.fspath(path))
    folder = os.path.dirname(path)
    if not os.path.isdir(folder):
        raise CdemInputError("the folder to write into does not exist", folder)
    return path


def write_csv(df, path) -> str:
    """Write a pandas DataFrame as CSV atomically (full precision); returns the absolute path."""
    path = in_existing_folder(path)
    atomic_write(path, df.to_csv(index=False, float_format="%.12g"))
    return path
