"""Progress in a job log: plain lines (no carriage returns) every 5 % or 30 s, with phase, rate and ETA."""

from __future__ import annotations

import io

from cdem_post.shared.progress import LogLines, duration, progress


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_log_lines_every_five_percent_or_thirty_seconds_with_rate_and_eta():
    out, clock = io.StringIO(), Clock()
    bar = LogLines(1000, "cdem-engine equilibration", "step", stream=out, scale=2000, scaled_unit="element-steps",
                   clock=clock)
    for _ in range(20):  # 1 % each second: a line at every 5 %
        clock.t += 1.0
        bar.update(10)
    lines = out.getvalue().splitlines()
    assert len(lines) == 4 and lines[0].startswith("cdem-engine equilibration: 5% 50/1,000 steps, 10 steps/s")
    assert "(0.02 M element-steps/s)" in lines[0] and lines[0].endswith("ETA 1 min 35 s")
    clock.t += 40.0  # slow now: a line after 30 s even with less than 5 % done
    bar.set_description("cdem-engine deformation")
    bar.update(1)
    assert out.getvalue().splitlines()[-1].startswith("cdem-engine deformation: 20% 201/1,000 steps")
    bar.set_postfix_str("at rest")
    bar.close()  # the work ended early: the last line says done, not an ETA
    last = out.getvalue().splitlines()[-1]
    assert "done in 1 min 00 s" in last and "ETA" not in last and last.endswith("[at rest]")
    assert "\r" not in out.getvalue()


def test_not_a_terminal_gives_log_lines_and_false_gives_nothing(capsys):
    assert isinstance(progress(10, "import", "increment"), LogLines)  # pytest's stderr is not a TTY
    with progress(10, "import", "increment", show=False) as bar:
        bar.update(10)
    assert capsys.readouterr().err == ""
    assert duration(3725) == "1 h 02 min" and duration(65) == "1 min 05 s" and duration(4.4) == "4 s"
