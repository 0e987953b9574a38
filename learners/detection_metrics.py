"""People-detection metrics of thesis Ch. 2 (Sec. 2.3.1, 2.3.2, 2.4.2, 2.4.3), numpy only.

What: the metrics with which the thesis evaluates the mobility-aids detector and the tracking
framework, on plain per-image arrays (:class:`ImageDetections`, :class:`ImageLabels`):

* the Pascal VOC 2010 average precision per class and its mean, mAP (Table 2.2), optionally with
  the thesis' centroid-depth rule (Sec. 2.4.2), and the mAP as a function of the depth-error
  threshold (Fig. 2.6); the depth errors of the paired detections (Fig. 2.7);
* the class confidence threshold where the class precision equals the class AP (Sec. 2.3.1), with
  which the detections handed to the tracker are chosen (Sec. 2.4.3);
* precision, recall, F1 and the mean absolute centroid-depth error of thresholded detections
  (Sec. 2.4.3, Fig. 2.9 and 2.10);
* the class-agnostic confusion counts (label class x detected class, plus "missed" and "false
  detection") from which the tracker's HMM measurement model is estimated (Sec. 2.3.2: "The number
  of detections for one class given a certain label determines the measurement model").

Why here and not reused: the only AP in the repository, ``canny_twin.studies.collision_maps.
average_precision`` (Table 4.1), is the step (non-interpolated, sklearn) area over pixel scores,
not the VOC 2010 all-points *interpolated* envelope over IoU-paired boxes, and a learner must not
import a study anyway; so the VOC 2010 AP is written here (:func:`voc2010_ap`).

Pairing (Sec. 2.4.2, "We followed the Pascal VOC 2010 evaluation [37] ... paired each detection to
the ground truth example with the highest 2D bounding box intersection over union above a threshold
of 0.5. The detections were paired with decreasing confidence, and each label could only be paired
to one detection"), done per class exactly as the VOC devkit does: detections are taken by
decreasing confidence; each one looks at the label of its class in its image with the highest IoU
(already paired or not); if that IoU is > :data:`IOU_THRESHOLD` and the label is free, they pair
(true positive); if that label is already paired, the detection is a false positive (a duplicate),
even when a second, free label also overlaps it by more than 0.5; a detection whose best label is
flagged ``ignore`` (VOC "difficult") is ignored, and ignored labels are not counted.

Depth rule (Sec. 2.4.2), applied on top of that *one* 2D pairing, for a depth-error threshold t:

* a detection paired to a label with a depth is a true positive only if |z_pred - z_true| < t;
  otherwise it is a false positive and its label stays a false negative. The label is still used
  up by that pairing (a lower-confidence detection of the same person is a duplicate, not a second
  chance): the thesis applies the depth test to the pairs, and keeping the pairing independent of t
  makes the mAP non-decreasing in t;
* a detection paired to a label without depth (NaN: e.g. beyond the sensor's ~8 m range, the same
  labels for which Sec. 2.3.1 deactivates the centroid depth loss) is ignored, neither TP nor FP,
  and its label leaves the count of positives; an *unpaired* label without depth still counts as a
  false negative, so the depth mAP differs from the 2D mAP even as t -> infinity;
* unpaired detections are false positives and unpaired labels false negatives, whatever t.

(The thesis says depth-failing detections "were regarded as false negatives"; here their labels
are the false negatives and the detections themselves false positives, as in any AP where a
detection is either a TP or an FP.) t = None is the plain 2D AP.

Conventions: boxes are (x0, y0, x1, y1) in continuous pixel coordinates, area (x1-x0)(y1-y0) (no
VOC "+1" pixel); depths in metres; class ids are non-negative integers; equal confidences keep
the input order (image by image, detection by detection), as the devkit's sort does.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "DEFAULT_DEPTH_THRESHOLDS",
    "DEPTH_THRESHOLD",
    "IOU_THRESHOLD",
    "ClassMatches",
    "ImageDetections",
    "ImageLabels",
    "average_precision",
    "class_thresholds",
    "confusion_counts",
    "depth_errors",
    "evaluate",
    "image_passes",
    "iou",
    "map_vs_depth_threshold",
    "match_class",
    "precision_equals_ap_threshold",
    "precision_recall_f1",
    "voc2010_ap",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: A detection and a label pair only above this 2D IoU (Sec. 2.4.2, VOC: strictly greater).
IOU_THRESHOLD = 0.5
#: The depth-error threshold of Table 2.2's "0.5 m" rows, metres.
DEPTH_THRESHOLD = 0.5
#: Table 2.2: the 2D AP (None) and the AP at a 0.5 m depth-error threshold.
DEFAULT_DEPTH_THRESHOLDS: tuple[float | None, ...] = (None, DEPTH_THRESHOLD)

# Outcome of a detection in the 2D pairing (ClassMatches.status).
PAIRED = 0  # paired to a free, counted label: a 2D true positive
FALSE = 1  # no label above the IoU threshold, or its best label was already paired
IGNORED = 2  # its best label is flagged ignore (VOC "difficult")

ScoreThresholds = float | Mapping[int, float] | None


# --- inputs ------------------------------------------------------------------------------------


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)  # own the data, so freezing cannot touch the caller's array
    a.flags.writeable = False
    return a


def _boxes(boxes: ArrayLike, what: str) -> FloatArray:
    b = np.asarray(boxes, dtype=float)
    if b.size == 0:
        b = b.reshape(0, 4)  # [] or an empty list of boxes: no boxes in this image
    if b.ndim != 2 or b.shape[1] != 4:
        raise ValueError(f"{what}: boxes must be (N, 4) as x0, y0, x1, y1; got shape {b.shape}")
    if not np.isfinite(b).all():
        bad = int(np.flatnonzero(~np.isfinite(b).all(axis=1))[0])
        raise ValueError(f"{what}: box {bad} is not finite: {b[bad].tolist()}")
    inverted = (b[:, 2] < b[:, 0]) | (b[:, 3] < b[:, 1])
    if inverted.any():
        bad = int(np.flatnonzero(inverted)[0])
        raise ValueError(f"{what}: box {bad} has x1 < x0 or y1 < y0: {b[bad].tolist()}")
    return b


def _vector(x: ArrayLike, n: int, what: str, name: str, dtype: type = float) -> np.ndarray:
    v = np.asarray(x, dtype=dtype)
    if v.size == 0 and n == 0:
        v = v.reshape(0)
    if v.shape != (n,):
        raise ValueError(f"{what}: {name} must have shape ({n},) like the boxes; got {v.shape}")
    return v


def _classes(x: ArrayLike, n: int, what: str) -> IntArray:
    c = _vector(x, n, what, "classes")
    if not np.isfinite(c).all() or (c != np.round(c)).any() or (c < 0).any():
        raise ValueError(f"{what}: classes must be non-negative integers; got {c.tolist()}")
    return c.astype(np.int64)


@dataclass(frozen=True)
class ImageDetections:
    """The detections of one image: boxes (N, 4), confidences (N,), class ids (N,) and predicted
    centroid depths (N,) in m (None: the detector has no depth output; NaN depths then fail
    every depth threshold). Arrays are copied and made read-only."""

    boxes: FloatArray
    scores: FloatArray
    classes: IntArray
    depths: FloatArray | None = None

    def __post_init__(self) -> None:
        what = "ImageDetections"
        boxes = _boxes(self.boxes, what)
        n = len(boxes)
        scores = _vector(self.scores, n, what, "scores")
        if not np.isfinite(scores).all():
            raise ValueError(f"{what}: scores must be finite; got {scores.tolist()}")
        if self.depths is None:
            depths = np.full(n, np.nan)
        else:
            depths = _vector(self.depths, n, what, "depths")
            if not np.isfinite(depths).all():
                raise ValueError(f"{what}: predicted depths must be finite; use depths=None")
        object.__setattr__(self, "boxes", _frozen(boxes))
        object.__setattr__(self, "scores", _frozen(scores))
        object.__setattr__(self, "classes", _frozen(_classes(self.classes, n, what)))
        object.__setattr__(self, "depths", _frozen(depths))

    def __len__(self) -> int:
        return len(self.boxes)


@dataclass(frozen=True)
class ImageLabels:
    """The ground truth of one image: boxes (M, 4), class ids (M,), true centroid depths (M,) in m
    with NaN where a label has none (beyond the sensor's range, Sec. 2.3.1 and 2.4.1; None: no
    label has one), and an optional ``ignore`` flag (M,) (VOC "difficult": neither counted nor
    penalised). Arrays are copied and made read-only."""

    boxes: FloatArray
    classes: IntArray
    depths: FloatArray | None = None
    ignore: BoolArray | None = field(default=None)

    def __post_init__(self) -> None:
        what = "ImageLabels"
        boxes = _boxes(self.boxes, what)
        m = len(boxes)
        if self.depths is None:
            depths = np.full(m, np.nan)
        else:
            depths = _vector(self.depths, m, what, "depths")
            if np.isinf(depths).any():
                raise ValueError(f"{what}: depths must be finite or NaN (no depth); got inf")
        if self.ignore is None:
            ignore = np.zeros(m, dtype=bool)
        else:
            raw = np.asarray(self.ignore)
            if raw.size and raw.dtype != np.bool_:
                raise ValueError(f"{what}: ignore must be booleans; got dtype {raw.dtype}")
            ignore = _vector(raw, m, what, "ignore", dtype=bool)
        object.__setattr__(self, "boxes", _frozen(boxes))
        object.__setattr__(self, "classes", _frozen(_classes(self.classes, m, what)))
        object.__setattr__(self, "depths", _frozen(depths))
        object.__setattr__(self, "ignore", _frozen(ignore))

    def __len__(self) -> int:
        return len(self.boxes)


def _pairs(
    images_det: Sequence[ImageDetections], images_lab: Sequence[ImageLabels]
) -> list[tuple[ImageDetections, ImageLabels]]:
    if len(images_det) != len(images_lab):
        raise ValueError(
            f"need one ImageLabels per ImageDetections; got {len(images_det)} detection images "
            f"and {len(images_lab)} label images"
        )
    for i, (d, lab) in enumerate(zip(images_det, images_lab, strict=True)):
        if not isinstance(d, ImageDetections) or not isinstance(lab, ImageLabels):
            raise ValueError(f"image {i}: expected ImageDetections and ImageLabels")
    return list(zip(images_det, images_lab, strict=True))


def _check_depth_threshold(t: float | None) -> None:
    if t is not None and not (t >= 0):  # also rejects NaN
        raise ValueError(f"depth threshold must be None (2D) or >= 0 m; got {t}")


# --- IoU and the VOC 2010 AP -------------------------------------------------------------------


def iou(boxes_a: ArrayLike, boxes_b: ArrayLike) -> FloatArray:
    """Pairwise intersection over union (N, M) of boxes (N, 4) and (M, 4) as x0, y0, x1, y1.

    Two zero-area boxes have IoU 0 (there is no union to overlap)."""
    a, b = _boxes(boxes_a, "iou boxes_a"), _boxes(boxes_b, "iou boxes_b")
    w = np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0])
    h = np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1])
    inter = np.clip(w, 0.0, None) * np.clip(h, 0.0, None)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    union = area_a[:, None] + area_b[None, :] - inter
    return np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)


def voc2010_ap(tp_flags: ArrayLike, n_labels: int) -> float:
    """Pascal VOC 2010 AP of a ranked list: area under the all-points interpolated PR curve.

    ``tp_flags`` are the counted detections in decreasing confidence (True: TP, False: FP);
    ``n_labels`` the number of positives. The precision is replaced by its envelope
    p_interp(r) = max_{r' >= r} p(r') and integrated over every recall step (VOC 2010 dropped
    VOC 2007's 11 sampled recalls). NaN when there are no positives (undefined, left out of the
    mAP); 0 when there are positives but no true positive."""
    tp = np.asarray(tp_flags, dtype=bool).reshape(-1)
    if n_labels < tp.sum():
        raise ValueError(f"{int(tp.sum())} true positives but only n_labels={n_labels}")
    if n_labels <= 0:
        return float("nan")
    ctp = np.cumsum(tp)
    recall = ctp / n_labels
    precision = ctp / np.arange(1, len(tp) + 1)
    mrec = np.r_[0.0, recall, 1.0]
    mpre = np.r_[0.0, precision, 0.0]
    mpre = np.maximum.accumulate(mpre[::-1])[::-1]  # the envelope, from the right
    step = np.flatnonzero(mrec[1:] != mrec[:-1])
    return float(np.sum((mrec[step + 1] - mrec[step]) * mpre[step + 1]))


# --- the pairing -------------------------------------------------------------------------------


@dataclass(frozen=True)
class ClassMatches:
    """The 2D VOC pairing of one class over a set of images; every depth threshold is evaluated
    from it without pairing again (which is what keeps the mAP monotone in the threshold).

    Per detection of the class (in decreasing confidence, ties in input order): ``scores``,
    ``status`` (PAIRED / FALSE / IGNORED), ``pred_depth``, ``true_depth`` (the paired label's depth,
    NaN if unpaired or the label has none) and ``image`` (index). ``n_labels``: the counted (not
    ignored) labels; ``n_depthless_paired``: those of them without depth that got paired."""

    class_id: int
    scores: FloatArray
    status: IntArray
    pred_depth: FloatArray
    true_depth: FloatArray
    image: IntArray
    n_labels: int
    n_depthless_paired: int

    def outcomes(
        self, depth_threshold: float | None = None
    ) -> tuple[FloatArray, BoolArray, int, BoolArray]:
        """(scores, tp_flags, n_positives, counted) under the 2D or the depth rule.

        ``scores``/``tp_flags`` are the counted detections (ignored ones removed), in rank
        order; ``counted`` is the mask over all of this class' detections that selects them."""
        _check_depth_threshold(depth_threshold)
        paired = self.status == PAIRED
        counted = self.status != IGNORED
        n_pos = self.n_labels
        tp = paired.copy()
        if depth_threshold is not None:
            depthless = paired & np.isnan(self.true_depth)
            counted &= ~depthless  # paired to a label without depth: ignored ...
            n_pos -= self.n_depthless_paired  # ... and that label is not a positive
            with np.errstate(invalid="ignore"):  # NaN predictions fail the test
                close = np.abs(self.pred_depth - self.true_depth) < depth_threshold
            tp = paired & ~depthless & close
        return self.scores[counted], tp[counted], n_pos, counted

    def ap(self, depth_threshold: float | None = None) -> float:
        """The class AP under the 2D (None) or the depth rule (threshold in m)."""
        _, tp, n_pos, _ = self.outcomes(depth_threshold)
        return voc2010_ap(tp, n_pos)


def _cat(parts: list[np.ndarray], dtype: type) -> np.ndarray:
    return np.concatenate(parts) if parts else np.zeros(0, dtype=dtype)  # no images: empty


def match_class(
    images_det: Sequence[ImageDetections], images_lab: Sequence[ImageLabels], class_id: int
) -> ClassMatches:
    """Pair the detections of ``class_id`` to its labels, VOC 2010 style (module docstring).

    Pairing happens within an image, so each image is paired on its own (by decreasing
    confidence) and only the ranking is global."""
    scores, status, zp, zt, image = [], [], [], [], []
    n_labels = n_depthless = 0
    for i, (det, lab) in enumerate(_pairs(images_det, images_lab)):
        d = np.flatnonzero(det.classes == class_id)
        d = d[np.argsort(-det.scores[d], kind="stable")]
        g = np.flatnonzero(lab.classes == class_id)
        ov = iou(det.boxes[d], lab.boxes[g])
        taken = np.zeros(len(g), dtype=bool)
        st = np.full(len(d), FALSE, dtype=np.int64)
        true_depth = np.full(len(d), np.nan)
        for k in range(len(d)):
            if not len(g):
                break
            j = int(np.argmax(ov[k]))  # its best label, paired or not (VOC devkit)
            if not ov[k, j] > IOU_THRESHOLD:
                continue
            if lab.ignore[g[j]]:
                st[k] = IGNORED
            elif not taken[j]:
                taken[j] = True
                st[k] = PAIRED
                true_depth[k] = lab.depths[g[j]]
            # else: a duplicate of an already paired label stays FALSE
        counted = ~lab.ignore[g]
        n_labels += int(counted.sum())
        n_depthless += int((taken & counted & np.isnan(lab.depths[g])).sum())
        scores.append(det.scores[d])
        status.append(st)
        zp.append(det.depths[d])
        zt.append(true_depth)
        image.append(np.full(len(d), i, dtype=np.int64))
    s = _cat(scores, float)
    order = np.argsort(-s, kind="stable")  # global ranking; ties keep image-then-rank order
    return ClassMatches(
        class_id=int(class_id),
        scores=s[order],
        status=_cat(status, np.int64)[order],
        pred_depth=_cat(zp, float)[order],
        true_depth=_cat(zt, float)[order],
        image=_cat(image, np.int64)[order],
        n_labels=n_labels,
        n_depthless_paired=n_depthless,
    )


# --- AP, mAP, Fig. 2.6 and 2.7 -----------------------------------------------------------------


def average_precision(
    images_det: Sequence[ImageDetections],
    images_lab: Sequence[ImageLabels],
    class_id: int,
    depth_threshold: float | None = None,
) -> float:
    """VOC 2010 AP of one class over the set; ``depth_threshold`` (m) applies the depth rule of
    Sec. 2.4.2, None gives the 2D image AP. NaN if the class has no counted label."""
    return match_class(images_det, images_lab, class_id).ap(depth_threshold)


def _mean(aps: Iterable[float]) -> float:
    a = np.array(list(aps), dtype=float)
    a = a[~np.isnan(a)]  # classes without labels have no AP and do not enter the mean
    return float(a.mean()) if len(a) else float("nan")


def evaluate(
    images_det: Sequence[ImageDetections],
    images_lab: Sequence[ImageLabels],
    classes: Sequence[int],
    depth_thresholds: Sequence[float | None] = DEFAULT_DEPTH_THRESHOLDS,
) -> dict[str, dict]:
    """Table 2.2: AP per class and mAP per depth threshold (None: 2D).

    Returns ``{"ap": {t: {class: AP}}, "map": {t: mAP}, "n_labels": {t: {class: n}}}`` keyed by
    the thresholds as given; the mAP averages the classes with a defined (non-NaN) AP."""
    for t in depth_thresholds:
        _check_depth_threshold(t)
    matches = {int(c): match_class(images_det, images_lab, int(c)) for c in classes}
    out: dict[str, dict] = {"ap": {}, "map": {}, "n_labels": {}}
    for t in depth_thresholds:
        out["ap"][t] = {c: m.ap(t) for c, m in matches.items()}
        out["map"][t] = _mean(out["ap"][t].values())
        out["n_labels"][t] = {c: m.outcomes(t)[2] for c, m in matches.items()}
    return out


def map_vs_depth_threshold(
    images_det: Sequence[ImageDetections],
    images_lab: Sequence[ImageLabels],
    classes: Sequence[int],
    thresholds: ArrayLike,
) -> FloatArray:
    """Fig. 2.6: the depth-rule mAP at each threshold (m), one pairing for all thresholds."""
    ts = np.asarray(thresholds, dtype=float).reshape(-1)
    for t in ts:
        _check_depth_threshold(float(t))
    matches = [match_class(images_det, images_lab, int(c)) for c in classes]
    return np.array([_mean(m.ap(float(t)) for m in matches) for t in ts])


def _passes(m: ClassMatches, score_thresholds: ScoreThresholds) -> BoolArray:
    """Which of a class' detections are above its confidence threshold (>=: the chosen threshold
    is a detection's own score, and that detection belongs to the set whose precision was read)."""
    if score_thresholds is None:
        return np.ones(len(m.scores), dtype=bool)
    if isinstance(score_thresholds, Mapping):
        if m.class_id not in score_thresholds:
            raise ValueError(f"score_thresholds has no threshold for class {m.class_id}")
        thr = float(score_thresholds[m.class_id])
    else:
        thr = float(score_thresholds)
    return m.scores >= thr


def depth_errors(
    images_det: Sequence[ImageDetections],
    images_lab: Sequence[ImageLabels],
    classes: Sequence[int],
    score_thresholds: ScoreThresholds = None,
) -> tuple[FloatArray, FloatArray]:
    """Fig. 2.7: (true depth, |z_pred - z_true|) of every 2D-paired detection-label pair whose
    label and detection both have a depth ("we can only evaluate the depth regression error for
    positive detection-label pairs"), optionally only for detections above their class
    confidence threshold; concatenated class by class, in rank order."""
    zt, err = [], []
    for c in classes:
        m = match_class(images_det, images_lab, int(c))
        keep = (m.status == PAIRED) & np.isfinite(m.true_depth) & np.isfinite(m.pred_depth)
        keep &= _passes(m, score_thresholds)
        zt.append(m.true_depth[keep])
        err.append(np.abs(m.pred_depth[keep] - m.true_depth[keep]))
    if not zt:
        return np.zeros(0), np.zeros(0)
    return np.concatenate(zt), np.concatenate(err)


# --- class thresholds (Sec. 2.3.1) -------------------------------------------------------------


def precision_equals_ap_threshold(
    scores: ArrayLike, tp_flags: ArrayLike, n_labels: int, ap: float
) -> float:
    """The class confidence threshold where the class precision equals the class AP (Sec. 2.3.1).

    ``scores``/``tp_flags``: the class' counted detections (any order; e.g.
    :meth:`ClassMatches.outcomes`), ``n_labels`` its positives, ``ap`` its AP. A threshold keeps
    the detections with score >= it, so only the distinct scores are candidates, and a group of
    equal scores is kept or dropped whole (its precision is read after the whole group).

    The precision of a ranked list zigzags and rarely *equals* the AP, and may cross it several
    times; the threshold returned is the lowest candidate score whose precision is >= AP, i.e.
    the highest-recall operating point that is at least as precise as the AP. If the precision
    never reaches the AP (possible with tied scores, or an AP from another set), the score of
    the highest precision is returned (the lowest such score if several). No detections: +inf
    (keep nothing)."""
    s = np.asarray(scores, dtype=float).reshape(-1)
    tp = np.asarray(tp_flags, dtype=bool).reshape(-1)
    if s.shape != tp.shape:
        raise ValueError(f"scores {s.shape} and tp_flags {tp.shape} must match")
    if not np.isfinite(s).all():
        raise ValueError("scores must be finite")
    if not 0.0 <= ap <= 1.0:
        raise ValueError(f"ap must be in [0, 1]; got {ap}")
    if n_labels < tp.sum():
        raise ValueError(f"{int(tp.sum())} true positives but only n_labels={n_labels}")
    if not len(s):
        return float("inf")
    order = np.argsort(-s, kind="stable")
    s, tp = s[order], tp[order]
    last = np.r_[np.flatnonzero(s[1:] != s[:-1]), len(s) - 1]  # end of each tie group
    precision = np.cumsum(tp)[last] / (last + 1)
    ok = np.flatnonzero(precision >= ap)
    if len(ok):
        return float(s[last[ok[-1]]])
    best = np.flatnonzero(precision == precision.max())
    return float(s[last[best[-1]]])


def class_thresholds(
    images_det: Sequence[ImageDetections],
    images_lab: Sequence[ImageLabels],
    classes: Sequence[int],
    depth_threshold: float | None = None,
) -> dict[int, float]:
    """Sec. 2.3.1 / 2.4.3: per class, the precision = AP confidence threshold on this set (the
    thesis' test set 1), under the 2D AP by default (Table 2.2's "2D" rows). +inf for a class
    without detections; classes without counted labels (AP NaN) get +inf too."""
    out = {}
    for c in classes:
        m = match_class(images_det, images_lab, int(c))
        s, tp, n_pos, _ = m.outcomes(depth_threshold)
        ap = voc2010_ap(tp, n_pos)
        out[int(c)] = (
            float("inf") if np.isnan(ap) else precision_equals_ap_threshold(s, tp, n_pos, ap)
        )
    return out


# --- thresholded detections (Sec. 2.4.3) -------------------------------------------------------


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else float("nan")


def precision_recall_f1(
    images_det: Sequence[ImageDetections],
    images_lab: Sequence[ImageLabels],
    classes: Sequence[int],
    score_thresholds: ScoreThresholds = None,
    depth_threshold: float | None = None,
) -> dict[str, float | int]:
    """Fig. 2.9 and 2.10: precision, recall and F1 of the thresholded detections over the set,
    and the mean absolute centroid-depth error of their paired detection-label pairs.

    ``score_thresholds``: None (keep all, e.g. tracker outputs), one float, or {class: float}
    (e.g. :func:`class_thresholds`); kept are the scores >= the threshold. Pairing is the
    class-wise VOC pairing above (a detection of the wrong class is a FP and its label a FN);
    pairing all and then thresholding equals pairing the thresholded detections, since pairing
    goes by decreasing confidence. Counts are summed over ``classes`` (micro average).
    ``depth_threshold`` applies the depth rule (None: 2D, as Fig. 2.9). Undefined ratios
    (no detections, no labels) are NaN; F1 is 0 when precision and recall are both 0.

    Returns precision, recall, f1, tp, fp, fn, mean_abs_depth_error (NaN without a pair with
    both depths) and n_depth_pairs."""
    tp = fp = n_pos = 0
    errs = []
    for c in classes:
        m = match_class(images_det, images_lab, int(c))
        keep = _passes(m, score_thresholds)
        _, flags, npos_c, counted = m.outcomes(depth_threshold)
        kept = keep[counted]
        tp += int(flags[kept].sum())
        fp += int((~flags[kept]).sum())
        n_pos += npos_c
        pair = keep & (m.status == PAIRED) & np.isfinite(m.true_depth) & np.isfinite(m.pred_depth)
        errs.append(np.abs(m.pred_depth[pair] - m.true_depth[pair]))
    precision, recall = _ratio(tp, tp + fp), _ratio(tp, n_pos)
    if np.isnan(precision) or np.isnan(recall):
        f1 = float("nan")
    else:
        f1 = _ratio(2 * precision * recall, precision + recall) if precision + recall else 0.0
    e = np.concatenate(errs) if errs else np.zeros(0)
    return {
        "precision": precision,
        "recall": recall,
        "f1": f1,
        "tp": tp,
        "fp": fp,
        "fn": n_pos - tp,
        "mean_abs_depth_error": float(e.mean()) if len(e) else float("nan"),
        "n_depth_pairs": len(e),
    }


# --- the HMM measurement counts (Sec. 2.3.2) ---------------------------------------------------


def confusion_counts(
    images_det: Sequence[ImageDetections],
    images_lab: Sequence[ImageLabels],
    n_classes: int,
    score_thresholds: ScoreThresholds = None,
) -> IntArray:
    """Counts (n_classes + 1, n_classes + 1) of (label class, detected class) for thresholded
    detections paired by IoU > :data:`IOU_THRESHOLD` *regardless of class* (Sec. 2.3.2).

    Rows 0..n-1: label classes; row n: false detections (no label: none above the IoU threshold,
    or a duplicate whose best label is already paired). Columns 0..n-1: detected classes;
    column n: "missed", a label with no detection, the HMM's background observation. Cell
    [n, n] is always 0. Pairing is VOC-style as above but class-agnostic, per image by
    decreasing confidence; labels flagged ``ignore`` and the detections paired to them are
    left out. Row-normalising the first n rows gives p(observation | true class)."""
    if n_classes < 1:
        raise ValueError(f"n_classes must be >= 1; got {n_classes}")
    counts = np.zeros((n_classes + 1, n_classes + 1), dtype=np.int64)
    none = n_classes  # index of the "no label" row and the "missed" column
    for i, (det, lab) in enumerate(_pairs(images_det, images_lab)):
        for what, cls in (("detection", det.classes), ("label", lab.classes)):
            if (cls >= n_classes).any():
                raise ValueError(f"image {i}: {what} class {int(cls.max())} >= n_classes")
        d = np.flatnonzero(image_passes(det, score_thresholds))
        d = d[np.argsort(-det.scores[d], kind="stable")]
        ov = iou(det.boxes[d], lab.boxes)
        taken = np.zeros(len(lab), dtype=bool)
        for k in range(len(d)):
            j = int(np.argmax(ov[k])) if len(lab) else -1
            if j < 0 or not ov[k, j] > IOU_THRESHOLD:
                counts[none, det.classes[d[k]]] += 1
            elif lab.ignore[j]:
                continue
            elif taken[j]:
                counts[none, det.classes[d[k]]] += 1  # a duplicate: nothing left to explain it
            else:
                taken[j] = True
                counts[lab.classes[j], det.classes[d[k]]] += 1
        missed = ~taken & ~lab.ignore
        np.add.at(counts[:, none], lab.classes[missed], 1)
    return counts


def image_passes(det: ImageDetections, score_thresholds: ScoreThresholds) -> BoolArray:
    """Which of an image's detections a threshold keeps (score >= it): None keeps all, one
    float or {class: float} as in :func:`precision_recall_f1`."""
    if score_thresholds is None:
        return np.ones(len(det), dtype=bool)
    if isinstance(score_thresholds, Mapping):
        missing = set(det.classes.tolist()) - set(score_thresholds)
        if missing:
            raise ValueError(f"score_thresholds has no threshold for class {min(missing)}")
        thr = np.array([score_thresholds[int(c)] for c in det.classes], dtype=float)
    else:
        thr = np.full(len(det), float(score_thresholds))
    return det.scores >= thr
