"""Canny's RGB-D camera (thesis chapter 2): a Kinect-2-like sensor 1 m above the floor.

**Geometry.** The thesis records the Mobility Aids dataset with "a Kinect 2 camera mounted 1 m
above the ground and capturing images at 15 frames per second" at 960 x 540 (Sec. 2.4.1), the
quarter-HD stream of the Kinect's colour camera (1920 x 1080) with the depth image registered to
it. The colour camera's field of view is 84.1 deg x 53.8 deg and the time-of-flight depth
camera's 70.6 deg x 60 deg (Microsoft's Kinect for Windows v2 specification, as tabulated e.g. by
Fankhauser et al. 2015, "Kinect v2 for Mobile Robot Navigation: Evaluation and Modeling",
ICAR). The twin renders both from one pinhole (the Kinect's 5 cm colour-depth baseline is left
out): square pixels with ``fy`` from the vertical 53.8 deg (MuJoCo's ``fovy``), so
``fx = fy = 532.2`` px at 960 x 540 and the horizontal field is the colour camera's 84.1 deg.
Registered depth exists only inside the depth camera's narrower horizontal field: the image's
left and right ~100 columns have none, as in a real registered Kinect 2 image.

**Depth.** Valid from 0.5 m (the sensor's minimum range) to 8 m (the thesis: "a maximum range
of approx. 8 m", Sec. 2.3.1; Microsoft specifies 4.5 m for body tracking, the raw depth goes
further). Invalid pixels read 0, as the Kinect driver writes them. The noise is the axial model
that Fankhauser et al. fitted to the Kinect 2 for a surface facing the camera:
``sigma_z(z) = 1.5 - 0.5 z + 0.3 z^2`` mm with z in m (1.3 mm at 1 m, 3.2 mm at 3 m, 17 mm at
8 m); their angle term needs surface normals and is left out, which makes the model optimistic
at grazing angles.

**DepthJet** (Eitel et al. 2015, the thesis' [33]): depth scaled from 0 to the maximum range and
coloured with the jet colour map, so the depth detector gets a three-channel image; invalid depth
is 0 and so takes jet's darkest blue.

**Frames.** The optical frame is x right, y down, z forward (the thesis' Fig. 2.4: ``c z_p`` is
the depth along the optical axis). MuJoCo's camera looks along its -z with +y up, so the optical
frame is MuJoCo's camera frame turned by pi about x. Eq. 2.1/2.2 (back-projection) and
Eq. 2.12/2.13 (projection) are :meth:`Intrinsics.backproject` and :meth:`Intrinsics.project`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

# --- the sensor (sources in the module docstring) -------------------------------------------------
WIDTH = 960
HEIGHT = 540
FPS = 15.0
COLOR_HFOV_DEG = 84.1
COLOR_VFOV_DEG = 53.8
DEPTH_HFOV_DEG = 70.6
DEPTH_VFOV_DEG = 60.0
MIN_DEPTH = 0.5  # m
MAX_DEPTH = 8.0  # m, the thesis' z_max (Eq. 2.20)
#: Axial noise of Fankhauser et al. 2015 (surface facing the camera), mm = a0 + a1 z + a2 z^2.
AXIAL_NOISE_MM = (1.5, -0.5, 0.3)
# --- the mount ------------------------------------------------------------------------------------
CAMERA_HEIGHT = 1.0  # m above the floor (Sec. 2.4.1)
#: Lens ahead of the base centre, m: just outside the shell (circumradius 0.275 m), so the shell
#: never enters the image.
CAMERA_FORWARD = 0.29
CAMERA_NAME = "kinect"
#: Facing (yaw of the optical axis in the robot frame): the dataset looks ahead, the guidance
#: task (Sec. 2.4.4) points the camera "to the back of the robot".
FACINGS = {"front": 0.0, "rear": math.pi}

# Optical frame (x right, y down, z forward) in MuJoCo's camera frame (x right, y up, z back).
_OPTICAL_IN_MJ_CAMERA = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels (no distortion: the twin renders an ideal pinhole)."""

    fx: float
    fy: float
    ox: float
    oy: float
    width: int = WIDTH
    height: int = HEIGHT

    @classmethod
    def kinect(cls, width: int = WIDTH, height: int = HEIGHT) -> Intrinsics:
        """The colour camera at ``width x height``: square pixels, vertical FOV 53.8 deg."""
        f = 0.5 * height / math.tan(math.radians(COLOR_VFOV_DEG) / 2.0)
        return cls(f, f, 0.5 * width, 0.5 * height, width, height)

    @property
    def fovy_deg(self) -> float:
        return math.degrees(2.0 * math.atan(0.5 * self.height / self.fy))

    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.ox], [0.0, self.fy, self.oy], [0.0, 0.0, 1.0]])

    def project(self, points: np.ndarray) -> np.ndarray:
        """Optical-frame points (..., 3) to pixel coordinates (..., 2) (Eq. 2.12/2.13)."""
        p = np.asarray(points, dtype=float)
        z = p[..., 2]
        return np.stack([p[..., 0] / z * self.fx + self.ox, p[..., 1] / z * self.fy + self.oy], -1)

    def backproject(self, pixels: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Pixels (..., 2) and depths (...) to optical-frame points (..., 3) (Eq. 2.1/2.2)."""
        uv = np.asarray(pixels, dtype=float)
        z = np.asarray(depth, dtype=float)
        x = (uv[..., 0] - self.ox) / self.fx * z
        y = (uv[..., 1] - self.oy) / self.fy * z
        return np.stack([x, y, z], -1)

    def depth_columns(self) -> tuple[int, int]:
        """First and last+1 pixel column inside the depth camera's horizontal field."""
        half = math.tan(math.radians(DEPTH_HFOV_DEG) / 2.0) * self.fx
        return max(0, math.ceil(self.ox - half)), min(self.width, math.floor(self.ox + half) + 1)


def axial_sigma(depth: np.ndarray) -> np.ndarray:
    """Standard deviation of the measured depth, m, at true depth ``depth`` (m)."""
    z = np.asarray(depth, dtype=float)
    a0, a1, a2 = AXIAL_NOISE_MM
    return 1e-3 * (a0 + a1 * z + a2 * z * z)


def measured_depth(
    true_depth: np.ndarray, rng: np.random.Generator | None, intr: Intrinsics
) -> np.ndarray:
    """The Kinect's registered depth image (float32, m) from the renderer's exact z-depth:
    axial noise (none where ``rng`` is None), then 0 outside [MIN_DEPTH, MAX_DEPTH] and outside
    the depth camera's horizontal field. Noise is drawn for every pixel, so the stream of random
    numbers does not depend on the scene."""
    z = np.asarray(true_depth, dtype=np.float64)
    if rng is not None:
        z = z + axial_sigma(z) * rng.standard_normal(z.shape)
    valid = (z >= MIN_DEPTH) & (z <= MAX_DEPTH)
    lo, hi = intr.depth_columns()
    valid[:, :lo] = False
    valid[:, hi:] = False
    return np.where(valid, z, 0.0).astype(np.float32)


def _jet(x: np.ndarray) -> np.ndarray:
    """matplotlib's 'jet' colour map (piecewise linear), x in [0, 1] -> RGB in [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    r = np.clip(np.minimum(4.0 * x - 1.5, -4.0 * x + 4.5), 0.0, 1.0)
    g = np.clip(np.minimum(4.0 * x - 0.5, -4.0 * x + 3.5), 0.0, 1.0)
    b = np.clip(np.minimum(4.0 * x + 0.5, -4.0 * x + 2.5), 0.0, 1.0)
    return np.stack([r, g, b], -1)


def depth_jet(depth: np.ndarray, max_depth: float = MAX_DEPTH) -> np.ndarray:
    """DepthJet image (uint8, H x W x 3) of a depth image in m (0 = no depth)."""
    d = np.asarray(depth, dtype=np.float64)
    if d.ndim != 2:
        raise ValueError(f"depth_jet takes an H x W depth image, got shape {d.shape}")
    return np.round(255.0 * _jet(d / max_depth)).astype(np.uint8)


def add_camera(
    spec: mujoco.MjSpec,
    *,
    facing: str = "front",
    body: str = "base",
    intr: Intrinsics | None = None,
) -> None:
    """Add the Kinect to Canny's ``body`` in an MjSpec (compiled later), optical axis horizontal,
    CAMERA_HEIGHT above the floor, facing ``front`` or ``rear``; grows the offscreen buffer to
    the image size and puts the near plane at 5 cm so nothing in range is clipped."""
    if facing not in FACINGS:
        raise ValueError(f"facing must be one of {sorted(FACINGS)}, got {facing!r}")
    intr = intr or Intrinsics.kinect()
    yaw = FACINGS[facing]
    # MuJoCo camera axes in the robot frame: x = image right, y = image up, z = backwards.
    fwd = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    right = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
    base_height = _body_height(spec, body)
    spec.body(body).add_camera(
        name=CAMERA_NAME,
        pos=[*(CAMERA_FORWARD * fwd[:2]), CAMERA_HEIGHT - base_height],
        xyaxes=[*right, 0.0, 0.0, 1.0],
        fovy=intr.fovy_deg,
        resolution=[intr.width, intr.height],
    )
    spec.visual.global_.offwidth = max(spec.visual.global_.offwidth, intr.width)
    spec.visual.global_.offheight = max(spec.visual.global_.offheight, intr.height)
    extent = spec.stat.extent if spec.stat.extent > 0 else 2.0
    spec.visual.map.znear = min(spec.visual.map.znear, 0.05 / extent)
    spec.visual.map.zfar = max(spec.visual.map.zfar, 4.0 * MAX_DEPTH / extent)


def _body_height(spec: mujoco.MjSpec, body: str) -> float:
    """Height of ``body``'s frame above the world frame in the spec (its chain of positions)."""
    b = spec.body(body)
    if b is None:
        raise KeyError(f"spec has no body named {body!r}")
    z = 0.0
    while b is not None and b.name != "world":
        z += float(b.pos[2])
        b = b.parent
    return z


def optical_pose(model: mujoco.MjModel, data: mujoco.MjData, camera: str = CAMERA_NAME):
    """World pose of the optical frame: (position (3,), rotation (3, 3) optical -> world)."""
    cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    if cid < 0:
        raise KeyError(f"model has no camera {camera!r} (add it with robot.camera.add_camera)")
    return data.cam_xpos[cid].copy(), data.cam_xmat[cid].reshape(3, 3) @ _OPTICAL_IN_MJ_CAMERA


def lens_xy(x: float, y: float, yaw: float, facing: str = "front") -> np.ndarray:
    """Ground position of the lens of a robot at (x, y, yaw): CAMERA_FORWARD ahead of the base
    centre (front) or behind it (rear), as :func:`add_camera` mounts it."""
    if facing not in FACINGS:
        raise ValueError(f"facing must be one of {sorted(FACINGS)}, got {facing!r}")
    sign = 1.0 if facing == "front" else -1.0
    return np.array([x, y]) + sign * CAMERA_FORWARD * np.array([math.cos(yaw), math.sin(yaw)])


def optical_pose_from_odometry(x: float, y: float, yaw: float, facing: str = "front"):
    """The optical frame's world pose (pos, rot) of a robot at (x, y, yaw) on a flat floor:
    Eq. 2.10's ``w T_r * r T_c`` from odometry and the fixed mount of :func:`add_camera`."""
    if facing not in FACINGS:
        raise ValueError(f"facing must be one of {sorted(FACINGS)}, got {facing!r}")
    a = yaw + FACINGS[facing]
    fwd = np.array([math.cos(a), math.sin(a), 0.0])
    right = np.array([math.sin(a), -math.cos(a), 0.0])
    pos = np.array([*lens_xy(x, y, yaw, facing), CAMERA_HEIGHT])
    return pos, np.column_stack([right, [0.0, 0.0, -1.0], fwd])


def world_to_optical(points: np.ndarray, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """World points (..., 3) in the optical frame whose world pose is (pos, rot)."""
    return (np.asarray(points, dtype=float) - pos) @ rot


def optical_to_world(points: np.ndarray, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
    return np.asarray(points, dtype=float) @ rot.T + pos


@dataclass
class Frame:
    """One RGB-D frame: colour (H x W x 3 uint8), measured depth (H x W float32 m, 0 = none),
    exact z-depth and segmentation (geom id per pixel, -1 = nothing) from the same render."""

    rgb: np.ndarray
    depth: np.ndarray
    true_depth: np.ndarray
    geom: np.ndarray


class RGBDCamera:
    """Offscreen renders of the Kinect of a compiled model (headless through MUJOCO_GL).

    The renderer is made on first use, so an owner can be pickled before it renders.
    """

    def __init__(self, model: mujoco.MjModel, *, camera: str = CAMERA_NAME, intr=None) -> None:
        self.model = model
        self.camera = camera
        self.intr = intr or Intrinsics.kinect()
        self._cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if self._cam_id < 0:
            raise KeyError(f"model has no camera {camera!r} (add it with robot.camera.add_camera)")
        self._renderer: mujoco.Renderer | None = None

    def _get(self, data: mujoco.MjData) -> mujoco.Renderer:
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, self.intr.height, self.intr.width)
            # A new context's first colour render differs from every later one in a few pixels
            # by one level (seen with Mesa's EGL): render once and discard it, so an image does
            # not depend on whether the renderer is new.
            self._renderer.update_scene(data, camera=self._cam_id)
            self._renderer.render()
        return self._renderer

    def render(self, data: mujoco.MjData, rng: np.random.Generator | None = None) -> Frame:
        r = self._get(data)
        r.update_scene(data, camera=self._cam_id)
        # Depth and segmentation need no light: shadows and reflections (most of a software
        # render's time) are on for the colour image only (the flags outlive update_scene).
        flags = r.scene.flags
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION):
            flags[flag] = 1
        rgb = r.render().copy()
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION):
            flags[flag] = 0
        r.enable_depth_rendering()
        true_depth = r.render().astype(np.float32)
        r.disable_depth_rendering()
        r.enable_segmentation_rendering()
        seg = r.render()
        r.disable_segmentation_rendering()
        geom = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
        depth = measured_depth(true_depth, rng, self.intr)
        return Frame(rgb, depth, true_depth, geom.astype(np.int32))

    def render_rgb(self, data: mujoco.MjData) -> np.ndarray:
        """The colour image alone (a copy): what a 15 Hz colour stream delivers."""
        r = self._get(data)
        r.update_scene(data, camera=self._cam_id)
        return r.render().copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state
