"""Several runs side by side — cdem's "several documents compared at the same time" — as a file.

Panels share one view (the union of the runs' extents, so zooms match), one colour normalisation
(over every run's last frame, so a colour means the same value in every panel) and one clock: frame
k shows, for every run, its increment closest to the frame's boundary displacement (``by =
"displacement"``; the displacements of the run with the most increments after equilibration) or
its k-th increment (``by = "increment"``). A ``.png`` is the last frame, a ``.gif``/``.mp4`` all
of them.
"""

from __future__ import annotations

import os

import numpy as np
from cdem_post.shared.progress import tracked

from cdem_post.errors import CdemInputError
from cdem_post.render import elements as el
from cdem_post.render.animate import _rgb, check_output, write_frames
from cdem_post.analysis.quantities import display_values, label
from cdem_post.render.figure import draw_increment
from cdem_post.run import Run

BY_CHOICES = ("displacement", "increment")


def displacements(run: Run, n: int | None = None) -> np.ndarray:
    """The boundary displacement of the first ``n`` (default all) increments; NaN where a header has none."""
    n = len(run) if n is None else n
    return np.array([np.nan if run[i].displacement is None else float(run[i].displacement) for i in range(n)])


def nearest_increment(disp: np.ndarray, target, k: int) -> int:
    """The increment whose displacement (of ``disp``) is closest to ``target``; the k-th (at most the last)
    when the target or every displacement is unknown."""
    if target is None or np.isnan(target) or not np.isfinite(disp).any():
        return min(k, disp.size - 1)
    return int(np.nanargmin(np.abs(disp - target)))


def aligned_frames(runs: list[Run], by: str = "displacement") -> list[list[int]]:
    """For each frame, the increment index shown of each run (module docstring)."""
    if by not in BY_CHOICES:
        raise CdemInputError(f"--by {by!r}: expected displacement or increment")
    if by == "increment":
        n = max(len(r) for r in runs)
        return [[min(k, len(r) - 1) for r in runs] for k in range(n)]
    disp = [displacements(r) for r in runs]
    if any(np.isnan(d).all() for d in disp):
        raise CdemInputError("a run gives no displacement in its headers: compare --by increment")
    clock = max(disp, key=lambda d: np.count_nonzero(np.isfinite(d)))
    return [[nearest_increment(d, target, k) for d in disp] for k, target in enumerate(clock)]


def compare(runs: list[Run], path, color: str = "layer", reference="total", by: str = "displacement",
            quality: int = 5, fps: float = 5.0, titles: list[str] | None = None, progress: bool | None = None) -> str:
    """Write the side-by-side view of ``runs`` to ``path`` (.png, .gif or .mp4); returns its path."""
    from matplotlib.figure import Figure

    if len(runs) < 2:
        raise CdemInputError("compare needs two or more runs")
    path = os.fspath(path)
    ext = check_output(path, quality, fps, still_ok=True)
    frames = aligned_frames(runs, by)
    if ext == ".png":
        frames = frames[-1:]
    titles = titles or [os.path.basename(os.path.normpath(r.path)) for r in runs]
    norm = None
    if color != "layer":
        values = np.concatenate([display_values(r, -1, color, reference) for r in runs])
        _, norm = el.quantity_norm(color, values)
    # one view for every panel: the union of the runs' extents at their last increment
    boxes = []
    for r in runs:
        inc = r[-1]
        m = inc.present
        boxes.append(((inc.x - inc.radius)[m].min(), (inc.x + inc.radius)[m].max(),
                      (inc.y - inc.radius)[m].min(), (inc.y + inc.radius)[m].max()))
    x0, x1 = min(b[0] for b in boxes), max(b[1] for b in boxes)
    y0, y1 = min(b[2] for b in boxes), max(b[3] for b in boxes)
    pad = 0.02 * max(x1 - x0, y1 - y0)
    n = len(runs)
    panel_w = 6.0
    panel_h = max(2.0, min(panel_w * (y1 - y0) / max(x1 - x0, 1e-9), 8.0)) + 0.9
    dpi = int(50 + (quality - 1) * 10) if ext != ".png" else 120
    images = []
    for row in tracked(frames, len(frames), "compare", "frame", progress, leave=False):
        fig = Figure(figsize=(panel_w * n + (1.0 if norm is not None else 0.2), panel_h), layout="constrained")
        axes = fig.subplots(1, n, sharex=True, sharey=True, squeeze=False)[0]
        mappable = None
        for k, (ax, r, i) in enumerate(zip(axes, runs, row)):
            scene = draw_increment(ax, r, i, color, reference, norm=norm, with_scale_bar=(k == 0))
            mappable = scene.colorbar_mappable or mappable
            ax.set_xlim(x0 - pad, x1 + pad)
            ax.set_ylim(y0 - pad, y1 + pad)
            ax.set_title(titles[k], fontsize=10)
            if k:
                ax.set_ylabel("")
        if mappable is not None:
            fig.colorbar(mappable, ax=list(axes), label=label(color), shrink=0.8)
        if ext == ".png":
            fig.savefig(path + ".part.png", dpi=dpi)
            os.replace(path + ".part.png", path)
            return os.path.abspath(path)
        fig.set_dpi(dpi)
        images.append(_rgb(fig))
    return write_frames(images, path, fps, quality)
