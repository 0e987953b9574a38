"""Perceiving collisions on a filter's estimate (CannyCollision-v0's perception) and the pure
bookkeeping of benchmarks/false_alarms.py."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import canny_twin  # noqa: F401  (registers the ids)
from canny_twin.learners.force_filters import Unfiltered
from canny_twin.studies import false_alarms as fa
from canny_twin.studies.force_filters import perception_tdnn, shipped_filters

DT = 0.02


def _contact(n: int, start: int | None) -> np.ndarray:
    flags = np.zeros(n, dtype=bool)
    if start is not None:
        flags[start:] = True
    return flags


def test_a_perception_before_any_contact_is_a_false_alarm() -> None:
    out = fa.episode_outcome(30, _contact(100, 60), DT)
    assert out["false"] and out["perceived"] and not out["contact"]
    assert out["exposure_s"] == pytest.approx(30 * DT)


def test_a_perceived_contact_gives_its_delay_and_no_alarm() -> None:
    out = fa.episode_outcome(55, _contact(100, 50), DT)
    assert not out["false"] and out["contact"] and not out["missed"]
    assert out["delay_s"] == pytest.approx(5 * DT)
    assert out["exposure_s"] == pytest.approx(50 * DT)


def test_a_crossing_the_contact_flag_follows_at_once_is_that_contact_s() -> None:
    """The flag is sampled at a step's end: an impact inside step 49 that bounced off before it
    reads 50 N at 49 and is flagged at 50 (FLAG_LAG_STEPS); two steps before the flag, it is not."""
    at_once = fa.episode_outcome(49, _contact(100, 50), DT)
    assert not at_once["false"] and at_once["contact"] and not at_once["missed"]
    assert at_once["delay_s"] == 0.0
    early = fa.episode_outcome(48, _contact(100, 50), DT)
    assert early["false"] and not early["contact"]


def test_a_contact_perceived_too_late_or_never_is_missed() -> None:
    late = fa.episode_outcome(50 + round(fa.DETECT_WINDOW_S / DT) + 1, _contact(200, 50), DT)
    never = fa.episode_outcome(fa.NEVER, _contact(200, 50), DT)
    assert late["missed"] and never["missed"] and late["delay_s"] is None


def test_a_quiet_drive_counts_its_whole_length_as_exposure() -> None:
    out = fa.episode_outcome(fa.NEVER, _contact(100, None), DT)
    assert not (out["false"] or out["perceived"] or out["contact"])
    assert out["exposure_s"] == pytest.approx(100 * DT)


def test_rates_add_the_outcomes_up() -> None:
    outs = [fa.episode_outcome(30, _contact(100, None), DT)] * 2 + [
        fa.episode_outcome(fa.NEVER, _contact(100, None), DT)
    ]
    r = fa.rates(outs, [False, True, False], [False, False, False])
    assert r["false"] == 2 and r["perceived"] == 2 and r["false_collision_pct"] == 100.0
    assert r["false_alarms_per_h"] == pytest.approx(2 / ((30 + 30 + 100) * DT / 3600))
    assert r["tipped_pct"] == pytest.approx(100 / 3) and r["tipped_free_pct"] == r["tipped_pct"]
    assert r["missed_pct"] is None


def test_first_crossing_is_strictly_above_the_threshold() -> None:
    force = np.zeros((5, 6))
    force[2, 0] = 50.0
    force[3, 1] = 50.1
    assert fa.first_crossing(force, 50.0) == 3
    assert fa.first_crossing(np.zeros((4, 6)), 50.0) == fa.NEVER


def test_the_env_perceives_on_the_filter_as_the_study_computes_it() -> None:
    """The study logs with the threshold out of the way and filters offline; the env with the
    filter in the loop must end at the same step (the threshold does not touch the physics)."""
    lowpass = shipped_filters()["lowpass"]
    free = gym.make("CannyCollision-v0", room=43, force_threshold=1e9).unwrapped
    log = fa.drive(free, "spinning", 5, 300)
    wrench, _ = lowpass.filter_sequence(log.ft, log.imu)
    raw_at = fa.first_crossing(log.ft)
    filtered_at = fa.first_crossing(wrench)
    assert raw_at != fa.NEVER  # spinning at 2.5 rad/s: the raw reading crosses 50 N

    for filt, expected in (("raw", raw_at), (lowpass, filtered_at)):
        env = gym.make("CannyCollision-v0", room=43, perception=filt).unwrapped
        env.reset(seed=5)
        policy = fa.make_policy("spinning", env.action_space.high, np.random.default_rng(5))
        ended = fa.NEVER
        for k in range(300):
            _, _, terminated, _, info = env.step(policy(k))
            if terminated:
                ended = k
                assert info["perceived"] or info["tipped"]
                break
        assert ended == expected, (filt, ended, expected)
        if filt != "raw":
            assert ended == fa.NEVER or np.linalg.norm(info["perceived_force"]) > 50.0


def test_the_shipped_tdnn_in_the_loop_is_the_default_and_raw_is_the_unfiltered_reading() -> None:
    """Default perception: the shipped perception TDNN (its torch checkpoint and the numpy
    runtime the env loads give the same estimate); ``"raw"`` is the learners' Unfiltered."""
    nn = perception_tdnn()
    envs = {
        "default": gym.make("CannyCollision-v0", room=43).unwrapped,
        "nn": gym.make("CannyCollision-v0", room=43, perception=nn).unwrapped,
        "raw": gym.make("CannyCollision-v0", room=43, perception="raw").unwrapped,
        "unfiltered": gym.make("CannyCollision-v0", room=43, perception=Unfiltered()).unwrapped,
    }
    for env in envs.values():
        env.reset(seed=1)
    moved = 0.0
    for _ in range(40):
        info = {k: env.step(np.array([0.3, 0.0, 0.5]))[4] for k, env in envs.items()}
        np.testing.assert_array_equal(
            info["default"]["perceived_force"], info["nn"]["perceived_force"]
        )
        np.testing.assert_array_equal(
            info["raw"]["perceived_force"], info["unfiltered"]["perceived_force"]
        )
        moved = max(
            moved,
            float(
                np.abs(info["raw"]["perceived_force"] - info["default"]["perceived_force"]).max()
            ),
        )
    assert moved > 1.0, "the TDNN's estimate should differ from the raw reading while turning"


def test_a_perception_without_update_and_reset_is_refused() -> None:
    with pytest.raises(ValueError, match="perception must be one of"):
        gym.make("CannyCollision-v0", room=43, perception="nn")
    with pytest.raises(TypeError, match="perception must be.*update"):
        gym.make("CannyCollision-v0", room=43, perception=3)


def test_spinning_alarms_the_raw_reading_but_not_the_tdnn() -> None:
    """Spinning on the spot at the action box' 2.5 rad/s rocks the shell past 50 N with nothing
    touched; the shipped TDNN's external-force estimate stays below the threshold."""
    nn = perception_tdnn()
    env = gym.make("CannyCollision-v0", room=43, force_threshold=1e9).unwrapped
    raw_false = nn_false = 0
    for seed in range(3):
        log = fa.drive(env, "spinning", 100 + seed, 250)
        if log.contact.any():
            continue
        raw_false += fa.first_crossing(log.ft) != fa.NEVER
        wrench, _ = nn.filter_sequence(log.ft, log.imu)
        nn_false += fa.first_crossing(wrench) != fa.NEVER
    assert raw_false >= 2 and nn_false == 0, (raw_false, nn_false)
