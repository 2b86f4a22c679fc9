"""Animations of a run: GIF (Pillow) or MP4 (imageio's ffmpeg plugin, when installed)."""

from __future__ import annotations

import os

import numpy as np
from cdem_post.shared.progress import tracked

from cdem_post.errors import CdemInputError
from cdem_post.render import elements as el
from cdem_post.analysis.quantities import display_values
from cdem_post.render.figure import Preview, figure_size
from cdem_post.run import Run


def frame_indices(run: Run, odd_only: bool = False, start: int = 0, stop: int | None = None) -> list[int]:
    """Increment indices of the frames; ``odd_only`` keeps odd increment numbers (halves the size)."""
    idx = list(range(len(run)))[start:stop]
    if odd_only:
        idx = [i for i in idx if run.numbers[i] % 2 == 1] or idx[-1:]
    return idx


def has_ffmpeg() -> bool:
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        return False
    return True


def animate(run: Run, path, color: str = "layer", reference="total", odd_only: bool = False, quality: int = 5,
            fps: float = 5.0, progress: bool | None = None, **draw_kw) -> str:
    """Write an animation of every increment (or the odd ones) to ``path`` (.gif or .mp4).

    ``quality`` 1–10 sets the resolution (dpi 50–140) and, for GIFs, the palette (32–256 colours).
    One colour normalisation is used for all frames so that colours compare across frames.
    """
    path = os.fspath(path)
    check_output(path, quality, fps)
    frames = frame_indices(run, odd_only)
    norm = None
    if color != "layer":
        cmap, norm = el.quantity_norm(color, display_values(run, frames[-1], color, reference))
    size = figure_size(run, frames[-1], 8.0)
    # one figure for every frame (no new axes, ticks or layout per frame); the view of the last frame
    # (the most deformed) holds every frame
    preview = Preview(color, reference, dpi=int(50 + (quality - 1) * 10), norm=norm, **draw_kw)
    last = run[frames[-1]]
    images = [_rgb(preview.draw(run, i, size=size, view=last))
              for i in tracked(frames, len(frames), "animate", "frame", progress, leave=False)]
    return write_frames(images, path, fps, quality)


def check_output(path, quality: int, fps: float, still_ok: bool = False) -> str:
    """The extension of an animation file (.gif, .mp4; .png when ``still_ok``), after checking the options."""
    ext = os.path.splitext(os.fspath(path))[1].lower()
    allowed = (".gif", ".mp4", ".png") if still_ok else (".gif", ".mp4")
    if ext not in allowed:
        raise CdemInputError(f"{path}: the output must be a {', '.join(allowed[:-1])} or {allowed[-1]} file")
    if ext == ".mp4" and not has_ffmpeg():
        raise CdemInputError("MP4 needs imageio's ffmpeg plugin: pip install imageio-ffmpeg (or write a .gif)")
    if not 1 <= quality <= 10:
        raise CdemInputError(f"--quality {quality}: expected 1 (small) to 10 (best)")
    if fps <= 0:
        raise CdemInputError(f"--fps {fps}: expected > 0")
    return ext


def write_frames(images: list[np.ndarray], path, fps: float, quality: int) -> str:
    """Encode RGB frames into a .gif (Pillow; ``quality`` sets the palette, 32–256 colours) or .mp4,
    atomically; returns the absolute path."""
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    tmp = path + ".part" + ext
    try:
        if ext == ".gif":
            from PIL import Image

            # each frame's palette by Pillow's fast octree (seven times faster than the median cut it
            # uses by default: 0.06 against 0.4 s for 13 frames of 720 x 532, mean error 0.5 %)
            colours = int(32 + (quality - 1) * (256 - 32) / 9)
            frames = [Image.fromarray(a).quantize(colours, method=Image.Quantize.FASTOCTREE) for a in images]
            frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:], duration=1000.0 / fps,
                           loop=0)
        else:
            import imageio.v3 as iio

            iio.imwrite(tmp, np.stack(images), plugin="FFMPEG", fps=fps)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return os.path.abspath(path)


def _rgb(fig) -> np.ndarray:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    h, w = rgba.shape[:2]
    return np.ascontiguousarray(rgba[: h - h % 2, : w - w % 2, :3])  # even sizes for video codecs
