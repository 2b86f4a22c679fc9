"""True-size disks painted straight into pixels (numba), for raster outputs.

:class:`TrueSizeDisks` is a matplotlib artist. On a raster renderer (Agg: PNG, GIF/MP4 frames, the
interactive Tk/Qt windows) it paints every disk into an RGBA image of the axes' pixel box at draw
time — antialiased by the pixel's coverage, alpha composited in drawing order, through the current
data transform, so disks stay true to size under zoom — and hands that image to the renderer: one
image instead of one path per disk. On a vector renderer (PDF, SVG, PS) it draws the same disks as
one :class:`~matplotlib.collections.EllipseCollection` with diameters in data units, so vector
output stays vector.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.artist import Artist, allow_rasterization
from matplotlib.collections import EllipseCollection
from numba import get_num_threads, njit, prange

__all__ = ["TrueSizeDisks", "paint_disks"]


@njit(cache=True, parallel=True)
def paint_disks(height, width, px, py, rx, ry, rgba, nbands=4):
    """RGBA uint8 image (rows top down) of ellipses centred at pixel (px, py), semi-axes rx, ry (px).

    ``py`` counts from the image's top. A pixel's coverage is the signed distance of its centre to
    the rim, clipped to [0, 1], so a disk of radius R covers π R² pixels; disks are composited over
    one another in order (source over), the result returned with straight (not premultiplied) alpha.
    Threads paint ``nbands`` bands of rows, each band every disk that reaches it in drawing order, so
    every pixel is composited in the same order whatever the number of threads or bands.
    """
    out = np.zeros((height, width, 4), np.uint8)
    nbands = max(min(height, nbands), 1)
    rows = (height + nbands - 1) // nbands
    for b in prange(nbands):
        _paint_band(out, b * rows, min(b * rows + rows, height), px, py, rx, ry, rgba)
    return out


@njit(cache=True)
def _paint_band(out, r0, r1, px, py, rx, ry, rgba):
    """Paint rows ``r0:r1`` of ``out`` (:func:`paint_disks`; a function of its own, so that numba's
    parallel passes see a loop of one call: the kernel compiles in a fraction of the time)."""
    if r0 >= r1:
        return
    width = out.shape[1]
    acc = np.zeros((r1 - r0, width, 4), np.float32)  # premultiplied colour, alpha
    for k in range(px.size):
        a0 = rgba[k, 3]
        ax_ = rx[k]
        ay_ = ry[k]
        if a0 <= 0.0 or ax_ <= 0.0 or ay_ <= 0.0:
            continue
        cx = px[k]
        cy = py[k]
        i0 = max(int(math.floor(cy - ay_ - 1.0)), r0)
        i1 = min(int(math.ceil(cy + ay_ + 1.0)), r1)
        j0 = max(int(math.floor(cx - ax_ - 1.0)), 0)
        j1 = min(int(math.ceil(cx + ax_ + 1.0)), width)
        if i0 >= i1 or j0 >= j1:
            continue
        rmin = min(ax_, ay_)
        r, g, bl = rgba[k, 0], rgba[k, 1], rgba[k, 2]
        for i in range(i0, i1):
            dy = (i + 0.5 - cy) / ay_
            ia = i - r0
            for j in range(j0, j1):
                dx = (j + 0.5 - cx) / ax_
                cov = (1.0 - math.sqrt(dx * dx + dy * dy)) * rmin + 0.5
                if cov <= 0.0:
                    continue
                a = a0 * min(cov, 1.0)
                keep = 1.0 - a
                acc[ia, j, 0] = r * a + acc[ia, j, 0] * keep
                acc[ia, j, 1] = g * a + acc[ia, j, 1] * keep
                acc[ia, j, 2] = bl * a + acc[ia, j, 2] * keep
                acc[ia, j, 3] = a + acc[ia, j, 3] * keep
    for ia in range(r1 - r0):
        i = r0 + ia
        for j in range(width):
            a = acc[ia, j, 3]
            if a <= 0.0:
                continue
            for c in range(3):
                out[i, j, c] = np.uint8(min(acc[ia, j, c] / a, 1.0) * 255.0 + 0.5)
            out[i, j, 3] = np.uint8(min(a, 1.0) * 255.0 + 0.5)


def _is_raster(renderer) -> bool:
    from matplotlib.backends.backend_agg import RendererAgg

    return isinstance(renderer, RendererAgg)


class TrueSizeDisks(Artist):
    """Disks at (x, y) with radii r (data units, metres) and one RGBA colour each (module docstring)."""

    def __init__(self, x, y, radius, facecolors, edgecolor="none", linewidth: float = 0.2, zorder: float = 1.0):
        super().__init__()
        self.x = np.ascontiguousarray(x, dtype=float)
        self.y = np.ascontiguousarray(y, dtype=float)
        self.radius = np.ascontiguousarray(radius, dtype=float)
        self.facecolors = np.ascontiguousarray(np.broadcast_to(np.asarray(facecolors, dtype=float),
                                                               (self.x.size, 4)), dtype=np.float32)
        self.edgecolor = edgecolor
        self.linewidth = linewidth
        self.set_zorder(zorder)

    def vector_collection(self, ax) -> EllipseCollection:
        """The same disks as an EllipseCollection (diameters in data units) on ``ax``'s data transform."""
        d = 2.0 * self.radius
        coll = EllipseCollection(d, d, np.zeros(d.size), units="xy", offsets=np.column_stack([self.x, self.y]),
                                 offset_transform=ax.transData, facecolors=self.facecolors,
                                 edgecolors=self.edgecolor, linewidths=self.linewidth, zorder=self.get_zorder())
        coll.axes = ax
        coll.set_figure(ax.figure)
        coll.set_clip_path(ax.patch)
        return coll

    def image(self, ax):
        """(image, x0, y0): the disks painted into the axes' pixel box, its lower-left corner in pixels."""
        bbox = ax.bbox
        x0, y0 = math.floor(bbox.x0), math.floor(bbox.y0)
        width, height = max(math.ceil(bbox.x1) - x0, 1), max(math.ceil(bbox.y1) - y0, 1)
        trans = ax.transData
        pts = trans.transform(np.column_stack([self.x, self.y]))
        o = trans.transform(np.array([[0.0, 0.0], [1.0, 1.0]]))
        sx, sy = abs(o[1, 0] - o[0, 0]), abs(o[1, 1] - o[0, 1])
        img = paint_disks(height, width, pts[:, 0] - x0, (y0 + height) - pts[:, 1], self.radius * sx,
                          self.radius * sy, self.facecolors, 2 * get_num_threads())
        return img, x0, y0

    @allow_rasterization
    def draw(self, renderer):
        if not self.get_visible() or self.axes is None:
            return
        ax = self.axes
        if not _is_raster(renderer) or str(self.edgecolor).lower() != "none":
            self.vector_collection(ax).draw(renderer)
            return
        img, x0, y0 = self.image(ax)
        renderer.open_group("true_size_disks", gid=self.get_gid())
        gc = renderer.new_gc()
        gc.set_clip_rectangle(ax.bbox)
        if self.get_alpha() is not None:
            gc.set_alpha(self.get_alpha())
        # Agg draws rows bottom up from (x0, y0): flip our top-down image
        renderer.draw_image(gc, x0, y0, img[::-1])
        gc.restore()
        renderer.close_group("true_size_disks")
        self.stale = False
