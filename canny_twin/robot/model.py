"""Build Canny's MuJoCo model: the robot file, a scene, a floor and obstacles, composed with MjSpec.

``assets/canny.xml`` is the robot alone and ``assets/scene.xml`` puts it on a plain floor (the
Menagerie split). Variants are never made by editing XML strings: :func:`build_spec` loads the
scene with ``MjSpec.from_file`` and replaces the floor geom by the chosen :class:`Floor`
(a plane, tile boxes or a height field, with its contact softness and friction) and adds obstacles.
:class:`Handles` resolves every name of ``constants`` to ids once, so hot code indexes by id.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from canny_twin.robot import constants as C
from canny_twin.robot.floors import Floor, get_floor, heightmap, tile_tops

ASSETS_DIR = Path(__file__).resolve().parents[2] / "assets"  # the repository's assets/
if not (ASSETS_DIR / C.ROBOT_XML).exists():  # installed wheel: assets are package data
    ASSETS_DIR = Path(__file__).resolve().parents[1] / "assets"

WHEEL_FLOOR_PAIRS = ("wheel_0_floor", "wheel_1_floor", "wheel_2_floor")  # in scene.xml
BUMPER_FLOOR_PAIRS = tuple(f"bumper_{i}_floor" for i in range(6))  # in scene.xml
WHEEL_COLLISION_GEOMS = ("wheel_0_collision", "wheel_1_collision", "wheel_2_collision")
TILE_CONTACT_BIT = 2  # collision bit shared only by tiles (contype) and wheels (conaffinity)
TILE_HALF_THICKNESS = 0.005  # m; only the top matters
TILE_RGBA = (0.72, 0.71, 0.68, 1.0)
FLOOR_BASE_DEPTH = 0.05  # height-field slab below its lowest point, m (MuJoCo's "base")


@dataclass(frozen=True)
class Box:
    """A static box obstacle (walls, furniture, the benchmark's push target)."""

    name: str
    pos: tuple[float, float, float]
    size: tuple[float, float, float]  # half extents, m
    yaw: float = 0.0
    rgba: tuple[float, float, float, float] = (0.6, 0.45, 0.3, 1.0)


def assets_path(name: str) -> Path:
    """Absolute path of a file in ``assets/``, with a clear error when it is missing."""
    path = ASSETS_DIR / name
    if not path.exists():
        hint = " (run `python assets/make_meshes.py`)" if name.startswith("meshes/") else ""
        raise FileNotFoundError(f"canny-twin asset {path} is missing{hint}")
    return path


def total_robot_mass() -> float:
    """Mass carried by the wheels: base, tower, shell and wheels."""
    return C.BASE_MASS + C.TOWER_MASS + C.SHELL_MASS + 3 * C.WHEEL_MASS


def wheel_traction_limit(floor: Floor) -> float:
    """Largest traction force of one wheel: the motor limit or friction times its static load."""
    load = total_robot_mass() * C.GRAVITY / 3.0
    return min(C.WHEEL_MAX_FORCE, floor.friction * load)


def _set_floor(spec: mujoco.MjSpec, floor: Floor) -> None:
    geom = spec.geom(C.FLOOR_GEOM)
    geom.friction = [floor.friction, 0.005, 0.0001]
    geom.solref = [floor.timeconst, floor.dampratio]
    for name in WHEEL_FLOOR_PAIRS:
        spec.pair(name).solref = [floor.timeconst, floor.dampratio]
    for name in BUMPER_FLOOR_PAIRS:
        pair = spec.pair(name)
        pair.solref = [floor.timeconst, floor.dampratio]
        pair.friction = [floor.friction, floor.friction, 0.005, 0.0001, 0.0001]
    if not floor.textured:
        return
    if floor.tiled:
        _add_tiles(spec, floor)
        return
    height = heightmap(floor)
    low, high = float(height.min()), float(height.max())
    span = max(high - low, 1e-6)
    n = height.shape[0]
    hfield = spec.add_hfield(name=f"floor_{floor.name}")
    hfield.nrow = n
    hfield.ncol = n
    half = floor.extent / 2.0
    hfield.size = [half, half, span, FLOOR_BASE_DEPTH]
    hfield.userdata = ((height - low) / span).astype(np.float32).ravel().tolist()
    geom.type = mujoco.mjtGeom.mjGEOM_HFIELD
    geom.hfieldname = hfield.name
    geom.pos = [0.0, 0.0, low]  # surface z = low + normalised height * span = height


def _add_tiles(spec: mujoco.MjSpec, floor: Floor) -> None:
    """Tiles as static boxes the wheels roll on, over the floor plane lowered to the grout.

    The wheels meet the tiles through a collision bit of their own (:data:`TILE_CONTACT_BIT`:
    the tiles' contype, the wheels' conaffinity), frictionless like the wheels' floor pairs
    (condim 1; traction comes from the wheel actuators). Nothing else touches the tiles: the
    bumper ring keeps its pairs with the grout plane, at most lippage + grout depth (0.9 mm for
    stone) below a tile top.
    """
    centres, tops = tile_tops(floor)
    half = (floor.tile_size - floor.grout_width) / 2.0
    spec.geom(C.FLOOR_GEOM).pos = [0.0, 0.0, -(floor.lippage + floor.grout_depth)]
    for name in WHEEL_COLLISION_GEOMS:
        wheel = spec.geom(name)
        wheel.conaffinity = wheel.conaffinity | TILE_CONTACT_BIT
    for k, ((x, y), top) in enumerate(zip(centres.tolist(), tops.tolist(), strict=True)):
        geom = spec.worldbody.add_geom()
        geom.name = f"tile_{k}"
        geom.type = mujoco.mjtGeom.mjGEOM_BOX
        geom.size = [half, half, TILE_HALF_THICKNESS]
        geom.pos = [x, y, top - TILE_HALF_THICKNESS]
        geom.contype = TILE_CONTACT_BIT
        geom.conaffinity = 0
        geom.condim = 1
        geom.friction = [0.0, 0.0, 0.0]
        geom.solref = [floor.timeconst, floor.dampratio]
        geom.rgba = list(TILE_RGBA)
        geom.group = 0


def _add_box(spec: mujoco.MjSpec, box: Box) -> None:
    geom = spec.worldbody.add_geom()
    geom.name = box.name
    geom.type = mujoco.mjtGeom.mjGEOM_BOX
    geom.size = list(box.size)
    geom.pos = list(box.pos)
    geom.quat = [math.cos(box.yaw / 2.0), 0.0, 0.0, math.sin(box.yaw / 2.0)]
    geom.rgba = list(box.rgba)
    geom.contype = 1
    geom.conaffinity = 1
    geom.group = 0


def build_spec(
    *, floor: str | Floor = "vinyl", obstacles: Sequence[Box] = (), scene: str = C.SCENE_XML
) -> mujoco.MjSpec:
    """The scene as an editable MjSpec with the floor realised and obstacles added."""
    floor = get_floor(floor)
    assets_path("meshes/shell.stl")
    assets_path("meshes/wheel.stl")
    spec = mujoco.MjSpec.from_file(str(assets_path(scene)))
    _set_floor(spec, floor)
    for box in obstacles:
        _add_box(spec, box)
    limit = wheel_traction_limit(floor)
    for name in C.DRIVE_ACTUATORS:
        spec.actuator(name).forcerange = [-limit, limit]
    return spec


def build_model(
    *, floor: str | Floor = "vinyl", obstacles: Sequence[Box] = (), scene: str = C.SCENE_XML
) -> mujoco.MjModel:
    """Compile the scene with the given floor and obstacles."""
    return build_spec(floor=floor, obstacles=obstacles, scene=scene).compile()


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    index = mujoco.mj_name2id(model, kind, name)
    if index < 0:
        raise KeyError(f"model has no {kind.name.removeprefix('mjOBJ_').lower()} named {name!r}")
    return index


@dataclass(frozen=True)
class Handles:
    """Ids and addresses of Canny's named elements, resolved once after compiling."""

    base_body: int
    tower_body: int
    shell_body: int
    robot_bodies: tuple[int, ...]
    base_qpos: int
    base_qvel: int
    mount_qpos: np.ndarray
    mount_dof: np.ndarray
    wheel_dof: np.ndarray
    drive_act: np.ndarray
    spin_act: np.ndarray
    ft_force_adr: int
    ft_torque_adr: int
    imu_acc_adr: int
    imu_gyro_adr: int
    ft_axes_adr: int
    ft_site: int
    imu_site: int
    laser_site: int
    shell_geom: int
    floor_geom: int
    led_geoms: np.ndarray
    home_key: int

    @classmethod
    def resolve(cls, model: mujoco.MjModel) -> Handles:
        """Look every name up; raises KeyError naming what is missing."""
        obj = mujoco.mjtObj
        body = lambda n: _id(model, obj.mjOBJ_BODY, n)  # noqa: E731
        joint = lambda n: _id(model, obj.mjOBJ_JOINT, n)  # noqa: E731
        act = lambda n: _id(model, obj.mjOBJ_ACTUATOR, n)  # noqa: E731
        sensor = lambda n: int(model.sensor_adr[_id(model, obj.mjOBJ_SENSOR, n)])  # noqa: E731
        site = lambda n: _id(model, obj.mjOBJ_SITE, n)  # noqa: E731
        geom = lambda n: _id(model, obj.mjOBJ_GEOM, n)  # noqa: E731
        base = body(C.BASE_BODY)
        robot = tuple(b for b in range(model.nbody) if b == base or _has_ancestor(model, b, base))
        free = joint(C.BASE_JOINT)
        return cls(
            base_body=base,
            tower_body=body(C.TOWER_BODY),
            shell_body=body(C.SHELL_BODY),
            robot_bodies=robot,
            base_qpos=int(model.jnt_qposadr[free]),
            base_qvel=int(model.jnt_dofadr[free]),
            mount_qpos=np.array([model.jnt_qposadr[joint(n)] for n in C.MOUNT_JOINTS]),
            mount_dof=np.array([model.jnt_dofadr[joint(n)] for n in C.MOUNT_JOINTS]),
            wheel_dof=np.array([model.jnt_dofadr[joint(n)] for n in C.WHEEL_JOINTS]),
            drive_act=np.array([act(n) for n in C.DRIVE_ACTUATORS]),
            spin_act=np.array([act(n) for n in C.SPIN_ACTUATORS]),
            ft_force_adr=sensor(C.FT_FORCE_SENSOR),
            ft_torque_adr=sensor(C.FT_TORQUE_SENSOR),
            imu_acc_adr=sensor(C.IMU_ACC_SENSOR),
            imu_gyro_adr=sensor(C.IMU_GYRO_SENSOR),
            ft_axes_adr=sensor(C.FT_AXIS_SENSORS[0]),
            ft_site=site(C.FT_SITE),
            imu_site=site(C.IMU_SITE),
            laser_site=site(C.LASER_SITE),
            shell_geom=geom(C.SHELL_GEOM),
            floor_geom=geom(C.FLOOR_GEOM),
            led_geoms=np.array([geom(n) for n in C.LED_GEOMS]),
            home_key=_id(model, obj.mjOBJ_KEY, C.HOME_KEY),
        )


def _has_ancestor(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    while body > 0:
        body = int(model.body_parentid[body])
        if body == ancestor:
            return True
    return False
