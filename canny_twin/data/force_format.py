"""The force dataset format ``canny-force-v1`` (thesis Table 3.1 sets) and its verified reader.

One HDF5 file per set, ``<set>.h5``, with the datasets of :data:`FIELDS` (N frames at 50 Hz, in
the F/T sensor frame unless noted) and the manifest ``<set>.json`` beside it (seed,
configuration, versions, sha256 and size of the file). The generator is
:mod:`canny_twin.data.force_data`, which documents every field; this module holds only what a
reader needs, so the learners can read sets without importing the generator (and the scenes and
environments it drives).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from canny_twin.data.manifests import read_manifest
from canny_twin.provenance import sha256

FORMAT = "canny-force-v1"

# name -> (shape after N, dtype) of every dataset of the format
FIELDS: dict[str, tuple[tuple[int, ...], str]] = {
    "ft": ((6,), "float32"),
    "imu": ((6,), "float32"),
    "wrench": ((6,), "float32"),
    "contact": ((), "uint8"),
    "impact_point": ((3,), "float32"),
    "twist": ((3,), "float32"),
    "command": ((3,), "float32"),
    "episode": ((), "int32"),
}


# --- reading -------------------------------------------------------------------------------------
@dataclass
class ForceDataset:
    """One force dataset in memory: the arrays of the format and the file's attributes."""

    ft: np.ndarray
    imu: np.ndarray
    wrench: np.ndarray
    contact: np.ndarray
    impact_point: np.ndarray
    twist: np.ndarray
    command: np.ndarray
    episode: np.ndarray
    attrs: dict[str, Any]
    manifest: dict[str, Any] | None = None

    @property
    def frames(self) -> int:
        """Number of 50 Hz frames."""
        return len(self.ft)

    def episode_slices(self) -> list[slice]:
        """The rows of each continuous recording, in order."""
        if not len(self.episode):
            return []
        starts = np.flatnonzero(np.diff(self.episode)) + 1
        bounds = [0, *starts.tolist(), len(self.episode)]
        return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]


def manifest_path(path: str | os.PathLike) -> Path:
    """The manifest next to a dataset file: ``<set>.json``."""
    return Path(path).with_suffix(".json")


def load(path: str | os.PathLike, *, verify: bool = True) -> ForceDataset:
    """Read and validate a force dataset.

    Raises ``FileNotFoundError`` naming the missing file (the ``.h5``, or with ``verify`` its
    manifest), and ``ValueError`` saying what is wrong for a truncated or corrupt file, a wrong
    format, a missing or mis-shaped dataset, or (``verify``) a size or checksum that differs
    from the manifest.
    """
    import h5py

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"force dataset {path} does not exist")
    manifest = None
    if verify:
        hint = "an interrupted generation writes the manifest last: regenerate the set, or "
        hint += "load(..., verify=False)"
        manifest = read_manifest(manifest_path(path), path, hint=hint, missing=FileNotFoundError)
        size = path.stat().st_size
        if size != manifest.get("bytes"):
            raise ValueError(
                f"{path} is {size} bytes but its manifest says {manifest.get('bytes')}: the file "
                "is truncated or was changed after generation"
            )
    try:
        f = h5py.File(path, "r")
    except OSError as err:
        raise ValueError(
            f"{path} is not a readable HDF5 file (truncated or corrupt): {err}"
        ) from err
    with f:
        attrs = {k: _plain(v) for k, v in f.attrs.items()}
        if attrs.get("format") != FORMAT:
            raise ValueError(f"{path} has format {attrs.get('format')!r}, expected {FORMAT!r}")
        n = attrs.get("frames")
        arrays: dict[str, np.ndarray] = {}
        for name, (shape, dtype) in FIELDS.items():
            if name not in f:
                raise ValueError(f"{path} lacks the dataset {name!r}")
            ds = f[name]
            if ds.shape != (n, *shape) or ds.dtype != np.dtype(dtype):
                raise ValueError(
                    f"{path}: dataset {name!r} is {ds.dtype}{ds.shape}, expected "
                    f"{dtype}{(n, *shape)} for {n} frames"
                )
            try:
                arrays[name] = ds[()]
            except OSError as err:
                raise ValueError(
                    f"{path}: dataset {name!r} cannot be read (corrupt): {err}"
                ) from err
    if manifest is not None:
        digest = sha256(path)
        if digest != manifest.get("sha256"):
            raise ValueError(
                f"{path}: sha256 {digest} does not match its manifest ({manifest.get('sha256')}): "
                "the file is corrupt or was changed after generation"
            )
    return ForceDataset(**arrays, attrs=attrs, manifest=manifest)


def _plain(value: Any) -> Any:
    """An HDF5 attribute as a plain Python value."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value
