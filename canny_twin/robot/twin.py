"""The Canny twin: one MuJoCo model and data with the robot's 50 Hz control and sensing loop.

:class:`CannyTwin` is what every environment wraps. A control step validates the twist command
(before touching any state, so a bad command leaves the simulation untouched), applies the
velocity and acceleration limits, maps the twist to the three wheels' rim speeds and advances the
physics FRAME_SKIP steps in one ``mj_step`` call, so the Python cost per control step stays a
small fraction of the physics. Named accessors (dm_control's Physics style) keep index arithmetic
out of callers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import mujoco
import numpy as np

from canny_twin.robot import constants as C
from canny_twin.robot.floors import Floor, get_floor
from canny_twin.robot.kinematics import limit_twist_floats, quat_yaw, twist_floats, world_to_body
from canny_twin.robot.model import Box, Handles, build_model
from canny_twin.robot.sensors import SensorNoise, ft_from_sensordata

# After the first reset the twin settles SETTLE_TIME at the origin (the wheels find the valleys
# between their rollers, the 5 Hz rocking decays below 0.01 %) and caches that rest state; later
# resets start from it and settle RESETTLE_TIME at their pose (a textured floor differs there).
SETTLE_TIME = 3.0
RESETTLE_TIME = 0.5
NOISE_BLOCK = 500  # noise samples drawn at once (10 s at 50 Hz)


class Reading(NamedTuple):
    """One 50 Hz sample of the robot's own sensors (all in their sensor frames)."""

    ft: np.ndarray  # (6,) tared F/T reading: F (N) then tau (N m)
    imu_acc: np.ndarray  # (3,) specific force, m/s^2 (reads +g on z at rest)
    imu_gyro: np.ndarray  # (3,) angular rate, rad/s


class CannyTwin:
    """Canny on a floor, with obstacles, commanded by body twist and read through its sensors.

    Args:
        floor: a preset name (``vinyl``, ``stone``, ``carpet``) or any :class:`Floor`.
        obstacles: static boxes added to the scene.
        noise: sensor noise model; ``SensorNoise.none()`` for ground truth.
        seed: seed of the sensor noise.
        model: a prebuilt model (for scenes composed elsewhere); floor/obstacles then unused.
    """

    def __init__(
        self,
        *,
        floor: str | Floor = "vinyl",
        obstacles: Sequence[Box] = (),
        noise: SensorNoise | None = None,
        seed: int | None = None,
        model: mujoco.MjModel | None = None,
    ) -> None:
        self.floor = get_floor(floor)
        self.model = (
            model if model is not None else build_model(floor=self.floor, obstacles=obstacles)
        )
        self.data = mujoco.MjData(self.model)
        self.ids = Handles.resolve(self.model)
        self._resolve_slices()
        self.noise = noise if noise is not None else SensorNoise()
        self._sigmas = self.noise.sigmas()
        self._noisy = bool(self._sigmas.any())
        self.seed_noise(seed)
        self._twist = (0.0, 0.0, 0.0)  # the executed (limited) twist command
        self._robot_body_set = frozenset(self.ids.robot_bodies)
        self.ft_bias = np.zeros(6)
        self.control_dt = C.FRAME_SKIP * self.model.opt.timestep
        self._rest_state: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.reset()

    # --- state ------------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ) -> None:
        """Home keyframe at ``pose`` (x, y, yaw), settled at rest, F/T tared, time zero."""
        if seed is not None:
            self.seed_noise(seed)
        m, d = self.model, self.data
        if self._rest_state is None:
            mujoco.mj_resetDataKeyframe(m, d, self.ids.home_key)
            mujoco.mj_step(m, d, nstep=round(SETTLE_TIME / m.opt.timestep))
            self._rest_state = (d.qpos.copy(), d.qvel.copy(), d.act.copy())
        mujoco.mj_resetData(m, d)
        d.qpos[:], d.qvel[:], d.act[:] = self._rest_state
        self.set_pose(*pose)
        self._twist = (0.0, 0.0, 0.0)
        mujoco.mj_step(m, d, nstep=round(RESETTLE_TIME / m.opt.timestep))
        d.time = 0.0
        mujoco.mj_forward(m, d)
        self.ft_bias = self.ft_raw()
        self._noise_row = len(self._noise_block)  # redraw: the tare changed

    def seed_noise(self, seed: int | None) -> None:
        """Restart the sensor noise from ``seed`` (the physics itself is deterministic)."""
        self.rng = np.random.default_rng(seed)
        self._noise_block = np.empty((0, 12))  # redrawn from the reseeded generator
        self._noise_row = 0

    def set_pose(self, x: float, y: float, yaw: float) -> None:
        """Place the base at (x, y) with heading yaw, at rest."""
        q = self.ids.base_qpos
        qpos = self.data.qpos
        tilt = qpos[q + 3 : q + 7].copy()  # keep the rest tilt, replace the heading
        tilt_yaw = quat_yaw(tilt)
        heading = np.array(
            [math.cos((yaw - tilt_yaw) / 2), 0.0, 0.0, math.sin((yaw - tilt_yaw) / 2)]
        )
        quat = np.empty(4)
        mujoco.mju_mulQuat(quat, heading, tilt)
        qpos[q : q + 3] = (x, y, qpos[q + 2])
        qpos[q + 3 : q + 7] = quat
        v = self.ids.base_qvel
        self.data.qvel[v : v + 6] = 0.0
        mujoco.mj_forward(self.model, self.data)

    # --- control ----------------------------------------------------------------------------
    def step(self, twist_command: object) -> None:
        """One 50 Hz control step with the commanded body twist (vx, vy, omega)."""
        vx, vy, w = twist_floats(twist_command)
        limited = limit_twist_floats(vx, vy, w, *self._twist, self.control_dt)
        self._twist = limited[:3]
        # drive and spin servos of each wheel get its rim speed: ctrl = (u0, u1, u2, u0, u1, u2)
        self._ctrl[self._wheel_ctrl] = limited[3:] * 2
        mujoco.mj_step(self.model, self.data, C.FRAME_SKIP)

    @property
    def twist(self) -> np.ndarray:
        """The executed (limited) twist command (vx, vy, omega)."""
        return np.array(self._twist)

    # --- sensing ----------------------------------------------------------------------------
    def _resolve_slices(self) -> None:
        """Slices and persistent views of MjData for the hot loop (the XML orders actuators and
        sensors so); rebuilt after unpickling, as views do not survive a pickle."""
        ids = self.ids
        drive, spin = ids.drive_act, ids.spin_act
        if not (np.array_equal(drive, drive[0] + np.arange(3)) and spin[0] == drive[0] + 3 and
                np.array_equal(spin, spin[0] + np.arange(3))):  # fmt: skip
            raise ValueError("model must declare drive_0..2 then spin_0..2 consecutively")
        if ids.ft_torque_adr != ids.ft_force_adr + 3 or ids.imu_gyro_adr != ids.imu_acc_adr + 3:
            raise ValueError("model must declare force, torque, accelerometer, gyro in order")
        self._wheel_ctrl = slice(int(drive[0]), int(drive[0]) + 6)
        self._ctrl = self.data.ctrl
        sd = self.data.sensordata
        self._sd_ft = sd[ids.ft_force_adr : ids.ft_force_adr + 6].reshape(2, 3)
        self._sd_axes = sd[ids.ft_axes_adr : ids.ft_axes_adr + 9].reshape(3, 3)
        self._sd_imu = sd[ids.imu_acc_adr : ids.imu_acc_adr + 6]

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for key in ("_sd_ft", "_sd_axes", "_sd_imu", "_ctrl"):
            del state[key]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._resolve_slices()

    def ft_raw(self) -> np.ndarray:
        """Noise-free, untared F/T reading: the wrench of the shell on the sensor (6,)."""
        return ft_from_sensordata(self.data.sensordata, self.ids.ft_force_adr, self.ids.ft_axes_adr)

    def read(self) -> Reading:
        """The robot's sensors now: tared F/T and IMU, with the noise model applied."""
        # the wrench rows (F; tau) in the site frame rotated into the flange frame (see
        # sensors.ft_from_sensordata); sign, tare and noise in place
        sample = np.empty(12)
        np.matmul(self._sd_ft, self._sd_axes, out=sample[:6].reshape(2, 3))
        np.negative(self._sd_imu, out=sample[6:])
        if self._noise_row >= len(self._noise_block):
            self._draw_offsets()
        # offset - sample: -F/T - tare + noise and IMU + noise (the IMU was negated above)
        np.subtract(self._noise_block[self._noise_row], sample, out=sample)
        self._noise_row += 1
        return Reading(sample[:6], sample[6:9], sample[9:])

    def _draw_offsets(self) -> None:
        """Rows of tare plus pre-drawn noise, in blocks (same seed, same sequence)."""
        tare = np.r_[-self.ft_bias, np.zeros(6)]
        if self._noisy:
            self._noise_block = self.rng.standard_normal((NOISE_BLOCK, 12)) * self._sigmas + tare
        else:
            self._noise_block = np.tile(tare, (NOISE_BLOCK, 1))
        self._noise_row = 0

    # --- named accessors ----------------------------------------------------------------------
    def base_pose(self) -> np.ndarray:
        """(x, y, yaw) of the base on the floor."""
        q = self.data.qpos[self.ids.base_qpos : self.ids.base_qpos + 7]
        return np.array([q[0], q[1], quat_yaw(q[3:])])

    def tilt(self) -> float:
        """Angle (rad) between the base's z axis and the vertical: tipped over when large."""
        q = self.data.qpos[self.ids.base_qpos + 3 : self.ids.base_qpos + 7]
        return math.acos(min(1.0, 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2])))

    def base_twist(self) -> np.ndarray:
        """Measured body twist (vx, vy, omega) of the base, in the base frame."""
        v = self.data.qvel[self.ids.base_qvel : self.ids.base_qvel + 6]
        return np.r_[world_to_body(v, self.base_pose()[2]), v[5]]

    def mount_deflection(self) -> np.ndarray:
        """(x_l, y_l, z_l, x_phi, y_phi, z_phi) of the compliant mount (m, rad)."""
        return self.data.qpos[self.ids.mount_qpos].copy()

    def sensor_frame(self) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) and rotation (3, 3) of the F/T sensor's measuring frame: the
        mount point, with the axes of the tower flange the reading is expressed in."""
        site, tower = self.ids.ft_site, self.ids.tower_body
        return self.data.site_xpos[site].copy(), self.data.xmat[tower].reshape(3, 3).copy()

    def shell_contact_wrench(self) -> tuple[np.ndarray, np.ndarray, bool]:
        """Ground truth of what touches the shell: (wrench (6,), impact point (3,), contact), in
        the sensor frame, the wrench (F, r x F) about the sensor origin, summed over every
        contact between the shell and a body that is not the robot's (a hand, a torso, a wall),
        the point that of the strongest of them (NaN without contact). The force stick's
        ``ground_truth`` gives the same for its tip alone."""
        m, d = self.model, self.data
        shell, robot = self.ids.shell_geom, self._robot_body_set
        origin, rotation = self.sensor_frame()
        wrench, point, strongest = np.zeros(6), np.full(3, np.nan), 0.0
        force6 = np.empty(6)
        for c in range(d.ncon):
            con = d.contact[c]
            g1, g2 = int(con.geom[0]), int(con.geom[1])
            if shell not in (g1, g2):
                continue
            other = g1 if g2 == shell else g2
            if int(m.geom_bodyid[other]) in robot:
                continue
            mujoco.mj_contactForce(m, d, c, force6)
            f_world = con.frame.reshape(3, 3).T @ force6[:3]  # force of geom1 on geom2
            if g1 == shell:
                f_world = -f_world
            f = rotation.T @ f_world
            r = rotation.T @ (con.pos - origin)
            wrench[:3] += f
            wrench[3:] += np.cross(r, f)
            if np.linalg.norm(f) > strongest:
                strongest, point = float(np.linalg.norm(f)), r
        return wrench, point, strongest > 0.0

    # --- external wrench (force stick, tests) ---------------------------------------------------
    def apply_force(self, point_world: np.ndarray, force_world: np.ndarray) -> None:
        """Apply a force at a world point of the shell until cleared (xfrc_applied)."""
        body = self.ids.shell_body
        torque = np.cross(np.asarray(point_world) - self.data.xipos[body], force_world)
        self.data.xfrc_applied[body, :3] = force_world
        self.data.xfrc_applied[body, 3:] = torque

    def clear_force(self) -> None:
        """Remove any applied external force on the shell."""
        self.data.xfrc_applied[self.ids.shell_body] = 0.0

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised so far, by name (empty when there were none)."""
        return {
            mujoco.mjtWarning(i).name: int(w.number)
            for i, w in enumerate(self.data.warning)
            if w.number
        }
