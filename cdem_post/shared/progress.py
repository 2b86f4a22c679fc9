"""Progress of long work: a tqdm bar on a terminal, plain lines in a job log.

When stderr is a terminal (or progress is asked for), the work shows tqdm's bar. When it is not
(a SLURM or PBS job's log, a pipe) and progress was not turned off, :class:`LogLines` writes one
plain line when 5 % more of the work is done or 30 s have passed since the last line, whichever
comes first, and a last line at the end: the task and its phase, how much is done, the rate and
the time left. No carriage returns, so a log file reads line by line.
"""

from __future__ import annotations

import sys
import time

EVERY_S = 30.0
EVERY_FRACTION = 0.05


def duration(seconds: float) -> str:
    """``3 h 02 min``, ``4 min 05 s``, ``12 s``."""
    s = int(round(max(seconds, 0.0)))
    if s >= 3600:
        return f"{s // 3600} h {s % 3600 // 60:02d} min"
    if s >= 60:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s} s"


class LogLines:
    """A progress report for a log: the tqdm calls the toolkit makes (update, set_postfix_str,
    set_description, close, a context manager), written as plain lines.

    ``scale`` and ``scaled_unit`` add a second rate (e.g. elements × steps per second).
    """

    def __init__(self, total: int, desc: str, unit: str, initial: int = 0, stream=None,
                 scale: float | None = None, scaled_unit: str = "", every_s: float = EVERY_S,
                 every_fraction: float = EVERY_FRACTION, clock=time.monotonic):
        self.total, self.desc, self.unit = max(int(total), 0), desc, unit
        self.stream = sys.stderr if stream is None else stream
        self.scale, self.scaled_unit = scale, scaled_unit
        self.every_s, self.every_fraction, self.clock = every_s, every_fraction, clock
        self.n = self.n0 = self.last_n = int(initial)
        self.t0 = self.last_t = clock()
        self.postfix = ""
        self.closed = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def set_description(self, desc: str) -> None:
        """What is being done (with its phase: packing, equilibration, deformation), from the next line."""
        self.desc = desc

    def set_postfix_str(self, text: str) -> None:
        self.postfix = text

    def update(self, k: int = 1) -> None:
        self.n += int(k)
        now = self.clock()
        if (now - self.last_t >= self.every_s or self.n - self.last_n >= self.every_fraction * self.total
                or self.n >= self.total):
            self.write(now)

    def write(self, now: float | None = None, final: bool = False) -> None:
        now = self.clock() if now is None else now
        elapsed = now - self.t0
        rate = (self.n - self.n0) / elapsed if elapsed > 0 else 0.0
        done = self.n / self.total if self.total else 1.0
        text = f"{self.desc}: {100 * done:.0f}% {self.n:,}/{self.total:,} {self.unit}s"
        if rate > 0:
            text += f", {rate:,.3g} {self.unit}s/s"
            if self.scale:
                text += f" ({rate * self.scale / 1e6:.3g} M {self.scaled_unit}/s)"
        if self.n < self.total and not final:
            text += f", ETA {duration((self.total - self.n) / rate)}" if rate > 0 else ", ETA unknown"
        else:
            text += f", done in {duration(elapsed)}"
        if self.postfix:
            text += f" [{self.postfix}]"
        self.stream.write(text + "\n")
        self.stream.flush()
        self.last_t, self.last_n = now, self.n

    def close(self) -> None:
        """The last line: done (all, or less when the work ended sooner, as a settling at rest)."""
        if not self.closed and (self.n != self.last_n or self.n < self.total):
            self.write(final=True)
        self.closed = True


def progress(total: int, desc: str, unit: str, show: bool | None = None, initial: int = 0, leave: bool = True,
             scale: float | None = None, scaled_unit: str = ""):
    """A progress report for ``total`` units of work: tqdm's bar when ``show`` is True, or None and
    stderr is a terminal; :class:`LogLines` when ``show`` is None and stderr is not a terminal;
    nothing (a disabled bar) when ``show`` is False."""
    from tqdm import tqdm

    if show is None and not sys.stderr.isatty():
        return LogLines(total, desc, unit, initial=initial, scale=scale, scaled_unit=scaled_unit)
    return tqdm(total=total, initial=initial, desc=desc, unit=unit, disable=show is False,
                leave=leave, dynamic_ncols=True)


def tracked(iterable, total: int, desc: str, unit: str, show: bool | None = None, leave: bool = True):
    """``iterable``'s items, counted by a :func:`progress` report."""
    with progress(total, desc, unit, show, leave=leave) as bar:
        for item in iterable:
            yield item
            bar.update(1)
