"""The mobility-aids detector of thesis Sec. 2.3.1: Faster R-CNN with a centroid-depth output.

torchvision's Faster R-CNN (region proposal network, RoI pooling, class scores and class-wise
box regression, class-wise NMS) with one more output after the box head's last fully connected
layer: the centroid depth ``c z_p`` of each proposal, a single linear neuron (Fig. 2.3). Its loss
is Eq. 2.3: ``w_z * sum_k p_z(k) * smoothL1(z_k - z^_k)`` over the sampled proposals, with
``p_z = 0`` for background proposals and for proposals matched to a label without depth (beyond
the sensor's ~8 m range, or seen only in RGB); ``w_z = 10`` (the thesis: "similar to the 2D
bounding box regression weights"). The loss is averaged over the sampled proposals like
torchvision's box loss, so ``w_z`` weighs the same as there. Eq. 2.1/2.2 turn a detection's box
centre and depth into its 3D centroid (:func:`centroids`).

Backbones: ``resnet50`` (ResNet-50-FPN, the thesis' strong backbone) and ``mobilenet`` (MobileNetV3-
Large-FPN, a light one in the place of the thesis' VGG-M and GoogLeNet-xxs, which torchvision
does not ship). Hub weights cannot be downloaded on these machines, so both train **from
scratch** (``weights=None``) on the synthesised dataset; the thesis' networks were pretrained on
ImageNet. The ResNet uses GroupNorm instead of torchvision's frozen BatchNorm (frozen statistics
are meant for pretrained weights; GroupNorm trains from scratch at two images per batch, He et
al., "Rethinking ImageNet Pre-training", 2019).

Training follows the thesis: SGD, momentum 0.9, weight decay 1e-4, two images per batch, 512
sampled RoIs per image (1,024 per minibatch), 2,000 RPN proposals in training, learning rate
0.0025 divided by 10 at 50 % and 67 % of the iterations (the thesis: 30,000 and 40,000 of
60,000), linear warm-up from 1/3 over the first 500 iterations. A GPU is used when one is there.
The inputs are RGB or DepthJet images, 3 channels.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from canny_twin.mobility_classes import CLASSES

NUM_CLASSES = len(CLASSES) + 1  # + background (torchvision's label 0)
DEPTH_WEIGHT = 10.0  # w_z of Eq. 2.3
BACKBONES = ("resnet50", "mobilenet")
MODALITIES = ("rgb", "depthjet")
FORMAT = "canny_twin.people_detector/1"


def _torchvision():
    """torchvision's detection parts, imported on first use: torchvision is the optional extra
    ``vision`` (the default set-up's CPU-only torch 2.13.0 has none that loads)."""
    try:
        import torchvision  # noqa: F401
        from torchvision.models.detection import FasterRCNN
        from torchvision.models.detection import roi_heads as rh
    except (ImportError, RuntimeError) as err:  # RuntimeError: torchvision built for another torch
        raise RuntimeError(
            "the people detector needs torchvision matching the installed torch "
            f"({torch.__version__}): {err}. Install it with `bash run.sh vision` (.venv-vision: "
            "the lock with torch 2.14.1 + torchvision 0.29.1) or `pip install 'canny-twin[vision]'`"
        ) from err
    return FasterRCNN, rh


def torchvision_available() -> bool:
    """Whether the detector can be built here (torchvision imports beside this torch)."""
    try:
        _torchvision()
    except RuntimeError:
        return False
    return True


def depth_loss(pred: torch.Tensor, target: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Eq. 2.3 over sampled proposals: smooth L1 (beta 1) of the depth error where the proposal
    is foreground and its label has a depth (``target`` finite), summed and divided by the number
    of proposals (torchvision's normalisation of the box loss), times w_z."""
    mask = (labels > 0) & torch.isfinite(target)
    if not bool(mask.any()):
        return pred.sum() * 0.0
    err = F.smooth_l1_loss(pred[mask], target[mask], beta=1.0, reduction="sum")
    return DEPTH_WEIGHT * err / max(1, labels.numel())


def _matched_depths(depths: torch.Tensor, matched: torch.Tensor) -> torch.Tensor:
    """Each sampled proposal's label depth: an image with no person in it (torchvision matches its
    proposals to index 0 of an empty label list, all background) gives NaN, which
    :func:`depth_loss` masks."""
    if depths.numel() == 0:
        return torch.full(matched.shape, float("nan"), dtype=torch.float32, device=matched.device)
    return depths[matched]


class _DepthRoIHeads(nn.Module):
    """torchvision's RoIHeads (box branch) plus the centroid-depth output (Fig. 2.3)."""

    def __init__(self, heads, representation: int) -> None:
        super().__init__()
        self.heads = heads
        self.depth = nn.Linear(representation, 1)

    def forward(self, features, proposals, image_shapes, targets=None):
        _, rh = _torchvision()
        h = self.heads
        if self.training:
            proposals, matched, labels, reg_targets = h.select_training_samples(proposals, targets)
        x = h.box_head(h.box_roi_pool(features, proposals, image_shapes))
        class_logits, box_regression = h.box_predictor(x)
        depth = self.depth(x).squeeze(-1)
        if self.training:
            loss_cls, loss_box = rh.fastrcnn_loss(class_logits, box_regression, labels, reg_targets)
            target_z = torch.cat([_matched_depths(t["depths"], m)
                                  for t, m in zip(targets, matched, strict=True)])  # fmt: skip
            loss_z = depth_loss(depth, target_z, torch.cat(labels))
            return [], {"loss_classifier": loss_cls, "loss_box_reg": loss_box, "loss_depth": loss_z}
        return self._postprocess(class_logits, box_regression, depth, proposals, image_shapes), {}

    def _postprocess(self, class_logits, box_regression, depth, proposals, image_shapes):
        """torchvision's postprocess_detections (per-class boxes, score threshold, small boxes
        removed, class-wise NMS, top detections) carrying each proposal's depth along."""
        from torchvision.ops import boxes as box_ops

        h = self.heads
        n_cls = class_logits.shape[-1]
        per_image = [len(p) for p in proposals]
        boxes_all = h.box_coder.decode(box_regression, proposals).split(per_image)
        scores_all = F.softmax(class_logits, -1).split(per_image)
        depth_all = depth.split(per_image)
        out = []
        for boxes, scores, z, shape in zip(boxes_all, scores_all, depth_all, image_shapes,
                                           strict=True):  # fmt: skip
            boxes = box_ops.clip_boxes_to_image(boxes, shape)
            labels = torch.arange(n_cls, device=scores.device).view(1, -1).expand_as(scores)
            z = z.view(-1, 1).expand_as(scores)
            boxes, scores, labels, z = boxes[:, 1:], scores[:, 1:], labels[:, 1:], z[:, 1:]
            boxes, scores = boxes.reshape(-1, 4), scores.reshape(-1)
            labels, z = labels.reshape(-1), z.reshape(-1)
            keep = torch.where(scores > h.score_thresh)[0]
            boxes, scores, labels, z = boxes[keep], scores[keep], labels[keep], z[keep]
            keep = box_ops.remove_small_boxes(boxes, min_size=1e-2)
            boxes, scores, labels, z = boxes[keep], scores[keep], labels[keep], z[keep]
            keep = box_ops.batched_nms(boxes, scores, labels, h.nms_thresh)  # class-wise NMS
            keep = keep[: h.detections_per_img]
            out.append({"boxes": boxes[keep], "scores": scores[keep], "labels": labels[keep],
                        "depths": z[keep]})  # fmt: skip
        return out


def build_detector(
    backbone: str = "mobilenet",
    *,
    min_size: int = 540,
    max_size: int = 960,
    proposals_test: int = 1000,
    proposals_train: int = 2000,
    rois_per_image: int = 512,
) -> nn.Module:
    """An untrained detector (from scratch: no hub weights) for 960 x 540 inputs by default;
    ``proposals_test``: RPN proposals kept per image at test time (Fig. 2.8: 10, 100, 1000);
    ``proposals_train`` and ``rois_per_image``: the thesis' 2,000 and 512 (1,024 per batch of
    two) unless a quick run asks for fewer."""
    if backbone not in BACKBONES:
        raise ValueError(f"backbone must be one of {BACKBONES}, got {backbone!r}")
    FasterRCNN, _ = _torchvision()
    from torchvision.models.detection.backbone_utils import (
        mobilenet_backbone,
        resnet_fpn_backbone,
    )

    if backbone == "resnet50":
        body = resnet_fpn_backbone(backbone_name="resnet50", weights=None, trainable_layers=5,
                                   norm_layer=partial(_group_norm))  # fmt: skip
        anchors = None
    else:
        body = mobilenet_backbone(backbone_name="mobilenet_v3_large", weights=None, fpn=True,
                                  trainable_layers=6)  # fmt: skip
        from torchvision.models.detection.anchor_utils import AnchorGenerator

        sizes = ((32, 64, 128, 256, 512),) * 3
        anchors = AnchorGenerator(sizes, ((0.5, 1.0, 2.0),) * 3)
    model = FasterRCNN(
        body,
        num_classes=NUM_CLASSES,
        min_size=min_size,
        max_size=max_size,
        rpn_anchor_generator=anchors,
        rpn_pre_nms_top_n_train=max(proposals_train, 1000),
        rpn_post_nms_top_n_train=proposals_train,
        rpn_pre_nms_top_n_test=max(proposals_test, 1000),
        rpn_post_nms_top_n_test=proposals_test,
        box_batch_size_per_image=rois_per_image,
        box_score_thresh=0.01,
    )
    representation = model.roi_heads.box_predictor.cls_score.in_features
    model.roi_heads = _DepthRoIHeads(model.roi_heads, representation)
    model.backbone_name = backbone
    return model


def _group_norm(channels: int) -> nn.GroupNorm:
    return nn.GroupNorm(32, channels)


def set_proposals(model: nn.Module, proposals: int) -> None:
    """Keep ``proposals`` RPN proposals per image at test time (Fig. 2.8)."""
    model.rpn._post_nms_top_n["testing"] = int(proposals)
    model.rpn._pre_nms_top_n["testing"] = max(int(proposals), 1000)


# --- data ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Sample:
    """One image and its labels: image (H x W x 3 uint8), boxes (N x 4, x0 y0 x1 y1 px), class
    indices 0..4, centroid depths (NaN: no depth label)."""

    image: np.ndarray
    boxes: np.ndarray
    classes: np.ndarray
    depths: np.ndarray


def to_target(sample: Sample, device) -> dict:
    boxes = torch.as_tensor(sample.boxes, dtype=torch.float32, device=device).reshape(-1, 4)
    return {
        "boxes": boxes,
        "labels": torch.as_tensor(sample.classes, dtype=torch.int64, device=device) + 1,
        "depths": torch.as_tensor(sample.depths, dtype=torch.float32, device=device),
    }


def to_image(image: np.ndarray, device) -> torch.Tensor:
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f"an image must be H x W x 3 uint8, got {image.shape} {image.dtype}")
    # A copy: images read from PNG files are read-only arrays, which torch will not wrap.
    return torch.from_numpy(np.array(image)).to(device).permute(2, 0, 1).float() / 255.0


# --- training ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DetectorConfig:
    backbone: str = "mobilenet"
    modality: str = "rgb"
    iterations: int = 60_000  # the thesis' 60,000
    batch: int = 2
    lr: float = 0.0025
    warmup: int = 500
    seed: int = 0
    min_size: int = 540
    max_size: int = 960
    proposals_train: int = 2000  # the thesis' 2,000 RPN proposals in training
    rois_per_image: int = 512  # the thesis' 1,024 RoIs per minibatch of two images

    def __post_init__(self) -> None:
        if self.backbone not in BACKBONES:
            raise ValueError(f"backbone must be one of {BACKBONES}, got {self.backbone!r}")
        if self.modality not in MODALITIES:
            raise ValueError(f"modality must be one of {MODALITIES}, got {self.modality!r}")
        for name in ("iterations", "batch", "min_size", "max_size", "proposals_train",
                     "rois_per_image"):  # fmt: skip
            if int(getattr(self, name)) < 1:
                raise ValueError(f"DetectorConfig.{name} must be >= 1")
        if not (math.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"DetectorConfig.lr must be > 0, got {self.lr!r}")

    def lr_at(self, it: int) -> float:
        """The thesis' schedule scaled to ``iterations``: warm-up from lr/3, /10 at 1/2, /100
        at 2/3."""
        lr = self.lr
        if it >= self.iterations * 2 // 3:
            lr *= 0.01
        elif it >= self.iterations // 2:
            lr *= 0.1
        if it < self.warmup:
            lr *= 1.0 / 3.0 + (2.0 / 3.0) * it / self.warmup
        return lr


def build_for(config: DetectorConfig) -> nn.Module:
    """The untrained network a configuration describes."""
    return build_detector(config.backbone, min_size=config.min_size, max_size=config.max_size,
                          proposals_train=config.proposals_train,
                          rois_per_image=config.rois_per_image)  # fmt: skip


def device() -> torch.device:
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


def train(
    samples: Callable[[int], Sample],
    n_samples: int,
    config: DetectorConfig = DetectorConfig(),
    *,
    log: Callable[[str], None] = print,
    every: int = 100,
) -> tuple[nn.Module, list[dict]]:
    """Train a detector on ``samples(i)`` for i < n_samples (images drawn in a seeded random
    order); returns the model (on the CPU, eval mode) and the loss history."""
    if n_samples < 1:
        raise ValueError("train needs at least one sample")
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    dev = device()
    model = build_for(config)
    model.to(dev).train()
    params = [p for p in model.parameters() if p.requires_grad]
    opt = torch.optim.SGD(params, lr=config.lr, momentum=0.9, weight_decay=1e-4)
    order = rng.permutation(n_samples)
    history, t0, k = [], time.perf_counter(), 0
    for it in range(config.iterations):
        for g in opt.param_groups:
            g["lr"] = config.lr_at(it)
        images, targets = [], []
        for _ in range(config.batch):
            if k == len(order):
                order, k = rng.permutation(n_samples), 0
            s = samples(int(order[k]))
            k += 1
            images.append(to_image(s.image, dev))
            targets.append(to_target(s, dev))
        losses = model(images, targets)
        total = sum(losses.values())
        if not torch.isfinite(total):
            raise FloatingPointError(f"detector loss is {float(total)} at iteration {it}")
        opt.zero_grad()
        total.backward()
        torch.nn.utils.clip_grad_norm_(params, 10.0)
        opt.step()
        if it % every == 0 or it == config.iterations - 1:
            row = {"iteration": it, "lr": config.lr_at(it), "s": time.perf_counter() - t0,
                   **{k2: v.item() for k2, v in losses.items()}}  # fmt: skip
            history.append(row)
            log(f"  detector {config.backbone}/{config.modality} it {it}: loss {total.item():.3f} "
                f"(z {row['loss_depth']:.3f})")  # fmt: skip
    return model.cpu().eval(), history


@torch.no_grad()
def detect(model: nn.Module, images: Sequence[np.ndarray], *, batch: int = 2) -> list[dict]:
    """Detections per image as numpy: boxes (x0, y0, x1, y1), scores, classes 0..4, depths."""
    model.eval()
    dev = next(model.parameters()).device
    out = []
    for i in range(0, len(images), batch):
        res = model([to_image(im, dev) for im in images[i : i + batch]])
        for r in res:
            out.append({
                "boxes": r["boxes"].cpu().numpy(), "scores": r["scores"].cpu().numpy(),
                "classes": r["labels"].cpu().numpy() - 1, "depths": r["depths"].cpu().numpy(),
            })  # fmt: skip
    return out


def centroids(boxes: np.ndarray, depths: np.ndarray, intr) -> np.ndarray:
    """Eq. 2.1/2.2: the 3D centroids (optical frame) of detections from box centres and depths."""
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 4)
    uv = np.stack([(boxes[:, 0] + boxes[:, 2]) / 2, (boxes[:, 1] + boxes[:, 3]) / 2], -1)
    return intr.backproject(uv, np.asarray(depths, dtype=float))


def save(model: nn.Module, path: str | Path, config: DetectorConfig, extra: dict | None = None):
    """Weights plus the configuration that builds the network (a ``.pt`` of tensors and a
    JSON string: loadable with ``weights_only=True``)."""
    path = Path(path)
    from canny_twin.atomic import atomic_path

    meta = {"format": FORMAT, "config": dataclasses.asdict(config), **(extra or {})}
    with atomic_path(path) as tmp:
        torch.save({"state_dict": model.state_dict(), "meta": json.dumps(meta)}, tmp)
    return path


def load(path: str | Path) -> tuple[nn.Module, DetectorConfig, dict]:
    """A saved detector (ValueError naming the file when it is corrupt or of another kind)."""
    from canny_twin.learners.checkpoints import load_weights

    blob = load_weights(path, "people-detector")
    try:
        meta = json.loads(blob["meta"])
        if meta.get("format") != FORMAT:
            raise ValueError(f"format {meta.get('format')!r}")
        config = DetectorConfig(**meta["config"])
        model = build_for(config)
        model.load_state_dict(blob["state_dict"])
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise ValueError(f"checkpoint {path} is not a {FORMAT} detector: {err}") from err
    return model.eval(), config, meta
