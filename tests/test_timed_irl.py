"""The time-extended MaxEnt IRL (issue 17 item 4): its gradient is the log-likelihood's, it
recovers a known reward from paths sampled under it, and a personal-space term with time makes
the plan wait for a person crossing its way."""

import numpy as np
import pytest

from canny_twin.learners import maxent_irl as mi
from canny_twin.learners import timed_irl as ti
from canny_twin.scenes import passing

# a small corridor: 24 x 9 cells, walls around (the crop keeps only the free box)
FREE = np.zeros((26, 11), dtype=bool)
FREE[1:25, 1:10] = True
START, GOAL = (22, 5), (3, 5)


def _crossing(horizon: int, *, x: float = 12.0, t_cross: float = 10.0, speed: float = 1.0):
    """A person crossing the corridor at column x, at the centre line at step t_cross (cells)."""
    t = np.arange(horizon + 1)
    return np.stack([np.full(horizon + 1, x), 5.0 + speed * (t - t_cross)], axis=1)[:, None, :]


def _sample(theta, people, rng, n):
    scene = ti._scene(FREE, START, GOAL, people)
    sol = ti.solve(theta, scene)
    out = []
    for _ in range(n):
        s, path = scene.start, [scene.start]
        for t in range(scene.horizon):
            if s == scene.goal:
                break
            s = int(scene.succ[s, rng.choice(len(ti.ACTIONS), p=sol.policy[t, s])])
            path.append(s)
        out.append(ti.TimedDemo(scene.cells[np.array(path)] + scene.crop.offset, people))
    return out


def test_the_gradient_is_the_log_likelihood_s():
    horizon = 30
    people = _crossing(horizon)
    demo = _sample((-2.0, -3.0, 2.0, -0.5, -1.0), people, np.random.default_rng(1), 1)[0]
    scene = ti._scene(FREE, START, GOAL, people)
    states = np.array([scene.state(c) for c in demo.path[:-1]])
    actions = np.array([ti._action_index(d) for d in np.diff(demo.path, axis=0)])
    theta = np.array([-1.5, -2.0, 2.5, -0.3, -0.8])
    _, grad = ti._evaluate(theta, scene, states, actions)
    eps = 1e-5
    for k in range(5):
        up, down = theta.copy(), theta.copy()
        up[k] += eps
        down[k] -= eps
        numeric = (ti._evaluate(up, scene, states, actions)[0]
                   - ti._evaluate(down, scene, states, actions)[0]) / (2 * eps)  # fmt: skip
        assert grad[k] == pytest.approx(numeric, rel=1e-4, abs=1e-5), ti.PARAM_NAMES[k]


def test_recovers_a_known_reward_from_its_own_paths():
    horizon = 34
    rng = np.random.default_rng(0)
    true = np.array([-3.0, -4.0, 2.5, -0.5, -1.5])
    demos = []
    for t_cross in (6.0, 9.0, 12.0, 15.0):
        demos += _sample(true, _crossing(horizon, t_cross=t_cross), rng, 6)
    res = ti.timed_irl(free=FREE, demos=demos, horizon=horizon,
                       config=mi.IRLConfig(max_iterations=300))  # fmt: skip
    assert res.converged
    c, a, w, k, tau = res.theta
    assert w == pytest.approx(true[2], rel=0.3)
    assert a == pytest.approx(true[1], rel=0.5)
    assert c + tau == pytest.approx(true[0] + true[4], rel=0.2)  # the cost of a straight step
    assert res.log_likelihood[-1] > res.log_likelihood[0]


def test_the_plan_waits_for_a_person_crossing_its_way():
    horizon = 40
    # the person reaches the robot's line at step 8 where the robot would be at step 10: a
    # robot that passes at its own pace meets them
    people = _crossing(horizon, t_cross=8.0, speed=0.5)
    wary = ti.plan((-3.0, -8.0, 3.0, -0.5, -1.0), free=FREE, start=START, goal=GOAL,
                   people=people)  # fmt: skip
    blind = ti.plan((-3.0, 0.0, 3.0, -0.5, -1.0), free=FREE, start=START, goal=GOAL,
                    people=people)  # fmt: skip
    waits = lambda p: int((np.diff(p, axis=0) == 0).all(axis=1).sum())  # noqa: E731
    assert waits(blind) == 0 and len(blind) == 20  # straight along the line, 19 steps
    assert waits(wary) >= 2

    # the wary plan keeps further from the person at each step than the blind one
    def closest(p):
        return float(np.min(np.linalg.norm(p - people[: len(p), 0], axis=1)))

    assert closest(wary) > closest(blind) + 1.0


def test_bad_demonstrations_are_refused_with_the_reason():
    people = _crossing(20)
    with pytest.raises(ValueError, match="more than one cell"):
        ti.timed_irl(free=FREE, demos=[ti.TimedDemo(np.array([[22, 5], [20, 5]]), people)],
                     horizon=20)  # fmt: skip
    with pytest.raises(ValueError, match="exceeds the horizon"):
        path = np.stack([np.arange(22, 2, -1), np.full(20, 5)], axis=1)
        ti.timed_irl(free=FREE, demos=[ti.TimedDemo(path, _crossing(30))], horizon=10)
    bad = people.copy()
    bad[3, 0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        path = np.stack([np.arange(22, 2, -1), np.full(20, 5)], axis=1)
        ti.timed_irl(free=FREE, demos=[ti.TimedDemo(path, bad)], horizon=20)
    with pytest.raises(ValueError, match="not free"):
        ti.timed_irl(free=FREE, demos=[ti.TimedDemo(np.array([[0, 5], [1, 5]]), people)],
                     horizon=20)  # fmt: skip


def test_a_fast_recording_becomes_a_path_of_single_steps():
    # 0.2 m per 0.25 s: two cells a step, faster than the grid moves; the path lags, then
    # catches up and ends at the goal
    from canny_twin.scenes import hallway

    free = hallway.hallway_grid(hallway.layout())
    start, goal = (85, 26), (60, 26)
    t = np.arange(1, 151) * 0.02
    xy = hallway.cell_centre(start) + np.outer(np.minimum(t, 2.5), [-0.8, 0.0])
    path = passing.to_timed_grid_path(xy, free=free, start=start, goal=goal, record_dt=0.02,
                                      step_s=0.25)  # fmt: skip
    assert (np.abs(np.diff(path, axis=0)) <= 1).all()
    assert tuple(path[0]) == start and tuple(path[-1]) == goal
    assert len(path) - 1 == 25  # one cell a step from the first on: 25 cells
