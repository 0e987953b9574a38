"""The collision network of thesis Sec. 4.3: a dilated fully convolutional LeNet, and baselines.

:class:`DilatedFCN` has the exact topology of the public model (Fig. 4.3): conv 5x5 1->6;
conv 5x5 dilation 2, 6->16; conv l x l dilation 4, 16->120 with l = n/4 - 3; conv 2x2 dilation 2,
120->21; conv 2x2, 21->2; ReLU after all but the last. Its receptive field is exactly the patch
size n, so an n x n patch gives one output (patch classification, Fig. 4.2 top) and a padded map
gives one output per cell (segmentation, Fig. 4.2 bottom), at full resolution.

:class:`LeNet` is the original LeNet (two 2x2 poolings) with its fully connected layers
convolutionalised. Classifying every cell's patch one by one is the baseline "LeNet + patch
classification" of Table 4.1 (:func:`segment_patchwise` computes the identical result by shift
and stitch); running it once over the map and upsampling its stride-4 output bilinearly is
"FCN LeNet + bilinear upsample" (:func:`segment_upsampled`).

Training (Sec. 4.3.1): weighted cross-entropy with collision weight w = 2 (Eq. 4.2), SGD with
learning rate 0.025 halved after each epoch, 10 epochs, minibatches of 32. Segmentation
(Sec. 4.3.2): the map is rotated by j * 45 deg, j = 0..7, padded with unknown, segmented in one
pass per rotation, rotated back and fused by the maximum (Eq. 4.3); cells unknown in the input
are restored to unknown.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from canny_twin.checks import check_loss, require_int, require_real
from canny_twin.learners.checkpoints import load_weights
from canny_twin.learners.seeding import seed_everything
from canny_twin.robot.grid_map import UNKNOWN, extract_patches, validate_map

PATCH = 60  # cells: 3 m x 3 m at 0.05 m (Sec. 4.4.2)
COLLISION_WEIGHT = 2.0  # w of Eq. 4.2
LEARNING_RATE = 0.025
EPOCHS = 10
BATCH = 32
ROTATIONS = 8  # theta_j = j * 45 deg (Sec. 4.3.2)


def _check_n(n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, int) or n < 16 or n % 4:
        raise ValueError(f"patch size n must be a multiple of 4 and >= 16, got {n!r}")
    return n


class DilatedFCN(nn.Module):
    """Dilated fully convolutional LeNet (Fig. 4.3); 289,443 parameters at n = 60."""

    arch = "dilated_fcn"

    def __init__(self, n: int = PATCH) -> None:
        super().__init__()
        self.n = _check_n(n)
        l = n // 4 - 3
        self.body = nn.Sequential(
            nn.Conv2d(1, 6, 5),
            nn.ReLU(),
            nn.Conv2d(6, 16, 5, dilation=2),
            nn.ReLU(),
            nn.Conv2d(16, 120, l, dilation=4),
            nn.ReLU(),
            nn.Conv2d(120, 21, 2, dilation=2),
            nn.ReLU(),
            nn.Conv2d(21, 2, 2),
        )

    @property
    def receptive_field(self) -> int:
        """Input cells seen by one output: 1 + sum of (kernel - 1) * dilation."""
        return receptive_field(self.body)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits (B, 2, H - n + 1, W - n + 1) of inputs (B, 1, H, W); (B, 2, 1, 1) for patches."""
        return self.body(x)


class LeNet(nn.Module):
    """The original LeNet (max pooling), fully connected layers as convolutions (FCN, [89])."""

    arch = "lenet"

    def __init__(self, n: int = PATCH) -> None:
        super().__init__()
        self.n = _check_n(n)
        l = n // 4 - 3
        self.body = nn.Sequential(
            nn.Conv2d(1, 6, 5),
            nn.ReLU(),
            nn.MaxPool2d(2),
            nn.Conv2d(6, 16, 5),
            nn.ReLU(),
            nn.MaxPool2d(2),
            nn.Conv2d(16, 120, l),
            nn.ReLU(),
            nn.Conv2d(120, 84, 1),
            nn.ReLU(),
            nn.Conv2d(84, 2, 1),
        )

    @property
    def receptive_field(self) -> int:
        return receptive_field(self.body)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits at stride 4: output (a, b) sees input rows 4a .. 4a + n - 1."""
        return self.body(x)


ARCHS: dict[str, type[nn.Module]] = {"dilated_fcn": DilatedFCN, "lenet": LeNet}


def receptive_field(body: nn.Sequential) -> int:
    """Receptive field of a stack of convolutions and poolings, in input cells."""
    field, stride = 1, 1
    for layer in body:
        if isinstance(layer, (nn.Conv2d, nn.MaxPool2d)):
            k = layer.kernel_size if isinstance(layer.kernel_size, int) else layer.kernel_size[0]
            d = layer.dilation if isinstance(layer.dilation, int) else layer.dilation[0]
            s = layer.stride if isinstance(layer.stride, int) else layer.stride[0]
            field += (k - 1) * d * stride
            stride *= s
    return field


def count_parameters(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)


# --- classification and training -----------------------------------------------------------------


def _as_input(patches: np.ndarray | torch.Tensor, n: int) -> torch.Tensor:
    x = torch.as_tensor(patches)
    if x.dtype not in (torch.float32, torch.float64):
        raise ValueError(f"patches must be float (free 0, unknown 0.5, occupied 1), got {x.dtype}")
    if x.ndim == 3:
        x = x[:, None]
    if x.ndim != 4 or x.shape[1] != 1 or x.shape[2] != n or x.shape[3] != n:
        raise ValueError(f"patches must have shape (N, {n}, {n}), got {tuple(x.shape)}")
    return x.float()


@torch.inference_mode()
def classify_patches(model: nn.Module, patches: np.ndarray, *, batch: int = 1024) -> np.ndarray:
    """Collision probabilities (N,) of patches (N, n, n): one forward pass per patch."""
    x = _as_input(patches, model.n)
    model.eval()
    out = [
        torch.softmax(model(x[i : i + batch]).flatten(2)[:, :, 0], 1)[:, 1]
        for i in range(0, len(x), batch)
    ]
    return torch.cat(out).numpy() if out else np.zeros(0, dtype=np.float32)


FREE_HEADINGS = ("robot", "random")


@dataclass
class TrainConfig:
    """Sec. 4.3.1's training schedule."""

    epochs: int = EPOCHS
    """Passes over the training set."""
    lr: float = LEARNING_RATE
    """Initial SGD learning rate, halved after every epoch."""
    batch: int = BATCH
    """Minibatch size."""
    collision_weight: float = COLLISION_WEIGHT
    """Weight w of the collision class in the cross-entropy (Eq. 4.2)."""
    seed: int = 0
    """Seeds the initial weights and the shuffling."""
    warm_start: bool = False
    """Continue from the model's current weights instead of reinitialising them (the quick
    benchmark's retraining; the thesis retrained from scratch)."""
    free_heading: str = "robot"
    """Heading a free example's patch is cut at: ``"robot"`` the robot's heading it was
    recorded with (the thesis, the public code); ``"random"`` a fresh uniform heading each
    time it is drawn (not in the thesis): a free cell is free seen from any side, and Eq.
    4.3's maximum over eight headings asks the network about every side of every cell. The
    patch source applies it (``canny_twin.studies.collision_maps.patch_source``)."""

    def __post_init__(self) -> None:
        require_int("TrainConfig", "epochs", self.epochs, low=1)
        require_int("TrainConfig", "batch", self.batch, low=1)
        require_int("TrainConfig", "seed", self.seed, low=0)
        require_real("TrainConfig", "lr", self.lr, low=0.0, open_low=True)
        require_real("TrainConfig", "collision_weight", self.collision_weight, low=0.0,
                     open_low=True)  # fmt: skip
        if self.free_heading not in FREE_HEADINGS:
            raise ValueError(
                f"free_heading must be one of {FREE_HEADINGS}, got {self.free_heading!r}"
            )


PatchSource = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def _check_batch(model: nn.Module, patches, labels, *, epoch: int, batch: int) -> None:
    """A training batch: (len, n, n) finite patches of the model's patch size, labels 0 or 1."""
    where = f"epoch {epoch + 1}, batch {batch + 1}"
    p = np.asarray(patches)
    n = getattr(model, "n", None)
    if p.ndim != 3 or (n is not None and p.shape[1:] != (n, n)):
        raise ValueError(f"patches must have shape (len, {n}, {n}) for this model, got "
                         f"{p.shape} ({where})")  # fmt: skip
    if len(np.asarray(labels)) != len(p):
        raise ValueError(f"{len(p)} patches but {len(np.asarray(labels))} labels ({where})")
    if not np.isfinite(p).all():
        raise ValueError(f"patches hold NaN or inf ({where}); occupancy values are 0, 0.5, 1")
    if not np.isin(labels, (0, 1)).all():
        raise ValueError(f"labels must be 0 (free) or 1 (collision) ({where})")


def train(
    model: nn.Module,
    patches_of: PatchSource,
    n_examples: int,
    config: TrainConfig,
    *,
    log: Callable[[str], None] | None = None,
    resume: str | Path | None = None,
) -> dict[str, float]:
    """Train ``model`` on ``n_examples`` examples; ``patches_of(indices)`` returns their patches
    (len, n, n) float32 and labels (len,) int (patches are cut on the fly from the maps; a
    source that draws at random exposes its generator as ``patches_of.rng``).

    ``resume``: a file the state is saved to after every epoch (weights, optimizer, schedule,
    the epoch order's and the source's generators); a run that finds one written for the same
    examples and config continues after its last epoch, with the same result as a run that was
    never interrupted. The caller removes it once the final model is saved.

    Returns figures of the run (final loss, wall seconds, examples per second; a resumed run's
    wall time includes the epochs before the interruption).
    """
    if n_examples < 1:
        raise ValueError("no training examples")
    seed_everything(config.seed)
    rng = np.random.default_rng(config.seed)
    for layer in model.modules():  # same seed, same initial weights regardless of history
        if isinstance(layer, nn.Conv2d) and not config.warm_start:
            layer.reset_parameters()
    optim = torch.optim.SGD(model.parameters(), lr=config.lr, foreach=False)
    sched = torch.optim.lr_scheduler.StepLR(optim, step_size=1, gamma=0.5)
    weight = torch.tensor([1.0, config.collision_weight])
    source_rng = getattr(patches_of, "rng", None)
    key = {"n_examples": int(n_examples), "config": repr(config), "arch": str(model.arch)}
    first, before = 0, 0.0
    if resume is not None:
        state = _read_resume(Path(resume), key, log)
        if state is not None:
            model.load_state_dict(state["model"])
            optim.load_state_dict(state["optim"])
            sched.load_state_dict(state["sched"])
            rng.bit_generator.state = state["rng"]
            if source_rng is not None and state["source_rng"] is not None:
                source_rng.bit_generator.state = state["source_rng"]
            first, before = int(state["epoch"]), float(state["wall_s"])
            if log is not None:
                log(f"resumed after epoch {first}/{config.epochs} from {Path(resume).name}")
    start = time.perf_counter() - before
    loss_sum, seen = 0.0, 0
    model.train()
    for epoch in range(first, config.epochs):
        order = rng.permutation(n_examples)
        loss_sum, seen = 0.0, 0
        for lo in range(0, n_examples, config.batch):
            idx = order[lo : lo + config.batch]
            patches, labels = patches_of(idx)
            _check_batch(model, patches, labels, epoch=epoch, batch=lo // config.batch)
            x = torch.from_numpy(np.ascontiguousarray(patches, dtype=np.float32))[:, None]
            y = torch.from_numpy(np.asarray(labels, dtype=np.int64))
            logits = model(x).flatten(1)
            loss = F.cross_entropy(logits, y, weight=weight)
            optim.zero_grad(set_to_none=True)
            loss.backward()
            optim.step()
            value = float(loss.detach())
            check_loss(f"collision {getattr(model, 'arch', 'model')}", value, epoch=epoch,
                       batch=lo // config.batch)  # fmt: skip
            loss_sum += value * len(idx)
            seen += len(idx)
        sched.step()
        if resume is not None:
            _write_resume(Path(resume), {
                **key, "epoch": epoch + 1, "wall_s": time.perf_counter() - start,
                "model": model.state_dict(), "optim": optim.state_dict(),
                "sched": sched.state_dict(), "rng": rng.bit_generator.state,
                "source_rng": None if source_rng is None else source_rng.bit_generator.state,
                "loss_sum": loss_sum, "seen": seen,
            })  # fmt: skip
        if log is not None:
            log(f"epoch {epoch + 1}/{config.epochs}: loss {loss_sum / seen:.4f}")
    if seen == 0 and first > 0:  # resumed after the last epoch: its loss is the saved one
        loss_sum, seen = float(state["loss_sum"]), int(state["seen"])
    wall = time.perf_counter() - start
    model.eval()
    return {
        "loss": loss_sum / max(seen, 1),
        "wall_s": wall,
        "examples_per_s": config.epochs * n_examples / wall,
    }


def _write_resume(path: Path, state: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    torch.save(state, tmp)
    tmp.replace(path)


def _read_resume(path: Path, key: dict, log) -> dict | None:
    """The saved state if ``path`` holds one of this run (same examples, config and network);
    None (and a log line saying why) for a missing, foreign or damaged file."""
    if not path.is_file():
        return None
    try:
        state = torch.load(path, weights_only=True, map_location="cpu")
        if any(state.get(k) != v for k, v in key.items()):
            raise ValueError("it was written for other examples, config or network")
        return state
    except Exception as err:  # torch's unpickler raises many kinds: a bad file is not resumed
        if log is not None:
            log(f"not resuming from {path.name} ({err}); training from the start")
        return None


# --- checkpoints -------------------------------------------------------------------------------


def save_checkpoint(model: nn.Module, path: str | Path) -> Path:
    """Weights and architecture (tensors and plain values only), written atomically."""
    path = Path(path)
    state = {"arch": model.arch, "n": torch.tensor(model.n), "state_dict": model.state_dict()}
    tmp = path.with_name(path.name + ".tmp")
    torch.save(state, tmp)
    tmp.replace(path)
    return path


def load_checkpoint(path: str | Path) -> nn.Module:
    """The model of a checkpoint, loaded with ``weights_only=True``; ValueError on a missing,
    truncated or foreign file."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"checkpoint {path} does not exist")
    state = load_weights(path, "collision-network")
    if not isinstance(state, dict) or state.get("arch") not in ARCHS or "state_dict" not in state:
        raise ValueError(f"checkpoint {path} is not a collision-network checkpoint")
    model = ARCHS[state["arch"]](int(state["n"]))
    try:
        model.load_state_dict(state["state_dict"])
    except RuntimeError as err:
        raise ValueError(f"checkpoint {path} does not match its architecture: {err}") from err
    return model.eval()


# --- segmentation (Sec. 4.3.2) -----------------------------------------------------------------


@dataclass(frozen=True)
class _Rotation:
    """Nearest-cell resampling of a map into the frame rotated by theta and back.

    Rotated cell (a, b) holds the map at z0 + R(theta) (b + 1/2, a + 1/2) (cell units), so the
    network output there is the prediction for that point at heading theta (see
    :func:`canny_twin.robot.grid_map.extract_patches`). Exact for multiples of 90 degrees.
    """

    theta: float
    shape: tuple[int, int]
    rot_shape: tuple[int, int]
    src: np.ndarray  # flat source index into the map per rotated cell, -1 outside
    back: np.ndarray  # flat rotated index per map cell

    @classmethod
    def make(cls, shape: tuple[int, int], theta: float) -> _Rotation:
        h, w = shape
        c, s = math.cos(theta), math.sin(theta)
        c, s = (
            (round(c) if abs(c - round(c)) < 1e-12 else c),
            (round(s) if abs(s - round(s)) < 1e-12 else s),
        )
        rw = math.ceil(abs(c) * w + abs(s) * h - 1e-9)
        rh = math.ceil(abs(s) * w + abs(c) * h - 1e-9)
        z0 = np.array([w / 2 - (c * rw / 2 - s * rh / 2), h / 2 - (s * rw / 2 + c * rh / 2)])
        b, a = np.meshgrid(np.arange(rw) + 0.5, np.arange(rh) + 0.5)
        u = z0[0] + c * b - s * a
        v = z0[1] + s * b + c * a
        col, row = np.floor(u).astype(np.int64), np.floor(v).astype(np.int64)
        inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
        src = np.where(inside, row * w + col, -1)
        cc, rr = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
        du, dv = cc - z0[0], rr - z0[1]
        bb = np.rint(c * du + s * dv - 0.5).astype(np.int64).clip(0, rw - 1)
        aa = np.rint(-s * du + c * dv - 0.5).astype(np.int64).clip(0, rh - 1)
        return cls(theta, (h, w), (rh, rw), src.ravel(), (aa * rw + bb).ravel())

    def forward(self, occupancy: np.ndarray) -> np.ndarray:
        flat = occupancy.ravel()
        out = np.where(self.src >= 0, flat[np.maximum(self.src, 0)], np.float32(UNKNOWN))
        return out.reshape(self.rot_shape).astype(np.float32, copy=False)

    def backward(self, rotated: np.ndarray) -> np.ndarray:
        return rotated.ravel()[self.back].reshape(self.shape)

    def point(self, a: int, b: int) -> tuple[float, float]:
        """Cell-unit map point (x, y) of rotated cell (a, b)."""
        h, w = self.shape
        rh, rw = self.rot_shape
        c, s = math.cos(self.theta), math.sin(self.theta)
        z0 = (w / 2 - (c * rw / 2 - s * rh / 2), h / 2 - (s * rw / 2 + c * rh / 2))
        return (z0[0] + c * (b + 0.5) - s * (a + 0.5), z0[1] + s * (b + 0.5) + c * (a + 0.5))


_ROT_CACHE: dict[tuple[tuple[int, int], int, int], _Rotation] = {}


def rotation(shape: tuple[int, int], j: int, rotations: int = ROTATIONS) -> _Rotation:
    """The (cached) resampling for theta_j = j * 360 / rotations degrees."""
    key = (tuple(shape), j, rotations)
    if key not in _ROT_CACHE:
        _ROT_CACHE[key] = _Rotation.make(tuple(shape), 2.0 * math.pi * j / rotations)
    return _ROT_CACHE[key]


def _pad(x: torch.Tensor, n: int, extra: tuple[int, int] = (0, 0)) -> torch.Tensor:
    """Pad (B, 1, H, W) with unknown: n/2 before, n/2 - 1 (+ extra) after each axis."""
    h = n // 2
    return F.pad(x, (h, h - 1 + extra[1], h, h - 1 + extra[0]), value=UNKNOWN)


_DFT_CACHE: dict[tuple, tuple[torch.Tensor, ...]] = {}


def _dft_matrices(n: int, m: int, k: int) -> tuple[torch.Tensor, ...]:
    """Real matrices of the 2-D DFT of an n x m image and of the inverse DFT restricted to the
    valid (n - k + 1) x (m - k + 1) outputs of a k x k correlation (float32, cached)."""
    key = (n, m, k)
    if key not in _DFT_CACHE:
        ho, wo, mf = n - k + 1, m - k + 1, m // 2 + 1
        g = torch.arange(n, dtype=torch.float64)
        f = torch.arange(mf, dtype=torch.float64)
        a = 2 * math.pi * torch.outer(g, g) / n
        c, s = torch.cos(a), torch.sin(a)
        rows_fwd = torch.cat([torch.cat([c, s], 1), torch.cat([-s, c], 1)])  # (2n, 2n)
        a = 2 * math.pi * torch.outer(torch.arange(m, dtype=torch.float64), f) / m
        cols_fwd = torch.cat([torch.cos(a), -torch.sin(a)], 1)  # (m, 2 mf): re | im
        a = 2 * math.pi * torch.outer(g[:ho], g) / n
        c, s = torch.cos(a) / n, torch.sin(a) / n
        # (ho re|im, re|im n): row i of the output interleaves its real and imaginary part
        rows_inv = torch.stack([torch.cat([c, -s], 1), torch.cat([s, c], 1)], 1)
        rows_inv = rows_inv.reshape(2 * ho, 2 * n)
        weight = torch.full((mf,), 2.0, dtype=torch.float64)
        weight[0] = 1.0
        if m % 2 == 0:
            weight[-1] = 1.0  # the Nyquist column appears once in a real spectrum
        a = 2 * math.pi * torch.outer(f, torch.arange(wo, dtype=torch.float64)) / m
        cols_inv = torch.cat([weight[:, None] * torch.cos(a), -weight[:, None] * torch.sin(a)]) / m
        if len(_DFT_CACHE) >= 16:
            _DFT_CACHE.clear()
        _DFT_CACHE[key] = tuple(
            t.float().contiguous() for t in (rows_fwd, cols_fwd, rows_inv, cols_inv.T)
        )
    return _DFT_CACHE[key]


_KERNEL_DFT: dict[tuple, torch.Tensor] = {}


def _kernel_dft(conv: nn.Conv2d, n: int, m: int) -> torch.Tensor:
    """Per frequency of an n x m sub-image, the real (2C, O) matrices (2, n mf, 2C, O) that
    multiply a spectrum row (re | im over the input channels) into the real and the imaginary
    part of the correlation's spectrum."""
    weight = conv.weight
    try:
        version = weight._version
    except RuntimeError:  # an inference tensor: never modified in place
        version = -1
    key = (id(conv), version, weight.data_ptr(), n, m)
    kmat = _KERNEL_DFT.get(key)
    if kmat is None:
        mf = m // 2 + 1
        spec = torch.fft.fft2(weight.detach().double(), s=(n, m))[..., :mf]  # (O, C, n, mf)
        kr, ki = spec.real.permute(2, 3, 1, 0), spec.imag.permute(2, 3, 1, 0)  # (n, mf, C, O)
        # correlation: Y = X conj(K) = (Xr Kr + Xi Ki) + i (Xi Kr - Xr Ki)
        kmat = torch.stack([torch.cat([kr, ki], 2), torch.cat([-ki, kr], 2)])  # re, im outputs
        kmat = kmat.reshape(2, n * mf, 2 * weight.shape[1], weight.shape[0]).float().contiguous()
        if len(_KERNEL_DFT) >= 8:
            _KERNEL_DFT.clear()
        _KERNEL_DFT[key] = kmat
    return kmat


def dft_conv2d(x: torch.Tensor, conv: nn.Conv2d) -> torch.Tensor:
    """``conv(x)`` (valid, stride 1, dilation d) through the discrete Fourier transform, every
    transform a matrix product (float32; same result up to rounding, about 1e-6 relative).

    The dilated l x l layer costs 16 x 120 x 144 multiply-adds per output cell directly, nearly
    all of the segmentation time on a CPU. A dilation-d convolution is d^2 independent dense
    correlations of the polyphase sub-images x[a::d, b::d]; each is one (2C x 2O) product per
    frequency of the sub-image's DFT. The DFTs are matrix products with cached cos/sin
    matrices, the inverse only over the valid outputs (a circular correlation of the sub-image
    leaves those untouched), so about 10x fewer operations than the direct convolution, all of
    them in large GEMMs."""
    weight = conv.weight
    d = conv.dilation[0]
    o, c, k, _ = weight.shape
    b, _, h, w = x.shape
    n, m = -(-h // d), -(-w // d)
    if n < k or m < k:
        raise ValueError(f"input {h} x {w} is smaller than the layer's receptive field")
    ho, wo, mf = n - k + 1, m - k + 1, m // 2 + 1
    rows_fwd, cols_fwd, rows_inv, cols_inv_t = _dft_matrices(n, m, k)
    kmat = _kernel_dft(conv, n, m)
    bp = b * d * d
    x = F.pad(x, (0, m * d - w, 0, n * d - h))
    # phases (b d d, c, n, m) -> DFT along columns: (b d d, c, n, re|im, mf)
    phases = x.reshape(b, c, n, d, m, d).permute(0, 3, 5, 1, 2, 4).reshape(-1, m)
    spec = (phases @ cols_fwd).reshape(bp, c, n, 2, mf).permute(3, 2, 4, 0, 1)
    # DFT along rows, the real and imaginary parts stacked: (n mf, b d d, re|im c)
    spec = (rows_fwd @ spec.reshape(2 * n, -1)).reshape(2, n, mf, bp, c)
    spec = spec.permute(1, 2, 3, 0, 4).reshape(n * mf, bp, 2 * c)
    y = torch.empty(2, n * mf, bp, o)  # the correlation's spectrum, re and im stacked
    torch.bmm(spec, kmat[0], out=y[0])
    torch.bmm(spec, kmat[1], out=y[1])
    y[0, :mf].view(mf, bp, o)[0] += conv.bias * (n * m)  # the bias is the DC component
    # inverse DFT along rows, valid rows only: (ho, re|im, mf, b d d o)
    z = (rows_inv @ y.view(2 * n, mf * bp * o)).view(ho, 2 * mf, bp * o)
    # inverse real DFT along columns, valid columns only: (ho, wo, b, d, d, o)
    out = torch.matmul(cols_inv_t, z).view(ho, wo, b, d, d, o)
    out = out.permute(2, 0, 3, 1, 4, 5).reshape(b, ho * d, wo * d, o)
    kk = (k - 1) * d + 1
    out = out[:, : h - kk + 1, : w - kk + 1]
    return out.permute(0, 3, 1, 2)  # channels_last memory layout


def _probability(logits: torch.Tensor) -> torch.Tensor:
    return torch.softmax(logits, dim=1)[:, 1]


FUSIONS = ("max", "mean")  # "max" is Eq. 4.3; "mean" is an alternative the benchmark reports


def _fuse(
    occupancy: np.ndarray,
    per_rotation: list[np.ndarray],
    restore_unknown: bool,
    fuse: str = "max",
) -> np.ndarray:
    if fuse not in FUSIONS:
        raise ValueError(f"fuse must be one of {FUSIONS}, got {fuse!r}")
    fused = np.maximum.reduce(per_rotation) if fuse == "max" else np.mean(per_rotation, axis=0)
    if restore_unknown:
        fused = np.where(occupancy == np.float32(UNKNOWN), np.float32(UNKNOWN), fused)
    return fused.astype(np.float32)


def _bounds(mask: np.ndarray) -> tuple[int, int, int, int] | None:
    """(r0, r1, c0, c1) bounding box of the True cells of ``mask`` (None when there are none)."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if not len(rows):
        return None
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


def _forward_map(model: DilatedFCN, x: torch.Tensor, method: str) -> torch.Tensor:
    """Collision probabilities (B, H - n + 1, W - n + 1) of padded maps (B, 1, H, W)."""
    body = model.body
    if method == "direct":
        return _probability(body(x))
    x = body[3](body[2](body[1](body[0](x))))
    x = body[5](dft_conv2d(x, body[4]))  # channels_last: the 2 x 2 layers run on it as is
    return _probability(body[8](body[7](body[6](x))))


@torch.inference_mode()
def segment_rotations(
    model: nn.Module,
    occupancy: np.ndarray,
    *,
    rotations: int = ROTATIONS,
    needed: np.ndarray | None = None,
    method: str = "dft",
) -> list[np.ndarray]:
    """Per-rotation collision maps of the dilated FCN, each rotated back to the map frame.

    The rotated maps of the same shape (the axis-aligned rotations, the diagonal ones) go
    through the network as one batch, cropped to the bounding box of the cells of ``needed``
    (default: all) in any of them; other cells read 0. ``method`` ``"dft"`` runs the l x l
    layer through :func:`dft_conv2d` (the default: about 3x faster on a CPU), ``"direct"``
    runs the plain modules.
    """
    occupancy = validate_map(occupancy)
    if method not in ("dft", "direct"):
        raise ValueError(f"method must be 'dft' or 'direct', got {method!r}")
    model.eval()
    n = model.n
    needed_flat = np.ones(occupancy.size, bool) if needed is None else needed.ravel()
    groups: dict[tuple[int, int], list[int]] = {}
    rots = [rotation(occupancy.shape, j, rotations) for j in range(rotations)]
    for j, rot in enumerate(rots):
        groups.setdefault(rot.rot_shape, []).append(j)
    out: list[np.ndarray] = [np.zeros(occupancy.shape, np.float32)] * rotations
    for shape, members in groups.items():
        mask = np.zeros(shape[0] * shape[1], bool)
        for j in members:
            mask[rots[j].back[needed_flat]] = True
        box = _bounds(mask.reshape(shape))
        if box is None:
            continue
        r0, r1, c0, c1 = box
        batch = np.stack([rots[j].forward(occupancy) for j in members])[:, None]
        x = _pad(torch.from_numpy(batch), n)[:, :, r0 : r1 + n - 1, c0 : c1 + n - 1]
        prob = np.zeros((len(members), *shape), dtype=np.float32)
        prob[:, r0:r1, c0:c1] = _forward_map(model, x.contiguous(), method).numpy()
        for k, j in enumerate(members):
            out[j] = rots[j].backward(prob[k])
    return out


def segment(
    model: nn.Module,
    occupancy: np.ndarray,
    *,
    rotations: int = ROTATIONS,
    restore_unknown: bool = True,
    fuse: str = "max",
) -> np.ndarray:
    """Collision map of a ternary occupancy map with the dilated FCN (Sec. 4.3.2).

    ``fuse`` combines the eight per-rotation maps: ``"max"`` takes the largest probability of
    a cell, as Eq. 4.3 does; ``"mean"`` averages them (not in the thesis: a cell is then a
    collision only if the headings agree, which the benchmark reports beside Eq. 4.3)."""
    return segment_fusions(
        model, occupancy, (fuse,), rotations=rotations, restore_unknown=restore_unknown
    )[fuse]


def segment_fusions(
    model: nn.Module,
    occupancy: np.ndarray,
    fusions: Sequence[str] = FUSIONS,
    *,
    rotations: int = ROTATIONS,
    restore_unknown: bool = True,
) -> dict[str, np.ndarray]:
    """:func:`segment` for several ``fusions`` from one pass of the network per rotation (the
    benchmarks report Eq. 4.3's maximum beside the mean)."""
    if not isinstance(model, DilatedFCN):
        raise ValueError("segment() needs a DilatedFCN; use segment_patchwise/segment_upsampled")
    for fuse in fusions:
        if fuse not in FUSIONS:
            raise ValueError(f"fuse must be one of {FUSIONS}, got {fuse!r}")
    occupancy = validate_map(occupancy)
    needed = occupancy != np.float32(UNKNOWN) if restore_unknown else None
    per = segment_rotations(model, occupancy, rotations=rotations, needed=needed)
    return {fuse: _fuse(occupancy, per, restore_unknown, fuse) for fuse in fusions}


def _lenet_rotations(
    model: LeNet,
    occupancy: np.ndarray,
    rotations: int,
    one: Callable[[torch.Tensor, tuple[int, int]], torch.Tensor],
) -> list[np.ndarray]:
    out = []
    for j in range(rotations):
        rot = rotation(occupancy.shape, j, rotations)
        x = torch.from_numpy(rot.forward(occupancy))[None, None]
        out.append(rot.backward(one(x, rot.rot_shape).numpy()))
    return out


@torch.inference_mode()
def segment_patchwise(
    model: LeNet, occupancy: np.ndarray, *, rotations: int = ROTATIONS, restore_unknown: bool = True
) -> np.ndarray:
    """ "LeNet + patch classification": every cell classified from its own patch. Computed by
    shift and stitch (16 strided passes), which gives exactly the patch-by-patch outputs; the
    benchmark times true patch-by-patch classification separately."""
    occupancy = validate_map(occupancy)
    model.eval()

    def one(x: torch.Tensor, shape: tuple[int, int]) -> torch.Tensor:
        h, w = shape
        padded = _pad(x, model.n, (3, 3))
        full = torch.empty(h, w)
        for dy in range(4):
            for dx in range(4):
                p = _probability(model(padded[:, :, dy:, dx:]))[0]
                rows, cols = full[dy::4, dx::4].shape
                full[dy::4, dx::4] = p[:rows, :cols]
        return full

    return _fuse(occupancy, _lenet_rotations(model, occupancy, rotations, one), restore_unknown)


@torch.inference_mode()
def segment_upsampled(
    model: LeNet, occupancy: np.ndarray, *, rotations: int = ROTATIONS, restore_unknown: bool = True
) -> np.ndarray:
    """ "FCN LeNet + bilinear upsample": one strided pass, outputs at every 4th cell,
    upsampled bilinearly to every cell."""
    occupancy = validate_map(occupancy)
    model.eval()

    def one(x: torch.Tensor, shape: tuple[int, int]) -> torch.Tensor:
        h, w = shape
        kh, kw = -(-(h - 1) // 4) + 1, -(-(w - 1) // 4) + 1
        p = _probability(model(_pad(x, model.n, (4 * kh - h, 4 * kw - w))))[:, None]
        p = p[:, :, :kh, :kw]
        up = F.interpolate(
            p, size=(4 * (kh - 1) + 1, 4 * (kw - 1) + 1), mode="bilinear", align_corners=True
        )
        return up[0, 0, :h, :w]

    return _fuse(occupancy, _lenet_rotations(model, occupancy, rotations, one), restore_unknown)


def patches_for_cells(
    occupancy: np.ndarray, rows: np.ndarray, cols: np.ndarray, theta: float, n: int = PATCH
) -> np.ndarray:
    """Patches of map cells at heading ``theta`` (cell-centred poses in cell units)."""
    poses = np.column_stack(
        [np.asarray(cols) + 0.5, np.asarray(rows) + 0.5, np.full(len(rows), theta)]
    )
    return extract_patches(occupancy, None, poses, n, in_cells=True)  # type: ignore[arg-type]
