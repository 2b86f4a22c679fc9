"""Watching a running simulation: import increments as the solver writes them (BRIEF §1).

Events come from watchdog's native observer (inotify, FSEvents, ...) or, with ``poll``, from its
polling observer, which works on cluster file systems (NFS, Lustre) that deliver no events for
writes made on other nodes. Events only wake the watcher up; what to import is decided by
looking at the folder, so a missed or duplicated event changes nothing.

An increment file is *complete*, and imported, when

- the run's completion (or failure) marker exists, or
- a later increment file exists (solvers write increments in order), or
- it is the newest file, it parses, and its header's ``elements`` count equals its rows (our
  engine's header), or
- it is the newest file, its size and modification time have not changed for ``settle``
  seconds, it parses, and it has at least the previous increment's row count (cdem2D files,
  which declare no count).

Imports go through the store (:mod:`cdem_post.importer`), so nothing is imported twice and a
later ``cdem-post import`` has nothing left to do. A file that changes after it was imported (a
writer restarted and rewrote it) is imported again, with the increments after it, and reported
as updated.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from dataclasses import dataclass, field

from cdem_post.errors import CdemInputError
from cdem_post.importer import import_run, open_store_for
from cdem_post.readers import reader_for
from cdem_post.readers.base import FrameInfo


@dataclass
class Imported:
    number: int
    rows: int
    displacement: float | None
    time: float | None
    updated: bool = False  # a file imported before, read again because it changed

    def line(self) -> str:
        what = "updated" if self.updated else "imported"
        extra = ""
        if self.displacement is not None:
            extra = f", displacement {self.displacement:.6g}"
        elif self.time is not None:
            extra = f", time {self.time:.6g} s"
        return f"increment {self.number} {what}: {self.rows} elements{extra}"


@dataclass
class Watcher:
    """Imports a folder's increments as they become complete (module docstring).

    Parameters
    ----------
    folder : run folder being written
    store : store file (default FOLDER/.cdem/run.cdemstore)
    poll : seconds between polls (polling observer); None: native events
    settle : seconds the newest file must stay unchanged before it counts as complete
    on_import : called with each :class:`Imported`
    after_scan : called as ``after_scan(run, index)`` after a scan that imported something, with the
        newest complete increment's index (e.g. :class:`cdem_post.render.figure.PreviewFile`, which
        keeps a PNG of it)
    """

    folder: str
    store: str | None = None
    poll: float | None = None
    settle: float = 0.5
    reader_options: dict = field(default_factory=dict)
    on_import: object = None
    after_scan: object = None
    _seen: dict = field(default_factory=dict)  # path -> (key, first time seen with that key)
    _imported: dict = field(default_factory=dict)  # (number) -> key imported

    def __post_init__(self):
        if not os.path.isdir(self.folder):
            raise CdemInputError("is not a folder (watch a run folder)", self.folder)
        self.reader = reader_for(self.folder, **self.reader_options)
        self.store_path = self.store or self.reader.default_store_path()
        st = open_store_for(self.reader, self.store_path)
        if st is not None:
            for e in st.entries:
                self._imported[e["number"]] = st.entry_key(e)
            st.close()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self.run = None

    # -- deciding what is complete -------------------------------------------------------------
    def complete_frames(self, frames: list[FrameInfo]) -> list[FrameInfo]:
        if not frames:
            return []
        if self.reader.is_complete():
            return frames
        done = frames[:-1]
        last = frames[-1]
        if self._imported.get(last.number) == last.key:
            return frames
        now = time.monotonic()
        seen = self._seen.get(last.path)
        if seen is None or seen[0] != last.key:
            self._seen[last.path] = (last.key, now)
            seen = self._seen[last.path]
        try:
            raw = self.reader.read(last)
        except CdemInputError:
            return done
        if "declared_elements" in raw.meta:
            return frames  # the header's element count matched the rows: complete
        if now - seen[1] < self.settle:
            return done
        if done:
            prev_rows = self._rows_of(done[-1])
            if prev_rows is not None and raw.values.shape[0] < prev_rows:
                return done  # fewer rows than before: still being written
        return frames

    def _rows_of(self, frame: FrameInfo) -> int | None:
        if self.run is not None:
            for i, f in enumerate(self.run.frames):
                if f.key == frame.key:
                    return self.run.rows(i)
        return None

    # -- one scan ------------------------------------------------------------------------------
    def scan(self) -> list[Imported]:
        """Import whatever is complete now; returns what was imported."""
        frames = self.reader.frames()
        ready = self.complete_frames(frames)
        if not ready:
            return []
        res = import_run(self.folder, store=self.store_path, frames=ready, complete_only=True, progress=False,
                         reader=self.reader)
        self.run = res.run
        out = []
        for i, f in enumerate(res.run.frames[: len(ready)]):
            before = self._imported.get(f.number)
            if before == f.key:
                continue
            inc = res.run[i]
            item = Imported(f.number, len(inc), inc.displacement, inc.time, updated=before is not None)
            self._imported[f.number] = f.key
            out.append(item)
            if self.on_import is not None:
                self.on_import(item)
        if out and self.after_scan is not None:
            self.after_scan(res.run, len(ready) - 1)
        return out

    # -- the loop ------------------------------------------------------------------------------
    def watch(self, until_complete: bool = False, timeout: float | None = None) -> int:
        """Scan on every file event (or poll) until stopped, the run completes, or ``timeout`` s.

        Returns the number of increments imported.
        """
        from watchdog.events import FileSystemEventHandler
        from watchdog.observers import Observer
        from watchdog.observers.polling import PollingObserver

        wake = self._wake

        class Handler(FileSystemEventHandler):
            def on_any_event(self, event):
                wake.set()

        observer = PollingObserver(timeout=self.poll) if self.poll else Observer()
        observer.schedule(Handler(), self.folder, recursive=False)
        observer.start()
        count = 0
        start = time.monotonic()
        try:
            while not self._stop.is_set():
                count += len(self.scan())
                if until_complete and self.reader.is_complete() and self._all_imported():
                    break
                if timeout is not None and time.monotonic() - start > timeout:
                    break
                # wake on an event, and re-check a settling newest file soon after
                wake.wait(timeout=min(self.poll or 1.0, self.settle) if self._seen else (self.poll or 1.0))
                wake.clear()
        finally:
            observer.stop()
            observer.join(timeout=5)
        return count

    def _all_imported(self) -> bool:
        frames = self.reader.frames()
        return all(self._imported.get(f.number) == f.key for f in frames)

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()


def has_display() -> bool:
    """True when a window can be shown (a GUI backend and a display)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
