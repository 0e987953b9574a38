"""The person guidance scenario of thesis Sec. 2.4.4: a lobby, a waiting pose, two goals and a
follower.

**Layout** (world frame, metres): a lobby [-8, 8] x [-4, 4] with 2.5 m walls. The robot waits at
WAIT_POSE facing the upper wall, its camera pointing "to the back of the robot" into the lobby
(Sec. 2.4.4). Pedestrians are guided to the stairs at the lobby's left end, people with mobility
aids to the elevator at its right end. The area of interest is 3 m in front of the camera within
+-20 deg of its axis; the waiting area the thesis marked with tape lies 1.5 to 3 m in front of it.

**The follower** (:class:`Follower`) is one person of the five classes
(:mod:`canny_twin.scenes.mobility_aids`): they walk from the lobby's far side to a point of the
waiting area (their approach distance, drawn in 1.5-3 m), stand still there, and once the robot
has left the waiting pose follow it at that distance ("we asked the test subjects to keep a
distance to the robot roughly as indicated by the tape"), at most at their preferred speed, and
now and then stop for a while (the thesis: "many of the test subjects ... also stopped to test
the robot behavior").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from canny_twin.robot import camera as K
from canny_twin.robot.model import Box
from canny_twin.scenes import mobility_aids as MA
from canny_twin.scenes.navigation import wrap_angle

LOBBY_X = (-8.0, 8.0)
LOBBY_Y = (-4.0, 4.0)
WALL_HEIGHT = 2.5
WALL_THICKNESS = 0.1
WAIT_POSE = (0.0, 3.2, math.pi / 2)  # facing the upper wall; the rear camera looks along -y
GOALS = {"stairs": np.array([-7.0, -2.5]), "elevator": np.array([7.0, -2.5])}
AREA_RANGE = 3.0  # m in front of the camera (Sec. 2.4.4)
AREA_HALF_ANGLE = math.radians(20.0)
WAITING_AREA = (1.5, 3.0)  # m in front of the camera, marked with tape
START_Y = -3.5  # followers enter at the lobby's far side
LEAVE_DISTANCE = 0.3  # m the robot moves off its waiting pose before the follower follows
STOP_RATE = 0.05  # 1/s: how often a follower stops to test the robot
STOP_SECONDS = 2.0
FOLLOW_GAIN = 1.0  # 1/s: approach speed per metre to the waiting point (slowing to a stop)
#: A follower walks at their preferred speed while farther than their distance plus this band,
#: m, and slows linearly to a stop within it (people keep their own pace, not a servo's).
FOLLOW_BAND = 0.3


def goal_for(cls: str) -> str:
    """Sec. 2.4.4: pedestrians to the stairs, people with mobility aids to the elevator."""
    if cls not in MA.CLASSES:
        raise ValueError(f"class must be one of {MA.CLASSES}, got {cls!r}")
    return "stairs" if cls == "pedestrian" else "elevator"


def walls() -> tuple[Box, ...]:
    (x0, x1), (y0, y1), t, h = LOBBY_X, LOBBY_Y, WALL_THICKNESS, WALL_HEIGHT
    w, d = (x1 - x0) / 2, (y1 - y0) / 2
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    rgba = (0.85, 0.84, 0.8, 1.0)
    return (
        Box("lobby_wall_n", (cx, y1 + t / 2, h / 2), (w + t, t / 2, h / 2), rgba=rgba),
        Box("lobby_wall_s", (cx, y0 - t / 2, h / 2), (w + t, t / 2, h / 2), rgba=rgba),
        Box("lobby_wall_w", (x0 - t / 2, cy, h / 2), (t / 2, d, h / 2), rgba=rgba),
        Box("lobby_wall_e", (x1 + t / 2, cy, h / 2), (t / 2, d, h / 2), rgba=rgba),
    )


def camera_position(pose) -> np.ndarray:
    """The rear camera's ground position for a robot pose (x, y, yaw)."""
    return K.lens_xy(*pose, facing="rear")


def seen_from_rear_camera(person_xy, pose) -> tuple[float, float]:
    """(distance, bearing) of a person from the rear camera: metres on the ground, radians off
    its optical axis (counter-clockwise positive, in [-pi, pi))."""
    rel = np.asarray(person_xy, float) - camera_position(pose)
    bearing = wrap_angle(math.atan2(rel[1], rel[0]) - (pose[2] + math.pi))
    return float(np.hypot(*rel)), bearing


def in_area_of_interest(person_xy, pose) -> bool:
    """Whether a person stands in the area of interest of the rear camera (3 m, +-20 deg)."""
    dist, bearing = seen_from_rear_camera(person_xy, pose)
    return dist <= AREA_RANGE and abs(bearing) <= AREA_HALF_ANGLE


@dataclass
class Follower:
    """One follower's plan and state (see the module docstring); ``rng`` draws their stops."""

    person: MA.MobilityPerson
    approach: float  # m in front of the camera where they wait
    offset: float  # m sideways of the camera axis
    state: MA.PersonState
    phase: str = "approach"  # approach -> wait -> follow
    stop_left: float = 0.0

    @classmethod
    def draw(cls, rng: np.random.Generator, person: MA.MobilityPerson) -> Follower:
        start = np.array([float(rng.uniform(-3.0, 3.0)), START_Y])
        return cls(person, float(rng.uniform(*WAITING_AREA)), float(rng.uniform(-0.3, 0.3)),
                   MA.PersonState(xy=start, heading=math.pi / 2))  # fmt: skip

    def wait_point(self) -> np.ndarray:
        cam = camera_position(WAIT_POSE)
        return cam + np.array([self.offset, -self.approach])

    def step(self, dt: float, robot_pose, rng: np.random.Generator) -> None:
        """Move ``dt`` seconds: approach, wait, or follow the robot at the approach distance."""
        s, p = self.state, self.person
        if self.phase == "approach":
            target = self.wait_point()
            rel = target - s.xy
            dist = float(np.hypot(*rel))
            if dist < 0.05:
                self.phase, s.speed = "wait", 0.0
                s.heading = math.pi / 2
            else:
                s.heading = math.atan2(rel[1], rel[0])
                s.speed = min(p.speed, FOLLOW_GAIN * dist + 0.1)
        if self.phase == "wait":
            s.speed = 0.0
            moved = np.hypot(robot_pose[0] - WAIT_POSE[0], robot_pose[1] - WAIT_POSE[1])
            if moved > LEAVE_DISTANCE:
                self.phase = "follow"
        if self.phase == "follow":
            if self.stop_left > 0.0:
                self.stop_left -= dt
                s.speed = 0.0
            elif rng.random() < STOP_RATE * dt:
                self.stop_left, s.speed = STOP_SECONDS, 0.0
            else:
                rel = np.asarray(robot_pose[:2]) - s.xy
                dist = float(np.hypot(*rel))
                s.heading = math.atan2(rel[1], rel[0])
                s.speed = p.speed * float(np.clip((dist - self.approach) / FOLLOW_BAND, 0.0, 1.0))
        s.advance(p, dt)
