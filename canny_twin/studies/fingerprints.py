"""Behaviour fingerprints: sha256 prefixes of what the same seeds produce, to compare two
commits (run this script on each and diff the output; a refactoring must not change a line).

    python benchmarks/fingerprints.py [envs] [irl] [force] [collision]   (default: all)

envs: 300/150/300-step rollouts of CannyForce-v0, CannyCollision-v0, CannyPush-v0 (seed 3,
uniform random actions from generator seed 1); irl: one simulated participant's interaction
cycles (iterations, theta, learned path); force: the vinyl_motion_train (3,000 frames) and
vinyl_rest_test (1,500 frames) sets at seed 0; collision: a 300-example, 2-room dataset.
"""

from __future__ import annotations

import argparse
import hashlib
import tempfile
import warnings
from pathlib import Path

import numpy as np


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(np.asarray(a, dtype=np.float64)).tobytes())
    return h.hexdigest()[:16]


def _flat(obs) -> np.ndarray:
    parts = obs.values() if isinstance(obs, dict) else [obs]
    return np.concatenate([np.ravel(v) for v in parts])


def envs() -> None:
    import gymnasium as gym

    import canny_twin  # noqa: F401  registers the ids

    for env_id, steps in (
        ("CannyForce-v0", 300),
        ("CannyCollision-v0", 150),
        ("CannyPush-v0", 300),
    ):
        env = gym.make(env_id)
        rng = np.random.default_rng(1)
        obs, info = env.reset(seed=3)
        rows = [_flat(obs)]
        for _ in range(steps):
            action = rng.uniform(env.action_space.low, env.action_space.high)
            obs, reward, term, _, info = env.step(action)
            scalars = [v for _, v in sorted(info.items()) if isinstance(v, (bool, float, int))]
            rows.append(np.r_[_flat(obs), reward, term, scalars])
            if term:
                obs, info = env.reset()
        env.close()
        print(env_id, _digest(*rows))


def irl() -> None:
    from canny_twin.scenes.people import get_participant
    from canny_twin.studies import interaction

    res = interaction.run_participant(get_participant(0), seed=0)
    print("irl", res.irl_iterations, _digest(res.theta1, res.theta2, res.learned_mode))


def force() -> None:
    from canny_twin.data import force_data
    from canny_twin.provenance import sha256

    with tempfile.TemporaryDirectory() as d:
        force_data.generate("vinyl_motion_train", out_dir=d, frames=3000, seed=0, progress=False)
        force_data.generate("vinyl_rest_test", out_dir=d, frames=1500, seed=0, progress=False)
        for f in sorted(Path(d).glob("*.h5")):
            print("force", f.name, sha256(f)[:16])


def collision() -> None:
    from canny_twin.data import collision_data as cd
    from canny_twin.provenance import sha256

    config = cd.CollisionConfig(examples=300, n_rooms=2, map_poses=10)
    with tempfile.TemporaryDirectory() as d:
        cd.generate_dataset(Path(d), config, seed=0, workers=1, log=lambda *_: None)
        for f in sorted(Path(d).rglob("*.h5")):
            print("collision", f.name, sha256(f)[:16])


CHECKS = {"envs": envs, "irl": irl, "force": force, "collision": collision}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checks", nargs="*", help=f"of {', '.join(CHECKS)} (default: all)")
    args = parser.parse_args(argv)
    unknown = [c for c in args.checks if c not in CHECKS]
    if unknown:
        parser.error(f"unknown checks {unknown}; checks: {', '.join(CHECKS)}")
    warnings.simplefilter("ignore")
    for name in args.checks or CHECKS:
        CHECKS[name]()
    return 0
