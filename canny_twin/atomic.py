"""Atomic file writes: a reader sees the old file or the whole new one, never a part.

Every file the package writes (datasets, manifests, results, reports, shipped models) goes
through :func:`atomic_path`: the content is written to a temporary file with a unique name in
the target's folder and renamed onto the target when complete (``os.replace`` is atomic on one
file system). Unique names keep two writers of one folder from writing into each other's
temporary file; a failed write removes its temporary file and leaves the target untouched.
"""

from __future__ import annotations

import fcntl
import json
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

#: Mode of written files (mkstemp creates 0600; results and datasets are for every user).
FILE_MODE = 0o644
#: The lock file a writer of a folder holds (:func:`folder_lock`).
LOCK_NAME = ".canny-twin.lock"


class FolderLocked(RuntimeError):
    """Another process is writing the folder."""


@contextmanager
def folder_lock(folder: str | os.PathLike) -> Iterator[Path]:
    """Hold the folder's writer lock for the block: one writer per output folder. A second
    writer stops at once with :class:`FolderLocked` naming the folder and the holder's pid
    (the lock is an ``flock``: it ends with the process, so a killed run leaves none behind).
    Temporary files of earlier, interrupted writers are removed once the lock is held."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT, FILE_MODE)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            raise FolderLocked(
                f"{folder} is being written by another process (pid {holder}); wait for it to "
                "finish or stop it, then run again (finished parts are kept)"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        remove_temporaries(folder)
        yield folder
    finally:
        os.close(fd)  # releases the lock


def remove_temporaries(folder: Path) -> list[Path]:
    """Remove what interrupted writers left in ``folder`` (its direct children): the unique
    temporaries of :func:`atomic_path` and ``<name>.tmp`` files. Call it holding the lock."""
    stale = [p for p in folder.glob("*.tmp") if p.is_file()]
    stale += [p for p in folder.glob(".*.tmp") if p.is_file()]
    for p in stale:
        p.unlink(missing_ok=True)
    return stale


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A fresh temporary path beside ``path``: write it in the block; on success it is renamed
    onto ``path``, on an exception it is removed and ``path`` is left as it was."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_json(path: str | os.PathLike, obj: Any, *, sort_keys: bool = True) -> None:
    """Write ``obj`` as indented JSON with a final newline to ``path`` atomically."""
    write_text(path, json.dumps(obj, indent=2, sort_keys=sort_keys) + "\n")
