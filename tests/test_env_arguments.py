"""Environments refuse at construction what they cannot simulate, naming the argument, and
``reset`` refuses options it does not know."""

from __future__ import annotations

import math

import gymnasium as gym
import pytest

import canny_twin  # noqa: F401  registers the ids


@pytest.mark.parametrize(
    ("env_id", "kwargs", "error", "match"),
    [
        ("CannyForce-v0", {"motion": "no"}, TypeError, "CannyForceEnv.motion"),
        ("CannyForce-v0", {"noise": "none"}, TypeError, "CannyForceEnv.noise"),
        ("CannyForce-v0", {"press": {"peak_force": (1, 2)}}, TypeError, "CannyForceEnv.press"),
        ("CannyForce-v0", {"floor": 3}, TypeError, "CannyForceEnv.floor"),
        ("CannyPush-v0", {"start_offset": math.nan}, ValueError, "CannyPushEnv.start_offset"),
        ("CannyPush-v0", {"force_gain": math.inf}, ValueError, "CannyPushEnv.force_gain"),
        ("CannyPush-v0", {"goal_tolerance": math.nan}, ValueError, "CannyPushEnv.goal_tolerance"),
        ("CannyPush-v0", {"progress_weight": math.nan}, ValueError, "progress_weight"),
        ("CannyCollision-v0", {"force_threshold": math.inf}, ValueError, "force_threshold"),
    ],
)
def test_construction_names_the_bad_argument(env_id, kwargs, error, match) -> None:
    with pytest.raises(error, match=match):
        gym.make(env_id, **kwargs)


def test_reset_refuses_unknown_options() -> None:
    env = gym.make("CannyForce-v0")
    with pytest.raises(ValueError, match=r"unknown reset options \['bogus'\]"):
        env.reset(seed=0, options={"bogus": 1})
    with pytest.raises(TypeError, match="must be a dict or None"):
        env.reset(seed=0, options="str")
    env.reset(seed=0, options={})  # empty options are fine
    env.close()


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"tile_size": 0.01}, r"makes 1,440,000 tiles; at most 10,000"),
        ({"tile_size": 0.4, "lippage": 0.2}, r"Floor.lippage must be <= 0.005 m"),
        ({"roughness_rms": 0.5}, r"Floor.roughness_rms must be <= 0.005 m"),
        ({"friction": 5.0}, r"Floor.friction must be <= 2.0"),
    ],
)
def test_floors_outside_the_tested_range_are_refused_with_the_limit(change, match) -> None:
    from canny_twin.robot.floors import FLOORS

    with pytest.raises(ValueError, match=match):
        FLOORS["vinyl"].replace(**change)
