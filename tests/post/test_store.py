"""The store: reopen equals parse, incremental re-import, crash safety."""

from __future__ import annotations

import os

import numpy as np
import pytest

import cdem_post
from cdem_post import importer, store as store_mod
from cdem_post.errors import CdemInputError
from cdem_post.shared import runfolder
from tests.conftest import make_elements, write_run


def test_reimport_of_unchanged_folder_parses_nothing(small_run):
    folder, _ = small_run
    first = cdem_post.import_run(folder, progress=False)
    assert (first.parsed, first.reused) == (3, 0)
    again = cdem_post.import_run(folder, progress=False)
    assert (again.parsed, again.reused) == (0, 3)


def test_grown_folder_parses_only_new_increments(tmp_path, monkeypatch):
    folder = tmp_path / "run"
    write_run(folder, counts=(20, 20, 20))
    cdem_post.import_run(folder, progress=False)
    cols = make_elements(25, seed=9)
    runfolder.write_increment(folder, 3, 300, 7.5, 30.0, cols)
    runfolder.write_increment(folder, 4, 400, 10.0, 40.0, cols)
    parsed_files = []
    real = importer._read_stable

    def spy(reader, frame):
        parsed_files.append(os.path.basename(frame.path))
        return real(reader, frame)

    monkeypatch.setattr(importer, "_read_stable", spy)
    res = cdem_post.import_run(folder, progress=False)
    assert parsed_files == ["modelresults3.txt", "modelresults4.txt"]
    assert (res.parsed, res.reused) == (2, 3)
    run = cdem_post.open(folder)
    assert run.stored == 5
    np.testing.assert_array_equal(run[4].x, cols["x"])


def test_rewritten_file_is_parsed_again(tmp_path):
    folder = tmp_path / "run"
    write_run(folder, counts=(20, 20, 20))
    cdem_post.import_run(folder, progress=False)
    cols = make_elements(20, seed=11)
    path = runfolder.write_increment(folder, 2, 200, 5.0, 20.0, cols)
    os.utime(path, ns=(1, 1))  # a different mtime even on coarse clocks
    run = cdem_post.open(folder)
    assert run.stored == 2  # the store no longer vouches for increment 2
    np.testing.assert_array_equal(run[2].x, cols["x"])
    res = cdem_post.import_run(folder, progress=False)
    assert res.parsed == 1
    np.testing.assert_array_equal(cdem_post.open(folder)[2].x, cols["x"])


def test_store_opens_in_place_of_parsing(small_run, monkeypatch):
    folder, cols = small_run
    cdem_post.import_run(folder, progress=False)
    run = cdem_post.open(folder)

    def boom(*a, **k):
        raise AssertionError("parsed a stored increment")

    monkeypatch.setattr(run.reader, "read", boom)
    for inc, c in zip(run, cols):
        np.testing.assert_array_equal(inc.x, c["x"])
    assert run.stored == len(run)


def test_interrupted_append_leaves_previous_store_valid(tmp_path, monkeypatch):
    folder = tmp_path / "run"
    write_run(folder, counts=(20, 20))
    res = cdem_post.import_run(folder, progress=False)
    before = [np.array(inc.values) for inc in res.run]
    runfolder.write_increment(folder, 2, 200, 5.0, 20.0, make_elements(20, seed=2))

    def killed(*a, **k):
        raise KeyboardInterrupt  # dies after data + index are written, before the superblock

    size = os.path.getsize(res.store_path)
    monkeypatch.setattr(store_mod, "_superblock", killed)
    with pytest.raises(KeyboardInterrupt):
        cdem_post.import_run(folder, progress=False)
    monkeypatch.undo()
    assert os.path.getsize(res.store_path) == size  # what was written after the last commit is dropped
    st = store_mod.Store.open(res.store_path)
    assert len(st.entries) == 2
    for i, v in enumerate(before):
        np.testing.assert_array_equal(st.array(i), v)
    again = cdem_post.import_run(folder, progress=False)
    assert again.parsed == 1 and len(again.run) == 3


def test_bad_file_midway_keeps_finished_batches(tmp_path, monkeypatch):
    folder = tmp_path / "run"
    write_run(folder, counts=(20, 20, 20, 20))
    (folder / "modelresults2.txt").write_text("1 2 0.1 1\nbroken\n")
    monkeypatch.setattr(importer, "BATCH_BYTES", 1)
    with pytest.raises(CdemInputError, match="modelresults2.txt"):
        cdem_post.import_run(folder, progress=False)
    st = store_mod.Store.open(folder / ".cdem" / "run.cdemstore")
    assert [e["number"] for e in st.entries] == [0, 1]


def test_half_written_last_file_is_left_for_later(tmp_path):
    folder = tmp_path / "run"
    write_run(folder, counts=(20, 20))
    (folder / "modelresults2.txt").write_text("# increment 2 step 1 time 1 displacement 1 elements 20\n1 2 0.1 1\n3 4")
    res = cdem_post.import_run(folder, progress=False)
    assert res.parsed == 2 and "modelresults2.txt not imported yet" in res.pending
    runfolder.write_complete(folder)
    with pytest.raises(CdemInputError):  # a finished run has no excuse for a broken file
        cdem_post.import_run(folder, progress=False)


def test_damaged_store_is_refused_and_ignored(small_run):
    folder, _ = small_run
    res = cdem_post.import_run(folder, progress=False)
    with open(res.store_path, "r+b") as fh:
        fh.seek(20)
        fh.write(b"\xff\xff\xff")
    with pytest.raises(CdemInputError, match="damaged"):
        store_mod.Store.open(res.store_path)
    run = cdem_post.open(folder)
    assert run.stored == 0 and len(run) == 3
    assert cdem_post.import_run(folder, progress=False).parsed == 3


def test_store_made_with_other_options_is_not_used(tmp_path):
    folder = tmp_path / "run"
    write_run(folder, counts=(10,))
    cdem_post.import_run(folder, progress=False)
    run = cdem_post.open(folder, columns="x,y,radius,layer")
    assert run.stored == 0


def test_compaction_when_mostly_dead_space(tmp_path):
    folder = tmp_path / "run"
    write_run(folder, counts=(3000, 3000))
    res = cdem_post.import_run(folder, progress=False)
    size0 = os.path.getsize(res.store_path)
    increment = 3000 * 4 * 8  # a rewritten increment 1: every column new
    for k in range(6):
        path = runfolder.write_increment(folder, 1, 1, 1.0, 1.0, make_elements(3000, seed=20 + k))
        os.utime(path, ns=(10 + k, 10 + k))
        cdem_post.import_run(folder, progress=False)
    appended_only = size0 + 6 * increment  # what the file would be without compaction
    st = store_mod.Store.open(res.store_path)
    assert os.path.getsize(res.store_path) <= 2 * st.live_bytes() + increment + (64 << 10) < appended_only
    np.testing.assert_array_equal(cdem_post.open(folder)[1].x, make_elements(3000, seed=25)["x"])


def test_unchanged_columns_are_stored_once(tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    cols = make_elements(5000, seed=1)
    xs = []
    for k in range(10):  # positions move, radius and layer stay
        cols = dict(cols, x=np.round(cols["x"] + 1.0, 6))
        xs.append(cols["x"])
        runfolder.write_increment(folder, k, k, float(k), float(k), cols)
    res = cdem_post.import_run(folder, progress=False)
    st = store_mod.Store.open(res.store_path)
    blocks = {name: {e["blocks"][j] for e in st.entries} for j, name in enumerate(st.entries[0]["columns"])}
    assert len(blocks["x"]) == 10 and len(blocks["radius"]) == 1 and len(blocks["layer"]) == 1
    assert os.path.getsize(res.store_path) < (10 * 2 + 2) * 5000 * 8 * 1.05
    # values exact, from every increment
    for k, inc in enumerate(res.run):
        np.testing.assert_array_equal(inc.radius, cols["radius"])
        np.testing.assert_array_equal(inc.x, xs[k])
    # an eroded element (radius 0) starts a new radius block
    cols["radius"] = cols["radius"].copy()
    cols["radius"][7] = 0.0
    runfolder.write_increment(folder, 10, 10, 10.0, 10.0, cols)
    res = cdem_post.import_run(folder, progress=False)
    st = store_mod.Store.open(res.store_path)
    assert st.entries[10]["blocks"][2] != st.entries[9]["blocks"][2]
    assert res.run[10].radius[7] == 0.0 and not res.run[10].present[7] and res.run[9].present[7]


def test_concurrent_imports_keep_the_store_valid(tmp_path):
    import threading

    folder = tmp_path / "run"
    write_run(folder, counts=(500,) * 6)
    errors = []

    def work():
        try:
            cdem_post.import_run(folder, progress=False)
        except Exception as exc:  # pragma: no cover - the assertion below reports it
            errors.append(exc)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    st = store_mod.Store.open(folder / ".cdem" / "run.cdemstore")
    direct = cdem_post.open(folder, use_store=False)
    assert len(st.entries) == len(direct)
    for i, inc in enumerate(direct):
        np.testing.assert_array_equal(st.array(i), inc.values)
