"""Facts of the TDNN force filter (thesis Sec. 3.4.2): it fits a tiny set, runs the same
streamed as batched, trains deterministically, and its checkpoints load safely."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from canny_twin.learners.force_filters import ForceSet
from canny_twin.learners.force_metrics import e_force
from canny_twin.learners.tdnn import (
    MIRROR,
    TDNNConfig,
    load_checkpoint,
    save_checkpoint,
    train_tdnn,
    windows,
)
from canny_twin.robot import constants as C


def _synthetic(n: int, seed: int) -> ForceSet:
    """On/off pushes plus an IMU-driven disturbance of the reading, two episodes."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 50.0
    contact = np.sin(2 * np.pi * 0.25 * t + rng.uniform(0, 6)) > 0.0
    force = (20.0 * contact)[:, None] * np.array([-0.8, 0.3, -0.2])
    point = np.array([C.SHELL_INRADIUS, 0.0, 0.3])
    wrench = np.hstack([force, np.cross(point, force)])
    imu = np.zeros((n, 6))
    imu[:, 0] = 1.5 * np.sin(2 * np.pi * 1.3 * t)
    imu[:, 2] = C.GRAVITY
    ft = wrench + 0.05 * rng.standard_normal((n, 6))
    ft[:, 0] -= C.SHELL_MASS * imu[:, 0]
    points = np.where(contact[:, None], point, np.nan)
    episode = (np.arange(n) >= n // 2).astype(np.int64)
    return ForceSet(ft, imu, wrench, contact, points, episode)


# the synthetic pushes are not mirror-symmetric in y: no augmentation here
TINY = TDNNConfig(
    memory=4, hidden=32, head=16, epochs=60, batch_size=32, lr=0.05, threads=1, mirror=False
)


@pytest.fixture(scope="module")
def trained():
    data = _synthetic(400, seed=1)
    filt, info = train_tdnn(data, None, TINY)
    return data, filt, info


def test_windows_hold_the_first_sample_before_an_episode_starts() -> None:
    ft = np.arange(5.0)[:, None] * np.ones((1, 6))
    x = windows(
        ft, np.zeros((5, 6)), np.array([0, 0, 0, 1, 1]), TDNNConfig(memory=2, use_imu=False)
    )
    np.testing.assert_array_equal(
        x[:, ::6], [[0, 0, 0], [0, 0, 1], [0, 1, 2], [3, 3, 3], [3, 3, 4]]
    )


def test_tdnn_overfits_a_tiny_set(trained) -> None:
    data, filt, _ = trained
    w, p = filt.filter_sequence(data.ft, data.imu, data.episode)
    assert e_force(w, data.wrench) < 0.2 * e_force(data.ft, data.wrench)
    assert np.mean((p > 0.5) == data.contact) > 0.95


def test_tdnn_streaming_equals_batch(trained) -> None:
    data, filt, _ = trained
    batch, pb = filt.filter_sequence(data.ft, data.imu, data.episode)
    first = np.flatnonzero(data.episode == 0)
    out = [filt.update(data.ft[k], data.imu[k]) for k in first]
    np.testing.assert_allclose(np.array([o[0] for o in out]), batch[first], atol=1e-3)
    np.testing.assert_allclose([o[1] for o in out], pb[first], atol=1e-5)


def test_same_seed_gives_the_same_weights() -> None:
    data = _synthetic(200, seed=2)
    cfg = TDNNConfig(memory=2, hidden=16, head=8, epochs=2, batch_size=64, threads=1)
    a, _ = train_tdnn(data, None, cfg)
    b, _ = train_tdnn(data, None, cfg)
    for (ka, va), (_, vb) in zip(a.model.state_dict().items(), b.model.state_dict().items(),
                                 strict=True):  # fmt: skip
        assert torch.equal(va, vb), ka


def test_checkpoint_round_trip_gives_the_same_outputs(trained, tmp_path) -> None:
    data, filt, _ = trained
    save_checkpoint(filt, tmp_path / "tdnn.pt", train_s=1.0)
    loaded = load_checkpoint(tmp_path / "tdnn.pt")
    np.testing.assert_array_equal(
        loaded.filter_sequence(data.ft, data.imu, data.episode)[0],
        filt.filter_sequence(data.ft, data.imu, data.episode)[0],
    )


def test_truncated_or_corrupt_checkpoint_raises_a_clear_error(trained, tmp_path) -> None:
    _, filt, _ = trained
    path = tmp_path / "tdnn.pt"
    save_checkpoint(filt, path)
    raw = path.read_bytes()
    path.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match="corrupt or truncated"):
        load_checkpoint(path)
    path.write_bytes(b"not a checkpoint at all")
    with pytest.raises(ValueError, match="corrupt or truncated"):
        load_checkpoint(path)
    torch.save({"format": "something else"}, path)
    with pytest.raises(ValueError, match="not a"):
        load_checkpoint(path)


def test_mirror_signs_map_a_push_to_its_y_mirror_image() -> None:
    """The augmentation is physical: the wrench of a push mirrored in y is MIRROR * wrench."""
    rng = np.random.default_rng(3)
    flip = np.array([1.0, -1.0, 1.0])
    for _ in range(5):
        p, f = rng.normal(size=3), rng.normal(size=3)
        w = np.concatenate([f, np.cross(p, f)])
        wm = np.concatenate([f * flip, np.cross(p * flip, f * flip)])
        np.testing.assert_allclose(wm, w * MIRROR, atol=1e-12)


def test_frame_weights_keep_a_zero_weighted_set_out_of_the_fit() -> None:
    """A joined set with a wrong truth (3 x the push) bends the fit at weight 1 and leaves it
    as on the clean set alone at weight 0 (training loss and the validation's pick both)."""
    clean = _synthetic(400, seed=1)
    wrong = _synthetic(400, seed=3)
    wrong = ForceSet(wrong.ft, wrong.imu, 3.0 * wrong.wrench, wrong.contact,
                     wrong.impact_point, wrong.episode)  # fmt: skip
    joined = clean.concat(wrong)
    zero = np.r_[np.ones(len(clean)), np.zeros(len(wrong))]
    errors = {}
    for name, weight in (("one", None), ("zero", zero)):
        filt, _ = train_tdnn(joined, joined, TINY, weight=weight, val_weight=weight)
        w, _ = filt.filter_sequence(clean.ft, clean.imu, clean.episode)
        errors[name] = e_force(w, clean.wrench)
    assert errors["zero"] < 0.2 * e_force(clean.ft, clean.wrench)
    assert errors["one"] > 3.0 * errors["zero"]


@pytest.mark.parametrize(
    "weight, message",
    [(np.ones(3), "shape"), (-np.ones(400), "non-negative"), (np.zeros(400), "not all 0"),
     (np.full(400, np.nan), "finite")],
)  # fmt: skip
def test_bad_frame_weights_are_refused_by_name(weight, message) -> None:
    with pytest.raises(ValueError, match=message):
        train_tdnn(_synthetic(400, seed=1), None, TINY, weight=weight)
