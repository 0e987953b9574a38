"""Omnidirectional path following with force feedback, thesis Sec. 5.4.1 and 5.5.3.

The robot follows its navigation path with the velocity v_n: a constant 0.4 m/s along the path
and a sideways velocity proportional to the distance to the path, limited to 0.2 m/s (the
``omni_path_follower`` settings of the study). The user's push is turned into the control
velocity v_c = k F (Eq. 5.7) from the planar interaction force F, and the robot executes
v_r = v_n + v_c (Eq. 5.6). Velocities are planned in the world plane and sent to the twin as a
body twist; the heading is held by a proportional yaw controller.

The interaction force comes from a selectable source (:func:`force_source`):

* ``"contact"``: ground truth, the sum of the people's hand contact forces on the shell, passed
  through the same first-order low-pass as the F/T path (:class:`ContactForceFilter`; no dead
  band, nothing to compensate). Unfiltered, the constraint force of a rigid hand meeting the
  shell holds one-step impulses of 60-200 N; with k = 0.03 s/kg each asks for several m/s, the
  base (limited to 0.75 m/s) is thrown off the hand, the contact chatters, the push stalls the
  robot in front of the person and the repeated shoves tip the 1.3 m tall robot over. The real
  robot never sees such impulses: its mount elasticity and its filter low-pass them;
* ``"tdnn"``: the robot's contact perception (:class:`~canny_twin.robot.perception.
  ContactPerception`, the shipped perception TDNN): its external-force estimate in the sensor
  frame, rotated into the world plane, while the TDNN reports a push (p above
  ``perception.PUSH_PROBABILITY``), zero otherwise. The TDNN removes the shell's inertia and
  rocking itself, so there is no low-pass and no dead band to tune; the gate keeps its estimate
  of a base that yields and brakes between pushes out of v_c = k F (ungated, that loop ran away);
* ``"ft"``: the F/T reading, rotated into the world plane, with the shell's inertial force
  compensated from the IMU, low-passed and with a dead band (:class:`FtForceFilter`);
* a :class:`~canny_twin.robot.perception.ContactPerception` on another estimator (e.g. a TDNN
  runtime trained another way): used as ``"tdnn"`` uses the shipped one, gate and all;
* any object with ``update(ft, imu) -> (wrench, p)`` (a force filter of ``canny_twin.learners``:
  the external wrench in the sensor frame and the impact point), or a callable returning the
  planar world force directly.

The named sources but ``"ft"``, a perception and a force filter estimate the external force
alone, so :class:`ForceFeedback` adds what the F/T reading holds besides it and push following
depends on: the weight of a leaning shell (:func:`~canny_twin.robot.sensors.lean_force`), which
drives a base a hand has tipped back under its shell (``ForceFeedback.lean``). A callable's
force is taken as it is: the callable knows what it holds (the hand presses' recorder,
``data.hand_presses``, runs the F/T path, whose reading holds the lean already).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from canny_twin.robot import constants as C
from canny_twin.robot.kinematics import world_to_body
from canny_twin.robot.perception import ContactPerception
from canny_twin.robot.sensors import ExternalForceEstimator, lean_force

NAV_SPEED = 0.4  # m/s along the path (Sec. 5.5.3)
MAX_LATERAL = 0.2  # m/s, |v_n,y| limit (Sec. 5.5.3)
LATERAL_GAIN = 1.0  # 1/s: sideways velocity per metre off the path (assumption)
FORCE_GAIN = 0.03  # k of Eq. 5.7, s/kg: a 20 N push gives 0.6 m/s (assumption)
DEADBAND_N = 3.0  # N: the F/T path's dead band (a 1.75 deg lean of the shell reads about this)
YAW_GAIN = 2.0  # 1/s, heading hold
GOAL_TOLERANCE = 0.1  # m


def wrap_angle(angle: float) -> float:
    """``angle`` in [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@dataclass
class PathFollower:
    """v_n of Sec. 5.5.3 for a polyline path (N, 2) in world metres.

    ``velocity(xy)`` returns the world-frame navigation velocity: ``speed`` along the local path
    tangent plus ``clip(-lateral_gain * e, +-max_lateral)`` across it, e the signed distance to
    the path. Progress along the path is monotonic (the nearest segment is searched from the last
    one onwards), so a pushed robot never jumps back along its path.
    """

    path: np.ndarray
    speed: float = NAV_SPEED
    max_lateral: float = MAX_LATERAL
    lateral_gain: float = LATERAL_GAIN
    goal_tolerance: float = GOAL_TOLERANCE

    def __post_init__(self) -> None:
        path = np.asarray(self.path, dtype=float)
        if path.ndim != 2 or path.shape[1] != 2 or len(path) < 2:
            raise ValueError(f"path must be (N >= 2, 2) world points, got shape {path.shape}")
        keep = np.r_[True, np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-9]
        self.path = path[keep]
        if len(self.path) < 2:
            raise ValueError("path must have two distinct points")
        seg = np.diff(self.path, axis=0)
        self._len = np.linalg.norm(seg, axis=1)
        self._tan = seg / self._len[:, None]
        self._segment = 0

    def reset(self) -> None:
        """Restart at the path's beginning."""
        self._segment = 0

    @property
    def goal(self) -> np.ndarray:
        return self.path[-1]

    @property
    def heading(self) -> float:
        """Direction (rad) of the path segment the robot is on (after the last ``error``)."""
        tan = self._tan[self._segment]
        return math.atan2(float(tan[1]), float(tan[0]))

    def at_goal(self, xy: np.ndarray) -> bool:
        """Whether ``xy`` is within the goal tolerance of the path's end."""
        return float(np.linalg.norm(np.asarray(xy) - self.path[-1])) <= self.goal_tolerance

    def error(self, xy: np.ndarray) -> tuple[int, float, float]:
        """(segment, fraction along it, signed lateral error; + is left of the path)."""
        xy = np.asarray(xy, dtype=float)
        lo = self._segment
        hi = min(len(self._len), lo + 40)  # look ahead about 2 m of 5 cm segments
        rel = xy - self.path[lo:hi]
        t = np.clip(np.einsum("ij,ij->i", rel, self._tan[lo:hi]) / self._len[lo:hi], 0.0, 1.0)
        foot = self.path[lo:hi] + (t * self._len[lo:hi])[:, None] * self._tan[lo:hi]
        k = int(np.argmin(np.linalg.norm(xy - foot, axis=1)))
        self._segment = lo + k
        tan = self._tan[self._segment]
        d = xy - foot[k]
        return self._segment, float(t[k]), float(tan[0] * d[1] - tan[1] * d[0])

    def velocity(self, xy: np.ndarray) -> np.ndarray:
        """World-frame v_n (2,) at ``xy``; zero at the goal."""
        if self.at_goal(xy):
            return np.zeros(2)
        seg, frac, lateral = self.error(xy)
        tan = self._tan[seg]
        normal = np.array([-tan[1], tan[0]])
        v_lat = min(max(-self.lateral_gain * lateral, -self.max_lateral), self.max_lateral)
        speed = self.speed
        if seg == len(self._len) - 1:  # last segment: do not overshoot the goal
            remaining = (1.0 - frac) * self._len[seg]
            speed = min(speed, max(remaining / 0.5, 0.05))
        return speed * tan + v_lat * normal


@dataclass
class PlanarLowpass:
    """First-order low-pass of a planar force at the control rate: the bandwidth the robot's
    force controller sees (``cutoff_hz``), shared by both force sources."""

    cutoff_hz: float = 2.0
    dt: float = 1.0 / C.CONTROL_HZ

    def __post_init__(self) -> None:
        self._state = np.zeros(2)
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * self.cutoff_hz * self.dt)

    def reset(self) -> None:
        self._state = np.zeros(2)

    def _smooth(self, planar: np.ndarray) -> np.ndarray:
        self._state += self._alpha * (planar - self._state)
        return self._state


def dead_band(force: np.ndarray, band_n: float) -> np.ndarray:
    """A planar force shrunk by ``band_n`` along itself, zero within it (continuous at the edge)."""
    force = np.asarray(force, dtype=float)
    mag = float(np.linalg.norm(force))
    if mag <= band_n:
        return np.zeros_like(force)
    return force * (1.0 - band_n / mag)


def lean_push(rotation: np.ndarray) -> np.ndarray:
    """The shell's lean (:func:`~canny_twin.robot.sensors.lean_force`) past the F/T path's dead
    band: what push following on an estimate of the external force adds to it (the F/T path's
    reading holds it), shared by :class:`ForceFeedback` and the reaction policy."""
    return dead_band(lean_force(rotation), DEADBAND_N)


@dataclass
class FtForceFilter(PlanarLowpass):
    """Planar interaction force from the F/T reading (the ``"ft"`` source).

    The tared reading (sensor frame) is rotated into the world plane; the shell's inertial force
    while the base accelerates (the reading shows about -m_shell a) is added back from the
    IMU's planar acceleration; a first-order low-pass (``cutoff_hz``) removes most of the 5 Hz
    mount rocking, and a dead band keeps the residue from steering the robot (Eq. 5.7 would
    otherwise turn every base acceleration into a velocity command).
    """

    deadband_n: float = DEADBAND_N
    shell_mass: float = C.SHELL_MASS

    def update_world(self, ft: np.ndarray, imu_acc: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """Filtered planar world force (2,) from one reading and the sensor's rotation."""
        force = rotation @ np.asarray(ft[:3], float)
        acc = rotation @ np.asarray(imu_acc, float)
        return dead_band(self._smooth(force[:2] + self.shell_mass * acc[:2]), self.deadband_n)


@dataclass
class ContactForceFilter(PlanarLowpass):
    """The ``"contact"`` source's first-order low-pass of the ground-truth planar force, with
    the F/T path's cutoff (the bandwidth the robot's force controller sees either way)."""

    def update(self, force_xy: np.ndarray) -> np.ndarray:
        """Filtered planar force (2,) after one ground-truth sample."""
        return self._smooth(np.asarray(force_xy, float)[:2]).copy()


ForceSource = str | Callable[..., Any] | Any
FORCE_SOURCES = ("tdnn", "ft", "contact")


@dataclass
class ForceFeedback:
    """v_c = k F of Eq. 5.7 from a selectable force source (see the module docstring).

    ``lean`` (default on): F also holds the shell's lean for the sources that estimate the
    external force alone ("tdnn", "contact", a perception, a filter; a callable's force is taken
    as it is). The study's F/T path reads a leaning
    shell's weight as a push towards the lean and so drives the base back under it; without
    that, a base that a hand had tipped a few degrees braked under its leaning shell when the
    hand let go and fell over (19 % of ``CannyPush-v0``'s episodes on the TDNN,
    ``results/whole_body.json`` at 06a95cd; none since, ``benchmarks/whole_body.py --sections
    reaction_push``). The robot knows its tilt as the F/T
    path does: from the sensor's orientation (``twin.sensor_frame``)."""

    source: ForceSource = "ft"
    gain: float = FORCE_GAIN
    lean: bool = True

    def __post_init__(self) -> None:
        self.last_percept = None  # a TDNN source's perception of the last force (diagnostics)
        # a callable's force is the caller's, taken as it is (no lean added)
        self._as_given = not isinstance(
            self.source, (str, ContactPerception, ExternalForceEstimator)
        )
        if isinstance(self.source, ContactPerception):  # as "tdnn", on its own estimator
            self._ft = self._contact = None
            self._perception = self.source
            return
        if isinstance(self.source, str):
            if self.source not in FORCE_SOURCES:
                raise ValueError(
                    f"force source must be one of {FORCE_SOURCES} or a filter, got {self.source!r}"
                )
        elif not (isinstance(self.source, ExternalForceEstimator) or callable(self.source)):
            raise TypeError(
                f"force source must be one of {FORCE_SOURCES}, a filter with update(ft, imu) and "
                f"reset(), or a callable (reading, rotation) -> force, got {self.source!r}"
            )
        self._ft = FtForceFilter() if self.source == "ft" else None
        self._contact = ContactForceFilter() if self.source == "contact" else None
        self._perception = ContactPerception("tdnn") if self.source == "tdnn" else None

    def reset(self, twin: Any = None) -> None:
        """A new run begins; with the ``"tdnn"`` source and ``twin``, the perception starts from
        the twin's reading at rest (started on a sample of an accelerating base, the TDNN's
        delay line would hold that one sample eleven times, which looks like a push)."""
        if self._perception is not None:
            if twin is not None:
                self._perception.start(twin.read())
            else:
                self._perception.reset()
        elif self._ft is not None:
            self._ft.reset()
        elif self._contact is not None:
            self._contact.reset()
        elif isinstance(self.source, ExternalForceEstimator):
            self.source.reset()

    def force(self, twin: Any, contact_force: np.ndarray) -> np.ndarray:
        """The planar world force (2,) the robot reacts to: the source's force and, with
        ``lean``, the shell's lean past the F/T path's dead band (:func:`lean_push`) for every
        source but the F/T path, whose reading holds it, and a callable, whose force is taken
        as it is."""
        _, rotation = twin.sensor_frame()
        if self._ft is not None:
            reading = twin.read()
            return self._ft.update_world(reading.ft, reading.imu_acc, rotation)
        force = self._external(twin, contact_force, rotation)
        return force + lean_push(rotation) if self.lean and not self._as_given else force

    def _external(self, twin: Any, contact_force: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """The planar world force of a source that estimates the external force alone."""
        if self._contact is not None:
            return self._contact.update(contact_force)
        reading = twin.read()
        if self._perception is not None:
            percept = self.last_percept = self._perception.read(reading)
            # only while the TDNN reports a push (its p, the F/T path's dead band in kind):
            # between pushes its estimate on a base that yields and brakes is not zero, and
            # v_c = k F on it closed a loop that ran the estimate up with no hand on the shell
            # and drove the robot off its path
            return (rotation @ percept.wrench[:3])[:2] if percept.push else np.zeros(2)
        if isinstance(self.source, ExternalForceEstimator):
            wrench, _ = self.source.update(reading.ft, np.r_[reading.imu_acc, reading.imu_gyro])
            return (rotation @ np.asarray(wrench, float)[:3])[:2]
        return np.asarray(self.source(reading, rotation), float)[:2]

    def velocity(self, force_xy: np.ndarray) -> np.ndarray:
        """v_c = k F (Eq. 5.7), world frame."""
        return self.gain * np.asarray(force_xy, float)


def navigation_twist(
    v_world: np.ndarray, *, yaw: float, yaw_ref: float, yaw_gain: float = YAW_GAIN
) -> np.ndarray:
    """Body twist (vx, vy, omega) executing the world velocity ``v_world`` (v_r of Eq. 5.6)
    while holding the heading ``yaw_ref``."""
    vx, vy = world_to_body(v_world, yaw)
    omega = min(max(yaw_gain * wrap_angle(yaw_ref - yaw), -1.0), 1.0)
    return np.array([vx, vy, omega])
