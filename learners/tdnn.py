"""Time-delay neural network force filter of thesis Sec. 3.4.2 (Fig. 3.5, Eq. 3.29-3.31).

Input x^(k) = (F_m^(k-n:k), a_m^(k-n:k)): the last n + 1 samples of the F/T reading and the IMU,
12 channels each (6 without the IMU), normalized with the training set's channel statistics.
Two shared fully connected layers of 256 ReLU units split into a regression part (128 linear
units, then the 6 wrench components F~_e) and a classification part (128 sigmoid units, then
the sigmoid p(xi) that a push is present). The prediction is the expectation of Eq. 3.29,
F_e = p(xi) F~_e (the wrench without a push is 0). Training minimizes the multi-task loss of
Eq. 3.31, w_r ||F~_e - F^_e||^2 - w_c [p^ log p + (1 - p^) log(1 - p)], with w_r = 4 w_c, by
SGD with momentum. The regression runs in units of the training set's per-component wrench
RMS over the contact frames (so forces and torques weigh alike); that scale is part of the
checkpoint.

On the robot the filter runs in numpy (:class:`TDNNFilter` over the robot layer's
:class:`~canny_twin.robot.perception.TDNNRuntime`, :func:`fold`): the normalization is folded
into the first layer, the two head layers are stacked into one matrix, the delay line is a
doubled ring buffer whose window is always one contiguous slice, so an update is four small
matrix-vector products. :func:`export_runtime` writes that runtime as a torch-free ``.npz``, the
file the environments perceive contact with. Checkpoints hold plain tensors and dicts only and
load with ``torch.load(weights_only=True)``: no code runs when reading one.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from canny_twin.checks import check_loss, require_int, require_real, require_rows
from canny_twin.learners.force_filters import (
    FloatArray,
    ForceSet,
    StreamingForceFilter,
    episode_bounds,
)
from canny_twin.learners.seeding import seed_everything
from canny_twin.robot.perception import TDNNRuntime

__all__ = [
    "CHECKPOINT_FORMAT",
    "TDNN",
    "TDNNConfig",
    "TDNNFilter",
    "export_runtime",
    "fold",
    "load_checkpoint",
    "save_checkpoint",
    "train_tdnn",
    "windows",
]

CHECKPOINT_FORMAT = "canny_twin.tdnn/1"

MIRROR = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0], dtype=np.float32)
"""Signs of (F_x, F_y, F_z, tau_x, tau_y, tau_z) -- and of (a_x, a_y, a_z, w_x, w_y, w_z) --
under the reflection y -> -y. The robot is symmetric under it (wheels at 60/180/300 deg, the
hexagon's flat face forward, sensor and IMU on the x-z plane), so a mirrored recording is one
the robot could have made: forces and accelerations are vectors (F_y flips), torques and rates
pseudo-vectors (tau_x and tau_z flip)."""


@dataclass
class TDNNConfig:
    """Architecture and training of the TDNN filter (defaults: thesis Sec. 3.4.2)."""

    memory: int = 10
    """n: past samples in the input window besides the current one (window of n + 1)."""
    use_imu: bool = True
    """Feed the IMU (acceleration and rate) besides the F/T reading (Fig. 3.8: with/without)."""
    hidden: int = 256
    """Units of each of the two shared ReLU layers."""
    head: int = 128
    """Units of the regression (linear) and classification (sigmoid) layers."""
    epochs: int = 40
    """Passes over the training set."""
    batch_size: int = 256
    """Frames per SGD step."""
    lr: float = 0.02
    """Initial SGD learning rate (cosine decay to 1 % over the epochs)."""
    momentum: float = 0.9
    """SGD momentum (Eq. 3.30)."""
    weight_decay: float = 1e-5
    """L2 penalty on all weights."""
    w_c: float = 1.0
    """Weight of the classification cross-entropy in Eq. 3.31."""
    w_r_over_w_c: float = 4.0
    """w_r / w_c of Eq. 3.31 (the thesis found 4)."""
    mirror: bool = True
    """Augment the training set with its y -> -y mirror image (see :data:`MIRROR`)."""
    residual: bool = False
    """Regress the external wrench minus the current F/T reading (the correction the shell's
    inertia and rocking need) instead of the wrench itself, F_e = p(xi) (F_m + F~_e): a press
    held still then reads as the reading, whatever the network learned of moving presses. Not
    in the thesis (Sec. 3.4.2 regresses the wrench); off by default: it reads held presses
    closer to their force and its Table 3.3 errors are a few per cent lower, but it does not
    make push following on the TDNN work (``benchmarks/force_filters.py --residual``). A
    checkpoint without the field is the thesis' form."""
    seed: int = 0
    """Seed of the initialization and the batch order (torch and numpy)."""
    threads: int = 2
    """CPU threads torch may use while training."""

    def __post_init__(self) -> None:
        owner = "TDNNConfig"
        require_int(owner, "memory", self.memory, low=0)
        for name in ("hidden", "head", "epochs", "batch_size", "threads"):
            require_int(owner, name, getattr(self, name), low=1)
        require_int(owner, "seed", self.seed, low=0)
        require_real(owner, "lr", self.lr, low=0.0, open_low=True)
        require_real(owner, "momentum", self.momentum, low=0.0, high=0.999)
        for name in ("weight_decay", "w_r_over_w_c"):
            require_real(owner, name, getattr(self, name), low=0.0)
        require_real(owner, "w_c", self.w_c, low=0.0, open_low=True)

    @property
    def channels(self) -> int:
        """Input channels per sample."""
        return 12 if self.use_imu else 6

    @property
    def inputs(self) -> int:
        """Length of the network input."""
        return (self.memory + 1) * self.channels


class TDNN(nn.Module):
    """Fig. 3.5: shared trunk, regression head (6 outputs), classification head (logit)."""

    def __init__(self, config: TDNNConfig) -> None:
        super().__init__()
        h, k = config.hidden, config.head
        self.trunk = nn.Sequential(
            nn.Linear(config.inputs, h), nn.ReLU(), nn.Linear(h, h), nn.ReLU()
        )
        self.reg_hidden = nn.Linear(h, k)  # linear activation (Sec. 3.4.2)
        self.reg_out = nn.Linear(k, 6)
        self.cls_hidden = nn.Linear(h, k)  # sigmoid activation
        self.cls_out = nn.Linear(k, 1)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(regression F~_e in target units (B, 6), classification logit (B,))."""
        z = self.trunk(x)
        reg = self.reg_out(self.reg_hidden(z))
        logit = self.cls_out(torch.sigmoid(self.cls_hidden(z))).squeeze(-1)
        return reg, logit


def windows(
    ft: FloatArray, imu: FloatArray, episode: NDArray[np.integer] | None, config: TDNNConfig
) -> NDArray[np.float32]:
    """Network inputs (N, (n + 1) * channels), oldest sample first, unnormalized.

    Before the start of an episode the window holds the episode's first sample (as the
    streaming filter does after a reset).
    """
    x = np.hstack([ft, imu]) if config.use_imu else np.asarray(ft)
    x = x.astype(np.float32)
    n = len(x)
    start = np.zeros(n, dtype=np.int64)
    for a, b in episode_bounds(episode, n):
        start[a:b] = a
    lags = np.arange(config.memory, -1, -1)
    idx = np.maximum(np.arange(n)[:, None] - lags[None, :], start[:, None])
    return x[idx].reshape(n, -1)


@dataclass
class TrainResult:
    """What :func:`train_tdnn` returns besides the filter."""

    history: list[dict[str, float]]
    """Per epoch: training loss and (with a validation set) its e_||F||."""
    best_epoch: int
    """Epoch whose weights were kept (lowest validation e_||F||; the last without one)."""
    train_s: float
    """Wall-clock seconds of the training loop."""


def _e_force(
    model: TDNN,
    x: torch.Tensor,
    wrench: FloatArray,
    scale: torch.Tensor,
    ft: FloatArray | None,
    weight: FloatArray | None = None,
) -> float:
    """e_||F|| of the network's estimate; ``ft``: the current readings of a residual network
    (None: it regresses the wrench); ``weight``: per-frame weights of the mean (None: equal)."""
    with torch.no_grad():
        reg, logit = model(x)
        reg = reg * scale
        if ft is not None:
            reg = reg + torch.as_tensor(np.asarray(ft), dtype=reg.dtype)
        est = (torch.sigmoid(logit)[:, None] * reg).numpy()
    err = np.abs(np.linalg.norm(est[:, :3], axis=1) - np.linalg.norm(wrench[:, :3], axis=1))
    return float(np.average(err, weights=weight))


def _frame_weights(name: str, weight: FloatArray | None, n: int) -> NDArray[np.float64]:
    """Per-frame weights: all 1 if None, else n finite, non-negative values, not all 0."""
    if weight is None:
        return np.ones(n)
    w = np.asarray(weight, dtype=np.float64)
    if w.shape != (n,):
        raise ValueError(f"{name} has shape {w.shape}, the set has {n} frames")
    if not np.all(np.isfinite(w)) or np.any(w < 0) or not np.any(w > 0):
        raise ValueError(f"{name} must be finite, non-negative and not all 0")
    return w


def _check_set(name: str, data: ForceSet) -> None:
    """A training or validation set: the same frame count in every array, 6 columns each, all
    finite (an empty set, a wrong column count or one NaN frame stop here, named)."""
    n = len(data.ft)
    for field in ("ft", "imu", "wrench"):
        a = require_rows(f"{name}.{field}", getattr(data, field), cols=6)
        if len(a) != n:
            raise ValueError(f"{name}.{field} has {len(a)} frames, {name}.ft has {n}")
    for field in ("contact", "episode"):
        if len(getattr(data, field)) != n:
            raise ValueError(f"{name}.{field} has {len(getattr(data, field))} frames, ft has {n}")


#: The fields a warm start must share with the network it starts from (the architecture).
_SHAPE_FIELDS = ("memory", "use_imu", "hidden", "head", "residual")


def train_tdnn(
    train: ForceSet,
    val: ForceSet | None = None,
    config: TDNNConfig | None = None,
    init: TDNNFilter | None = None,
    weight: FloatArray | None = None,
    val_weight: FloatArray | None = None,
) -> tuple[TDNNFilter, TrainResult]:
    """Train the TDNN on ``train`` (Eq. 3.30-3.31), keeping the epoch best on ``val``.

    ``weight`` / ``val_weight``: a weight per frame of ``train`` / ``val`` (None: all 1) that
    scales the frame's loss / its share of the validation error, so a set joined to the suite
    (the hallway's hands) can teach the network without outweighing the suite's own frames.

    ``init``: start from that trained filter's weights and keep its input normalization and
    target units (a fine-tuning; ``config`` must have its architecture, and usually a smaller
    ``lr``), so what it learned is kept where the new data do not contradict it."""
    config = config or TDNNConfig()
    if init is not None:
        differ = [f for f in _SHAPE_FIELDS if getattr(init.config, f) != getattr(config, f)]
        if differ:
            raise ValueError(f"a warm start needs the init network's {differ} in the config")
    for name, data in (("train", train), ("val", val)):
        if data is not None:
            _check_set(name, data)
    weight = _frame_weights("weight", weight, len(train.ft))
    val_weight = None if val is None else _frame_weights("val_weight", val_weight, len(val.ft))
    seed_everything(config.seed)
    threads = torch.get_num_threads()
    torch.set_num_threads(config.threads)
    try:
        x_raw = windows(train.ft, train.imu, train.episode, config)
        wrench, contact = np.asarray(train.wrench), train.contact.astype(bool)
        reading = np.asarray(train.ft, dtype=np.float64)  # the current sample of each window
        if config.mirror:
            signs = np.tile(np.tile(MIRROR, config.channels // 6), config.memory + 1)
            x_raw = np.concatenate([x_raw, x_raw * signs])
            wrench = np.concatenate([wrench, wrench * MIRROR])
            reading = np.concatenate([reading, reading * MIRROR])
            contact = np.concatenate([contact, contact])
            weight = np.concatenate([weight, weight])
        mean = x_raw.mean(axis=0)
        std = x_raw.std(axis=0)
        # one mean/std per channel, shared by every lag of the window
        mean = np.tile(mean.reshape(config.memory + 1, -1).mean(axis=0), config.memory + 1)
        std = np.tile(std.reshape(config.memory + 1, -1).mean(axis=0), config.memory + 1)
        std = np.maximum(std, 1e-4).astype(np.float32)  # constant channels stay finite
        # regression units: the RMS of each component over the contact frames
        spread = np.sqrt(np.mean(wrench[contact] ** 2, axis=0)) if contact.any() else 1.0
        scale_np = np.maximum(spread, 1e-3) * np.ones(6, dtype=np.float32)
        scale_np = scale_np.astype(np.float32)
        if init is not None:  # the units the network was trained in
            mean, std, scale_np = init.mean, init.std, init.target_scale
        x = torch.from_numpy((x_raw - mean) / std)
        target = wrench - reading if config.residual else wrench
        y = torch.from_numpy((target / scale_np).astype(np.float32))
        c = torch.from_numpy(contact.astype(np.float32))
        w = torch.from_numpy((weight / weight.mean()).astype(np.float32))  # mean 1: lr unchanged
        scale = torch.from_numpy(scale_np)
        if val is not None:
            xv = torch.from_numpy((windows(val.ft, val.imu, val.episode, config) - mean) / std)
        model = TDNN(config)
        if init is not None:
            model.load_state_dict(init.model.state_dict())
        opt = torch.optim.SGD(
            model.parameters(), lr=config.lr, momentum=config.momentum,
            weight_decay=config.weight_decay,
        )  # fmt: skip
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(
            opt, T_max=max(config.epochs, 1), eta_min=0.01 * config.lr
        )
        w_c = config.w_c
        w_r = config.w_r_over_w_c * config.w_c
        bce = nn.BCEWithLogitsLoss(reduction="none")
        gen = torch.Generator().manual_seed(config.seed)
        history: list[dict[str, float]] = []
        best_state, best_err, best_epoch = None, math.inf, -1
        t0 = time.perf_counter()
        for epoch in range(config.epochs):
            model.train()
            order = torch.randperm(len(x), generator=gen)
            total = 0.0
            for i in range(0, len(x), config.batch_size):
                b = order[i : i + config.batch_size]
                reg, logit = model(x[b])
                per_frame = w_r * ((reg - y[b]) ** 2).sum(dim=1) + w_c * bce(logit, c[b])
                loss = (w[b] * per_frame).mean()
                opt.zero_grad(set_to_none=True)
                loss.backward()
                nn.utils.clip_grad_norm_(model.parameters(), 10.0)  # guards early SGD steps
                opt.step()
                value = float(loss.detach())
                check_loss("TDNN", value, epoch=epoch, batch=i // config.batch_size)
                total += value * len(b)
            sched.step()
            record = {"epoch": float(epoch), "loss": total / len(x)}
            model.eval()
            if val is not None:
                err = _e_force(model, xv, val.wrench, scale,
                               val.ft if config.residual else None, val_weight)  # fmt: skip
                record["val_e_force"] = err
                if err < best_err:
                    best_err, best_epoch = err, epoch
                    best_state = {k: v.clone() for k, v in model.state_dict().items()}
            history.append(record)
        train_s = time.perf_counter() - t0
        if best_state is not None:
            model.load_state_dict(best_state)
        else:
            best_epoch = config.epochs - 1
    finally:
        torch.set_num_threads(threads)
    filt = TDNNFilter(model, config, mean, std, scale_np)
    return filt, TrainResult(history=history, best_epoch=best_epoch, train_s=train_s)


def fold(
    model: TDNN, config: TDNNConfig, mean: FloatArray, std: FloatArray, target_scale: FloatArray
) -> TDNNRuntime:
    """The trained network as the robot layer's numpy runtime (float32 folded weights).

    The delay line holds centred samples (x - mean) and 1 / std is folded into the first layer
    (folding the mean too would cancel large terms in float32). The regression part is linear
    end to end: its two layers, scaled to N and N m, fold into rows 0..5. The classification
    layer uses sigmoid(z) = (1 + tanh(z / 2)) / 2: rows 6.. hold z / 2, and the output weights
    absorb the halves.
    """
    sd = {k: v.detach().cpu().numpy().astype(np.float32) for k, v in model.state_dict().items()}
    mean = np.asarray(mean, dtype=np.float32)
    std = np.asarray(std, dtype=np.float32)
    scale = np.asarray(target_scale, dtype=np.float64)
    w_ro = sd["reg_out.weight"].astype(np.float64)
    w_reg = (w_ro @ sd["reg_hidden.weight"]) * scale[:, None]
    b_reg = (w_ro @ sd["reg_hidden.bias"] + sd["reg_out.bias"]) * scale
    w_co = sd["cls_out.weight"][0].astype(np.float64)
    return TDNNRuntime(
        memory=config.memory,
        channels=config.channels,
        w1=sd["trunk.0.weight"] / std[None, :],
        b1=sd["trunk.0.bias"],
        mean_ch=mean[: config.channels],
        w2=sd["trunk.2.weight"],
        b2=sd["trunk.2.bias"],
        wh=np.vstack([w_reg, 0.5 * sd["cls_hidden.weight"]]),
        bh=np.concatenate([b_reg, 0.5 * sd["cls_hidden.bias"]]),
        wc=0.5 * w_co,
        bc=np.float64(0.5 * w_co.sum() + sd["cls_out.bias"][0]),
        mean=mean,
        residual=config.residual,
    )


class TDNNFilter(StreamingForceFilter):
    """The trained TDNN as a streaming numpy filter (float32), p = p(xi) of Eq. 3.29.

    Args:
        model: trained :class:`TDNN`.
        config: its configuration.
        mean, std: (inputs,) input normalization of the training set.
        target_scale: (6,) wrench units of the regression output.
    """

    name = "nn"

    def __init__(
        self,
        model: TDNN,
        config: TDNNConfig,
        mean: FloatArray,
        std: FloatArray,
        target_scale: FloatArray,
    ) -> None:
        self.model = model.eval()
        self.config = config
        self.mean = np.asarray(mean, dtype=np.float32)
        self.std = np.asarray(std, dtype=np.float32)
        self.target_scale = np.asarray(target_scale, dtype=np.float32)
        self.runtime = fold(model, config, self.mean, self.std, self.target_scale)

    def reset(self) -> None:
        self.runtime.reset()

    def update(self, ft: FloatArray, imu: FloatArray) -> tuple[FloatArray, float]:
        return self.runtime.update(ft, imu)

    def _forward(self, x: NDArray[np.float32]) -> tuple[FloatArray, FloatArray]:
        return self.runtime.forward(x)

    def filter_sequence(
        self, ft: FloatArray, imu: FloatArray, episode: NDArray[np.integer] | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Batch form: all windows at once (same float32 weights as ``update``)."""
        ft = np.asarray(ft, dtype=float)
        imu = np.asarray(imu, dtype=float)
        x = windows(ft, imu, episode, self.config) - self.mean
        wrench = np.empty((len(x), 6))
        p = np.empty(len(x))
        for i in range(0, len(x), 8192):
            wrench[i : i + 8192], p[i : i + 8192] = self._forward(x[i : i + 8192])
        self.reset()
        return wrench, p

    # --- checkpoints --------------------------------------------------------------------------
    def save(self, path: str | Path, **extra: float) -> None:
        """Write a weights-only checkpoint (see :func:`save_checkpoint`)."""
        save_checkpoint(self, path, **extra)


def save_checkpoint(filt: TDNNFilter, path: str | Path, **extra: float) -> None:
    """State dict, config, normalization and target scale as plain tensors and dicts.

    Written to a temporary file and renamed, so a crash never leaves a half checkpoint under
    the final name. ``extra`` numbers (metrics, timings) are stored under ``"info"``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": CHECKPOINT_FORMAT,
        "config": asdict(filt.config),
        "state_dict": {k: v.detach().cpu().clone() for k, v in filt.model.state_dict().items()},
        "input_mean": torch.from_numpy(filt.mean.copy()),
        "input_std": torch.from_numpy(filt.std.copy()),
        "target_scale": torch.from_numpy(filt.target_scale.copy()),
        "info": {k: float(v) for k, v in extra.items()},
    }
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)


def load_checkpoint(path: str | Path) -> TDNNFilter:
    """Load a checkpoint written by :func:`save_checkpoint` without executing code.

    Raises:
        ValueError: the file is truncated, corrupt, or not a TDNN checkpoint of this format.
    """
    path = Path(path)
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise
    except Exception as err:  # torch raises RuntimeError, UnpicklingError, EOFError, ...
        raise ValueError(f"corrupt or truncated TDNN checkpoint {path}: {err}") from err
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path} is not a {CHECKPOINT_FORMAT} checkpoint")
    try:
        names = {f.name for f in dataclasses.fields(TDNNConfig)}
        stored = {k: v for k, v in payload["config"].items() if k in names}
        stored.setdefault("residual", False)  # written before the field: the thesis' form
        config = TDNNConfig(**stored)
        model = TDNN(config)
        model.load_state_dict(payload["state_dict"], strict=True)
        mean = payload["input_mean"].numpy()
        std = payload["input_std"].numpy()
        scale = payload["target_scale"].numpy()
        if mean.shape != (config.inputs,) or std.shape != mean.shape or scale.shape != (6,):
            raise ValueError("normalization shapes do not match the config")
    except (KeyError, TypeError, RuntimeError, AttributeError, ValueError) as err:
        raise ValueError(f"corrupt TDNN checkpoint {path}: {err}") from err
    return TDNNFilter(model, config, mean, std, scale)


def export_runtime(filt: TDNNFilter, path: str | Path) -> Path:
    """Write the filter's numpy runtime (folded float32 weights, no torch, no pickles) to
    ``path``: what :meth:`canny_twin.robot.perception.TDNNRuntime.load` reads."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    filt.runtime.save(path)
    return path
