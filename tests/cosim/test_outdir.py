"""The output folder's mechanisms on their own: the lock, atomic files, paths kept inside."""

from __future__ import annotations

import json
import os
import socket

import pytest

from cosim.results.outdir import (
    LOCK_NAME,
    OutputDirError,
    RunLock,
    atomic_path,
    inside,
    mark_running,
    read_state,
    temp_name,
)


def test_a_held_lock_refuses_a_second_holder_naming_the_first(tmp_path):
    with RunLock(tmp_path):
        info = json.loads((tmp_path / LOCK_NAME).read_text())
        assert info["pid"] == os.getpid() and info["host"] == socket.gethostname()
        # flock locks belong to open file descriptions: a second open conflicts even here
        with pytest.raises(OutputDirError, match=f"in use by another run \\(pid {os.getpid()} on"):
            RunLock(tmp_path).acquire()
    assert not (tmp_path / LOCK_NAME).exists()
    with RunLock(tmp_path):  # released: free again
        pass


def test_a_lock_file_without_a_live_holder_is_stale_and_taken_over(tmp_path):
    (tmp_path / LOCK_NAME).write_text(json.dumps({"pid": 999999999, "host": "h"}))
    lock = RunLock(tmp_path).acquire()
    assert lock.stale == {"pid": 999999999, "host": "h"}
    assert json.loads((tmp_path / LOCK_NAME).read_text())["pid"] == os.getpid()
    lock.release()


def test_atomic_path_keeps_the_old_file_when_writing_fails(tmp_path):
    target = tmp_path / "r.csv"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        assert tmp == temp_name(target) and tmp.name == f".r.tmp-{os.getpid()}.csv"
        tmp.write_text("half")
        raise RuntimeError("disk on fire")
    assert target.read_text() == "old" and not temp_name(target).exists()
    with atomic_path(target) as tmp:
        tmp.write_text("new")
    assert target.read_text() == "new" and sorted(p.name for p in tmp_path.iterdir()) == ["r.csv"]


def test_inside_refuses_names_and_symlinks_that_leave_the_folder(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    assert inside(out, "a/b.csv") == out / "a" / "b.csv"
    for name in ("../x.csv", "/tmp/x.csv"):
        with pytest.raises(OutputDirError, match="outside the output folder"):
            inside(out, name)
    (out / "link").symlink_to(tmp_path)
    with pytest.raises(OutputDirError):
        inside(out, "link/x.csv")


def test_mark_running_removes_the_previous_files_and_stale_temporaries(tmp_path):
    for name in ("results.csv", "results.npz", "q.png", "keep.txt"):
        (tmp_path / name).write_text("x")
    (tmp_path / "summary.json").write_text(
        json.dumps({"status": "ok", "files": ["results.csv", "results.npz", "q.png", "../x"]})
    )
    (tmp_path / ".results.tmp-999999999.csv").write_text("half")
    mark_running(tmp_path)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["keep.txt", "summary.json"]
    assert read_state(tmp_path) == "killed"  # running, but nobody holds the lock
    with RunLock(tmp_path):
        assert read_state(tmp_path) == "running"
