"""The assembly: packing, cutting to size, layering, walls, and the packing cache (BRIEF §3).

Packing (gravitational deposition, as cdem2D's pre-packed assemblies are made): disks of the four
radii, drawn with the number fractions of :data:`~cdem_engine.constants.RADIUS_FRACTIONS` (those of
cdem2D's own public result), are placed at random over a box taller than the assembly and
pre-arranged geometrically (overlapping pairs pushed apart while a shrinking "gravity" step draws
every disk down), then deposited for real: a frictionless DEM settling under gravity in a walled
box with the engine's own kernels, until the pile is at rest with small elastic overlaps. The pile
is then cut at the assembly's height and split into 24 layers of equal thickness. The settling uses
the Eq. 5 spring constant for the radii in use (so the packing, in model units, is the same at
every unit scaling) and a tenth of Eq. 5's damping: a tall pile under full damping creeps for
tens of thousands of steps (overdamped), under a tenth it is at rest in about 10,000 steps with
the same density and coordination (docs/VALIDATION.md). Each run's equilibration then settles it
again under the run's own gravity, damping and contact law before any boundary moves. A packing
is stored in Morton order of its positions, so that neighbours are near in memory.

A packed assembly is cached as a text file (``x y radius`` per line, metres, with a header) under
``$CDEM_CACHE_DIR`` (default ``~/.cache/cdem-toolkit/assemblies``), keyed by the packing version,
width, height, radii and seed, so the same set-up reuses it; ``assembly_file`` gives one instead (it
is cut to the set-up's width and height).
"""

from __future__ import annotations

import io
import os

import numpy as np
from scipy.spatial import cKDTree

from cdem_engine.constants import DAMPING_PER_RADIUS, KN_PER_RADIUS, RADIUS_FRACTIONS
from cdem_engine.records import LAW_ADDITIVE, material, walls as walls_record
from cdem_post.shared.cells import morton_order
from cdem_post.shared.runfolder import atomic_write
from cdem_post.errors import CdemInputError
from cdem_post.shared.model import PREGROWTH_LAYERS, weak_layers

#: bump when the packing procedure changes, so cached assemblies of an older procedure are not reused
PACKING_VERSION = 4
#: the packing's geometric pre-arrangement (iterations) and its settling: damping (a fraction of Eq. 5's;
#: less damping, so the pile consolidates in fewer steps; docs/VALIDATION.md has the measurements),
#: at most this many steps (it stops sooner once at rest) and the neighbour list's skin
ARRANGE_ITERATIONS = 150
SETTLE_DAMPING = 0.1
SETTLE_STEPS = 12000
SETTLE_MARGIN = 1.0  # the settling's Verlet skin, in smallest radii: falling elements, fewer rebuilds


def relaxed_packing(width_m: float, height_m: float, radii_m, fraction: float, rng: np.random.Generator,
                    iterations: int = 1500, settle: bool = False, floor=None, fractions=RADIUS_FRACTIONS,
                    bar=None):
    """A dense random packing of disks in a box by repeated pushing apart of overlapping pairs.

    ``fraction`` of the box is covered by nominal disk area; radii are drawn from ``radii_m`` with the
    number ``fractions``. With ``settle`` each iteration also draws every disk down by a step that
    shrinks to zero over the iterations (a deposition), so the pile rests on the floor with a free top.
    ``floor(x)`` (optional) is the height of an uneven floor: disks are kept above it. ``bar``
    (optional) is told of each iteration.
    """
    radii_m = np.asarray(radii_m, dtype=float)
    fractions = np.asarray(fractions, dtype=float) / np.sum(fractions)
    mean_area = np.pi * np.sum(fractions * radii_m ** 2)
    n = int(fraction * width_m * height_m / mean_area)
    r = rng.choice(radii_m, size=n, p=fractions)
    x = rng.uniform(r, width_m - r)
    y = rng.uniform(r, height_m - r)
    reach = 2 * radii_m.max()
    for it in range(iterations):
        if bar is not None:
            bar.update(1)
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


def cached_relaxed_packing(width_m: float, height_m: float, radii_m, fraction: float, seed: int,
                           fractions=RADIUS_FRACTIONS):
    """:func:`relaxed_packing` of a box (no settling) with ``numpy.random.default_rng(seed)``, kept in
    :func:`cache_dir` (exact floats, .npy): a box of 1,300 disks takes 1.5 s to pack, and kinematic and
    synthetic models (several faults on one packing, the structure benchmark's hundreds of models, the
    same members in a test and a tutorial) meet the same packings again."""
    import hashlib

    radii = np.asarray(radii_m, dtype=float)
    key = ",".join(float(v).hex() for v in (width_m, height_m, fraction, *radii, *np.asarray(fractions, float)))
    digest = hashlib.sha256(f"{key};{int(seed)}".encode()).hexdigest()[:20]
    path = os.path.join(cache_dir(), f"relaxed_v{PACKING_VERSION}_seed{int(seed)}_{digest}.npy")
    try:
        x, y, r = np.load(path)
        return x, y, r
    except (OSError, ValueError):
        pass
    x, y, r = relaxed_packing(width_m, height_m, radii, fraction, np.random.default_rng(seed), fractions=fractions)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    buffer = io.BytesIO()
    np.save(buffer, np.stack([x, y, r]))
    atomic_write(path, buffer.getvalue())
    return x, y, r


def cache_dir() -> str:
    return os.environ.get("CDEM_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "cdem-toolkit",
                                                            "assemblies")


def cache_name(width_m: float, height_m: float, radii_m, seed: int, kn_n_per_m: float) -> str:
    radii = "-".join(f"{r:g}" for r in radii_m)
    return f"assembly_v{PACKING_VERSION}_{width_m:g}x{height_m:g}m_r{radii}_kn{kn_n_per_m:.6g}_seed{seed}.txt"


def settle_deposit(x, y, r, width_m: float, kn_n_per_m: float, density: float = 2500.0, gravity: float = 9.81,
                   max_steps: int = SETTLE_STEPS, chunk: int = 500, rest_speed: float | None = None,
                   damping_factor: float = SETTLE_DAMPING, bar=None):
    """Let a pile of disks settle under gravity in a box (base at y = 0, walls at x = 0 and width).

    Frictionless, cohesionless contacts of normal stiffness ``kn_n_per_m`` (the run's), damping
    ``damping_factor`` × ``R_avg × 1091596.58 N·s/m`` (Eq. 5's), velocity Verlet as in a run, until
    the fastest disk is slower than ``rest_speed`` (default: 1e-4 of the smallest radius per second)
    or ``max_steps`` steps. ``bar`` (optional) is told of the steps. Returns the settled (x, y).
    """
    from cdem_engine import kernels
    from cdem_engine.state import State

    r = np.asarray(r, dtype=float)
    classes = np.unique(r)
    kn = float(kn_n_per_m)
    damping = damping_factor * float(np.mean(classes)) * DAMPING_PER_RADIUS
    rw = float(classes[0])
    dt = 0.25 * np.sqrt(density * np.pi * rw * rw / kn)
    top = float(np.max(y + r)) + 2 * float(classes[-1])
    bx, by = wall_line(-rw, -rw, width_m + rw, -rw, rw)
    lx, ly = wall_line(-rw, rw, -rw, top, rw)
    wx = np.concatenate([bx, lx, np.full(lx.size, width_m + rw)])
    wy = np.concatenate([by, ly, ly])
    nf, n = x.size, x.size + wx.size
    radius = np.concatenate([r, np.full(wx.size, rw)])
    wall = np.r_[np.zeros(nf, np.bool_), np.ones(wx.size, np.bool_)]
    state = State(dict(x=np.concatenate([x, wx]), y=np.concatenate([y, wy]), radius=radius, wall=wall,
                       layer=np.zeros(n, np.int64), group=np.where(wall, 0, -1),
                       inv_mass=np.where(wall, 0.0, 1.0 / (density * np.pi * radius ** 2))), K=16,
                  margin=SETTLE_MARGIN * rw)
    state.rebuild()
    frictionless = material(kn=kn, ks=kn, law=LAW_ADDITIVE)  # packing: no friction, no cohesion
    walls = walls_record(np.zeros(1), np.zeros(1))  # the one wall group: at rest, no friction or cohesion
    motion = (damping, 0.0, -gravity, dt)
    rest = 1e-4 * rw if rest_speed is None else rest_speed
    done, mid = 0, False
    while done < max_steps:
        k, most, _ = kernels.run_steps(chunk - (done % chunk), mid, state.elements(), state.other_elements(),
                                       state.contacts(), state.spare(), frictionless, walls, motion, state.margin,
                                       state.slack, False)
        done += k
        if bar is not None:
            bar.update(k)
        mid = bool(most)
        if mid:  # a rebuild overflowed: wider lists (the rows kept in place), then finish the step
            state.grow(int(most) + 4)
            state.rebuild(renumber=False)
        elif done % chunk == 0:  # at rest? (the free elements by mask: the rows are renumbered)
            free = ~state.wall
            if np.max(np.hypot(state.vx[free], state.vy[free])) < rest:
                break
    return state.by_identity(state.x)[:nf], state.by_identity(state.y)[:nf]


def write_assembly(path, x, y, r, note: str) -> str:
    header = f"# cdem assembly: {note}\n# x_m y_m radius_m\n"
    body = ("%.6f %.6f %.6f\n" * x.size) % tuple(np.column_stack([x, y, r]).ravel().tolist())
    return atomic_write(path, header + body)


def read_assembly(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read ``x y radius`` (or more columns; the first three are used) in metres."""
    from cdem_post.shared.table import parse_table

    table = parse_table(path)
    if table.values.shape[1] < 3:
        raise CdemInputError(f"an assembly file needs columns x y radius (metres); found {table.values.shape[1]}",
                             path)
    x, y, r = table.values[:, 0], table.values[:, 1], table.values[:, 2]
    bad = np.flatnonzero(~(r > 0) | ~np.isfinite(x) | ~np.isfinite(y))
    if bad.size:
        raise CdemInputError("expected finite positions and a radius > 0", path, table.line_of_row(int(bad[0])))
    return x.copy(), y.copy(), r.copy()


def packed_assembly(width_m: float, height_m: float, radii_m, seed: int, assembly_file: str | None = None,
                    kn_n_per_m: float | None = None, progress: bool | None = None):
    """Element centres and radii of the assembly, cut to ``width_m`` × ``height_m``.

    ``kn_n_per_m`` is the normal stiffness the pile is deposited with (the run's; default: Eq. 5 of
    the radii). ``progress``: the packing's report (None: a bar on a terminal, lines in a log,
    False: none). A new packing is stored in Morton order of its positions (neighbours in nearby
    rows). Returns (x, y, radius, source) where source says where it came from.
    """
    if kn_n_per_m is None:
        kn_n_per_m = float(np.mean(radii_m)) * KN_PER_RADIUS
    if assembly_file is not None:
        x, y, r = read_assembly(assembly_file)
        source = os.fspath(assembly_file)
    else:
        path = os.path.join(cache_dir(), cache_name(width_m, height_m, radii_m, seed, kn_n_per_m))
        source = f"packed: {os.path.basename(path)}"
        if os.path.exists(path):
            x, y, r = read_assembly(path)
        else:
            from cdem_post.shared.progress import progress as progress_report

            rng = np.random.default_rng(seed)
            with progress_report(ARRANGE_ITERATIONS, "cdem-engine packing (arranging)", "iteration", progress) as bar:
                x, y, r = relaxed_packing(width_m, height_m * 1.3, radii_m, 0.80, rng, iterations=ARRANGE_ITERATIONS,
                                          settle=True, bar=bar)
            with progress_report(SETTLE_STEPS, f"cdem-engine packing (settling {x.size:,} elements)", "step",
                                 progress, scale=x.size, scaled_unit="element-steps") as bar:
                x, y = settle_deposit(x, y, r, width_m, kn_n_per_m, bar=bar)
            order = morton_order(x, y, 2 * float(np.max(r)))
            x, y, r = x[order], y[order], r[order]
            os.makedirs(os.path.dirname(path), exist_ok=True)
            write_assembly(path, x, y, r, f"{width_m:g} x {height_m:g} m, seed {seed}, packing v{PACKING_VERSION}, "
                           "settled, before cutting")
            # use exactly what the cache holds (rounded to 1 µm), so the first run of a set-up and
            # every later one start from the same assembly
            x, y, r = read_assembly(path)
    # centres below the top; inside the base and lateral walls up to the small elastic overlap a settled
    # pile has against its box (a tenth of the radius), so a deposit made for this box loses no row
    slack = 0.1 * r
    keep = (x - r >= -slack) & (x + r <= width_m + slack) & (y < height_m) & (y - r >= -slack)
    if keep.sum() < 10:
        raise CdemInputError(f"the assembly has {int(keep.sum())} elements inside {width_m:g} x {height_m:g} m; "
                             "is it in metres and big enough?", source)
    return x[keep], y[keep], r[keep], source


def layers_of(y: np.ndarray, height_m: float) -> np.ndarray:
    """Pre-growth layer numbers 1..24 of equal thickness, bottom to top."""
    return np.clip((y / (height_m / PREGROWTH_LAYERS)).astype(np.int64) + 1, 1, PREGROWTH_LAYERS)


#: the layers whose friction ``layered_friction`` replaces (cdem's alternating packets of four)
LAYERED_FRICTION_LAYERS = (5, 6, 7, 8, 13, 14, 15, 16, 21, 22, 23, 24)


def stratigraphy(params, layer: np.ndarray, wall: np.ndarray, radius: np.ndarray) -> dict[str, np.ndarray]:
    """The elements' material by layer (BRIEF §3): the weak interval (its friction, or for bonded
    material its breaking strain, and its density as percentages), the layered friction, and the
    masses per metre of thickness, and the viscous interval (its layers as the weak interval's are chosen).
    Returns ``weak``, ``mu_scale``, ``strength_scale``, ``viscous``, ``inv_mass`` (1/kg; 0 for walls)."""
    p = params
    n = layer.size
    mu_scale = np.ones(n)
    strength_scale = np.ones(n)
    density = np.full(n, p.density)
    weak = weak_layers(layer, p.weak_interval, p.weak_portion) & ~wall
    if weak.any():
        if p.material == "bonded":
            strength_scale[weak] = p.weak_strength / 100.0
        else:
            mu_scale[weak] = p.weak_strength / 100.0
        density[weak] *= p.weak_density / 100.0
    if p.layered_friction is not None:
        mu_scale[np.isin(layer, LAYERED_FRICTION_LAYERS) & ~wall] = p.layered_friction / p.friction
    viscous = weak_layers(layer, p.viscous_interval, p.viscous_portion) & ~wall
    mass = density * np.pi * radius ** 2
    return {"weak": weak, "mu_scale": mu_scale, "strength_scale": strength_scale, "viscous": viscous,
            "inv_mass": np.where(wall, 0.0, 1.0 / mass)}


def wall_line(x0: float, y0: float, x1: float, y1: float, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Wall element centres from (x0, y0) to (x1, y1), touching (spacing = one diameter)."""
    length = float(np.hypot(x1 - x0, y1 - y0))
    k = max(int(np.ceil(length / (2 * radius))), 1)
    t = np.linspace(0.0, 1.0, k + 1)
    return x0 + t * (x1 - x0), y0 + t * (y1 - y0)
