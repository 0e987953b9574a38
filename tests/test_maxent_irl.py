"""MaxEnt IRL of social navigation (thesis Sec. 5.4.2-5.4.3) and the real-data regression."""

from __future__ import annotations

import json

import numpy as np
import pytest

from canny_twin.data import passing_demos as pdm
from canny_twin.learners import grid_mdp
from canny_twin.learners import maxent_irl as mi

_DATA = pdm.default_path()
needs_data = pytest.mark.skipif(
    not _DATA.is_file(),
    reason=f"real passing demonstrations not found at {_DATA} (set {pdm.ENV_VAR})",
)
_TIGHT = mi.IRLConfig(vi_tol=1e-12, vi_rtol=0.0, min_mass=1e-13)


def _corridor() -> np.ndarray:
    free = np.ones((16, 9), dtype=bool)
    free[:, 0] = free[:, -1] = False
    return free


def _demos() -> list[mi.GridDemo]:
    people = np.array([[8, 4]])
    paths = [
        [
            (14, 4),
            (13, 4),
            (12, 5),
            (11, 6),
            (10, 7),
            (9, 7),
            (8, 7),
            (7, 7),
            (6, 6),
            (5, 5),
            (4, 4),
            (3, 4),
            (2, 4),
        ],
        [
            (14, 4),
            (13, 3),
            (12, 2),
            (11, 2),
            (10, 1),
            (9, 1),
            (8, 1),
            (7, 2),
            (6, 3),
            (5, 4),
            (4, 4),
            (3, 4),
            (2, 4),
        ],
    ]
    return [mi.GridDemo(path=np.array(p), people=people) for p in paths]


def test_gradient_matches_finite_differences_of_the_log_likelihood():
    groups = mi.group_demos(free=_corridor(), demos=_demos())
    theta = np.array([-2.0, -3.0, 2.0, -0.5])
    grad = mi.evaluate(theta=theta, groups=groups, config=_TIGHT).gradient
    h = 1e-5
    for i in range(4):
        step = np.zeros(4)
        step[i] = h
        up = mi.evaluate(theta=theta + step, groups=groups, config=_TIGHT).log_likelihood
        down = mi.evaluate(theta=theta - step, groups=groups, config=_TIGHT).log_likelihood
        assert grad[i] == pytest.approx((up - down) / (2 * h), rel=1e-5, abs=1e-6)


def test_graph_reward_equals_the_dense_reward_of_eq_5_27():
    free, demos = _corridor(), _demos()
    (group,) = mi.group_demos(free=free, demos=demos)
    theta = np.array([-2.0, -3.0, 2.0, -0.5])
    dense = mi.social_reward(theta=theta, free=free, goal=group.goal, features=group.features)
    sol = mi.solve_policy(
        theta=theta,
        free=free,
        start=group.start,
        goal=group.goal,
        people=group.people,
        config=_TIGHT,
    )
    np.testing.assert_array_equal(sol.reward, dense)
    values, q, _ = grid_mdp.soft_value_iteration(
        rewards=dense, goal=group.goal, tol=1e-12, rtol=0.0
    )
    np.testing.assert_allclose(sol.values, values, atol=1e-9)
    # expected visits from the start (Eq. 5.17): at least one at the start, the absorbing goal
    # not counted
    assert sol.visitation[tuple(group.start)] >= 1.0 - 1e-9
    assert sol.visitation[tuple(group.goal)] == 0.0
    lean = mi.solve_policy(theta=theta, free=free, start=group.start, goal=group.goal,
                           people=group.people, config=_TIGHT, visitation=False)  # fmt: skip
    assert lean.visitation is None
    np.testing.assert_array_equal(lean.policy, sol.policy)


def test_learning_raises_the_likelihood_of_the_demonstrations():
    result = mi.maxent_irl(free=_corridor(), demos=_demos(), config=mi.IRLConfig(max_iterations=60))
    assert result.log_likelihood[-1] > result.log_likelihood[0] + 1.0
    assert np.all(result.thetas[:, [0, 1, 3]] <= 0.0) and np.all(result.thetas[:, 2] >= 0.0)


def test_same_demonstrations_give_identical_results():
    runs = [
        mi.maxent_irl(free=_corridor(), demos=_demos(), config=mi.IRLConfig(max_iterations=20))
        for _ in range(2)
    ]
    np.testing.assert_array_equal(runs[0].thetas, runs[1].thetas)


def test_cell_and_metric_parameters_convert_both_ways():
    params = mi.from_cell_params(mi.PUBLISHED_PASSING_2, resolution=0.1)
    assert params.personal_width_m == pytest.approx(0.54563)
    assert params.step_per_m == pytest.approx(-54.126)
    np.testing.assert_allclose(mi.to_cell_params(params, resolution=0.1), mi.PUBLISHED_PASSING_2)
    coarse = mi.from_cell_params(mi.PUBLISHED_PASSING_2, resolution=0.2)
    np.testing.assert_allclose(mi.to_cell_params(coarse, resolution=0.2), mi.PUBLISHED_PASSING_2)


@pytest.mark.parametrize(
    ("path", "match"),
    [
        ([(14, 4), (13, 4), (11, 4), (10, 4)], "8-connected"),
        ([(14, 4), (15, 4), (16, 4)], "leaves"),
        (
            [(14, 4), (13, 4), (12, 4), (11, 4), (10, 4), (10, 5), (10, 6), (10, 7), (10, 8)],
            "goal .* obstacle",
        ),
        ([(3, 3), (3, 2), (3, 1), (3, 0), (2, 1)], "obstacle cell"),
    ],
)
def test_bad_demonstrations_are_rejected(path, match):
    demo = mi.GridDemo(path=np.array(path), people=np.array([[8, 4]]))
    with pytest.raises(ValueError, match=match):
        mi.group_demos(free=_corridor(), demos=[demo])


# ---------------------------------------------------------------------------------------------
# The real passing demonstrations
# ---------------------------------------------------------------------------------------------


def test_missing_truncated_and_malformed_files_give_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match=pdm.ENV_VAR):
        pdm.load_passing_demos(tmp_path / "absent.json")
    truncated = tmp_path / "truncated.json"
    truncated.write_text('{"map": {"cost": [[1, 2], [3')
    with pytest.raises(ValueError, match="truncated"):
        pdm.load_passing_demos(truncated)
    malformed = tmp_path / "malformed.json"
    malformed.write_text(
        json.dumps(
            {
                "map": {"cost": [[1, 2]], "resolution_m": 0.1, "origin_xy_m": [0, 0]},
                "participants": {"1": {"passing_2": [{"world_xy": []}]}},
            }
        )
    )
    with pytest.raises(ValueError, match="world_xy"):
        pdm.load_passing_demos(malformed)


def test_area_to_line_of_a_triangle():
    xy = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]])
    assert pdm.area_to_line(xy, start=xy[0], goal=xy[-1]) == pytest.approx(1.0)
    crossing = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, -1.0], [3.0, 0.0]])
    assert pdm.area_to_line(crossing, start=crossing[0], goal=crossing[-1]) == pytest.approx(1.5)


@pytest.fixture(scope="module")
def real() -> pdm.PassingDemos:
    return pdm.load_passing_demos(_DATA)


@needs_data
def test_the_file_holds_26_passing_2_demonstrations_with_one_start_goal_and_person(real):
    demos = real.cycle("passing_2")
    assert len(real.participants) == 13 and len(demos) == 26
    assert {d.start for d in demos} == {(85, 26)} and {d.goal for d in demos} == {(22, 26)}
    assert {tuple(d.people_cells[0]) for d in demos} == {(52, 26)}


@needs_data
def test_demo_path_properties_match_the_published_figures(real):
    summary = pdm.summarize([pdm.demo_properties(d, real.costmap) for d in real.cycle("passing_2")])
    for name, (mean, std) in {
        "min_dist_m": (0.74, 0.10),
        "length_m": (6.76, 0.16),
        "area_m2": (2.39, 0.45),
    }.items():
        assert summary[name]["mean"] == pytest.approx(mean, abs=0.005), name
        assert summary[name]["std"] == pytest.approx(std, abs=0.005), name


@needs_data
def test_irl_on_the_26_real_demonstrations_recovers_the_published_parameters(real):
    demos = [mi.GridDemo(path=d.grid_path, people=d.people_cells) for d in real.cycle("passing_2")]
    result = mi.maxent_irl(
        free=real.costmap.free(), demos=demos, resolution=real.costmap.resolution
    )
    assert result.converged
    np.testing.assert_allclose(result.theta, mi.PUBLISHED_PASSING_2, rtol=0.01)
    assert result.params.personal_width_m == pytest.approx(0.546, abs=0.005)


def test_the_projected_stopping_rule_ends_where_only_clamped_components_push():
    config = mi.IRLConfig(max_iterations=400, stop_rule="projected")
    result = mi.maxent_irl(free=_corridor(), demos=_demos(), config=config)
    assert result.converged and result.iterations < config.max_iterations
    change = abs(result.log_likelihood[-1] - result.log_likelihood[-2])
    projected = mi.projected_gradient(result.theta, result.gradients[-1])
    assert change < config.ll_tol and np.max(np.abs(projected)) < config.grad_tol
    np.testing.assert_array_equal(result.theta, result.thetas[-1])  # stopped before stepping
    with pytest.raises(ValueError, match="stop_rule"):
        mi.IRLConfig(stop_rule="early")


def test_projected_gradient_drops_only_components_pushing_out_of_range():
    theta = np.array([0.0, -1.0, 0.0, 0.0])  # c and k on their clamp at 0, w at its bound 0
    g = mi.projected_gradient(theta, np.array([2.0, 3.0, -4.0, -5.0]))
    np.testing.assert_array_equal(g, [0.0, 3.0, 0.0, -5.0])
