"""Contact perception: the one function every environment and generator perceives contact with.

A :class:`ContactPerception` turns the robot's own 50 Hz samples (tared F/T reading and IMU) into
a :class:`Percept`: the estimated external wrench on the shell, its force magnitude, whether
that magnitude crosses the threshold, the probability of a push, and the impact point where the
wrench's line of action enters the hexagonal shell (Eq. 3.1-3.4,
:func:`canny_twin.robot.geometry.impact_point_hexagon`). What estimates the wrench is chosen by
name (:data:`ESTIMATORS`):

* ``"tdnn"`` (the default of the environments): the TDNN force filter of thesis Sec. 3.4.2
  trained on chapter 3's Table 3.1 suite and the hallway's hand presses (shipped as
  ``models/force_tdnn_hands_runtime.npz``, checked against its manifest; a stick-only network
  reads a hand on a base that tilts under it low), run by :class:`TDNNRuntime`. It removes the
  shell's own inertia and rocking from the reading, which is what a contact threshold is meant
  for: the raw reading of a spinning robot crosses 50 N with nothing touched
  (``benchmarks/false_alarms.py``);
* ``"raw"``: the tared reading itself, as the thesis' chapter 4 thresholds it (the collision
  dataset's thesis recipe keeps it, so Table 4.1 is reproduced as published);
* or any :class:`~canny_twin.robot.sensors.ExternalForceEstimator` (every chapter 3 filter).

The TDNN's numeric part lives here, in the robot layer, in numpy only, so the environments
perceive with it without importing torch or the learners: the learners' ``TDNNFilter`` builds a
:class:`TDNNRuntime` from the trained network (one implementation of the forward pass), and
``canny_twin.learners.tdnn.export_runtime`` writes the ``.npz`` this module reads.
"""

from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from canny_twin.robot.geometry import IMPACT_MIN_FORCE, impact_point_hexagon
from canny_twin.robot.sensors import ExternalForceEstimator

__all__ = [
    "DEFAULT_ESTIMATOR",
    "ESTIMATORS",
    "RUNTIME_FORMAT",
    "SHIPPED_RUNTIME",
    "ContactPerception",
    "Percept",
    "RawReading",
    "TDNNRuntime",
    "exceeds",
    "make_estimator",
]

RUNTIME_FORMAT = "canny_twin.tdnn-runtime/1"
SHIPPED_RUNTIME = "force_tdnn_hands_runtime"
"""Name of the shipped runtime in ``models/`` (exported from the shipped ``force_tdnn_hands``,
``benchmarks/force_filters.py --hands --ship``)."""
ESTIMATORS = ("tdnn", "raw")
DEFAULT_ESTIMATOR = "tdnn"
PUSH_PROBABILITY = 0.5
"""p of a push above which :attr:`Percept.push` holds (the TDNN's classifier, Eq. 3.29)."""
RAW_CONTACT_FORCE = 5.0
"""|F| (N) from which the raw reading counts as a push (p = 1): the thesis evaluates impact
points only above 5 N (Sec. 3.5.3); the learners' ``CONTACT_FORCE_THRESHOLD`` is this constant."""

FloatArray = NDArray[np.float64]
_ARRAYS = ("w1", "b1", "mean_ch", "w2", "b2", "wh", "bh", "wc", "bc", "mean")


class TDNNRuntime:
    """The TDNN of Sec. 3.4.2 as a streaming numpy filter (float32), p = p(xi) of Eq. 3.29.

    Built from the folded weights (the learners' ``TDNNFilter`` folds a trained network: the
    input normalization into the first layer, the two linear regression layers into one, the
    sigmoid classification layer into tanh form). The delay line is a doubled ring buffer whose
    window is always one contiguous slice, so an update is four small matrix-vector products.

    Args:
        memory: n, past samples in the window besides the current one.
        channels: 12 (F/T + IMU) or 6 (F/T only).
        w1, b1: first layer, (hidden, (n + 1) channels) with 1 / std folded in, and its bias.
        mean_ch: (channels,) the training set's channel means (the delay line holds x - mean).
        w2, b2: second shared layer.
        wh, bh: (6 + head, hidden): rows 0..5 the folded regression in N and N m, rows 6.. half
            the classification layer's pre-activation.
        wc, bc: (head,) and scalar: the classification output on tanh(rows 6..).
        mean: ((n + 1) channels,) the window's means, for the batch form.
        residual: the network regresses the wrench minus the current reading (the learners'
            ``TDNNConfig.residual``): the output adds the reading back, p (F_m + F~_e).
    """

    name = "nn"
    delay = 0

    def __init__(
        self, *, memory: int, channels: int, residual: bool = False, **arrays: np.ndarray
    ) -> None:
        self.residual = bool(residual)
        missing = [k for k in _ARRAYS if k not in arrays]
        if missing:
            raise ValueError(f"TDNNRuntime: missing arrays {missing}")
        self.memory, self.channels = int(memory), int(channels)
        if self.channels not in (6, 12) or self.memory < 0:
            raise ValueError(
                f"TDNNRuntime: channels 6 or 12 and memory >= 0, got {channels}, {memory}"
            )
        # float32 weights as the robot's filter runs them; the output bias stays a double, as
        # the fold computes it
        f32 = {k: np.ascontiguousarray(np.asarray(arrays[k], dtype=np.float32)) for k in _ARRAYS}
        f32["bc"] = np.asarray(arrays["bc"], dtype=np.float64)
        n = self.memory + 1
        hidden = f32["b1"].shape[0]
        shapes = {
            "w1": (hidden, n * self.channels),
            "mean_ch": (self.channels,),
            "w2": (hidden, hidden),
            "b2": (hidden,),
            "mean": (n * self.channels,),
        }
        for key, shape in shapes.items():
            if f32[key].shape != shape:
                raise ValueError(f"TDNNRuntime: {key} has shape {f32[key].shape}, expected {shape}")
        head = f32["wc"].shape[0]
        if f32["wh"].shape != (6 + head, hidden) or f32["bh"].shape != (6 + head,):
            raise ValueError("TDNNRuntime: wh/bh do not match the hidden and head sizes")
        if not all(np.isfinite(v).all() for v in f32.values()):
            raise ValueError("TDNNRuntime: the weights hold non-finite values")
        self._w1, self._b1, self._mean_ch = f32["w1"], f32["b1"], f32["mean_ch"]
        self._w2, self._b2, self._wh, self._bh = f32["w2"], f32["b2"], f32["wh"], f32["bh"]
        self._wc, self._bc, self.mean = f32["wc"], float(f32["bc"]), f32["mean"]
        self._len = n
        self._ring = np.zeros((2 * n, self.channels), dtype=np.float32)
        self._flat = self._ring.reshape(-1)
        self._pos = 0
        self._fresh = True
        self._h1 = np.empty(hidden, dtype=np.float32)
        self._h2 = np.empty(hidden, dtype=np.float32)
        self._z = np.empty(6 + head, dtype=np.float32)

    def __setstate__(self, state: dict) -> None:
        # pickling (a runtime sent to a worker process) stores the ring and its flat view as two
        # arrays; the window is read from the view, so it must be the ring's again, else the
        # network sees the window it was sent with, forever
        self.__dict__.update(state)
        self._flat = self._ring.reshape(-1)

    # --- streaming ------------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the past: the next sample fills the whole window (a new segment begins)."""
        self._fresh = True

    def update(self, ft: FloatArray, imu: FloatArray) -> tuple[FloatArray, float]:
        """One 50 Hz sample in, (external wrench (6,), push probability) out."""
        ring, n = self._ring, self._len
        p = 0 if self._fresh else self._pos
        row = ring[p]
        row[:6] = ft
        if self.channels == 12:
            row[6:] = imu
        row -= self._mean_ch
        if self._fresh:
            ring[:] = row
            self._pos = 0
            self._fresh = False
        else:
            # rows p and p + n mirror each other; the window is rows p + 1 .. p + n
            ring[p + n] = row
            self._pos = p + 1 if p + 1 < n else 0
        start = self._pos * self.channels  # oldest sample of the window
        x = self._flat[start : start + n * self.channels]
        h1, h2, z = self._h1, self._h2, self._z
        np.dot(self._w1, x, out=h1)
        h1 += self._b1
        np.maximum(h1, 0.0, out=h1)
        np.dot(self._w2, h1, out=h2)
        h2 += self._b2
        np.maximum(h2, 0.0, out=h2)
        np.dot(self._wh, h2, out=z)
        z += self._bh
        t = z[6:]
        np.tanh(t, out=t)
        logit = float(np.dot(self._wc, t)) + self._bc
        p_contact = 1.0 / (1.0 + math.exp(-logit))
        if self.residual:
            return (z[:6] + np.asarray(ft, dtype=np.float64)) * p_contact, p_contact
        return z[:6] * p_contact, p_contact

    def forward(self, x: NDArray[np.float32]) -> tuple[FloatArray, FloatArray]:
        """Batch form on centred windows (N, (n + 1) channels): the same float32 weights."""
        h = np.maximum(x @ self._w1.T + self._b1, 0.0)
        h = np.maximum(h @ self._w2.T + self._b2, 0.0)
        z = h @ self._wh.T + self._bh
        logit = np.tanh(z[:, 6:]) @ self._wc + self._bc
        p = 1.0 / (1.0 + np.exp(-logit.astype(np.float64)))
        out = z[:, :6].astype(np.float64)
        if self.residual:  # the current sample is the window's last, centred
            last = (self._len - 1) * self.channels
            out = out + x[:, last : last + 6].astype(np.float64) + self._mean_ch[:6]
        return out * p[:, None], p

    # --- files ----------------------------------------------------------------------------------
    def fresh(self) -> TDNNRuntime:
        """A runtime over the same (read-only) weights and form with its own, empty delay line."""
        return TDNNRuntime(
            memory=self.memory, channels=self.channels, residual=self.residual, **self.arrays()
        )

    def arrays(self) -> dict[str, np.ndarray]:
        """The folded weights, as :meth:`save` writes them."""
        return {
            "w1": self._w1, "b1": self._b1, "mean_ch": self._mean_ch, "w2": self._w2,
            "b2": self._b2, "wh": self._wh, "bh": self._bh, "wc": self._wc,
            "bc": np.float64(self._bc), "mean": self.mean,
        }  # fmt: skip

    def save(self, path: str | Path) -> None:
        """Write the runtime as a plain ``.npz`` (no pickles), through a temporary name."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        arrays = {
            "format": np.array(RUNTIME_FORMAT),
            "memory": np.int64(self.memory),
            "channels": np.int64(self.channels),
            **({"residual": np.int64(1)} if self.residual else {}),  # absent: the thesis' form
            **self.arrays(),
        }
        # np.savez stamps each member with the clock; a fixed stamp makes the bytes a function
        # of the weights alone (the same checkpoint exports to the same sha256)
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_STORED) as zf:
            for key, value in arrays.items():
                info = zipfile.ZipInfo(f"{key}.npy", date_time=(1980, 1, 1, 0, 0, 0))
                with zf.open(info, "w") as f:
                    np.lib.format.write_array(f, np.asanyarray(value), allow_pickle=False)
        tmp.replace(path)

    @classmethod
    def load(cls, path: str | Path) -> TDNNRuntime:
        """Read a runtime written by :meth:`save` (``allow_pickle=False``: no code runs).

        Raises:
            ValueError: the file is truncated, corrupt or not a runtime of this format.
        """
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as f:
                payload = {k: f[k] for k in f.files}
        except FileNotFoundError:
            raise
        except Exception as err:  # zipfile.BadZipFile, EOFError, ValueError, OSError, ...
            raise ValueError(f"corrupt or truncated TDNN runtime {path}: {err}") from err
        if str(payload.get("format", "")) != RUNTIME_FORMAT:
            raise ValueError(f"{path} is not a {RUNTIME_FORMAT} file")
        try:
            return cls(
                memory=int(payload.pop("memory")),
                channels=int(payload.pop("channels")),
                residual=bool(payload.pop("residual", 0)),
                **{k: v for k, v in payload.items() if k != "format"},
            )
        except KeyError as err:
            raise ValueError(f"corrupt TDNN runtime {path}: missing {err}") from err

    @classmethod
    def shipped(cls) -> TDNNRuntime:
        """The environments' shipped TDNN, after its checksum is verified (ShippedModelError)."""
        from canny_twin.model_store import verified_file

        return cls.load(verified_file(SHIPPED_RUNTIME))


class RawReading:
    """The tared reading taken as the external wrench (the thesis' chapter 4 perception);
    p = 1 where |F| reaches :data:`RAW_CONTACT_FORCE`."""

    name = "raw"
    delay = 0

    def update(self, ft: FloatArray, imu: FloatArray) -> tuple[FloatArray, float]:
        w = np.array(ft, dtype=np.float64)
        return w, float(math.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2) >= RAW_CONTACT_FORCE)

    def reset(self) -> None:
        """Nothing to forget."""


def exceeds(force, threshold: float) -> bool:
    """|F| > ``threshold`` for the first three components of ``force``: the one contact test
    (chapter 4's perceived collision). Squared and in plain floats, as it runs at every 50 Hz
    sample of the collision generator's hot loop."""
    fx, fy, fz = float(force[0]), float(force[1]), float(force[2])
    return fx * fx + fy * fy + fz * fz > threshold * threshold


_RUNTIME_CACHE: dict[str, TDNNRuntime] = {}


def shipped_runtime_sha256() -> str:
    """The sha256 of the shipped TDNN runtime (``"tdnn"``), after its file is verified against
    its manifest: what a dataset perceived with it records, so a re-shipped TDNN makes it stale."""
    from canny_twin.model_store import manifest, verified_file

    verified_file(SHIPPED_RUNTIME)
    return manifest(SHIPPED_RUNTIME)["sha256"]


def make_estimator(spec: str | ExternalForceEstimator | None) -> ExternalForceEstimator:
    """The estimator a name or object stands for: ``"tdnn"`` a fresh copy of the shipped TDNN
    (the file is read and verified once per process), ``"raw"`` or ``None`` the tared reading,
    an :class:`ExternalForceEstimator` itself."""
    if spec is None or (isinstance(spec, str) and spec == "raw"):
        return RawReading()
    if isinstance(spec, str):
        if spec != "tdnn":
            raise ValueError(f"perception must be one of {ESTIMATORS} or a filter, got {spec!r}")
        if "tdnn" not in _RUNTIME_CACHE:
            _RUNTIME_CACHE["tdnn"] = TDNNRuntime.shipped()
        base = _RUNTIME_CACHE["tdnn"]
        return base.fresh()  # each user gets its own delay line over the shared weights
    if not isinstance(spec, ExternalForceEstimator):
        raise TypeError(
            f"perception must be one of {ESTIMATORS} or have update(ft, imu) and reset() (an "
            f"ExternalForceEstimator), got {type(spec).__name__}"
        )
    return spec


_NO_POINT = np.full(3, np.nan)
_NO_POINT.setflags(write=False)


@dataclass(frozen=True)
class Percept:
    """What the robot perceives of contact at one 50 Hz sample (sensor frame)."""

    wrench: FloatArray
    """(6,) estimated external wrench on the shell: F (N), tau (N m)."""
    force: float
    """|F| of the estimate, N."""
    p_push: float
    """The estimator's probability that something pushes (1/0 by |F| for the raw reading)."""
    crossed: bool
    """|F| exceeds the threshold: a perceived contact (chapter 4's collision)."""

    @cached_property
    def impact_point(self) -> FloatArray:
        """(3,) where the line of action enters the shell, sensor frame; NaN where there is none
        (|F| below 5 N, the line misses the shell, or it enters from below). Computed when first
        asked for (a few hundred microseconds: the hot loops that only threshold never pay)."""
        # below the geometry's minimum force there is no point: skip the clipping (most samples
        # of a moving robot; the margin keeps this exact where |F| is rounded differently)
        if self.force < IMPACT_MIN_FORCE * (1.0 - 1e-9):
            return _NO_POINT
        hit = impact_point_hexagon(self.wrench[:3], self.wrench[3:])
        return hit.point if hit.valid else _NO_POINT

    @property
    def push(self) -> bool:
        """Whether the estimator reports a push (p above :data:`PUSH_PROBABILITY`)."""
        return self.p_push > PUSH_PROBABILITY


class ContactPerception:
    """Threshold and impact point on an external-wrench estimate, one 50 Hz sample at a time.

    Args:
        estimator: ``"tdnn"`` (default), ``"raw"``/``None`` or an ExternalForceEstimator.
        threshold: |F| (N) above which a contact is perceived (chapter 4: 50 N).
    """

    def __init__(
        self,
        estimator: str | ExternalForceEstimator | None = DEFAULT_ESTIMATOR,
        threshold: float = 50.0,
    ) -> None:
        if not (isinstance(threshold, (int, float)) and math.isfinite(threshold) and threshold > 0):
            raise ValueError(
                f"ContactPerception: threshold must be finite and > 0, got {threshold!r}"
            )
        self.estimator = make_estimator(estimator)
        self.threshold = float(threshold)
        self._imu = np.zeros(6)

    @property
    def name(self) -> str:
        return (
            "raw"
            if isinstance(self.estimator, RawReading)
            else str(getattr(self.estimator, "name", type(self.estimator).__name__))
        )

    def reset(self) -> None:
        """A new continuous segment begins (an episode's reset)."""
        self.estimator.reset()

    def update(self, ft: FloatArray, imu_acc: FloatArray, imu_gyro: FloatArray) -> Percept:
        """One sample of the robot's sensors (a :class:`~canny_twin.robot.twin.Reading`'s
        fields) in, what it perceives out."""
        imu = self._imu
        imu[:3] = imu_acc
        imu[3:] = imu_gyro
        wrench, p = self.estimator.update(ft, imu)
        wrench = np.array(wrench[:6], dtype=np.float64)
        force = math.sqrt(wrench[0] ** 2 + wrench[1] ** 2 + wrench[2] ** 2)
        return Percept(wrench, force, float(p), exceeds(wrench, self.threshold))

    def read(self, reading) -> Percept:
        """:meth:`update` on a :class:`~canny_twin.robot.twin.Reading`."""
        return self.update(reading.ft, reading.imu_acc, reading.imu_gyro)

    def start(self, reading) -> Percept:
        """A new segment begins at rest: :meth:`reset`, then ``reading`` (the robot's reading
        at rest) fills the window. Started on the first sample of an accelerating base
        instead, the TDNN's delay line would hold that sample n + 1 times, which looks like a
        push."""
        self.reset()
        return self.read(reading)
