"""Runs side by side: frames aligned by displacement, one file."""

from __future__ import annotations

import pytest

import cdem_post
from cdem_post.cli import main
from cdem_post.errors import CdemInputError
from cdem_post.render.compare import aligned_frames
from tests.conftest import write_run


def test_frames_align_runs_by_displacement(tmp_path):
    # run a: displacements 0, 10, 20; run b: 0, 10, 20, 30, 40 -> b sets the clock
    a = tmp_path / "a"
    b = tmp_path / "b"
    write_run(a, counts=(30, 30, 30))
    write_run(b, counts=(30, 30, 30, 30, 30), seed=1)
    runs = [cdem_post.open(a, use_store=False), cdem_post.open(b, use_store=False)]
    frames = aligned_frames(runs, "displacement")
    assert frames == [[0, 0], [1, 1], [2, 2], [2, 3], [2, 4]]
    assert aligned_frames(runs, "increment")[-1] == [2, 4]
    with pytest.raises(CdemInputError, match="--by"):
        aligned_frames(runs, "time")


def test_compare_writes_a_png_and_an_animation(tmp_path, capsys):
    import imageio.v3 as iio

    a, b = tmp_path / "a", tmp_path / "b"
    write_run(a, counts=(40, 40, 40))
    write_run(b, counts=(40, 40, 40), seed=3)
    png = tmp_path / "c.png"
    assert main(["compare", str(a), str(b), "--out", str(png), "--color", "uplift"]) == 0
    img = iio.imread(png)
    assert img.shape[1] > 1.5 * img.shape[0]  # two panels side by side
    gif = tmp_path / "c.gif"
    assert main(["compare", str(a), str(b), "--out", str(gif), "--no-progress", "--quality", "2"]) == 0
    assert iio.imread(gif, index=None).shape[0] == 3  # one frame per aligned increment
    assert main(["compare", str(a), "--out", str(png)]) == 2
    assert "two or more runs" in capsys.readouterr().err
    assert main(["compare", str(a), str(b), "--out", str(tmp_path / "c.jpg")]) == 2
