"""Import: parse every increment once and keep them in the store (:mod:`cdem_post.store`).

Re-importing a grown folder parses only the increments the store does not hold yet; an
increment whose file changed (rewritten by its writer) is parsed again along with all after it.
The store is grown in batches, each crash-safe, so an interrupted import keeps what it finished.
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass

from cdem_post.shared.progress import progress as progress_report

from cdem_post.errors import CdemInputError
from cdem_post.readers import reader_for
from cdem_post.readers.base import FrameInfo, Reader, stat_frame
from cdem_post.run import Run
from cdem_post import store as _store

#: commit the store (index and superblock, flushed to disk) whenever this many bytes of new
#: increments were written since the last commit; once more at the end of the import
BATCH_BYTES = 256 << 20


@dataclass
class ImportResult:
    run: Run
    store_path: str
    parsed: int  # increments parsed by this import
    reused: int  # increments already current in the store
    pending: str | None  # why the last file was left for later, if it was


def _store_info(reader: Reader) -> dict:
    src_dir = reader.path if os.path.isdir(reader.path) else os.path.dirname(reader.path)
    return {"options": reader.store_options(), "source": reader.path, "source_dir": src_dir,
            "parameters": _jsonable(reader.parameters())}


def _jsonable(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, (str, int, float, bool)) or v is None:
            out[k] = v
        elif isinstance(v, (list, tuple)):
            out[k] = [x if isinstance(x, (str, int, float, bool)) else str(x) for x in v]
        else:
            out[k] = str(v)
    return out


def _read_stable(reader: Reader, frame: FrameInfo):
    """Parse a frame, re-reading when its file changed while we read it."""
    for _ in range(5):
        raw = reader.read(frame)
        try:
            now = stat_frame(frame.number, frame.path, frame.part)
        except FileNotFoundError:
            raise CdemInputError("disappeared while being read", frame.path) from None
        if now.key == frame.key:
            return raw, frame
        frame = now
    raise CdemInputError("keeps changing while being read; is a writer rewriting it?", frame.path)


def open_store_for(reader: Reader, spath: str) -> _store.Store | None:
    """The existing store at ``spath`` if it was made from this source with these options."""
    if not os.path.exists(spath):
        return None
    try:
        st = _store.Store.open(spath)
    except CdemInputError:
        return None
    if st.info.get("options") != reader.store_options() or st.info.get("source") != reader.path:
        return None
    return st


@contextlib.contextmanager
def store_lock(store_path: str):
    """Hold an exclusive lock on ``STORE.lock`` while growing a store, so that two importers (a
    watcher and a manual import) never append at once. A no-op where ``fcntl`` is missing."""
    try:
        import fcntl
    except ImportError:  # Windows: no advisory locks; single importers are the norm there
        yield
        return
    os.makedirs(os.path.dirname(os.path.abspath(store_path)), exist_ok=True)
    with open(store_path + ".lock", "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def import_run(path, *, store: str | os.PathLike | None = None, progress: bool | None = None,
               frames: list[FrameInfo] | None = None, complete_only: bool = False,
               reader: Reader | None = None, identity: str = "strict", **reader_options) -> ImportResult:
    """Parse new increments of ``path`` into its store; returns the opened run.

    Parameters
    ----------
    path : path-like
        A run folder or a displacement table.
    store : path-like, optional
        Store file (default ``PATH/.cdem/run.cdemstore``).
    progress : bool, optional
        Show a progress bar (default: when stderr is a terminal).
    frames : list of FrameInfo, optional
        Import only up to these frames (the watcher passes the ones it judged complete).
    identity : {"strict", "match"}
        Identity mode of the returned run (:mod:`cdem_post.run`).
    complete_only : bool
        Leave a last file that does not parse for later when the run is still going.
    reader_options
        ``pattern``, ``columns``, ``layout``, ``frame``, ``format``; see :func:`cdem_post.open`.
    """
    if reader is None:
        reader = reader_for(path, **reader_options)
    spath = os.fspath(store) if store is not None else reader.default_store_path()
    with store_lock(spath):
        return _import_locked(reader, spath, frames, complete_only, progress, identity)


def _import_locked(reader: Reader, spath: str, frames, complete_only: bool, progress, identity: str) -> ImportResult:
    if frames is None:
        frames = reader.frames()
    st = open_store_for(reader, spath)
    keep = st.current_prefix(frames) if st is not None else 0
    info = _store_info(reader)
    if not frames:
        pat = getattr(reader, "pattern", None)
        raise CdemInputError("holds no increment files" + (f" matching {pat!r}" if pat else "")
                             + "; give the file-name pattern with --pattern", reader.path)
    todo = frames[keep:]
    reused = keep
    pending = None
    parsed = 0
    writer: _store.StoreWriter | None = None
    written = 0  # bytes added since the last commit
    try:
        with progress_report(len(todo), "import", "increment", progress, leave=False) as bar:
            for pos, frame in enumerate(todo):
                try:
                    raw, frame = _read_stable(reader, frame)
                except CdemInputError as exc:
                    last = pos == len(todo) - 1
                    if last and (complete_only or not reader.is_complete()):
                        pending = f"{os.path.basename(frame.path)} not imported yet: {exc.reason}"
                        break
                    if writer is not None and writer.pending:
                        st = writer.commit(info)  # keep what was finished
                    raise
                if writer is None:
                    writer = _store.StoreWriter(spath, st, keep)
                writer.add(raw.values, {"number": frame.number, "file": os.path.basename(frame.path),
                                        "part": frame.part, "size": frame.size, "mtime_ns": frame.mtime_ns,
                                        "columns": list(raw.columns), "meta": raw.meta})
                written += raw.values.nbytes
                parsed += 1
                bar.update(1)
                if written >= BATCH_BYTES:
                    st = writer.commit(info)
                    written = 0
        if (writer is not None and writer.pending) or st is None or st.info != info:
            if writer is None:  # nothing new, but no store yet or other options: write the index
                writer = _store.StoreWriter(spath, st, keep)
            st = writer.commit(info)
    finally:
        if writer is not None:
            writer.close()
    run = Run(reader, st, identity=identity)  # the store as committed (its data is mapped on first use)
    return ImportResult(run=run, store_path=os.path.abspath(spath), parsed=parsed, reused=reused,
                        pending=pending)
