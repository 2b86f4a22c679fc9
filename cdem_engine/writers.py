"""The run-folder writer (docs/FORMAT.md): increments, summary, markers — each written atomically.

Every file is written to a hidden temporary name in the same folder, flushed, and renamed onto its
final name, so a reader never sees a half-written file and a killed run loses nothing it had
finished writing.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import numpy as np

from cdem_post.shared.files import atomic_write  # noqa: F401  (the writer's, and re-exported for the engine)
from cdem_post.shared.markers import (COMPLETE_MARKER, FAILED_MARKER, STOP_REQUEST,  # noqa: F401
                                      STOPPED_MARKER, request_stop)

INCREMENT_NAME = "modelresults{number}.txt"
PARAMETERS_FILE = "model_parameters.txt"
RUNTIME_FILE = "runtime.txt"

#: printf formats of the increment columns: positions and radii to 1 µm, stress to 1 mPa
COLUMN_FORMATS = {"x": "%.6f", "y": "%.6f", "radius": "%.6f", "layer": "%d",
                  "sxx": "%.6e", "syy": "%.6e", "sxy": "%.6e"}


def format_increment(number: int, step: int, time_s: float, displacement: float,
                     columns: Mapping[str, np.ndarray]) -> bytes:
    """The text of one increment file.

    Parameters
    ----------
    number : int
        Display increment N.
    step : int
        Solver step.
    time_s : float
        Model time (s).
    displacement : float
        Net boundary displacement (m), or axial strain for a biaxial test.
    columns : mapping
        ``x``, ``y``, ``radius`` (m), ``layer`` (int), optionally ``sxx``, ``syy``, ``sxy`` (Pa,
        compression positive), in that order.
    """
    names = list(columns)
    expected = ["x", "y", "radius", "layer"]
    if names[:4] != expected or names[4:] not in ([], ["sxx", "syy", "sxy"]):
        raise ValueError(f"columns must be {expected} (+ sxx syy sxy), got {names}")
    n = len(columns["x"])
    header = (f"# increment {number} step {step} time {time_s:.10g} displacement {displacement:.10g} "
              f"elements {n}\n")
    row = " ".join(COLUMN_FORMATS[c] for c in names) + "\n"
    data = np.column_stack([np.asarray(columns[c], dtype=np.float64) for c in names])
    # one %-format over the whole table: several times faster than np.savetxt's row loop
    return (header + (row * n) % tuple(data.ravel().tolist())).encode("ascii")


def write_increment(folder: str | os.PathLike, number: int, step: int, time_s: float,
                    displacement: float, columns: Mapping[str, np.ndarray]) -> str:
    """Write ``modelresults<number>.txt`` atomically; returns its path."""
    path = os.path.join(folder, INCREMENT_NAME.format(number=number))
    return atomic_write(path, format_increment(number, step, time_s, displacement, columns))


def format_key_values(values: Mapping[str, object], title: str, comments: Mapping[str, str] | None = None) -> str:
    """``key = value`` lines with a title comment; lists are comma separated."""
    lines = [f"# {t}" for t in title.splitlines()]
    comments = comments or {}
    width = max((len(k) for k in values), default=0)
    for k, v in values.items():
        if isinstance(v, bool):
            text = "true" if v else "false"
        elif isinstance(v, (list, tuple, np.ndarray)):
            text = ", ".join(_fmt(x) for x in v)
        elif v is None:
            text = "none"
        else:
            text = _fmt(v)
        line = f"{k:<{width}} = {text}"
        if k in comments:
            line += f"  # {comments[k]}"
        lines.append(line)
    return "\n".join(lines) + "\n"


def _fmt(v) -> str:
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return str(v)


def write_key_values(path: str | os.PathLike, values: Mapping[str, object], title: str,
                     comments: Mapping[str, str] | None = None) -> str:
    return atomic_write(path, format_key_values(values, title, comments))


def write_complete(folder: str | os.PathLike, message: str = "run complete") -> str:
    return atomic_write(os.path.join(folder, COMPLETE_MARKER), message.rstrip() + "\n")


def write_failed(folder: str | os.PathLike, reason: str) -> str:
    return atomic_write(os.path.join(folder, FAILED_MARKER), reason.rstrip() + "\n")


def write_stopped(folder: str | os.PathLike, message: str) -> str:
    return atomic_write(os.path.join(folder, STOPPED_MARKER), message.rstrip() + "\n")


def remove_markers(folder: str | os.PathLike, *names: str) -> None:
    """Delete those marker files of ``folder`` that exist."""
    for name in names:
        path = os.path.join(folder, name)
        if os.path.exists(path):
            os.unlink(path)
