"""The PPO baseline of ``CannyPush-v0`` as a shippable policy (issue 12: every network a full run
trains ships with the project).

Stable-Baselines3 saves a PPO model as a zip with cloudpickled objects (the learning-rate schedule,
the spaces), which ``weights_only`` loading refuses. A checkpoint here holds tensors and plain
values only: the actor-critic's ``state_dict``, the observation normalisation of the
``VecNormalize`` it trained behind (running mean and variance, epsilon, clip), the shapes and
bounds of the spaces and the network layout. :func:`load_policy` rebuilds SB3's
``ActorCriticPolicy`` from them and reads the file with ``weights_only=True``;
:meth:`PushPolicy.act` normalises an observation as training did and returns the deterministic
action, as the benchmark evaluates it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from canny_twin.learners.checkpoints import load_weights

CHECKPOINT_FORMAT = "canny_twin.push_policy/1"


def _spaces(meta: dict[str, Any]):
    from gymnasium import spaces

    obs = spaces.Box(-np.inf, np.inf, shape=tuple(meta["obs_shape"]), dtype=np.float32)
    low = np.asarray(meta["action_low"], dtype=np.float32)
    high = np.asarray(meta["action_high"], dtype=np.float32)
    return obs, spaces.Box(low, high, dtype=np.float32)


def _build(meta: dict[str, Any]):
    from stable_baselines3.common.policies import ActorCriticPolicy

    obs_space, act_space = _spaces(meta)
    return ActorCriticPolicy(obs_space, act_space, lr_schedule=lambda _: 0.0,
                             net_arch=meta["net_arch"])  # fmt: skip


def save_policy(model, vec_normalize, path: str | Path) -> Path:
    """Write the trained PPO ``model`` and the ``VecNormalize`` it trained behind to ``path``."""
    policy = model.policy
    net_arch = policy.net_arch
    meta = {
        "format": CHECKPOINT_FORMAT,
        "obs_shape": list(policy.observation_space.shape),
        "action_low": [float(x) for x in policy.action_space.low],
        "action_high": [float(x) for x in policy.action_space.high],
        "net_arch": dict(net_arch) if isinstance(net_arch, dict) else list(net_arch),
        "obs_mean": torch.as_tensor(vec_normalize.obs_rms.mean, dtype=torch.float64),
        "obs_var": torch.as_tensor(vec_normalize.obs_rms.var, dtype=torch.float64),
        "epsilon": float(vec_normalize.epsilon),
        "clip_obs": float(vec_normalize.clip_obs),
    }
    path = Path(path)
    torch.save({**meta, "state_dict": policy.state_dict()}, path)
    return path


@dataclass
class PushPolicy:
    """A trained push-env policy: observation normalisation and SB3's actor-critic."""

    policy: Any
    obs_mean: np.ndarray
    obs_var: np.ndarray
    epsilon: float
    clip_obs: float

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """The observation as the policy saw it in training (VecNormalize's normalize_obs)."""
        z = (np.asarray(obs, dtype=np.float64) - self.obs_mean) / np.sqrt(
            self.obs_var + self.epsilon
        )
        return np.clip(z, -self.clip_obs, self.clip_obs).astype(np.float32)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The deterministic action for one observation."""
        obs = np.asarray(obs)
        if obs.shape != self.obs_mean.shape or not np.isfinite(obs).all():
            raise ValueError(
                f"observation must be {self.obs_mean.shape} finite values, got shape {obs.shape}"
            )
        action, _ = self.policy.predict(self.normalize(obs), deterministic=True)
        return action


def load_policy(path: str | Path) -> PushPolicy:
    """Read a checkpoint written by :func:`save_policy` (``weights_only``)."""
    data = load_weights(path, "push-policy")
    if not isinstance(data, dict) or data.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"checkpoint {path} is not a {CHECKPOINT_FORMAT} checkpoint")
    policy = _build(data)
    policy.load_state_dict(data["state_dict"])
    policy.set_training_mode(False)
    return PushPolicy(
        policy=policy,
        obs_mean=data["obs_mean"].numpy(),
        obs_var=data["obs_var"].numpy(),
        epsilon=float(data["epsilon"]),
        clip_obs=float(data["clip_obs"]),
    )
