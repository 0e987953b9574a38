"""The reaction policy the thesis sketches for whole-body contact (Ch. 6; issue 17 item 2):
yield to a push, stop and mark the map at a collision, ignore a lean.

:class:`ContactReaction` sits between an environment's action and the robot. Every control step
it takes the robot's perception (the TDNN's wrench and p(push), the raw reading, the IMU and the
measured twist), feeds :class:`~canny_twin.robot.contact_events.EventDetector`, and decides the
twist the robot gets:

* no event: the agent's action;
* from an event's onset until its window is complete (0.8 s, :data:`~canny_twin.robot.
  contact_events.WINDOW` - :data:`~canny_twin.robot.contact_events.PRE` samples): compliance,
  v = k F on the perceived planar force (Eq. 5.7's k, ``scenes.navigation.FORCE_GAIN``), the
  agent's action suspended. Compliance is safe for every class before it is known: a collision's
  force points away from the obstacle, a push's along the push;
* then, by the class the shipped network (:class:`~canny_twin.robot.contact_events.
  ContactTypeRuntime`) gives the window: ``collision``: stop, and the event's perceived impact
  point (world frame) is marked (:attr:`ContactReaction.marks`), the environment ends the episode
  as chapter 4's robot stops at a collision; ``push``: yield, the agent's action plus v = k F
  (Eq. 5.6, v_r = v_n + v_c: how the thesis' navigating robot follows a push), until the event
  is over, the shell quiet for :data:`~canny_twin.robot.contact_events.REFRACTORY` (a hand that
  slips off a yielding shell and presses again is the same push: the detector starts no new
  event before that, and a yield that ended with the first slip left the robot driving against
  the hand, ``benchmarks/whole_body.py --sections reaction_push``); ``lean`` and ``nothing``:
  back to the agent's action.
  Wherever v = k F runs, F also holds the shell's lean (``ContactReaction.lean``, as
  :class:`~canny_twin.scenes.navigation.ForceFeedback` adds it to the study's push following): a
  base that a hand had tipped a few degrees braked under its leaning shell when the hand let go,
  and fell (12 % of ``CannyPush-v0``'s episodes with the reaction; none with the lean).
  Yielding on top of the action, not instead of it: a robot that only moved along the push
  stalled in front of the person pressing it, the path follower steering it back into their
  way whenever the hand let go (``benchmarks/whole_body.py --sections reaction_push``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from canny_twin.robot import constants as C
from canny_twin.robot.contact_events import (
    CLASSES,
    ContactTypeRuntime,
    EventDetector,
    channels,
)
from canny_twin.robot.kinematics import world_to_body
from canny_twin.scenes.navigation import FORCE_GAIN, lean_push

SHIPPED_RUNTIME = "contact_type_runtime"
MODES = ("drive", "comply", "yield", "stopped")


def make_reaction(owner: str, reaction: object, **kwargs) -> ContactReaction | None:
    """The reaction an environment's ``reaction`` argument asks for: None for False, the
    shipped classifier's for True (``kwargs`` its fields), a given :class:`ContactReaction`
    itself (e.g. on another classifier runtime); anything else raises, naming ``owner``."""
    if isinstance(reaction, ContactReaction):
        return reaction
    if not isinstance(reaction, bool):
        raise TypeError(
            f"{owner}: reaction must be True, False or a ContactReaction, got {reaction!r}"
        )
    return ContactReaction(**kwargs) if reaction else None


@dataclass
class ReactionEvent:
    """One classified contact event."""

    onset_step: int
    kind: str  # one of CLASSES
    impact_point: np.ndarray  # (3,) world, where first perceived; NaN if never before its class


@dataclass
class ContactReaction:
    """See the module docstring. ``runtime``: the classifier (default: the shipped one,
    checksum verified); ``gain``: k of v = k F, s/kg; ``comply_on_action``: while an event is
    not yet classified, add v = k F to the action (Eq. 5.6) instead of suspending it (what a
    navigating robot does for a push; into an obstacle it drives on for the window);
    ``lean``: F of v = k F also holds the shell's lean past the F/T path's dead band."""

    runtime: ContactTypeRuntime | None = None
    gain: float = FORCE_GAIN
    events: list[ReactionEvent] = field(default_factory=list)
    comply_on_action: bool = False
    lean: bool = True

    def __post_init__(self) -> None:
        if self.runtime is None:
            from canny_twin.model_store import verified_file

            self.runtime = ContactTypeRuntime.load(verified_file(SHIPPED_RUNTIME))
        self._detector = EventDetector()
        self.reset()

    def reset(self) -> None:
        self._detector.reset()
        self.events = []
        self.last_event: ReactionEvent | None = None  # the one classified at the last step
        self.mode = "drive"
        self._step = -1
        self._force_world = np.zeros(2)
        self._rotation = np.eye(3)  # the sensor's axes at the last step (for the lean)
        self._onset_points: dict[int, np.ndarray] = {}

    @property
    def marks(self) -> list[np.ndarray]:
        """World impact points of the classified collisions (the map marks)."""
        return [e.impact_point for e in self.events if e.kind == "collision"]

    def info(self, event: ReactionEvent | None = None) -> dict:
        """An environment's ``info`` entries: the mode, the class of ``event`` (default: the one
        classified at the last step; "" if none) and the last collision's map mark (zeros if
        none: Gymnasium's determinism check compares infos without NaN)."""
        event = self.last_event if event is None else event
        marks = [m for m in self.marks if np.isfinite(m).all()]
        return {
            "reaction_mode": self.mode,
            "contact_type": event.kind if event is not None else "",
            "collision_mark": marks[-1].copy() if marks else np.zeros(3),
        }

    @property
    def stopped(self) -> bool:
        return self.mode == "stopped"

    def command(self, action: np.ndarray, yaw: float) -> np.ndarray:
        """The body twist the robot gets this step for the agent's ``action`` (vx, vy, w)."""
        if self.mode == "drive":
            return np.asarray(action, dtype=np.float64)
        if self.mode == "stopped":
            return np.zeros(3)
        force = self._force_world + lean_push(self._rotation) if self.lean else self._force_world
        v = np.clip(self.gain * force, -C.TELEOP_MAX_LIN_VEL, C.TELEOP_MAX_LIN_VEL)
        vx, vy = world_to_body(v, yaw)
        if self.mode == "comply" and not self.comply_on_action:  # not classified yet
            return np.array([vx, vy, 0.0])
        twist = np.asarray(action, dtype=np.float64) + np.array([vx, vy, 0.0])  # yield: Eq. 5.6
        twist[:2] = np.clip(twist[:2], -C.TELEOP_MAX_LIN_VEL, C.TELEOP_MAX_LIN_VEL)
        return twist

    def after_step(self, twin, percept, reading) -> ReactionEvent | None:
        """:meth:`observe` with the sensor frame and measured twist taken from ``twin`` (a
        :class:`~canny_twin.robot.twin.CannyTwin` after its step): what an environment calls."""
        origin, rotation = twin.sensor_frame()
        return self.observe(percept, reading, twin.base_twist(), rotation, origin)

    def observe(self, percept, reading, twist: np.ndarray, rotation: np.ndarray,
                origin: np.ndarray) -> ReactionEvent | None:  # fmt: skip
        """After the step: the perception of it; returns the event classified at this step."""
        self._step += 1
        self._force_world = (rotation @ np.asarray(percept.wrench[:3], float))[:2]
        self._rotation = rotation
        row = channels(percept.wrench, [percept.p_push], reading.ft,
                       np.r_[reading.imu_acc, reading.imu_gyro], twist)[0]  # fmt: skip
        done = self._detector.update(row)
        if self._detector.onset is not None:  # an event starts: comply, keep where it pressed
            self._onset_points[self._detector.onset] = np.full(3, np.nan)
            if self.mode == "drive":
                self.mode = "comply"
        # an event keeps the first point where it is perceived: its onset sample's or, where the
        # estimate there has none (below 5 N as a press starts), the next one that has a point
        # before the event is classified (else a collision stopped the robot with no map mark)
        if any(np.isnan(p).any() for p in self._onset_points.values()):
            point = percept.impact_point
            if np.isfinite(point).all():
                world = origin + rotation @ point
                for onset, kept in self._onset_points.items():
                    if np.isnan(kept).any():
                        self._onset_points[onset] = world
        event = None
        for onset, window in done:
            kind = CLASSES[int(self.runtime.classify(window[None])[0])]
            event = ReactionEvent(onset, kind, self._onset_points.pop(onset, np.full(3, np.nan)))
            self.events.append(event)
            if self.mode == "stopped":
                continue
            if kind == "collision":
                self.mode = "stopped"
            elif kind == "push":
                self.mode = "yield"
            else:
                self.mode = "drive"
        if self.mode == "yield" and self._detector.armed:
            self.mode = "drive"  # the push is over: the shell has been quiet for REFRACTORY
        self.last_event = event
        return event
