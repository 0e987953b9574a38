"""Sensor models: the F/T reading and its noise, the IMU, the planar laser and the LED ring.

The F/T reading is the wrench the shell exerts on the sensor, in the sensor frame: MuJoCo's
``force``/``torque`` sensors report the wrench the parent (tower) exerts on the child (shell), so
the reading is its negative. A push along +x then reads +F_x, the torque is r x F about the sensor
origin, and at rest the shell's weight reads F_z = -m g (Sec. 3.4.1: the sensor measures the
shell's weight at rest). The transmitted wrench includes everything the real sensor feels:
inertial forces of the accelerated shell, its oscillation and the external contact.

The reading is expressed in the frame of the sensor's fixed flange (the tower), as a real F/T
sensor reports it: MuJoCo gives it in the site frame on the compliant shell side, which tilts
with the mount's rocking and would otherwise mix the shell's weight into F_x and F_y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import mujoco
import numpy as np

from canny_twin.robot import constants as C


@dataclass(frozen=True)
class SensorNoise:
    """White Gaussian noise added to each sample, per component (standard deviations)."""

    force_sigma: float = C.FT_FORCE_SIGMA
    """N, each force component."""
    torque_sigma: float = C.FT_TORQUE_SIGMA
    """N m, each torque component."""
    acc_sigma: float = C.IMU_ACC_SIGMA
    """m/s^2, each accelerometer axis."""
    gyro_sigma: float = C.IMU_GYRO_SIGMA
    """rad/s, each gyro axis."""

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"SensorNoise.{name} must be finite and >= 0, got {value!r}")

    @classmethod
    def none(cls) -> SensorNoise:
        """Noise-free sensors (ground-truth readings)."""
        return cls(0.0, 0.0, 0.0, 0.0)

    def sigmas(self) -> np.ndarray:
        """Per-channel sigmas in the order (F, tau, acc, gyro), shape (12,)."""
        return np.repeat([self.force_sigma, self.torque_sigma, self.acc_sigma, self.gyro_sigma], 3)


@runtime_checkable
class ExternalForceEstimator(Protocol):
    """A streaming estimate of the external wrench from the 50 Hz F/T and IMU readings.

    The structural type the robot's contact perception runs on instead of the raw reading
    (:class:`canny_twin.robot.perception.ContactPerception`): the learned and model-based
    filters of chapter 3 (:mod:`canny_twin.learners.force_filters`) fit it. Declared here, in
    the robot layer, so the environments need not import the learners.
    """

    def update(self, ft: np.ndarray, imu: np.ndarray) -> tuple[np.ndarray, float]:
        """One sample in (F/T (6,), IMU acc + gyro (6,)), (external wrench (6,), p) out."""
        ...

    def reset(self) -> None:
        """Forget the past: the next sample starts a new continuous segment."""
        ...


def lean_force(rotation: np.ndarray, shell_mass: float = C.SHELL_MASS) -> np.ndarray:
    """The planar world force (2,) the shell's weight adds to the tared F/T reading when the
    base tilts, as a world-frame reading (``rotation @ ft``) shows it: m g times the horizontal
    part of the sensor's z axis, pointing where the shell leans.

    ``rotation``: the sensor axes in the world (3, 3). Why: at rest the sensor reads the weight
    w = (0, 0, -m g) and the tare removes it; tilted by R it reads R^T w, so the tared reading
    in the world is w - R w = m g (R e_z - e_z), whose planar part is m g R[:2, 2] (m g sin of
    the tilt). Push following on the F/T path (Eq. 5.7) therefore takes a leaning shell for a
    push towards the lean and drives the base under it; an estimate of the external force alone
    (the TDNN, the ground truth) holds none of it."""
    r = np.asarray(rotation, dtype=float)
    if r.shape != (3, 3):
        raise ValueError(f"rotation must be (3, 3), got shape {r.shape}")
    return shell_mass * C.GRAVITY * r[:2, 2]


def ft_from_sensordata(sensordata: np.ndarray, ft_adr: int, axes_adr: int) -> np.ndarray:
    """The F/T reading (F, tau) = wrench of the shell on the sensor in the flange frame.

    ``ft_adr`` addresses the force then torque sensor (6 values, site frame), ``axes_adr`` the
    site's x, y, z axes expressed in the flange frame (9 values, the rows of R^T), so the
    flange-frame wrench rows are the site-frame rows times that matrix.
    """
    rows = sensordata[ft_adr : ft_adr + 6].reshape(2, 3) @ sensordata[
        axes_adr : axes_adr + 9
    ].reshape(3, 3)
    return np.negative(rows.ravel())


def laser_directions(rays: int = C.LASER_RAYS, fov: float = C.LASER_FOV) -> np.ndarray:
    """Unit ray directions in the laser frame (x forward), shape (rays, 3), counter-clockwise
    from -fov/2; a full circle does not repeat its first ray."""
    if fov >= 2.0 * math.pi - 1e-9:
        angles = -math.pi + 2.0 * math.pi * np.arange(rays) / rays
    else:
        angles = np.linspace(-fov / 2.0, fov / 2.0, rays)
    return np.column_stack([np.cos(angles), np.sin(angles), np.zeros(rays)])


LASER_GEOM_GROUPS = np.array([1, 1, 0, 0, 0, 0], dtype=np.uint8)  # world geoms, not the robot


def laser_scan(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    site: int,
    directions: np.ndarray,
    *,
    max_range: float = C.LASER_RANGE,
    sigma: float = 0.0,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Ranges (m) of a planar scan from ``site``; rays that hit nothing within max_range read
    max_range. The robot's own geoms (groups 2 and 3) are invisible to the laser."""
    world_dirs = directions @ data.site_xmat[site].reshape(3, 3).T
    n = len(directions)
    geomid = np.empty(n, dtype=np.int32)
    dist = np.empty(n)
    mujoco.mj_multiRay(
        model,
        data,
        data.site_xpos[site].copy(),
        world_dirs.ravel(),
        LASER_GEOM_GROUPS,
        1,
        -1,
        geomid,
        dist,
        None,
        n,
        max_range,
    )
    ranges = np.where((geomid >= 0) & (dist >= 0.0), dist, max_range)
    if sigma > 0.0 and rng is not None:
        ranges = ranges + rng.normal(0.0, sigma, n)
    return np.clip(ranges, 0.0, max_range)


LED_ANGLES = np.radians(7.5 + 15.0 * np.arange(C.LED_COUNT))  # assets/canny.xml, CCW from +x
LED_OFF = np.array([0.1, 0.1, 0.1, 1.0])


def led_colors(force: np.ndarray, *, full_scale: float = 50.0) -> np.ndarray:
    """RGBA of the LED ring showing a force in the sensor frame, shape (LED_COUNT, 4).

    The LEDs facing the side the push comes from (opposite to the force direction) light up,
    with a cosine falloff over about +-60 deg; colour goes from yellow to red and brightness
    grows with the force's horizontal magnitude up to ``full_scale``.
    """
    fx, fy = float(force[0]), float(force[1])
    magnitude = math.hypot(fx, fy)
    colors = np.tile(LED_OFF, (C.LED_COUNT, 1))
    if magnitude < 1e-9:
        return colors
    level = min(magnitude / full_scale, 1.0)
    facing = np.cos(LED_ANGLES - math.atan2(-fy, -fx))
    weight = level * np.clip(facing, 0.0, None) ** 3
    colors[:, 0] = LED_OFF[0] + (1.0 - LED_OFF[0]) * weight
    colors[:, 1] = LED_OFF[1] + (0.8 * (1.0 - level) - LED_OFF[1]) * weight
    colors[:, 2] = LED_OFF[2] * (1.0 - weight)
    return colors
