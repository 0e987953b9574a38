"""``CannyGuide-v0``: chapter 2's person guidance task (thesis Sec. 2.4.4).

Canny waits in a lobby facing a wall, its Kinect pointing backwards; a person of one of the
five mobility-aids classes walks up to the waiting area and then follows the robot
(:mod:`canny_twin.scenes.guidance`). The task: take pedestrians to the stairs and people with
mobility aids to the elevator, keeping the follower in view and at their pace. What the robot
knows of the follower comes from its camera only: the observation is the camera image and the
odometry. The thesis' solution -- detector, EKF + HMM tracker, Eq. 2.22's turn towards the
follower and Eq. 2.23's speed -- is a policy on top of it (a study, since environments import no
learner); the ground truth (class, position, whether the follower is in view) is in ``info``.

## Action Space
The base class' body twist (vx, vy, omega), limited to 0.5 m/s (Sec. 2.4.4: 0 <= v <= 0.5 m/s).

## Observation
``Dict(odometry=Box(7,), camera=Box(0, 255, (H, W, 3), uint8))``: odometry (x, y, cos yaw,
sin yaw, vx, vy, omega) in the world frame of the waiting pose, and the rear Kinect's colour
image (``camera_size``, default 480 x 270, the Kinect's field of view at half its 960 x 540),
rendered at the camera's 15 frames/s and held between frames as a 50 Hz reader of a 15 Hz stream
sees it. ``camera_size=None`` leaves the image out (``Box(7,)`` then).

## Rewards
``reward_progress`` (w_progress per metre closer to the follower's correct goal),
``reward_follower`` (-w_lost per second the follower is out of view or farther than
LOST_DISTANCE), ``reward_goal`` (+goal_reward at the correct goal with the follower within
LOST_DISTANCE, -goal_reward at the wrong one).

## Episode End
At either goal (within ``goal_tolerance``); truncated after 3,000 steps (60 s).

## Arguments
``follower_class`` (one of the five classes, or None: drawn per episode), ``camera_size``
((width, height) or None), ``weights`` (w_progress, w_lost), ``goal_reward``, ``goal_tolerance``;
the base class' ``floor``, ``noise``, ``render_mode``, ``width``, ``height``, ``camera_name``.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces

from canny_twin.envs.base import CannyEnv
from canny_twin.robot import camera as K
from canny_twin.robot.model import build_spec
from canny_twin.robot.twin import CannyTwin
from canny_twin.scenes import guidance as G
from canny_twin.scenes import mobility_aids as MA

MAX_SPEED = 0.5  # m/s, Sec. 2.4.4's limit of the guidance velocity
LOST_DISTANCE = 4.0  # m: farther than this the follower counts as left behind
OBS_BOUND = 100.0


def progress_reward(previous_m: float, now_m: float, weight: float) -> float:
    return weight * (previous_m - now_m)


def follower_reward(lost: bool, dt: float, weight: float) -> float:
    return -weight * dt if lost else 0.0


def goal_reward(goal: str | None, correct: str, follower_near: bool, reward: float) -> float:
    if goal is None:
        return 0.0
    return reward if (goal == correct and follower_near) else -reward


class CannyGuideEnv(CannyEnv[dict]):
    __doc__ = __doc__

    def __init__(
        self,
        *,
        follower_class: str | None = None,
        camera_size: tuple[int, int] | None = (480, 270),
        weights: tuple[float, float] = (1.0, 1.0),
        goal_reward: float = 10.0,
        goal_tolerance: float = 0.5,
        floor: str = "vinyl",
        noise=None,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
        camera_name: str | None = "overhead",
    ) -> None:
        if follower_class is not None and follower_class not in MA.CLASSES:
            raise ValueError(f"follower_class must be None or one of {MA.CLASSES}")
        if camera_size is not None:
            w, h = (int(v) for v in camera_size)
            if not (16 <= w <= 1920 and 9 <= h <= 1080):
                raise ValueError(f"camera_size must be (16-1920, 9-1080), got {camera_size}")
            self.camera_size: tuple[int, int] | None = (w, h)
        else:
            self.camera_size = None
        if len(weights) != 2 or not all(math.isfinite(v) and v >= 0 for v in weights):
            raise ValueError(f"weights must be two finite numbers >= 0, got {weights!r}")
        self.follower_class = follower_class
        self.weights = tuple(float(v) for v in weights)
        self.goal_reward = float(goal_reward)
        self.goal_tolerance = float(goal_tolerance)
        # One person per class is compiled in (kinematic mocap bodies); the episode's follower
        # is placed in the lobby, the others wait far below the floor.
        self._rng_people = np.random.default_rng(0)
        self.people = [MA.random_person(self._rng_people, c) for c in MA.CLASSES]
        odometry = spaces.Box(-OBS_BOUND, OBS_BOUND, (7,), np.float32)
        if self.camera_size is None:
            obs_space: spaces.Space = odometry
        else:
            w, h = self.camera_size
            obs_space = spaces.Dict(
                {"odometry": odometry, "camera": spaces.Box(0, 255, (h, w, 3), np.uint8)}
            )
        super().__init__(floor=floor, noise=noise, max_lin_vel=MAX_SPEED,
                         observation_space=obs_space, render_mode=render_mode, width=width,
                         height=height, camera_name=camera_name)  # fmt: skip
        self._camera: K.RGBDCamera | None = None
        self._frame: np.ndarray | None = None

    # --- scene --------------------------------------------------------------------------------
    def _make_twin(self, *, floor, obstacles, noise) -> CannyTwin:
        spec = build_spec(floor=floor, obstacles=G.walls())
        for k, person in enumerate(self.people):
            MA.add_mobility_person(spec, k, person)
        intr = K.Intrinsics.kinect(*self.camera_size) if self.camera_size else None
        K.add_camera(spec, facing="rear", intr=intr)
        model = spec.compile()
        model.light_castshadow[:] = 0  # software rendering: shadows triple the time
        model.mat_reflectance[:] = 0.0
        self.crowd = MA.MobilityPeople(model, self.people)
        return CannyTwin(model=model, floor=floor, noise=noise)

    def _place_people(self) -> None:
        """The follower where they are; the other classes' people out of sight (every step:
        only the follower's pose is computed)."""
        states = [self.follower.state if k == self._index else None
                  for k in range(len(self.people))]  # fmt: skip
        self.crowd.apply(self.twin.data, states)

    # --- stepping -------------------------------------------------------------------------------
    def _actuate(self, command: np.ndarray) -> None:
        self.follower.step(self.dt, self.twin.base_pose(), self.np_random)
        self._place_people()
        self.twin.step(command)
        self._t += self.dt
        self._update_status()

    def _update_status(self) -> None:
        pose = self.twin.base_pose()
        xy = pose[:2]
        self._prev_dist = self._dist
        self._dist = float(np.linalg.norm(G.GOALS[self._correct] - xy))
        person = self.follower.state.xy
        self._follower_dist = float(np.linalg.norm(person - xy))
        self._in_view = self._visible(person, pose)
        self._reached = None
        for name, goal in G.GOALS.items():
            if np.linalg.norm(goal - xy) <= self.goal_tolerance:
                self._reached = name

    @staticmethod
    def _visible(person_xy, pose) -> bool:
        """Whether the follower is inside the rear camera's horizontal field within 8 m."""
        dist, bearing = G.seen_from_rear_camera(person_xy, pose)
        return abs(bearing) <= math.radians(K.COLOR_HFOV_DEG) / 2 and dist <= K.MAX_DEPTH

    def _get_obs(self):
        pose = self.twin.base_pose()
        odo = np.concatenate([pose[:2], (math.cos(pose[2]), math.sin(pose[2])),
                              self.twin.base_twist()]).clip(-OBS_BOUND, OBS_BOUND)  # fmt: skip
        odo = odo.astype(np.float32)
        if self.camera_size is None:
            return odo
        frame_index = math.floor(self._t * K.FPS + 1e-9)
        if self._frame is None or frame_index != self._frame_index:
            if self._camera is None:
                self._camera = K.RGBDCamera(self.twin.model, intr=K.Intrinsics.kinect(
                    *self.camera_size))  # fmt: skip
            self._frame = self._camera.render_rgb(self.twin.data)
            self._frame_index = frame_index
        return {"odometry": odo, "camera": self._frame.copy()}

    def _get_rew(self, action: np.ndarray) -> tuple[float, dict[str, float]]:
        w_prog, w_lost = self.weights
        lost = (not self._in_view) or self._follower_dist > LOST_DISTANCE
        terms = {
            "reward_progress": progress_reward(self._prev_dist, self._dist, w_prog),
            "reward_follower": follower_reward(
                lost and self.follower.phase == "follow", self.dt, w_lost
            ),  # fmt: skip
            "reward_goal": goal_reward(
                self._reached, self._correct, self._follower_dist <= LOST_DISTANCE, self.goal_reward
            ),  # fmt: skip
        }
        return sum(terms.values()), terms

    def _terminated(self) -> bool:
        return self._reached is not None

    def _get_info(self) -> dict[str, Any]:
        return {
            "follower_class": self.follower.person.cls,
            "follower_xy": self.follower.state.xy.copy(),
            "follower_speed": float(self.follower.state.speed),
            "follower_phase": self.follower.phase,
            "follower_distance": self._follower_dist,
            "follower_in_view": self._in_view,
            "follower_in_area_of_interest": G.in_area_of_interest(
                self.follower.state.xy, self.twin.base_pose()
            ),  # fmt: skip
            "correct_goal": self._correct,
            "reached_goal": self._reached,
            "distance_to_goal": self._dist,
            "is_success": self._reached == self._correct and self._follower_dist <= LOST_DISTANCE,
        }

    def reset_model(self):
        cls = self.follower_class
        if cls is None:
            cls = MA.CLASSES[int(self.np_random.integers(len(MA.CLASSES)))]
        self._index = MA.CLASSES.index(cls)
        self.follower = G.Follower.draw(self.np_random, self.people[self._index])
        self._correct = G.goal_for(cls)
        self.twin.reset(pose=G.WAIT_POSE)
        self._place_people()
        mujoco.mj_forward(self.twin.model, self.twin.data)
        self._t = 0.0
        self._frame = None
        self._frame_index = -1
        self._dist = float(np.linalg.norm(G.GOALS[self._correct] - np.array(G.WAIT_POSE[:2])))
        self._update_status()
        return self._get_obs()

    def _get_reset_info(self) -> dict[str, Any]:
        info = self._get_info()
        info["goals"] = {k: v.copy() for k, v in G.GOALS.items()}
        info["wait_pose"] = G.WAIT_POSE
        return info

    def close(self) -> None:
        if self._camera is not None:
            self._camera.close()
            self._camera = None
        super().close()

    def __getstate__(self):
        state = super().__getstate__()
        state["_camera"] = None
        return state
