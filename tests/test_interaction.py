"""Pushed passing runs, their grid demonstrations and the hallway grid."""

from __future__ import annotations

import numpy as np
import pytest

from canny_twin.data import passing_demos as pdm
from canny_twin.learners import grid_mdp
from canny_twin.learners import maxent_irl as mi
from canny_twin.scenes import hallway, passing
from canny_twin.scenes.people import Participant
from canny_twin.studies import interaction as social

PERSON = Participant("t", 0.8, 1, 0.03, 25.0, 0.66)


@pytest.fixture(scope="module")
def pushed() -> tuple[passing.HallwayScene, passing.PassRecord]:
    lay = hallway.layout()
    scene = passing.HallwayScene(lay, [PERSON])
    start = hallway.cell_centre(
        hallway.CYCLE1_START_CELLS[1]
    )  # 0.4 m left: towards the preferred side
    return scene, passing.run_pass(scene, np.stack([start, lay.goal_xy]))


def test_pushed_run_deviates_from_its_collision_course(pushed) -> None:
    scene, rec = pushed
    assert rec.reached and rec.pushes >= 1
    assert np.linalg.norm(rec.force, axis=1).max() > 5.0  # a real hand contact
    assert social.min_dist(rec.xy, scene.layout.people_xy) > 0.55  # straight line: 0.4 m
    assert rec.xy[:, 1].max() > 0.05 + 0.55  # pushed to the left, the preferred side


def test_grid_demonstration_is_8_connected_and_valid(pushed) -> None:
    scene, rec = pushed
    lay = scene.layout
    cells = passing.to_grid_path(rec.xy, free=scene.free, start=hallway.CYCLE1_START_CELLS[1],
                           goal=lay.goal_cell)  # fmt: skip
    steps = np.abs(np.diff(cells, axis=0))
    assert steps.max() == 1 and (steps.sum(axis=1) >= 1).all()
    assert tuple(cells[0]) == hallway.CYCLE1_START_CELLS[1] and tuple(cells[-1]) == lay.goal_cell
    grid_mdp.path_actions(cells)
    mi.validate_demo(mi.GridDemo(path=cells, people=np.array(lay.people_cells)), free=scene.free)


def test_grid_path_fills_jumps_and_leaves_walls() -> None:
    free = hallway.hallway_grid(hallway.layout())
    xy = np.array([[1.9, 0.05], [0.0, 5.0], [-4.4, 0.05]])  # a jump through the wall
    cells = passing.to_grid_path(xy, free=free, start=(85, 26), goal=(22, 26))
    assert np.abs(np.diff(cells, axis=0)).max() == 1
    assert free[cells[:, 0], cells[:, 1]].all()


def _corners(cells: np.ndarray) -> int:
    """How many cells of a path a diagonal step between its neighbours would skip."""
    return int((np.abs(cells[2:] - cells[:-2]).max(axis=1) <= 1).sum())


def test_grid_demonstration_takes_diagonal_steps_like_the_real_data(pushed) -> None:
    """A pushed pass in the real demonstrations' form: the real paths (shared/data) have at
    most 3 corners that one diagonal step spans and fewer than 2 steps beyond their forward
    cells on average; the staircase of axis steps a sampled trajectory crosses does not."""
    real = pdm.load_passing_demos(None)
    paths = [d.grid_path for c in ("passing_1", "passing_2") for d in real.cycle(c)]
    extra = [len(p) - 1 - abs(int(p[-1][0] - p[0][0])) for p in paths]
    assert max(_corners(p) for p in paths) <= 3 and np.mean(extra) < 2.0
    scene, rec = pushed
    start = hallway.CYCLE1_START_CELLS[1]
    cells = passing.to_grid_path(rec.xy, free=scene.free, start=start, goal=scene.layout.goal_cell)
    assert rec.xy[:, 1].max() - rec.xy[:, 1].min() > 0.5  # it drove at an angle to the grid
    # the cells the trajectory crosses, before the cut: a staircase of axis steps
    crossed = passing.nearest_free_cells(rec.xy, scene.free)
    crossed = crossed[np.r_[True, np.abs(np.diff(crossed, axis=0)).sum(axis=1) > 0]]
    assert _corners(crossed) >= 20
    assert _corners(cells) == 0
    # sideways steps only where the hand moved it faster sideways than forward, as in the real
    # paths (a staircase would add one per lateral cell: about 30 here)
    assert len(cells) - 1 - abs(start[0] - scene.layout.goal_cell[0]) <= max(extra)


def test_cut_corners_replaces_axis_corners_by_diagonals() -> None:
    stair = [(5, 0), (4, 0), (4, 1), (3, 1), (2, 1), (2, 2), (1, 2)]
    assert passing.cut_corners(stair) == [(5, 0), (4, 1), (3, 1), (2, 2), (1, 2)]
    straight = [(3, 0), (2, 0), (1, 0)]
    assert passing.cut_corners(straight) == straight


def test_hallway_grid_matches_the_study_costmap_band() -> None:
    free = hallway.hallway_grid(hallway.layout())
    assert free.shape == hallway.GRID_SHAPE
    column = np.flatnonzero(free[52])
    assert (column.min(), column.max()) == (12, 41)  # the study's lethal band: j <= 11, >= 42
    for cell in (*hallway.CYCLE1_START_CELLS, hallway.START_CELL, hallway.GOAL_CELL):
        assert free[cell]
    narrowed = hallway.hallway_grid(hallway.layout("obstacle"))
    assert narrowed[52].sum() < free[52].sum() / 2


def test_obstacle_avoidance_path_passes_close() -> None:
    lay = hallway.layout()
    cells = social.obstacle_avoidance_path(lay, hallway.hallway_grid(lay))
    d = social.min_dist(hallway.cell_centre(cells), lay.people_xy)
    assert social.PERSON_INFLATION <= d < social.PERSON_INFLATION + 0.15


@pytest.fixture(scope="module")
def felt(pushed) -> passing.PassRecord:
    """The pushed run's pass with the robot yielding to the hands' true force."""
    scene, _ = pushed
    start = hallway.cell_centre(hallway.CYCLE1_START_CELLS[1])
    return passing.run_pass(scene, np.stack([start, scene.layout.goal_xy]), force_source="contact")


def test_ground_truth_force_source_still_reaches_the_goal(pushed, felt) -> None:
    scene, _ = pushed
    lay = scene.layout
    rec = felt
    assert rec.reached and rec.pushes >= 1
    assert social.min_dist(rec.xy, lay.people_xy) > 0.55
    up = scene.twin.data.xmat[scene.twin.ids.base_body].reshape(3, 3)[2, 2]
    assert up > 0.95  # still upright


def test_the_ft_path_yields_to_its_own_braking_after_the_hand_lets_go(pushed, felt) -> None:
    """The same pass yielding to the F/T path and to the hands' true force: the F/T path's robot
    yields to more than the hands gave, most of it with no hand on the shell (braking its own
    yield reads as a push in the same direction), while the true force's robot yields to the
    hands and the shell's lean alone. Why the F/T path's learned distances lie closer to the
    people's preferences than the true force's (``benchmarks/whole_body.py --sections push``)."""
    from canny_twin.studies.social_navigation import reaction_stats

    ft, truth = reaction_stats([pushed[1]]), reaction_stats([felt])
    # measured at writing: F/T 2.27 x, 65 % without a hand; true force 0.97 x, 17 % (the
    # contact source's low-pass after the release, the lean, the hands' dropouts)
    assert ft["impulse_over_hand"] > 1.5 and ft["impulse_without_hand_pct"] > 40.0
    assert 0.8 < truth["impulse_over_hand"] < 1.3 and truth["impulse_without_hand_pct"] < 25.0


def test_reset_into_a_person_or_wall_raises(pushed) -> None:
    scene, _ = pushed
    person = scene.layout.people_xy[0]
    with pytest.raises(ValueError, match="overlap"):
        scene.reset(person + [0.3, 0.0])
    with pytest.raises(ValueError, match="overlap"):
        scene.reset(np.array([0.0, scene.layout.wall_y[1] - 0.1]))
    assert scene.spawn_clearance(scene.layout.start_xy) > 0.5


def test_scene_with_a_person_at_the_origin_settles_cleanly() -> None:
    # the twin settles its rest state at the origin: people there must not be in the way
    lay = hallway.HallwayLayout(people_cells=(tuple(hallway.world_to_cell([0.0, 0.0])),))
    scene = passing.HallwayScene(lay, [PERSON])
    scene.reset(lay.start_xy)
    assert scene.twin.data.xmat[scene.twin.ids.base_body][8] > 0.999
    assert np.abs(scene.twin.data.qvel).max() < 0.5
    assert not scene.twin.warnings()


def test_cycle1_starts_lie_the_start_offset_either_side_of_the_centre_line() -> None:
    right, left = (hallway.cell_centre(np.array(c)) for c in hallway.CYCLE1_START_CELLS)
    centre = hallway.cell_centre(np.array(hallway.layout().start_cell))
    np.testing.assert_allclose(left - centre, [0.0, hallway.CYCLE1_START_OFFSET], atol=1e-12)
    np.testing.assert_allclose(right - centre, [0.0, -hallway.CYCLE1_START_OFFSET], atol=1e-12)


def test_a_pass_does_not_depend_on_the_passes_before_it() -> None:
    lay = hallway.layout()
    pusher = Participant("t", 0.8, 1, 0.03, 25.0, 0.66)
    path = np.stack([hallway.cell_centre(np.array(hallway.CYCLE1_START_CELLS[0])), lay.goal_xy])
    shared = passing.HallwayScene(lay, [pusher])
    first = passing.run_pass(shared, path, seed=7)
    passing.run_pass(shared, path, seed=8)  # another run in between, other noise
    again = passing.run_pass(shared, path, seed=7)
    fresh = passing.run_pass(passing.HallwayScene(lay, [pusher]), path, seed=7)
    for rec in (again, fresh):
        assert rec.pushes == first.pushes
        np.testing.assert_array_equal(rec.xy, first.xy)


def test_a_contact_perception_source_is_the_tdnn_source_on_its_runtime() -> None:
    # ForceFeedback takes a ContactPerception on any estimator as "tdnn" takes the shipped one
    # (the gate and the start from the reading at rest included): on the shipped runtime both
    # drive the same pass, sample for sample
    from canny_twin.robot.perception import ContactPerception, TDNNRuntime

    lay = hallway.layout()
    scene = passing.HallwayScene(lay, [PERSON])
    path = np.stack([hallway.cell_centre(hallway.CYCLE1_START_CELLS[1]), lay.goal_xy])
    a = passing.run_pass(scene, path, force_source="tdnn", max_time=8.0)
    own = ContactPerception(TDNNRuntime.shipped())
    b = passing.run_pass(scene, path, force_source=own, max_time=8.0)
    assert a.pushes >= 1  # the hand pressed within the 8 s
    np.testing.assert_array_equal(a.xy, b.xy)
