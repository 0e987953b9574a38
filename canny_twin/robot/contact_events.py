"""Contact events as the robot perceives them, one 50 Hz sample at a time (issue 17 item 2).

The robot layer's half of the contact-type classifier, so that an environment can tell a
collision from a push, a lean or nothing while it runs (the dataset,
:mod:`canny_twin.data.contact_types`, is made with the same rules and channels):

* the **channels** of an event's window (:data:`CHANNELS`): the perception's external wrench
  and p(push), the raw reading, the IMU, the base's measured twist and the estimate's impact
  point on the hexagonal shell (zeros and a 0 flag where there is none);
* the **onset rule** (:func:`onsets`, :class:`EventDetector`): an event starts at the first
  sample where the estimate's |F| exceeds :data:`ONSET_FORCE` or the raw |F| exceeds
  :data:`RAW_ONSET`, once the robot has been quiet for :data:`REFRACTORY`; its window holds
  :data:`WINDOW` samples, :data:`PRE` of them before the onset, so it is complete
  ``WINDOW - PRE`` samples (0.8 s) after the onset;
* :class:`ContactTypeRuntime`: the shipped contact-type network's forward pass in numpy (no
  torch in the environments, as for the TDNN), exported from its checkpoint by
  :func:`canny_twin.learners.contact_types.export_runtime`.
"""

from __future__ import annotations

import zipfile
from collections import deque
from pathlib import Path

import numpy as np

from canny_twin.robot import constants as C
from canny_twin.robot.geometry import impact_points_hexagon

CLASSES = ("nothing", "collision", "push", "lean")
WINDOW = 50  # 1 s at 50 Hz
PRE = 10  # samples before the onset
ONSET_FORCE = 5.0  # N on the estimate: the thesis' impact-point threshold (Sec. 3.5.3)
RAW_ONSET = 50.0  # N on the raw reading: chapter 4's collision threshold
REFRACTORY = 0.5  # s the robot stays quiet before the next event
CHANNELS = (
    *(f"est_{c}" for c in ("fx", "fy", "fz", "tx", "ty", "tz")),
    "p_push",
    *(f"raw_{c}" for c in ("fx", "fy", "fz", "tx", "ty", "tz")),
    *(f"imu_{c}" for c in ("ax", "ay", "az", "gx", "gy", "gz")),
    *(f"twist_{c}" for c in ("vx", "vy", "wz")),
    "impact_x",
    "impact_y",
    "impact_z",
    "impact_valid",
)
RUNTIME_FORMAT = "canny_twin.contact_types_runtime/1"


def channels(est, p, raw, imu, twist) -> np.ndarray:
    """The (N, len(CHANNELS)) log of N samples from their per-sample arrays (pure)."""
    est = np.atleast_2d(np.asarray(est, float))
    points, valid = impact_points_hexagon(est[:, :3], est[:, 3:])
    points = np.where(valid[:, None], points, 0.0)
    return np.column_stack(
        [
            est,
            np.reshape(p, -1),
            np.atleast_2d(raw),
            np.atleast_2d(imu),
            np.atleast_2d(twist),
            points,
            valid.astype(float),
        ]  # fmt: skip
    )


def active(est: np.ndarray, raw: np.ndarray) -> np.ndarray:
    """Per sample: the estimate's |F| above ONSET_FORCE or the raw |F| above RAW_ONSET."""
    est, raw = np.atleast_2d(est), np.atleast_2d(raw)
    return (np.linalg.norm(est[:, :3], axis=1) > ONSET_FORCE) | (
        np.linalg.norm(raw[:, :3], axis=1) > RAW_ONSET
    )


def onsets(
    est: np.ndarray,
    raw: np.ndarray,
    contact: np.ndarray | None = None,
    dt: float = 1.0 / C.CONTROL_HZ,
) -> list[int]:
    """Sample indices where an event starts (pure): a sample that is :func:`active` once the
    robot has been quiet for REFRACTORY since the previous event. ``contact``, the ground
    truth, also keeps it busy: the dataset's rule (a robot cannot know it; without it this is
    what :class:`EventDetector` finds)."""
    act = active(est, raw)
    busy = act if contact is None else act | np.asarray(contact, bool)
    quiet = round(REFRACTORY / dt)
    out, last_busy, armed = [], -(10**9), True
    for k in range(len(act)):
        if not armed and k - last_busy > quiet:
            armed = True
        if armed and act[k]:
            out.append(k)
            armed = False
        if busy[k]:
            last_busy = k
    return out


class EventDetector:
    """The onset rule and the event windows, streaming: :meth:`update` takes one channel row
    (:data:`CHANNELS`) per control step and returns the windows completed at that step, each
    as ``(onset step, window (WINDOW, len(CHANNELS)))``. Windows overlap where a new event
    starts before the last one's window is full, as in the dataset; at the start the first row
    stands in for the samples before it, and :meth:`flush` completes open windows with the last
    row (the dataset repeats an episode's edge rows the same way)."""

    def __init__(self, dt: float = 1.0 / C.CONTROL_HZ) -> None:
        self._quiet = round(REFRACTORY / dt)
        self.reset()

    def reset(self) -> None:
        self._history: deque[np.ndarray] = deque(maxlen=PRE)
        self._open: list[tuple[int, list[np.ndarray]]] = []
        self._step = -1
        self._last_busy = -(10**9)
        self._armed = True
        self._last: np.ndarray | None = None
        self.onset: int | None = None
        """The step of an event that started at the last :meth:`update`, else None."""

    @property
    def armed(self) -> bool:
        """Whether the next active sample starts an event: the shell has been quiet for
        REFRACTORY since the last one (an event lasts while it is not)."""
        return self._armed or self._step - self._last_busy > self._quiet

    def update(self, row: np.ndarray) -> list[tuple[int, np.ndarray]]:
        row = np.asarray(row, dtype=np.float64)
        if row.shape != (len(CHANNELS),) or not np.isfinite(row).all():
            raise ValueError(f"a row must be {len(CHANNELS)} finite channels, got {row.shape}")
        self._step += 1
        k = self._step
        if not self._history:
            self._history.extend([row] * PRE)  # the edge row stands in before the start
        hot = bool(active(row[:6], row[7:13])[0])
        if not self._armed and k - self._last_busy > self._quiet:
            self._armed = True
        self.onset = None
        if self._armed and hot:
            self._open.append((k, list(self._history)))
            self._armed = False
            self.onset = k
        if hot:
            self._last_busy = k
        for _, rows in self._open:
            rows.append(row)
        self._history.append(row)
        self._last = row
        return self._take(full_only=True)

    def flush(self) -> list[tuple[int, np.ndarray]]:
        """Complete the open windows with the last row (the end of an episode)."""
        for _, rows in self._open:
            rows.extend([self._last] * (WINDOW - len(rows)))
        return self._take(full_only=False)

    def _take(self, *, full_only: bool) -> list[tuple[int, np.ndarray]]:
        done = [(k, np.array(r)) for k, r in self._open if not full_only or len(r) >= WINDOW]
        self._open = [(k, r) for k, r in self._open if full_only and len(r) < WINDOW]
        return done


class ContactTypeRuntime:
    """The contact-type network's forward pass in numpy (see
    :class:`canny_twin.learners.contact_types.ContactTypeNet`): per-channel normalisation, two
    'same' 1-D convolutions with ReLU, the mean and the maximum over time, a linear layer."""

    KEYS = ("mean", "std", "w1", "b1", "w2", "b2", "w_out", "b_out")

    def __init__(self, arrays: dict[str, np.ndarray]) -> None:
        missing = [k for k in self.KEYS if k not in arrays]
        if missing:
            raise ValueError(f"contact-type runtime lacks {missing}")
        self._a = {k: np.asarray(arrays[k], dtype=np.float64) for k in self.KEYS}
        if self._a["mean"].shape != (len(CHANNELS),) or self._a["w1"].shape[1] != len(CHANNELS):
            raise ValueError(f"contact-type runtime is not for the {len(CHANNELS)} channels")

    def arrays(self) -> dict[str, np.ndarray]:
        return dict(self._a)

    @classmethod
    def load(cls, path: str | Path) -> ContactTypeRuntime:
        """Read a runtime ``.npz`` (no pickles); ValueError naming the file when it is not one."""
        try:
            with np.load(path, allow_pickle=False) as f:
                if str(f["format"]) != RUNTIME_FORMAT:
                    raise ValueError(f"{path} is not a {RUNTIME_FORMAT} file")
                return cls({k: f[k] for k in cls.KEYS})
        except (OSError, KeyError, EOFError, ValueError, zipfile.BadZipFile) as err:
            raise ValueError(f"contact-type runtime {path} is unreadable: {err}") from err

    @staticmethod
    def _conv_relu(x: np.ndarray, w: np.ndarray, b: np.ndarray) -> np.ndarray:
        """'same' 1-D convolution (N, C, T) -> (N, F, T) with ReLU (torch's Conv1d: a
        cross-correlation, zero padding kernel // 2)."""
        k = w.shape[2]
        xp = np.pad(x, ((0, 0), (0, 0), (k // 2, k // 2)))
        patches = np.lib.stride_tricks.sliding_window_view(xp, k, axis=2)  # (N, C, T, K)
        return np.maximum(np.einsum("nctk,fck->nft", patches, w) + b[None, :, None], 0.0)

    def logits(self, windows: np.ndarray) -> np.ndarray:
        """(N, classes) logits of windows (N, WINDOW, len(CHANNELS))."""
        w = np.asarray(windows, dtype=np.float64)
        if w.ndim != 3 or w.shape[2] != len(CHANNELS) or not np.isfinite(w).all():
            raise ValueError(f"windows must be (N, T, {len(CHANNELS)}) finite values")
        a = self._a
        x = (w.transpose(0, 2, 1) - a["mean"][None, :, None]) / a["std"][None, :, None]
        h = self._conv_relu(self._conv_relu(x, a["w1"], a["b1"]), a["w2"], a["b2"])
        return np.concatenate([h.mean(axis=2), h.max(axis=2)], axis=1) @ a["w_out"].T + a["b_out"]

    def classify(self, windows: np.ndarray) -> np.ndarray:
        """Class indices (into :data:`CLASSES`) of windows."""
        return self.logits(windows).argmax(axis=1)

    def probabilities(self, windows: np.ndarray) -> np.ndarray:
        z = self.logits(windows)
        z = np.exp(z - z.max(axis=1, keepdims=True))
        return z / z.sum(axis=1, keepdims=True)
