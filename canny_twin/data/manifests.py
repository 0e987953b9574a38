"""Reading a dataset's JSON manifest: the one place that says what a missing or unreadable
manifest means (the generator writes it last, so its absence marks an incomplete dataset)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def read_manifest(
    mpath: Path, data: Path, *, hint: str, missing: type[Exception] = ValueError
) -> dict[str, Any]:
    """The manifest ``mpath`` of the dataset file ``data`` as a dict. A missing manifest raises
    ``missing`` (the dataset is incomplete, ``hint`` says what to do), an unreadable one
    ValueError."""
    if not mpath.is_file():
        raise missing(
            f"manifest {mpath} of {data} does not exist: the dataset is incomplete ({hint})"
        )
    try:
        manifest = json.loads(mpath.read_text())
    except (OSError, ValueError) as err:
        raise ValueError(f"manifest {mpath} is truncated or not valid JSON: {err}") from err
    if not isinstance(manifest, dict):
        raise ValueError(f"manifest {mpath} is not a JSON object")
    return manifest
