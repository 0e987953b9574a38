"""Passing people who walk: the static reward against the time-extended one (issue 17 item 4;
thesis Sec. 5.5.5 and 5.6).

Per simulated participant (their preferences as in the static study, ``scenes.people``):

1. **Demonstrations.** The robot drives the study's straight start-goal line (from 0.4 m right
   and left of the centre line, as cycle 1) with the participant walking one of the three walks
   of :mod:`canny_twin.scenes.walkers` (oncoming, crossing, overtaking); the participant pushes
   it when it comes closer than they like, and the robot yields (v_c = k F). Each run becomes a
   grid path for the static learner, with the person at the cell they stood on when the robot
   came closest, and a path in space and time for the time-extended learner, with the person
   where they were at every step.
2. **Learning.** The static reward (c, A, w, k) by :func:`~canny_twin.learners.maxent_irl.
   maxent_irl`, the time-extended one (c, A, w, k, tau) by :func:`~canny_twin.learners.timed_irl.
   timed_irl`, both with the published settings from the published start.
3. **Cycle 2** (``cycles=2``, the default; the thesis' protocol, Sec. 5.5.3: the robot drives
   what it learned, the person corrects it, it learns again). Each planner below drives its own
   cycle-1 reward past new walks (the same walks, starts and seeds for both), is pushed, and its
   reward is learned again from its cycle-1 theta on those runs alone, as the static study's
   cycle 2 does. Without it the time-extended reward gave no fewer pushes than the static one
   (1.32 against 1.36 per run, interval -0.17 to +0.08 at 35eed39): one cycle of straight-line
   runs shows the robot being pushed, not how to pass a walker, and the crossing walkers pushed
   the time-extended robot more (1.85 against 1.62).
4. **Passing on fresh walks** (other seeds, the centre start). Both planners replan every
   :data:`REPLAN_S` from where the robot is: the static one on the person's current position
   (what a costmap-based planner does), the time-extended one on a constant-velocity prediction
   of the person's walk from their position and velocity (a tracker's output: the twin gives
   the true ones). The participant still pushes, and the robot still yields.

Reported per reward: pushes per run, the smallest robot-person distance (centre to centre), the
time to the goal and how often it was reached (:func:`summarise`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from canny_twin.learners import grid_mdp
from canny_twin.learners import maxent_irl as mi
from canny_twin.learners import timed_irl as ti
from canny_twin.scenes import hallway, walkers
from canny_twin.scenes.navigation import PathFollower
from canny_twin.scenes.passing import (
    HallwayScene,
    PassRecord,
    grid_to_world_path,
    nearest_free_cells,
    run_pass,
    to_grid_path,
    to_timed_grid_path,
)
from canny_twin.scenes.people import Participant
from canny_twin.studies.interaction import most_likely_path

#: Both planners replan this often, s.
REPLAN_S = 0.5
#: The time-extended planner drives its plan's velocity, at most MAX_SPEED (the path
#: follower's 0.4 m/s along plus its 0.2 m/s sideways), m/s.
MAX_SPEED = math.hypot(0.4, 0.2)
#: Steps of slack beyond the shortest way to the goal that a plan may spend (waiting), and the
#: learner's horizon beyond the longest demonstration.
PLAN_SLACK = 24
LEARN_SLACK = 16
MAX_TIME_S = 40.0
REWARDS = ("static_reward", "time_reward")
#: Learning cycles (module docstring): 2 as the thesis' study; 1 leaves out cycle 2.
CYCLES = 2


def _cells(xy: np.ndarray) -> np.ndarray:
    """World positions as fractional cell indices (cell centres are integers)."""
    return (np.asarray(xy, float) - hallway.GRID_ORIGIN) / hallway.GRID_RESOLUTION - 0.5


def _snap(free: np.ndarray, xy: np.ndarray) -> tuple[int, int]:
    """The free cell nearest to a world position (the demonstrations' rule)."""
    cell = nearest_free_cells(np.asarray(xy, float)[None], free)[0]
    return int(cell[0]), int(cell[1])


# --- demonstrations ------------------------------------------------------------------------------
def static_demo(rec: PassRecord, *, free: np.ndarray, start: hallway.Cell,
                goal: hallway.Cell) -> mi.GridDemo:  # fmt: skip
    """A pass as the static learner sees it: the path, the person where the robot came closest."""
    d = np.linalg.norm(rec.xy[:, None] - rec.people_track, axis=-1)  # (T, P)
    at = np.argmin(d, axis=0)
    people = np.array([hallway.world_to_cell(rec.people_track[t, p]) for p, t in enumerate(at)])
    return mi.GridDemo(path=to_grid_path(rec.xy, free=free, start=start, goal=goal), people=people)


def timed_demo(rec: PassRecord, *, free: np.ndarray, start: hallway.Cell, goal: hallway.Cell,
               record_dt: float) -> ti.TimedDemo:  # fmt: skip
    """A pass in space and time: the robot's cell and the people's positions every ti.DT."""
    path = to_timed_grid_path(rec.xy, free=free, start=start, goal=goal, record_dt=record_dt,
                              step_s=ti.DT)  # fmt: skip
    k = np.arange(len(path)) * ti.DT / record_dt - 1.0  # record index at each step
    idx = np.clip(np.round(k).astype(int), 0, len(rec.xy) - 1)
    return ti.TimedDemo(path=path, people=_cells(rec.people_track[idx]))


# --- planners ------------------------------------------------------------------------------------
class StaticPlanner:
    """The static reward replanned every REPLAN_S on the people's current positions: the most
    likely path of its MaxEnt policy, driven by the path follower."""

    def __init__(self, theta: Sequence[float], free: np.ndarray, goal: hallway.Cell) -> None:
        self.theta, self.free, self.goal = np.asarray(theta, float), free, goal
        self._next = 0.0
        self._follower: PathFollower | None = None

    def __call__(self, scene: HallwayScene, t: float) -> np.ndarray:
        xy = scene.twin.base_pose()[:2]
        if t >= self._next or self._follower is None:
            self._next = t + REPLAN_S
            start = _snap(self.free, xy)
            if start != tuple(self.goal):
                sol = mi.solve_policy(theta=self.theta, free=self.free, start=start,
                                      goal=self.goal, people=_cells(scene.people_xy),
                                      visitation=False)  # fmt: skip
                cells = most_likely_path(sol.policy, start=start, goal=self.goal)
                path = grid_to_world_path(cells)
                path[0] = xy
                self._follower = PathFollower(path)
        if self._follower is None:
            return np.zeros(2)
        return self._follower.velocity(xy)


class TimedPlanner:
    """The time-extended reward replanned every REPLAN_S on a constant-velocity prediction of
    the people's walks; the robot drives the plan's velocity (from the robot's position to the
    next cells, one every ti.DT), so a plan that waits makes it wait."""

    def __init__(self, theta: Sequence[float], free: np.ndarray, goal: hallway.Cell) -> None:
        self.theta, self.free, self.goal = np.asarray(theta, float), free, goal
        self._next = 0.0
        self._ref: tuple[float, np.ndarray] | None = None  # plan start time, world points

    def __call__(self, scene: HallwayScene, t: float) -> np.ndarray:
        xy = scene.twin.base_pose()[:2]
        if t >= self._next or self._ref is None:
            self._next = t + REPLAN_S
            start = _snap(self.free, xy)
            if start != tuple(self.goal):
                horizon = int(grid_mdp.octile_distance(np.array(start), np.array(self.goal)))
                horizon += PLAN_SLACK
                times = np.arange(horizon + 1) * ti.DT
                people = np.stack([
                    walkers.predict_positions(p.xy, p.velocity, times, bounds=p.bounds)
                    for p in scene.people
                ], axis=1)  # fmt: skip
                cells = ti.plan(self.theta, free=self.free, start=start, goal=self.goal,
                                people=_cells(people))  # fmt: skip
                ref = hallway.cell_centre(cells)
                ref[0] = xy
                self._ref = (t, ref)
        if self._ref is None:
            return np.zeros(2)
        t0, ref = self._ref
        k = int((t - t0) / ti.DT)
        if k >= len(ref) - 1:
            return np.zeros(2)
        # the plan's own velocity, fed forward: a push moves the robot off the plan and the
        # next plan starts where it is (a position controller would hold the robot against
        # the hand that pushes it)
        v = (ref[k + 1] - ref[k]) / ti.DT
        speed = float(np.linalg.norm(v))
        return v if speed <= MAX_SPEED else v * (MAX_SPEED / speed)


# --- one participant -----------------------------------------------------------------------------
@dataclass
class MovingResult:
    """Demonstrations, learned rewards and evaluation passes of one participant."""

    participant: Participant
    demos: list[PassRecord] = field(default_factory=list)
    theta_static: np.ndarray | None = None  # the reward the evaluation drives (the last cycle's)
    theta_time: np.ndarray | None = None
    iterations: tuple[int, int] = (0, 0)
    passes: dict[str, list[PassRecord]] = field(default_factory=dict)
    theta1: dict[str, np.ndarray] = field(default_factory=dict)  # cycle 1's, per reward
    cycle2: dict[str, list[PassRecord]] = field(default_factory=dict)  # its runs, per reward
    kinds: list[str] = field(default_factory=list)  # the evaluation walks' kinds, in order


def min_distance(rec: PassRecord) -> float:
    """Smallest robot-person distance of a pass, centre to centre, m."""
    return float(np.linalg.norm(rec.xy[:, None] - rec.people_track, axis=-1).min())


def run_participant(
    participant: Participant,
    *,
    seed: int = 0,
    demos_per_kind: int = 2,
    evals_per_kind: int = 2,
    max_iterations: int = 500,
    kinds: Sequence[str] = walkers.WALK_KINDS,
    scene: HallwayScene | None = None,
    cycles: int = CYCLES,
) -> MovingResult:
    """Demonstrations, both learners (``cycles`` of them, module docstring) and the evaluation
    passes for one participant."""
    if cycles not in (1, 2):
        raise ValueError(f"cycles must be 1 or 2, got {cycles!r}")
    lay = hallway.layout(moving=True)
    scene = scene or HallwayScene(lay, [participant])
    scene.people[0].participant = participant
    free, goal, dt = scene.free, lay.goal_cell, scene.twin.control_dt
    rng = np.random.default_rng(seed)
    res = MovingResult(participant=participant)
    static_demos, timed_demos = [], []
    for kind in kinds:
        for k in range(demos_per_kind):
            start = hallway.CYCLE1_START_CELLS[k % 2]
            walk = walkers.sample_walk(kind, rng, lay=lay)
            line = np.stack([hallway.cell_centre(start), lay.goal_xy])
            rec = run_pass(scene, line, walks=[walk], seed=1000 * seed + len(res.demos),
                           max_time=MAX_TIME_S)  # fmt: skip
            res.demos.append(rec)
            static_demos.append(static_demo(rec, free=free, start=start, goal=goal))
            timed_demos.append(timed_demo(rec, free=free, start=start, goal=goal, record_dt=dt))
    theta = _learn(free, static_demos, timed_demos, max_iterations, res)
    res.theta1 = dict(theta)
    if cycles == 2:  # each planner drives its own reward past the same new walks and relearns
        cycle_rng = np.random.default_rng(seed + 4099)
        runs = [(hallway.CYCLE1_START_CELLS[k % 2], walkers.sample_walk(kind, cycle_rng, lay=lay))
                for kind in kinds for k in range(demos_per_kind)]  # fmt: skip
        static_demos, timed_demos = [], []
        for name, planner in PLANNERS.items():
            res.cycle2[name] = []
            for i, (start, walk) in enumerate(runs):
                line = np.stack([hallway.cell_centre(start), lay.goal_xy])
                rec = run_pass(scene, line, walks=[walk], velocity=planner(theta[name], free, goal),
                               seed=1000 * seed + 300 + i, max_time=MAX_TIME_S)  # fmt: skip
                res.cycle2[name].append(rec)
                if name == "static_reward":
                    static_demos.append(static_demo(rec, free=free, start=start, goal=goal))
                else:
                    timed_demos.append(timed_demo(rec, free=free, start=start, goal=goal,
                                                  record_dt=dt))  # fmt: skip
        theta = _learn(free, static_demos, timed_demos, max_iterations, res, init=theta)
    res.theta_static, res.theta_time = theta["static_reward"], theta["time_reward"]
    eval_rng = np.random.default_rng(seed + 7919)  # fresh walks, not the demonstrations'
    walks = [(kind, walkers.sample_walk(kind, eval_rng, lay=lay))
             for kind in kinds for _ in range(evals_per_kind)]  # fmt: skip
    res.kinds = [kind for kind, _ in walks]
    line = np.stack([lay.start_xy, lay.goal_xy])
    for name, planner in PLANNERS.items():
        res.passes[name] = [
            run_pass(scene, line, walks=[walk], velocity=planner(theta[name], free, goal),
                     seed=1000 * seed + 500 + k, max_time=MAX_TIME_S)
            for k, (_, walk) in enumerate(walks)
        ]  # fmt: skip
    return res


#: The planner that drives each reward.
PLANNERS = {"static_reward": StaticPlanner, "time_reward": TimedPlanner}


def _learn(free: np.ndarray, static_demos: list, timed_demos: list, max_iterations: int,
           res: MovingResult, init: dict | None = None) -> dict[str, np.ndarray]:  # fmt: skip
    """Both rewards from their demonstrations, each from ``init``'s theta (default: the
    learners' published starts); the iterations go into ``res``."""
    init = init or {"static_reward": mi.PUBLISHED_INIT, "time_reward": ti.INIT}
    static = mi.maxent_irl(
        free=free, demos=static_demos, resolution=hallway.GRID_RESOLUTION,
        config=mi.IRLConfig(max_iterations=max_iterations, stop_rule="projected",
                            init=tuple(init["static_reward"])),
    )  # fmt: skip
    horizon = max(len(d.path) for d in timed_demos) - 1 + LEARN_SLACK
    timed = ti.timed_irl(free=free, demos=timed_demos, horizon=horizon,
                         init=tuple(init["time_reward"]),
                         config=mi.IRLConfig(max_iterations=max_iterations))  # fmt: skip
    res.iterations = (static.iterations, timed.iterations)
    return {"static_reward": static.theta, "time_reward": timed.theta}


def moving_participant(job: tuple) -> MovingResult:
    """A shard for ``backends.run_shards``: (participant, seed, demos, evals, iterations)."""
    participant, seed, demos_per_kind, evals_per_kind, max_iterations = job
    return run_participant(
        participant, seed=seed, demos_per_kind=demos_per_kind, evals_per_kind=evals_per_kind,
        max_iterations=max_iterations,
    )  # fmt: skip


def summarise(passes: Sequence[PassRecord]) -> dict:
    """Pushes per run, mean smallest distance, mean time to goal (reached runs) and reached."""
    reached = [rec for rec in passes if rec.reached]
    return {
        "pushes": float(np.mean([rec.pushes for rec in passes])),
        "min_dist_m": float(np.mean([min_distance(rec) for rec in passes])),
        "time_to_goal_s": float(np.mean([r.duration_s for r in reached])) if reached else None,
        "reached": len(reached) / len(passes),
        "tipped": float(np.mean([rec.tipped for rec in passes])),
        "runs": len(passes),
    }


def paired_difference(a: Sequence[float], b: Sequence[float], *, seed: int = 0,
                      resamples: int = 10_000) -> dict:  # fmt: skip
    """Mean of ``b - a`` over paired runs (the same walk and seed for both planners) with a 95 %
    bootstrap interval (percentile, ``resamples`` draws of the pairs from ``seed``)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape or a.ndim != 1 or len(a) == 0:
        raise ValueError(f"paired runs need two equal 1-D sequences, got {a.shape} and {b.shape}")
    diff = b - a
    rng = np.random.default_rng(seed)
    means = diff[rng.integers(0, len(diff), size=(resamples, len(diff)))].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return {"mean": float(diff.mean()), "ci95": [float(lo), float(hi)], "pairs": len(diff)}
