"""The shippable PPO baseline of CannyPush-v0: weights-only checkpoints that act as trained."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import canny_twin  # noqa: F401  (registers the ids)
from canny_twin.learners import push_policy as pp


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    env = VecNormalize(DummyVecEnv([lambda: gym.make("CannyPush-v0", participant=0)]))
    env.seed(0)
    model = PPO("MlpPolicy", env, seed=0, n_steps=64, batch_size=32, n_epochs=1, device="cpu")
    model.learn(total_timesteps=64)  # a few updates: the statistics and weights move off init
    env.training = False
    path = pp.save_policy(model, env, tmp_path_factory.mktemp("ppo") / "push_ppo.pt")
    return model, env, path


def test_a_loaded_policy_acts_as_the_trained_one(trained) -> None:
    model, env, path = trained
    policy = pp.load_policy(path)
    probe = gym.make("CannyPush-v0", participant=0)
    obs, _ = probe.reset(seed=3)
    for _ in range(5):
        expected, _ = model.predict(env.normalize_obs(obs), deterministic=True)
        np.testing.assert_allclose(policy.act(obs), expected, rtol=1e-6, atol=1e-6)
        obs, *_ = probe.step(expected)
    assert np.any(policy.obs_var != 1.0)  # the normalisation travelled with the weights


def test_bad_input_and_damaged_checkpoints_are_refused(trained, tmp_path) -> None:
    _, _, path = trained
    policy = pp.load_policy(path)
    with pytest.raises(ValueError, match="observation must be"):
        policy.act(np.zeros(3))
    with pytest.raises(ValueError, match="observation must be"):
        policy.act(np.full(policy.obs_mean.shape, np.nan))
    cut = tmp_path / "cut.pt"
    cut.write_bytes(path.read_bytes()[:200])
    with pytest.raises(ValueError, match="corrupt or truncated"):
        pp.load_policy(cut)
