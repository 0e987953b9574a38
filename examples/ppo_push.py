"""Train Stable-Baselines3 PPO on CannyPush-v0 (cleanrl-style: typed args, one seeding block).

The observations mix metres, N and N m, m/s^2 (gravity on the IMU's z: 9.81) and rad/s, and
the dense progress reward is about 0.008 per 50 Hz step: both are normalised by a running
mean and variance (``VecNormalize``), saved beside the model for evaluation.

python examples/ppo_push.py --total-timesteps 150000 --participant 0
"""

from __future__ import annotations

import random
import time
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
import tyro
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from canny_twin.envs import EnvRegistration, register_envs

register_envs(
    [EnvRegistration("CannyPush-v0", "canny_twin.envs.push:CannyPushEnv", max_episode_steps=2000)]
)


@dataclass
class Args:
    exp_name: str = "ppo_push"
    """name of this experiment (part of the run name)"""
    seed: int = 1
    """seed of random, numpy, torch and the environment"""
    env_id: str = "CannyPush-v0"
    """Gymnasium id of the environment"""
    participant: int = 0
    """study participant (index into canny_twin.scenes.people.study_population())"""
    total_timesteps: int = 150_000
    """environment steps of training (50 per simulated second; about 5 min at ~500 steps/s)"""
    n_steps: int = 1024
    """rollout length per PPO update"""
    batch_size: int = 256
    """minibatch size"""
    learning_rate: float = 3e-4
    """Adam learning rate"""
    gamma: float = 0.995
    """discount (an episode is about 800 steps: 16 s at 50 Hz)"""
    normalize: bool = True
    """normalise observations and rewards (VecNormalize)"""
    out: Path = Path("runs")
    """folder for the trained model"""


def make_env(
    env_id: str, *, participant: int, seed: int, normalize: bool, gamma: float
) -> DummyVecEnv | VecNormalize:
    """One CannyPush-v0 in a vector env, optionally with running observation/reward scaling."""
    env = DummyVecEnv([lambda: gym.make(env_id, participant=participant)])
    env.seed(seed)
    if normalize:
        return VecNormalize(env, norm_obs=True, norm_reward=True, clip_obs=10.0, gamma=gamma)
    return env


def main(args: Args) -> Path:
    run_name = f"{args.env_id}__{args.exp_name}__{args.seed}__{int(time.time())}"
    random.seed(args.seed)
    np.random.seed(args.seed)  # noqa: NPY002 (cleanrl seeding block: legacy global state)
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)  # small MLPs: threads only contend (2-core machine)
    env = make_env(args.env_id, participant=args.participant, seed=args.seed,
                   normalize=args.normalize, gamma=args.gamma)  # fmt: skip
    model = PPO(
        "MlpPolicy",
        env,
        seed=args.seed,
        n_steps=args.n_steps,
        batch_size=args.batch_size,
        learning_rate=args.learning_rate,
        gamma=args.gamma,
        device="cpu",
        verbose=0,
    )
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.total_timesteps)
    sps = args.total_timesteps / (time.perf_counter() - t0)
    print(f"{run_name}: {args.total_timesteps} steps, SPS {sps:.0f}")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"{run_name}.zip"
    model.save(path)
    if isinstance(env, VecNormalize):
        env.save(str(path.with_suffix(".vecnormalize.pkl")))
    env.close()
    return path


if __name__ == "__main__":
    main(tyro.cli(Args))
