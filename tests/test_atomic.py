"""Atomic writes: a reader sees the old file or the whole new one, and a failed write leaves
neither a part nor a temporary file behind."""

from __future__ import annotations

import json
import stat

import pytest

from canny_twin.atomic import atomic_path, write_json


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path) -> None:
    target = tmp_path / "results.json"
    write_json(target, {"a": 1})
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text('{"a": 2, "trunc')
        raise RuntimeError("interrupted")
    assert json.loads(target.read_text()) == {"a": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.json"]


def test_two_writers_of_one_file_get_their_own_temporary_names(tmp_path) -> None:
    target = tmp_path / "nested" / "manifest.json"  # the folder is made
    with atomic_path(target) as first, atomic_path(target) as second:
        assert first != second and first.parent == second.parent == target.parent
        first.write_text("1")
        second.write_text("2")
    assert target.read_text() == "1"  # the outer block finished last
    assert stat.S_IMODE(target.stat().st_mode) == 0o644


def test_json_is_indented_sorted_and_ends_with_a_newline(tmp_path) -> None:
    target = tmp_path / "r.json"
    write_json(target, {"b": 1, "a": [1, 2]})
    assert target.read_text() == '{\n  "a": [\n    1,\n    2\n  ],\n  "b": 1\n}\n'


def test_one_writer_per_folder_and_leftovers_of_killed_writers_are_removed(tmp_path) -> None:
    import subprocess
    import sys

    from canny_twin.atomic import FolderLocked, folder_lock

    (tmp_path / "set.h5.tmp").write_bytes(b"partial")  # a killed writer's leftovers
    (tmp_path / ".set.h5.abc123.tmp").write_bytes(b"partial")
    (tmp_path / "set.h5").write_bytes(b"complete")
    holder = subprocess.Popen(  # another process holds the folder
        [sys.executable, "-c", "import sys, time; from canny_twin.atomic import folder_lock\n"
         f"with folder_lock({str(tmp_path)!r}):\n print('held', flush=True); time.sleep(30)"],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(FolderLocked, match=rf"pid {holder.pid}"), folder_lock(tmp_path):
            pass
    finally:
        holder.kill()
        holder.wait()
    with folder_lock(tmp_path):  # the holder died: its lock went with it
        names = sorted(p.name for p in tmp_path.iterdir())
    assert names == [".canny-twin.lock", "set.h5"]
