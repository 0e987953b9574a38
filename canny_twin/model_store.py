"""Where the shipped models live and how a file is checked against its manifest.

A base utility (it imports only ``provenance``), so that every layer can read a shipped model:
the environments load the TDNN's numpy runtime (``canny_twin.robot.perception``) through it
without importing the data layer, which adds publishing (:mod:`canny_twin.data.shipped`). The
manifest format is described there.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from canny_twin.provenance import REPO, sha256


def _models_dir() -> Path:
    """``models/`` of the checkout; in an installed wheel, the copy packaged as
    ``canny_twin.models`` (pyproject's package data)."""
    checkout = REPO / "models"
    return checkout if checkout.is_dir() else Path(__file__).resolve().parent / "models"


MODELS_DIR = _models_dir()


class ShippedModelError(ValueError):
    """A shipped model is missing, or its file does not match its manifest."""


MANIFEST_SUFFIX = ".manifest.json"


def manifest_path(name: str, root: Path = MODELS_DIR) -> Path:
    return Path(root) / f"{name}{MANIFEST_SUFFIX}"


def manifest(name: str, root: Path = MODELS_DIR) -> dict[str, Any]:
    """The manifest of model ``name``; ShippedModelError when it is missing or unreadable."""
    path = manifest_path(name, root)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ShippedModelError(
            f"no shipped model {name!r}: {path} is missing (available: {names(root) or 'none'})"
        ) from None
    except (OSError, json.JSONDecodeError) as err:
        raise ShippedModelError(f"manifest {path} is unreadable: {err}") from err
    for key in ("file", "sha256", "kind", "command"):
        if key not in data:
            raise ShippedModelError(f"manifest {path} lacks {key!r}")
    return data


def names(root: Path = MODELS_DIR) -> list[str]:
    """Names of the shipped models (one per manifest)."""
    return sorted(
        p.name.removesuffix(MANIFEST_SUFFIX) for p in Path(root).glob(f"*{MANIFEST_SUFFIX}")
    )


def verified_file(name: str, root: Path = MODELS_DIR) -> Path:
    """The model file of ``name`` after checking its size and SHA-256 against the manifest."""
    info = manifest(name, root)
    path = Path(root) / info["file"]
    if not path.is_file():
        raise ShippedModelError(f"shipped model {name!r}: {path} is missing")
    if "bytes" in info and path.stat().st_size != info["bytes"]:
        raise ShippedModelError(
            f"shipped model {name!r}: {path} has {path.stat().st_size} bytes, its manifest "
            f"says {info['bytes']} (truncated or replaced; retrain with: {info['command']})"
        )
    digest = sha256(path)
    if digest != info["sha256"]:
        raise ShippedModelError(
            f"shipped model {name!r}: {path} has sha256 {digest[:12]}..., its manifest says "
            f"{info['sha256'][:12]}... (edited or corrupt; retrain with: {info['command']})"
        )
    return path
