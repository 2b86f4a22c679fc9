"""Fault traces from a strain image: the ridges of localised shear, as polylines (metres).

The rule (its parameters are the fields of :class:`FaultRules`; lengths in maximum element radii
``r``, so one rule serves every element size):

1. The field is γmax of the least-squares strain (:mod:`cdem_post.analysis.strain`), painted on the
   element grid (:mod:`cdem_post.analysis.fields`), capped at ``gamma_cap`` (near-degenerate fits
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
   fault).

Horizons then check and measure what the faults offset (:mod:`cdem_post.analysis.structures`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy import ndimage as ndi

from cdem_post.analysis.fields import smooth_image


@dataclass(frozen=True)
class FaultRules:
    """Parameters of the fault rule (module docstring); lengths in maximum element radii."""

    smoothing_r: float = 2.0
    gamma_cap: float = 10.0
    background_factor: float = 2.0
    min_gamma: float = 0.1
    peak_factor: float = 1.5
    edge_r: float = 1.0
    twig_r: float = 4.0
    join_angle_deg: float = 35.0
    bridge_r: float = 2.0
    min_length_r: float = 10.0
    min_straightness: float = 0.7
    side_r: float = 3.0
    min_offset_r: float = 0.5
    contrast_r: float = 4.0
    max_width_r: float = 24.0
    broad_r: float = 6.0
    kink_deg: float = 50.0
    min_contrast: float = 1.0


@njit(cache=True)
def _ridge(f, inside, low):
    """Pixels of ``f`` (> low, inside) that are its maximum across the ridge: the two bilinear samples
    one pixel away along the eigenvector of the Hessian's most negative eigenvalue are not larger."""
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
            if l1 >= 0.0:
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


def _disk(radius_px: int) -> np.ndarray:
    yy, xx = np.mgrid[-radius_px:radius_px + 1, -radius_px:radius_px + 1]
    return xx * xx + yy * yy <= radius_px * radius_px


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
    ridge = _ridge(np.log(np.where(np.isfinite(field) & (field > 0), field, 1e-300)), inside, np.log(level))
    # a broad zone of even strain (a plateau) has no ridge at this scale: the ridge of the field smoothed
    # to ``broad_r``·r finds its middle (and lies on the narrow ridges, which it does not join)
    coarse = smooth_image(field, np.sqrt(max(rules.broad_r ** 2 - rules.smoothing_r ** 2, 1.0)) * r_px, depth_px > 0)
    ridge |= _ridge(np.log(np.where(np.isfinite(coarse) & (coarse > 0), coarse, 1e-300)), inside, np.log(level))
    # join ridge pixels up to about 2 r apart (a void or a kink breaks a ridge), then thin the band again
    reach = max(int(round(rules.bridge_r * r_px)), 1)
    ridge = ndi.binary_dilation(ridge, _disk(reach)) & zone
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


def split_kinks(xy, r: float, angle_deg: float = 50.0, arm_r: float = 4.0) -> list[np.ndarray]:
    """A polyline (resampled evenly) cut where it kinks: at the sharpest point of each stretch where the
    chords ``arm_r``·r before and after a point turn by more than ``angle_deg`` (two zones that meet, a
    V, are two faults; a listric fault bends far more gently)."""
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
