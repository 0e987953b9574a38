"""A rerun replay of collision-event collection in a furnished room (thesis chapter 4).

:func:`write_collision_replay` records drive runs of the twin in one room as a ``.rrd`` file
(:class:`canny_twin.replay.recorder.ReplayRecorder`): the room's furniture and the robot moving, the
planar laser's rays, the collision events as they are collected (the F/T-perceived impacts and
the free examples every second, :mod:`canny_twin.data.collision_data`), and as static layers on the
floor plane the ternary occupancy map, the ground-truth collision map and the collision map the
dilated FCN predicts from the occupancy map.

Entities (besides the recorder's ``world/<body>/...`` and ``plots/...``)::

    world/laser/rays                LineStrips3D, one strip per ray from the laser origin to
                                    its end point (every ``laser_every`` control steps)
    world/events/collision          Points3D, perceived impacts so far (red)
    world/events/free               Points3D, free examples so far (green)
    world/points/robot_trail        the base's path so far
    world/maps/occupancy            Points3D on the floor: occupied black, unknown grey
    world/maps/ground_truth         Points3D on the floor: collision border red, free pale blue
    world/maps/predicted            Points3D on the floor, coloured by collision probability
    plots/ft/force                  the tared |F| the perception thresholds
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import rerun as rr

from canny_twin.data.collision_data import (
    FORCE_THRESHOLD,
    CollisionConfig,
    free_points,
    perceives_collision,
    stop_and_perceive,
)
from canny_twin.robot import constants as C
from canny_twin.robot.grid_map import UNKNOWN, Grid
from canny_twin.robot.sensors import laser_directions, laser_scan
from canny_twin.scenes.mapping import (
    ground_truth_map,
    occupancy_map,
    reachable_poses_mask,
    room_grid,
    sample_free_poses,
)
from canny_twin.scenes.rooms import Room, generate_room

LAYER_HEIGHTS = {"occupancy": 0.002, "ground_truth": 0.004, "predicted": 0.006}  # m
EVENT_HEIGHT = 0.01  # m above the floor
COLLISION_RGBA = (230, 30, 30, 255)
FREE_RGBA = (40, 200, 60, 255)
RAY_RGBA = (255, 60, 60, 70)


def _cells(grid: Grid, mask: np.ndarray, z: float) -> np.ndarray:
    rows, cols = np.nonzero(mask)
    xy = grid.to_world(rows, cols)
    return np.c_[xy, np.full(len(xy), z)]


def map_layers(
    grid: Grid,
    occupancy: np.ndarray,
    ground_truth: np.ndarray | None = None,
    predicted: np.ndarray | None = None,
) -> dict[str, rr.Points3D]:
    """The map layers as coloured floor points (one point per cell; free occupancy cells and
    unlabelled ground-truth cells are left out)."""
    radius = grid.resolution / 2
    occ = np.asarray(occupancy)
    layers = {}
    shown = occ != 0.0
    colors = np.where((occ[shown] == 1.0)[:, None], [[20, 20, 20, 255]], [[150, 150, 150, 160]])
    layers["occupancy"] = rr.Points3D(
        _cells(grid, shown, LAYER_HEIGHTS["occupancy"]),
        colors=colors.astype(np.uint8),
        radii=radius,
    )
    if ground_truth is not None:
        gt = np.asarray(ground_truth)
        shown = gt >= 0
        colors = np.where((gt[shown] == 1)[:, None], [[230, 30, 30, 255]], [[170, 200, 255, 90]])
        layers["ground_truth"] = rr.Points3D(
            _cells(grid, shown, LAYER_HEIGHTS["ground_truth"]),
            colors=colors.astype(np.uint8),
            radii=radius,
        )
    if predicted is not None:
        from matplotlib import colormaps

        pred = np.asarray(predicted)
        shown = occ != np.float32(UNKNOWN)
        colors = (colormaps["magma"](np.clip(pred[shown], 0.0, 1.0)) * 255).astype(np.uint8)
        layers["predicted"] = rr.Points3D(
            _cells(grid, shown, LAYER_HEIGHTS["predicted"]), colors=colors, radii=radius
        )
    return layers


def write_collision_replay(
    path: str | Path,
    *,
    room_seed: int = 45,
    room: Room | None = None,
    occupancy: np.ndarray | None = None,
    ground_truth: np.ndarray | None = None,
    predicted: np.ndarray | None = None,
    model: object | None = None,
    runs: int = 4,
    max_run: float = 10.0,
    laser_every: int = 5,
    seed: int = 0,
    drive_speed: float = 0.4,
    force_threshold: float = FORCE_THRESHOLD,
) -> Path:
    """Record ``runs`` drive runs in the room of ``room_seed`` (or ``room``) to ``path`` (.rrd).

    The maps default to the room's laser occupancy map and ground truth; ``predicted`` is the
    collision map to show, or it is segmented with ``model`` (a dilated FCN) when given, or
    left out. A run starts at a random reachable pose, drives forward at ``drive_speed`` and
    ends when the tared |F| exceeds ``force_threshold`` (a positive example at the perceived
    impact point, the reading averaged while stopped) or after ``max_run`` s; free examples
    every second (front point and a point inside the footprint), as
    :func:`canny_twin.data.collision_data.drive_room` collects them.
    """
    from canny_twin.replay.recorder import ReplayRecorder

    room = generate_room(room_seed) if room is None else room
    grid = room_grid(room)
    occupancy = occupancy_map(room, grid) if occupancy is None else occupancy
    ground_truth = ground_truth_map(room, grid) if ground_truth is None else ground_truth
    if predicted is None and model is not None:
        from canny_twin.learners import collision_fcn as fcn

        predicted = fcn.segment(model, occupancy)  # type: ignore[arg-type]
    if np.shape(occupancy) != grid.shape:
        raise ValueError(
            f"occupancy map shape {np.shape(occupancy)} is not the room's grid {grid.shape}"
        )
    rng = np.random.default_rng([seed, room.seed & 0xFFFFFFFF, 0x5E9])
    twin = room.make_twin(seed=int(rng.integers(2**31)))
    mask = reachable_poses_mask(room, grid)
    dirs = laser_directions()
    cmd = np.array([drive_speed, 0.0, 0.0])
    config = CollisionConfig()  # the dataset's impact point and averaging window
    every = round(config.negative_interval / twin.control_dt)
    steps = round(max_run / twin.control_dt)
    path = Path(path)
    events: dict[str, list[np.ndarray]] = {"collision": [], "free": []}
    with ReplayRecorder(twin.model, path, recording_name=f"collisions room {room.seed}") as rec:
        log = rec._rec  # static layers and line strips: the recorder logs only its own extras
        for name, layer in map_layers(grid, occupancy, ground_truth, predicted).items():
            log.log(f"world/maps/{name}", layer, static=True)
        trail: list[np.ndarray] = []
        for _ in range(runs):
            twin.reset(pose=tuple(float(v) for v in sample_free_poses(mask, grid, 1, rng)[0]))
            for k in range(1, steps + 1):
                twin.step(cmd)
                reading = twin.read()
                f = reading.ft
                pose = twin.base_pose()
                trail.append(np.r_[pose[:2], EVENT_HEIGHT])
                force = float(math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]))
                hit = perceives_collision(f, force_threshold)
                if hit:  # stop, average the ringing reading, as drive_room does
                    events["collision"].append(stop_and_perceive(twin, reading, config))
                elif k % every == 0:
                    events["free"] += free_points(pose, rng)
                rec.log_step(
                    twin.data,
                    scalars={"ft/force": force},
                    points={"robot_trail": np.array(trail[::5] + [trail[-1]])},
                )
                if k % laser_every == 0 or hit:
                    _log_rays(log, twin, dirs)
                if hit or k % every == 0:
                    _log_events(log, events)
                if hit:
                    break
    return path


def _log_rays(log: rr.RecordingStream, twin, dirs: np.ndarray) -> None:
    """The laser's rays now, one line strip per ray from the laser origin to its end point."""
    site = twin.ids.laser_site
    ranges = laser_scan(twin.model, twin.data, site, dirs, sigma=C.LASER_SIGMA, rng=twin.rng)
    origin = twin.data.site_xpos[site].copy()
    world = dirs @ twin.data.site_xmat[site].reshape(3, 3).T
    ends = origin + ranges[:, None] * world
    strips = np.stack([np.broadcast_to(origin, ends.shape), ends], axis=1)
    log.log("world/laser/rays", rr.LineStrips3D(strips, colors=[RAY_RGBA], radii=0.003))


def _log_events(log: rr.RecordingStream, events: dict[str, list[np.ndarray]]) -> None:
    for name, rgba in (("collision", COLLISION_RGBA), ("free", FREE_RGBA)):
        if events[name]:
            xy = np.asarray(events[name])[:, :2]
            log.log(
                f"world/events/{name}",
                rr.Points3D(np.c_[xy, np.full(len(xy), EVENT_HEIGHT)], colors=[rgba], radii=0.03),
            )
