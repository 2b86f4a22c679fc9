"""The served runs: found in the given paths, kept imported, summarised for the page and the API.

A background thread looks at every PATH each ``poll`` seconds: a PATH that is a run folder is one run;
any other folder contributes the run folders inside it (a sweep's output), re-scanned so new runs
appear. Each run has a :class:`~cdem_post.watch.Watcher` — the same importer as ``cdem-post watch``
(complete increments only, the store kept current, nothing parsed twice) — and a summary row:
status (running / complete / failed / stopped, from the folder's markers), increments, elements and
displacement of the last one, increments per minute and an ETA when the run's parameters say how
many increments it will write. A folder that is not a run, or a malformed increment, becomes an
``error`` on that run's row and never stops the server.

Names are the folders' base names (with the parent's name in front when two are equal); the API
and the page refer to runs by name only, so nothing from a request reaches the file system.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import asdict, dataclass, field, replace

from cdem_post.errors import CdemInputError
from cdem_post.shared.runfolder import is_run_folder, run_folders, run_status


@dataclass
class RunRow:
    """What the page and ``GET /api/runs`` show of one run."""

    name: str
    path: str
    status: str = "running"  # running | complete | failed | stopped | error
    increments: int = 0
    elements_last: int = 0
    displacement_last: float | None = None
    increments_per_minute: float | None = None
    eta_s: float | None = None
    error: str | None = None
    version: int = 0  # grows whenever new increments were imported

    def as_json(self) -> dict:
        return asdict(self)


@dataclass
class Registry:
    """Runs under ``paths``, imported and summarised by a background thread (module docstring)."""

    paths: list[str]
    poll: float = 1.0
    settle: float = 0.5
    rows: dict[str, RunRow] = field(default_factory=dict)
    _watchers: dict = field(default_factory=dict)
    _lock: threading.Lock = field(default_factory=threading.Lock)
    _stop: threading.Event = field(default_factory=threading.Event)
    _thread: threading.Thread | None = None
    _listeners: list = field(default_factory=list)

    def __post_init__(self):
        self.paths = [os.path.abspath(os.fspath(p)) for p in self.paths]
        missing = [p for p in self.paths if not os.path.isdir(p)]
        if missing:
            raise CdemInputError("is not a folder (serve run folders, or folders of run folders)", missing[0])

    # -- finding runs ---------------------------------------------------------------------------
    def folders(self) -> list[str]:
        out = []
        for p in self.paths:
            out += run_folders(p) or [p]  # a folder with no runs shows as an error row
        return out

    @staticmethod
    def names_for(folders: list[str]) -> dict[str, str]:
        base = [os.path.basename(f.rstrip(os.sep)) or f for f in folders]
        out = {}
        for f, b in zip(folders, base):
            name = b if base.count(b) == 1 else f"{os.path.basename(os.path.dirname(f))}-{b}"
            out[name] = f
        return out

    # -- keeping them current -------------------------------------------------------------------
    def update(self) -> None:
        """One pass: find runs, import what is complete, refresh every row; drop the rows of folders
        no longer found (a run folder deleted, or an empty folder's error row once runs appear in it)."""
        current = self.names_for(self.folders())
        with self._lock:
            gone = [name for name in self.rows if name not in current]
            for name in gone:
                self._watchers.pop(self.rows.pop(name).path, None)
        if gone:
            self._notify()
        for name, folder in current.items():
            row = replace(self.rows[name]) if name in self.rows else RunRow(name=name, path=folder)
            try:
                self._refresh(row, folder)
                row.error = None
            except CdemInputError as exc:
                row.status, row.error = "error", str(exc)
            except Exception as exc:  # a bad folder must never stop the server
                row.status, row.error = "error", f"{type(exc).__name__}: {exc}"
            with self._lock:
                changed = name not in self.rows or self.rows[name].version != row.version or \
                    self.rows[name].status != row.status
                self.rows[name] = row
            if changed:
                self._notify()

    def _refresh(self, row: RunRow, folder: str) -> None:
        from cdem_post.watch import Watcher

        if not is_run_folder(folder):
            raise CdemInputError("is not a run folder (no modelresults*.txt, model_parameters.txt or runtime.txt)",
                                 folder)
        watcher = self._watchers.get(folder)
        if watcher is None:
            watcher = self._watchers[folder] = Watcher(folder, settle=self.settle)
        if watcher.scan():
            row.version += 1
        elif watcher.run is None and os.path.exists(watcher.store_path):  # nothing new: what the store holds
            from cdem_post.run import open_run

            watcher.run = open_run(folder, store=watcher.store_path)
            row.version += 1
        run = watcher.run
        row.status = run_status(folder)
        n = run.stored if run is not None and run.store is not None else 0
        self._check_pending(watcher, n)
        if run is None:  # no complete increment yet
            return
        row.increments = n
        if n:
            last = run[n - 1]
            row.elements_last = int(last.present.sum())
            row.displacement_last = last.displacement
        row.increments_per_minute, row.eta_s = self._rate(run, n, row.status)

    def _check_pending(self, watcher, imported: int) -> None:
        """An increment file the watcher leaves aside (it does not parse) is being written only while it
        changes: once it has been still for a while, its parse error is the run's error."""
        frames = watcher.reader.frames()
        if len(frames) <= imported:
            return
        first = frames[imported]
        if time.time() - first.mtime_ns / 1e9 < max(2.0, 4 * self.settle):
            return
        watcher.reader.read(first)  # raises CdemInputError naming the file and line

    @staticmethod
    def _rate(run, n: int, status: str) -> tuple[float | None, float | None]:
        """Increments per minute over the last ten increment files, and the time left to the total (a
        running run only)."""
        if n < 3 or status != "running":  # a finished run has no rate (copied folders have no meaningful mtimes)
            return None, None
        frames = run.frames[:n][-10:]
        times = []
        for f in frames:
            try:
                times.append(os.stat(f.path).st_mtime)
            except OSError:
                return None, None
        span = times[-1] - times[0]
        if span <= 0:
            return None, None
        per_min = 60.0 * (len(times) - 1) / span
        total = run.parameters.get("increments")
        eta = None
        if isinstance(total, (int, float)) and not isinstance(total, bool):
            eta = max(float(total) - n, 0.0) / per_min * 60.0
        return per_min, eta

    def subscribe(self, callback) -> None:
        """Call ``callback()`` (from the registry's thread) whenever a run gets new increments or a new
        status; a page session hands it to its document's next tick."""
        with self._lock:
            self._listeners.append(callback)

    def unsubscribe(self, callback) -> None:
        with self._lock:
            if callback in self._listeners:
                self._listeners.remove(callback)

    def _notify(self) -> None:
        with self._lock:
            listeners = list(self._listeners)
        for cb in listeners:
            try:
                cb()
            except Exception:  # a closed session must not stop the others
                self.unsubscribe(cb)

    def run_of(self, name: str):
        """The :class:`~cdem_post.run.Run` of a served run (its store), or None."""
        with self._lock:
            row = self.rows.get(name)
        if row is None:
            return None
        w = self._watchers.get(row.path)
        return None if w is None else w.run

    def snapshot(self) -> list[RunRow]:
        with self._lock:
            return [replace(r) for r in self.rows.values()]

    def row(self, name: str) -> RunRow | None:
        with self._lock:
            r = self.rows.get(name)
            return None if r is None else replace(r)

    # -- the thread -----------------------------------------------------------------------------
    def start(self) -> None:
        self.update()
        self._thread = threading.Thread(target=self._loop, name="cdem-serve-registry", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while not self._stop.wait(self.poll):
            self.update()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10)
