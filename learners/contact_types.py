"""Classifiers of contact events (issue 17 item 2): collision, push, lean or nothing, from the
window of the robot's perception around an event (:mod:`canny_twin.data.contact_types`).

* :class:`ContactTypeNet`: a small 1-D convolutional network over the window's channels (the
  TDNN's filtered wrench and p(push), the raw reading, the IMU, the base twist and the impact
  point), normalised per channel with the training set's statistics; two convolutions of 32
  filters (5 samples), then the mean and the maximum over time into a linear layer. Trained with
  Adam on the class-balanced cross-entropy.
* :func:`features` + scikit-learn's histogram gradient boosting (:func:`train_boosting`): the
  baseline on a dozen physical features of the window -- how strong, how long, how vertical,
  where on the shell, how fast it rose, how the base moved.

Checkpoints hold tensors and plain values only and load with ``weights_only=True``.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from canny_twin.checks import check_loss, require_int, require_real
from canny_twin.learners.checkpoints import load_weights
from canny_twin.learners.seeding import seed_everything
from canny_twin.robot.contact_events import CHANNELS, CLASSES, PRE, WINDOW

CHECKPOINT_FORMAT = "canny_twin.contact_types/1"
_C = {name: i for i, name in enumerate(CHANNELS)}
FEATURES = (
    "est_peak_n", "est_mean_n", "est_above_5n_s", "est_rise_s", "vertical_share", "p_push_mean",
    "impact_height_m", "impact_valid_share", "raw_peak_n", "inertia_share", "acc_peak",
    "speed_at_onset", "speed_drop", "yaw_rate",
)  # fmt: skip


def _check_windows(windows: np.ndarray) -> np.ndarray:
    w = np.asarray(windows, dtype=np.float32)
    if w.ndim != 3 or w.shape[1:] != (WINDOW, len(CHANNELS)):
        raise ValueError(
            f"windows must have shape (N, {WINDOW}, {len(CHANNELS)}), got {np.shape(windows)}"
        )
    if not np.isfinite(w).all():
        raise ValueError("windows hold non-finite values")
    return w


def _check_labels(labels: np.ndarray, n: int) -> np.ndarray:
    y = np.asarray(labels)
    if y.shape != (n,) or not np.issubdtype(y.dtype, np.integer):
        raise ValueError(f"labels must be {n} integers, got shape {y.shape} dtype {y.dtype}")
    if len(y) and (y.min() < 0 or y.max() >= len(CLASSES)):
        raise ValueError(f"labels must index CLASSES {CLASSES}")
    return y.astype(np.int64)


# --- the baseline ---------------------------------------------------------------------------------


def features(windows: np.ndarray, dt: float = 0.02) -> np.ndarray:
    """The physical features of :data:`FEATURES` for each window, (N, len(FEATURES))."""
    w = _check_windows(windows).astype(np.float64)
    est = w[:, :, [_C["est_fx"], _C["est_fy"], _C["est_fz"]]]
    raw = w[:, :, [_C["raw_fx"], _C["raw_fy"], _C["raw_fz"]]]
    f = np.linalg.norm(est, axis=2)
    post = f[:, PRE:]
    peak = post.max(axis=1)
    at_peak = np.argmax(post, axis=1)
    rows = np.arange(len(w))
    vertical = np.abs(est[rows, PRE + at_peak, 2]) / np.maximum(peak, 1e-6)
    valid = w[:, PRE:, _C["impact_valid"]]
    height = (w[:, PRE:, _C["impact_z"]] * valid).sum(axis=1) / np.maximum(valid.sum(axis=1), 1)
    raw_peak = np.linalg.norm(raw[:, PRE:], axis=2).max(axis=1)
    acc = np.linalg.norm(w[:, :, [_C["imu_ax"], _C["imu_ay"]]], axis=2)
    speed = np.linalg.norm(w[:, :, [_C["twist_vx"], _C["twist_vy"]]], axis=2)
    out = np.column_stack([
        peak,
        post.mean(axis=1),
        (post > 5.0).sum(axis=1) * dt,
        at_peak * dt,
        vertical,
        w[:, PRE:, _C["p_push"]].mean(axis=1),
        height,
        valid.mean(axis=1),
        raw_peak,
        np.abs(raw_peak - peak) / np.maximum(raw_peak, 1e-6),
        acc.max(axis=1),
        speed[:, PRE],
        speed[:, PRE] - speed[:, -1],
        np.abs(w[:, PRE, _C["twist_wz"]]),
    ])  # fmt: skip
    return out


def train_boosting(windows: np.ndarray, labels: np.ndarray, *, seed: int = 0):
    """scikit-learn's HistGradientBoostingClassifier on :func:`features` (balanced classes)."""
    from sklearn.ensemble import HistGradientBoostingClassifier

    x = features(windows)
    y = _check_labels(labels, len(x))
    clf = HistGradientBoostingClassifier(random_state=seed, class_weight="balanced", max_iter=300)
    return clf.fit(x, y)


# --- the network ----------------------------------------------------------------------------------


@dataclass
class ContactTypeConfig:
    """Architecture and training of :class:`ContactTypeNet`."""

    filters: int = 32
    kernel: int = 5
    epochs: int = 60
    batch_size: int = 64
    lr: float = 2e-3
    weight_decay: float = 1e-4
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("filters", "kernel", "epochs", "batch_size"):
            require_int("ContactTypeConfig", name, getattr(self, name), low=1)
        require_int("ContactTypeConfig", "seed", self.seed, low=0)
        require_real("ContactTypeConfig", "lr", self.lr, low=0.0, open_low=True)
        require_real("ContactTypeConfig", "weight_decay", self.weight_decay, low=0.0)


class ContactTypeNet(nn.Module):
    """Per-channel normalisation, two 1-D convolutions, mean and max over time, linear."""

    def __init__(self, config: ContactTypeConfig, mean: np.ndarray, std: np.ndarray) -> None:
        super().__init__()
        c, k = len(CHANNELS), config.kernel
        self.config = config
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32).reshape(1, c, 1))
        self.register_buffer("std", torch.as_tensor(std, dtype=torch.float32).reshape(1, c, 1))
        self.conv = nn.Sequential(
            nn.Conv1d(c, config.filters, k, padding=k // 2),
            nn.ReLU(),
            nn.Conv1d(config.filters, config.filters, k, padding=k // 2),
            nn.ReLU(),
        )
        self.out = nn.Linear(2 * config.filters, len(CLASSES))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits (N, classes) of windows (N, WINDOW, channels)."""
        h = self.conv((x.transpose(1, 2) - self.mean) / self.std)
        return self.out(torch.cat([h.mean(dim=2), h.amax(dim=2)], dim=1))

    @torch.no_grad()
    def predict(self, windows: np.ndarray) -> np.ndarray:
        """Class indices of windows (N, WINDOW, channels)."""
        self.eval()
        x = torch.from_numpy(_check_windows(windows))
        return self(x).argmax(dim=1).numpy()


def train_net(
    windows: np.ndarray, labels: np.ndarray, config: ContactTypeConfig | None = None, log=None
) -> tuple[ContactTypeNet, dict]:
    """Train :class:`ContactTypeNet`; returns it and ``{"wall_s", "final_loss"}``."""
    config = config or ContactTypeConfig()
    w = _check_windows(windows)
    y = _check_labels(labels, len(w))
    if len(w) < 2:
        raise ValueError("need at least 2 training windows")
    seed_everything(config.seed)
    flat = w.reshape(-1, len(CHANNELS)).astype(np.float64)
    mean, std = flat.mean(axis=0), flat.std(axis=0)
    std = np.where(std > 1e-6, std, 1.0)  # a constant channel passes through unscaled
    model = ContactTypeNet(config, mean, std)
    counts = np.bincount(y, minlength=len(CLASSES)).astype(np.float64)
    weight = torch.tensor(
        np.where(counts > 0, counts.sum() / np.maximum(counts, 1) / len(CLASSES), 0.0),
        dtype=torch.float32,
    )
    loss_fn = nn.CrossEntropyLoss(weight=weight)
    opt = torch.optim.Adam(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=config.epochs)
    x_all, y_all = torch.from_numpy(w), torch.from_numpy(y)
    rng = np.random.default_rng(config.seed)
    t0 = time.perf_counter()
    loss = math.nan
    for epoch in range(config.epochs):
        model.train()
        order = rng.permutation(len(w))
        total = 0.0
        for i in range(0, len(order), config.batch_size):
            idx = torch.from_numpy(order[i : i + config.batch_size])
            opt.zero_grad()
            batch_loss = loss_fn(model(x_all[idx]), y_all[idx])
            check_loss("contact-type net", batch_loss.item(), epoch=epoch,
                       batch=i // config.batch_size)  # fmt: skip
            batch_loss.backward()
            opt.step()
            total += batch_loss.item() * len(idx)
        sched.step()
        loss = total / len(order)
        if log is not None and (epoch + 1) % 10 == 0:
            log(f"epoch {epoch + 1}/{config.epochs}: loss {loss:.4f}")
    return model.eval(), {"wall_s": time.perf_counter() - t0, "final_loss": loss}


def confusion(truth: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """(classes, classes) counts, rows the truth, columns the prediction (pure)."""
    m = np.zeros((len(CLASSES), len(CLASSES)), dtype=np.int64)
    np.add.at(m, (np.asarray(truth, int), np.asarray(pred, int)), 1)
    return m


def save_checkpoint(model: ContactTypeNet, path: str | Path) -> Path:
    """Weights, normalisation and config (tensors and plain values), written atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": CHECKPOINT_FORMAT,
        "config": asdict(model.config),
        "channels": list(CHANNELS),
        "classes": list(CLASSES),
        "state_dict": model.state_dict(),
    }
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)
    return path


def load_checkpoint(path: str | Path) -> ContactTypeNet:
    """A model written by :func:`save_checkpoint` (``weights_only=True``); ValueError on a
    truncated, corrupt or foreign file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint {path} does not exist")
    payload = load_weights(path, "contact-type")
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path} is not a {CHECKPOINT_FORMAT} checkpoint")
    if payload.get("channels") != list(CHANNELS) or payload.get("classes") != list(CLASSES):
        raise ValueError(f"{path} was trained on other channels or classes than this version's")
    try:
        config = ContactTypeConfig(**payload["config"])
        sd = payload["state_dict"]
        model = ContactTypeNet(config, sd["mean"].numpy().ravel(), sd["std"].numpy().ravel())
        model.load_state_dict(sd)
    except (KeyError, TypeError, RuntimeError, ValueError) as err:
        raise ValueError(f"corrupt contact-type checkpoint {path}: {err}") from err
    return model.eval()


def export_runtime(model: ContactTypeNet, path: str | Path) -> Path:
    """The network as :class:`canny_twin.robot.contact_events.ContactTypeRuntime`'s ``.npz``
    (float arrays and a format string: no pickles), for the environments' streaming
    classification without torch."""
    from canny_twin.robot.contact_events import RUNTIME_FORMAT

    sd = {k: v.detach().cpu().numpy() for k, v in model.state_dict().items()}
    arrays = {
        "mean": sd["mean"].ravel(),
        "std": sd["std"].ravel(),
        "w1": sd["conv.0.weight"],
        "b1": sd["conv.0.bias"],
        "w2": sd["conv.2.weight"],
        "b2": sd["conv.2.bias"],
        "w_out": sd["out.weight"],
        "b_out": sd["out.bias"],
    }
    path = Path(path)
    with open(path, "wb") as fh:  # a file object: np.savez would append ".npz" to a name
        np.savez(fh, format=np.array(RUNTIME_FORMAT), **arrays)
    return path
