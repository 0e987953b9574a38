"""Chapter 2's detector study (canny_twin.studies.people_detector): Table 2.2, the HMM's
measurement model and the targets from detections, without torchvision (numpy only)."""

from __future__ import annotations

import numpy as np
import pytest

from canny_twin.learners.detection_metrics import ImageDetections, ImageLabels
from canny_twin.mobility_classes import CLASSES
from canny_twin.studies import people_detector as study

N = len(CLASSES)


def _scene(shift_class: int | None = None, depth_error: float = 0.0):
    """One image per class with one person each, detected where they are (score 0.9) and, for
    ``shift_class``, as the next class; plus one false detection far from everyone (score 0.1)."""
    dets, labs = [], []
    for c in range(N):
        box = [[10.0, 10.0, 60.0, 160.0]]
        detected = (c + 1) % N if c == shift_class else c
        dets.append(ImageDetections(box + [[500.0, 10.0, 540.0, 90.0]], [0.9, 0.1],
                                    [detected, c], [3.0 + depth_error, 2.0]))  # fmt: skip
        labs.append(ImageLabels(box, [c], [3.0]))
    return dets, labs


def test_table_2_2_of_detections_that_find_everyone_first() -> None:
    t = study.table_2_2(*_scene())
    # the false detections score below every true one: the precision at full recall is 1
    assert t["map_2d"] == pytest.approx(100.0) and t["map_0.5m"] == pytest.approx(100.0)
    assert set(t["ap_2d"]) == set(CLASSES)
    # depths 0.6 m off pass the 0.75 m rule and fail the 0.5 m one
    t = study.table_2_2(*_scene(depth_error=0.6))
    assert t["map_2d"] == pytest.approx(100.0) and t["map_0.5m"] == pytest.approx(0.0)
    curve = t["fig2_6_map_vs_depth_threshold"]
    assert curve["0.5"] == pytest.approx(0.0) and curve["0.75"] == pytest.approx(100.0)


def test_hmm_measurement_counts_the_confusions_of_thresholded_detections() -> None:
    dets, labs = _scene(shift_class=2)  # the push_wheelchair image's person read as crutches
    h = study.hmm_measurement(dets, labs)
    counts = np.array(h["confusion_counts"])
    assert counts.shape == (N + 1, N + 1)
    assert counts[2, 3] == 1 and counts[2, 2] == 0  # the confusion, counted
    assert all(counts[c, c] == 1 for c in range(N) if c != 2)
    assert counts[N, N] == len(dets)  # the stated background assumption
    m = np.array(h["measurement_model"])
    np.testing.assert_allclose(m.sum(axis=1), 1.0)
    # one count per cell against the Dirichlet prior's pseudo-counts: the counted cell leads
    assert m[0].argmax() == 0 and m[2, 3] > m[2, 2]
    # the thresholds keep the true detections (0.9) and drop the false ones (0.1), but for the
    # confused class: with AP 0 every score is as precise as its AP, so its false one is kept
    assert h["thresholded"]["tp"] == N - 1 and h["thresholded"]["fp"] == 2  # + the confusion
    assert h["class_thresholds"]["pedestrian"] == pytest.approx(0.9)
    assert h["class_thresholds"]["push_wheelchair"] == pytest.approx(0.1)


def test_targets_hold_each_map_to_the_thesis_column() -> None:
    res = {"table2_2": {"map_2d": 92.0, "map_0.5m": None},
           "thesis": study.THESIS_TABLE_2_2[("resnet50", "rgb")]}  # fmt: skip
    met = study.targets(res)
    assert met == {"table2_2_map_2d_within_5_points": True,
                   "table2_2_map_0.5m_within_5_points": False}  # fmt: skip
    res["table2_2"]["map_2d"] = 91.0  # 96.52 - 5 = 91.52
    assert not study.targets(res)["table2_2_map_2d_within_5_points"]


def test_thesis_columns_are_table_2_2s_means() -> None:
    # each column's last entry is its mean: the thesis prints the APs to 0.1 and the mean (of
    # the unrounded APs) to 0.01, so they agree within the APs' rounding, 0.05
    for column in study.THESIS_TABLE_2_2.values():
        for row in column.values():
            assert np.mean(row[:-1]) == pytest.approx(row[-1], abs=0.05)


def test_a_missing_dataset_says_how_to_make_it(tmp_path) -> None:
    with pytest.raises(FileNotFoundError, match="generate mobility-aids"):
        study.run(tmp_path, backbone="mobilenet", modality="rgb", iterations=1, scale=0.5,
                  warmup=1, seed=0, quick=True, checkpoint=tmp_path / "d.pt")  # fmt: skip


def test_the_trackers_stages_bridge_a_frame_the_detector_missed() -> None:
    """Fig. 2.9's stages on one walker seen for 10 frames, missed by the detector in frame 5:
    detection alone loses that frame, the EKF's track (predicted through it) and the HMM's keep
    it, and the HMM reads the class right even where one detection read it wrong."""
    from canny_twin.learners import people_tracker as pt
    from canny_twin.robot.camera import Intrinsics

    intr = Intrinsics.kinect()
    rot = np.column_stack([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])  # looks along x
    pose4 = np.eye(4)
    pose4[:3, :3], pose4[:3, 3] = rot, [0.0, 0.0, 1.0]
    dets, labs, images = [], [], []
    for k in range(10):
        world = np.array([4.0, -0.5 + 0.05 * k, 0.9])  # walking at 0.75 m/s across the view
        u, v, z = pt.measure(np.r_[world, 0.0, 0.0], intr, np.array([0.0, 0.0, 1.0]), rot)
        box = [[u - 40.0, v - 100.0, u + 40.0, v + 100.0]]
        labs.append(ImageLabels(box, [1], [z]))
        seen = k != 5
        cls = 3 if k == 7 else 1  # one confusion
        dets.append(ImageDetections(box if seen else np.zeros((0, 4)), [0.9] if seen else [],
                                    [cls] if seen else [], [z] if seen else []))  # fmt: skip
        images.append({"sequence": "s", "frame_index": k, "time": k / 15.0,
                       "camera_pose": pose4.ravel().tolist()})  # fmt: skip
    thresholds = dict.fromkeys(range(N), 0.5)
    counts = np.zeros((N + 1, N + 1))
    np.fill_diagonal(counts, 50.0)  # a detector that is mostly right
    measurement = pt.measurement_model(counts)
    out = study.framework_stages(dets, labs, images, intr, thresholds, measurement)
    assert out["detection"]["recall"] == pytest.approx(0.8)  # frame 5 missed, frame 7 confused
    assert out["ekf"]["recall"] == pytest.approx(0.9)  # frame 5 bridged, frame 7's class kept
    assert out["hmm"]["recall"] == pytest.approx(1.0) and out["hmm"]["precision"] == 1.0
    assert out["hmm"]["mean_abs_depth_error"] < 0.1
