"""Learners refuse bad configs and bad data before training, and stop where a loss diverges."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from canny_twin.checks import check_loss
from canny_twin.learners import collision_fcn as fcn
from canny_twin.learners import maxent_irl as mi
from canny_twin.learners.force_filters import ForceSet
from canny_twin.learners.tdnn import TDNNConfig, train_tdnn


def _force_set(n: int = 40, cols: int = 6) -> ForceSet:
    rng = np.random.default_rng(0)
    contact = np.arange(n) % 4 == 0
    return ForceSet(
        ft=rng.normal(size=(n, cols)),
        imu=rng.normal(size=(n, 6)),
        wrench=rng.normal(size=(n, 6)) * contact[:, None],
        contact=contact,
        impact_point=np.full((n, 3), np.nan),
        episode=np.zeros(n, np.int64),
    )


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"epochs": 0}, "TDNNConfig.epochs"),
        ({"memory": -1}, "TDNNConfig.memory"),
        ({"lr": float("nan")}, "TDNNConfig.lr"),
        ({"batch_size": 0}, "TDNNConfig.batch_size"),
        ({"use_imu": True, "momentum": 1.5}, "TDNNConfig.momentum"),
    ],
)
def test_tdnn_config_names_the_bad_field(change, match) -> None:
    with pytest.raises(ValueError, match=match):
        TDNNConfig(**change)


def test_tdnn_refuses_empty_misshapen_and_nan_sets() -> None:
    config = TDNNConfig(epochs=1, memory=2, hidden=8, head=4)
    with pytest.raises(ValueError, match=r"train.ft must have shape \(N >= 1, 6\)"):
        train_tdnn(_force_set(0), config=config)
    with pytest.raises(ValueError, match="train.ft must have shape"):
        train_tdnn(_force_set(cols=5), config=config)
    bad = _force_set()
    bad.imu[7, 2] = np.nan
    with pytest.raises(ValueError, match=r"train.imu holds NaN or inf in 1 rows \(first: row 7\)"):
        train_tdnn(bad, config=config)
    filt, info = train_tdnn(_force_set(), config=config)  # the same set, finite: it trains
    assert np.isfinite(info.history[-1]["loss"])


def test_a_diverging_loss_names_its_epoch_and_batch() -> None:
    with pytest.raises(FloatingPointError, match="epoch 3, batch 12"):
        check_loss("TDNN", float("nan"), epoch=2, batch=11)
    check_loss("TDNN", 0.5, epoch=0, batch=0)


def test_collision_training_refuses_bad_batches_and_configs() -> None:
    model = fcn.ARCHS["dilated_fcn"](20)
    labels = np.array([0, 1, 0, 1])

    def source(patches):
        return lambda idx: (patches[idx], labels[idx])

    config = fcn.TrainConfig(epochs=1, batch=2)
    nan = np.zeros((4, 20, 20), np.float32)
    nan[1, 3, 3] = np.nan
    with pytest.raises(ValueError, match=r"NaN or inf \(epoch 1, batch [12]\)"):
        fcn.train(model, source(nan), 4, config)
    with pytest.raises(ValueError, match=r"shape \(len, 20, 20\) for this model, got \(2, 7, 7\)"):
        fcn.train(model, source(np.zeros((4, 7, 7), np.float32)), 4, config)
    with pytest.raises(ValueError, match="TrainConfig.batch"):
        dataclasses.replace(config, batch=0)
    info = fcn.train(model, source(np.full((4, 20, 20), 0.5, np.float32)), 4, config)
    assert np.isfinite(info["loss"])


def test_irl_refuses_a_nan_start_and_a_one_dimensional_grid() -> None:
    with pytest.raises(ValueError, match="IRLConfig.init"):
        mi.IRLConfig(init=(np.nan, -1.0, 2.0, -0.5))
    with pytest.raises(ValueError, match="2-D boolean grid"):
        mi.maxent_irl(free=np.ones(9, bool), demos=[])
    with pytest.raises(ValueError, match="IRLConfig.max_iterations"):
        mi.IRLConfig(max_iterations=0)
