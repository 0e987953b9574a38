"""People who walk the study's hallway (issue 17 item 4; thesis Sec. 5.5.5 and 5.6: "reasoning
about the proximity to people with respect to time").

A :class:`Walk` is a straight walk at a constant speed that starts at a given time; a walker
slows down and waits while the robot stands in their lane ahead of them (:func:`lane_speed`), so
their actual position depends on the robot: what a walker does is integrated step by step by
:class:`~canny_twin.scenes.people.Person` (``person.walk``). The three kinds of the issue:

* ``"oncoming"``: walks the hallway towards the robot (+x), off the centre line;
* ``"crossing"``: crosses the hallway (+y or -y) in front of the robot;
* ``"overtaking"``: walks in the robot's direction (-x), starting behind it, faster than it.

:func:`sample_walk` draws one of a kind so that the walker meets a robot that drives the
study's straight start-goal line at the path follower's 0.4 m/s (timing and offsets jittered):
that is where the person's preference is violated and where they push.

Walking speeds are drawn from 0.9-1.3 m/s: the comfortable gait speed of adults is about
1.3-1.5 m/s outdoors (Bohannon 1997, Age and Ageing 26(1): 15-19, 1.27-1.46 m/s by age and sex);
people walk slower in a narrow indoor hallway and next to a robot, so the range is set a little
lower. That is an assumption, stated here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from canny_twin.scenes import hallway

WALK_KINDS = ("oncoming", "crossing", "overtaking")
#: Walking speed range, m/s (module docstring).
WALK_SPEED = (0.9, 1.3)
#: The robot's nominal speed the walks are timed against, m/s (scenes.navigation.NAV_SPEED).
TIMING_SPEED = 0.4
#: A walker keeps their pace unless the robot's centre lies within this half-width of their lane
#: and ahead of them: then they slow from SLOW_AHEAD to a stop at STOP_AHEAD (centre to centre)
#: and step aside, m. Walkers do not give way to the robot before that: the torso's 0.17 m and
#: the shell's 0.3 m plus a short step.
LANE_HALF_WIDTH = 0.5
SLOW_AHEAD = 0.9
STOP_AHEAD = 0.6
#: Sideways offset of the oncoming and overtaking walks from the robot's straight line, m: from
#: straight at it (the walker slows in front of the robot and pushes it out of their lane) to
#: just beside it (closer than most participants like, preferred 0.60-0.95 m).
BESIDE_OFFSET = (0.0, 0.7)
#: How fast a walker steps aside around a robot in their lane, m/s (a slow side step), and the
#: robot speed across their lane from which they step behind it instead of away from it, m/s.
SIDESTEP_SPEED = 0.4
SIDESTEP_MIN_ROBOT_SPEED = 0.1
#: How far from a wall face walkers keep, m.
WALL_CLEARANCE = 0.35


@dataclass(frozen=True)
class Walk:
    """A straight walk: from ``start_xy`` along ``heading`` at ``speed`` for ``length_m``,
    starting ``start_s`` after the run begins (standing at the start before, at the end after)."""

    kind: str
    start_xy: tuple[float, float]
    heading: float
    speed: float
    start_s: float
    length_m: float

    def __post_init__(self) -> None:
        if self.kind not in WALK_KINDS:
            raise ValueError(f"unknown walk kind {self.kind!r}; use one of {WALK_KINDS}")
        for name in ("heading", "speed", "start_s", "length_m"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"walk {name} must be finite, got {value}")
        if self.speed <= 0.0 or self.length_m < 0.0 or self.start_s < 0.0:
            raise ValueError("a walk needs speed > 0, length_m >= 0 and start_s >= 0")

    @property
    def direction(self) -> np.ndarray:
        return np.array([math.cos(self.heading), math.sin(self.heading)])

    @property
    def velocity(self) -> np.ndarray:
        """The walking velocity while walking, m/s (2,)."""
        return self.speed * self.direction

    def position(self, walked_m: float) -> np.ndarray:
        """Where the walker is after ``walked_m`` along the walk (clamped to its length)."""
        s = min(max(float(walked_m), 0.0), self.length_m)
        return np.asarray(self.start_xy, float) + s * self.direction


def lane_step(
    walk: Walk,
    walker_xy: np.ndarray,
    robot_xy: np.ndarray,
    robot_velocity: np.ndarray | None = None,
) -> tuple[float, float]:
    """The walker's speed along their walk and sideways (+ to their left), m/s, while the robot
    is where it is: full speed on unless the robot stands in their lane ahead
    (:data:`LANE_HALF_WIDTH`, up to SLOW_AHEAD), then slowing linearly to a stop at STOP_AHEAD
    and stepping aside at SIDESTEP_SPEED (the caller keeps them off the walls): behind a robot
    that moves across their lane (faster than :data:`SIDESTEP_MIN_ROBOT_SPEED`), as one passes
    behind someone, else away from it."""
    rel = np.asarray(robot_xy, float) - np.asarray(walker_xy, float)
    d = walk.direction
    ahead = float(rel @ d)
    lateral = float(d[0] * rel[1] - d[1] * rel[0])  # the robot's offset to the walker's left
    if ahead <= 0.0 or ahead >= SLOW_AHEAD or abs(lateral) >= LANE_HALF_WIDTH:
        return walk.speed, 0.0
    slow = min(max((ahead - STOP_AHEAD) / (SLOW_AHEAD - STOP_AHEAD), 0.0), 1.0)
    v = np.zeros(2) if robot_velocity is None else np.asarray(robot_velocity, float)
    across = float(d[0] * v[1] - d[1] * v[0])  # the robot's velocity to the walker's left
    if abs(across) > SIDESTEP_MIN_ROBOT_SPEED:
        return walk.speed * slow, (-SIDESTEP_SPEED if across > 0.0 else SIDESTEP_SPEED)
    return walk.speed * slow, (-SIDESTEP_SPEED if lateral >= 0.0 else SIDESTEP_SPEED)


def sample_walk(
    kind: str, rng: np.random.Generator, *, lay: hallway.HallwayLayout | None = None
) -> Walk:
    """A walk of ``kind`` timed to meet a robot driving the layout's straight start-goal line at
    :data:`TIMING_SPEED` (the module docstring); offsets and timing jittered from ``rng``."""
    lay = lay or hallway.HallwayLayout()
    start, goal = lay.start_xy, lay.goal_xy
    y_c = float(start[1])
    y_lo, y_hi = lay.wall_y[0] + WALL_CLEARANCE, lay.wall_y[1] - WALL_CLEARANCE
    x_lo, x_hi = lay.wall_x[0] + WALL_CLEARANCE, lay.wall_x[1] - WALL_CLEARANCE
    speed = float(rng.uniform(*WALK_SPEED))
    side = float(rng.choice((-1.0, 1.0)))
    if kind == "oncoming":  # from the goal's end towards the robot, off the centre line
        y = y_c + side * float(rng.uniform(*BESIDE_OFFSET))
        x0 = float(goal[0]) + float(rng.uniform(-0.3, 0.3))
        return Walk(kind, (x0, y), 0.0, speed, float(rng.uniform(0.0, 1.5)), x_hi - x0)
    if kind == "crossing":  # across the hallway where the nominal robot will be
        x_c = float(rng.uniform(-2.5, -0.5))
        y0 = y_lo if side > 0 else y_hi
        robot_at = (float(start[0]) - x_c) / TIMING_SPEED  # when the robot reaches x_c
        start_s = robot_at - abs(y_c - y0) / speed + float(rng.uniform(-1.0, 1.0))
        return Walk(kind, (x_c, y0), side * math.pi / 2, speed, max(start_s, 0.0), y_hi - y_lo)
    if kind == "overtaking":  # from behind the robot, along its direction, faster
        y = y_c + side * float(rng.uniform(*BESIDE_OFFSET))
        x0 = min(float(start[0]) + float(rng.uniform(0.9, 1.2)), x_hi)
        return Walk(kind, (x0, y), math.pi, speed, float(rng.uniform(0.5, 2.0)), x0 - x_lo)
    raise ValueError(f"unknown walk kind {kind!r}; use one of {WALK_KINDS}")


def predict_positions(
    walker_xy: np.ndarray,
    velocity: np.ndarray,
    times: np.ndarray,
    *,
    bounds: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Constant-velocity prediction of a walker seen at ``walker_xy`` moving with ``velocity``:
    positions at ``times`` (s from now), shape (T, 2); with ``bounds`` (lower and upper world
    corners) the walker stops there, as walks end before a wall."""
    out = np.asarray(walker_xy, float) + np.outer(np.asarray(times, float), velocity)
    if bounds is not None:
        out = np.clip(out, bounds[0], bounds[1])
    return out
