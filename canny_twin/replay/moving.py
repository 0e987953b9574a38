"""A rerun replay of the robot passing a person who walks (issue 17 item 4): one recording per
reward on the same walk, so the static and the time-extended planner can be compared.

:func:`write_moving_replay` learns both rewards for the participant
(:func:`canny_twin.studies.moving_people.run_participant`, or takes its ``result``), then
records each planner's pass on a fresh walk of ``kind``. Entities (besides the recorder's
``world/<body>/...`` and ``plots/...``)::

    world/arrows/push          hand force on the shell at the contact points, 0.01 m/N
    world/points/robot_trail   the robot's path so far
    world/points/walker_trail  the walker's path so far
    world/points/plan          the planner's current plan (the time-extended one: a point per
                               0.25 s step, so waiting shows as points on top of each other)
    plots/force/{x,y}, plots/discomfort_m, plots/distance_m
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from canny_twin.replay.push import ARROW_SCALE, LAYER_HEIGHTS, contact_points
from canny_twin.scenes import hallway, passing, walkers
from canny_twin.scenes.people import Participant, get_participant
from canny_twin.studies import moving_people as mp


def _plan_points(planner, z: float) -> np.ndarray:
    """The planner's current plan as floor points (empty before its first plan)."""
    if isinstance(planner, mp.TimedPlanner) and planner._ref is not None:
        xy = planner._ref[1]
    elif isinstance(planner, mp.StaticPlanner) and planner._follower is not None:
        xy = planner._follower.path
    else:
        return np.zeros((0, 3))
    return np.c_[xy, np.full(len(xy), z)]


def _record(scene: passing.HallwayScene, planner, walk: walkers.Walk, path: Path, name: str,
            seed: int, max_time: float) -> None:  # fmt: skip
    """One planner's pass on ``walk``, recorded to ``path``."""
    from canny_twin.replay.recorder import ReplayRecorder

    lay = scene.layout
    line = np.stack([lay.start_xy, lay.goal_xy])
    z = LAYER_HEIGHTS["paths"]
    robot_trail: list[np.ndarray] = []
    walker_trail: list[np.ndarray] = []
    with ReplayRecorder(scene.model, path, recording_name=name) as rec:

        def on_step(sc: passing.HallwayScene, hand: np.ndarray) -> None:
            pose = sc.twin.base_pose()
            robot_trail.append(np.r_[pose[:2], z])
            walker_trail.append(np.r_[sc.people[0].xy, z])
            pts, forces = contact_points(sc)
            arrows = {"push": (pts, ARROW_SCALE * forces)} if len(pts) else {}
            plan = _plan_points(planner, z)
            rec.log_step(
                sc.twin.data,
                scalars={
                    "force": hand[:2],
                    "discomfort_m": sc.people[0].event.discomfort_m,
                    "distance_m": float(np.linalg.norm(pose[:2] - sc.people[0].xy)),
                },
                arrows=arrows,
                points={
                    "robot_trail": np.array(robot_trail[::5] + [robot_trail[-1]]),
                    "walker_trail": np.array(walker_trail[::5] + [walker_trail[-1]]),
                    **({"plan": plan} if len(plan) else {}),
                },
            )

        passing.run_pass(scene, line, walks=[walk], velocity=planner, on_step=on_step,
                         seed=1000 * seed + 900, max_time=max_time)  # fmt: skip


def write_moving_replay(
    folder: str | Path,
    *,
    participant: str | int | Participant | None = 0,
    kind: str = "crossing",
    seed: int = 0,
    result: mp.MovingResult | None = None,
    max_time: float = mp.MAX_TIME_S,
) -> list[Path]:
    """Record both planners passing the same fresh ``kind`` walk of ``participant`` to
    ``folder/moving_<kind>_<reward>.rrd``; returns the paths written."""
    if kind not in walkers.WALK_KINDS:
        raise ValueError(f"unknown walk kind {kind!r}; use one of {walkers.WALK_KINDS}")
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"replay folder {str(folder)!r} does not exist (create it first)")
    person = get_participant(participant if result is None else result.participant)
    lay = hallway.layout(moving=True)
    scene = passing.HallwayScene(lay, [person])
    if result is None:
        result = mp.run_participant(person, seed=seed, scene=scene, demos_per_kind=1,
                                    evals_per_kind=0, max_iterations=100)  # fmt: skip
    walk = walkers.sample_walk(kind, np.random.default_rng(seed + 104729), lay=lay)
    written = []
    for name, planner_type, theta in (
        ("static_reward", mp.StaticPlanner, result.theta_static),
        ("time_reward", mp.TimedPlanner, result.theta_time),
    ):
        path = folder / f"moving_{kind}_{name}.rrd"
        planner = planner_type(theta, scene.free, lay.goal_cell)
        _record(scene, planner, walk, path, f"moving {kind} {name}", seed, max_time)
        written.append(path)
    return written
