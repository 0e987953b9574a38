"""Scripted drivers of the twist action: the motion types the false-alarm study, the soak test and
the contact-type generator drive every environment with.

A policy is made per episode, ``make_policy(name, high, rng)``, and called with the step index:
``policy(k) -> (3,) float64`` action (vx, vy, omega). ``high`` is the action box' upper bound
(``env.action_space.high``); the draws come from ``rng`` only, so an episode repeats from its seed.

Motion types (the thesis' teleoperation range is |v| <= 0.75 m/s, |omega| <= 1.5 rad/s):

- ``forward``: straight ahead at 0.4 m/s, the drive runs of the collision dataset (Sec. 4.4.1).
- ``turning``: 0.4 m/s ahead on arcs of +-0.75 rad/s, the sign redrawn every 2 s.
- ``spinning``: turning on the spot at the action box' largest yaw rate, either sense.
- ``braking``: 1 s at 0.75 m/s in a random direction, then a stop command for 1 s, repeated.
- ``uniform``: a uniform action from the box at every step.
- ``corners``: a random corner of the box at every step (the most violent in-range input).
- ``sign_flip``: (0.75, +-0.75, 1.5) with vy's sign flipped every 50 steps (the tipping case
  of issue 14).
- ``huge``: actions of magnitude up to 1e6 with random signs (far outside the box: the env
  clips them).

:class:`HallwayFollower` drives ``CannyPush-v0`` as the study's robot does: the path follower's
v_n on the straight line from where the episode starts to the goal (Sec. 5.5.3).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

Policy = Callable[[int], np.ndarray]

FORWARD_SPEED = 0.4  # m/s, CollisionConfig.drive_speed
TURN_RATE = 0.75  # rad/s
TURN_HOLD_STEPS = 100  # 2 s at 50 Hz
BRAKE_STEPS = 50  # 1 s driving, 1 s braking
SIGN_FLIP = (0.75, 0.75, 1.5)
SIGN_FLIP_STEPS = 50
HUGE = 1e6

POLICIES = ("forward", "turning", "spinning", "braking", "uniform", "corners", "sign_flip", "huge")


def make_policy(name: str, high: np.ndarray, rng: np.random.Generator) -> Policy:
    """The policy ``name`` (one of :data:`POLICIES`) for one episode, drawing from ``rng``."""
    high = np.asarray(high, dtype=np.float64)
    if name == "forward":
        return lambda k: np.array([FORWARD_SPEED, 0.0, 0.0])
    if name == "turning":
        signs = rng.choice([-1.0, 1.0], size=1 << 12)
        return lambda k: np.array([FORWARD_SPEED, 0.0, TURN_RATE * signs[k // TURN_HOLD_STEPS]])
    if name == "spinning":
        w = float(high[2]) * float(rng.choice([-1.0, 1.0]))
        return lambda k: np.array([0.0, 0.0, w])
    if name == "braking":
        headings = rng.uniform(-math.pi, math.pi, size=1 << 12)

        def braking(k: int) -> np.ndarray:
            if (k // BRAKE_STEPS) % 2:
                return np.zeros(3)
            h = headings[k // (2 * BRAKE_STEPS)]
            return np.array([0.75 * math.cos(h), 0.75 * math.sin(h), 0.0])

        return braking
    if name == "uniform":
        return lambda k: rng.uniform(-high, high)
    if name == "corners":
        return lambda k: high * rng.choice([-1.0, 1.0], size=3)
    if name == "sign_flip":
        vx, vy, w = SIGN_FLIP
        return lambda k: np.array([vx, vy if (k // SIGN_FLIP_STEPS) % 2 == 0 else -vy, w])
    if name == "huge":
        return lambda k: HUGE * rng.uniform(-1.0, 1.0, size=3)
    raise ValueError(f"unknown policy {name!r}; choose from {POLICIES}")


class HallwayFollower:
    """The study's v_n as ``CannyPush-v0``'s action (Sec. 5.5.3): the path follower on the
    straight line from ``start_xy`` to ``goal_xy`` (the reset info's ``robot_xy`` and
    ``goal_xy``), holding the robot's heading; called with the base pose (x, y, yaw), it returns
    the body twist clipped to ``high``."""

    def __init__(self, start_xy: np.ndarray, goal_xy: np.ndarray, high: np.ndarray) -> None:
        from canny_twin.scenes.navigation import PathFollower

        self.follower = PathFollower(np.stack([start_xy, goal_xy]).astype(float))
        self.high = np.asarray(high, dtype=np.float64)

    def __call__(self, pose: np.ndarray) -> np.ndarray:
        from canny_twin.scenes.navigation import navigation_twist
        from canny_twin.scenes.passing import ROBOT_YAW

        v = self.follower.velocity(np.asarray(pose[:2], float))
        action = navigation_twist(v, yaw=float(pose[2]), yaw_ref=ROBOT_YAW)
        return np.clip(action, -self.high, self.high)
