"""People who walk the hallway (issue 17 item 4): walks, the lane rule, what a walker expects,
their bodies moving in MuJoCo, their pushes, and CannyPush-v0's ``walk`` argument."""

import math

import gymnasium as gym
import numpy as np
import pytest

from canny_twin.scenes import hallway, passing, walkers
from canny_twin.scenes.people import closest_approach, study_population


@pytest.fixture(scope="module")
def scene():
    return passing.HallwayScene(hallway.layout(moving=True), [study_population()[0]])


def test_walks_refuse_bad_values():
    with pytest.raises(ValueError, match="unknown walk kind"):
        walkers.Walk("jogging", (0.0, 0.0), 0.0, 1.0, 0.0, 3.0)
    with pytest.raises(ValueError, match="finite"):
        walkers.Walk("oncoming", (0.0, 0.0), math.nan, 1.0, 0.0, 3.0)
    with pytest.raises(ValueError, match="speed > 0"):
        walkers.Walk("oncoming", (0.0, 0.0), 0.0, 0.0, 0.0, 3.0)
    with pytest.raises(ValueError, match="unknown walk kind"):
        walkers.sample_walk("jogging", np.random.default_rng(0))


def test_sampled_walks_meet_a_robot_on_the_straight_line():
    lay = hallway.layout()
    rng = np.random.default_rng(3)
    for _ in range(20):
        on = walkers.sample_walk("oncoming", rng, lay=lay)
        assert on.heading == 0.0 and on.start_xy[0] < lay.people_xy[0, 0]  # from the goal's end
        assert abs(on.start_xy[1] - lay.start_xy[1]) <= walkers.BESIDE_OFFSET[1]
        over = walkers.sample_walk("overtaking", rng, lay=lay)
        assert over.start_xy[0] > lay.start_xy[0] and over.speed > walkers.TIMING_SPEED
        cross = walkers.sample_walk("crossing", rng, lay=lay)
        # at the centre line within the jitter of when a 0.4 m/s robot gets there
        at_line = cross.start_s + abs(lay.start_xy[1] - cross.start_xy[1]) / cross.speed
        robot_at = (lay.start_xy[0] - cross.start_xy[0]) / walkers.TIMING_SPEED
        assert abs(at_line - robot_at) <= 1.0 + 1e-9 or cross.start_s == 0.0
        for walk in (on, over, cross):
            end = walk.position(walk.length_m)
            assert lay.wall_x[0] < end[0] < lay.wall_x[1] and lay.wall_y[0] < end[1] < lay.wall_y[1]


def test_the_lane_rule_slows_stops_and_steps_aside():
    walk = walkers.Walk("oncoming", (0.0, 0.0), 0.0, 1.2, 0.0, 5.0)
    assert walkers.lane_step(walk, (0, 0), (3.0, 0.0)) == (1.2, 0.0)  # far ahead
    assert walkers.lane_step(walk, (0, 0), (0.7, 0.6)) == (1.2, 0.0)  # beside the lane
    speed, side = walkers.lane_step(walk, (0, 0), (0.6, 0.1))  # in the way, to the left
    assert speed == 0.0 and side < 0.0  # stops and steps right, away from the robot
    speed, _ = walkers.lane_step(walk, (0, 0), (0.75, 0.0))
    assert 0.0 < speed < 1.2
    # a robot moving across the lane to the walker's left: they step right, behind it
    speed, side = walkers.lane_step(walk, (0, 0), (0.6, -0.1), np.array([0.0, 0.4]))
    assert speed == 0.0 and side < 0.0


def test_a_walker_expects_the_closest_approach():
    # robot 2 m ahead, 0.5 m to the side, closing at 1.4 m/s: passes at 0.5 m
    assert closest_approach(np.array([2.0, 0.5]), np.array([-1.4, 0.0])) == pytest.approx(0.5)
    # moving away: the distance now
    assert closest_approach(np.array([2.0, 0.5]), np.array([1.0, 0.0])) == pytest.approx(
        math.hypot(2.0, 0.5)
    )
    # too far ahead for the 3 s horizon: where it is at 3 s
    assert closest_approach(np.array([10.0, 0.0]), np.array([-1.0, 0.0])) == pytest.approx(7.0)


def test_a_standing_person_cannot_be_given_a_walk():
    scene = passing.HallwayScene(hallway.layout(), [study_population()[0]])
    with pytest.raises(ValueError, match="moving=True"):
        scene.people[0].walk = walkers.Walk("oncoming", (-5.0, 0.0), 0.0, 1.0, 0.0, 3.0)


def test_a_walker_s_body_moves_at_their_pace(scene):
    lay = scene.layout
    walk = walkers.Walk("oncoming", (-5.5, 1.0), 0.0, 1.0, 0.5, 4.0)
    stand = lambda sc, t: np.zeros(2)  # noqa: E731  the robot stands at its start
    rec = passing.run_pass(scene, np.stack([lay.start_xy, lay.goal_xy]), walks=[walk],
                           velocity=stand, max_time=3.0, pushes_enabled=True)  # fmt: skip
    body = scene.people[0].body
    moved = scene.twin.data.xpos[body, 0] - (-5.5)
    assert moved == pytest.approx(1.0 * (3.0 - 0.5), abs=0.03)  # started at 0.5 s
    assert rec.people_track[-1, 0, 0] == pytest.approx(scene.twin.data.xpos[body, 0])
    np.testing.assert_allclose(scene.people[0].velocity, [1.0, 0.0], atol=1e-9)


def test_an_oncoming_walker_pushes_a_robot_out_of_their_lane(scene):
    lay = scene.layout
    y = float(lay.start_xy[1])
    walk = walkers.Walk("oncoming", (-4.0, y), 0.0, 1.0, 0.0, 7.0)
    stand = lambda sc, t: np.zeros(2)  # noqa: E731  a robot standing in the walker's way
    start = np.array([0.0, y])
    line = np.stack([start, lay.goal_xy])
    rec = passing.run_pass(scene, line, walks=[walk], velocity=stand, max_time=9.0)
    assert rec.pushes >= 1
    assert abs(rec.xy[-1, 1] - y) > 0.15  # pushed aside, out of the lane
    force = np.linalg.norm(rec.force, axis=1)
    strength = scene.people[0].participant.push_strength_n
    assert np.median(force[force > 0.5]) < 1.2 * strength  # a press, after a first touch at pace
    assert rec.people_track[-1, 0, 0] > start[0] + 0.5  # and the walker got past it
    assert not rec.tipped


def test_the_push_env_s_walk_argument():
    env = gym.make("CannyPush-v0", walk="oncoming")
    obs, info = env.reset(seed=4)
    assert obs.shape == (21 + 4,)
    first = info["people_xy"].copy()
    for _ in range(150):
        obs, *_ = env.step(np.array([0.3, 0.0, 0.0], np.float32))  # ahead: the robot faces -x
    assert env.observation_space.contains(obs)
    inner = env.unwrapped
    assert inner.scene.people[0].walk.kind == "oncoming"
    assert not np.allclose(inner.scene.people_xy, first)  # they walked
    _, info2 = env.reset(seed=4)
    np.testing.assert_allclose(info2["people_xy"], first)  # the seed fixes the walk
    env.close()
    with pytest.raises(ValueError, match="walk must be"):
        gym.make("CannyPush-v0", walk="jogging")
    from gymnasium.utils.env_checker import check_env

    check_env(gym.make("CannyPush-v0", walk="mixed").unwrapped, skip_render_check=True)
    default = gym.make("CannyPush-v0")
    assert default.observation_space.shape == (23,)  # the study's static default unchanged
    default.close()
