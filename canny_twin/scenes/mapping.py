"""Occupancy maps from the planar laser and ground-truth collision maps (thesis Sec. 4.4.1).

All maps are float or int arrays on a :class:`Grid` at 0.05 m: ``map[row, col]`` with rows along
world y and columns along world x, cell (r, c) covering
``[x0 + c res, x0 + (c + 1) res) x [y0 + r res, y0 + (r + 1) res)``.

* :func:`occupancy_map`: the simulated noisy planar laser (MuJoCo ray casting, 360 rays, 10 m,
  sigma 0.01 m, as the public map plugin) from many poses in the reachable free space, integrated
  with the counting model p = hits / (hits + misses) into a maximum-likelihood map and made
  ternary: free 0, unknown 0.5, occupied 1 (occupied where p > 0.25, the plugin's threshold).
  The ray traversal is a vectorised Bresenham/DDA over all rays of all scans at once.
* :func:`ground_truth_map`: the thesis marked "whether the cells intersect with the simulated
  environment models" and, since "collisions only occur at the object borders", ran a wavefront
  from the free space to mark the borders as in collision; cells inside objects or outside the
  room stay unlabelled. Here a cell is an object cell when its column, over the heights the robot
  occupies (chassis 0.03-0.21 m, shell 0.30-1.30 m), intersects a part of the
  :class:`~canny_twin.scenes.rooms.Room` description; labels are 1 (border: an object cell next to
  free space), 0 (free) and -1 (unlabelled).
* :func:`extract_patches` (:mod:`canny_twin.robot.grid_map`, the map format this module and the
  collision learner share): n x n patches centred on map poses and rotated to their heading, the
  input of the collision network (Sec. 4.3.1); cells outside the map read unknown.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from scipy import ndimage

from canny_twin.robot import constants as C
from canny_twin.robot.grid_map import FREE, OCCUPIED, UNKNOWN, Grid  # the shared map format
from canny_twin.robot.sensors import LASER_GEOM_GROUPS, laser_directions
from canny_twin.scenes.rooms import Part, Room

RESOLUTION = 0.05  # m per cell (thesis Sec. 4.4.2)
MARGIN = 0.325  # m of map beyond the wall faces: wall faces fall mid-cell, as laser hits on them do
COUNT_THRESHOLD = 0.25  # public map plugin: occupied when hits / (hits + misses) > 0.25
BASE_BAND = (C.BASE_CLEARANCE, C.BASE_HEIGHT)  # chassis heights
SHELL_BAND = (C.SHELL_BOTTOM, C.SHELL_TOP)  # shell heights
FRONT_RADIUS = C.SHELL_CIRCUMRADIUS  # public collision code: robot radius 0.275 m
LABEL_COLLISION, LABEL_FREE, LABEL_NONE = 1, 0, -1


def room_grid(room: Room, *, resolution: float = RESOLUTION, margin: float = MARGIN) -> Grid:
    """The grid covering the room, its walls and ``margin`` beyond the wall faces."""
    cols = math.ceil((room.width + 2 * margin) / resolution - 1e-9)
    rows = math.ceil((room.depth + 2 * margin) / resolution - 1e-9)
    return Grid(-margin, -margin, resolution, rows, cols)


# --- ground truth ------------------------------------------------------------------------------


def _part_mask(part: Part, grid: Grid, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Cells whose square intersects the part's footprint (exact: clamping for cylinders, the
    separating-axis test for rotated boxes); a touching edge does not count."""
    h = grid.resolution / 2.0
    eps = 1e-7
    dx = xs[None, :] - part.pos[0]
    dy = ys[:, None] - part.pos[1]
    if part.shape == "cylinder":
        r = part.size[0]
        ex = np.maximum(np.abs(dx) - h, 0.0)
        ey = np.maximum(np.abs(dy) - h, 0.0)
        return ex**2 + ey**2 < (r - eps) ** 2
    a, b = part.size[0], part.size[1]
    c, s = abs(math.cos(part.yaw)), abs(math.sin(part.yaw))
    cs, sn = math.cos(part.yaw), math.sin(part.yaw)
    u = dx * cs + dy * sn
    v = -dx * sn + dy * cs
    return (
        (np.abs(dx) < h + a * c + b * s - eps)
        & (np.abs(dy) < h + a * s + b * c - eps)
        & (np.abs(u) < a + h * (c + s) - eps)
        & (np.abs(v) < b + h * (c + s) - eps)
    )


def object_mask(room: Room, grid: Grid, band: tuple[float, float]) -> np.ndarray:
    """Cells whose column intersects a part reaching into the height band [low, high]."""
    xs, ys = grid.cell_centres()
    mask = np.zeros(grid.shape, dtype=bool)
    for part in room.parts:
        if part.overlaps(*band):
            mask |= _part_mask(part, grid, xs, ys)
    return mask


def interior_mask(room: Room, grid: Grid) -> np.ndarray:
    """Cells whose centre lies inside the room's walls."""
    xs, ys = grid.cell_centres()
    inside_x = (xs > 0.0) & (xs < room.width)
    inside_y = (ys > 0.0) & (ys < room.depth)
    return inside_y[:, None] & inside_x[None, :]


def ground_truth_map(room: Room, grid: Grid | None = None) -> np.ndarray:
    """Ground-truth collision labels (int8): 1 object border, 0 free, -1 unlabelled (Sec. 4.4.1).

    Object cells are those the robot's chassis or shell could touch (:data:`BASE_BAND`,
    :data:`SHELL_BAND`); a wavefront (4-connected flood fill) from the free cells inside the
    room reaches the object cells next to it, which become the collision border.
    """
    grid = room_grid(room) if grid is None else grid
    objects = object_mask(room, grid, BASE_BAND) | object_mask(room, grid, SHELL_BAND)
    free = interior_mask(room, grid) & ~objects
    labels = np.full(grid.shape, LABEL_NONE, dtype=np.int8)
    labels[free] = LABEL_FREE
    cross = ndimage.generate_binary_structure(2, 1)
    border = ndimage.binary_dilation(free, structure=cross) & objects
    labels[border] = LABEL_COLLISION
    return labels


def reachable_poses_mask(
    room: Room, grid: Grid | None = None, *, margin: float = 0.05
) -> np.ndarray:
    """Cells where the robot's centre can stand without touching anything, in the largest
    connected free region (the robot's reachable configuration space, any heading)."""
    grid = room_grid(room) if grid is None else grid
    res = grid.resolution
    shell = object_mask(room, grid, SHELL_BAND) | ~interior_mask(room, grid)
    base = object_mask(room, grid, BASE_BAND) | ~interior_mask(room, grid)
    d_shell = ndimage.distance_transform_edt(~shell) * res
    d_base = ndimage.distance_transform_edt(~base) * res
    ok = (d_shell > C.SHELL_CIRCUMRADIUS + margin) & (d_base > C.BASE_RADIUS + margin)
    labels, n = ndimage.label(ok, structure=np.ones((3, 3)))
    if n == 0:
        return ok
    sizes = np.bincount(labels.ravel())[1:]
    return labels == (1 + int(np.argmax(sizes)))


def sample_free_poses(
    mask: np.ndarray, grid: Grid, count: int, rng: np.random.Generator
) -> np.ndarray:
    """``count`` poses (x, y, yaw) drawn uniformly over the True cells of ``mask`` (jittered
    inside the cell), headings uniform."""
    rows, cols = np.nonzero(mask)
    if len(rows) == 0:
        raise ValueError("no reachable free cell to sample poses from")
    pick = rng.integers(len(rows), size=count)
    xy = grid.to_world(rows[pick], cols[pick])
    xy += rng.uniform(-0.5, 0.5, size=(count, 2)) * grid.resolution
    yaw = rng.uniform(-math.pi, math.pi, size=count)
    return np.column_stack([xy, yaw])


# --- the laser and the counting model -----------------------------------------------------------


def room_ray_model(room: Room) -> mujoco.MjModel:
    """A model of the room's geoms alone, for casting laser rays (the robot's own geoms are
    invisible to the laser anyway, sensors.LASER_GEOM_GROUPS)."""
    spec = mujoco.MjSpec()
    room.add_to_spec(spec)
    return spec.compile()


def simulate_scans(
    model: mujoco.MjModel,
    poses: np.ndarray,
    *,
    rays: int = C.LASER_RAYS,
    max_range: float = C.LASER_RANGE,
    sigma: float = C.LASER_SIGMA,
    rng: np.random.Generator | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Laser scans from base poses (N, 3): origins (N, 2), world ray angles (N, rays) and noisy
    ranges (N, rays), the laser 0.12 m ahead of the base centre at 0.25 m (mj_multiRay)."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    local = laser_directions(rays)
    base_angles = np.arctan2(local[:, 1], local[:, 0])
    poses = np.asarray(poses, dtype=np.float64)
    n = len(poses)
    origins = poses[:, :2] + C.LASER_FORWARD * np.column_stack(
        [np.cos(poses[:, 2]), np.sin(poses[:, 2])]
    )
    angles = poses[:, 2:3] + base_angles[None, :]
    ranges = np.empty((n, rays))
    geomid = np.empty(rays, dtype=np.int32)
    dist = np.empty(rays)
    for k in range(n):
        dirs = np.column_stack([np.cos(angles[k]), np.sin(angles[k]), np.zeros(rays)])
        pnt = np.array([origins[k, 0], origins[k, 1], C.LASER_HEIGHT])
        mujoco.mj_multiRay(
            model,
            data,
            pnt,
            dirs.ravel(),
            LASER_GEOM_GROUPS,
            1,
            -1,
            geomid,
            dist,
            None,
            rays,
            max_range,
        )
        ranges[k] = np.where((geomid >= 0) & (dist >= 0.0), dist, max_range)
    if sigma > 0.0 and rng is not None:
        ranges = ranges + rng.normal(0.0, sigma, ranges.shape)
    return origins, angles, np.clip(ranges, 0.0, max_range)


def count_rays(
    grid: Grid,
    origins: np.ndarray,
    angles: np.ndarray,
    ranges: np.ndarray,
    *,
    max_range: float = C.LASER_RANGE,
) -> tuple[np.ndarray, np.ndarray]:
    """Counting model (Hähnel's, thesis ref. [51]): per cell, how many beams ended in it (hits)
    and how many passed through it (misses), with one vectorised Bresenham/DDA traversal.

    ``origins`` (N, 2) world, ``angles`` and ``ranges`` (N, R). A beam at ``max_range`` hit
    nothing: it counts misses along its length and no hit. Returns int64 (hits, misses).
    """
    origins = np.asarray(origins, dtype=np.float64)
    angles = np.asarray(angles, dtype=np.float64)
    ranges = np.asarray(ranges, dtype=np.float64)
    if angles.shape != ranges.shape or angles.ndim != 2 or origins.shape != (len(angles), 2):
        raise ValueError(
            f"origins (N, 2), angles and ranges (N, R) expected, got {origins.shape}, "
            f"{angles.shape}, {ranges.shape}"
        )
    start = np.broadcast_to(origins[:, None, :], (*angles.shape, 2)).reshape(-1, 2)
    r = ranges.ravel()
    a = angles.ravel()
    end = start + r[:, None] * np.column_stack([np.cos(a), np.sin(a)])
    c0, c1 = grid.to_cell(start), grid.to_cell(end)
    delta = c1 - c0
    steps = np.abs(delta).max(axis=1)
    total = grid.rows * grid.cols
    misses = np.zeros(total, dtype=np.int64)
    # traverse in chunks so the (beams x steps) index block stays a few MB
    order = np.argsort(steps, kind="stable")
    chunk = 4096
    for lo in range(0, len(order), chunk):
        idx = order[lo : lo + chunk]
        k_max = int(steps[idx].max()) if len(idx) else 0
        if k_max == 0:
            continue
        k = np.arange(k_max)
        n = np.maximum(steps[idx], 1)[:, None]
        frac = k[None, :] / n
        rows = c0[idx, 0:1] + np.rint(frac * delta[idx, 0:1]).astype(np.int64)
        cols = c0[idx, 1:2] + np.rint(frac * delta[idx, 1:2]).astype(np.int64)
        valid = (k[None, :] < steps[idx][:, None]) & (rows >= 0) & (rows < grid.rows)
        valid &= (cols >= 0) & (cols < grid.cols)
        misses += np.bincount((rows * grid.cols + cols)[valid], minlength=total)
    hit = r < max_range - 1e-9
    inside = (c1[:, 0] >= 0) & (c1[:, 0] < grid.rows) & (c1[:, 1] >= 0) & (c1[:, 1] < grid.cols)
    sel = hit & inside
    hits = np.bincount(c1[sel, 0] * grid.cols + c1[sel, 1], minlength=total)
    return hits.reshape(grid.shape), misses.reshape(grid.shape)


def ternary_map(
    hits: np.ndarray, misses: np.ndarray, *, threshold: float = COUNT_THRESHOLD
) -> np.ndarray:
    """Maximum-likelihood occupancy hits / (hits + misses), made ternary (float32): unknown 0.5
    where no beam reached the cell, occupied 1 above ``threshold``, free 0 otherwise."""
    seen = hits + misses
    prob = np.divide(hits, seen, out=np.zeros(seen.shape), where=seen > 0)
    out = np.where(prob > threshold, OCCUPIED, FREE).astype(np.float32)
    out[seen == 0] = UNKNOWN
    return out


def occupancy_map(
    room: Room, grid: Grid | None = None, *, n_poses: int = 120, seed: int | None = None
) -> np.ndarray:
    """The ternary occupancy map of ``room`` from ``n_poses`` noisy laser scans taken at random
    reachable poses; the same room and seed give the same bytes (default seed: the room's)."""
    grid = room_grid(room) if grid is None else grid
    rng = np.random.default_rng([room.seed & 0xFFFFFFFF, 0x3A9] if seed is None else seed)
    poses = sample_free_poses(reachable_poses_mask(room, grid), grid, n_poses, rng)
    origins, angles, ranges = simulate_scans(room_ray_model(room), poses, rng=rng)
    return ternary_map(*count_rays(grid, origins, angles, ranges))


def front_point(pose: np.ndarray, radius: float = FRONT_RADIUS) -> np.ndarray:
    """The footprint's front point (x, y, heading) of base poses (..., 3) (public code)."""
    pose = np.asarray(pose, dtype=np.float64)
    out = pose.copy()
    out[..., 0] += radius * np.cos(pose[..., 2])
    out[..., 1] += radius * np.sin(pose[..., 2])
    return out
