"""The trained models the full runs produce, shipped in ``models/`` with a manifest each.

``models/<name>.<ext>`` is the model file (a weights-only torch checkpoint, or JSON parameters of
a classical filter) and ``models/<name>.manifest.json`` its manifest::

    {"name": ..., "file": "<name>.pt", "sha256": ..., "bytes": ...,
     "kind": "tdnn" | "collision_fcn" | "kalman" | "lowpass",
     "description": what it is, "command": the command that trained it, "commit": ...,
     "data": {"path": ..., "sha256": ..., ...} the dataset it was trained on,
     "versions": {...}, "cpu": {...}, "figures": {...} what it gave in that run,
     "created": ISO date}

:func:`verified_file` checks the file against its manifest before anything reads it, so a
truncated, edited or swapped model is refused with a message that names it; the torch loaders
then read it with ``weights_only=True``. :func:`publish` writes a model and its manifest
atomically (file first, manifest last: a manifest never names a file that is not complete).
"""

from __future__ import annotations

import datetime as _dt
import json
import shutil
from pathlib import Path
from typing import Any

from canny_twin.atomic import atomic_path, write_json
from canny_twin.model_store import (  # noqa: F401  (the store's names, re-exported)
    MANIFEST_SUFFIX,
    MODELS_DIR,
    ShippedModelError,
    manifest,
    manifest_path,
    names,
    verified_file,
)
from canny_twin.provenance import provenance, sha256


def load_json_model(name: str, root: Path = MODELS_DIR) -> dict[str, Any]:
    """Parameters of a JSON model (a classical filter), verified first."""
    return json.loads(verified_file(name, root).read_text())


def publish(
    name: str,
    source: Path,
    *,
    kind: str,
    description: str,
    command: str,
    data: dict[str, Any],
    figures: dict[str, Any],
    root: Path = MODELS_DIR,
    trained_with: dict[str, Any] | None = None,
) -> Path:
    """Copy ``source`` to ``<root>/<name><suffix>`` and write its manifest; returns the manifest
    path. The copy goes through a temporary name, and the manifest is written last.
    ``trained_with``: the provenance of the training run (default: this process's, right for a
    model published by the run that trained it)."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    target = root / f"{name}{Path(source).suffix}"
    with atomic_path(target) as tmp:
        shutil.copyfile(source, tmp)
    info = {
        "name": name,
        "file": target.name,
        "sha256": sha256(target),
        "bytes": target.stat().st_size,
        "kind": kind,
        "description": description,
        "command": command,
        "data": data,
        "figures": figures,
        "created": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        **(provenance() if trained_with is None else trained_with),
    }
    path = manifest_path(name, root)
    write_json(path, info)
    return path
