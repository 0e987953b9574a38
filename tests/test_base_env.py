"""The shared env base (canny_twin.envs.base) and the dm_env adapter, on a tiny concrete env."""

from __future__ import annotations

import ctypes.util
import os
import sys

# Headless rendering must be chosen before mujoco is imported. Only where libEGL exists: mujoco's
# import itself fails when MUJOCO_GL names a missing library (PyOpenGL raises AttributeError).
if sys.platform.startswith("linux") and ctypes.util.find_library("EGL"):
    os.environ.setdefault("MUJOCO_GL", "egl")

import multiprocessing
import pickle
import unittest
import warnings
from collections.abc import Iterator

import cloudpickle
import dm_env
import gymnasium as gym
import numpy as np
import pytest
from dm_env import specs, test_utils
from gl_support import gl_works, needs_gl
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env
from gymnasium.wrappers import TimeLimit

from canny_twin.dm_env_adapter import DmEnvAdapter, space_to_spec
from canny_twin.envs import EnvRegistration, register_envs
from canny_twin.envs.base import CannyEnv
from canny_twin.robot import constants as C

OBS_BOUND = 1e3  # finite observation bounds, far outside anything the twin reads
EPISODE_STEPS = 8


class TwistTrackingEnv(CannyEnv[np.ndarray]):
    """Tiny concrete env: obs = base twist + F/T + IMU; reward = -|twist error|."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (15,), np.float64)

    def _get_obs(self) -> np.ndarray:
        reading = self.twin.read()
        return np.concatenate(
            [self.twin.base_twist(), reading.ft, reading.imu_acc, reading.imu_gyro]
        )

    def _get_rew(self, action: np.ndarray) -> tuple[float, dict[str, float]]:
        error = float(np.linalg.norm(action - self.twin.base_twist()))
        return -error, {"reward_twist": -error}


class TerminatingEnv(TwistTrackingEnv):
    """Terminates after three control steps (for the dm_env discount)."""

    def _terminated(self) -> bool:
        return self.twin.data.time >= 3 * self.dt - 1e-9


TEST_ID = "CannyBaseTest-v0"
SMALL_IMAGE = {"width": 64, "height": 48}  # software GL in CI: keep check_env's renders cheap
register_envs(
    [
        EnvRegistration(
            TEST_ID, TwistTrackingEnv, max_episode_steps=EPISODE_STEPS, kwargs=SMALL_IMAGE
        )
    ]
)


def rollout(env: gym.Env, seed: int, steps: int = 5) -> np.ndarray:
    obs, _ = env.reset(seed=seed)
    observations = [obs]
    for i in range(steps):
        obs, *_ = env.step(np.array([0.3, -0.1, 0.5 * i], dtype=np.float32))
        observations.append(obs)
    return np.array(observations)


# --- Gymnasium conformance ---------------------------------------------------------------------
def test_check_env_passes_with_only_unavoidable_warnings(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # Human mode must not open a window in a test run: without a display it renders offscreen.
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = gym.make(TEST_ID).unwrapped
    skip_render = not gl_works()  # probe outside: a failing GL backend warns on its own
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=skip_render)
    env.close()
    messages = [str(w.message) for w in caught]
    # Unavoidable by design: the action is a physical twist (m/s, rad/s), not a [-1, 1] box;
    # headless, human mode says once that it renders offscreen.
    expected = ("recommend using a symmetric and normalized space", "rendering offscreen instead")
    unexpected = [m for m in messages if not any(e in m for e in expected)]
    assert unexpected == []


def test_action_space_is_the_twist_box_of_the_velocity_limits() -> None:
    env = TwistTrackingEnv()
    assert env.action_space.dtype == np.float32
    np.testing.assert_array_equal(
        env.action_space.high, np.float32([C.MAX_LIN_VEL, C.MAX_LIN_VEL, C.MAX_ANG_VEL])
    )
    np.testing.assert_array_equal(env.action_space.low, -env.action_space.high)
    assert env.dt == pytest.approx(1.0 / C.CONTROL_HZ)


def test_constructor_rejects_bad_arguments_by_name() -> None:
    with pytest.raises(ValueError, match="render_mode"):
        TwistTrackingEnv(render_mode="ansi")
    with pytest.raises(ValueError, match="camera_name"):
        TwistTrackingEnv(camera_name="no_such_camera")
    with pytest.raises(ValueError, match="max_lin_vel"):
        TwistTrackingEnv(max_lin_vel=2 * C.MAX_LIN_VEL)


def test_register_envs_is_idempotent() -> None:
    registration = EnvRegistration(
        TEST_ID, TwistTrackingEnv, max_episode_steps=EPISODE_STEPS, kwargs=SMALL_IMAGE
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert register_envs([registration]) == []
        assert register_envs() == []
    assert gym.spec(TEST_ID).max_episode_steps == EPISODE_STEPS


def test_time_limit_truncates_at_max_episode_steps() -> None:
    env = gym.make(TEST_ID)
    env.reset(seed=0)
    flags = [env.step(np.zeros(3, np.float32))[3] for _ in range(EPISODE_STEPS)]
    assert flags == [False] * (EPISODE_STEPS - 1) + [True]


# --- seeding -----------------------------------------------------------------------------------
def test_same_seed_gives_identical_rollouts() -> None:
    np.testing.assert_array_equal(rollout(TwistTrackingEnv(), 7), rollout(TwistTrackingEnv(), 7))


def test_different_seeds_give_different_sensor_noise() -> None:
    env = TwistTrackingEnv()
    a, b = rollout(env, 1), rollout(env, 2)
    assert not np.any(a[:, 3:] == b[:, 3:])  # every F/T and IMU sample differs


def test_reset_without_seed_continues_the_seeded_stream() -> None:
    env = TwistTrackingEnv()
    env.reset(seed=3)
    first = env.reset()[0]
    env.reset(seed=3)
    np.testing.assert_array_equal(env.reset()[0], first)


# --- actions -----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("action", "problem"),
    [
        (np.zeros(2), "shape"),
        (np.zeros((1, 3)), "shape"),
        ([np.nan, 0.0, 0.0], "finite"),
        ([0.0, np.inf, 0.0], "finite"),
        (np.float32([0.0, 0.0, -np.inf]), "finite"),
        ("abc", "numeric"),
        (["0.1", "0", "0"], "numeric"),
        ([0.1, None, 0.0], "numeric"),
        ([True, False, True], "numeric"),
    ],
)
def test_bad_action_raises_value_error_and_leaves_the_sim_untouched(
    action: object, problem: str
) -> None:
    env = TwistTrackingEnv()
    env.reset(seed=0)
    env.step([0.2, 0.0, 0.1])
    qpos, qvel, time = env.twin.data.qpos.copy(), env.twin.data.qvel.copy(), env.twin.data.time
    with pytest.raises(ValueError, match=problem):
        env.step(action)
    np.testing.assert_array_equal(env.twin.data.qpos, qpos)
    np.testing.assert_array_equal(env.twin.data.qvel, qvel)
    assert env.twin.data.time == time


def test_actions_outside_the_box_are_clipped_to_it() -> None:
    env = TwistTrackingEnv(max_lin_vel=0.5)
    env.reset(seed=0)
    env.step([5.0, 0.0, 0.0])
    inside = env.twin.twist.copy()
    env.reset(seed=0)
    env.step([0.5, 0.0, 0.0])
    np.testing.assert_array_equal(env.twin.twist, inside)


# --- rewards -----------------------------------------------------------------------------------
def test_reward_terms_in_info_sum_to_the_reward() -> None:
    env = TwistTrackingEnv()
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(5):
        _, reward, _, _, info = env.step(env.action_space.sample())
        terms = {k: v for k, v in info.items() if k.startswith("reward_")}
        assert terms
        assert sum(terms.values()) == pytest.approx(reward, abs=1e-12)


def test_a_random_rollout_raises_no_mujoco_warnings() -> None:
    env = TwistTrackingEnv()
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(25):
        env.step(env.action_space.sample())
    assert env.twin.warnings() == {}


# --- pickling ----------------------------------------------------------------------------------
@pytest.mark.parametrize("dumps", [pickle.dumps, cloudpickle.dumps], ids=["pickle", "cloudpickle"])
def test_env_pickles_and_steps_on_identically(dumps: object) -> None:
    env = gym.make(TEST_ID)
    env.reset(seed=4)
    env.step([0.3, 0.0, 0.2])
    clone = pickle.loads(dumps(env))
    for _ in range(3):
        a = env.step([0.3, 0.1, 0.2])[0]
        b = clone.step([0.3, 0.1, 0.2])[0]
        np.testing.assert_array_equal(a, b)


@pytest.mark.skipif(
    "fork" not in multiprocessing.get_all_start_methods(), reason="needs the fork start method"
)
def test_async_vector_env_runs_the_env_in_workers() -> None:
    vec = gym.vector.AsyncVectorEnv([lambda: gym.make(TEST_ID)] * 2, context="fork")
    try:
        obs, _ = vec.reset(seed=[0, 1])
        vec.step(np.zeros((2, 3), np.float32))
    finally:
        vec.close()
    assert obs.shape == (2, 15)
    assert not np.array_equal(obs[0], obs[1])  # each worker got its own noise seed


def test_env_pickles_after_rendering() -> None:
    needs_gl()
    env = TwistTrackingEnv(render_mode="rgb_array", width=32, height=24)
    env.reset(seed=0)
    env.render()
    clone = pickle.loads(pickle.dumps(env))
    clone.step([0.1, 0.0, 0.0])
    assert clone.render().shape == (24, 32, 3)
    env.close()
    clone.close()


# --- rendering ---------------------------------------------------------------------------------
def test_rgb_array_render_is_an_h_w_3_uint8_image_of_the_robot() -> None:
    needs_gl()
    env = TwistTrackingEnv(render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame.shape == (48, 64, 3)
    assert frame.dtype == np.uint8
    assert frame.std() > 1.0  # not a blank image


def test_depth_array_render_is_an_h_w_depth_in_metres() -> None:
    needs_gl()
    env = TwistTrackingEnv(render_mode="depth_array", width=64, height=48)
    env.reset(seed=0)
    depth = env.render()
    env.close()
    assert depth.shape == (48, 64)
    # The follow camera is about 3.5 m from the robot.
    assert 1.0 < float(depth[24, 32]) < 6.0


def test_human_mode_without_a_display_renders_offscreen_and_returns_none(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    needs_gl()
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = TwistTrackingEnv(render_mode="human", width=32, height=24)
    with pytest.warns(UserWarning, match="rendering offscreen"):
        env.reset(seed=0)  # human mode renders on reset and step
    assert env.render() is None
    env.close()
    assert env.last_human_frame.shape == (24, 32, 3)


def test_close_twice_is_safe() -> None:
    env = TwistTrackingEnv(render_mode="rgb_array", width=8, height=8)
    env.close()
    env.close()


# --- dm_env adapter ----------------------------------------------------------------------------
class DmEnvAdapterContractTest(test_utils.EnvironmentTestMixin, unittest.TestCase):
    """dm_env's own interface checks, run through to the end of episodes (TimeLimit)."""

    def make_object_under_test(self) -> DmEnvAdapter:
        return DmEnvAdapter(TimeLimit(TwistTrackingEnv(), max_episode_steps=4), seed=0)

    def make_action_sequence(self) -> Iterator[np.ndarray]:
        for _ in range(10):  # crosses two episode ends
            yield self.make_action()


def test_dm_env_discount_is_0_on_termination() -> None:
    adapter = DmEnvAdapter(TimeLimit(TerminatingEnv(), max_episode_steps=10), seed=0)
    steps = [adapter.reset()] + [adapter.step(np.zeros(3, np.float32)) for _ in range(4)]
    assert [s.step_type for s in steps] == [
        dm_env.StepType.FIRST,
        dm_env.StepType.MID,
        dm_env.StepType.MID,
        dm_env.StepType.LAST,
        dm_env.StepType.FIRST,
    ]
    assert [s.discount for s in steps] == [None, 1.0, 1.0, 0.0, None]


def test_dm_env_discount_is_1_on_truncation() -> None:
    adapter = DmEnvAdapter(gym.make(TEST_ID), seed=0)
    adapter.reset()
    steps = [adapter.step(np.zeros(3, np.float32)) for _ in range(EPISODE_STEPS)]
    assert steps[-1].last()
    assert steps[-1].discount == 1.0
    assert "reward_twist" in adapter.last_info


def test_dm_env_specs_follow_the_gym_spaces() -> None:
    adapter = DmEnvAdapter(TwistTrackingEnv())
    action = adapter.action_spec()
    assert isinstance(action, specs.BoundedArray)
    assert action.dtype == np.float32
    np.testing.assert_array_equal(action.maximum, adapter.gym_env.action_space.high)
    assert adapter.observation_spec().shape == (15,)


def test_dict_space_becomes_a_dict_of_specs() -> None:
    space = spaces.Dict(
        {
            "ft": spaces.Box(-np.inf, np.inf, (6,), np.float64),
            "twist": spaces.Box(-1.0, 1.0, (3,), np.float32),
            "contact": spaces.Discrete(2),
        }
    )
    spec = space_to_spec(space)
    assert set(spec) == {"ft", "twist", "contact"}
    assert type(spec["ft"]) is specs.Array
    assert isinstance(spec["twist"], specs.BoundedArray)
    assert isinstance(spec["contact"], specs.DiscreteArray)
    assert spec["contact"].num_values == 2
    space.seed(0)
    sample = space.sample()
    for key in spec:
        spec[key].validate(np.asarray(sample[key], dtype=spec[key].dtype))
