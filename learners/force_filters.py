"""One streaming interface for the force filters of thesis Sec. 3.4-3.5; the unfiltered baseline.

Every filter turns the robot's own 50 Hz sensor samples into an estimate of the external wrench
on the shell and the probability that a push is present:

* ``update(ft (6,), imu (6,)) -> (wrench (6,), p_contact)`` consumes one sample, as on the robot;
* ``reset()`` forgets the past (a new continuous segment begins);
* ``filter_sequence(ft (N, 6), imu (N, 6), episode (N,)) -> (wrench (N, 6), p (N,))`` is the
  same filter over a recorded log, resetting wherever ``episode`` changes. The concrete filters
  vectorize it; tests assert it equals a loop of ``update`` calls.

``delay`` is the filter's group delay in samples: the lowpass baseline is delayed by M/2 samples,
and the evaluation compensates it by comparing the output at k + delay with the truth at k
(Sec. 3.5.2, :func:`advance`). The model-based and learned filters have ``delay == 0``.

Conventions follow the dataset (``canny_twin.data.force_format``): ``ft`` is the tared F/T reading
in the sensor frame (F_x, F_y, F_z in N, tau_x, tau_y, tau_z in N m), ``imu`` the base IMU (specific
force in m/s^2, reading +g on z at rest, then angular rate in rad/s), the target is the
ground-truth external wrench in the sensor frame. :func:`read_force_set` reads one HDF5 set
through the format's verified reader (``canny_twin.data.force_format.load``), or, asked to,
a file of another tool with h5py.
"""

from __future__ import annotations

import abc
from collections.abc import Iterator
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from canny_twin.data.force_format import load, manifest_path
from canny_twin.robot.perception import RAW_CONTACT_FORCE
from canny_twin.robot.sensors import ExternalForceEstimator

__all__ = [
    "CONTACT_FORCE_THRESHOLD",
    "FORCE_SETS",
    "ForceFilter",
    "ForceSet",
    "StreamingForceFilter",
    "Unfiltered",
    "advance",
    "episode_bounds",
    "read_force_set",
    "threshold_contact",
]

FloatArray = NDArray[np.float64]

# Force magnitude above which the filters without a classifier report a contact (p = 1): the
# robot's raw-reading perception's (the thesis evaluates impact points only above 5 N, Sec. 3.5.3).
CONTACT_FORCE_THRESHOLD = RAW_CONTACT_FORCE

# The sets of thesis Table 3.1, one HDF5 file each.
FORCE_SETS = (
    "vinyl_motion_train",
    "vinyl_motion_val",
    "vinyl_motion_test",
    "vinyl_rest_test",
    "stone_motion_test",
    "carpet_motion_test",
)


@runtime_checkable
class ForceFilter(ExternalForceEstimator, Protocol):
    """What every force filter offers (structural type: any object with these members fits):
    the streaming ``update``/``reset`` of the robot layer's estimator, and a name, a delay and
    the batch form."""

    name: str
    delay: int

    def filter_sequence(
        self, ft: FloatArray, imu: FloatArray, episode: NDArray[np.integer] | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """The filter over a log: (wrench (N, 6), p (N,)), reset at every episode boundary."""
        ...


def episode_bounds(episode: NDArray[np.integer] | None, n: int) -> Iterator[tuple[int, int]]:
    """(start, stop) of each run of equal ``episode`` values; one run when ``episode`` is None."""
    if episode is None or n == 0:
        if n:
            yield 0, n
        return
    ep = np.asarray(episode)
    if ep.shape != (n,):
        raise ValueError(f"episode must have shape ({n},), got {ep.shape}")
    cuts = np.flatnonzero(ep[1:] != ep[:-1]) + 1
    edges = np.concatenate([[0], cuts, [n]])
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        yield int(a), int(b)


def threshold_contact(wrench: FloatArray, threshold: float = CONTACT_FORCE_THRESHOLD) -> FloatArray:
    """p_contact of a filter without a classifier: 1 where |F| >= threshold, else 0."""
    w = np.asarray(wrench, dtype=float)
    return (np.linalg.norm(w[..., :3], axis=-1) >= threshold).astype(float)


def advance(
    values: np.ndarray, delay: int, episode: NDArray[np.integer] | None = None
) -> np.ndarray:
    """Delay compensation of Sec. 3.5.2: ``out[k] = values[k + delay]`` within each episode.

    The last ``delay`` frames of an episode have no later output; they hold the episode's last
    value, so every frame keeps a prediction and all methods are scored on the same frames.
    """
    values = np.asarray(values)
    if delay < 0:
        raise ValueError(f"delay must be >= 0, got {delay}")
    if delay == 0:
        return values.copy()
    out = np.empty_like(values)
    for a, b in episode_bounds(episode, len(values)):
        idx = np.minimum(np.arange(a, b) + delay, b - 1)
        out[a:b] = values[idx]
    return out


def _check_inputs(ft: np.ndarray, imu: np.ndarray) -> tuple[FloatArray, FloatArray]:
    ft = np.asarray(ft, dtype=float)
    imu = np.asarray(imu, dtype=float)
    if ft.ndim != 2 or ft.shape[1] != 6 or imu.shape != ft.shape:
        raise ValueError(f"expected ft and imu of shape (N, 6), got {ft.shape}, {imu.shape}")
    return ft, imu


class StreamingForceFilter(abc.ABC):
    """Base class: a streaming filter gets ``filter_sequence`` as a loop of ``update`` calls.

    Subclasses implement ``update`` and ``reset`` and may override ``_filter_episode`` with a
    vectorized version of the same computation.
    """

    name: str = "filter"
    delay: int = 0

    @abc.abstractmethod
    def update(self, ft: FloatArray, imu: FloatArray) -> tuple[FloatArray, float]:
        """One 50 Hz sample in, (external wrench (6,), contact probability) out."""

    @abc.abstractmethod
    def reset(self) -> None:
        """Forget the past: the next sample starts a new continuous segment."""

    def _filter_episode(self, ft: FloatArray, imu: FloatArray) -> tuple[FloatArray, FloatArray]:
        """One continuous segment from a reset state (default: the streaming loop)."""
        self.reset()
        wrench = np.empty((len(ft), 6))
        p = np.empty(len(ft))
        for k in range(len(ft)):
            wrench[k], p[k] = self.update(ft[k], imu[k])
        return wrench, p

    def filter_sequence(
        self, ft: FloatArray, imu: FloatArray, episode: NDArray[np.integer] | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """The filter over a log: (wrench (N, 6), p (N,)), reset at every episode boundary.

        The filter is left reset afterwards.
        """
        ft, imu = _check_inputs(ft, imu)
        wrench = np.zeros((len(ft), 6))
        p = np.zeros(len(ft))
        for a, b in episode_bounds(episode, len(ft)):
            wrench[a:b], p[a:b] = self._filter_episode(ft[a:b], imu[a:b])
        self.reset()
        return wrench, p


class Unfiltered(StreamingForceFilter):
    """The raw F/T reading taken as the external wrench (Table 3.3, "Unfiltered").

    ``p_contact`` is 1 where the measured |F| reaches ``threshold`` (N).
    """

    name = "unfiltered"

    def __init__(self, threshold: float = CONTACT_FORCE_THRESHOLD) -> None:
        self.threshold = float(threshold)

    def update(self, ft: FloatArray, imu: FloatArray) -> tuple[FloatArray, float]:
        w = np.array(ft, dtype=float)
        return w, float(np.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2) >= self.threshold)

    def reset(self) -> None:
        """Nothing to forget."""

    def _filter_episode(self, ft: FloatArray, imu: FloatArray) -> tuple[FloatArray, FloatArray]:
        return ft.copy(), threshold_contact(ft, self.threshold)


# --- Dataset adapter ---------------------------------------------------------------------------


@dataclass
class ForceSet:
    """One force data set (thesis Table 3.1) as arrays, 50 Hz frames, sensor frame."""

    ft: FloatArray
    """(N, 6) tared noisy F/T reading: F (N), tau (N m)."""
    imu: FloatArray
    """(N, 6) IMU: specific force (m/s^2, +g on z at rest), angular rate (rad/s)."""
    wrench: FloatArray
    """(N, 6) ground-truth external wrench."""
    contact: NDArray[np.bool_]
    """(N,) ground-truth contact flag."""
    impact_point: FloatArray
    """(N, 3) ground-truth impact point, NaN without contact."""
    episode: NDArray[np.int64]
    """(N,) id of the continuous segment each frame belongs to."""
    twist: FloatArray | None = None
    """(N, 3) robot twist (vx, vy, omega), when recorded."""
    command: FloatArray | None = None
    """(N, 3) commanded twist, when recorded."""
    name: str = ""

    def __len__(self) -> int:
        return len(self.ft)

    def subset(self, mask_or_slice: slice | NDArray[np.bool_]) -> ForceSet:
        """Frames selected by a slice or mask (episode ids keep their values)."""
        values = {}
        for f in fields(self):
            v = getattr(self, f.name)
            values[f.name] = v[mask_or_slice] if isinstance(v, np.ndarray) else v
        return ForceSet(**values)

    def concat(self, other: ForceSet) -> ForceSet:
        """This set's frames, then ``other``'s, whose episode ids move past this set's (an
        episode never spans the two); twist and command kept only where both sets have them."""
        values: dict = {"name": f"{self.name}+{other.name}"}
        for f in fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            if f.name == "name":
                continue
            if f.name == "episode":
                b = np.asarray(b) + (int(np.max(a)) + 1 if len(a) else 0)
            values[f.name] = None if a is None or b is None else np.concatenate([a, b])
        return ForceSet(**values)

    def first_episodes(self, frames: int) -> ForceSet:
        """The whole episodes from the start that together hold about ``frames`` frames."""
        stop = 0
        for _, b in episode_bounds(self.episode, len(self)):
            stop = b
            if b >= frames:
                break
        return self.subset(slice(0, stop))


_REQUIRED = ("ft", "imu", "wrench", "contact", "impact_point", "episode")


def _get(source: object, key: str) -> np.ndarray | None:
    """A field of a dataset object: attribute, mapping item or HDF5 dataset."""
    value = getattr(source, key, None)
    if value is None:
        try:
            value = source[key]  # type: ignore[index]
        except (KeyError, TypeError, IndexError, ValueError):
            return None
    return None if value is None else np.asarray(value)


def _to_force_set(source: object, name: str) -> ForceSet:
    arrays = {key: _get(source, key) for key in (*_REQUIRED, "twist", "command")}
    missing = [key for key in _REQUIRED if arrays[key] is None]
    if missing:
        raise ValueError(f"force set {name!r} lacks {missing}")
    n = len(arrays["ft"])
    for key, value in arrays.items():
        if value is not None and len(value) != n:
            raise ValueError(f"force set {name!r}: {key} has {len(value)} rows, ft has {n}")
    return ForceSet(
        ft=arrays["ft"].astype(float),
        imu=arrays["imu"].astype(float),
        wrench=arrays["wrench"].astype(float),
        contact=arrays["contact"].astype(bool),
        impact_point=arrays["impact_point"].astype(float),
        episode=arrays["episode"].astype(np.int64),
        twist=None if arrays["twist"] is None else arrays["twist"].astype(float),
        command=None if arrays["command"] is None else arrays["command"].astype(float),
        name=name,
    )


def read_force_set(path: str | Path, *, verified: bool = True) -> ForceSet:
    """Read one set ``<dir>/<set>.h5`` into a :class:`ForceSet`.

    The set is read through the format's verified reader
    (:func:`canny_twin.data.force_format.load`: its manifest, size, checksum and format are
    checked), so a file without its manifest (an interrupted or a stale generation) is refused.
    ``verified=False`` reads a file written by another tool from the documented HDF5 datasets,
    without a manifest.
    """
    path = Path(path)
    if verified:
        if not manifest_path(path).is_file():
            raise ValueError(
                f"force set {path} has no manifest ({manifest_path(path).name}): it is incomplete "
                "or left from an interrupted generation; regenerate it (canny-twin generate "
                "force), or pass verified=False for a file written by another tool"
            )
        return _to_force_set(load(path), path.stem)
    import h5py

    try:
        with h5py.File(path, "r") as h5:
            return _to_force_set(h5, path.stem)
    except OSError as err:
        raise ValueError(f"cannot read force set {path}: {err}") from err
