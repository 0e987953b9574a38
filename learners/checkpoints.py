"""Reading the learners' torch checkpoints: ``weights_only`` and errors that say what is wrong."""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import torch


def load_weights(path: str | Path, what: str) -> Any:
    """``torch.load(path, weights_only=True)`` on the CPU: no code in the file runs. A truncated
    or corrupt file and one holding foreign objects raise ``ValueError`` naming the file and
    ``what`` it should be (e.g. ``"collision-network"``)."""
    try:
        return torch.load(path, weights_only=True, map_location="cpu")
    except (RuntimeError, EOFError, zipfile.BadZipFile, OSError, ValueError) as err:
        raise ValueError(f"checkpoint {path} is corrupt or truncated: {err}") from err
    except Exception as err:  # pickle.UnpicklingError for foreign objects
        raise ValueError(f"checkpoint {path} is not a {what} checkpoint: {err}") from err
