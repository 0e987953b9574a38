"""Atomic file writes: a reader sees the old file or the whole new one, never a part.

Every file the package writes (datasets, manifests, results, reports, shipped models) goes
through :func:`atomic_path`: the content is written to a temporary file with a unique name in
the target's folder and renamed onto the target when complete (``os.replace`` is atomic on one
file system). Unique names keep two writers of one folder from writing into each other's
temporary file; a failed write removes its temporary file and leaves the target untouched.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

#: Mode of written files (mkstemp creates 0600; results and datasets are for every user).
FILE_MODE = 0o644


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
