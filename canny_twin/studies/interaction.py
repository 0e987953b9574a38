"""The interaction cycles of thesis Sec. 5.5.3-5.5.4, with simulated participants whose
preferences are known: force-feedback passing runs (:mod:`canny_twin.scenes.passing`) become grid
demonstrations, MaxEnt IRL learns the person's reward from them.

* :func:`run_participant`: cycle 1 (robot starting 0.4 m right and left of the centre line on
  the straight start-goal path, pushes, IRL), cycle 2 (paths sampled from the learned policy,
  Eq. 5.16, pushes, IRL again from the cycle-1 reward), and the path replay (learned policy,
  the person's preferred path, obstacle avoidance only) with the Fig. 5.11 properties.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from canny_twin.data import passing_demos as pdm
from canny_twin.learners import grid_mdp
from canny_twin.learners import maxent_irl as mi
from canny_twin.scenes import hallway
from canny_twin.scenes.navigation import ForceSource
from canny_twin.scenes.passing import (
    HallwayScene,
    PassRecord,
    grid_to_world_path,
    run_pass,
    to_grid_path,
)
from canny_twin.scenes.people import Participant, preferred_path

#: Obstacle avoidance only (Sec. 5.5.4): the person is an obstacle inflated like the study's
#: costmap around people (README: inflation 0.55 m).
PERSON_INFLATION = 0.55


def obstacle_avoidance_path(lay: hallway.HallwayLayout, free: np.ndarray) -> np.ndarray:
    """Shortest start-goal cell path treating the people as obstacles (inflated 0.55 m)."""
    blocked = free.copy()
    ii, jj = np.indices(free.shape)
    centres = hallway.cell_centre(np.stack([ii, jj], axis=-1))
    for p in lay.people_xy:
        blocked &= np.linalg.norm(centres - p, axis=-1) >= PERSON_INFLATION
    r = grid_mdp.step_rewards(free=blocked)
    values, q, _ = grid_mdp.value_iteration(
        rewards=r, goal=lay.goal_cell, soft=False, tol=0.0, rtol=0.0
    )
    policy = grid_mdp.optimal_policy(values=values, q_values=q, goal=lay.goal_cell)
    first = np.zeros_like(policy)  # break ties deterministically: the first best action
    best = np.argmax(policy, axis=-1)
    np.put_along_axis(first, best[..., None], (policy.max(axis=-1) > 0)[..., None], axis=-1)
    return grid_mdp.sample_path(
        policy=first, start=lay.start_cell, goal=lay.goal_cell, rng=np.random.default_rng(0)
    )


# --- cycles --------------------------------------------------------------------------------------
def min_dist(xy: np.ndarray, people_xy: np.ndarray) -> float:
    """Smallest distance (m) from a path to any person's centre."""
    return min(pdm.min_distance(xy, p) for p in np.asarray(people_xy).reshape(-1, 2))


@dataclass
class ParticipantResult:
    """Cycles and path replay of one simulated participant."""

    participant: Participant
    cycle1: list[PassRecord] = field(default_factory=list)
    cycle2: list[PassRecord] = field(default_factory=list)
    demos1: list[np.ndarray] = field(default_factory=list)
    demos2: list[np.ndarray] = field(default_factory=list)
    theta1: np.ndarray | None = None
    theta2: np.ndarray | None = None
    learned_paths: list[np.ndarray] = field(default_factory=list)  # cell paths, final reward
    learned_mode: np.ndarray | None = None  # the final policy's most likely cell path
    preferred_xy: np.ndarray | None = None
    obstacle_cells: np.ndarray | None = None
    irl_iterations: tuple[int, int] = (0, 0)

    @property
    def learned_min_dist(self) -> float:
        """Mean minimum distance to the person of the paths sampled from the learned policy
        (the path replay of Sec. 5.5.4 samples the stochastic policy), each smoothed like the
        executed paths (:func:`grid_to_world_path`), m."""
        people = hallway.cell_centre(np.array([self.people_cell]))
        return float(np.mean([min_dist(grid_to_world_path(p), people) for p in self.learned_paths]))

    @property
    def learned_mode_min_dist(self) -> float:
        """Minimum distance of the learned policy's most likely path (smoothed), m."""
        people = hallway.cell_centre(np.array([self.people_cell]))
        return min_dist(grid_to_world_path(self.learned_mode), people)

    people_cell: hallway.Cell = hallway.PERSON_CELL


def _irl(
    free: np.ndarray,
    demos: list[np.ndarray],
    people: np.ndarray,
    init: Sequence[float],
    max_iterations: int,
) -> mi.IRLResult:
    """MaxEnt IRL with the published settings, stopped by the published rule (log-likelihood
    change < ll_tol and every gradient component < grad_tol) applied to the *projected*
    gradient (``IRLConfig.stop_rule="projected"``): the twin's cycle-2 demonstrations leave the
    nominal path further than any k <= 0 explains, so k sits on its clamp at 0 while dL/dk
    stays positive and the raw rule would never fire."""
    grid = [mi.GridDemo(path=d, people=people) for d in demos]
    config = mi.IRLConfig(
        init=tuple(float(x) for x in init), max_iterations=max_iterations, stop_rule="projected"
    )
    return mi.maxent_irl(free=free, demos=grid, config=config, resolution=hallway.GRID_RESOLUTION)


def combined_irl(free: np.ndarray, results: Sequence[ParticipantResult], people: np.ndarray,
                 max_iterations: int = 500) -> mi.IRLResult:  # fmt: skip
    """One IRL from the published start on every participant's cycle-2 demonstrations: the
    real study's passing_2 figure (k = -0.87) is this fit on all of its participants' demos
    (the combined model of Fig. 5.12), so the twin's like-for-like k is this one's."""
    demos = [d for r in results for d in r.demos2]
    return _irl(free, demos, people, mi.PUBLISHED_INIT, max_iterations)


def most_likely_path(policy: np.ndarray, *, start: hallway.Cell, goal: hallway.Cell) -> np.ndarray:
    """The policy's mode from ``start``: always the most probable action (first on ties), never
    a cell twice; shape (L, 2)."""
    state, path, seen = tuple(start), [tuple(start)], {tuple(start)}
    for _ in range(policy.shape[0] * policy.shape[1]):
        if state == tuple(goal):
            return np.array(path, dtype=np.int64)
        order = np.argsort(-policy[state], kind="stable")
        for a in order:
            if policy[state][a] <= 0.0:
                raise ValueError(f"the policy is stuck in {state}")
            nxt = (state[0] + int(grid_mdp.ACTIONS[a, 0]), state[1] + int(grid_mdp.ACTIONS[a, 1]))
            if nxt not in seen:
                break
        state = nxt
        seen.add(state)
        path.append(state)
    raise RuntimeError("the most likely path does not reach the goal")


def _sample(theta: np.ndarray, free: np.ndarray, lay: hallway.HallwayLayout, people: np.ndarray,
            n: int, rng: np.random.Generator) -> list[np.ndarray]:  # fmt: skip
    sol = mi.solve_policy(theta=theta, free=free, start=lay.start_cell, goal=lay.goal_cell,
                          people=people, visitation=False)  # fmt: skip
    return [
        grid_mdp.sample_path(policy=sol.policy, start=lay.start_cell, goal=lay.goal_cell, rng=rng)
        for _ in range(n)
    ]


def pass_seed(seed: int, cycle: int, k: int) -> int:
    """Sensor-noise seed of pass ``k`` of ``cycle`` (1 or 2) of a participant run with ``seed``:
    every pass is reproducible alone, whatever ran on the scene before."""
    return 1000 * int(seed) + 100 * int(cycle) + int(k)


def run_participant(
    participant: Participant,
    *,
    seed: int = 0,
    force_source: ForceSource = "ft",
    n_learned: int = 20,
    max_iterations: int = 500,
    scene: HallwayScene | None = None,
) -> ParticipantResult:
    """Cycle 1, IRL, cycle 2, IRL and the path replay for one participant (Sec. 5.5.3-5.5.4)."""
    lay = hallway.layout("one_person")
    scene = scene or HallwayScene(lay, [participant])
    scene.people[0].participant = participant
    free = scene.free
    people = np.array(lay.people_cells)
    rng = np.random.default_rng(seed)
    res = ParticipantResult(participant=participant, people_cell=lay.people_cells[0])
    # cycle 1: straight start-goal paths from 0.4 m right and left of the centre line
    for k, start in enumerate(hallway.CYCLE1_START_CELLS):
        path = np.stack([hallway.cell_centre(start), lay.goal_xy])
        rec = run_pass(scene, path, force_source=force_source, seed=pass_seed(seed, 1, k))
        res.cycle1.append(rec)
        res.demos1.append(to_grid_path(rec.xy, free=free, start=start, goal=lay.goal_cell))
    irl1 = _irl(free, res.demos1, people, mi.PUBLISHED_INIT, max_iterations)
    res.theta1 = irl1.theta
    # cycle 2: paths sampled from the learned policy (Eq. 5.16), pushes, IRL from theta1
    for k, cells in enumerate(_sample(irl1.theta, free, lay, people, 2, rng)):
        rec = run_pass(scene, grid_to_world_path(cells), force_source=force_source,
                       seed=pass_seed(seed, 2, k))  # fmt: skip
        res.cycle2.append(rec)
        res.demos2.append(to_grid_path(rec.xy, free=free, start=lay.start_cell, goal=lay.goal_cell))
    irl2 = _irl(free, res.demos2, people, irl1.theta, max_iterations)
    res.theta2 = irl2.theta
    res.irl_iterations = (irl1.iterations, irl2.iterations)
    # path replay: learned policy, the person's own preferred path, obstacle avoidance only
    final = mi.solve_policy(theta=irl2.theta, free=free, start=lay.start_cell,
                            goal=lay.goal_cell, people=people, visitation=False)  # fmt: skip
    res.learned_paths = [
        grid_mdp.sample_path(policy=final.policy, start=lay.start_cell, goal=lay.goal_cell,
                             rng=rng)
        for _ in range(n_learned)
    ]  # fmt: skip
    res.learned_mode = most_likely_path(final.policy, start=lay.start_cell, goal=lay.goal_cell)
    res.preferred_xy = preferred_path(
        participant, person_xy=lay.people_xy[0], start_xy=lay.start_xy, goal_xy=lay.goal_xy
    )
    res.obstacle_cells = obstacle_avoidance_path(lay, free)
    return res


def path_props(xy: np.ndarray, lay: hallway.HallwayLayout) -> pdm.PathProperties:
    """Fig. 5.11 properties of a world path in a layout (distance to the first person)."""
    return pdm.path_properties(xy, person=lay.people_xy[0], start=lay.start_xy, goal=lay.goal_xy)
