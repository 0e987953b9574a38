"""Runs do not depend on their order (issue 14 item 4): an env's episode on what ran before it,
a force set on the other sets generated with it, a collision room on the rooms driven before."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import canny_twin  # noqa: F401  (registers the ids)
from canny_twin.data import collision_data as cd
from canny_twin.data import force_data as fd
from canny_twin.envs import REGISTRATIONS
from canny_twin.scenes.rooms import generate_room


def _rollout(env, seed: int, steps: int = 40) -> list[np.ndarray]:
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [obs]
    for _ in range(steps):
        obs, reward, *_ = env.step(rng.uniform(-0.3, 0.3, 3).astype(np.float32))
        out.append((obs, reward))
    return out


def _same(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, tuple):
        return all(_same(x, y) for x, y in zip(a, b, strict=True))
    return bool(np.array_equal(a, b))


@pytest.mark.parametrize("env_id", [reg.id for reg in REGISTRATIONS])
def test_an_episode_repeats_whatever_ran_before_it(env_id: str) -> None:
    fresh = gym.make(env_id)
    used = gym.make(env_id)
    _rollout(used, seed=11, steps=60)  # another episode first, on the same instance
    assert all(_same(a, b) for a, b in zip(_rollout(fresh, 3), _rollout(used, 3), strict=True))
    fresh.close(), used.close()


def test_a_force_set_has_the_same_bytes_alone_or_after_other_sets(tmp_path: Path) -> None:
    alone = fd.generate_suite(
        tmp_path / "alone", scale=0.01, workers=1, sets=["vinyl_rest_test"], progress=False
    )
    after = fd.generate_suite(
        tmp_path / "after", scale=0.01, workers=1,
        sets=["stone_motion_test", "vinyl_rest_test"], progress=False,
    )  # fmt: skip
    assert alone["vinyl_rest_test"]["sha256"] == after["vinyl_rest_test"]["sha256"]


def test_a_collision_room_drives_the_same_after_another_room() -> None:
    config = cd.CollisionConfig(examples=20, n_rooms=6, map_poses=5)
    room = generate_room(4)
    first = cd.drive_room(room, config, 6, seed=2)
    cd.drive_room(generate_room(1), config, 6, seed=2)
    again = cd.drive_room(room, config, 6, seed=2)
    assert first.keys() == again.keys()
    for key in first:
        np.testing.assert_array_equal(first[key], again[key], err_msg=key)
