"""The moving-people study (issue 17 item 4): demonstrations in space and time, the two
planners, the summary and the replay."""

import numpy as np
import pytest

from canny_twin.learners import timed_irl as ti
from canny_twin.scenes import hallway, passing, walkers
from canny_twin.scenes.people import study_population
from canny_twin.studies import moving_people as mp

#: A wary time-extended reward (a wide, deep personal space) and a static one.
WARY_TIME = np.array([-5.0, -30.0, 8.0, -0.5, -2.0])
STATIC = np.array([-5.0, -5.0, 5.0, -0.5])


@pytest.fixture(scope="module")
def scene():
    return passing.HallwayScene(hallway.layout(moving=True), [study_population()[0]])


def _crossing_at(lay, x_c: float, t_centre: float) -> walkers.Walk:
    """A crossing walk from the lower wall that reaches the centre line at ``t_centre``."""
    y0 = lay.wall_y[0] + walkers.WALL_CLEARANCE
    speed = 1.0
    start_s = t_centre - (lay.start_xy[1] - y0) / speed
    return walkers.Walk("crossing", (x_c, y0), np.pi / 2, speed, start_s, 3.0)


def test_a_pass_becomes_both_kinds_of_demonstration(scene):
    lay = scene.layout
    walk = walkers.sample_walk("oncoming", np.random.default_rng(2), lay=lay)
    start = hallway.CYCLE1_START_CELLS[0]
    rec = passing.run_pass(scene, np.stack([hallway.cell_centre(start), lay.goal_xy]),
                           walks=[walk], seed=3)  # fmt: skip
    static = mp.static_demo(rec, free=scene.free, start=start, goal=lay.goal_cell)
    timed = mp.timed_demo(rec, free=scene.free, start=start, goal=lay.goal_cell,
                          record_dt=scene.twin.control_dt)  # fmt: skip
    # the static demo's person is where the walker was when the robot came closest
    k = int(np.argmin(np.linalg.norm(rec.xy - rec.people_track[:, 0], axis=1)))
    np.testing.assert_array_equal(static.people[0], hallway.world_to_cell(rec.people_track[k, 0]))
    assert tuple(timed.path[0]) == start and tuple(timed.path[-1]) == lay.goal_cell
    assert len(timed.people) == len(timed.path)
    # the timed path is where the robot was at every 0.25 s, within the lag of a push
    t = 40  # 10 s in
    cell = hallway.world_to_cell(rec.xy[round(t * ti.DT / scene.twin.control_dt) - 1])
    assert np.abs(timed.path[t] - cell).max() <= 2


def test_the_time_extended_planner_waits_for_a_crossing_walker(scene):
    lay = scene.layout
    # the walker crosses 2.5 m ahead of the robot's start when a robot at 0.4 m/s gets there
    x_c = float(lay.start_xy[0]) - 2.5
    walk = _crossing_at(lay, x_c, 2.5 / 0.4)
    line = np.stack([lay.start_xy, lay.goal_xy])
    timed = mp.TimedPlanner(WARY_TIME, scene.free, lay.goal_cell)
    rec = passing.run_pass(scene, line, walks=[walk], velocity=timed, max_time=12.0, seed=1)
    static = mp.StaticPlanner(STATIC, scene.free, lay.goal_cell)
    rec_s = passing.run_pass(scene, line, walks=[walk], velocity=static, max_time=12.0, seed=1)
    # the time-extended plan lets the walker cross first: the robot is still on the start's
    # side of their line when they reach the centre line, and keeps further from them
    at_centre = round(walk.start_s + (lay.start_xy[1] - walk.start_xy[1]) / walk.speed, 2)
    k = round(at_centre / scene.twin.control_dt) - 1
    assert rec.xy[k, 0] > x_c + 0.6
    assert mp.min_distance(rec) > mp.min_distance(rec_s)
    assert rec.xy[-1, 0] < x_c  # and then drives on past their line


def test_summarise_counts_what_it_says():
    track = np.zeros((3, 1, 2))
    recs = [
        passing.PassRecord(
            xy=np.array([[1.0, 0.0], [0.5, 0.0], [2.0, 0.0]]),
            force=np.zeros((3, 2)),
            people_xy=np.zeros((1, 2)),
            pushes=p,
            reached=r,
            duration_s=d,
            discomfort=0.0,
            people_track=track,
        )  # fmt: skip
        for p, r, d in ((2, True, 10.0), (0, False, 40.0))
    ]
    s = mp.summarise(recs)
    assert s["pushes"] == 1.0 and s["reached"] == 0.5 and s["runs"] == 2
    assert s["time_to_goal_s"] == 10.0  # reached runs only
    assert s["min_dist_m"] == pytest.approx(0.5)


def test_the_replay_records_both_planners(tmp_path):
    from canny_twin.replay.moving import write_moving_replay
    from canny_twin.replay.recorder import read_entity_paths

    result = mp.MovingResult(participant=study_population()[0], theta_static=STATIC,
                             theta_time=WARY_TIME)  # fmt: skip
    paths = write_moving_replay(tmp_path, result=result, kind="crossing", max_time=4.0)
    assert [p.name for p in paths] == [
        "moving_crossing_static_reward.rrd",
        "moving_crossing_time_reward.rrd",
    ]
    entities = read_entity_paths(paths[1])
    for entity in ("world/points/robot_trail", "world/points/walker_trail",
                   "world/points/plan", "plots/distance_m"):  # fmt: skip
        assert entity in entities, entity
    with pytest.raises(ValueError, match="unknown walk kind"):
        write_moving_replay(tmp_path, result=result, kind="jogging")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        write_moving_replay(tmp_path / "nowhere", result=result)


def test_the_paired_difference_and_its_target():
    from canny_twin.studies import whole_body

    same = mp.paired_difference([1, 2, 0, 3], [1, 2, 0, 3])
    assert same["mean"] == 0.0 and same["ci95"] == [0.0, 0.0]
    fewer = mp.paired_difference([2, 3, 2, 4, 3, 2], [1, 2, 1, 2, 2, 1])
    assert fewer["mean"] == pytest.approx(-7 / 6) and fewer["ci95"][1] < 0.0
    noisy = mp.paired_difference([0, 3, 0, 3], [3, 0, 2, 0])  # one fewer in total: chance
    assert noisy["ci95"][0] < 0.0 < noisy["ci95"][1]
    assert whole_body.targets({"moving": {"pushes_difference": fewer}}) == {
        "moving_fewer_pushes_with_time_reward": True
    }
    assert not whole_body.targets({"moving": {"pushes_difference": noisy}})[
        "moving_fewer_pushes_with_time_reward"
    ]
    with pytest.raises(ValueError, match="paired runs"):
        mp.paired_difference([1, 2], [1])


def test_cycles_must_be_one_or_two():
    with pytest.raises(ValueError, match="cycles must be 1 or 2"):
        mp.run_participant(study_population()[0], cycles=3)


@pytest.mark.slow  # about a minute: five passes of a walker and four IRL runs
def test_cycle_two_drives_each_reward_and_relearns_it(scene):
    res = mp.run_participant(study_population()[1], seed=3, demos_per_kind=1, evals_per_kind=1,
                             max_iterations=20, kinds=("crossing",), scene=scene)  # fmt: skip
    for name in mp.REWARDS:
        assert len(res.cycle2[name]) == 1 and len(res.passes[name]) == 1
    # the same walk for both planners in cycle 2, and each reward moved on from its cycle 1
    np.testing.assert_allclose(res.cycle2["static_reward"][0].people_track[0],
                               res.cycle2["time_reward"][0].people_track[0])  # fmt: skip
    assert not np.allclose(res.theta1["static_reward"], res.theta_static)
    assert not np.allclose(res.theta1["time_reward"], res.theta_time)
    one = mp.run_participant(study_population()[1], seed=3, demos_per_kind=1, evals_per_kind=1,
                             max_iterations=20, kinds=("crossing",), scene=scene,
                             cycles=1)  # fmt: skip
    assert one.cycle2 == {}
    np.testing.assert_allclose(one.theta_time, res.theta1["time_reward"])
