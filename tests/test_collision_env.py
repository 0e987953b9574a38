"""CannyCollision-v0 and the collision-event dataset (thesis Sec. 4.4.1)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import gymnasium as gym
import h5py
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from canny_twin.data.collision_data import (
    FORCE_THRESHOLD,
    CollisionConfig,
    drive_room,
    external_wrench,
    generate_dataset,
    hexagon_point,
    hexagon_radius,
    load_dataset,
    near_miss_back,
    perceived_impact,
)
from canny_twin.envs import EnvRegistration, register_envs
from canny_twin.robot import constants as C
from canny_twin.scenes.rooms import small_room, table_room

register_envs(
    [
        EnvRegistration(
            "CannyCollision-v0",
            "canny_twin.envs.collision:CannyCollisionEnv",
            max_episode_steps=750,
            kwargs={},
        )
    ]
)


def _env(**kw: object) -> gym.Env:
    return gym.make("CannyCollision-v0", room=table_room(), **kw)


@pytest.mark.filterwarnings("ignore:.*symmetric and normalized space")
def test_check_env_is_clean() -> None:
    env = _env()
    check_env(env.unwrapped, skip_render_check=True)


def test_driving_into_furniture_terminates_with_ground_truth_contact() -> None:
    env = _env()
    env.reset(seed=0)
    env.unwrapped.twin.reset(pose=(0.6, 1.5, 0.0))  # facing the table 0.3 m away
    for _ in range(250):
        _obs, reward, terminated, truncated, info = env.step(np.array([0.4, 0.0, 0.0]))
        if terminated:
            break
    assert terminated and info["contact"] and reward == 0.0
    assert info["impact_point"][0] == pytest.approx(0.9, abs=0.1)  # the table top's edge


def test_observation_holds_laser_pose_ft_imu() -> None:
    obs, _ = _env().reset(seed=1)
    assert obs["laser"].shape == (360,) and obs["laser"].max() <= 10.0
    assert obs["pose"].shape == (3,) and obs["ft"].shape == (6,) and obs["imu"].shape == (6,)


def test_same_seed_same_episode() -> None:
    a, b = _env(), _env()
    oa, _ = a.reset(seed=3)
    ob, _ = b.reset(seed=3)
    for _ in range(5):
        oa, *_ = a.step(np.array([0.3, 0.0, 0.2]))
        ob, *_ = b.step(np.array([0.3, 0.0, 0.2]))
    assert all(np.array_equal(oa[k], ob[k]) for k in oa)


def test_collision_runs_give_positives_perceived_by_ft() -> None:
    ex = drive_room(table_room(), CollisionConfig(), 30, seed=0)
    pos = ex["label"] == 1
    assert pos.any() and (~pos).any()
    assert ex["gt_contact"][pos].mean() > 0.8  # the F/T threshold fires on real contacts


def test_positives_lie_on_the_ground_truth_border() -> None:
    """The F/T-perceived impact point (line of action into the hexagon, averaged over 0.2 s)
    lands on the object border the robot touched; the force direction alone on the footprint
    circle misses it far more often."""
    from canny_twin.scenes.mapping import ground_truth_map, room_grid

    room = table_room()
    grid = room_grid(room)
    gt = ground_truth_map(room, grid)
    share = {}
    for mode in ("hexagon", "circle"):
        ex = drive_room(room, CollisionConfig(impact=mode), 40, seed=1)
        pos = ex["pose"][ex["label"] == 1, :2]
        rc = grid.to_cell(pos)
        share[mode] = float(np.mean(gt[rc[:, 0], rc[:, 1]] == 1))
    assert share["hexagon"] >= 0.7
    assert share["hexagon"] > share["circle"] + 0.1


def test_external_wrench_at_rest_is_the_reading() -> None:
    ft = np.array([10.0, -5.0, 2.0, 0.3, -0.2, 0.1])
    assert np.allclose(external_wrench(ft, np.array([0.0, 0.0, C.GRAVITY])), ft)


@pytest.mark.parametrize("speed", [0.4, -0.4])
def test_removing_the_shell_inertia_halves_a_braking_reading(speed: float) -> None:
    """Braking from 0.4 m/s in free space, nothing touches the shell: over the 0.2 s window
    the tared reading shows the shell's inertia (about 14 N along the motion); removing m a
    with the IMU's acceleration leaves at most 60 % of it (the rest is the shell rocking on
    its mount, which the base's IMU does not see). The wrong sign would double it."""
    from canny_twin.robot.twin import CannyTwin

    twin = CannyTwin(seed=0)
    twin.reset(pose=(0.0, 0.0, 0.0))
    for _ in range(50):
        twin.step(np.array([speed, 0.0, 0.0]))
    ft, acc = np.zeros(6), np.zeros(3)
    for _ in range(11):
        twin.step(np.zeros(3))
        r = twin.read()
        ft += r.ft / 11
        acc += r.imu_acc / 11
    assert abs(ft[0]) > 8.0 and np.sign(ft[0]) == np.sign(speed)  # inertia pulls forward
    assert abs(external_wrench(ft, acc)[0]) < 0.6 * abs(ft[0])


def test_hexagon_radius_reaches_faces_and_corners() -> None:
    for face in C.SHELL_FACE_ANGLES:
        assert hexagon_radius(face) == pytest.approx(C.SHELL_INRADIUS)
        assert hexagon_radius(face + math.pi / 6) == pytest.approx(C.SHELL_CIRCUMRADIUS)


def test_contact_oracle_puts_positives_on_the_true_contact() -> None:
    """impact="contact" (a diagnostic oracle) stores MuJoCo's contact points: nearly all on
    the border that was hit, more than the perceived points."""
    from canny_twin.scenes.mapping import ground_truth_map, room_grid

    room = table_room()
    grid = room_grid(room)
    gt = ground_truth_map(room, grid)
    ex = drive_room(room, CollisionConfig(impact="contact"), 40, seed=1)
    pos = ex["label"] == 1
    rc = grid.to_cell(ex["pose"][pos, :2])
    assert np.mean(gt[rc[:, 0], rc[:, 1]] == 1) >= 0.9


def test_near_miss_goes_back_along_the_path_far_enough() -> None:
    """A straight drive at 1 cm per step: the near miss is the first pose back whose front
    point is at least the drawn distance short, and 0 where the run is too short."""
    ring = 20
    history = np.zeros((ring, 3))
    k = 30
    for j in range(k - ring + 1, k + 1):
        history[j % ring] = (0.01 * j, 0.0, 0.0)
    rng = np.random.default_rng(0)
    need = np.random.default_rng(0).uniform(0.05, 0.10)
    back = near_miss_back(history, k, ring, (0.05, 0.10), rng)
    assert back == math.ceil(round(need / 0.01, 9))
    assert near_miss_back(history, 3, ring, (0.05, 0.10), rng) == 0  # 3 steps: 2 cm only


def test_near_misses_are_free_cells_just_short_of_what_was_hit() -> None:
    """With ``near_miss`` every positive of a run long enough comes with a free example that
    the robot's front point passed 5-10 cm before: in a ground-truth free cell and touching
    nothing; without it the data has none, and its bytes are what they were."""
    from canny_twin.data.collision_data import KIND_NEAR_MISS
    from canny_twin.scenes.mapping import ground_truth_map, room_grid

    room = table_room()
    grid = room_grid(room)
    gt = ground_truth_map(room, grid)
    ex = drive_room(room, CollisionConfig(near_miss=(0.05, 0.10)), 60, seed=1)
    miss = ex["kind"] == KIND_NEAR_MISS
    assert miss.sum() >= 0.8 * (ex["label"] == 1).sum() > 0
    assert not ex["label"][miss].any() and not ex["gt_contact"][miss].any()
    rc = grid.to_cell(ex["pose"][miss, :2])
    assert np.mean(gt[rc[:, 0], rc[:, 1]] == 0) >= 0.8
    plain = drive_room(room, CollisionConfig(), 60, seed=1)
    assert not (plain["kind"] == KIND_NEAR_MISS).any()
    assert "near_miss" not in CollisionConfig().to_json()


@pytest.mark.parametrize(
    "bad",
    [
        {"impact": "ft"},
        {"impact_window": -0.1},
        {"near_miss": (0.1, 0.05)},
        {"near_miss": (0.0, 0.1)},
    ],
)
def test_bad_collision_config_raises(bad: dict) -> None:
    with pytest.raises(ValueError):
        CollisionConfig(**bad)


def test_hexagon_points_lie_inside_the_footprint() -> None:
    rng = np.random.default_rng(0)
    pts = np.array([hexagon_point(rng) for _ in range(200)])
    assert np.hypot(pts[:, 0], pts[:, 1]).max() <= 0.275


def test_dataset_is_reproducible_resumable_and_checked(tmp_path: Path, monkeypatch) -> None:
    import canny_twin.data.collision_data as cd

    monkeypatch.setattr(cd, "generate_room", lambda seed: small_room(seed))
    config = CollisionConfig(examples=20, n_rooms=6, splits=("test",), map_poses=10)
    a = generate_dataset(tmp_path / "a", config, workers=1, log=lambda s: None)
    b = generate_dataset(tmp_path / "b", config, workers=1, log=lambda s: None)
    assert a.read_bytes() == b.read_bytes()
    manifest = json.loads((tmp_path / "a" / "manifest.json").read_text())
    assert manifest["counts"]["examples"] == 20
    assert manifest["config"] == json.loads(json.dumps(dataclasses.asdict(config)))
    data = load_dataset(a)
    assert len(data) == 20 and set(data.occupancy) == {5}
    # resume: the shard is reused, nothing is regenerated
    lines: list[str] = []
    generate_dataset(tmp_path / "a", config, workers=1, log=lines.append)
    assert lines == []
    with h5py.File(a, "r") as f:
        assert f.attrs["format"] == "canny-collisions/1"
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "manifest.json").write_text((tmp_path / "a" / "manifest.json").read_text())
    (bad / a.name).write_bytes(a.read_bytes()[:1000])
    with pytest.raises(ValueError, match="truncated or corrupt"):
        load_dataset(bad / a.name)
    edited = bytearray(a.read_bytes())
    edited[len(edited) // 2] ^= 0xFF  # one byte inside the arrays
    (bad / a.name).write_bytes(bytes(edited))
    with pytest.raises(ValueError, match="sha256 differs from its manifest"):
        load_dataset(bad / a.name)
    (bad / "manifest.json").unlink()
    with pytest.raises(ValueError, match="manifest.json of .* does not exist"):
        load_dataset(bad / a.name)


@pytest.mark.parametrize("yaw_deg", [-45.0, -120.0])
def test_positive_heading_points_into_what_the_shell_hit(yaw_deg: float) -> None:
    """Driving obliquely (45 and 30 deg off the normal) into the wall y = 0 of the table room:
    the positive's heading is the perceived force flipped, so it turns from the approach
    towards the wall's normal (-y); sliding friction (0.4) keeps it up to atan(0.4) = 22 deg
    off, as it does the true contact force. The robot's own heading keeps the approach."""
    twin = table_room().make_twin(seed=0)
    yaw = math.radians(yaw_deg)
    twin.reset(pose=(1.5, 0.6, yaw))  # clear of the table (y >= 1.1)
    for _ in range(300):
        twin.step(np.array([0.4, 0.0, 0.0]))
        ft = twin.read().ft
        if np.linalg.norm(ft[:3]) > FORCE_THRESHOLD:
            break
    else:
        pytest.fail("the robot never perceived the wall")
    total = ft.copy()
    for _ in range(10):  # CollisionConfig.impact_window at 50 Hz
        twin.step(np.zeros(3))
        total += twin.read().ft
    point = perceived_impact(twin, total / 11, "hexagon", "impact")
    off = abs(math.degrees(math.remainder(point[2] + math.pi / 2, 2 * math.pi)))
    approach = abs(yaw_deg + 90.0)
    assert off < 0.5 * approach
    assert point[1] < 0.1  # on the shell's wall side, at the wall
    robot = perceived_impact(twin, total / 11, "hexagon", "robot")
    assert robot[2] == pytest.approx(twin.base_pose()[2])
    assert np.allclose(robot[:2], point[:2])


def test_bad_heading_mode_raises() -> None:
    with pytest.raises(ValueError, match="heading"):
        CollisionConfig(heading="force")
