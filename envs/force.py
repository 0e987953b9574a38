"""CannyForce-v0: teleoperated motion on a chosen floor while a force stick presses the shell.

The data source of thesis chapter 3: the robot's own F/T and IMU readings at 50 Hz, while a
simulated person (:mod:`canny_twin.scenes.force_stick`) presses the shell through a real MuJoCo
contact and the ground truth (external wrench, impact point, contact) comes from that contact. The
action is the commanded twist, so an agent can drive; :class:`TeleopPolicy` is the built-in
random teleoperator that drives for data generation (:mod:`canny_twin.data.force_data`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from canny_twin.checks import require_bool, require_instance
from canny_twin.envs.base import DEFAULT_SIZE, CannyEnv
from canny_twin.envs.reaction import ContactReaction, make_reaction
from canny_twin.robot import constants as C
from canny_twin.robot.floors import Floor
from canny_twin.robot.model import build_spec
from canny_twin.robot.perception import ContactPerception
from canny_twin.robot.sensors import SensorNoise
from canny_twin.robot.twin import CannyTwin
from canny_twin.scenes.force_stick import (
    ForceStick,
    Press,
    PressConfig,
    add_force_stick,
    sample_press,
)

OBS_BOUND = 1e4  # finite observation bounds, far beyond any F/T or IMU reading


class TeleopPolicy:
    """Random, smooth teleoperation: what the thesis' second experimenter did with a joystick.

    A target twist is held for 1 to 4 s, then redrawn: with ``stop_prob`` a stop, else a speed
    uniform in [0.1, max_lin_vel] in a uniform direction and a yaw rate from a Laplace
    distribution (most of the time small, as in Table 3.1: mean |omega| 0.12-0.13 rad/s at
    mean |v| 0.3-0.4 m/s), clipped to max_ang_vel. The command moves towards the target under
    acceleration limits (a joystick is not a step function). Beyond ``keep_radius`` from the
    origin a target that leads further out is replaced by one towards the origin, so the robot
    stays on the floor's textured square.

    Args:
        seed: seed of the policy's own generator (independent of the environment's).
        max_lin_vel, max_ang_vel: speed limits, m/s and rad/s.
        lin_acc, ang_acc: acceleration limits of the command, m/s^2 and rad/s^2.
        keep_radius: steer back towards the origin beyond this distance, m.
        stop_prob: probability that a new target is a stop.
        ang_scale: scale of the Laplace distribution of the yaw rate, rad/s.
    """

    def __init__(
        self,
        seed: int | np.random.SeedSequence | None = None,
        *,
        max_lin_vel: float = C.TELEOP_MAX_LIN_VEL,
        max_ang_vel: float = C.TELEOP_MAX_ANG_VEL,
        lin_acc: float = C.MAX_LIN_ACC,
        ang_acc: float = C.MAX_ANG_ACC,
        keep_radius: float = 2.5,
        stop_prob: float = 0.12,
        ang_scale: float = 0.16,
    ) -> None:
        self.rng = np.random.default_rng(seed)
        self.max_lin_vel, self.max_ang_vel = max_lin_vel, max_ang_vel
        self._dv = lin_acc / C.CONTROL_HZ
        self._dw = ang_acc / C.CONTROL_HZ
        self.keep_radius = keep_radius
        self.stop_prob, self.ang_scale = stop_prob, ang_scale
        self.command = np.zeros(3)
        self._target = (0.0, 0.0, 0.0)
        self._left = 0  # frames until the next target

    def _draw(self, yaw: float, home: tuple[float, float] | None) -> None:
        rng = self.rng
        self._left = int(rng.integers(round(1.0 * C.CONTROL_HZ), round(4.0 * C.CONTROL_HZ)))
        if home is None and rng.random() < self.stop_prob:
            self._target = (0.0, 0.0, 0.0)
            return
        speed = rng.uniform(0.1, self.max_lin_vel)
        if home is None:
            heading = rng.uniform(-math.pi, math.pi)  # body frame
        else:  # towards the origin +-45 deg, in the body frame
            heading = math.atan2(-home[1], -home[0]) - yaw + rng.uniform(-0.8, 0.8)
            speed = max(speed, 0.3)
        w = float(np.clip(rng.laplace(0.0, self.ang_scale), -self.max_ang_vel, self.max_ang_vel))
        self._target = (speed * math.cos(heading), speed * math.sin(heading), w)

    def __call__(self, pose: np.ndarray) -> np.ndarray:
        """The command (vx, vy, omega) for this control step, given the base pose (x, y, yaw)."""
        x, y, yaw = float(pose[0]), float(pose[1]), float(pose[2])
        tx, ty, _ = self._target
        outward = False
        if x * x + y * y > self.keep_radius**2:
            c, s = math.cos(yaw), math.sin(yaw)
            outward = (c * tx - s * ty) * x + (s * tx + c * ty) * y > 0.0
        self._left -= 1
        if self._left <= 0 or outward:
            self._draw(yaw, (x, y) if outward or x * x + y * y > self.keep_radius**2 else None)
        vx, vy, w = self.command.tolist()
        tx, ty, tw = self._target
        dx, dy = tx - vx, ty - vy
        step = math.hypot(dx, dy)
        if step > self._dv:
            dx, dy = dx * self._dv / step, dy * self._dv / step
        w += min(max(tw - w, -self._dw), self._dw)
        self.command = np.array([vx + dx, vy + dy, w])
        return self.command.copy()


class CannyForceEnv(CannyEnv[np.ndarray]):
    """Canny driven on a floor while a force stick presses its shell (thesis Sec. 3.5.1).

    ## Action Space
    ``Box(-high, high, (3,), float32)``, ``high = (max_lin_vel, max_lin_vel, max_ang_vel)``
    (default 0.75 m/s, 0.75 m/s, 1.5 rad/s, the thesis' teleoperation range): the commanded body
    twist (vx, vy, omega). Clipped to the box; malformed actions raise ``ValueError`` before the
    simulation is touched. With ``motion=False`` the base holds still whatever the action
    (the *vinyl-rest* condition); the action is still validated.

    ## Observation
    ``Box(-1e4, 1e4, (12,), float32)``: the robot's own sensors at 50 Hz, F/T then IMU, all in
    their sensor frames: ``Fx, Fy, Fz`` (N), ``tau_x, tau_y, tau_z`` (N m) of the tared, noisy
    F/T sensor, then the accelerometer (m/s^2, specific force) and the gyro (rad/s).

    ## Info
    Ground truth from the stick's contact with the shell: ``wrench`` (6,) the external wrench
    (F, r x F) in the F/T sensor frame about its origin; ``impact_point`` (3,) the contact point
    in the sensor frame (NaN without contact); ``contact`` (bool); ``twist`` (3,) the measured
    base twist (vx, vy, omega); ``command`` (3,) the commanded twist (the clipped action, zero
    with ``motion=False``; with ``reaction``, what the reaction made of it); ``pose`` (3,) base
    (x, y, yaw); and the reward term. With ``reaction`` also ``reaction_mode``,
    ``contact_type`` and ``collision_mark`` (:meth:`~canny_twin.envs.reaction.
    ContactReaction.info`).

    ## Rewards
    One term, ``reward_tracking = -|command - measured twist|`` (Euclidean norm of (vx, vy,
    omega) in SI units): a small task reward for an agent that drives while being pushed. The
    reward equals the term.

    ## Starting State
    The settled home keyframe at a random pose, x and y uniform in +-``start_radius`` m and a
    uniform heading; the F/T sensor is tared there. The stick is parked; the first press starts
    after an idle pause. All draws come from ``self.np_random`` (``reset(seed=...)`` fixes them).

    ## Episode End
    Terminates if the base tilts more than 15 deg (tipped over, ``info["tipped"]``, as every
    Canny env; the press forces are capped so that a press alone does not do it) and, with
    ``reaction``, when the reaction stops at a press it classified as a collision (there is
    nothing here to collide with: every contact is the stick's press, a push). Truncation by
    ``max_episode_steps`` at registration.

    ## Arguments
    - ``floor``: preset name (``vinyl``, ``stone``, ``carpet``) or any :class:`Floor`.
    - ``motion``: drive with the action (True) or stand still (False).
    - ``press``: a :class:`~canny_twin.scenes.force_stick.PressConfig` (timing, force, where).
    - ``noise``: sensor noise; ``SensorNoise.none()`` for noise-free sensors.
    - ``start_radius``: half side of the square of start positions, m.
    - ``no_contact_point``: value of ``impact_point`` without contact, 0 by default (``contact``
      says whether the point is real; a finite value keeps infos comparable, as Gymnasium's
      ``check_env`` compares them with ``==`` and NaN never equals itself). The datasets store
      NaN there and ask for it with ``no_contact_point=math.nan``.
    - ``max_lin_vel``, ``max_ang_vel``: action bounds, m/s and rad/s.
    - ``reaction``: the reaction policy of ``CannyCollision-v0`` (:class:`~canny_twin.envs.
      reaction.ContactReaction`, issue 17 item 2) between the action and the robot, on the
      TDNN's estimate: comply from a contact's onset (v = k F), yield to a classified push (the
      action plus v = k F, Eq. 5.6) while it lasts, stop at a classified collision, hand a lean
      or nothing back to the action.
      Needs ``motion=True`` (at rest the base holds still).
    - ``render_mode``, ``width``, ``height``, ``camera_name``: as in :class:`CannyEnv`.

    ## Version History
    - v0: initial version (MuJoCo 4, Gymnasium 1.4); ``reaction`` added later, default off.
    """

    def __init__(
        self,
        *,
        floor: str | Floor = "vinyl",
        motion: bool = True,
        press: PressConfig | None = None,
        noise: SensorNoise | None = None,
        start_radius: float = 1.0,
        no_contact_point: float = 0.0,
        max_lin_vel: float = C.TELEOP_MAX_LIN_VEL,
        max_ang_vel: float = C.TELEOP_MAX_ANG_VEL,
        reaction: bool | ContactReaction = False,
        render_mode: str | None = None,
        width: int = DEFAULT_SIZE,
        height: int = DEFAULT_SIZE,
        camera_name: str | None = "follow",
    ) -> None:
        require_bool("CannyForceEnv", "motion", motion)
        self.reaction = make_reaction("CannyForceEnv", reaction)
        if self.reaction is not None and not motion:
            raise ValueError("CannyForceEnv: reaction=True needs motion=True (at rest the base "
                             "holds still whatever is commanded)")  # fmt: skip
        # the reaction's perception: the TDNN its classifier was trained on
        self.perception = ContactPerception("tdnn") if reaction else None
        require_instance("CannyForceEnv", "press", press, (PressConfig, type(None)))
        if not (math.isfinite(start_radius) and 0.0 <= start_radius <= 4.0):
            raise ValueError(f"start_radius must be in [0, 4] m, got {start_radius}")
        super().__init__(
            floor=floor,
            noise=noise,
            max_lin_vel=max_lin_vel,
            max_ang_vel=max_ang_vel,
            observation_space=spaces.Box(-OBS_BOUND, OBS_BOUND, (12,), np.float32),
            render_mode=render_mode,
            width=width,
            height=height,
            camera_name=camera_name,
        )
        model = self.twin.model
        ids = self.twin.ids
        self.stick = ForceStick(
            model,
            self.twin.data,
            tower_body=ids.tower_body,
            base_body=ids.base_body,
            ft_site=ids.ft_site,
            base_qvel=ids.base_qvel,
        )
        self.motion = bool(motion)
        self.press_config = press if press is not None else PressConfig()
        self.start_radius = float(start_radius)
        self._no_point = np.full(3, float(no_contact_point))
        self._press_rng = np.random.default_rng(0)
        self._press: Press | None = None
        self._frame = 0
        self._last_command = np.zeros(3)
        self._twist = np.zeros(3)

    def _make_twin(self, *, floor, obstacles, noise) -> CannyTwin:
        """Canny on the floor with the force stick added to the scene (MjSpec)."""
        spec = build_spec(floor=floor, obstacles=obstacles)
        add_force_stick(spec)
        return CannyTwin(model=spec.compile(), floor=floor, noise=noise)

    # --- Gymnasium API ------------------------------------------------------------------------
    def _actuate(self, command: np.ndarray) -> None:
        """Move the stick's hand for this frame, then one 50 Hz step with the twist ``command``."""
        self._drive_stick()
        if self.reaction is not None:
            command = self.reaction.command(command, yaw=float(self.twin.base_pose()[2]))
        self._last_command = command
        self.twin.step(command)
        self._sense()
        if self.reaction is not None:
            percept = self.perception.read(self._reading)
            self.reaction.after_step(self.twin, percept, self._reading)

    def _command(self, action: object) -> np.ndarray:
        command = super()._command(action)
        return command if self.motion else np.zeros(3)

    def render(self) -> np.ndarray | None:
        """As :meth:`CannyEnv.render`, with the stick's rod along the push."""
        if self._press is not None:
            _, rot = self.twin.sensor_frame()
            self.stick.orient_rod(rot @ self._press.direction)
        return super().render()

    # --- the press schedule --------------------------------------------------------------------
    def _drive_stick(self) -> None:
        k = self._frame
        self._frame += 1
        press = self._press
        if press is None or k >= press.end:
            if press is not None:
                self.stick.park()
            press = self._press = sample_press(
                self._press_rng, self.press_config, k, moving=self.motion
            )
        i = k - press.start
        if i >= 0:
            self.stick.hold(press, i, teleport=i == 0)

    def push_force(self) -> float:
        """The commanded press force of the current frame, N (0 outside the press phase)."""
        press, k = self._press, self._frame - 1
        if press is None or not press.start <= k < press.end:
            return 0.0
        return float(press.force[k - press.start])

    # --- hooks ----------------------------------------------------------------------------------
    def _sense(self) -> None:
        """The step's readings (the noise model draws here), read by obs, reward and info."""
        self._reading = self.twin.read()
        self._twist = self.twin.base_twist()

    def _get_obs(self) -> np.ndarray:
        return np.concatenate(self._reading).astype(np.float32)

    def _get_rew(self, action: np.ndarray) -> tuple[float, dict[str, float]]:
        ex, ey, ew = (action - self._twist).tolist()
        error = math.sqrt(ex * ex + ey * ey + ew * ew)
        return -error, {"reward_tracking": -error}

    def _get_info(self) -> dict[str, Any]:
        wrench, point, contact = self.stick.ground_truth()
        if not contact:
            point = self._no_point
        return {
            "wrench": wrench,
            "impact_point": np.array(point, dtype=np.float64),
            "contact": contact,
            "twist": self._twist,
            "command": self._last_command.copy(),
            "pose": self.twin.base_pose(),
            **(self.reaction.info() if self.reaction is not None else {}),
        }

    def _terminated(self) -> bool:
        return self.reaction is not None and self.reaction.stopped  # a classified collision

    def reset_model(self) -> np.ndarray:
        rng = self.np_random
        r = self.start_radius
        pose = (
            float(rng.uniform(-r, r)),
            float(rng.uniform(-r, r)),
            float(rng.uniform(-math.pi, math.pi)),
        )
        self.twin.reset(pose=pose)
        self.stick.park()
        self._press_rng = np.random.default_rng(int(rng.integers(2**63)))
        self._press = None
        self._frame = 0
        self._last_command = np.zeros(3)
        self._sense()
        if self.reaction is not None:  # from the reading at rest, as CannyPush-v0's reaction
            self.perception.start(self._reading)
            self.reaction.reset()
        return self._get_obs()

    def _get_reset_info(self) -> dict[str, Any]:
        return self._get_info()
