"""render / animate / report / view from the command line."""

from __future__ import annotations

import re

import imageio.v3 as iio
import pytest

from cdem_post.cli import main
from tests.conftest import REPO

SAMPLE = str(REPO / "sample_runs" / "normal-fault")


def test_render_cli(tmp_path, capsys):
    out = tmp_path / "u.png"
    assert main(["render", SAMPLE, "--color", "uplift", "--highlight", "9-12", "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    assert iio.imread(out).shape[2] in (3, 4)
    assert main(["render", SAMPLE, "--highlight", "x", "--out", str(out)]) == 2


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
    for name in images:
        assert (out / name).stat().st_size > 5000


def test_view_needs_a_display(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", SAMPLE]) == 2
    assert "needs a display" in capsys.readouterr().err
