"""The assembly: packing, cutting to size, layering, walls, and the packing cache (BRIEF §3).

Packing (an equivalent of gravitational deposition): disks of the four radii, drawn uniformly,
are placed at random over a box taller than the assembly and relaxed iteratively — every
overlapping pair pushed apart by half its overlap, every disk drawn down by a shrinking
"gravity" step and clamped into the box — until the pile is dense (packing fraction ≈ 0.8 with
overlaps of a few per cent of a radius). The pile is then cut at the assembly's height and split
into 24 layers of equal thickness. The engine's equilibration phase settles it under the run's own
gravity and contact law before any boundary moves.

A packed assembly is cached as a text file (``x y radius`` per line, metres, with a header) under
``$CDEM_CACHE_DIR`` (default ``~/.cache/cdem-toolkit/assemblies``), keyed by width, height,
radii and seed, so the same set-up reuses it; ``assembly_file`` gives one instead (it is cut to
the set-up's width and height).
"""

from __future__ import annotations

import os

import numpy as np
from scipy.spatial import cKDTree

from cdem_engine.writers import atomic_write
from cdem_post.errors import CdemInputError

PREGROWTH_LAYERS = 24


def relaxed_packing(width_m: float, height_m: float, radii_m, fraction: float, rng: np.random.Generator,
                    iterations: int = 1500, settle: bool = False, floor=None):
    """A dense random packing of disks in a box by repeated pushing apart of overlapping pairs.

    With ``settle`` each iteration also draws every disk down by a step that shrinks to zero
    over the iterations (a deposition), so the pile rests on the floor with a free top.
    ``floor(x)`` (optional) is the height of an uneven floor: disks are kept above it.
    """
    radii_m = np.asarray(radii_m, dtype=float)
    mean_area = np.pi * np.mean(radii_m ** 2)
    n = int(fraction * width_m * height_m / mean_area)
    r = rng.choice(radii_m, size=n)
    x = rng.uniform(r, width_m - r)
    y = rng.uniform(r, height_m - r)
    reach = 2 * radii_m.max()
    for it in range(iterations):
        if settle:
            y = np.maximum(y - 0.05 * radii_m.min() * max(0.0, 1.0 - it / (0.7 * iterations)), r)
            if floor is not None:
                y = np.maximum(y, floor(x) + r)
        pairs = cKDTree(np.column_stack([x, y])).query_pairs(reach, output_type="ndarray")
        if pairs.size == 0:
            break
        i, j = pairs[:, 0], pairs[:, 1]
        dx, dy = x[j] - x[i], y[j] - y[i]
        d = np.hypot(dx, dy)
        overlap = r[i] + r[j] - d
        hit = overlap > 0
        if not hit.any():
            if not settle or it > 0.7 * iterations:
                break
            continue
        i, j, dx, dy, d, overlap = i[hit], j[hit], dx[hit], dy[hit], np.maximum(d[hit], 1e-9), overlap[hit]
        push = 0.5 * overlap / d
        mx = np.zeros(n)
        my = np.zeros(n)
        np.add.at(mx, i, -push * dx)
        np.add.at(my, i, -push * dy)
        np.add.at(mx, j, push * dx)
        np.add.at(my, j, push * dy)
        x = np.clip(x + mx, r, width_m - r)
        y = np.clip(y + my, r, None if settle else height_m - r)
        if floor is not None:
            y = np.maximum(y, floor(x) + r)
    return x, y, r


def cache_dir() -> str:
    return os.environ.get("CDEM_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "cdem-toolkit",
                                                            "assemblies")


def cache_name(width_m: float, height_m: float, radii_m, seed: int) -> str:
    radii = "-".join(f"{r:g}" for r in radii_m)
    return f"assembly_{width_m:g}x{height_m:g}m_r{radii}_seed{seed}.txt"


def write_assembly(path, x, y, r, note: str) -> str:
    header = f"# cdem assembly: {note}\n# x_m y_m radius_m\n"
    body = ("%.6f %.6f %.6f\n" * x.size) % tuple(np.column_stack([x, y, r]).ravel().tolist())
    return atomic_write(path, header + body)


def read_assembly(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read ``x y radius`` (or more columns; the first three are used) in metres."""
    from cdem_post.readers._table import parse_table

    table = parse_table(path)
    if table.values.shape[1] < 3:
        raise CdemInputError(f"an assembly file needs columns x y radius (metres); found {table.values.shape[1]}",
                             path)
    x, y, r = table.values[:, 0], table.values[:, 1], table.values[:, 2]
    bad = np.flatnonzero(~(r > 0) | ~np.isfinite(x) | ~np.isfinite(y))
    if bad.size:
        raise CdemInputError("expected finite positions and a radius > 0", path, int(table.body_lines[bad[0]]))
    return x.copy(), y.copy(), r.copy()


def packed_assembly(width_m: float, height_m: float, radii_m, seed: int, assembly_file: str | None = None):
    """Element centres and radii of the assembly, cut to ``width_m`` × ``height_m``.

    Returns (x, y, radius, source) where source says where it came from.
    """
    if assembly_file is not None:
        x, y, r = read_assembly(assembly_file)
        source = os.path.abspath(assembly_file)
    else:
        path = os.path.join(cache_dir(), cache_name(width_m, height_m, radii_m, seed))
        if os.path.exists(path):
            x, y, r = read_assembly(path)
            source = path
        else:
            rng = np.random.default_rng(seed)
            x, y, r = relaxed_packing(width_m, height_m * 1.12, radii_m, 0.80, rng, iterations=2500, settle=True)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            write_assembly(path, x, y, r, f"{width_m:g} x {height_m:g} m, seed {seed}, before cutting")
            # use exactly what the cache holds (rounded to 1 µm), so the first run of a set-up and
            # every later one start from the same assembly
            x, y, r = read_assembly(path)
            source = path
    keep = (x - r >= -1e-9) & (x + r <= width_m + 1e-9) & (y < height_m) & (y - r >= -1e-9)
    if keep.sum() < 10:
        raise CdemInputError(f"the assembly has {int(keep.sum())} elements inside {width_m:g} x {height_m:g} m; "
                             "is it in metres and big enough?", source)
    return x[keep], y[keep], r[keep], source


def layers_of(y: np.ndarray, height_m: float) -> np.ndarray:
    """Pre-growth layer numbers 1..24 of equal thickness, bottom to top."""
    return np.clip((y / (height_m / PREGROWTH_LAYERS)).astype(np.int64) + 1, 1, PREGROWTH_LAYERS)


def wall_line(x0: float, y0: float, x1: float, y1: float, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Wall element centres from (x0, y0) to (x1, y1), touching (spacing = one diameter)."""
    length = float(np.hypot(x1 - x0, y1 - y0))
    k = max(int(np.ceil(length / (2 * radius))), 1)
    t = np.linspace(0.0, 1.0, k + 1)
    return x0 + t * (x1 - x0), y0 + t * (y1 - y0)
