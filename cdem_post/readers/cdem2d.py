"""The cdem2D run folder: ``modelresults<N>.txt`` increments (BRIEF §2, docs/FORMAT.md).

Format of one increment file, as written by cdem2D (C ``fprintf``) or by ``cdem-engine``:

- 0..n header or comment lines, then one row per element;
- columns ``x y radius layer`` (metres, metres, metres, integer; ``layer <= 0`` marks wall
  elements), optionally followed by ``sxx syy sxy`` (N/m², compression positive); other layouts
  through a column map (``--columns``);
- fields separated by spaces, tabs, commas or semicolons; LF or CRLF line ends;
- numbers with E/e/D exponents and C's ``nan``/``-nan``/``inf``/``-inf``;
- no id column: an element's identity is its row. Growth elements are appended; our engine keeps
  eroded elements with radius 0.

Our engine's header line is ``# increment N step S time T displacement D elements E``; when a
header declares ``elements E`` and the body has another row count, the file is refused as
incomplete. Files are ordered naturally by the number in their name (``modelresults9`` before
``modelresults10``); another name pattern is a glob given as ``pattern`` (``--pattern``).
Beside the increments: ``model_parameters.txt`` (the Summary, ``key = value``), ``runtime.txt``,
and the markers ``run_complete.txt`` / ``run_failed.txt``.
"""

from __future__ import annotations

import glob
import os
import re

from cdem_post.errors import CdemInputError
from cdem_post.shared import table as _table
from cdem_post.readers.base import (FrameInfo, RawIncrement, Reader, layout_for, parse_column_map,
                                    select_columns, stat_frame)
from cdem_post.readers.parameters import read_key_values
from cdem_post.shared import runfolder
from cdem_post.shared.runfolder import COMPLETE_MARKER, FAILED_MARKER

DEFAULT_PATTERN = runfolder.INCREMENT_PATTERN

_INT = re.compile(r"(\d+)")


def natural_key(name: str) -> tuple:
    """Sort key that orders embedded numbers by value: ``a9`` before ``a10``."""
    return tuple(int(p) if p.isdigit() else p.lower() for p in _INT.split(name))


def increment_number(name: str, position: int) -> int:
    """The N of ``modelresults<N>.txt``: the last integer in the file's stem, else the position."""
    nums = _INT.findall(os.path.splitext(name)[0])
    return int(nums[-1]) if nums else position


class Cdem2DFolderReader(Reader):
    """Reader for a folder of increment files.

    Parameters
    ----------
    path : folder
    pattern : str, optional
        Glob for increment file names, default ``modelresults*.txt``.
    columns : str or sequence, optional
        Column map, e.g. ``x,y,radius,layer,sxx,syy,sxy``.
    """

    format_name = "cdem2d-folder"

    def __init__(self, path, pattern: str | None = None, columns=None):
        super().__init__(path, pattern=pattern, columns=None if columns is None else
                         ",".join(parse_column_map(columns)))
        if not os.path.isdir(self.path):
            raise CdemInputError("is not a folder", self.path)
        self.pattern = pattern or DEFAULT_PATTERN
        if os.sep in self.pattern or "/" in self.pattern:
            raise CdemInputError(f"--pattern {self.pattern!r}: give a file-name glob such as "
                                 "'modelresults*.txt', without folders")
        self.columns = parse_column_map(columns)

    def frames(self) -> list[FrameInfo]:
        names = [os.path.basename(p) for p in glob.glob(os.path.join(glob.escape(self.path), self.pattern))]
        names = [n for n in names if not n.startswith(".") and os.path.isfile(os.path.join(self.path, n))]
        names.sort(key=natural_key)
        out = []
        for pos, name in enumerate(names):
            try:
                out.append(stat_frame(increment_number(name, pos), os.path.join(self.path, name)))
            except FileNotFoundError:  # removed between listing and stat
                continue
        numbers = [f.number for f in out]
        if len(set(numbers)) != len(numbers):
            dup = sorted({n for n in numbers if numbers.count(n) > 1})[0]
            same = [os.path.basename(f.path) for f in out if f.number == dup]
            raise CdemInputError(f"two increment files carry the number {dup}: {', '.join(same)}; "
                                 "remove one or narrow --pattern", self.path)
        return out

    def read(self, frame: FrameInfo) -> RawIncrement:
        table = _table.parse_table(frame.path)
        names = layout_for(table.values.shape[1], self.columns, frame.path)
        values, out_names = select_columns(table.values, names, frame.path, table.line_of_row)
        meta = _table.header_metadata(table.header)
        declared = meta.get("elements")
        if declared is not None and int(declared) != values.shape[0]:
            raise CdemInputError(f"the header declares {int(declared)} elements but the file has "
                                 f"{values.shape[0]} rows (incomplete or damaged file)", frame.path)
        if "increment" in meta and int(meta["increment"]) != frame.number:
            raise CdemInputError(f"the header says increment {int(meta['increment'])} but the file name "
                                 f"says {frame.number}", frame.path, 1)
        out_meta = {k: meta[k] for k in ("step", "time", "displacement") if k in meta}
        if declared is not None:
            out_meta["declared_elements"] = int(declared)
        out_meta["header"] = table.header
        return RawIncrement(values=values, columns=out_names, meta=out_meta)

    def parameters(self) -> dict:
        params: dict = {}
        for name in (runfolder.RUNTIME_FILE, runfolder.PARAMETERS_FILE):  # the summary wins over the input
            p = os.path.join(self.path, name)
            if os.path.isfile(p):
                params.update(read_key_values(p))
        return params

    def is_complete(self) -> bool:
        return os.path.exists(os.path.join(self.path, COMPLETE_MARKER)) or self.failure() is not None

    def failure(self) -> str | None:
        p = os.path.join(self.path, FAILED_MARKER)
        if not os.path.exists(p):
            return None
        with open(p, encoding="utf-8", errors="replace") as fh:
            return fh.read().strip() or "the run failed (no reason given)"

