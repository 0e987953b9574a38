"""CannyCollision-v0: Canny in a furnished room, perceiving collisions with its shell (Ch. 4)."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from canny_twin.checks import require_real
from canny_twin.envs.base import CannyEnv
from canny_twin.envs.reaction import ContactReaction, make_reaction
from canny_twin.robot import constants as C
from canny_twin.robot.perception import DEFAULT_ESTIMATOR, ContactPerception
from canny_twin.robot.sensors import (
    ExternalForceEstimator,
    SensorNoise,
    laser_directions,
    laser_scan,
)
from canny_twin.robot.twin import CannyTwin
from canny_twin.scenes.mapping import reachable_poses_mask, room_grid, sample_free_poses
from canny_twin.scenes.rooms import FORCE_THRESHOLD, Room, RoomContact, generate_room

BIG = 1e3


class CannyCollisionEnv(CannyEnv[dict[str, np.ndarray]]):
    """Canny driven in a furnished room until its shell perceives a collision (Sec. 4.4.1).

    ## Action Space
    The commanded body twist (vx, vy, omega), as in :class:`~canny_twin.envs.base.CannyEnv`.

    ## Observation
    ``Dict``: ``laser`` (360,) ranges of the planar laser (m, 10 m max, sigma 0.01 m), ``pose``
    (3,) x, y, yaw of the base in the room frame, ``ft`` (6,) the tared F/T reading, ``imu``
    (6,) accelerometer then gyro.

    ## Rewards
    None: the environment generates data; the reward is 0 with no terms.

    ## Starting State
    A uniformly random reachable free pose of the room (any heading), drawn from
    ``self.np_random``.

    ## Episode End
    Terminated at a perceived collision: the magnitude of the perceived force exceeds
    ``force_threshold``, or when the robot tips over (``info["tipped"]``, the base class);
    truncated by the TimeLimit of the registration. The perceived force is the external-force
    estimate of :class:`~canny_twin.robot.perception.ContactPerception`, by default the shipped
    TDNN filter of chapter 3 (``perception="tdnn"``): the reading with the shell's own inertia
    and rocking removed, which is what a collision threshold is meant for (the raw reading of a
    spinning robot crosses 50 N with nothing touched; ``benchmarks/false_alarms.py`` measures
    the rates per motion type). ``perception="raw"`` thresholds the tared reading, as the
    thesis' chapter 4 does.

    ## Info
    ``contact`` the ground-truth contact of any robot geom with the room, ``impact_point`` its
    world (x, y) (zeros without contact), ``pose``, ``perceived`` the collision flag,
    ``perceived_force`` (3,) the force it thresholds (N, sensor frame), ``p_push`` the
    estimator's probability of a push, ``perceived_impact_point`` (3,) where the estimate's line
    of action enters the shell, world frame, and ``perceived_impact_valid`` whether it has one
    (not below 5 N, nor for a line that misses the side and top: the point is zeros then),
    ``tipped``. With ``reaction=True`` also ``reaction_mode`` (drive, comply, yield, stopped),
    ``contact_type`` the class of the event classified at this step ("" if none) and
    ``collision_mark`` (3,) the world impact point of the last classified collision (zeros if
    none or without a point).

    ## Reaction policy
    ``reaction=True`` puts :class:`~canny_twin.envs.reaction.ContactReaction` between the action
    and the robot: compliance (v = k F) from an event's onset until the shipped contact-type
    network has classified its window (0.8 s later), then a collision stops the robot, marks the
    map and ends the episode, a push is yielded to while it lasts, a lean or nothing hands the
    robot back to the action. The threshold no longer ends the episode. It needs the TDNN
    perception (the classifier was trained on its estimate).

    ## Arguments
    ``room``: a :class:`~canny_twin.scenes.rooms.Room` or a room seed (int); ``force_threshold``
    (N); ``camera_name`` (default ``"overhead"``: steep enough that the room's 2 m walls never hide
    the robot; ``"follow"`` would often look from inside a wall); ``floor``, ``noise``,
    ``render_mode`` and the rest as the base class; ``perception``: ``"tdnn"`` (default, the
    shipped TDNN), ``"raw"`` (the tared reading) or any
    :class:`~canny_twin.robot.sensors.ExternalForceEstimator` (every chapter 3 filter, e.g.
    ``canny_twin.studies.force_filters.shipped_filters()["kalman"]``), reset at every episode
    start and updated at every 50 Hz step.

    ## Version History
    - v0: initial version; the default perception moved from the raw reading to the TDNN
      (issue 17: ``perception="raw"`` gives the earlier episodes).
    """

    metadata: ClassVar[dict[str, Any]] = CannyEnv.metadata

    def __init__(
        self,
        *,
        room: Room | int = 0,
        force_threshold: float = FORCE_THRESHOLD,
        floor: str = "vinyl",
        noise: SensorNoise | None = None,
        camera_name: str | None = "overhead",
        perception: str | ExternalForceEstimator = DEFAULT_ESTIMATOR,
        reaction: bool | ContactReaction = False,
        **kwargs: Any,
    ) -> None:
        raw = perception is None or (isinstance(perception, str) and perception == "raw")
        if reaction is not False and raw:  # True or a ContactReaction on another classifier
            raise ValueError(
                "CannyCollisionEnv: a reaction needs a TDNN perception ('tdnn' or a TDNN runtime:"
                f" the contact-type network classifies the TDNN's estimate), got {perception!r}"
            )
        self.reaction = make_reaction("CannyCollisionEnv", reaction)
        self.room = generate_room(room) if isinstance(room, (int, np.integer)) else room
        if not isinstance(self.room, Room):
            raise ValueError(f"room must be a Room or a room seed, got {room!r}")
        require_real("CannyCollisionEnv", "force_threshold", force_threshold, low=0.0,
                     open_low=True)  # fmt: skip
        self.force_threshold = float(force_threshold)
        try:
            self.perception = ContactPerception(perception, self.force_threshold)
        except (TypeError, ValueError) as err:
            raise type(err)(f"CannyCollisionEnv: {err}") from None
        super().__init__(floor=floor, noise=noise, camera_name=camera_name, **kwargs)
        self._contact = RoomContact(self.twin.model, self.twin.ids.robot_bodies)
        self._grid = room_grid(self.room)
        self._free = reachable_poses_mask(self.room, self._grid)
        self._dirs = laser_directions()
        self._reading = self.twin.read()
        self._percept = self.perception.read(self._reading)
        self._scan = np.full(C.LASER_RAYS, C.LASER_RANGE)
        self.observation_space = spaces.Dict(
            {
                "laser": spaces.Box(0.0, C.LASER_RANGE, (C.LASER_RAYS,), np.float64),
                "pose": spaces.Box(-BIG, BIG, (3,), np.float64),
                "ft": spaces.Box(-BIG * 10, BIG * 10, (6,), np.float64),
                "imu": spaces.Box(-BIG, BIG, (6,), np.float64),
            }
        )

    def _make_twin(self, *, floor, obstacles, noise) -> CannyTwin:
        """Canny in this environment's room (the room's furniture is its obstacles)."""
        return self.room.make_twin(floor=floor, noise=noise)

    def reset_model(self) -> dict[str, np.ndarray]:
        pose = sample_free_poses(self._free, self._grid, 1, self.np_random)[0]
        self.twin.reset(pose=tuple(float(v) for v in pose))
        self.perception.reset()
        if self.reaction is not None:
            self.reaction.reset()
        self._sense()
        return self._get_obs()

    def _actuate(self, command: np.ndarray) -> None:
        if self.reaction is not None:
            command = self.reaction.command(command, yaw=float(self.twin.base_pose()[2]))
        self.twin.step(command)
        self._sense()
        if self.reaction is not None:
            self.reaction.after_step(self.twin, self._percept, self._reading)

    def _sense(self) -> None:
        """The step's F/T, IMU and laser readings (their noise draws here), and the force the
        collision threshold sees (the estimator advances here, once per step)."""
        self._reading = self.twin.read()
        self._percept = self.perception.read(self._reading)
        twin = self.twin
        self._scan = laser_scan(
            twin.model,
            twin.data,
            twin.ids.laser_site,
            self._dirs,
            sigma=C.LASER_SIGMA,
            rng=twin.rng,
        )

    def _get_obs(self) -> dict[str, np.ndarray]:
        twin = self.twin
        return {
            "laser": self._scan.astype(np.float64),
            "pose": twin.base_pose(),
            "ft": np.clip(self._reading.ft, -BIG * 10, BIG * 10),
            "imu": np.clip(
                np.concatenate([self._reading.imu_acc, self._reading.imu_gyro]), -BIG, BIG
            ),
        }

    def _get_rew(self, action: np.ndarray) -> tuple[float, dict[str, float]]:
        return 0.0, {}

    def _perceived(self) -> bool:
        return self._percept.crossed

    def _perceived_impact_world(self) -> tuple[bool, np.ndarray]:
        """Whether the percept has an impact point, and the point in the world (zeros if not,
        as ``impact_point``: Gymnasium's determinism check compares infos without NaN)."""
        point = self._percept.impact_point
        if not np.isfinite(point).all():
            return False, np.zeros(3)
        origin, rotation = self.twin.sensor_frame()
        return True, origin + rotation @ point

    def _terminated(self) -> bool:
        if self.reaction is not None:
            return self.reaction.stopped
        return self._perceived()

    def _get_info(self) -> dict[str, Any]:
        touching, point = self._contact(self.twin.data)
        has_impact, perceived_point = self._perceived_impact_world()
        return {
            "contact": bool(touching),
            "impact_point": point if point is not None else np.zeros(2),
            "pose": self.twin.base_pose(),
            "perceived": self._perceived(),
            "perceived_force": self._percept.wrench[:3].copy(),
            "p_push": self._percept.p_push,
            "perceived_impact_point": perceived_point,
            "perceived_impact_valid": has_impact,
            **(self.reaction.info() if self.reaction is not None else {}),
        }

    def _get_reset_info(self) -> dict[str, Any]:
        return self._get_info()
