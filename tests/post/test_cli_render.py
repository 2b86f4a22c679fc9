"""render / animate / report / view from the command line."""

from __future__ import annotations

import re

import imageio.v3 as iio
import numpy as np
import pytest

from cdem_post.cli import main
from tests.conftest import REPO

SAMPLE = str(REPO / "sample_runs" / "normal-fault")


def _near(image, rgb, tol=40) -> int:
    """How many pixels of an RGB(A) image lie within ``tol`` (sum of channel differences) of ``rgb``."""
    return int((np.abs(image[..., :3].astype(int) - np.array(rgb)).sum(axis=2) < tol).sum())


def test_render_cli_draws_what_it_is_asked(tmp_path, capsys):
    from cdem_post.render import elements as el

    blue = [int(255 * c) for c in el.HIGHLIGHT[:3]]
    plain, lit = tmp_path / "plain.png", tmp_path / "lit.png"
    assert main(["render", SAMPLE, "--out", str(plain)]) == 0
    assert main(["render", SAMPLE, "--highlight", "9-12", "--out", str(lit)]) == 0
    assert capsys.readouterr().out.split()[-1] == str(lit)
    a, b = iio.imread(plain), iio.imread(lit)
    assert _near(a, blue) == 0 and _near(b, blue) > 5000  # the highlighted layers, in their colour
    # uplift on a normal fault's hanging wall: the right side subsides (blue of RdBu_r), the left does not
    up = tmp_path / "u.png"
    assert main(["render", SAMPLE, "--color", "uplift", "--out", str(up)]) == 0
    u = iio.imread(up)[..., :3].astype(int)
    w = u.shape[1]
    bluish = (u[..., 2] - u[..., 0]) > 60
    assert bluish[:, w // 2:int(0.8 * w)].sum() > 5 * bluish[:, int(0.1 * w):int(0.3 * w)].sum()
    assert main(["render", SAMPLE, "--highlight", "x", "--out", str(up)]) == 2


@pytest.mark.parametrize("odd", [False, True])
def test_animate_cli_frames(tmp_path, odd):
    out = tmp_path / "a.gif"
    args = ["animate", SAMPLE, "--out", str(out), "--quality", "2", "--no-progress"] + (["--odd-only"] if odd else [])
    assert main(args) == 0
    frames = iio.imread(out, index=None)
    assert frames.shape[0] == (6 if odd else 13)  # 13 increments, numbers 0-12: odd ones 1, 3, ..., 11


def test_animate_rejects_bad_options(tmp_path, capsys):
    assert main(["animate", SAMPLE, "--out", str(tmp_path / "a.avi")]) == 2
    assert main(["animate", SAMPLE, "--out", str(tmp_path / "a.gif"), "--quality", "11"]) == 2
    assert "quality" in capsys.readouterr().err


def test_report(tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["report", SAMPLE, "--out", str(out)]) == 0
    printed = capsys.readouterr().out.split()
    assert printed[-1].endswith("index.html")
    page = (out / "index.html").read_text()
    images = re.findall(r"<img src='([^']+)'", page)
    assert {"geometry.png", "gamma_max.png", "uplift.png", "displacement.png", "animation.gif"} <= set(images)
    pictures = {name: iio.imread(out / name, index=0) for name in images}
    for name, im in pictures.items():  # real pictures: many colours, and each quantity a picture of its own
        assert len(np.unique(im[..., :3].reshape(-1, 3), axis=0)) > 50, name
    assert not np.array_equal(pictures["geometry.png"], pictures["gamma_max.png"])
    assert "<h2>Structures</h2>" in page and "faults.png" in images and "throw.png" in images


def test_view_needs_a_display(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", SAMPLE]) == 2
    assert "needs a display" in capsys.readouterr().err


def test_each_animation_frame_is_a_fresh_figures_drawing(tmp_path):
    """The animation draws every frame on one kept figure: frame k is what a new figure of increment k,
    in the last increment's view and with the animation's colour limits, gives (both through the same GIF
    palette step)."""
    from matplotlib.figure import Figure

    import cdem_post
    from cdem_post.analysis.quantities import display_values, label
    from cdem_post.render import elements as el
    from cdem_post.render.animate import _rgb, animate, write_frames
    from cdem_post.render.figure import draw_increment, figure_size, fixed_axes

    run = cdem_post.open(SAMPLE)
    animate(run, tmp_path / "a.gif", color="gamma_max", quality=3, progress=False)
    frames = iio.imread(tmp_path / "a.gif", index=None)
    _, norm = el.quantity_norm("gamma_max", display_values(run, len(run) - 1, "gamma_max", "total"))
    for k in (4, 9):
        fig = Figure(figsize=figure_size(run, len(run) - 1, 8.0))
        ax, cax = fixed_axes(fig, colorbar=True)
        scene = draw_increment(ax, run, k, "gamma_max", norm=norm)
        el.frame_limits(ax, run[len(run) - 1], pad_m=0.0)
        fig.colorbar(scene.colorbar_mappable, cax=cax, label=label("gamma_max"))
        fig.set_dpi(70)
        write_frames([_rgb(fig)], tmp_path / f"fresh{k}.gif", 5.0, 3)
        np.testing.assert_array_equal(frames[k], iio.imread(tmp_path / f"fresh{k}.gif", index=None)[0])
