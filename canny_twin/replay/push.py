"""A rerun replay of one simulated participant in the study's hallway (thesis chapter 5).

:func:`write_push_replay` records the participant's interaction with the twin as a ``.rrd``
file (:class:`canny_twin.replay.recorder.ReplayRecorder`): the hallway, the robot and the
articulated person moving, the hands' push forces as arrows at their contact points, and as static
map layers on the floor plane the demonstrated paths (cycles 1 and 2), paths sampled from the
learned policy and its most likely path, the person's own preferred path, and the learned state
reward and propagated policy (state visitation) as point clouds coloured by value.

Entities (besides the recorder's ``world/<body>/...`` and ``plots/...``)::

    world/arrows/push            hand force on the shell at the contact points, 0.01 m/N
    world/points/robot_trail     the robot's path so far
    world/paths/demos/cycle<c>_<k>   LineStrips3D, demonstrated paths (cell centres)
    world/paths/learned          LineStrips3D, paths sampled from the final policy (smoothed)
    world/paths/learned_mode     LineStrips3D, the final policy's most likely path
    world/paths/preferred        LineStrips3D, the person's own preferred path
    world/map/reward             Points3D on the floor, coloured by the state reward
    world/map/policy             Points3D on the floor, coloured by the expected visits
    plots/force/{x,y}, plots/discomfort_m, plots/min_dist_m
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from canny_twin.learners import grid_mdp
from canny_twin.learners import maxent_irl as mi
from canny_twin.scenes import hallway, passing
from canny_twin.scenes.navigation import ForceSource
from canny_twin.scenes.people import Participant, get_participant
from canny_twin.studies import interaction as social

ARROW_SCALE = 0.01  # m of arrow per N of push force
LAYER_HEIGHTS = {"reward": 0.005, "policy": 0.01, "paths": 0.02}  # m above the floor


def _colors(values: np.ndarray, cmap: str, *, gamma: float = 1.0) -> np.ndarray:
    """RGBA8 colours of finite ``values`` through a matplotlib colour map (min-max scaled)."""
    from matplotlib import colormaps

    v = np.asarray(values, float)
    lo, hi = float(np.min(v)), float(np.max(v))
    scaled = ((v - lo) / (hi - lo if hi > lo else 1.0)) ** gamma
    return (colormaps[cmap](scaled) * 255).astype(np.uint8)


def _strip(xy: np.ndarray, z: float) -> np.ndarray:
    xy = np.asarray(xy, float).reshape(-1, 2)
    return np.c_[xy, np.full(len(xy), z)]


def contact_points(scene: passing.HallwayScene) -> tuple[np.ndarray, np.ndarray]:
    """World positions (N, 3) and forces on the shell (N, 3) of all hand-shell contacts now."""
    model, data = scene.model, scene.twin.data
    shell = scene.twin.ids.shell_geom
    hands = {int(g) for person in scene.people for g in person.hand_geoms}
    wrench = np.zeros(6)
    points, forces = [], []
    for c in range(data.ncon):
        con = data.contact[c]
        g1, g2 = int(con.geom[0]), int(con.geom[1])
        if shell not in (g1, g2) or not ({g1, g2} & hands):
            continue
        mujoco.mj_contactForce(model, data, c, wrench)
        f = con.frame.reshape(3, 3).T @ wrench[:3]
        points.append(con.pos.copy())
        forces.append(f if g2 == shell else -f)
    if not points:
        return np.zeros((0, 3)), np.zeros((0, 3))
    return np.array(points), np.array(forces)


def _policy_and_route(result, scene: passing.HallwayScene, lay, seed: int):
    """The final learned policy, and the route the replay drives: a path sampled from the
    cycle-1 policy as cycle 2 does (else the first learned path, else the straight line)."""
    people = np.array(lay.people_cells)
    theta = result.theta2 if result.theta2 is not None else np.array(mi.PUBLISHED_INIT)
    sol = mi.solve_policy(
        theta=theta, free=scene.free, start=lay.start_cell, goal=lay.goal_cell, people=people
    )
    if result.theta1 is not None:  # cycle 2 drives a path sampled from the cycle-1 policy
        first = mi.solve_policy(theta=result.theta1, free=scene.free, start=lay.start_cell,
                                goal=lay.goal_cell, people=people)  # fmt: skip
        cells = grid_mdp.sample_path(
            policy=first.policy,
            start=lay.start_cell,
            goal=lay.goal_cell,
            rng=np.random.default_rng(seed),
        )
        route = passing.grid_to_world_path(cells)
    elif result.learned_paths:
        route = passing.grid_to_world_path(result.learned_paths[0])
    else:
        route = np.stack([lay.start_xy, lay.goal_xy])
    return sol, route


def _log_static_layers(log, scene: passing.HallwayScene, sol, result) -> None:
    """The learned reward and policy under the hallway, and the demonstrated, learned,
    most likely and preferred paths, as static layers of the recording ``log``."""
    import rerun as rr

    free = np.argwhere(scene.free)
    xy = hallway.cell_centre(free)
    reward = sol.state_reward[free[:, 0], free[:, 1]]
    visits = sol.visitation[free[:, 0], free[:, 1]]
    for name, values, cmap, gamma in (
        ("reward", reward, "viridis", 1.0),
        ("policy", visits, "magma", 0.5),
    ):
        log.log(
            f"world/map/{name}",
            rr.Points3D(
                _strip(xy, LAYER_HEIGHTS[name]),
                colors=_colors(values, cmap, gamma=gamma),
                radii=hallway.GRID_RESOLUTION / 2,
            ),  # fmt: skip
            static=True,
        )
    z = LAYER_HEIGHTS["paths"]
    for c, demos in ((1, result.demos1), (2, result.demos2)):
        for k, cells in enumerate(demos):
            log.log(f"world/paths/demos/cycle{c}_{k}",
                    rr.LineStrips3D([_strip(hallway.cell_centre(cells), z)],
                                    colors=[(40, 220, 40, 255)]), static=True)  # fmt: skip
    if result.learned_paths:
        strips = [_strip(passing.grid_to_world_path(c), z) for c in result.learned_paths]
        log.log("world/paths/learned", rr.LineStrips3D(strips, colors=[(0, 190, 255, 160)]),
                static=True)  # fmt: skip
    if result.learned_mode is not None:
        mode = _strip(passing.grid_to_world_path(result.learned_mode), z)
        log.log("world/paths/learned_mode", rr.LineStrips3D([mode], colors=[(0, 90, 255, 255)],
                radii=0.015), static=True)  # fmt: skip
    if result.preferred_xy is not None:
        log.log("world/paths/preferred", rr.LineStrips3D([_strip(result.preferred_xy, z)],
                colors=[(255, 140, 0, 255)]), static=True)  # fmt: skip


def write_push_replay(
    path: str | Path,
    *,
    participant: str | int | Participant | None = 0,
    seed: int = 0,
    result: social.ParticipantResult | None = None,
    force_source: ForceSource = "ft",
    max_time: float = 40.0,
) -> Path:
    """Record ``participant``'s cycle-2 pushed run with the learned layers to ``path`` (.rrd).

    ``result`` is the participant's :func:`~canny_twin.studies.interaction.run_participant`
    outcome (computed here with ``seed`` when omitted); the replayed run drives the first path
    sampled from the cycle-1 policy, as cycle 2 does, for at most ``max_time`` seconds.
    """
    from canny_twin.replay.recorder import ReplayRecorder

    person = get_participant(participant if result is None else result.participant)
    lay = hallway.layout("one_person")
    scene = passing.HallwayScene(lay, [person])
    if result is None:
        result = social.run_participant(person, seed=seed, scene=scene, force_source=force_source)
    sol, route = _policy_and_route(result, scene, lay, seed)
    path = Path(path)
    trail: list[np.ndarray] = []
    with ReplayRecorder(scene.model, path, recording_name=f"push {person.id}") as rec:
        _log_static_layers(rec._rec, scene, sol, result)  # the recorder logs steps only
        z = LAYER_HEIGHTS["paths"]

        def on_step(sc: passing.HallwayScene, hand: np.ndarray) -> None:
            pose = sc.twin.base_pose()
            trail.append(np.r_[pose[:2], z])
            pts, forces = contact_points(sc)
            arrows = {"push": (pts, ARROW_SCALE * forces)} if len(pts) else {}
            rec.log_step(
                sc.twin.data,
                scalars={
                    "force": hand[:2],
                    "discomfort_m": sc.people[0].event.discomfort_m,
                    "min_dist_m": float(np.linalg.norm(pose[:2] - lay.people_xy[0])),
                },
                arrows=arrows,
                points={"robot_trail": np.array(trail[::5] + [trail[-1]])},
            )

        passing.run_pass(scene, route, force_source=force_source, max_time=max_time,
                         on_step=on_step, seed=social.pass_seed(seed, 2, 0))  # fmt: skip
    return path
