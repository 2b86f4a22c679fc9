"""The marker files of a run folder (docs/FORMAT.md) and the stop request.

Written by the engine (or cdem2D, for ``run_complete.txt``) and read by the reader, the watcher and
the server. A stop request is a file, not a signal, so a run on a cluster node can be stopped from a
login node over a shared file system.
"""

from __future__ import annotations

import datetime
import os

from cdem_post.shared.files import atomic_write

COMPLETE_MARKER = "run_complete.txt"
FAILED_MARKER = "run_failed.txt"
STOPPED_MARKER = "run_stopped.txt"
STOP_REQUEST = "stop_requested.txt"
STATUSES = ("running", "complete", "failed", "stopped")
#: the marker of each ended status, in the order they are looked for (a failure wins)
STATUS_MARKERS = {"failed": FAILED_MARKER, "complete": COMPLETE_MARKER, "stopped": STOPPED_MARKER}


def run_status(folder: str | os.PathLike) -> str:
    """``complete``, ``failed`` or ``stopped`` from the folder's markers, else ``running``."""
    for status, marker in STATUS_MARKERS.items():
        if os.path.exists(os.path.join(folder, marker)):
            return status
    return "running"


def request_stop(folder: str | os.PathLike, reason: str = "requested") -> str:
    """Ask the engine running in ``folder`` to stop (it looks between chunks of steps); returns the file."""
    stamp = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    return atomic_write(os.path.join(folder, STOP_REQUEST), f"stop {reason} at {stamp}\n")
