"""Self-supervised collision events in MuJoCo, as the real robot collects them (Sec. 4.4.1).

"We teleported the robot to random poses in free areas of the simulated environments and drove
it forward until it encountered a collision. We then saved the pose of each perceived collision
as a positive collision example. During collision-free motion, we saved non-collision examples
at regular time intervals of 1 s. Here, we selected the front corner of the robot and sampled one
configuration inside the robot footprint." The twin does exactly that: a collision is perceived
when the tared F/T force magnitude exceeds a threshold (:data:`FORCE_THRESHOLD`), in the full
physics with its driving disturbances; nothing geometric decides it. The ground-truth contact
(any robot geom touching a room geom) is stored beside each example for quality checks only.

Example poses are map points with a heading: at a perceived collision the impact point the F/T
reading gives (its line of action entering the hexagonal shell, :func:`perceived_impact`, after
the shell's inertial wrench, measured by the IMU, is removed: :func:`external_wrench`), heading
into the obstacle along the perceived force, as the public code turns the sensor's impact pose
into a map pose (``rotate_impact``, flipped by pi) (label 1), and every second
of free motion the front point and a random point inside the hexagonal footprint (label 0).
Patches are cut from the stored maps when training
(:func:`canny_twin.robot.grid_map.extract_patches`), so a dataset is small.

File format (HDF5, ``format = "canny-collisions/1"``)::

    /examples/room        int16 (N,)   room seed (canny_twin.scenes.rooms.generate_room)
    /examples/pose        float32 (N, 3)  example point x, y (m, room frame), heading (rad)
    /examples/label       uint8 (N,)   1 perceived collision, 0 free
    /examples/kind        uint8 (N,)   0 front point (free), 1 inside point (free), 2 impact,
                                       3 near miss (free; only with ``near_miss``)
    /examples/run         int32 (N,)   drive run within its room
    /examples/gt_contact  uint8 (N,)   ground-truth robot-room contact at that time (QA only)
    /maps/<seed>/occupancy     float32 (rows, cols) ternary laser map (free 0, unknown 0.5, occ 1)
    /maps/<seed>/ground_truth  int8 (rows, cols) 1 collision border, 0 free, -1 unlabelled
        attrs: grid = (x0, y0, resolution, rows, cols), category
    attrs: format, seed, config (JSON)

Beside it ``manifest.json`` holds the seed, the configuration, package versions, counts and the
file's sha256. Every file is written to a temporary name beside it and renamed
(:mod:`canny_twin.atomic`), so an interrupted run never leaves a file that looks complete; per-room
shards (``shards/room_<seed>.h5``) make a restarted run continue where it stopped. The same seed and
configuration give the same bytes."""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import h5py
import mujoco
import numpy as np

from canny_twin.atomic import FolderLocked, atomic_path, folder_lock, remove_temporaries, write_json
from canny_twin.backends import Backend, run_shards
from canny_twin.data.manifests import read_manifest
from canny_twin.provenance import sha256, versions
from canny_twin.robot import constants as C
from canny_twin.robot.geometry import impact_point_hexagon
from canny_twin.robot.grid_map import UNKNOWN, Grid
from canny_twin.robot.perception import ContactPerception, shipped_runtime_sha256
from canny_twin.scenes.mapping import (
    front_point,
    ground_truth_map,
    occupancy_map,
    reachable_poses_mask,
    room_grid,
    sample_free_poses,
)
from canny_twin.scenes.rooms import (
    FORCE_THRESHOLD,
    N_ROOMS,
    Room,
    RoomContact,
    generate_room,
    perceives_collision,
    split_seeds,
)
from canny_twin.workers import stop_on_signals

FORMAT = "canny-collisions/1"
KIND_FRONT, KIND_INSIDE, KIND_IMPACT, KIND_NEAR_MISS = 0, 1, 2, 3
IMPACT_MODES = ("hexagon", "circle", "front", "contact")
HEADING_MODES = ("impact", "robot")
PERCEPTIONS = (None, "tdnn")  # None: the tared reading (the thesis)
THESIS_EXAMPLES = 206_532
NEAR_MISS = (0.05, 0.10)  # m short of the hit: the free cell in front of a border, the one after
GENERATOR = 6  # version of rooms, maps and drive loop; shards of another are regenerated


# off (None) = absent from a file's stored configuration
_LATER_OPTIONS = ("near_miss", "perception")


@dataclass(frozen=True)
class CollisionConfig:
    """What a collision dataset is generated with (stored in its manifest)."""

    examples: int = 200_000
    """Total examples over the rooms (thesis: 206,532 from the train and validation rooms)."""
    splits: tuple[str, ...] = ("train", "val")
    """Room splits the examples come from."""
    n_rooms: int = N_ROOMS
    """Rooms in the whole set (split 34/9/9 at 52)."""
    drive_speed: float = 0.4
    """Forward speed of a drive run, m/s."""
    force_threshold: float = FORCE_THRESHOLD
    """Tared F/T force magnitude that counts as a perceived collision, N."""
    negative_interval: float = 1.0
    """Seconds of free motion between negative examples (Sec. 4.4.1)."""
    max_run: float = 15.0
    """A run that perceives nothing for this long ends without a positive, s."""
    map_poses: int = 120
    """Laser scans integrated into each room's occupancy map."""
    floor: str = "vinyl"
    """Floor preset of the rooms."""
    impact: str = "hexagon"
    """Where a positive example lies: ``"hexagon"`` the impact point the F/T sensor perceives,
    the entry of the reading's line of action into the hexagonal shell (Eq. 3.3-3.4, exact
    hexagon; the hexagon's edge in the force's direction where the line misses); ``"circle"``
    the footprint circle point opposite to the horizontal force (the force's direction only, no
    torque); ``"front"`` the footprint's front point with the robot's heading (a geometric
    shortcut for comparison; the public code used the sensor's impact pose, as ``"hexagon"``
    does); ``"contact"`` MuJoCo's
    true contact point, headed along the true contact normal (an oracle no robot has: it
    measures what the perception noise of ``"hexagon"`` costs the learned map; a threshold
    crossing that touched nothing falls back to ``"hexagon"``)."""

    impact_window: float = 0.2
    """After the threshold crossing the robot stops and the F/T readings of this long are
    averaged before the impact point is computed, s: about one period of the mount's 5 Hz
    rocking mode, so the impact's ringing averages out (the distance to the true contact:
    ``benchmarks/collision_diagnostics.py --sections impact``)."""

    inertia: bool = True
    """Remove the shell's inertial wrench from the averaged reading before the impact point is
    computed (:func:`external_wrench`, from the IMU's averaged acceleration). The robot brakes
    hard against the obstacle, and the 10 kg shell's inertia then adds a force at its centre
    of mass that moves the line of action off the contact: without it 18 % of the positives
    of 233 collisions in 6 train rooms lay in the free cell in front of what was hit, with it
    12 %; 83 % instead of 77 % lie in the border cell that was hit
    (``benchmarks/collision_diagnostics.py --sections impact``)."""

    near_miss: tuple[float, float] | None = None
    """Not in the thesis (off by default): at each perceived collision one more free example,
    the front point where the robot was when it was ``near_miss`` = (lo, hi) metres (uniform)
    short of where its front point was at the threshold crossing, along its own path, with its
    heading then. The robot was there and felt nothing, so the point is free by the same
    self-supervision as the inside points. The thesis' negatives (one per second of free
    motion) almost never fall within a cell of an obstacle, since the robot drives on until it
    hits; the free cell in front of a border is then a cell the network never sees labelled,
    and Eq. 4.3's maximum marks it (``benchmarks/collision_diagnostics.py --sections
    fusion``). A near miss labels exactly those cells."""

    heading: str = "impact"
    """Heading of a positive example: ``"impact"`` the direction of the perceived force,
    flipped so that it points from the shell into the obstacle (the public code's
    ``rotate_impact`` + pi: a positive patch always looks at what it hit, head-on); ``"robot"``
    the robot's heading at the impact. Negatives keep the robot's heading either way, as in
    the public code. With the robot's heading an oblique hit teaches the network that a cell
    seen at 45-90 deg to a border can be in collision, and Eq. 4.3's maximum over the 8
    headings then marks the free cells in front of every border."""

    perception: str | None = None
    """What the threshold is applied to (not in the thesis when set): ``None`` the tared F/T
    reading, as the thesis perceives collisions (Sec. 4.4.1), and after the crossing its
    average over ``impact_window`` with the shell's inertia removed (``inertia``);
    ``"tdnn"`` the robot's contact perception (:class:`~canny_twin.robot.perception.
    ContactPerception`, the shipped perception TDNN, the environments' default), and after the
    crossing the average of its estimates over ``impact_window`` (the TDNN removes the inertia
    itself, so ``inertia`` does not apply). ``benchmarks/whole_body.py`` trains Table 4.1's
    dilated FCN on both and compares."""

    def __post_init__(self) -> None:
        if self.perception not in PERCEPTIONS:
            raise ValueError(f"perception must be one of {PERCEPTIONS}, got {self.perception!r}")
        if self.heading not in HEADING_MODES:
            raise ValueError(f"heading must be one of {HEADING_MODES}, got {self.heading!r}")
        if not (math.isfinite(self.impact_window) and self.impact_window >= 0.0):
            raise ValueError(f"impact_window must be >= 0 s, got {self.impact_window!r}")
        if self.impact not in IMPACT_MODES:
            raise ValueError(f"impact must be one of {IMPACT_MODES}, got {self.impact!r}")
        if self.near_miss is not None:
            lo, hi = self.near_miss
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
                raise ValueError(
                    f"near_miss must be (lo, hi) m with 0 < lo <= hi, got {self.near_miss!r}"
                )

    def room_seeds(self) -> list[int]:
        return [s for split in self.splits for s in split_seeds(split, n_rooms=self.n_rooms)]

    def to_json(self) -> str:
        """The configuration as stored in the files. Options added later are left out while
        they are off, so the files of the data made before them keep their bytes (and the
        checksums that trained models are cached under)."""
        fields = dataclasses.asdict(self)
        for key in _LATER_OPTIONS:
            if fields[key] is None:
                del fields[key]
        if self.perception == "tdnn":  # the data are the shipped TDNN's as much as the rooms':
            fields["perception_sha256"] = shipped_runtime_sha256()  # a re-shipped one is new
        return json.dumps(fields, sort_keys=True)


def hexagon_point(
    rng: np.random.Generator, circumradius: float = C.SHELL_CIRCUMRADIUS
) -> np.ndarray:
    """A uniform random point inside the hexagonal footprint (robot frame, a face forward)."""
    inradius = circumradius * math.cos(math.pi / 6.0)
    normals = np.array([[math.cos(a), math.sin(a)] for a in C.SHELL_FACE_ANGLES])
    while True:
        p = rng.uniform(-circumradius, circumradius, 2)
        if (normals @ p <= inradius).all():
            return p


def hexagon_radius(local: float) -> float:
    """Distance from the centre to the hexagonal footprint's edge in direction ``local`` (rad,
    robot frame; a face forward)."""
    off = math.remainder(local - C.SHELL_FACE_ANGLES[0], math.pi / 3.0)
    return C.SHELL_INRADIUS / math.cos(off)


def impact_point(
    pose: np.ndarray, ft: np.ndarray, radius: float | None = C.SHELL_CIRCUMRADIUS
) -> np.ndarray:
    """Perceived impact point (x, y, heading) of a collision: on the footprint circle of
    ``radius`` (``None``: the hexagonal footprint's edge), on the side the horizontal force
    comes from (the reading's F_x, F_y point away from the obstacle; thesis Eq. 3.5 on a
    cylinder); the heading stays the robot's."""
    fx, fy = float(ft[0]), float(ft[1])
    norm = math.hypot(fx, fy)
    local = math.atan2(-fy, -fx) if norm > 1e-9 else 0.0
    if radius is None:
        radius = hexagon_radius(local)
    a = pose[2] + local
    return np.array([pose[0] + radius * math.cos(a), pose[1] + radius * math.sin(a), pose[2]])


def impact_heading(pose: np.ndarray, ft: np.ndarray) -> float:
    """World direction from the shell into the obstacle of a perceived collision: the reading's
    horizontal force (it points away from the obstacle, in the robot frame) flipped, as the
    public code's ``rotate_impact`` orientation + pi; the robot's heading if there is none."""
    fx, fy = float(ft[0]), float(ft[1])
    if math.hypot(fx, fy) <= 1e-9:
        return float(pose[2])
    return float(math.remainder(pose[2] + math.atan2(-fy, -fx), 2.0 * math.pi))


def perceived_impact(
    twin, ft: np.ndarray, mode: str = "hexagon", heading: str = "robot"
) -> np.ndarray:
    """Map point (x, y, heading) of a perceived collision from the F/T reading ``ft`` (mode
    ``"hexagon"`` or ``"circle"``, see :attr:`CollisionConfig.impact`; ``heading`` see
    :attr:`CollisionConfig.heading`).

    ``"hexagon"``: where the reading's line of action enters the shell (the impact point the
    robot perceives, :func:`canny_twin.robot.geometry.impact_point_hexagon`), in the world through
    the sensor's pose; where the line misses the side (a bottom entry, a noisy reading) the edge of
    the hexagonal footprint in the horizontal force's direction (the circle through its corners
    would put the point up to 3.7 cm beyond a face, inside what was hit).
    """
    pose = twin.base_pose()
    yaw = impact_heading(pose, ft) if heading == "impact" else float(pose[2])
    if mode == "hexagon":
        hit = impact_point_hexagon(ft[:3], ft[3:])
        if hit.valid:
            origin, rotation = twin.sensor_frame()
            p = origin + rotation @ hit.point
            return np.array([p[0], p[1], yaw])
    radius = C.SHELL_CIRCUMRADIUS if mode == "circle" else None
    x, y, _ = impact_point(pose, ft, radius)
    return np.array([x, y, yaw])


def external_wrench(ft: np.ndarray, imu_acc: np.ndarray) -> np.ndarray:
    """The external wrench on the shell from a tared F/T reading and the IMU's specific force,
    both in the robot frame (their axes coincide): Newton on a rigid shell of mass m with its
    centre of mass c above the sensor, accelerating with the base (a = IMU - g), reads
    F = F_ext - m a and tau = tau_ext - c x m a, so F_ext = F + m a, tau_ext = tau + m c x a.

    The shell rocks on its compliant mount, so this holds for readings averaged over about a
    period of the rocking mode (as :func:`stop_and_perceive` does), not for single samples.
    """
    ft = np.asarray(ft, dtype=np.float64)
    a = np.asarray(imu_acc, dtype=np.float64) - np.array([0.0, 0.0, C.GRAVITY])
    inertial = C.SHELL_MASS * a
    lever = np.array([0.0, 0.0, C.SHELL_COM_ABOVE_SENSOR])
    return np.r_[ft[:3] + inertial, ft[3:] + np.cross(lever, inertial)]


def stop_and_perceive(twin, reading, config: CollisionConfig, percept=None,
                      perception=None) -> np.ndarray:  # fmt: skip
    """After a threshold crossing with ``reading`` (a :class:`~canny_twin.robot.twin.Reading`):
    stop, average the F/T and IMU readings over ``config.impact_window`` while the impact rings,
    remove the shell's inertia (``config.inertia``) and return the perceived impact point
    (x, y, heading) of ``config.impact`` and ``config.heading`` (not ``"front"``).

    With ``config.perception`` set, ``percept`` is the crossing's
    :class:`~canny_twin.robot.perception.Percept` and ``perception`` the running
    :class:`~canny_twin.robot.perception.ContactPerception`: its estimates are averaged instead
    (no inertia to remove)."""
    window = round(config.impact_window / twin.control_dt)
    stop = np.zeros(3)
    if perception is not None:
        wrench = np.array(percept.wrench, dtype=np.float64)
        for _ in range(window):
            twin.step(stop)
            wrench += perception.read(twin.read()).wrench
        mode = "hexagon" if config.impact == "contact" else config.impact
        return perceived_impact(twin, wrench / (window + 1), mode, config.heading)
    ft = np.array(reading.ft, dtype=np.float64)
    acc = np.array(reading.imu_acc, dtype=np.float64)
    for _ in range(window):
        twin.step(stop)
        r = twin.read()
        ft += r.ft
        acc += r.imu_acc
    ft /= window + 1
    if config.inertia:
        ft = external_wrench(ft, acc / (window + 1))
    mode = "hexagon" if config.impact == "contact" else config.impact
    return perceived_impact(twin, ft, mode, config.heading)


def near_miss_back(
    history: np.ndarray,
    k: int,
    ring: int,
    near_miss: tuple[float, float],
    rng: np.random.Generator,
) -> int:
    """How many steps back the latest base pose in ``history`` (a ring of ``ring`` poses, step
    ``j`` at ``j % ring``, the current step ``k``) is whose front point lies at least a uniform
    draw from ``near_miss`` (m) short of the current one; 0 if the run is too short (or the
    ring) to have been there."""
    need = rng.uniform(*near_miss)
    now = front_point(history[k % ring])
    for back in range(1, min(k, ring)):
        then = front_point(history[(k - back) % ring])
        if math.hypot(then[0] - now[0], then[1] - now[1]) >= need:
            return back
    return 0


def free_points(pose: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The two free examples of one sample of free motion at base ``pose``: the footprint's
    front point and a uniform random point inside the hexagonal footprint, both with the
    robot's heading (the public code's pair)."""
    inside = hexagon_point(rng)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    point = np.array(
        [pose[0] + c * inside[0] - s * inside[1], pose[1] + s * inside[0] + c * inside[1], pose[2]]
    )
    return front_point(pose), point


def _restart(twin, state: np.ndarray | None, pose: np.ndarray) -> None:
    """Start a drive run at ``pose`` in place (one model per room, no rebuild).

    On a textured floor this is :meth:`CannyTwin.reset` (the rest state differs from place to
    place, so it settles there). On a plane floor (vinyl, carpet) the settled rest state is
    the same everywhere up to the base's planar pose, so the state saved after the room's first
    reset (``state``) is restored and moved to ``pose`` (:meth:`CannyTwin.set_pose` keeps the
    rest tilt): the same start as a reset without its 0.5 s re-settling, which was a seventh
    of the generation time. The tare of the first reset stays valid (the rest wrench does not
    depend on the pose)."""
    if state is None:
        twin.reset(pose=tuple(float(v) for v in pose))
        return
    mujoco.mj_setState(twin.model, twin.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
    twin.data.time = 0.0
    twin._twist = (0.0, 0.0, 0.0)  # the executed command restarts from rest, as in reset()
    twin.set_pose(*(float(v) for v in pose))


def drive_room(
    room: Room, config: CollisionConfig, budget: int, *, seed: int
) -> dict[str, np.ndarray]:
    """Drive runs in ``room`` until ``budget`` examples are collected (arrays of the format).

    The hot loop is the physics: each 50 Hz step advances 10 MuJoCo steps and reads the tared,
    noisy F/T once (the perception check happens at every sample); the laser is never read
    while driving, and the ground-truth contact is only looked up when an example is saved.
    """
    rng = np.random.default_rng([seed & 0xFFFFFFFF, room.seed & 0xFFFFFFFF, 0xC011])
    grid = room_grid(room)
    mask = reachable_poses_mask(room, grid)
    twin = room.make_twin(floor=config.floor, seed=int(rng.integers(2**31)))
    contact = RoomContact(twin.model, twin.ids.robot_bodies)
    cmd = np.array([config.drive_speed, 0.0, 0.0])
    every = round(config.negative_interval / twin.control_dt)
    max_steps = round(config.max_run / twin.control_dt)
    threshold = config.force_threshold
    step, read = twin.step, twin.read
    perception = (
        None if config.perception is None else ContactPerception(config.perception, threshold)
    )
    percept = None
    # The base's recent planar poses (x, y, yaw), for near misses: a ring of two seconds.
    ring = 2 * every if config.near_miss is not None else 0
    history = np.zeros((max(ring, 1), 3))
    touched = np.zeros(max(ring, 1), dtype=bool)  # ground-truth contact then (QA only)
    poses, labels, kinds, runs, gt = [], [], [], [], []
    run = 0
    state: np.ndarray | None = None
    while len(labels) < budget:
        start = sample_free_poses(mask, grid, 1, rng)[0]
        _restart(twin, state, start)
        if perception is not None:
            perception.reset()
        if state is None and not twin.floor.textured:
            state = np.empty(mujoco.mj_stateSize(twin.model, mujoco.mjtState.mjSTATE_INTEGRATION))
            mujoco.mj_getState(twin.model, twin.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        for k in range(1, max_steps + 1):
            step(cmd)
            if ring:
                history[k % ring] = twin.base_pose()
                touched[k % ring] = contact(twin.data)[0]
            reading = read()
            if perception is None:
                crossed = perceives_collision(reading.ft, threshold)
            else:
                percept = perception.read(reading)
                crossed = percept.crossed
            if crossed:
                pose = twin.base_pose()
                if ring:
                    back = near_miss_back(history, k, ring, config.near_miss, rng)
                    if back:
                        poses.append(front_point(history[(k - back) % ring]))
                        labels.append(0)
                        kinds.append(KIND_NEAR_MISS)
                        runs.append(run)
                        gt.append(touched[(k - back) % ring])
                gt.append(contact(twin.data)[0])
                true_pose = contact.pose(twin.data) if config.impact == "contact" else None
                if config.impact == "front":
                    poses.append(front_point(pose))  # a shortcut: the robot's heading
                elif true_pose is not None:
                    poses.append(true_pose)
                    # the same stop as the others
                    stop_and_perceive(twin, reading, config, percept, perception)
                else:
                    poses.append(stop_and_perceive(twin, reading, config, percept, perception))
                labels.append(1)
                kinds.append(KIND_IMPACT)
                runs.append(run)
                break
            if k % every == 0:
                pose = twin.base_pose()
                touching = contact(twin.data)[0]
                poses += list(free_points(pose, rng))
                labels += [0, 0]
                kinds += [KIND_FRONT, KIND_INSIDE]
                runs += [run, run]
                gt += [touching, touching]
        run += 1
    n = budget
    return {
        "room": np.full(n, room.seed, dtype=np.int16),
        "pose": np.asarray(poses[:n], dtype=np.float32).reshape(-1, 3),
        "label": np.asarray(labels[:n], dtype=np.uint8),
        "kind": np.asarray(kinds[:n], dtype=np.uint8),
        "run": np.asarray(runs[:n], dtype=np.int32),
        "gt_contact": np.asarray(gt[:n], dtype=np.uint8),
    }


# --- files -------------------------------------------------------------------------------------


def _write_maps(group: h5py.Group, room: Room, grid: Grid, occ: np.ndarray, gt: np.ndarray) -> None:
    sub = group.create_group(str(room.seed), track_order=True)
    sub.create_dataset("occupancy", data=occ, track_times=False)
    sub.create_dataset("ground_truth", data=gt, track_times=False)
    sub.attrs["grid"] = np.array(grid.as_tuple(), dtype=np.float64)
    sub.attrs["category"] = room.category


def _room_shard(args: tuple[int, int, CollisionConfig, int, str]) -> str:
    """Worker: one room's examples and maps, written atomically to its shard file."""
    room_seed, budget, config, seed, path = args
    t0 = time.perf_counter()
    room = generate_room(room_seed)
    grid = room_grid(room)
    occ = occupancy_map(room, grid, n_poses=config.map_poses)
    gt = ground_truth_map(room, grid)
    examples = drive_room(room, config, budget, seed=seed)
    with atomic_path(path) as tmp, h5py.File(tmp, "w", track_order=True) as f:
        f.attrs["format"] = FORMAT + "-shard"
        f.attrs["config"] = config.to_json()
        f.attrs["seed"] = seed
        f.attrs["generator"] = GENERATOR
        ex = f.create_group("examples", track_order=True)
        for key, value in examples.items():
            ex.create_dataset(key, data=value, track_times=False)
        _write_maps(f.create_group("maps", track_order=True), room, grid, occ, gt)
        f.attrs["wall_s"] = 0.0  # not stored: wall time would break same-seed-same-bytes
    return f"room {room_seed}: {budget} examples in {time.perf_counter() - t0:.1f} s"


def _shard_ok(path: Path, config: CollisionConfig, seed: int, budget: int) -> bool:
    try:
        with h5py.File(path, "r") as f:
            return (
                f.attrs.get("config") == config.to_json()
                and int(f.attrs.get("seed", -1)) == seed
                and int(f.attrs.get("generator", 0)) == GENERATOR
                and len(f["examples/label"]) == budget
            )
    except (OSError, KeyError):
        return False


def generate_dataset(
    out_dir: str | Path,
    config: CollisionConfig | None = None,
    *,
    seed: int = 0,
    workers: int = 2,
    log=print,
    backend: Backend | None = None,
    progress: bool = False,
) -> Path:
    """Generate (or finish) the dataset in ``out_dir``: ``collisions.h5`` and ``manifest.json``.

    Rooms are the shards: they run in ``workers`` local processes, or on ``backend`` (a
    :class:`~canny_twin.backends.Backend`, e.g. Ray; the bytes are the same); finished rooms
    (valid shards of the same configuration and seed) are reused, so an interrupted run
    continues. Returns the dataset path. ``progress``: one tqdm bar over the examples to
    drive, the finished rooms' lines written above it.
    """
    backend = Backend(workers=workers) if backend is None else backend
    config = CollisionConfig() if config is None else config
    out = Path(out_dir)
    # one writer per folder (what interrupted writers left is removed); SIGTERM/SIGHUP stop
    # the pool with the parent
    with folder_lock(out), stop_on_signals():
        shards = out / "shards"
        shards.mkdir(parents=True, exist_ok=True)
        remove_temporaries(shards)
        return _generate_locked(out, config, seed, backend, log, progress)


def _generate_locked(
    out: Path, config: CollisionConfig, seed: int, backend: Backend, log, progress: bool
) -> Path:
    shards = out / "shards"
    seeds = config.room_seeds()
    if not seeds:
        raise ValueError("the configuration selects no rooms")
    base, extra = divmod(config.examples, len(seeds))
    budgets = [base + (1 if i < extra else 0) for i in range(len(seeds))]
    jobs = []
    for room_seed, budget in zip(seeds, budgets, strict=True):
        path = shards / f"room_{room_seed:03d}.h5"
        if not _shard_ok(path, config, seed, budget):
            jobs.append((room_seed, budget, config, seed, str(path)))
    t0 = time.perf_counter()
    if jobs:
        log(f"{len(jobs)} rooms to drive on {backend.describe()}")
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=sum(job[1] for job in jobs), desc="collision data", unit="example")
        try:
            for i, line in run_shards(_room_shard, jobs, backend, output=(4, False)):
                if bar is None:
                    log(line)
                else:  # the lines above the one bar of the run, wherever the rooms ran
                    bar.write(line)
                    bar.update(jobs[i][1])
        finally:
            if bar is not None:
                bar.close()
    generation_s = time.perf_counter() - t0
    path = out / "collisions.h5"
    counts = {"examples": 0, "positives": 0}
    with atomic_path(path) as tmp, h5py.File(tmp, "w", track_order=True) as f:
        f.attrs["format"] = FORMAT
        f.attrs["seed"] = seed
        f.attrs["config"] = config.to_json()
        parts: dict[str, list[np.ndarray]] = {}
        maps = f.create_group("maps", track_order=True)
        for room_seed in seeds:
            with h5py.File(shards / f"room_{room_seed:03d}.h5", "r") as s:
                for key in s["examples"]:
                    parts.setdefault(key, []).append(s["examples"][key][()])
                s.copy(s[f"maps/{room_seed}"], maps, name=str(room_seed))
        ex = f.create_group("examples", track_order=True)
        for key, chunks in parts.items():
            ex.create_dataset(key, data=np.concatenate(chunks), track_times=False)
        counts["examples"] = int(len(ex["label"]))
        counts["positives"] = int(ex["label"][()].sum())
        counts["positives_with_gt_contact"] = int(
            (ex["label"][()].astype(bool) & ex["gt_contact"][()].astype(bool)).sum()
        )
    manifest = {
        "format": FORMAT,
        "file": path.name,
        "sha256": sha256(path),
        "seed": seed,
        "config": dataclasses.asdict(config),
        "rooms": seeds,
        "counts": counts,
        "versions": versions(),
        "generator": GENERATOR,
        "generation_s_this_run": round(generation_s, 2),
    }
    write_json(out / "manifest.json", manifest)
    return path


@dataclass
class CollisionDataset:
    """A loaded dataset: example arrays, and per room its maps and grid."""

    examples: dict[str, np.ndarray]
    occupancy: dict[int, np.ndarray]
    ground_truth: dict[int, np.ndarray]
    grids: dict[int, Grid]
    config: dict

    def __len__(self) -> int:
        return len(self.examples["label"])

    def select(self, rooms: Sequence[int]) -> np.ndarray:
        """Indices of the examples from ``rooms``."""
        return np.flatnonzero(np.isin(self.examples["room"], np.asarray(rooms)))


def load_dataset(path: str | Path, *, verified: bool = True) -> CollisionDataset:
    """Read a dataset written by :func:`generate_dataset`; ValueError for a missing,
    truncated, edited or foreign file. ``verified`` (the default) checks the file against the
    sha256 of its ``manifest.json`` first, so no byte that the generator did not write loads."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"collision dataset {path} does not exist")
    if verified:
        _verify_against_manifest(path)
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != FORMAT:
                raise ValueError(
                    f"{path} is not a {FORMAT} file (format {f.attrs.get('format')!r})"
                )
            examples = {k: f["examples"][k][()] for k in f["examples"]}
            occ, gt, grids = {}, {}, {}
            for key in f["maps"]:
                g = f["maps"][key]
                x0, y0, res, rows, cols = g.attrs["grid"]
                grids[int(key)] = Grid(float(x0), float(y0), float(res), int(rows), int(cols))
                occ[int(key)] = g["occupancy"][()]
                gt[int(key)] = g["ground_truth"][()]
            config = json.loads(f.attrs["config"])
    except (OSError, KeyError) as err:
        raise ValueError(f"collision dataset {path} is truncated or corrupt: {err}") from err
    n = len(examples.get("label", ()))
    if any(len(v) != n for v in examples.values()) or n == 0:
        raise ValueError(f"collision dataset {path} has inconsistent example arrays")
    valid = np.array([0.0, UNKNOWN, 1.0], dtype=np.float32)
    for room, grid in occ.items():
        if not np.isin(grid, valid).all():
            raise ValueError(
                f"collision dataset {path}: room {room}'s occupancy holds values other than "
                "0, 0.5, 1"
            )
    return CollisionDataset(examples, occ, gt, grids, config)


def _verify_against_manifest(path: Path) -> None:
    mpath = path.parent / "manifest.json"
    hint = "regenerate it with generate_dataset; verified=False reads it unchecked"
    manifest = read_manifest(mpath, path, hint=hint)
    if manifest.get("file") != path.name:
        raise ValueError(f"{mpath} describes {manifest.get('file')!r}, not {path.name}")
    if manifest.get("sha256") != sha256(path):
        raise ValueError(
            f"collision dataset {path} is truncated or corrupt: its sha256 differs from its "
            "manifest's (regenerate it)"
        )


# --- command line --------------------------------------------------------------------------------
def main(argv: Sequence[str] | None = None) -> int:
    """``canny-twin generate collision``: the collision examples and maps (Sec. 4.4.1)."""
    import argparse

    from canny_twin.cli_args import (
        add_backend_arguments,
        add_dataset_arguments,
        backend_from_args,
        make_folder,
        name_list,
        positive_int,
    )
    from canny_twin.robot.floors import FLOORS
    from canny_twin.scenes.rooms import SPLIT_SIZES

    default = CollisionConfig()
    parser = argparse.ArgumentParser(
        prog="canny-twin generate collision",
        description="Generate the self-supervised collision examples of thesis Sec. 4.4.1 with "
        "the rooms' occupancy and ground-truth maps (collisions.h5 + manifest.json). An "
        "interrupted run continues from its finished rooms.",
    )
    add_dataset_arguments(parser, "data/collision")
    parser.add_argument(
        "--examples",
        type=positive_int,
        default=default.examples,
        help=f"examples over all rooms (default {default.examples:,}; thesis {THESIS_EXAMPLES:,})",
    )
    parser.add_argument(
        "--splits",
        type=name_list(SPLIT_SIZES),
        default=",".join(default.splits),
        help=f"comma-separated room splits from {', '.join(SPLIT_SIZES)}, or 'all' "
        f"(default: {','.join(default.splits)})",
    )
    parser.add_argument("--floor", choices=list(FLOORS), default=default.floor)
    parser.add_argument(
        "--perception",
        choices=["raw", "tdnn"],
        default="raw",
        help="what the collision threshold sees: the tared reading as in the thesis (default) "
        "or the robot's contact perception, the shipped TDNN (CollisionConfig.perception)",
    )
    add_backend_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no line per finished room")
    args = parser.parse_args(argv)
    backend = backend_from_args(parser, args)
    config = dataclasses.replace(
        default,
        examples=args.examples,
        splits=tuple(args.splits),
        floor=args.floor,
        perception=None if args.perception == "raw" else args.perception,
    )
    start = time.perf_counter()
    try:
        path = generate_dataset(
            make_folder(args.out),
            config,
            seed=args.seed,
            log=(lambda line: None) if args.quiet else print,
            backend=backend,
            progress=not args.quiet,
        )
    except FolderLocked as err:
        print(f"canny-twin generate collision: {err}", file=sys.stderr)
        return 1
    counts = json.loads((args.out / "manifest.json").read_text())["counts"]
    print(
        f"wrote {path}: {counts['examples']} examples, {counts['positives']} perceived collisions, "
        f"in {time.perf_counter() - start:.1f} s"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
