"""Exports: SSPX point-displacement tables (BRIEF §2) and CSV tables.

SSPX layouts (no header):

- ``points`` (default): ``x y ux uy`` in metres, tab separated, 6 decimals — SSPX's DEM/GPS point
  tables. ``frame="eulerian"``: x, y are the current positions; ``"lagrangian"``: the reference
  positions.
- ``cdem``: ``layer x0 y0 ux uy radius``, tab separated, 4 decimals — the layout of cdem2D's public
  FTB.txt (reference positions).

Wall elements (layer <= 0) are left out unless asked for, as in FTB.txt; elements absent at the
reference or now (no displacement defined) are left out and counted.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import pandas as pd

from cdem_post.shared.files import atomic_write, in_existing_folder, write_csv  # noqa: F401  (write_csv: the API's)
from cdem_post.analysis.displacement import displacement, parse_increments, resolve_index
from cdem_post.analysis.quantities import QUANTITIES, check_stress, columns, quantity
from cdem_post.errors import CdemInputError
from cdem_post.shared.defaults import DEFAULT_LAG
from cdem_post.run import Run

LAYOUTS = ("points", "cdem")
FRAMES = ("eulerian", "lagrangian")


@dataclass(frozen=True)
class ExportResult:
    path: str
    rows: int
    skipped_absent: int
    skipped_walls: int


def sspx_table(run: Run, current=-1, reference="total", layout: str = "points", frame: str = "eulerian",
               include_walls: bool = False, lag: int = DEFAULT_LAG) -> tuple[pd.DataFrame, int, int]:
    """The rows of an SSPX export: (table, skipped_absent, skipped_walls)."""
    if layout not in LAYOUTS:
        raise CdemInputError(f"layout {layout!r}: expected 'points' (x y ux uy) or 'cdem' (layer x0 y0 ux uy radius)")
    if frame not in FRAMES:
        raise CdemInputError(f"frame {frame!r}: expected 'eulerian' or 'lagrangian'")
    d = displacement(run, current, reference, lag)
    walls = d["layer"].to_numpy() <= 0
    ok = np.isfinite(d["ux_m"].to_numpy()) & np.isfinite(d["uy_m"].to_numpy())
    keep = ok & (include_walls | ~walls)
    skipped_walls = int((ok & walls & ~keep).sum())
    skipped_absent = int((~ok & (include_walls | ~walls)).sum())
    d = d[keep]
    if layout == "points":
        xs, ys = (d["x_m"], d["y_m"]) if frame == "eulerian" else (d["x0_m"], d["y0_m"])
        table = pd.DataFrame({"x": xs, "y": ys, "ux": d["ux_m"], "uy": d["uy_m"]})
    else:
        table = pd.DataFrame({"layer": d["layer"], "x0": d["x0_m"], "y0": d["y0_m"], "ux": d["ux_m"],
                              "uy": d["uy_m"], "radius": d["radius_m"]})
    return table, skipped_absent, skipped_walls


def format_sspx(table: pd.DataFrame, layout: str) -> str:
    if layout == "points":
        row = "%.6f\t%.6f\t%.6f\t%.6f\n"
    else:
        row = "%d\t%.4f\t%.4f\t%.4f\t%.4f\t%.4f\n"
    values = table.to_numpy(dtype=np.float64)
    return (row * values.shape[0]) % tuple(values.ravel().tolist())


def export_sspx(run: Run, path, current=-1, reference="total", layout: str = "points",
                frame: str = "eulerian", include_walls: bool = False, lag: int = DEFAULT_LAG) -> ExportResult:
    """Write an SSPX table (atomically); returns what was written and what was left out."""
    table, absent, walls = sspx_table(run, current, reference, layout, frame, include_walls, lag)
    path = in_existing_folder(path)
    atomic_write(path, format_sspx(table, layout))
    return ExportResult(path=path, rows=len(table), skipped_absent=absent, skipped_walls=walls)


def write_structure(structure, folder) -> list[str]:
    """Write the tables of a :class:`~cdem_post.analysis.structures.Structure` as CSV files in ``folder``
    (created): faults (without their geometry), fault_history, offsets, horizons, surface, folds,
    structure. Returns their paths."""
    os.makedirs(folder, exist_ok=True)
    out = []
    for name in ("faults", "fault_history", "offsets", "horizons", "surface", "folds", "structure"):
        df = getattr(structure, name)
        if name == "faults":
            df = df.drop(columns=["geometry"])
        out.append(write_csv(df, os.path.join(folder, f"{name}.csv")))
    return out


# -- ParaView and OVITO: VTK time series and LAMMPS text dumps ------------------------------------

#: what the VTK and dump exports add unless told (σ1 too when the run has stress columns)
DEFAULT_QUANTITIES = ("displacement", "gamma_max", "uplift")


def _quantity_names(run: Run, quantities) -> tuple[str, ...]:
    """The exported quantities (:data:`cdem_post.analysis.quantities.QUANTITIES`), in the registry's order."""
    if quantities is None:
        names = list(DEFAULT_QUANTITIES)
        if len(run) and run[-1].has_stress:
            names.append("sigma_1")
        return tuple(names)
    if isinstance(quantities, str):
        quantities = [q for q in quantities.split(",") if q.strip()]
    names = [quantity(q.strip()).name for q in quantities]
    check_stress(run, names)
    return tuple(n for n in QUANTITIES if n in names)


def point_data(run: Run, current: int, reference="total", quantities=None, lag: int = DEFAULT_LAG) -> dict[str, np.ndarray]:
    """Per-element arrays of increment ``current`` for the exports: ``id`` (row + 1), ``radius_m``,
    ``layer``, ``is_wall`` and the columns of the ``quantities`` (SI; NaN where undefined)."""
    inc = run[current]
    out = {"id": np.arange(1, len(inc) + 1, dtype=np.int64), "radius_m": np.asarray(inc.radius, float),
           "layer": np.asarray(inc.layer, np.int64), "is_wall": inc.is_wall.astype(np.int64)}
    for name in _quantity_names(run, quantities):
        out.update(columns(run, current, name, reference, lag))
    return out


def collection_times(run: Run, indices) -> tuple[str, list[float]]:
    """The time axis of an exported series: the boundary displacement (m, axial strain for a biaxial
    test) when it grows strictly over ``indices``, else the model time (s), else the increment number."""
    for kind in ("displacement", "time"):
        values = [getattr(run[i], kind) for i in indices]
        if all(v is not None for v in values) and all(b > a for a, b in zip(values, values[1:])):
            return kind, [float(v) for v in values]
    return "increment", [float(run[i].number) for i in indices]


def _progress(total: int, progress, desc: str):
    from cdem_post.shared.progress import progress as progress_report

    return progress_report(total, desc, "increment", progress, leave=False)


class _present_frames:
    """Iterate the exported increments as (increment, present mask, point data of the present elements),
    with a progress bar; ``absent`` counts the rows left out."""

    def __init__(self, run: Run, indices, reference, names, lag: int, progress, desc: str):
        self.run, self.indices, self.reference, self.names, self.lag = run, indices, reference, names, lag
        self.progress, self.desc, self.absent = progress, desc, 0

    def __iter__(self):
        with _progress(len(self.indices), self.progress, self.desc) as bar:
            for i in self.indices:
                inc = self.run[i]
                keep = inc.present
                self.absent += int((~keep).sum())
                data = point_data(self.run, i, self.reference, self.names, self.lag)
                yield inc, keep, {k: v[keep] for k, v in data.items()}
                bar.update(1)


def _writable_folder(folder: str) -> str:
    """``folder`` (absolute), created inside an existing parent."""
    folder = in_existing_folder(folder)
    os.makedirs(folder, exist_ok=True)
    return folder


@dataclass(frozen=True)
class SeriesResult:
    """What an export of several increments wrote."""

    paths: list[str]  # the files written (the collection first, for VTK)
    increments: list[int]  # the 0-based indices exported
    time_axis: str  # what the collection's times are: displacement, time or increment
    absent: int  # element rows left out, over all exported increments (absent elements)


def to_vtk(run: Run, out_dir, increments="all", reference="total", quantities=None, lag: int = DEFAULT_LAG,
           name: str | None = None, progress: bool | None = None, faults: bool = False) -> SeriesResult:
    """One VTK file per increment and a ParaView collection (``.pvd``) of them.

    Each ``<name>_<N>.vtu`` (N the increment number; VTK XML unstructured grid, binary, written by
    ``pyevtk``) holds the present elements as points (x, y, z = 0, m) with the point data of
    :func:`point_data`; ParaView's Glyph filter scales disks by ``radius_m``. ``<name>.pvd`` lists them
    with the times of :func:`collection_times`, so ParaView opens it as an animation. Every file is
    written atomically. Returns what was written.

    With ``faults``, the measured structures (:func:`cdem_post.analysis.structure` over the exported
    increments, so faults keep their identity) go beside the points: ``<name>_faults_<N>.vtu`` with
    the fault traces and ``<name>_horizons_<N>.vtu`` with the horizon pieces as poly-lines (VTK
    unstructured grids of VTK_POLY_LINE cells, as pyevtk writes them; cell data: fault, dip_deg,
    throw_m, heave_m, active, reverse / horizon, piece), and a ``.pvd`` collection of each.
    """
    from pyevtk.hl import pointsToVTK

    out_dir = _writable_folder(out_dir)
    name = name or (os.path.basename(os.path.normpath(run.path)) or "run")
    indices = _selection(run, increments)
    names = _quantity_names(run, quantities)
    axis, times = collection_times(run, indices)
    files = []
    frames = _present_frames(run, indices, reference, names, lag, progress, "export-vtk")
    for inc, keep, data in frames:
        data = {k: np.ascontiguousarray(v) for k, v in data.items()}
        x = np.ascontiguousarray(inc.x[keep], dtype=np.float64)
        y = np.ascontiguousarray(inc.y[keep], dtype=np.float64)
        final = os.path.join(out_dir, f"{name}_{inc.number}.vtu")
        tmp = os.path.join(out_dir, f".{name}_{inc.number}.{os.getpid()}.tmp")
        try:
            written = pointsToVTK(tmp, x, y, np.zeros_like(x), data=data)
            os.replace(written, final)
        finally:
            for leftover in (tmp, tmp + ".vtu"):
                if os.path.exists(leftover):
                    os.unlink(leftover)
        files.append(final)
    pvd = _write_pvd(out_dir, name, axis, times, files)
    extra = _structure_vtk(run, out_dir, name, indices, axis, times, lag) if faults else []
    return SeriesResult(paths=[pvd, *files, *extra], increments=indices, time_axis=axis, absent=frames.absent)


def _write_pvd(out_dir: str, name: str, axis: str, times, files) -> str:
    """A ParaView collection ``<name>.pvd`` of ``files`` at ``times``; returns its path."""
    rows = "".join(f'    <DataSet timestep="{t:.10g}" group="" part="0" file="{os.path.basename(f)}"/>\n'
                   for t, f in zip(times, files))
    pvd = os.path.join(out_dir, f"{name}.pvd")
    atomic_write(pvd, '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                      f'  <!-- cdem-post export-vtk: timesteps are the increments\' {axis} -->\n'
                      f"  <Collection>\n{rows}  </Collection>\n</VTKFile>\n")
    return pvd


def _write_polylines(path: str, lines: list[np.ndarray], cell_data: dict[str, np.ndarray]) -> str:
    """Poly-lines (each an (n, 2) array, m) as a VTK file at ``path`` (atomically); an increment without
    any gets one degenerate line of a single point at the origin with NaN data, as VTK files cannot be
    empty."""
    from pyevtk.hl import polyLinesToVTK

    if not lines:
        lines = [np.zeros((1, 2))]
        cell_data = {k: np.full(1, np.nan) for k in cell_data}
    xy = np.concatenate(lines)
    tmp = f"{path[:-4]}.{os.getpid()}.tmp"
    try:
        written = polyLinesToVTK(tmp, np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]),
                                 np.zeros(len(xy)), pointsPerLine=np.array([len(v) for v in lines], np.int64),
                                 cellData={k: np.ascontiguousarray(v, dtype=np.float64) for k, v in cell_data.items()})
        os.replace(written, path)
    finally:
        for leftover in (tmp, tmp + ".vtu"):
            if os.path.exists(leftover):
                os.unlink(leftover)
    return path


def _structure_vtk(run: Run, out_dir: str, name: str, indices, axis: str, times, lag: int) -> list[str]:
    """The fault traces and horizons of the exported increments as poly-line files and collections."""
    from cdem_post.analysis.structures import structure

    res = structure(run, ",".join(str(i) for i in indices), lag, progress=False)
    fault_files, horizon_files = [], []
    for i in indices:
        number = run[i].number
        f = res.faults[res.faults["increment"] == i]
        fault_files.append(_write_polylines(
            os.path.join(out_dir, f"{name}_faults_{number}.vtu"), [np.asarray(g.coords) for g in f["geometry"]],
            {"fault": f["fault"].to_numpy(), "dip_deg": f["dip_deg"].to_numpy(), "throw_m": f["throw_m"].to_numpy(),
             "heave_m": f["heave_m"].to_numpy(), "active": f["active"].to_numpy(float),
             "reverse": (f["sense"] == "reverse").to_numpy(float)}))
        h = res.horizons[res.horizons["increment"] == i]
        groups = list(h.groupby(["horizon", "piece"], sort=True))
        horizon_files.append(_write_polylines(
            os.path.join(out_dir, f"{name}_horizons_{number}.vtu"), [g[["x_m", "y_m"]].to_numpy() for _, g in groups],
            {"horizon": np.array([k[0] for k, _ in groups], float), "piece": np.array([k[1] for k, _ in groups], float)}))
    return [_write_pvd(out_dir, f"{name}_faults", axis, times, fault_files),
            _write_pvd(out_dir, f"{name}_horizons", axis, times, horizon_files), *fault_files, *horizon_files]


def _selection(run: Run, increments) -> list[int]:
    """Indices from a selection string (:func:`parse_increments`) or a list of indices."""
    if increments is None or isinstance(increments, str):
        return parse_increments(increments or "all", len(run))
    return [resolve_index(run, i) for i in increments]


def format_dump_frame(timestep: int, x, y, data: dict[str, np.ndarray], box) -> str:
    """One frame of a LAMMPS text dump (``ITEM: TIMESTEP`` … ``ITEM: ATOMS id type x y z radius …``)."""
    n = x.size
    (xlo, xhi), (ylo, yhi) = box
    extra = [k for k in data if k not in ("id", "layer", "radius_m", "is_wall")]
    header = (f"ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS ff ff pp\n"
              f"{xlo:.6f} {xhi:.6f}\n{ylo:.6f} {yhi:.6f}\n-0.5 0.5\n"
              f"ITEM: ATOMS id type x y z radius is_wall {' '.join(extra)}\n")
    cols = [data["id"], data["layer"], x, y, data["radius_m"], data["is_wall"]] + [data[k] for k in extra]
    fmt = "%d %d %.6f %.6f 0 %.6f %d" + "".join(" %.10g" for _ in extra) + "\n"  # z = 0 written as a literal
    body = np.column_stack([np.asarray(c, dtype=np.float64) for c in cols])
    rows = (fmt * n) % tuple(body.ravel().tolist()) if n else ""
    return header + rows


def to_dump(run: Run, path, increments="all", reference="total", quantities=None, lag: int = DEFAULT_LAG,
            progress: bool | None = None) -> SeriesResult:
    """A multi-frame LAMMPS text dump that OVITO and LAMMPS read.

    One frame per increment: ``ITEM: TIMESTEP`` is the engine's step when the header gives it (else
    the increment number), ``id`` the row + 1 (so OVITO's own displacement and strain modifiers pair
    elements across frames), ``type`` the layer (0 for walls), x y z (z = 0) and ``radius`` in metres,
    ``is_wall`` and the quantities of :func:`point_data`. Absent (eroded) elements are left out of a
    frame; the others keep their ids. The box is the bounding box of every exported frame. Written
    atomically; returns what was written.
    """
    path = in_existing_folder(path)
    indices = _selection(run, increments)
    names = _quantity_names(run, quantities)
    lo = np.array([np.inf, np.inf])
    hi = -lo
    for i in indices:
        inc = run[i]
        m = inc.present
        if m.any():
            r = inc.radius[m]
            lo = np.minimum(lo, [np.min(inc.x[m] - r), np.min(inc.y[m] - r)])
            hi = np.maximum(hi, [np.max(inc.x[m] + r), np.max(inc.y[m] + r)])
    box = ((lo[0], hi[0]), (lo[1], hi[1])) if np.isfinite(lo).all() else ((0.0, 1.0), (0.0, 1.0))
    texts = []
    frames = _present_frames(run, indices, reference, names, lag, progress, "export-dump")
    for inc, keep, data in frames:
        step = int(inc.step) if inc.step is not None else int(inc.number)
        texts.append(format_dump_frame(step, inc.x[keep], inc.y[keep], data, box))
    atomic_write(path, "".join(texts))
    return SeriesResult(paths=[path], increments=indices, time_axis="step", absent=frames.absent)
