"""Detection metrics of thesis Ch. 2 (canny_twin.learners.detection_metrics): the VOC 2010 AP,
the depth rule of Sec. 2.4.2, the precision = AP class threshold of Sec. 2.3.1, the thresholded
scores of Sec. 2.4.3 and the confusion counts of the HMM measurement model (Sec. 2.3.2)."""

from __future__ import annotations

import numpy as np
import pytest

from canny_twin.learners import detection_metrics as dm
from canny_twin.learners.detection_metrics import ImageDetections, ImageLabels


def _box(x: float, y: float = 0.0, w: float = 10.0, h: float = 20.0) -> list[float]:
    return [x, y, x + w, y + h]


FAR = _box(500.0)  # overlaps none of the labels below: a false positive


def _dets(boxes, scores, classes=None, depths=None) -> ImageDetections:
    n = len(boxes)
    return ImageDetections(boxes, scores, [0] * n if classes is None else classes, depths)


def _labs(boxes, classes=None, depths=None, ignore=None) -> ImageLabels:
    n = len(boxes)
    return ImageLabels(boxes, [0] * n if classes is None else classes, depths, ignore)


def test_iou_pairwise() -> None:
    a = [[0, 0, 10, 10], [0, 0, 0, 0]]
    b = [[5, 0, 15, 10], [0, 0, 10, 10], [20, 20, 30, 30]]
    out = dm.iou(a, b)
    assert out.shape == (2, 3)
    np.testing.assert_allclose(out[0], [50 / 150, 1.0, 0.0])
    np.testing.assert_allclose(out[1], 0.0)  # a zero-area box overlaps nothing
    assert dm.iou(np.zeros((0, 4)), b).shape == (0, 3)


def test_hand_computed_ap_uses_the_interpolated_envelope() -> None:
    # Two images, three labels. Ranked over the set: 0.9 TP (A), 0.8 FP (B), 0.7 TP (A), 0.6 TP (B)
    #   precision 1, 1/2, 2/3, 3/4 at recall 1/3, 1/3, 2/3, 1
    #   envelope:  1, 3/4, 3/4, 3/4 -> AP = 1/3 * 1 + 1/3 * 3/4 + 1/3 * 3/4 = 5/6 = 0.8333...
    # (the step, non-interpolated area would be (1 + 2/3 + 3/4) / 3 = 0.8056)
    det = [
        _dets([_box(0), _box(100)], [0.9, 0.7]),
        _dets([FAR, _box(0)], [0.8, 0.6]),
    ]
    lab = [_labs([_box(0), _box(100)]), _labs([_box(0)])]
    assert dm.average_precision(det, lab, 0) == pytest.approx(5 / 6)
    assert dm.voc2010_ap([True, False, True, True], 3) == pytest.approx(5 / 6)
    # the missing recall beyond the last TP adds nothing: TP, FP, TP with 3 labels
    # precision 1, 1/2, 2/3 at recall 1/3, 1/3, 2/3 -> 1/3 + 1/3 * 2/3 = 5/9
    assert dm.voc2010_ap([True, False, True], 3) == pytest.approx(5 / 9)
    assert np.isnan(dm.voc2010_ap([False], 0))  # no positives: undefined
    assert dm.voc2010_ap([], 2) == 0.0


def test_a_perfect_detector_has_ap_one_with_and_without_depth() -> None:
    rng = np.random.default_rng(0)
    det, lab = [], []
    for _ in range(5):
        boxes = [_box(40.0 * k) for k in range(4)]
        classes = rng.integers(0, 3, 4)
        depth = rng.uniform(1, 8, 4)
        depth[0] = np.nan  # beyond range: its paired detection is ignored, the label too
        det.append(_dets(boxes, rng.uniform(0.5, 1, 4), classes, np.nan_to_num(depth, nan=9.0)))
        lab.append(_labs(boxes, classes, depth))
    out = dm.evaluate(det, lab, classes=[0, 1, 2])
    for t in dm.DEFAULT_DEPTH_THRESHOLDS:
        assert out["map"][t] == pytest.approx(1.0)
        assert all(ap == pytest.approx(1.0) for ap in out["ap"][t].values())


def test_a_duplicate_detection_is_a_false_positive() -> None:
    # labels A, B; 0.9 on A (TP), 0.8 on A again (FP), 0.7 on B (TP)
    # precision 1, 1/2, 2/3 at recall 1/2, 1/2, 1 -> AP = 1/2 + 1/2 * 2/3 = 5/6
    det = [_dets([_box(0), _box(0.5), _box(100)], [0.9, 0.8, 0.7])]
    lab = [_labs([_box(0), _box(100)])]
    m = dm.match_class(det, lab, 0)
    assert m.status.tolist() == [dm.PAIRED, dm.FALSE, dm.PAIRED]
    assert dm.average_precision(det, lab, 0) == pytest.approx(5 / 6)
    prf = dm.precision_recall_f1(det, lab, [0])
    assert (prf["tp"], prf["fp"], prf["fn"]) == (2, 1, 0)


def test_a_duplicate_does_not_fall_back_to_a_second_overlapping_label() -> None:
    # VOC devkit: the detection's best label is taken -> FP, although label 2 overlaps it by 0.74
    lab = [_labs([[0, 0, 10, 10], [2, 0, 12, 10]])]
    det = [_dets([[0, 0, 10, 10], [0.5, 0, 10.5, 10]], [0.9, 0.8])]
    ov = dm.iou(det[0].boxes, lab[0].boxes)
    assert ov[1, 0] > ov[1, 1] > dm.IOU_THRESHOLD
    assert dm.match_class(det, lab, 0).status.tolist() == [dm.PAIRED, dm.FALSE]


def test_a_detection_of_the_wrong_class_does_not_match() -> None:
    det = [_dets([_box(0)], [0.9], classes=[1])]
    lab = [_labs([_box(0)], classes=[0])]
    assert dm.average_precision(det, lab, 0) == 0.0  # its label is missed
    assert dm.match_class(det, lab, 1).status.tolist() == [dm.FALSE]
    assert np.isnan(dm.average_precision(det, lab, 1))  # class 1 has no label
    out = dm.evaluate(det, lab, classes=[0, 1], depth_thresholds=[None])
    assert out["map"][None] == 0.0  # the mean over the classes with labels


def test_iou_at_exactly_the_threshold_does_not_pair() -> None:
    det = [_dets([[0, 0, 10, 10]], [0.9])]
    lab = [_labs([[0, 0, 20, 10]])]  # IoU = 100 / 200 = 0.5, not above
    assert dm.average_precision(det, lab, 0) == 0.0


def test_ignored_labels_neither_count_nor_penalise() -> None:
    det = [_dets([_box(0), _box(100)], [0.9, 0.8])]
    lab = [_labs([_box(0), _box(100), _box(200)], ignore=[False, True, True])]
    m = dm.match_class(det, lab, 0)
    assert m.status.tolist() == [dm.PAIRED, dm.IGNORED]
    assert m.n_labels == 1
    assert dm.average_precision(det, lab, 0) == 1.0


def test_depth_error_above_the_threshold_is_a_false_positive_and_its_label_missed() -> None:
    det = [_dets([_box(0), _box(0.5)], [0.9, 0.8], depths=[3.8, 3.0])]
    lab = [_labs([_box(0)], depths=[3.0])]
    assert dm.average_precision(det, lab, 0) == 1.0  # 2D: TP, then a duplicate
    assert dm.average_precision(det, lab, 0, 1.0) == 1.0  # |3.8 - 3.0| < 1.0
    # 0.8 m >= 0.5 m: FP and the label stays a FN; the exact duplicate does not rescue it
    assert dm.average_precision(det, lab, 0, 0.5) == 0.0
    prf = dm.precision_recall_f1(det, lab, [0], depth_threshold=0.5)
    assert (prf["tp"], prf["fp"], prf["fn"]) == (0, 2, 1)
    assert prf["mean_abs_depth_error"] == pytest.approx(0.8)  # the paired pair only
    zt, err = dm.depth_errors(det, lab, [0])
    np.testing.assert_allclose(zt, [3.0])
    np.testing.assert_allclose(err, [0.8])


def test_a_detection_paired_to_a_depthless_label_is_ignored() -> None:
    # labels A (depth 2 m), B (no depth); 0.9 on B, 0.8 FP, 0.7 on A (exact depth)
    # 2D: TP, FP, TP with 2 labels -> 1/2 + 1/2 * 2/3 = 5/6
    # depth, any t: 0.9 ignored and B not a positive -> FP, TP with 1 label -> 1 * 1/2 = 1/2
    det = [_dets([_box(100), FAR, _box(0)], [0.9, 0.8, 0.7], depths=[5.0, 5.0, 2.0])]
    lab = [_labs([_box(0), _box(100)], depths=[2.0, np.nan])]
    assert dm.average_precision(det, lab, 0) == pytest.approx(5 / 6)
    assert dm.average_precision(det, lab, 0, 0.5) == pytest.approx(1 / 2)
    # hence the depth mAP differs from the 2D mAP even as t -> infinity
    assert dm.average_precision(det, lab, 0, np.inf) == pytest.approx(1 / 2)
    assert dm.depth_errors(det, lab, [0])[0].tolist() == [2.0]  # no error without a depth


def test_an_unpaired_depthless_label_still_counts_as_a_false_negative() -> None:
    det = [_dets([_box(0)], [0.9], depths=[2.0])]
    lab = [_labs([_box(0), _box(100)], depths=[2.0, np.nan])]
    # 1 TP of 2 positives in both metrics (leaving B out would give 1.0)
    assert dm.average_precision(det, lab, 0) == pytest.approx(1 / 2)
    assert dm.average_precision(det, lab, 0, np.inf) == pytest.approx(1 / 2)
    assert dm.evaluate(det, lab, [0])["n_labels"] == {None: {0: 2}, 0.5: {0: 2}}


def _random_set(seed: int, n_images: int = 12, n_classes: int = 3):
    rng = np.random.default_rng(seed)
    det, lab = [], []
    for _ in range(n_images):
        m = int(rng.integers(0, 6))
        boxes = np.array([_box(60.0 * k, 5.0 * k) for k in range(m)]).reshape(m, 4)
        classes = rng.integers(0, n_classes, m)
        depth = rng.uniform(0.5, 10, m)
        depth[depth > 8] = np.nan  # beyond the sensor's range
        ignore = rng.random(m) < 0.1
        lab.append(ImageLabels(boxes, classes, depth, ignore))
        hit = rng.random(m) < 0.8
        jitter = rng.normal(0, 1.5, (m, 4))
        dup = rng.random(m) < 0.2
        dboxes = np.vstack([boxes[hit] + jitter[hit], boxes[dup], rng.uniform(0, 400, (3, 4))])
        dboxes[-3:, 2:] = dboxes[-3:, :2] + 15  # random false positives
        n = len(dboxes)
        dclasses = np.r_[classes[hit], classes[dup], rng.integers(0, n_classes, 3)]
        flip = rng.random(n) < 0.1
        dclasses[flip] = rng.integers(0, n_classes, int(flip.sum()))
        zd = np.r_[np.nan_to_num(depth, nan=9.0)[hit], np.full(dup.sum(), 4.0), np.full(3, 4.0)]
        det.append(ImageDetections(dboxes, rng.random(n), dclasses, zd + rng.normal(0, 0.6, n)))
    return det, lab


def test_map_is_non_decreasing_in_the_depth_threshold() -> None:
    ts = np.r_[0.0, np.linspace(0.05, 3.0, 40), np.inf]
    for seed in range(4):
        det, lab = _random_set(seed)
        curve = dm.map_vs_depth_threshold(det, lab, [0, 1, 2], ts)
        assert np.all(np.diff(curve) >= -1e-12), curve
        assert curve[0] == 0.0  # nothing is closer than 0 m
        out = dm.evaluate(det, lab, [0, 1, 2], depth_thresholds=(None, np.inf))
        assert curve[-1] == pytest.approx(out["map"][np.inf])


def test_precision_equals_ap_threshold() -> None:
    scores = np.linspace(0.9, 0.2, 8)
    tp = np.array([1, 1, 0, 1, 0, 0, 0, 1], bool)
    # precision 1, 1, 2/3, 3/4, 3/5, 1/2, 3/7, 1/2: it crosses 0.7 downwards twice, and the
    # highest-recall score still at >= 0.7 is the 4th (precision 3/4)
    assert dm.precision_equals_ap_threshold(scores, tp, 5, 0.7) == pytest.approx(scores[3])
    # given in any order
    perm = np.random.default_rng(1).permutation(8)
    assert dm.precision_equals_ap_threshold(scores[perm], tp[perm], 5, 0.7) == scores[3]
    # with its own AP: TP, FP, TP, TP, 3 labels -> AP 5/6; only the first is that precise
    ap = dm.voc2010_ap([True, False, True, True], 3)
    assert dm.precision_equals_ap_threshold([0.9, 0.8, 0.7, 0.6], [1, 0, 1, 1], 3, ap) == 0.9
    # never reached (a tie group is kept whole): the most precise score is returned
    assert dm.precision_equals_ap_threshold([0.9, 0.8, 0.8], [0, 1, 0], 2, 0.5) == 0.8
    assert dm.precision_equals_ap_threshold([], [], 3, 0.5) == np.inf


def test_class_thresholds_and_thresholded_scores() -> None:
    det = [
        _dets([_box(0), _box(100)], [0.9, 0.7]),
        _dets([FAR, _box(0)], [0.8, 0.6]),
    ]
    lab = [_labs([_box(0), _box(100)]), _labs([_box(0)])]
    thr = dm.class_thresholds(det, lab, [0, 1])
    assert thr == {0: 0.9, 1: np.inf}  # AP 5/6: only the first detection is that precise
    prf = dm.precision_recall_f1(det, lab, [0], score_thresholds=thr)
    assert (prf["tp"], prf["fp"], prf["fn"]) == (1, 0, 2)
    assert prf["precision"] == 1.0 and prf["recall"] == pytest.approx(1 / 3)
    assert prf["f1"] == pytest.approx(0.5)
    assert np.isnan(prf["mean_abs_depth_error"])  # no depths given
    everything = dm.precision_recall_f1(det, lab, [0])
    assert everything["precision"] == 0.75 and everything["recall"] == 1.0


def test_confusion_counts_are_the_hmm_measurement_counts() -> None:
    # labels: A class 0, B class 1, C class 0; n_classes = 2, index 2 = missed / no label
    lab = [_labs([_box(0), _box(100), _box(200)], classes=[0, 1, 0])]
    det = [
        _dets(
            [_box(0), _box(100), FAR, _box(0.5), _box(200)],
            [0.9, 0.8, 0.7, 0.6, 0.1],  # the last one is below the threshold
            classes=[0, 0, 1, 1, 0],
        )
    ]
    counts = dm.confusion_counts(det, lab, 2, score_thresholds=0.5)
    expected = np.array(
        [
            [1, 0, 1],  # A seen as class 0; C missed (its detection was below threshold)
            [1, 0, 0],  # B seen as class 0: class-agnostic pairing, a confusion
            [0, 2, 0],  # the far detection and the duplicate on A, both class 1
        ]
    )
    np.testing.assert_array_equal(counts, expected)
    all_counts = dm.confusion_counts(det, lab, 2)
    assert all_counts[0, 0] == 2 and all_counts[0, 2] == 0  # C now detected
    with pytest.raises(ValueError, match="n_classes"):
        dm.confusion_counts(det, lab, 1)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: ImageDetections(np.zeros((2, 3)), [1, 1], [0, 0]), r"\(N, 4\)"),
        (lambda: ImageDetections([[0, 0, np.inf, 1]], [1], [0]), "not finite"),
        (lambda: ImageDetections([[5, 0, 1, 1]], [1], [0]), "x1 < x0"),
        (lambda: ImageDetections([[0, 5, 1, 1]], [1], [0]), "y1 < y0"),
        (lambda: ImageDetections([_box(0)], [1, 2], [0]), "scores must have shape"),
        (lambda: ImageDetections([_box(0)], [np.nan], [0]), "scores must be finite"),
        (lambda: ImageDetections([_box(0)], [1], [-1]), "non-negative integers"),
        (lambda: ImageDetections([_box(0)], [1], [0.5]), "non-negative integers"),
        (lambda: ImageDetections([_box(0)], [1], [0], [np.nan]), "predicted depths"),
        (lambda: ImageLabels([_box(0)], [0], [np.inf]), "finite or NaN"),
        (lambda: ImageLabels([_box(0)], [0], [1.0, 2.0]), "depths must have shape"),
        (lambda: ImageLabels([_box(0)], [0], None, [1]), "booleans"),
        (lambda: ImageLabels([_box(0)], [0], None, [True, False]), "ignore must have shape"),
    ],
)
def test_bad_inputs_raise_clear_errors(make, message) -> None:
    with pytest.raises(ValueError, match=message):
        make()


def test_bad_call_arguments_raise() -> None:
    det, lab = [_dets([_box(0)], [0.9])], [_labs([_box(0)])]
    with pytest.raises(ValueError, match="one ImageLabels per ImageDetections"):
        dm.average_precision(det, lab * 2, 0)
    with pytest.raises(ValueError, match="depth threshold"):
        dm.average_precision(det, lab, 0, -0.1)
    with pytest.raises(ValueError, match="depth threshold"):
        dm.map_vs_depth_threshold(det, lab, [0], [0.5, np.nan])
    with pytest.raises(ValueError, match="no threshold for class 0"):
        dm.precision_recall_f1(det, lab, [0], score_thresholds={1: 0.5})
    with pytest.raises(ValueError, match="ap must be"):
        dm.precision_equals_ap_threshold([0.9], [True], 1, 1.5)
    with pytest.raises(ValueError, match="n_labels"):
        dm.voc2010_ap([True, True], 1)


def test_inputs_are_frozen_copies() -> None:
    boxes = np.array([_box(0)])
    d = _dets(boxes, [0.9])
    boxes[0, 0] = 3.0  # the caller's array stays the caller's
    assert d.boxes[0, 0] == 0.0
    with pytest.raises(ValueError):
        d.boxes[0, 0] = 1.0  # read-only
    empty = ImageLabels([], [])
    assert empty.boxes.shape == (0, 4) and len(empty) == 0
