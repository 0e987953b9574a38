"""Chapter 2's person guidance task: the scenario, CannyGuide-v0 and the thesis' policy."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gl_support import needs_gl

import canny_twin  # noqa: F401  (registers the ids)
from canny_twin.envs import guide
from canny_twin.scenes import guidance as G
from canny_twin.scenes import mobility_aids as MA


def test_pedestrians_go_to_the_stairs_and_everyone_else_to_the_elevator():
    assert G.goal_for("pedestrian") == "stairs"
    for cls in MA.CLASSES[1:]:
        assert G.goal_for(cls) == "elevator"
    with pytest.raises(ValueError, match="class"):
        G.goal_for("dog")


def test_the_area_of_interest_is_3_m_and_20_degrees_behind_the_robot():
    pose = G.WAIT_POSE  # facing +y: the rear camera looks along -y
    cam = G.camera_position(pose)
    assert G.in_area_of_interest(cam + [0.0, -2.0], pose)
    assert not G.in_area_of_interest(cam + [0.0, -3.2], pose)  # too far
    off = 2.0 * np.array([math.sin(math.radians(25)), -math.cos(math.radians(25))])
    assert not G.in_area_of_interest(cam + off, pose)  # 25 deg off the axis
    assert not G.in_area_of_interest(cam + [0.0, 2.0], pose)  # in front of the robot


def test_a_follower_waits_in_the_waiting_area_until_the_robot_leaves_then_keeps_their_distance():
    rng = np.random.default_rng(0)
    person = MA.random_person(rng, "crutches")
    f = G.Follower.draw(rng, person)
    dt, robot = 0.02, np.array(G.WAIT_POSE)
    for _ in range(int(20 / dt)):
        f.step(dt, robot, rng)
    assert f.phase == "wait"
    gap = np.linalg.norm(f.state.xy - G.camera_position(G.WAIT_POSE))
    assert gap == pytest.approx(np.hypot(f.approach, f.offset), abs=0.06)
    assert G.WAITING_AREA[0] <= f.approach <= G.WAITING_AREA[1]
    # The robot drives off along -x at 0.3 m/s: the follower follows, never above their speed.
    speeds, dists = [], []
    for _ in range(int(20 / dt)):
        robot = robot + [-0.3 * dt, 0.0, 0.0]
        f.step(dt, robot, rng)
        speeds.append(f.state.speed)
        dists.append(np.linalg.norm(robot[:2] - f.state.xy))
    assert f.phase == "follow"
    assert max(speeds) <= person.speed + 1e-9
    assert np.median(dists[-250:]) == pytest.approx(f.approach, abs=0.5)


def test_guidance_rewards_are_small_pure_functions():
    assert guide.progress_reward(5.0, 4.5, 2.0) == pytest.approx(1.0)
    assert guide.follower_reward(True, 0.02, 1.0) == pytest.approx(-0.02)
    assert guide.follower_reward(False, 0.02, 1.0) == 0.0
    assert guide.goal_reward("elevator", "elevator", True, 10.0) == 10.0
    assert guide.goal_reward("stairs", "elevator", True, 10.0) == -10.0
    assert guide.goal_reward("elevator", "elevator", False, 10.0) == -10.0  # follower left behind
    assert guide.goal_reward(None, "elevator", True, 10.0) == 0.0


def test_the_camera_streams_at_15_hz_and_the_follower_is_in_the_picture():
    needs_gl()
    env = gym.make("CannyGuide-v0", follower_class="walking_frame", camera_size=(160, 90))
    obs, info = env.reset(seed=3)
    assert obs["camera"].shape == (90, 160, 3) and obs["odometry"].shape == (7,)
    assert info["correct_goal"] == "elevator" and info["follower_in_view"]
    frames = [obs["camera"]]
    for _ in range(12):
        obs, reward, term, trunc, info = env.step(np.zeros(3, np.float32))
        frames.append(obs["camera"])
        assert reward == pytest.approx(sum(v for k, v in info.items() if k.startswith("reward_")))
    # 50 Hz steps of a 15 Hz stream: a new frame every 3 or 4 steps, held in between.
    changes = [i for i in range(1, len(frames)) if not np.array_equal(frames[i], frames[i - 1])]
    assert changes and all(b - a in (3, 4) for a, b in zip(changes, changes[1:], strict=False))
    env.close()


def test_guide_env_passes_gymnasiums_checker_and_refuses_bad_arguments():
    needs_gl()
    from gymnasium.utils.env_checker import check_env

    env = guide.CannyGuideEnv(follower_class="pedestrian", camera_size=(64, 36))
    check_env(env, skip_render_check=True)
    env.close()
    state_only = guide.CannyGuideEnv(camera_size=None)
    obs, _ = state_only.reset(seed=0)
    assert obs.shape == (7,)
    with pytest.raises(ValueError, match="follower_class"):
        guide.CannyGuideEnv(follower_class="cyclist")
    with pytest.raises(ValueError, match="camera_size"):
        guide.CannyGuideEnv(camera_size=(4, 4))


@pytest.mark.slow  # about a minute: a whole guidance run
def test_the_thesis_policy_guides_a_pedestrian_to_the_stairs():
    from canny_twin.studies.guidance import run_guidance

    row = run_guidance("pedestrian", 1, max_steps=2500)
    assert row["perceived_goal"] == "stairs" and row["reached_goal"] == "stairs"
    assert row["success"]
