"""Fault traces from a strain image: the ridges of localised shear, as polylines (metres).

The rule (its parameters are the fields of :class:`FaultRules`; lengths in maximum element radii
``r``, so one rule serves every element size):

1. The field is γmax of the least-squares strain (:mod:`cdem_post.analysis.strain`), painted on the
   element grid (:mod:`cdem_post.analysis.structures.image`), capped at ``gamma_cap`` (near-degenerate fits
   give absurd values) and smoothed by a Gaussian of ``smoothing_r``·r.
2. **Localised** is ``background_factor`` times the field's median over the model, and at least
   ``min_gamma``: DEM assemblies strain everywhere a little, a fault is many times the background.
   A zone is a connected region above that level which somewhere exceeds ``peak_factor`` times it
   (hysteresis: a faint halo joins a strong zone, a faint zone alone is not one).
3. The **ridge** of a zone: pixels that are the field's maximum across the ridge (along the
   eigenvector of the Hessian's most negative eigenvalue), at least ``edge_r``·r inside the model
   (the one-sided fits at a free edge are noisy); widened by ``bridge_r``·r (a void or a kink
   breaks a ridge into pieces) and thinned again to a one-pixel skeleton, whose ends are trimmed by
   as much (the skeleton of the widened band curls into its corners there).
4. The skeleton becomes a graph of paths between its ends and junctions (on skan's pixel graph;
   :class:`SkeletonPaths`): side branches shorter than ``twig_r``·r are pruned, and branches that
   meet at a junction are one trace where they continue within ``join_angle_deg``.
5. A trace is a **fault** when it is at least ``min_length_r``·r long, fairly straight (its ends
   at least ``min_straightness`` of its length apart) and its walls moved past each other: the
   displacement sampled ``side_r``·r either side differs along the trace by at least
   ``min_offset_r``·r (the cross-check with the deformation: strain noise has no offset), and the
   strain is localised on it: γmax along the trace is at least ``min_contrast`` times γmax
   ``contrast_r``·r away on its more strained side (a ridge in a flowing, evenly sheared layer is not a
   fault). A zone wider than ``narrow_width_r``·r must stand ``broad_contrast`` times above its walls,
   or ``rigid_contrast`` times where its walls are rigid: the walls' offset sampled ``rigid_r``·r
   farther out grows by at most ``rigid_slip`` of the offset just beyond the zone (the walls of a
   broad shear zone between two blocks carry none of its slip; the walls of a flowing layer's band keep
   shearing). These tests are made on the trace as found; a fault is then measured on the middle of its
   zone (:func:`recentred`: a ridge drawn on the plateau of a broad shear zone lies anywhere in it).
6. Pieces of one fault that a crossing zone interrupts are **joined** (:func:`join_pieces`).

Horizons then check and measure what the faults offset (:mod:`cdem_post.analysis.structures.horizons`, :mod:`~cdem_post.analysis.structures.throw`).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from scipy import ndimage as ndi
from scipy.spatial import cKDTree

from cdem_post.analysis.structures.image import ElementGrid, smooth_image
from cdem_post.analysis.structures.rules import FaultRules, MeasuredFault, StructureRules


@njit(cache=True)
def _ridge(f, inside, low, min_curvature):
    """Pixels of ``f`` (> low, inside) that are its maximum across the ridge: the two bilinear samples
    one pixel away along the eigenvector of the Hessian's most negative eigenvalue are not larger, and
    that eigenvalue is at least ``min_curvature`` (per pixel², in magnitude: a ridge, not the noise of
    a plateau)."""
    ny, nx = f.shape
    out = np.zeros((ny, nx), np.bool_)
    for i in range(1, ny - 1):
        for j in range(1, nx - 1):
            v = f[i, j]
            if not inside[i, j] or not v > low:
                continue
            hxx = f[i, j + 1] - 2.0 * v + f[i, j - 1]
            hyy = f[i + 1, j] - 2.0 * v + f[i - 1, j]
            hxy = 0.25 * (f[i + 1, j + 1] - f[i + 1, j - 1] - f[i - 1, j + 1] + f[i - 1, j - 1])
            if not (np.isfinite(hxx) and np.isfinite(hyy) and np.isfinite(hxy)):
                continue
            half = 0.5 * (hxx + hyy)
            rad = np.sqrt(0.25 * (hxx - hyy) ** 2 + hxy * hxy)
            l1 = half - rad
            if l1 >= -min_curvature:
                continue
            if abs(hxy) > 1e-300:
                ex, ey = l1 - hyy, hxy
            elif hxx <= hyy:
                ex, ey = 1.0, 0.0
            else:
                ex, ey = 0.0, 1.0
            norm = np.sqrt(ex * ex + ey * ey)
            ex /= norm
            ey /= norm
            top = True
            for sign in (-1.0, 1.0):
                xx = j + sign * ex
                yy = i + sign * ey
                j0 = int(np.floor(xx))
                i0 = int(np.floor(yy))
                fx = xx - j0
                fy = yy - i0
                s = (f[i0, j0] * (1 - fx) * (1 - fy) + f[i0, j0 + 1] * fx * (1 - fy)
                     + f[i0 + 1, j0] * (1 - fx) * fy + f[i0 + 1, j0 + 1] * fx * fy)
                if s > v:
                    top = False
            out[i, j] = top
    return out


def localised_level(field, solid, rules: FaultRules) -> float:
    """The level above which the field counts as localised (rule 2)."""
    values = field[solid & np.isfinite(field)]
    if values.size == 0:
        return np.inf
    return max(rules.min_gamma, rules.background_factor * float(np.median(values)))


def zones(field, solid, level: float, rules: FaultRules) -> np.ndarray:
    """Rule 2: pixels of the zones of localised strain (bool image)."""
    from skimage.filters import apply_hysteresis_threshold

    f = np.where(solid & np.isfinite(field), field, 0.0)
    return apply_hysteresis_threshold(f, level, rules.peak_factor * level)


@njit(cache=True)
def _edge(indptr, indices, a, b):
    """The CSR entry of the edge a -> b."""
    for k in range(indptr[a], indptr[a + 1]):
        if indices[k] == b:
            return k
    return -1


@njit(cache=True)
def _walk(indptr, indices, degrees, visited, node, neighbor, out, m):
    """Append to ``out`` (from position m) the path that leaves ``node`` towards ``neighbor`` and runs
    along pixels of degree 2 to the next end or junction (or back round a cycle); returns the new m."""
    out[m] = node
    m += 1
    start = node
    while not visited[_edge(indptr, indices, node, neighbor)]:
        visited[_edge(indptr, indices, node, neighbor)] = True
        visited[_edge(indptr, indices, neighbor, node)] = True
        out[m] = neighbor
        m += 1
        if degrees[neighbor] != 2 or neighbor == start:
            break
        first, second = indices[indptr[neighbor]], indices[indptr[neighbor] + 1]
        node, neighbor = neighbor, (first if first != node else second)
    return m


@njit(cache=True)
def _paths(indptr, indices, degrees):
    """Every path of a pixel graph (CSR, symmetric) between its ends and junctions, then its isolated
    cycles: (path starts, pixel ids), the paths in the order they are found (nodes in index order,
    each node's edges in CSR order)."""
    n = degrees.size
    visited = np.zeros(indices.size, np.bool_)
    out = np.empty(2 * indices.size + n + 1, np.int64)
    starts = [0]
    m = 0
    for node in range(n):
        if degrees[node] > 2 or degrees[node] == 1:
            for k in range(indptr[node], indptr[node + 1]):
                if not visited[k]:
                    m = _walk(indptr, indices, degrees, visited, node, indices[k], out, m)
                    starts.append(m)
    for node in range(n):  # what is left: isolated cycles
        if degrees[node] > 0 and not visited[indptr[node]]:
            m = _walk(indptr, indices, degrees, visited, node, indices[indptr[node]], out, m)
            starts.append(m)
    return np.array(starts, np.int64), out[:m]


class SkeletonPaths:
    """A one-pixel skeleton image as paths between its ends (degree 1) and junctions (degree > 2), and
    its isolated cycles: skan's pixel graph (``skeleton_to_csgraph``, cached kernels) walked by our
    own cached kernel, in the order and with the branch kinds of skan's ``Skeleton`` and ``summarize``
    (whose path graph, a numba jitclass, compiles anew in every process: 3 s of each first structure
    analysis).

    ``src``, ``dst``: the end pixels of each path; ``kind``: 0 end-to-end, 1 junction-to-end, 2
    junction-to-junction, 3 a cycle; ``length``: the path's length along its pixels (pixels)."""

    def __init__(self, image: np.ndarray):
        from skan.csr import skeleton_to_csgraph

        self.image = image
        graph, coords = skeleton_to_csgraph(image)[:2]
        self.coordinates = np.transpose(coords)  # (row, col) of each pixel of the graph
        indptr, indices = graph.indptr.astype(np.int64), graph.indices.astype(np.int64)
        self.degrees = np.diff(indptr)
        starts, pixels = _paths(indptr, indices, self.degrees)
        self.paths = [pixels[a:b] for a, b in zip(starts[:-1], starts[1:])]
        self.src = np.array([p[0] for p in self.paths], np.int64)
        self.dst = np.array([p[-1] for p in self.paths], np.int64)
        ds, dd = self.degrees[self.src], self.degrees[self.dst]
        self.kind = np.where((ds == 1) & (dd == 1), 0, np.where((ds == 1) | (dd == 1), 1, 2))
        self.kind[self.src == self.dst] = 3
        self.length = np.array([np.hypot(*np.diff(self.coordinates[p], axis=0).T).sum() for p in self.paths])

    def path_coordinates(self, i: int) -> np.ndarray:
        """(row, col) of path i's pixels, end to end."""
        return self.coordinates[self.paths[i]]

    def pruned(self, remove) -> "SkeletonPaths":
        """The skeleton without the pixels of the paths ``remove`` (their junctions kept), thinned again."""
        from skimage.morphology import skeletonize

        image = self.image.copy()
        for i in remove:
            keep = self.paths[i][self.degrees[self.paths[i]] <= 2]
            image[tuple(np.round(self.coordinates[keep]).astype(int).T)] = False
        return SkeletonPaths(skeletonize(image) & image)


def skeleton_traces(field, depth_px, zone, level: float, r_px: float, rules: FaultRules) -> list[np.ndarray]:
    """Rules 3 and 4: the traces of the zones' ridges, each an (n, 2) array of (row, col) pixels.

    ``depth_px``: each pixel's distance (pixels) to the outside of the model (0 outside)."""
    from skimage.morphology import remove_small_holes, skeletonize

    inside = (depth_px > max(rules.edge_r * r_px, 1.0)) & zone
    # a ridge narrower than broad_r (its log's curvature at least 1 / broad_r²): noise on a plateau is not one
    ridge = _ridge(np.log(np.where(np.isfinite(field) & (field > 0), field, 1e-300)), inside, np.log(level),
                   1.0 / (rules.broad_r * r_px) ** 2)
    # a broad zone of even strain (a plateau) has no ridge at this scale: the ridge of the field smoothed
    # to ``broad_r``·r finds its middle; away from the narrow ridges only (beside one it is the same
    # ridge, drawn less exactly)
    coarse = smooth_image(field, np.sqrt(max(rules.broad_r ** 2 - rules.smoothing_r ** 2, 1.0)) * r_px, depth_px > 0)
    broad = _ridge(np.log(np.where(np.isfinite(coarse) & (coarse > 0), coarse, 1e-300)), inside, np.log(level), 0.0)
    near = ndi.distance_transform_edt(~ridge) <= 0.5 * rules.broad_r * r_px
    ridge |= broad & ~near
    # join ridge pixels up to about 2 r apart (a void or a kink breaks a ridge), then thin the band again
    # (the dilation by a disk of that radius: the pixels within it of a ridge pixel)
    reach = max(int(round(rules.bridge_r * r_px)), 1)
    ridge = (ndi.distance_transform_edt(~ridge) <= reach) & zone
    ridge = remove_small_holes(ridge, max_size=int(np.pi * (2 * reach) ** 2))  # no loops round small voids
    skeleton = skeletonize(ridge)
    labels, count = ndi.label(skeleton, np.ones((3, 3), bool))
    if count == 0:
        return []
    size = np.bincount(labels.ravel())
    keep = size >= max(rules.twig_r * r_px, 3)
    keep[0] = False
    skeleton = keep[labels]
    if not skeleton.any():
        return []
    graph = _pruned(SkeletonPaths(skeleton), rules.twig_r * r_px)
    # the widened band reaches bridge_r beyond a ridge's end, where the skeleton curls into its corner
    trim = max(int(round(rules.bridge_r * r_px)), 1)
    return [c[trim:-trim] for c in _chains(graph, rules.join_angle_deg) if len(c) > 2 * trim + 2]


def _pruned(graph: SkeletonPaths, twig_px: float) -> SkeletonPaths:
    """The skeleton graph without junction-to-end branches shorter than ``twig_px``, pruned until none."""
    while True:
        twigs = np.flatnonzero((graph.kind == 1) & (graph.length < twig_px))
        if twigs.size == 0 or twigs.size == len(graph.paths):
            return graph
        graph = graph.pruned(twigs)


def _chains(graph: SkeletonPaths, join_angle_deg: float) -> list[np.ndarray]:
    """Join the graph's paths through junctions where two of them continue straight (rule 4)."""
    paths = [graph.path_coordinates(i).astype(np.float64) for i in range(len(graph.paths))]
    ends: dict[int, list[tuple[int, int]]] = {}
    for i, (a, b) in enumerate(zip(graph.src, graph.dst)):
        ends.setdefault(int(a), []).append((i, 0))
        ends.setdefault(int(b), []).append((i, 1))

    def leaving(i, side, k=6):  # unit direction of path i leaving its end `side`
        c = paths[i] if side == 0 else paths[i][::-1]
        v = c[min(k, len(c) - 1)] - c[0]
        return v / (np.hypot(*v) + 1e-12)

    link: dict[tuple[int, int], tuple[int, int]] = {}
    straight = np.cos(np.radians(join_angle_deg))
    for members in ends.values():
        pairs = sorted(((-float(np.dot(leaving(*a), leaving(*b))), a, b)
                        for n, a in enumerate(members) for b in members[n + 1:] if a[0] != b[0]), reverse=True)
        used = set()
        for cos, a, b in pairs:
            if cos >= straight and a not in used and b not in used:
                used.update((a, b))
                link[a], link[b] = b, a
    seen, out = set(), []
    for i in range(len(paths)):
        if i in seen:
            continue
        start, side = i, 0  # walk back to the chain's first path
        while (start, side) in link:
            j, s = link[(start, side)]
            if j == i:
                break
            start, side = j, 1 - s
        pieces, cur, enter = [], start, side
        while cur not in seen:
            seen.add(cur)
            pieces.append(paths[cur] if enter == 0 else paths[cur][::-1])
            nxt = link.get((cur, 1 - enter))
            if nxt is None:
                break
            cur, enter = nxt
        out.append(np.concatenate(pieces))
    return out


def smooth_polyline(xy, step_m: float, sigma_m: float) -> np.ndarray:
    """A polyline resampled every ``step_m`` along its length and smoothed by a Gaussian of
    ``sigma_m`` (its ends kept in place): a pixel staircase becomes a line whose dips mean something."""
    from scipy.ndimage import gaussian_filter1d

    xy = np.asarray(xy, dtype=np.float64)
    seg = np.hypot(*np.diff(xy, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return xy[:1]
    n = max(int(np.ceil(s[-1] / step_m)), 1) + 1
    t = np.linspace(0.0, s[-1], n)
    out = np.column_stack([np.interp(t, s, xy[:, 0]), np.interp(t, s, xy[:, 1])])
    if n > 3 and sigma_m > 0:
        sm = gaussian_filter1d(out, sigma_m / (s[-1] / (n - 1)), axis=0, mode="nearest")
        out = np.vstack([out[:1], sm[1:-1], out[-1:]])
    return out


def split_kinks(xy, r: float, angle_deg: float = 50.0, arm_r: float = 4.0, wide_angle_deg: float | None = None,
                wide_arm_r: float = 12.0) -> list[np.ndarray]:
    """A polyline (resampled evenly) cut where it kinks: at the sharpest point of each stretch where the
    chords ``arm_r``·r before and after a point turn by more than ``angle_deg`` (two zones that meet, a
    V, are two faults; a listric fault bends far more gently); then, with ``wide_angle_deg``, each piece
    again where chords of ``wide_arm_r``·r turn by more than that (a V whose apex the smoothing has
    rounded turns little over 4 r)."""
    if wide_angle_deg is not None:
        return [q for p in split_kinks(xy, r, angle_deg, arm_r) for q in split_kinks(p, r, wide_angle_deg, wide_arm_r)]
    xy = np.asarray(xy)
    step = max(polyline_length(xy) / max(len(xy) - 1, 1), 1e-12)
    a = max(int(round(arm_r * r / step)), 1)
    if len(xy) < 2 * a + 3:
        return [xy]
    u, v = xy[a:-a] - xy[:-2 * a], xy[2 * a:] - xy[a:-a]
    cos = np.sum(u * v, axis=1) / np.maximum(np.hypot(*u.T) * np.hypot(*v.T), 1e-12)
    bent = cos < np.cos(np.radians(angle_deg))
    cuts = []
    edges = np.flatnonzero(np.diff(np.r_[0, bent.astype(np.int8), 0]))
    for lo, hi in zip(edges[::2], edges[1::2]):
        cuts.append(a + lo + int(np.argmin(cos[lo:hi])))
    return [p for p in np.split(xy, cuts) if len(p) >= 2]


def unhooked(xy, r: float, hook_r: float = 8.0, angle_deg: float = 40.0) -> np.ndarray:
    """A polyline (resampled evenly) without the hooks at its ends: within ``hook_r``·r of each end,
    the stretch before the last point where the next 2 r turn more than ``angle_deg`` from the
    following 6 r (a skeleton curls into the corner of its zone there)."""
    xy = np.asarray(xy)
    if len(xy) < 4:
        return xy
    step = max(polyline_length(xy) / (len(xy) - 1), 1e-12)
    a, b = max(int(round(2 * r / step)), 1), max(int(round(6 * r / step)), 1)
    limit = int(round(hook_r * r / step))
    cos_limit = np.cos(np.radians(angle_deg))

    def cut(line):  # points to drop at the start of the line
        last = 0
        for k in range(0, min(limit, len(line) - a - b)):
            u, v = line[k + a] - line[k], line[k + a + b] - line[k + a]
            if np.dot(u, v) < cos_limit * np.hypot(*u) * np.hypot(*v):
                last = k + 1
        return last

    start = cut(xy)
    xy = xy[start:]
    end = cut(xy[::-1])
    return xy[:len(xy) - end] if end else xy


def polyline_length(xy) -> float:
    return float(np.hypot(*np.diff(np.asarray(xy), axis=0).T).sum()) if len(xy) > 1 else 0.0


def dip_of(xy) -> float:
    """Dip (degrees from horizontal, 0-90) of the total-least-squares line through points."""
    xy = np.asarray(xy)
    if len(xy) < 2:
        return np.nan
    d = xy - xy.mean(axis=0)
    _, _, vt = np.linalg.svd(d, full_matrices=False)
    return float(np.degrees(np.arctan2(abs(vt[0, 1]), abs(vt[0, 0]))))


def mean_dip(xy) -> float:
    """Length-weighted mean dip (degrees) of a polyline's segments."""
    d = np.diff(np.asarray(xy), axis=0)
    length = np.hypot(d[:, 0], d[:, 1])
    if length.sum() <= 0:
        return np.nan
    return float(np.degrees(np.sum(np.arctan2(np.abs(d[:, 1]), np.abs(d[:, 0])) * length) / length.sum()))


def dip_spread(xy, r: float, chord_r: float = 4.0) -> float:
    """The length-weighted standard deviation (degrees) of a polyline's dip over chords of ``chord_r``·r
    (the pixel-scale staircase averages out over a chord)."""
    d = smooth_polyline(xy, chord_r * r, 0.0)
    seg = np.diff(d, axis=0)
    length = np.hypot(seg[:, 0], seg[:, 1])
    if len(seg) < 2 or length.sum() <= 0:
        return np.nan
    dip = np.degrees(np.arctan2(np.abs(seg[:, 1]), np.abs(seg[:, 0])))
    mean = np.sum(dip * length) / length.sum()
    return float(np.sqrt(np.sum(length * (dip - mean) ** 2) / length.sum()))


def part(xy, lo: float, hi: float) -> np.ndarray:
    """The stretch of a polyline between fractions ``lo`` and ``hi`` of its length."""
    xy = np.asarray(xy)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    if s[-1] <= 0:
        return xy
    keep = (s >= lo * s[-1]) & (s <= hi * s[-1])
    return xy[keep] if keep.sum() >= 2 else xy[[max(np.searchsorted(s, lo * s[-1]) - 1, 0), -1]]


def wall_normals(xy) -> tuple[np.ndarray, np.ndarray]:
    """Unit down-dip tangents and hanging-wall normals at a polyline's points (ordered top to base):
    the normal is the tangent turned a quarter towards +y, i.e. towards the wall above the fault."""
    t = np.gradient(np.asarray(xy), axis=0)
    t /= np.maximum(np.hypot(t[:, 0], t[:, 1]), 1e-12)[:, None]
    n = np.column_stack([-t[:, 1], t[:, 0]])
    n[n[:, 1] < 0] *= -1
    return t, n


def traces(field, solid, depth_px, level, r_px, fr: FaultRules):
    if not np.isfinite(level):
        return []
    zone = zones(field, solid, level, fr)
    if not zone.any():
        return []
    return skeleton_traces(field, depth_px, zone, level, r_px, fr)


def _to_outline(top, up, grid: ElementGrid, air_distance, r: float, rules: StructureRules):
    """(end, reaches): a fault's end carried along ``up`` (its dip, up at the top, down at the base)
    to the model's outline when it lies within ``surface_r``·r of the outside (a tip inside the model
    otherwise, left where it is). ``air_distance``: each pixel's distance (m) to the nearest pixel
    outside the model."""
    if not grid.sample(air_distance, *top.reshape(2, 1))[0] <= rules.surface_r * r:
        return top, False
    # walk on to the first point within a radius of the outside (the top of the lower wall, where
    # the other wall's face is exposed above: a scarp, or the cave under an overhang)
    steps = np.vstack([top, top + np.outer(np.arange(1, int(4 * rules.surface_r) + 1) * 0.25 * r, up)])
    depth = np.nan_to_num(grid.sample(air_distance, *steps.T), nan=0.0)
    near = np.flatnonzero(depth <= r)
    return steps[near[0] if near.size else int(np.argmin(depth))], True


def describe(xy, found_in, grid, fields, r, rules, localised: bool = False) -> MeasuredFault | None:
    """A trace's measures (module docstring), or None when it is not a fault (rule 5); ``localised``:
    the trace is known to be localised and centred (pieces that passed rule 5, joined), so it is not
    moved and its zone's width and contrast are measured but not tested (its walls include the zones
    it crosses)."""
    fr = rules.faults
    xy = unhooked(xy, r)
    if xy[0, 1] < xy[-1, 1]:
        xy = xy[::-1]  # top first
    length = polyline_length(xy)
    if length < fr.min_length_r * r or np.hypot(*(xy[-1] - xy[0])) < fr.min_straightness * length:
        return None
    t, n = wall_normals(xy)
    mid = _middle(len(xy))
    side = fr.side_r * r
    du = _walls_du(fields, grid, xy[mid], n[mid], side)
    ok = np.isfinite(du).all(axis=1)
    if ok.sum() < 2:
        return None
    along = np.median(np.sum(du[ok] * t[mid][ok], axis=1))  # + when the hanging wall went down the dip
    rel = np.median(du[ok], axis=0)
    # the side that went down: the hanging wall's (the side the normals point to) when it fell
    hanging_side = np.sign(np.median(n[mid][ok][:, 0])) or 1.0
    down_to = "+x" if (hanging_side > 0) == (rel[1] < 0) else "-x"
    if abs(along) < fr.min_offset_r * r:
        return None
    # localised: the strain on the trace stands above the strain of its walls, in a narrow zone (tested on
    # the trace as found: the ridge)
    gamma_field = fields["gamma_" + found_in]
    width = _width(gamma_field, grid, xy[mid], n[mid], r)
    if not localised:
        if width > fr.max_width_r * r:
            return None
        flank = max(fr.contrast_r * r, 0.5 * width + 2.0 * r)  # the walls: beyond the zone
        on = _median(grid.sample(gamma_field, *xy[mid].T))
        walls = _median(np.fmax(grid.sample(gamma_field, *(xy[mid] + flank * n[mid]).T),
                                grid.sample(gamma_field, *(xy[mid] - flank * n[mid]).T)))
        # a zone wider than narrow_width_r is a fault only where its walls barely strain (a flowing layer's
        # broad shear is not one): it stands well above them, or somewhat above rigid walls (a ridge off the
        # middle of a broad zone's plateau has one flank sample inside the zone)
        if width <= fr.narrow_width_r * r:
            if not on >= fr.min_contrast * walls:
                return None
        elif not (on >= fr.broad_contrast * walls
                  or on >= fr.rigid_contrast * walls and _walls_rigid(fields, grid, xy[mid], n[mid], flank, r, fr)):
            return None
        # measured on the middle of its zone
        moved = recentred(xy, gamma_field, grid, r)
        if moved is not xy:
            xy = moved
            t, n = wall_normals(xy)
            mid = _middle(len(xy))
            width = _width(gamma_field, grid, xy[mid], n[mid], r)
    # the slip: the walls' offset beyond the zone (inside it a broad zone's walls carry part of the slip)
    beyond = max(side, 0.5 * width + 2.0 * r)
    rel, rel_sd, walls_offset = _offset(fields, grid, xy[mid], n[mid], beyond)
    if not np.isfinite(rel).all() and beyond > side:  # (the walls beyond the zone lie outside the model)
        rel, rel_sd, walls_offset = _offset(fields, grid, xy[mid], n[mid], side)
    # the top: extended to the surface when it ends just below it
    top_part = part(xy, 0.0, rules.end_fraction)
    up = top_part[0] - top_part[-1]
    up = up / max(np.hypot(*up), 1e-12)
    top, reaches = _to_outline(xy[0], up, grid, fields["air_distance"], r, rules)
    if reaches and np.hypot(*(top - xy[0])) > 0:
        xy = np.vstack([top, xy])
    base_part = part(xy, 1.0 - rules.end_fraction, 1.0)
    down = base_part[-1] - base_part[0]
    base, floored = _to_outline(xy[-1], down / max(np.hypot(*down), 1e-12), grid, fields["air_distance"], r, rules)
    if floored and np.hypot(*(base - xy[-1])) > 0:
        xy = np.vstack([xy, base])
    towards = "+x" if xy[-1, 0] >= xy[0, 0] else "-x"
    # the dip: over the middle of the trace (its ends are the least certain part: a tip curls, the
    # extension to the surface or the base follows the end's direction)
    middle = part(dense(xy, 0.25 * r), 0.5 * (1 - rules.dip_middle), 0.5 * (1 + rules.dip_middle))
    dip = mean_dip(middle)
    if dip >= rules.subvertical_deg:  # near vertical: which wall is the hanging one is moot
        along = np.nan
    gamma = grid.sample(fields["gamma_total"], *xy.T)
    row = {"x_top_m": xy[0, 0], "y_top_m": xy[0, 1], "x_base_m": xy[-1, 0], "y_base_m": xy[-1, 1],
           "reaches_surface": reaches, "length_m": polyline_length(xy), "dip_deg": dip,
           "dip_top_deg": dip_of(part(xy, 0.0, rules.end_fraction)),
           "dip_base_deg": dip_of(part(xy, 1.0 - rules.end_fraction, 1.0)),
           "dip_sd_deg": dip_spread(middle, r), "zone_width_m": width,
           "dips_towards": towards, "down_to": down_to,
           "sense": "subvertical" if np.isnan(along) else ("normal" if along > 0 else "reverse"),
           "slip_m": float(np.hypot(*rel)), "slip_throw_m": float(abs(rel[1])), "slip_heave_m": float(abs(rel[0])),
           "slip_throw_sd_m": float(rel_sd[1]), "slip_heave_sd_m": float(rel_sd[0]),
           "gamma_max": float(np.nanmedian(gamma)) if np.isfinite(gamma).any() else np.nan}
    return MeasuredFault(xy, found_in, row, walls_offset)


def _middle(n_pts: int) -> np.ndarray:
    """The indices of the middle 80 % of a trace's points (resampled evenly: of its length), at least two."""
    return np.arange(int(0.1 * n_pts), max(int(np.ceil(0.9 * n_pts)), int(0.1 * n_pts) + 2))


def _direction(xy, lo: float, hi: float) -> np.ndarray:
    """The unit vector from the start to the end of a polyline's stretch between fractions lo and hi."""
    p = part(xy, lo, hi)
    v = p[-1] - p[0]
    return v / max(np.hypot(*v), 1e-12)


def join_pieces(found: list[MeasuredFault], grid, fields, levels: dict, r: float, rules) -> list[MeasuredFault]:
    """Rule 6: the pieces of one fault joined across a crossing (where two zones overlap, the field has
    no ridge across either, and each fault's trace stops short of the other's zone).

    Two faults found in the same field are one when they dip the same way within ``join_dip_deg``,
    have the same sense (or one is subvertical and the same side went down on both), the upper one's
    base lies within ``join_gap_r``·r of the lower one's top,
    the chord between those ends runs on from both within ``join_chord_deg`` (a fault dragged
    through a shear zone bends; or from each piece's middle, as its ends curl into the crossing), the
    field is localised along that chord, and no fault narrower than ``join_across_width_r``·r crosses it,
    unless the pieces lie on one line within ``join_collinear_r``·r (a fault offset by a sharp one is
    two pieces that far apart; a fault that offsets the sharp one runs straight through it). The joined
    trace must be a fault by rule 5. The closest pair is joined first, until no pair is left."""
    fr = rules.faults
    chord_cos = np.cos(np.radians(fr.join_chord_deg))
    out = list(found)
    tried: set[tuple[int, int]] = set()
    while True:
        best = None
        for a in out:
            for b in out:
                if a is b or a.found_in != b.found_in or (id(a), id(b)) in tried:
                    continue
                if not _same_kind(a.row, b.row) or abs(a.row["dip_deg"] - b.row["dip_deg"]) > fr.join_dip_deg:
                    continue
                chord = b.xy[0] - a.xy[-1]
                gap = float(np.hypot(*chord))
                if not 0 < gap <= fr.join_gap_r * r or (best is not None and gap >= best[0]):
                    continue
                c = chord / gap
                # on one line: within join_collinear_r, or a quarter of the narrower zone's width either way (a
                # trace lies anywhere on a broad zone's plateau)
                (a_mid, a_dir), (b_mid, b_dir) = _middle_line(a.xy), _middle_line(b.xy)
                lateral = max(_across(b.xy[0], a_mid, a_dir), _across(a.xy[-1], b_mid, b_dir))
                collinear = lateral <= max(fr.join_collinear_r * r,
                                           0.5 * min(a.row["zone_width_m"], b.row["zone_width_m"]))
                # the chord runs on from both pieces' ends; or, on one line, from their middles (their ends curl
                # into the crossing), or the pieces touch (no chord to speak of)
                ends = min(np.dot(c, _direction(a.xy, 0.7, 1.0)), np.dot(c, _direction(b.xy, 0.0, 0.3)))
                if not (ends >= chord_cos or collinear and (min(np.dot(c, a_dir), np.dot(c, b_dir)) >= chord_cos
                                                            or gap <= fr.bridge_r * r)):
                    continue
                along = a.xy[-1] + np.outer(np.linspace(0, 1, max(int(gap / (0.5 * r)), 2)), chord)
                field = grid.sample(fields["gamma_" + a.found_in], *along.T)
                if np.mean(np.nan_to_num(field) >= levels[a.found_in]) < 0.8:
                    continue
                if not collinear and any(
                        g is not a and g is not b and g.row["zone_width_m"] <= fr.join_across_width_r * r
                        and _distance_to_segment(dense(g.xy, 0.5 * r), a.xy[-1], b.xy[0]) <= r for g in out):
                    continue  # a narrow fault between the pieces has offset them: two pieces
                best = (gap, a, b)
        if best is None:
            return out
        _, a, b = best
        tried.add((id(a), id(b)))
        # the pieces' last 4 r bend into the crossing: the chord joins them before that
        trim = max(int(round(4 * r / grid.pixel_m)), 1)
        a_xy, b_xy = a.xy[:-trim] if len(a.xy) > 2 * trim else a.xy, b.xy[trim:] if len(b.xy) > 2 * trim else b.xy
        joined = describe(smooth_polyline(np.vstack([a_xy, b_xy]), grid.pixel_m, 0.0), a.found_in, grid, fields, r,
                          rules, localised=True)
        if joined is not None:
            out = [f for f in out if f is not a and f is not b] + [joined]


def _same_kind(a: dict, b: dict) -> bool:
    """Whether two faults may be pieces of one: they dip the same way with the same sense, or one is
    subvertical (its dip direction and sense are a degree or two of dip from flipping) and the same
    side went down on both."""
    if "subvertical" in (a["sense"], b["sense"]):
        return a["down_to"] == b["down_to"]
    return a["dips_towards"] == b["dips_towards"] and a["sense"] == b["sense"]


def _middle_line(xy):
    """The line through a piece's middle 60 %: its centroid and unit direction (as :func:`_direction`)."""
    q = part(xy, 0.2, 0.8)
    v = q[-1] - q[0]
    return q.mean(axis=0), v / max(np.hypot(*v), 1e-12)


def _across(point, centre, direction) -> float:
    """The distance (m) of a point from the line through ``centre`` along the unit ``direction``: how far
    the pieces' lines lie apart (two pieces of one fault that crosses another lie on one line; a fault
    offset by another is two lines that far apart)."""
    v = point - centre
    return float(abs(v[0] * direction[1] - v[1] * direction[0]))


def _distance_to_segment(points, p, q) -> float:
    """The smallest distance (m) from points to the segment p-q."""
    d = q - p
    t = np.clip(((points - p) @ d) / max(d @ d, 1e-12), 0.0, 1.0)
    return float(np.min(np.hypot(*(points - p - t[:, None] * d).T))) if len(points) else np.inf


def _walls_du(fields, grid: ElementGrid, points, normals, side_m: float) -> np.ndarray:
    """(points, 2): the displacement sampled ``side_m`` along each point's normal minus that sampled as
    far the other way (m; NaN where either lies outside the model)."""
    hw, fw = points + side_m * normals, points - side_m * normals
    return np.column_stack([grid.sample(fields["ux"], *hw.T) - grid.sample(fields["ux"], *fw.T),
                            grid.sample(fields["uy"], *hw.T) - grid.sample(fields["uy"], *fw.T)])


def _walls_rigid(fields, grid: ElementGrid, points, normals, beyond_m: float, r: float, fr: FaultRules) -> bool:
    """Whether a zone's walls carry none of its slip: their relative displacement (median along the trace)
    sampled ``rigid_r``·r farther out than ``beyond_m`` differs from that sampled at ``beyond_m`` by at
    most ``rigid_slip`` times the latter."""
    near = _walls_du(fields, grid, points, normals, beyond_m)
    far = _walls_du(fields, grid, points, normals, beyond_m + fr.rigid_r * r)
    ok = np.isfinite(near).all(axis=1) & np.isfinite(far).all(axis=1)
    if ok.sum() < 2:
        return False
    slip = np.median(near[ok], axis=0)
    return bool(np.hypot(*(np.median(far[ok], axis=0) - slip)) <= fr.rigid_slip * np.hypot(*slip))


def _offset(fields, grid: ElementGrid, points, normals, side_m: float):
    """The walls' relative displacement (hanging wall minus footwall; m) sampled ``side_m`` either side of
    a trace's points: its median along the trace and its spread (1.4826 × the median absolute
    deviation), each (x, y), and (points, offsets) where it is known."""
    du = _walls_du(fields, grid, points, normals, side_m)
    ok = np.isfinite(du).all(axis=1)
    if not ok.any():
        return np.full(2, np.nan), np.full(2, np.nan), (points[:0], du[:0])
    rel = np.median(du[ok], axis=0)
    return rel, 1.4826 * np.median(np.abs(du[ok] - rel), axis=0), (points[ok], du[ok])


def _median(values) -> float:
    """The median of the finite values (NaN when there are none)."""
    v = np.asarray(values)
    v = v[np.isfinite(v)]
    return float(np.median(v)) if v.size else np.nan


def _half_widths(field, grid: ElementGrid, points, normals, r: float):
    """Along each point's normal, how far (m) ``field`` stays above half its value at the point, on the
    normal's side and on the other (each at most 20 r; outside the model ends the zone too), that
    value, and whether the band is whole: neither side ended at the model's outside or at 20 r."""
    offsets = np.arange(0.25, 20.0, 0.25) * r
    centre = grid.sample(field, *points.T)
    sides, whole = [], np.isfinite(centre)
    for sign in (1.0, -1.0):
        at = points[:, None, :] + sign * offsets[None, :, None] * normals[:, None, :]  # (points, offsets, 2)
        samples = grid.sample(field, at[..., 0].ravel(), at[..., 1].ravel()).reshape(len(points), len(offsets))
        below = ~(samples > 0.5 * centre[:, None])  # NaN (outside the model) ends the zone too
        first = np.where(below.any(axis=1), below.argmax(axis=1), len(offsets) - 1)
        whole &= below.any(axis=1) & np.isfinite(samples[np.arange(len(points)), first])
        sides.append(offsets[first])
    return sides[0], sides[1], centre, whole


def _width(field, grid: ElementGrid, points, normals, r: float) -> float:
    """The median full width (m) at half maximum of ``field`` across a trace (:func:`_half_widths`)."""
    plus, minus, centre, _ = _half_widths(field, grid, points, normals, r)
    ok = np.isfinite(centre)
    return float(np.median((plus + minus)[ok])) if ok.any() else np.inf


def recentred(xy, field, grid: ElementGrid, r: float, run_r: float = 8.0, plateau: float = 0.8) -> np.ndarray:
    """A trace (resampled evenly) moved onto the middle of its zone: each point shifted along its normal
    to the middle of the band where the field stays above half its value there (a ridge drawn on the
    plateau of a broad shear zone lies anywhere in it, and its dip with it). Where that band is more
    than 1.5 times its median width (another zone crosses it) or is cut by the model's outside, the
    shift is interpolated from the points either side; the shifts are smoothed by a running median
    over ``run_r``·r. The trace itself (the same object) when the field along the moved one is below
    ``plateau`` times the field along it (the zone is no plateau: its strain falls away from the ridge,
    and the ridge is the fault)."""
    xy = np.asarray(xy, float)
    if len(xy) < 4:
        return xy
    _, n = wall_normals(xy)
    step = polyline_length(xy) / (len(xy) - 1)
    k = np.arange(0, len(xy), max(int(r / max(step, 1e-12)), 1))  # a point every r is enough
    plus, minus, centre, whole = _half_widths(field, grid, xy[k], n[k], r)
    ok = np.isfinite(centre)
    if ok.sum() < 2:
        return xy
    ok &= whole & (plus + minus <= 1.5 * np.median((plus + minus)[ok]))  # (a band cut by the outside has no middle)
    if ok.sum() < 2:
        return xy
    shift = np.interp(np.arange(len(xy)), k[ok], 0.5 * (plus - minus)[ok])
    shift = ndi.median_filter(shift, size=max(int(round(run_r * r / max(step, 1e-12))) | 1, 1), mode="nearest")
    moved = smooth_polyline(xy + shift[:, None] * n, step, r)
    # the middle of a plateau, not the tail of a zone that falls away from its ridge on one side
    return moved if _median(grid.sample(field, *moved.T)) >= plateau * _median(centre) else xy


def overlap(a, b, tol: float) -> float:
    """The share of polyline a's points within ``tol`` of polyline b's points."""
    if len(a) == 0 or len(b) == 0:
        return 0.0
    d, _ = cKDTree(b).query(a, distance_upper_bound=tol)
    return float(np.mean(d <= tol))


def dense(xy, step):
    return smooth_polyline(xy, step, 0.0)
