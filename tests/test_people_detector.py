"""The mobility-aids detector: Faster R-CNN with the centroid-depth output of Fig. 2.3."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from canny_twin.learners import people_detector as pd
from canny_twin.robot.camera import Intrinsics

SIZE = {"min_size": 96, "max_size": 128}
# torchvision is the optional extra `vision`: the default set-up (CPU torch 2.13.0) has none, and
# `bash run.sh vision` runs this file in .venv-vision, where none of these skip
needs_torchvision = pytest.mark.skipif(
    not pd.torchvision_available(), reason="torchvision not installed here: bash run.sh vision"
)


def test_depth_loss_is_eq_2_3_over_foreground_proposals_with_a_depth_label():
    pred = torch.tensor([2.0, 5.0, 1.0, 3.0])
    target = torch.tensor([2.5, float("nan"), 4.0, 0.0])
    labels = torch.tensor([1, 2, 0, 3])  # the third proposal is background
    # smooth L1: 0.5 * 0.5^2 (|a| < 1) and 3 - 0.5 (|a| >= 1); no depth -> masked; / 4 proposals
    expected = pd.DEPTH_WEIGHT * (0.125 + 2.5) / 4
    assert float(pd.depth_loss(pred, target, labels)) == pytest.approx(expected)
    none = pd.depth_loss(pred, torch.full((4,), float("nan")), labels)
    assert float(none) == 0.0 and none.requires_grad is False


def _sample(rng, classes=(0,)) -> pd.Sample:
    """A grey image with one coloured rectangle per class: a stand-in person."""
    image = np.full((96, 128, 3), 90, np.uint8)
    boxes, depths = [], []
    for k, c in enumerate(classes):
        x0, y0 = 10 + 55 * k, 15
        image[y0 : y0 + 60, x0 : x0 + 30] = (40 * c + 60, 200 - 30 * c, 120)
        boxes.append([x0, y0, x0 + 30, y0 + 60])
        depths.append(2.0 + k)
    return pd.Sample(image, np.array(boxes, float), np.array(classes), np.array(depths, float))


@needs_torchvision
@pytest.mark.parametrize("backbone", pd.BACKBONES)
def test_both_backbones_train_and_detect_with_a_depth_per_box(backbone):
    torch.manual_seed(0)
    model = pd.build_detector(backbone, **SIZE)
    s = _sample(np.random.default_rng(0), classes=(1, 3))
    model.train()
    losses = model([pd.to_image(s.image, "cpu")], [pd.to_target(s, "cpu")])
    assert set(losses) == {"loss_classifier", "loss_box_reg", "loss_objectness",
                           "loss_rpn_box_reg", "loss_depth"}  # fmt: skip
    total = sum(losses.values())
    total.backward()
    assert model.roi_heads.depth.weight.grad is not None
    assert float(model.roi_heads.depth.weight.grad.abs().sum()) > 0
    (det,) = pd.detect(model, [s.image])
    n = len(det["boxes"])
    assert det["scores"].shape == det["classes"].shape == det["depths"].shape == (n,)
    assert n == 0 or det["classes"].min() >= 0 and det["classes"].max() < len(pd.CLASSES)


@needs_torchvision
@pytest.mark.slow  # about 4 min on 2 busy CPU cores (seconds on a GPU)
def test_a_detector_learns_one_image_with_its_depth():
    cfg = pd.DetectorConfig(iterations=60, batch=1, lr=0.01, warmup=10, proposals_train=100,
                            rois_per_image=64, **SIZE)  # fmt: skip
    s = _sample(np.random.default_rng(1), classes=(2,))
    model, history = pd.train(lambda i: s, 1, cfg, log=lambda *_: None, every=10)
    first, last = history[0], history[-1]
    total = lambda r: sum(v for k, v in r.items() if k.startswith("loss"))  # noqa: E731
    assert total(last) < 0.5 * total(first)
    assert last["loss_depth"] < 0.3 * first["loss_depth"]


@needs_torchvision
def test_an_image_with_nobody_in_it_trains_as_background():
    """A frame where no person is visible (the synthetic scenes have them) has no label depths:
    its proposals' depth targets are NaN and masked, not an index into an empty tensor."""
    cfg = pd.DetectorConfig(iterations=2, batch=2, warmup=1, proposals_train=50,
                            rois_per_image=16, **SIZE)  # fmt: skip
    rng = np.random.default_rng(0)
    samples = [_sample(rng, classes=()), _sample(rng, classes=(1,))]
    _, history = pd.train(lambda i: samples[i], 2, cfg, log=lambda *_: None, every=1)
    assert all(np.isfinite(r["loss_depth"]) for r in history)
    assert pd._matched_depths(torch.zeros(0), torch.zeros(3, dtype=torch.int64)).isnan().all()


@needs_torchvision
def test_save_and_load_give_the_same_detections(tmp_path):
    torch.manual_seed(0)
    cfg = pd.DetectorConfig(**SIZE)
    model = pd.build_detector(cfg.backbone, **SIZE).eval()
    path = pd.save(model, tmp_path / "det.pt", cfg, {"figures": {"map": 0.5}})
    loaded, cfg2, meta = pd.load(path)
    assert cfg2 == cfg and meta["figures"]["map"] == 0.5
    s = _sample(np.random.default_rng(2))
    a, b = pd.detect(model, [s.image]), pd.detect(loaded, [s.image])
    for key in a[0]:
        np.testing.assert_array_equal(a[0][key], b[0][key])
    path.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(ValueError, match="corrupt or truncated"):
        pd.load(path)


def test_centroids_follow_eq_2_1_and_2_2():
    intr = Intrinsics.kinect()
    x1 = intr.ox + intr.fx  # 1 m right of the axis at 1 m depth
    boxes = np.array([[intr.ox - 10, intr.oy - 50, intr.ox + 10, intr.oy + 50],
                      [x1 - 5, intr.oy - 5, x1 + 5, intr.oy + 5]])  # fmt: skip
    c = pd.centroids(boxes, np.array([3.0, 2.0]), intr)
    np.testing.assert_allclose(c, [[0.0, 0.0, 3.0], [2.0, 0.0, 2.0]], atol=1e-12)


def test_learning_rate_schedule_is_the_thesis_scaled():
    cfg = pd.DetectorConfig(iterations=60_000, warmup=500)
    assert cfg.lr_at(0) == pytest.approx(0.0025 / 3)
    assert cfg.lr_at(500) == pytest.approx(0.0025)
    assert cfg.lr_at(30_000) == pytest.approx(0.00025)
    assert cfg.lr_at(40_000) == pytest.approx(0.000025)


def test_bad_inputs_are_refused():
    with pytest.raises(ValueError, match="backbone"):
        pd.build_detector("vgg")
    with pytest.raises(ValueError, match="modality"):
        pd.DetectorConfig(modality="thermal")
    with pytest.raises(ValueError, match="H x W x 3 uint8"):
        pd.to_image(np.zeros((10, 10), np.uint8), "cpu")
    with pytest.raises(ValueError, match="at least one sample"):
        pd.train(lambda i: None, 0)


def test_without_torchvision_the_detector_says_how_to_install_it(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_torchvision(name, *args, **kwargs):
        if name.startswith("torchvision"):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_torchvision)
    assert pd.torchvision_available() is False
    with pytest.raises(RuntimeError, match="bash run.sh vision"):
        pd.build_detector("mobilenet")


@needs_torchvision
def test_the_study_trains_and_evaluates_on_a_rendered_dataset(tmp_path):
    """benchmarks/people_detector.py's study end to end on a tiny dataset rendered small: Table
    2.2, the HMM's measurement model, Fig. 2.8 and Fig. 2.9's stages, and a loadable network."""
    from canny_twin.data import mobility_aids as data
    from canny_twin.studies import people_detector as study

    config = data.MobilityAidsConfig(train_frames=4, test1_frames=4, test2_frames=4,
                                     test2_sequences=1, frames_per_scene=4, max_people=2,
                                     width=192, height=108)  # fmt: skip
    data.generate(tmp_path / "data", config, seed=0, log=lambda s: None)
    res = study.run(tmp_path / "data", backbone="mobilenet", modality="rgb", iterations=2,
                    scale=1.0, warmup=1, seed=0, quick=True, checkpoint=tmp_path / "d.pt",
                    rois_per_image=16, log=lambda s: None)  # fmt: skip
    assert res["data"] == {**res["data"], "train_images": 4, "test1_images": 4}
    assert set(res["fig2_8"]) == {"10", "100", "1000"}
    assert set(res["fig2_9_2_10"]) == {*study.STAGES, "ekf_mot", "hmm_mot"}
    mot = res["fig2_9_2_10"]["hmm_mot"]  # motmetrics is in .venv-vision
    assert mot["sequences"] == 1 and mot["num_objects"] > 0
    m = np.asarray(res["hmm"]["measurement_model"])
    np.testing.assert_allclose(m.sum(axis=1), 1.0)
    assert set(res["targets"]) == {"table2_2_map_2d_within_5_points",
                                   "table2_2_map_0.5m_within_5_points"}  # fmt: skip
    model, cfg, _ = pd.load(tmp_path / "d.pt")
    assert cfg.iterations == 2 and cfg.rois_per_image == 16
    # the saved network evaluated again gives the same figures; at another size it is refused
    again = study.run(tmp_path / "data", backbone="mobilenet", modality="rgb", iterations=2,
                      scale=1.0, warmup=1, seed=0, quick=True, checkpoint=tmp_path / "x.pt",
                      trained=tmp_path / "d.pt", log=lambda s: None)  # fmt: skip
    assert again["table2_2"] == res["table2_2"] and again["train_s"] is None
    assert not (tmp_path / "x.pt").exists()
    with pytest.raises(ValueError, match="trained on 192 x 108 images"):
        study.run(tmp_path / "data", backbone="mobilenet", modality="rgb", iterations=2,
                  scale=0.5, warmup=1, seed=0, quick=True, checkpoint=tmp_path / "x.pt",
                  trained=tmp_path / "d.pt", log=lambda s: None)  # fmt: skip


def test_mot_metrics_count_a_switch_a_miss_and_a_false_track():
    """CLEAR MOT on three frames of two people: frame 2 swaps a track's id (one switch), frame 3
    misses one person and adds a track on nobody. motmetrics is in .venv-vision."""
    pytest.importorskip("motmetrics")
    from canny_twin.studies import people_detector as study

    a, b, nobody = [0, 0, 10, 20], [50, 0, 60, 20], [100, 0, 110, 20]
    frames = [
        (["p", "q"], np.array([a, b], float), [1, 2], np.array([a, b], float)),
        (["p", "q"], np.array([a, b], float), [1, 3], np.array([a, b], float)),
        (["p", "q"], np.array([a, b], float), [1, 4], np.array([a, nobody], float)),
    ]
    m = study.mot_metrics(frames)
    assert m["num_objects"] == 6 and m["num_switches"] == 1
    assert m["num_misses"] == 1 and m["num_false_positives"] == 1
    assert m["mota"] == pytest.approx(1.0 - 3 / 6)
    pooled = study._pool_mot([m, m])
    assert pooled["num_objects"] == 12 and pooled["mota"] == pytest.approx(m["mota"])
    assert study._pool_mot([m, None]) is None
