"""A synthetic seismic section as a picture: the amplitude in grey or red-white-blue with its colour
bar and a scale bar, x and elevation in metres at true scale; and the labels over it (the fault mask,
the horizons)."""

from __future__ import annotations

import numpy as np

from cdem_post.render.elements import scale_bar

#: the colour maps a section is drawn in: grey (black troughs... white peaks) or red-white-blue
SEISMIC_CMAPS = {"gray": "gray", "rwb": "RdBu"}


def amplitude_limit(section, percentile: float = 99.0) -> float:
    """The symmetric colour limit: the ``percentile`` of |amplitude| inside the model."""
    inside = section.labels["layer"] > 0
    a = np.abs(section.amplitude[inside] if inside.any() else section.amplitude)
    v = float(np.percentile(a, percentile)) if a.size else 0.0
    return v if v > 0 else 1.0


def extent(section):
    """The image's extent for imshow (its pixels' outer edges, m)."""
    h = 0.5 * section.pixel_m
    return (section.x_m[0] - h, section.x_m[-1] + h, section.y_m[-1] - h, section.y_m[0] + h)


def title(section, run_name: str = "") -> str:
    s = section.settings
    how = f"PSF, max angle {s.max_angle_deg:g}°" if s.method == "psf" else "1-D convolution"
    head = f"{run_name}: " if run_name else ""
    moved = "" if not np.isfinite(section.displacement_m) else f", displacement {section.displacement_m:.0f} m"
    return f"{head}increment {section.number}{moved} — {s.wavelet.label}, {how}, {section.pixel_m:g} m pixels"


def draw_section(ax, section, cmap: str = "gray", clip: float | None = None):
    """The amplitude on ``ax`` (true scale); returns the image (for a colour bar)."""
    v = clip or amplitude_limit(section)
    im = ax.imshow(section.amplitude, cmap=SEISMIC_CMAPS.get(cmap, cmap), vmin=-v, vmax=v, extent=extent(section),
                   interpolation="bilinear", aspect="equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("elevation (m)")
    return im


def draw_labels(ax, section, alpha: float = 0.55):
    """The fault mask (red) and the horizons (one colour each, cycling) over a section on ``ax``."""
    from matplotlib.colors import ListedColormap

    mask = np.ma.masked_equal(section.labels["fault_mask"], 0)
    ax.imshow(mask, cmap=ListedColormap(["red"]), vmin=0, vmax=1, alpha=alpha, extent=extent(section),
              interpolation="nearest", aspect="equal")
    horizon = section.labels["horizon"]
    if horizon.any():
        import matplotlib

        n = int(horizon.max())
        colours = matplotlib.colormaps["tab10"](np.arange(n) % 10)
        ax.imshow(np.ma.masked_equal(horizon, 0), cmap=ListedColormap(colours), vmin=0.5, vmax=n + 0.5,
                  extent=extent(section), interpolation="nearest", aspect="equal")


def write_section_png(section, path, cmap: str = "gray", labels: bool = False, run_name: str = "",
                      dpi: int = 150) -> str:
    """A PNG of the section (with the labels over it when ``labels``); returns its path."""
    import matplotlib.pyplot as plt

    from cdem_post.shared.files import in_existing_folder

    path = in_existing_folder(path)
    width = 11.0
    span_x = section.x_m[-1] - section.x_m[0]
    span_y = section.y_m[0] - section.y_m[-1]
    height = min(max(width * span_y / max(span_x, 1e-9) * 0.85 + 1.3, 3.0), 14.0)
    fig, ax = plt.subplots(figsize=(width, height), layout="constrained")
    try:
        im = draw_section(ax, section, "gray" if labels else cmap)
        if labels:
            draw_labels(ax, section)
        else:
            fig.colorbar(im, ax=ax, shrink=0.8, label="amplitude (reflection coefficient)")
        scale_bar(ax)
        ax.set_title(title(section, run_name) + ("\nred: fault mask; coloured lines: horizons" if labels else ""),
                     fontsize=9, loc="left")
        import io

        from cdem_post.shared.files import atomic_write

        buf = io.BytesIO()
        fig.savefig(buf, dpi=dpi, format="png")
        atomic_write(path, buf.getvalue())
    finally:
        plt.close(fig)
    return path
