"""``cdem-post seismic``: a run's synthetic seismic sections and their labels as files, and training
sets of many runs and increments as one dataset (docs/SEISMIC.md).

Per increment N (its number in the run), in the output folder:

- ``seismic_N.sgy``: SEG-Y rev 1 (IEEE floats), one trace per column; the depth sample interval in
  the binary header in millimetres (the field seismic time data keeps in microseconds), the binary
  header's measurement system 1 (metres); per trace its x as the CDP X (bytes 181–184) and source X
  (73–76) in centimetres (coordinate scalar −100, bytes 71–72), and the elevation of its first sample
  as the receiver group elevation (41–44, scalar −100 at 69–70). The textual header says all this.
- ``seismic_N.npy``: the amplitude, float32 (rows top down, one column per trace).
- ``seismic_N.png``: the section (grey or red-white-blue, colour bar, scale bar).
- ``labels_N.npz``: on the same grid ``fault_mask``, ``fault_id``, ``horizon``, ``layer``,
  ``gamma_max``, and ``x_m``, ``y_m``, ``pixel_m``; ``labels_N.png``: the labels over the section.
- ``properties.csv``: the velocity and density table used; ``seismic.json``: the settings.

:func:`training_set` gathers sections (of many runs and increments) into one xarray dataset written as
zarr, one chunk per sample (``cdem-post batch --analysis seismic --dataset OUT.zarr``).
"""

from __future__ import annotations

import io
import json
import os

import numpy as np

from cdem_post.analysis.seismic import Section, SeismicSettings, seismic
from cdem_post.errors import CdemInputError
from cdem_post.shared.files import atomic_path, atomic_write
from cdem_post.shared.version import __version__

#: what the label arrays are called in labels_N.npz and in a training set
LABELS = ("fault_mask", "fault_id", "horizon", "layer", "gamma_max")
#: the largest sample interval the binary header's 2-byte count of millimetres holds
MAX_SEGY_PIXEL_M = 32.767


def _temporary(path: str) -> str:
    folder, name = os.path.split(os.path.abspath(path))
    return os.path.join(folder, f".{name}.{os.getpid()}.tmp")


def text_header(section: Section, run_name: str = "") -> str:
    """The SEG-Y textual header's 40 lines (module docstring)."""
    s = section.settings
    lines = [f"cdem-post {__version__} synthetic seismic, depth domain",
             f"run {run_name}"[:76], f"increment {section.number}, displacement {section.displacement_m:.3f} m",
             f"wavelet {s.wavelet.label}, method {s.method}"
             + (f", max angle {s.max_angle_deg:g} deg" if s.method == "psf" else ""),
             f"layers {s.layers}, damage {s.damage}, noise snr {s.noise}",
             f"traces {section.amplitude.shape[1]}, samples {section.amplitude.shape[0]}",
             f"trace spacing and depth sample interval {section.pixel_m:g} m",
             "sample interval (binary header bytes 3217-3218) in millimetres of depth",
             "measurement system metres (bytes 3255-3256 = 1), data IEEE float (format 5)",
             "x of each trace: CDP X (181-184) and source X (73-76), cm, scalar -100 (71-72)",
             f"first sample elevation {section.y_m[0]:.2f} m: receiver elevation (41-44), cm",
             "amplitude: reflection amplitude, a flat interface of coefficient R peaks at R",
             "labels on the same grid in labels_N.npz (fault mask, horizons, layers, gamma max)"]
    return "\n".join(lines)


def write_segy(section: Section, path, run_name: str = "") -> str:
    """The section as SEG-Y (module docstring); written whole or not at all. Returns the path."""
    import segyio

    dz_mm = int(round(section.pixel_m * 1000.0))
    if dz_mm > 32767 or dz_mm < 1:
        raise CdemInputError(f"--pixel {section.pixel_m:g} m: SEG-Y's sample interval is a 2-byte count of "
                             f"millimetres (1 mm to {MAX_SEGY_PIXEL_M} m); choose a pixel in that range")
    data = np.ascontiguousarray(section.amplitude.T, dtype=np.float32)  # one row per trace
    nx, nz = data.shape
    spec = segyio.spec()
    spec.format = 5
    spec.samples = np.arange(nz) * dz_mm / 1000.0
    spec.tracecount = nx
    path = os.path.abspath(os.fspath(path))
    with atomic_path(path) as tmp, segyio.create(tmp, spec) as f:
        f.text[0] = segyio.tools.create_text_header(
            {k + 1: line for k, line in enumerate(text_header(section, run_name).splitlines())})
        f.bin.update({segyio.BinField.Interval: dz_mm, segyio.BinField.Samples: nz,
                      segyio.BinField.Format: 5, segyio.BinField.MeasurementSystem: 1,
                      segyio.BinField.Traces: 1, segyio.BinField.SEGYRevision: 1})
        xs = np.rint(section.x_m * 100.0).astype(np.int64)
        elevation = int(round(section.y_m[0] * 100.0))
        for j in range(nx):
            f.header[j] = {segyio.TraceField.TRACE_SEQUENCE_LINE: j + 1, segyio.TraceField.TRACE_SEQUENCE_FILE: j + 1,
                           segyio.TraceField.CDP: j + 1, segyio.TraceField.TraceNumber: j + 1,
                           segyio.TraceField.CDP_X: int(xs[j]), segyio.TraceField.SourceX: int(xs[j]),
                           segyio.TraceField.GroupX: int(xs[j]),
                           segyio.TraceField.SourceGroupScalar: -100, segyio.TraceField.ElevationScalar: -100,
                           segyio.TraceField.ReceiverGroupElevation: elevation,
                           segyio.TraceField.TRACE_SAMPLE_COUNT: nz, segyio.TraceField.TRACE_SAMPLE_INTERVAL: dz_mm}
        f.trace = data
    return path


def read_segy(path) -> dict:
    """A SEG-Y written by :func:`write_segy`, back: ``amplitude`` (rows top down), ``x_m``,
    ``pixel_m``, ``top_elevation_m``, ``text``."""
    import segyio

    with segyio.open(os.fspath(path), ignore_geometry=True) as f:
        data = segyio.tools.collect(f.trace[:]).T
        scalar = f.header[0][segyio.TraceField.SourceGroupScalar]
        factor = 1.0 / -scalar if scalar < 0 else float(scalar or 1)
        x = np.array([h[segyio.TraceField.CDP_X] for h in f.header]) * factor
        escalar = f.header[0][segyio.TraceField.ElevationScalar]
        efactor = 1.0 / -escalar if escalar < 0 else float(escalar or 1)
        return {"amplitude": data, "x_m": x, "pixel_m": f.bin[segyio.BinField.Interval] / 1000.0,
                "top_elevation_m": f.header[0][segyio.TraceField.ReceiverGroupElevation] * efactor,
                "text": segyio.tools.wrap(f.text[0])}


def _npy_bytes(array) -> bytes:
    buf = io.BytesIO()
    np.save(buf, array)
    return buf.getvalue()


def label_arrays(section: Section) -> dict:
    """The labels and the grid's coordinates, as written to labels_N.npz."""
    return {**{k: section.labels[k] for k in LABELS}, "x_m": section.x_m, "y_m": section.y_m,
            "pixel_m": np.float64(section.pixel_m)}


def write_section(section: Section, out_dir, run_name: str = "", cmap: str = "gray", segy: bool = True,
                  pictures: bool = True) -> list[str]:
    """One section's files (module docstring) in ``out_dir``; returns their paths."""
    from cdem_post.render.seismic import write_section_png

    n = section.number
    base = lambda name: os.path.join(out_dir, name)  # noqa: E731
    paths = []
    if segy:
        paths.append(write_segy(section, base(f"seismic_{n}.sgy"), run_name))
    paths.append(atomic_write(base(f"seismic_{n}.npy"), _npy_bytes(section.amplitude)))
    buf = io.BytesIO()
    np.savez_compressed(buf, **label_arrays(section))
    paths.append(atomic_write(base(f"labels_{n}.npz"), buf.getvalue()))
    if pictures:
        paths.append(write_section_png(section, base(f"seismic_{n}.png"), cmap, run_name=run_name))
        paths.append(write_section_png(section, base(f"labels_{n}.png"), labels=True, run_name=run_name))
    return [os.path.abspath(p) for p in paths]


def make_seismic(run, out_dir, increment="last", settings: SeismicSettings | None = None, labels: bool = True,
                 cmap: str = "gray", progress: bool | None = None, segy: bool = True,
                 pictures: bool = True) -> tuple[list[Section], list[str]]:
    """The seismic of ``run``'s selected increments written to ``out_dir`` (created); returns the
    sections and every path written (the table and settings last)."""
    settings = settings or SeismicSettings()
    os.makedirs(out_dir, exist_ok=True)
    sections = seismic(run, increment, settings, labels=labels, progress=progress)
    name = os.path.basename(os.path.normpath(str(run.path)))
    paths = []
    for s in sections:
        paths += write_section(s, out_dir, name, cmap, segy, pictures)
    table = sections[0].table
    paths.append(os.path.abspath(atomic_write(os.path.join(out_dir, "properties.csv"), table.to_csv())))
    info = {"run": os.path.abspath(str(run.path)), **settings.describe(), "pixel_m": sections[0].pixel_m,
            "background_velocity_m_s": sections[0].background_velocity_m_s,
            "increments": [s.number for s in sections], "labels": labels, "units": "m, m/s, kg/m3"}
    paths.append(os.path.abspath(atomic_write(os.path.join(out_dir, "seismic.json"), json.dumps(info, indent=1))))
    return sections, paths


def _tiles(shape, patch):
    """Top-left corners of ``patch``-sized tiles covering ``shape`` (stride = patch; the last tile of a
    row or column aligned with the image's end; one tile where the image is smaller)."""
    starts = []
    for n, p in zip(shape, patch):
        s = list(range(0, max(n - p, 0) + 1, p))
        if n > p and s[-1] != n - p:
            s.append(n - p)
        starts.append(s)
    return [(r, c) for r in starts[0] for c in starts[1]]


#: each training-set variable's dtype and its value where a sample is padded
_DATASET_VARIABLES = {"seismic": (np.float32, 0.0), "fault_mask": (np.uint8, 0), "fault_id": (np.int32, 0),
                      "horizon": (np.int16, 0), "layer": (np.int16, -2), "gamma_max": (np.float32, np.nan),
                      "valid": (np.uint8, 0)}


def _sample_arrays(amplitude, labels, r0, c0, shape):
    out = {}
    h, w = shape
    sources = {"seismic": amplitude, **{k: labels[k] for k in LABELS},
               "valid": np.ones(amplitude.shape, np.uint8)}
    for name, (dtype, pad) in _DATASET_VARIABLES.items():
        a = np.full(shape, pad, dtype)
        piece = sources[name][r0:r0 + h, c0:c0 + w]
        a[:piece.shape[0], :piece.shape[1]] = piece
        out[name] = a
    return out


def training_set(items, out, patch: tuple[int, int] | None = None, attrs: dict | None = None,
                 batch: int = 16) -> dict:
    """Sections written by :func:`write_section` gathered into one xarray dataset written as zarr at
    ``out`` (replaced whole: written beside it, then renamed), one chunk per sample.

    ``items``: dicts with ``run`` (path), ``number`` (increment), ``displacement_m``, ``npy`` and
    ``npz`` (the section's files). Without ``patch`` each section is one sample, padded to the largest
    (rows, columns) at the bottom and right (``valid`` 0 there; ``layer`` −2, ``seismic`` 0,
    ``gamma_max`` NaN); with ``patch`` = (rows, columns) each section is cut into tiles of that size.
    Every section must share one pixel. Returns {"path", "samples", "shape"}.
    """
    import shutil
    import warnings

    try:
        import xarray as xr
        import zarr  # noqa: F401  (xarray's zarr backend)
    except ImportError:
        raise CdemInputError("a training set is written with xarray and zarr, which are not installed: "
                             "pip install 'cdem-toolkit[seismic]'") from None

    items = list(items)
    if not items:
        raise CdemInputError("no sections to gather into a training set")
    metas = []
    for it in items:
        with np.load(it["npz"]) as z:
            metas.append((float(z["pixel_m"]), float(z["x_m"][0]), float(z["y_m"][0])))
        it["shape"] = np.load(it["npy"], mmap_mode="r").shape
    pixels = sorted({m[0] for m in metas})
    if len(pixels) > 1:
        raise CdemInputError(f"the sections have different pixels ({', '.join(f'{p:g}' for p in pixels)} m); a training "
                             "set needs one: give --pixel")
    pixel = pixels[0]
    shape = tuple(patch) if patch else tuple(int(max(it["shape"][k] for it in items)) for k in (0, 1))
    runs = sorted({os.path.abspath(it["run"]) for it in items})
    out = os.path.abspath(os.fspath(out))
    tmp = _temporary(out)
    if os.path.exists(tmp):
        shutil.rmtree(tmp)
    samples, pending, written = 0, [], False
    info = {"runs": json.dumps(runs), "pixel_m": pixel, "rows": "top down (z: depth index)",
            "created_by": f"cdem-post {__version__}", "units": "m, m/s, kg/m3",
            "layer_codes": "element layer >= 1, -1 water, 0 basement, -2 padding",
            **{k: json.dumps(v) if isinstance(v, (dict, list)) else v for k, v in (attrs or {}).items()
               if v is not None}}

    def flush():
        nonlocal written, pending
        if not pending:
            return
        data = {name: (("sample", "z", "x"), np.stack([p[0][name] for p in pending]))
                for name in _DATASET_VARIABLES}
        coords = {k: ("sample", np.array([p[1][k] for p in pending])) for k in pending[0][1]}
        ds = xr.Dataset(data, coords=coords, attrs=info)
        with warnings.catch_warnings():  # zarr 3's notice that consolidated metadata is its extension
            warnings.filterwarnings("ignore", message="Consolidated metadata", category=UserWarning)
            if not written:
                ds.to_zarr(tmp, mode="w", encoding={name: {"chunks": (1, *shape)} for name in _DATASET_VARIABLES},
                           consolidated=True)
                written = True
            else:
                ds.to_zarr(tmp, append_dim="sample", consolidated=True)
        pending = []

    try:
        for it, (px, x0, y0) in zip(items, metas):
            amplitude = np.load(it["npy"])
            with np.load(it["npz"]) as z:
                labels = {k: z[k] for k in LABELS}
            corners = _tiles(amplitude.shape, shape) if patch else [(0, 0)]
            for r0, c0 in corners:
                meta = {"run_index": runs.index(os.path.abspath(it["run"])), "increment": int(it["number"]),
                        "displacement_m": float(it["displacement_m"]), "row0": int(r0), "col0": int(c0),
                        "x0_m": x0 + c0 * pixel, "y0_m": y0 - r0 * pixel}
                pending.append((_sample_arrays(amplitude, labels, r0, c0, shape), meta))
                samples += 1
                if len(pending) >= batch:
                    flush()
        flush()
        if os.path.exists(out):
            old = out + f".old-{os.getpid()}"
            os.replace(out, old)
            os.replace(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return {"path": out, "samples": samples, "shape": shape}
