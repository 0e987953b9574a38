"""Simulated study participants: an articulated standing person and their hidden preferences.

**Body** (:func:`add_person`, added to a scene's MjSpec before compiling): a static standing
person (legs, torso, head) facing the oncoming robot, with two arms of three hinges each
(shoulder yaw, shoulder pitch, elbow) driven by position servos, and a hand sphere that is the
person's only colliding part besides the body itself. Upper arm 0.32 m plus forearm 0.30 m put
the hand's surface 0.67 m from the shoulder, an arm's reach of about 0.7 m. The arms are
gravity-compensated (``gravcomp = 1``), so a servo's torque goes into the push; a push reaches
the robot only through the MuJoCo contact between the hand and the shell, so the F/T sensor sees
it like a real one.

**Preferences** (:class:`Participant`): the passing distance the person finds comfortable
(robot centre to person centre, the Fig. 5.11 measure) and the side they want the robot to pass
on; how much closer they tolerate before they intervene (the thesis observed that participants
"tolerated slightly unpleasant behavior before they intervened", Sec. 5.5.4); how hard they push
and how far they are willing to reach. :func:`study_population` draws 13 like the study,
:func:`random_population` any number from a seed; the truth stays known for scoring.

**Behaviour** (:class:`Person`): the person expects the robot to keep its course along the
hallway (start to goal). While the robot approaches, its predicted passing distance is its
lateral offset; once past, its distance. When that falls more than the tolerance below the
preferred distance the person intervenes: raises the arm towards the robot and, once the shell
is within reach, pushes it sideways (towards the preferred side, or away from the person when
the robot is already clearly on the other side) until the predicted distance is comfortable
again (hysteresis). The arm's position servos bring the hand to the shell (aiming
:data:`APPROACH_DEPTH` into it, a light touch); from the first touch the arm presses with a
force instead, torques J^T F with F rising over :data:`PUSH_RISE_S` to the participant's push
strength (15-35 N, within the thesis' pushes of 0-50 N, Sec. 3.5.1), and the hand rides along
with a shell that slides past. The contact forces this gives are reported beside the thesis'
by ``benchmarks/whole_body.py --sections push`` (``push_force_n``).

**Walkers** (issue 17 item 4; a scene built with ``HallwayLayout(moving=True)``, a
:class:`~canny_twin.scenes.walkers.Walk` per person): the body is a mocap body moved along the
walk at the walker's pace (the lane rule of :func:`~canny_twin.scenes.walkers.lane_step`: slow
down and step aside for a robot in the way). A walker expects the robot's closest approach
within :data:`WALK_CONCERN_S` from both velocities (:func:`closest_approach`), intervenes on it
with the same hysteresis, pushes the robot out of their lane to the side it is on, and keeps
pace with it while the hand presses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from canny_twin.robot import constants as C
from canny_twin.scenes.force_stick import MAX_PUSH_FORCE
from canny_twin.scenes.walkers import Walk, lane_step

# --- body (metres, kg) --------------------------------------------------------------------------
LEG_HEIGHT = 0.9
TORSO_RADIUS = 0.17
TORSO_TOP = 1.40
HEAD_RADIUS = 0.11
HEAD_Z = 1.62
SHOULDER_Y = 0.21  # shoulder joints beside the torso centre
SHOULDER_Z = 1.40
UPPER_ARM = 0.32
FOREARM = 0.30  # elbow to hand centre
HAND_RADIUS = 0.05
ARM_REACH = UPPER_ARM + FOREARM + HAND_RADIUS  # shoulder to hand surface, 0.67 m
UPPER_ARM_MASS = 2.0
FOREARM_MASS = 1.5
SERVO_KP = 300.0  # N m / rad of each arm servo
SERVO_TORQUE = 45.0  # N m, torque limit of each arm servo in the compiled model
#: Each participant's servos are limited to what pressing with push_strength_n needs, with this
#: headroom: torque limit = PUSH_HEADROOM * push_strength_n * (UPPER_ARM + FOREARM). Without the
#: limit a shell running into the hand meets the full servo (45 N m: over 100 N at the hand),
#: the 1.3 m tall robot is tipped over and a ground-truth force source bounces it off the hand.
PUSH_HEADROOM = 1.5
#: Cartesian stiffness of the servoed hand at typical pushing poses (about kp / lever^2), N/m.
HAND_STIFFNESS = 900.0
HAND_Z = 1.05  # height at which people push the shell (its upper half: shell spans 0.3-1.3 m)
REST_POSE = np.array([0.0, 1.45, 0.0])  # shoulder yaw, pitch (down), elbow: arm hanging
ARMS = ("left", "right")
JOINTS = ("shoulder_yaw", "shoulder_pitch", "elbow")
#: The robot counts as "on the preferred side" down to this much on the other side, m.
SIDE_CROSSOVER = 0.1
#: The person cares about a robot at most this far ahead along its course, m.
CONCERN_RANGE = 4.0
#: Top speed of the commanded hand point, m/s (a calm reach; it also keeps the hand from
#: swinging over the shell on its way).
HAND_SPEED = 1.2
#: The commanded hand point slows down linearly over its last APPROACH_DISTANCE to the target,
#: to no less than APPROACH_SPEED (faster than the robot's 0.4 m/s, so the hand keeps up), m, m/s.
APPROACH_DISTANCE = 0.15
APPROACH_SPEED = 0.5
#: Weights of the shoulder direction blended into the push direction, tried in turn for the
#: contact point (0: a purely sideways push; 1: the half-way normal, the easiest to reach).
PUSH_BLENDS = (0.0, 0.25, 0.5, 0.75, 1.0)
#: Contact time constant (solref) of the hand on the shell, s (see :func:`add_person`).
HAND_CONTACT_TIMECONST = 0.05
#: How far beyond the shell surface a reaching hand aims, m: a light touch of about
#: HAND_STIFFNESS * APPROACH_DEPTH = 9 N before the press takes over (see Person.act).
APPROACH_DEPTH = 0.01
#: Rise of a press from first touch to the participant's push strength (smoothstep), s: the
#: middle of the force stick's 0.15-0.5 s presses (scenes.force_stick), an assumption.
PUSH_RISE_S = 0.3
#: A person pressing a robot that starts to tip (its base tilting, a wheel lifting) eases off,
#: linearly to nothing at this tilt, rad (an assumption: people feel the shell give way). The
#: twin statically tips under a steady horizontal push of 27-54 N at HAND_Z (support edge to
#: vertex, constants.TIPPED_TILT's geometry), within the participants' 15-35 N; a hand pressing
#: with a force, unlike one held at a depth, would otherwise follow the shell over.
EASE_OFF_TILT = math.radians(5.0)
#: How far ahead a walking person looks when they judge how close the robot will pass, s.
WALK_CONCERN_S = 3.0
#: Contact gaps shorter than this count as one push, s.
PUSH_MERGE_GAP = 0.3
#: |hand force| above which a hand touches the shell (a push starts), N.
TOUCH_N = 0.5


def person_name(index: int) -> str:
    """Body name prefix of person ``index``."""
    return f"person{index}"


def _hinge(body, name: str, axis: list[float], limits: list[float], *, damping: float) -> None:
    """A limited, damped hinge of an arm link."""
    joint = body.add_joint()
    joint.name = name
    joint.type = mujoco.mjtJoint.mjJNT_HINGE
    joint.axis = axis
    joint.range = limits
    joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    joint.damping = [damping, 0.0, 0.0]


def _capsule(body, length: float, radius: float, rgba: list[float]) -> None:
    """A visual capsule along the link's x axis (arms touch nothing but through the hand)."""
    geom = body.add_geom()
    geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
    geom.fromto = [0, 0, 0, length, 0, 0]
    geom.size = [radius, 0, 0]
    geom.rgba = rgba
    geom.contype, geom.conaffinity = 0, 0


def add_person(
    spec: mujoco.MjSpec, *, index: int, xy: np.ndarray, yaw: float = 0.0, mocap: bool = False
) -> None:
    """Add standing person ``index`` at ``xy`` facing ``yaw`` (0: +x) to ``spec``; with
    ``mocap`` the body is a mocap body that :class:`Person` moves along a walk
    (:mod:`canny_twin.scenes.walkers`), kinematically, as a person's legs would.

    Names: body ``person<k>``, geoms ``person<k>_{legs,torso,head}``, per arm ``<a>`` in
    left/right the joints ``person<k>_<a>_{shoulder_yaw,shoulder_pitch,elbow}``, their position
    actuators of the same names, the hand geom ``person<k>_<a>_hand`` and the shoulder site
    ``person<k>_<a>_shoulder``.
    """
    name = person_name(index)
    body = spec.worldbody.add_body()
    body.name = name
    body.pos = [float(xy[0]), float(xy[1]), 0.0]
    body.quat = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    body.mocap = bool(mocap)
    cloth = [0.25, 0.35, 0.6, 1.0]
    skin = [0.9, 0.75, 0.62, 1.0]
    # The body collides with the robot (contype 1) but not with the hand (conaffinity 0).
    for part, size, pos, rgba in (
        ("legs", [0.13, LEG_HEIGHT / 2 - 0.13], [0, 0, LEG_HEIGHT / 2], [0.2, 0.2, 0.25, 1]),
        ("torso", [TORSO_RADIUS, 0.2], [0, 0, (LEG_HEIGHT + TORSO_TOP) / 2], cloth),
    ):
        g = body.add_geom()
        g.name = f"{name}_{part}"
        g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        g.size = size + [0.0]
        g.pos = pos
        g.rgba = rgba
        g.contype, g.conaffinity = 1, 0
    head = body.add_geom()
    head.name = f"{name}_head"
    head.type = mujoco.mjtGeom.mjGEOM_SPHERE
    head.size = [HEAD_RADIUS, 0, 0]
    head.pos = [0, 0, HEAD_Z]
    head.rgba = skin
    head.contype, head.conaffinity = 0, 0
    for arm, side in zip(ARMS, (1.0, -1.0), strict=True):
        _add_arm(spec, body, f"{name}_{arm}", side, cloth, skin)


def _add_arm(spec: mujoco.MjSpec, body, prefix: str, side: float, cloth, skin) -> None:
    """One arm (``side`` +1 left, -1 right): shoulder yaw and pitch, elbow, the hand with its
    contact pair to the shell, and the position servos of the three joints."""
    # The shoulder yaw turns a massless shoulder body; the upper arm hangs from it, its
    # frame pitched down by the rest pitch, so qpos = ctrl = 0 is the arm at rest (the
    # scene's home keyframe knows nothing of people: its zeros must be a rest pose).
    shoulder = body.add_body()
    shoulder.name = f"{prefix}_shoulder"
    shoulder.pos = [0.0, side * SHOULDER_Y, SHOULDER_Z]
    shoulder.gravcomp = 1.0
    shoulder.mass = 0.1
    shoulder.inertia = [1e-4, 1e-4, 1e-4]
    shoulder.explicitinertial = True
    site = shoulder.add_site()
    site.name = f"{prefix}_shoulder"
    upper = shoulder.add_body()
    upper.name = f"{prefix}_upper_arm"
    upper.quat = [math.cos(REST_POSE[1] / 2), 0.0, math.sin(REST_POSE[1] / 2), 0.0]
    upper.gravcomp = 1.0
    upper.mass = UPPER_ARM_MASS
    upper.inertia = [0.003, 0.018, 0.018]
    upper.ipos = [UPPER_ARM / 2, 0, 0]
    upper.explicitinertial = True
    for owner, jname, axis, rng in (
        (shoulder, "shoulder_yaw", [0, 0, 1], [-2.6, 2.6]),
        (upper, "shoulder_pitch", [0, 1, 0], [-1.0 - REST_POSE[1], 1.6 - REST_POSE[1]]),
    ):
        _hinge(owner, f"{prefix}_{jname}", axis, rng, damping=2.0)
    _capsule(upper, UPPER_ARM, 0.045, cloth)
    fore = upper.add_body()
    fore.name = f"{prefix}_forearm"
    fore.pos = [UPPER_ARM, 0, 0]
    fore.gravcomp = 1.0
    fore.mass = FOREARM_MASS
    fore.inertia = [0.002, 0.014, 0.014]
    fore.ipos = [FOREARM * 0.6, 0, 0]
    fore.explicitinertial = True
    _hinge(fore, f"{prefix}_elbow", [0, 1, 0], [-2.6, 0.05], damping=1.0)
    _capsule(fore, FOREARM, 0.035, skin)
    hand = fore.add_geom()
    hand.name = f"{prefix}_hand"
    hand.type = mujoco.mjtGeom.mjGEOM_SPHERE
    hand.size = [HAND_RADIUS, 0, 0]
    hand.pos = [FOREARM, 0, 0]
    hand.rgba = skin
    # The hand touches the shell and nothing else: an explicit pair, no bitmask contacts.
    hand.contype, hand.conaffinity = 0, 0
    pair = spec.add_pair()
    pair.name = f"{prefix}_hand_shell"
    pair.geomname1 = hand.name
    pair.geomname2 = C.SHELL_GEOM
    pair.condim = 3
    pair.friction = [0.8, 0.8, 0.005, 0.0001, 0.0001]
    # A hand is soft: a contact time constant of HAND_CONTACT_TIMECONST instead of MuJoCo's
    # stiff 0.02 s default spreads the impact of hand and shell over several physics steps.
    pair.solref = [HAND_CONTACT_TIMECONST, 1.0]
    for jname in JOINTS:
        act = spec.add_actuator()
        act.name = f"{prefix}_{jname}"
        act.target = f"{prefix}_{jname}"
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_position(kp=SERVO_KP, dampratio=1.0)
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-SERVO_TORQUE, SERVO_TORQUE]


# --- preferences --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Participant:
    """Hidden preferences of one simulated participant (the truth the learner never sees)."""

    id: str
    preferred_distance_m: float
    """Comfortable passing distance, robot centre to person centre (Fig. 5.11's measure)."""
    side: int
    """+1: the robot should pass on the person's left, -1: on their right."""
    tolerance_m: float
    """How much closer than preferred the person tolerates before intervening."""
    push_strength_n: float
    """Force of a push, N (the thesis' pushes are 0-50 N)."""
    reach_m: float
    """How far from the shoulder the person is willing to reach (hand surface), m."""
    lead_m: float = 2.5
    """How early (along the course, before the person) the preferred path starts evading, m."""

    def __post_init__(self) -> None:
        if self.side not in (-1, 1):
            raise ValueError(f"side must be +1 (left) or -1 (right), got {self.side}")
        if not 0.3 <= self.preferred_distance_m <= 2.0:
            raise ValueError(f"preferred_distance_m {self.preferred_distance_m} not in [0.3, 2]")
        if not 0.0 < self.reach_m <= ARM_REACH:
            raise ValueError(f"reach_m must be in (0, {ARM_REACH:.2f}] m, got {self.reach_m}")
        if self.push_strength_n <= 0.0 or self.tolerance_m < 0.0 or self.lead_m <= 0.0:
            raise ValueError("push_strength_n and lead_m must be > 0, tolerance_m >= 0")


STUDY_SIZE = 13
STUDY_SEED = 2020  # the population of the default runs


def random_participant(rng: np.random.Generator, *, id: str) -> Participant:
    """One participant with preferences drawn like the study's (min. distance 0.74 +- 0.10 m)."""
    return Participant(
        id=id,
        preferred_distance_m=float(rng.uniform(0.60, 0.95)),
        side=int(rng.choice((-1, 1))),
        tolerance_m=float(rng.uniform(0.02, 0.08)),
        push_strength_n=float(rng.uniform(15.0, 35.0)),
        reach_m=float(rng.uniform(0.6, ARM_REACH)),
        lead_m=float(rng.uniform(1.5, 3.0)),
    )


def random_population(n: int, *, seed: int) -> tuple[Participant, ...]:
    """``n`` participants drawn from ``seed`` (ids ``p00``, ``p01`` ...)."""
    if n < 1:
        raise ValueError(f"need at least one participant, got n={n}")
    rng = np.random.default_rng(seed)
    return tuple(random_participant(rng, id=f"p{k:02d}") for k in range(n))


def study_population() -> tuple[Participant, ...]:
    """The 13 participants of the default runs (seed :data:`STUDY_SEED`)."""
    return random_population(STUDY_SIZE, seed=STUDY_SEED)


def get_participant(participant: str | int | Participant | None) -> Participant:
    """A :class:`Participant` from itself, a study index/id, or ``None`` (the first)."""
    if isinstance(participant, Participant):
        return participant
    pop = study_population()
    if participant is None:
        return pop[0]
    if isinstance(participant, int | np.integer):
        if not 0 <= int(participant) < len(pop):
            raise ValueError(f"participant index {participant} not in [0, {len(pop)})")
        return pop[int(participant)]
    for p in pop:
        if p.id == participant:
            return p
    raise ValueError(f"unknown participant {participant!r}; ids {[p.id for p in pop]}")


# --- behaviour ----------------------------------------------------------------------------------
def course_frame(start_xy: np.ndarray, goal_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit course direction u (start to goal) and the left normal n of a person facing the
    oncoming robot (facing -u, so their left is rot90(-u))."""
    u = np.asarray(goal_xy, float) - np.asarray(start_xy, float)
    u = u / np.linalg.norm(u)
    return u, np.array([u[1], -u[0]])


def predicted_distance(
    robot_xy: np.ndarray, person_xy: np.ndarray, *, course: np.ndarray, left: np.ndarray
) -> float:
    """The passing distance the person expects: the lateral offset while the robot approaches
    along its course (within :data:`CONCERN_RANGE`), the distance once it is level or past;
    ``inf`` while it is still far away."""
    rel = np.asarray(robot_xy, float) - person_xy
    ahead = -float(rel @ course)  # > 0 while the robot is still upstream of the person
    if ahead > CONCERN_RANGE:
        return math.inf
    if ahead > 0.0:
        return abs(float(rel @ left))
    return float(np.hypot(rel[0], rel[1]))


def closest_approach(rel: np.ndarray, rel_velocity: np.ndarray,
                     horizon_s: float = WALK_CONCERN_S) -> float:  # fmt: skip
    """The smallest distance (m) of a robot at ``rel`` moving with ``rel_velocity`` (both
    relative to the person) within ``horizon_s``, if both keep their velocities: what a walking
    person expects (a standing one judges the robot's course, :func:`predicted_distance`)."""
    rel, vel = np.asarray(rel, float), np.asarray(rel_velocity, float)
    vv = float(vel @ vel)
    tau = 0.0 if vv < 1e-12 else min(max(-float(rel @ vel) / vv, 0.0), horizon_s)
    return float(np.linalg.norm(rel + tau * vel))


def discomfort(participant: Participant, predicted: float) -> float:
    """How far (m) the predicted passing distance falls short of the preferred one (>= 0)."""
    return max(0.0, participant.preferred_distance_m - predicted)


def preferred_path(
    participant: Participant,
    *,
    person_xy: np.ndarray,
    start_xy: np.ndarray,
    goal_xy: np.ndarray,
    spacing: float = 0.05,
) -> np.ndarray:
    """The person's own preferred path (the twin's stand-in for the joystick path): the straight
    start-goal line, evading smoothly (cosine ramp over ``lead_m``, back over half of it) to the
    preferred distance on the preferred side while level with the person; shape (N, 2)."""
    start_xy, goal_xy = np.asarray(start_xy, float), np.asarray(goal_xy, float)
    course, left = course_frame(start_xy, goal_xy)
    length = float(np.linalg.norm(goal_xy - start_xy))
    s = np.linspace(0.0, length, max(2, int(length / spacing) + 1))
    line = start_xy + s[:, None] * course
    s_person = float((person_xy - start_xy) @ course)
    base_offset = float((line[0] - person_xy) @ left)  # 0 on the study's centre line
    target = participant.side * participant.preferred_distance_m
    plateau = 0.3
    before = np.clip((s - (s_person - plateau - participant.lead_m)) / participant.lead_m, 0, 1)
    after = np.clip(((s_person + plateau + participant.lead_m / 2) - s) / (participant.lead_m / 2),
                    0, 1)  # fmt: skip
    blend = 0.5 - 0.5 * np.cos(np.pi * np.minimum(before, after))
    offset = base_offset + blend * (target - base_offset)
    return line + (offset - base_offset)[:, None] * left


def _fk(q: np.ndarray) -> np.ndarray:
    """Hand centre in the shoulder frame for joint angles (yaw, pitch, elbow)."""
    yaw, pitch, elbow = q
    r = UPPER_ARM * math.cos(pitch) + FOREARM * math.cos(pitch + elbow)
    h = UPPER_ARM * math.sin(pitch) + FOREARM * math.sin(pitch + elbow)
    return np.array([r * math.cos(yaw), r * math.sin(yaw), -h])


REST_HAND = _fk(REST_POSE)


def _ik(local: np.ndarray) -> np.ndarray:
    """Joint angles (yaw, pitch, elbow) putting the hand centre at ``local`` (shoulder frame,
    person-aligned); targets out of reach are pulled onto the reachable shell, elbow down."""
    yaw = math.atan2(local[1], local[0])
    r, h = math.hypot(local[0], local[1]), -local[2]
    dist = math.hypot(r, h)
    lo, hi = abs(UPPER_ARM - FOREARM) + 1e-3, UPPER_ARM + FOREARM - 1e-3
    if dist > hi or dist < lo:
        scale = min(max(dist, lo), hi) / max(dist, 1e-9)
        r, h, dist = r * scale, h * scale, min(max(dist, lo), hi)
    cos_e = (dist * dist - UPPER_ARM**2 - FOREARM**2) / (2 * UPPER_ARM * FOREARM)
    elbow = -math.acos(min(1.0, max(-1.0, cos_e)))
    pitch = math.atan2(h, r) - math.atan2(
        FOREARM * math.sin(elbow), UPPER_ARM + FOREARM * math.cos(elbow)
    )
    return np.array([yaw, pitch, elbow])


def ease_off(tilt: float) -> float:
    """The fraction of their push strength a person keeps pressing with while the robot's base
    tilts by ``tilt`` (rad): all of it up to :data:`EASE_OFF_TILT`, none from twice that on."""
    return min(max(2.0 - tilt / EASE_OFF_TILT, 0.0), 1.0)


def press_target(strength_n: float, since_touch_s: float, rise_s: float = PUSH_RISE_S) -> float:
    """The force a pressing hand pushes with ``since_touch_s`` after it touched, N."""
    x = min(max(since_touch_s / rise_s, 0.0), 1.0)
    return strength_n * x * x * (3.0 - 2.0 * x)


@dataclass
class PushEvent:
    """What a person did in the last control step."""

    engaged: bool = False  # intervening (arm raised towards the robot)
    in_reach: bool = False  # the hand target lies within the participant's reach
    contact: bool = False  # the hand touches the shell
    force: np.ndarray = field(default_factory=lambda: np.zeros(3))  # hand on shell, world, N
    predicted_m: float = math.inf
    discomfort_m: float = 0.0


class Person:
    """The behaviour of one simulated participant standing in a compiled scene.

    Call :meth:`act` once per control step, before the twin steps: it sets the arm servos from
    the robot's position. :meth:`hand_force` is the ground-truth contact force of the hand on
    the shell (world frame), :attr:`pushes` counts separate pushes since :meth:`reset`.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        *,
        index: int,
        participant: Participant,
        start_xy: np.ndarray,
        goal_xy: np.ndarray,
        shell_geom: int,
    ) -> None:
        self.model = model
        self.index = index
        name = person_name(index)
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        if body < 0:
            raise KeyError(f"model has no person body {name!r} (add_person first)")
        self._home_xy = model.body_pos[body, :2].copy()
        self._home_yaw = 2.0 * math.atan2(model.body_quat[body, 3], model.body_quat[body, 0])
        self.body = body
        self._mocap = int(model.body_mocapid[body])
        self.course, self._course_left = course_frame(start_xy, goal_xy)
        self._walk: Walk | None = None
        #: (lower, upper) world corners a walker stays within (side steps), set by the scene
        self.bounds: tuple[np.ndarray, np.ndarray] | None = None
        self.shell_geom = shell_geom

        def ids(kind: mujoco.mjtObj, suffix: str) -> np.ndarray:
            out = []
            for arm in ARMS:
                i = mujoco.mj_name2id(model, kind, f"{name}_{arm}_{suffix}")
                if i < 0:
                    raise KeyError(f"person {name} lacks {arm} {suffix}")
                out.append(i)
            return np.array(out)

        self.hand_geoms = ids(mujoco.mjtObj.mjOBJ_GEOM, "hand")
        self.actuators = np.stack([ids(mujoco.mjtObj.mjOBJ_ACTUATOR, j) for j in JOINTS], axis=1)
        self.shoulder_local = np.array([[0.0, SHOULDER_Y], [0.0, -SHOULDER_Y]])
        # each arm's joint dofs (the hand's Jacobian columns) and its servos' position gains:
        # a pressing hand is driven by torques J^T F instead (see act)
        joints = model.actuator_trnid[self.actuators, 0]
        self._dofs = model.jnt_dofadr[joints]
        self._hand_body = model.geom_bodyid[self.hand_geoms]
        self._servo_gain = model.actuator_gainprm[self.actuators, 0].copy()
        self._servo_bias = model.actuator_biasprm[self.actuators, :3].copy()
        self._jac = np.zeros((3, model.nv))
        self._wrench = np.zeros(6)
        self.participant = participant
        self.reset()

    @property
    def participant(self) -> Participant:
        """The hidden preferences this person acts on; setting it also limits the arm servos'
        torque to what their push strength needs (:data:`PUSH_HEADROOM`)."""
        return self._participant

    @participant.setter
    def participant(self, participant: Participant) -> None:
        self._participant = participant
        limit = min(
            SERVO_TORQUE, PUSH_HEADROOM * participant.push_strength_n * (UPPER_ARM + FOREARM)
        )
        self.model.actuator_forcerange[self.actuators.ravel()] = (-limit, limit)

    @property
    def movable(self) -> bool:
        """Whether the scene built this person as a mocap body that can walk."""
        return self._mocap >= 0

    @property
    def walk(self) -> Walk | None:
        """The walk this person walks from the next :meth:`reset` (``None``: stands still)."""
        return self._walk

    @walk.setter
    def walk(self, walk: Walk | None) -> None:
        if walk is not None and self._mocap < 0:
            raise ValueError(
                f"person {self.index} cannot walk: the scene built them standing "
                "(a HallwayLayout with moving=True builds people that walk)"
            )
        self._walk = walk

    def _place(self, xy: np.ndarray, yaw: float) -> None:
        """Stand at ``xy`` facing ``yaw``: the frame the arms are commanded in."""
        self.xy = np.asarray(xy, float).copy()
        self.yaw = float(yaw)
        c, s = math.cos(yaw), math.sin(yaw)
        self._rot = np.array([[c, -s], [s, c]])
        # a standing person faces the oncoming robot (their left is the course's left); a walker
        # faces where they walk
        self.left = self._course_left if self._walk is None else np.array([-s, c])

    def _write_mocap(self, data: mujoco.MjData) -> None:
        if self._mocap >= 0:
            data.mocap_pos[self._mocap, :2] = self.xy
            data.mocap_quat[self._mocap] = (math.cos(self.yaw / 2), 0, 0, math.sin(self.yaw / 2))

    def reset(self) -> None:
        """Arms down, not intervening, no pushes counted; at the walk's start, if walking."""
        if self._walk is None:
            self._place(self._home_xy, self._home_yaw)
        else:
            self._place(self._walk.position(0.0), self._walk.heading)
        self.walked_m = 0.0
        self.aside_m = 0.0  # how far the walker stepped aside (to their left), m
        self.velocity = np.zeros(2)  # the walking velocity of the last step, m/s
        self._robot_xy: np.ndarray | None = None
        self._robot_velocity = np.zeros(2)  # what the person sees the robot do, m/s
        self.engaged = False
        self.pushes = 0
        self._last_contact_t = -math.inf
        self.event = PushEvent()
        self._hand_cmd = np.tile(REST_HAND, (2, 1))  # commanded hand points, shoulder frames
        self._press_t0 = -math.inf  # when the current push first touched, s

    def rest(self, data: mujoco.MjData) -> None:
        """Put both arms at rest (servo targets and joint positions) and the body where it
        stands."""
        data.ctrl[self.actuators.ravel()] = 0.0
        self._write_mocap(data)

    def _step_walk(self, data: mujoco.MjData, robot_xy: np.ndarray, dt: float) -> None:
        """Walk on for ``dt`` (slowing and stepping aside for a robot in the lane ahead,
        :func:`~canny_twin.scenes.walkers.lane_step`; keeping pace with a robot they press on)."""
        walk = self._walk
        if walk is None:
            return
        speed = side = 0.0
        if data.time >= walk.start_s and self.walked_m < walk.length_m:
            speed, side = lane_step(walk, self.xy, robot_xy, self._robot_velocity)
            if self.engaged and data.time - self._last_contact_t <= PUSH_MERGE_GAP:
                # while their hand presses on the robot a walker keeps pace with it along their
                # way (an assumption: one cannot push a robot well while walking past it); the
                # hand's first touch comes at walking pace, the largest forces of a walker's push
                along = float(self._robot_velocity @ walk.direction)
                speed = min(speed, max(along, 0.0))
        before = self.xy
        self.walked_m = min(self.walked_m + speed * dt, walk.length_m)
        left = np.array([-walk.direction[1], walk.direction[0]])
        self.aside_m += side * dt
        xy = walk.position(self.walked_m) + self.aside_m * left
        if self.bounds is not None:  # a side step stops at the walls
            lo, hi = self.bounds
            xy = np.clip(xy, lo, hi)
            self.aside_m = float((xy - walk.position(self.walked_m)) @ left)
        self.velocity = (xy - before) / dt
        self._place(xy, walk.heading)
        self._write_mocap(data)

    def predicted(self, robot_xy: np.ndarray) -> float:
        """The person's predicted passing distance of the robot (see the module docstring); a
        walker, whose own course is not the robot's, expects the closest approach within
        :data:`WALK_CONCERN_S` if both keep their velocities (:func:`closest_approach`)."""
        if self._walk is not None:
            walking = self._walk.velocity if self.walked_m < self._walk.length_m else np.zeros(2)
            return closest_approach(np.asarray(robot_xy, float) - self.xy,
                                    self._robot_velocity - walking)  # fmt: skip
        return predicted_distance(robot_xy, self.xy, course=self.course, left=self.left)

    def act(
        self, data: mujoco.MjData, robot_xy: np.ndarray, *, dt: float = 0.02, tilt: float = 0.0
    ) -> PushEvent:
        """Decide (hysteresis on the predicted distance) and set the arm servo targets; ``dt`` is
        the control period (the commanded hand point moves at most HAND_SPEED * dt), ``tilt``
        the robot base's tilt (rad): a pressing person eases off a robot that starts to tip."""
        p = self.participant
        robot_xy = np.asarray(robot_xy, float)
        if self._robot_xy is not None:
            self._robot_velocity = (robot_xy - self._robot_xy) / dt
        self._robot_xy = robot_xy.copy()
        self._step_walk(data, robot_xy, dt)
        predicted = self.predicted(robot_xy)
        short = discomfort(p, predicted)
        if not self.engaged and short > p.tolerance_m:
            self.engaged = True
        elif self.engaged and short <= 0.0:
            self.engaged = False
        event = PushEvent(engaged=self.engaged, predicted_m=predicted, discomfort_m=short)
        desired = np.tile(REST_HAND, (2, 1))
        arm = -1
        if self.engaged:
            rel = np.asarray(robot_xy, float) - self.xy
            offset = float(rel @ self.left)
            if self._walk is None:
                sign = p.side if p.side * offset > -SIDE_CROSSOVER else (1 if offset > 0 else -1)
                push = sign * self.left
            else:  # a walker pushes the robot out of their lane, to the side it is on
                push = (1.0 if offset >= 0.0 else -1.0) * self.left
            arm = 0 if offset >= 0 else 1  # the arm on the robot's side
            shoulder = self.xy + self._rot @ self.shoulder_local[arm]
            # Press where the shell's normal is the push direction (a sideways push) if the
            # person can reach that point, else where it turns towards the shoulder, just as far
            # as needed: a normal with a component along the robot's course pushes it back
            # against its own navigation velocity and stalls it in front of the person.
            radial = np.asarray(robot_xy, float) - shoulder
            radial /= max(float(np.linalg.norm(radial)), 1e-9)
            dz = HAND_Z - SHOULDER_Z
            for blend in PUSH_BLENDS:
                normal = push + blend * radial
                normal /= max(float(np.linalg.norm(normal)), 1e-9)
                touch = robot_xy - (C.SHELL_CYLINDER_RADIUS + HAND_RADIUS) * normal
                reach = math.hypot(float(np.linalg.norm(touch - shoulder)), dz) + HAND_RADIUS
                if reach <= p.reach_m:
                    break
            target = touch + normal * APPROACH_DEPTH
            event.in_reach = reach <= p.reach_m
            if not event.in_reach:  # reach out towards it as far as the person is willing
                rel_t = np.r_[touch - shoulder, dz]
                scale = (p.reach_m - HAND_RADIUS) / max(float(np.linalg.norm(rel_t)), 1e-9)
                target = shoulder + rel_t[:2] * scale
                dz = float(rel_t[2] * scale)
            local_xy = self._rot.T @ (target - shoulder)
            desired[arm] = (local_xy[0], local_xy[1], dz)
        step = desired - self._hand_cmd
        dist = np.linalg.norm(step, axis=1, keepdims=True)
        # a calm reach that slows down over the last APPROACH_DISTANCE (a hand arriving at full
        # speed hits the shell with an impulse of over 100 N)
        speed = np.maximum(HAND_SPEED * np.minimum(1.0, dist / APPROACH_DISTANCE), APPROACH_SPEED)
        self._hand_cmd += step * np.minimum(1.0, speed * dt / np.maximum(dist, 1e-9))
        self._keep_out_of_shell(np.asarray(robot_xy, float), pressing=arm if self.engaged else -1)
        # the hand presses with a force from its first touch on, through the short gaps a
        # yielding shell opens (PUSH_MERGE_GAP), until the person stops intervening
        touching = data.time - self._last_contact_t <= PUSH_MERGE_GAP
        pressing = arm if self.engaged and event.in_reach and touching else -1
        for a in range(2):
            acts = self.actuators[a]
            if a == pressing:
                # press with a force: the arm's actuators become motors with torques J^T F and
                # no servo damping (only the joints' own), so the hand rides along with a shell
                # that slides past it; with the servo's damping the arm held the hand against
                # the moving shell, and the friction (0.8) added to the press
                self.model.actuator_gainprm[acts, 0] = 1.0
                self.model.actuator_biasprm[acts, :3] = 0.0
                strength = min(self._participant.push_strength_n, MAX_PUSH_FORCE)
                strength *= ease_off(tilt)
                force = press_target(strength, data.time - self._press_t0) * np.r_[normal, 0.0]
                hand = data.geom_xpos[self.hand_geoms[a]]
                mujoco.mj_jac(self.model, data, self._jac, None, hand, int(self._hand_body[a]))
                data.ctrl[acts] = self._jac[:, self._dofs[a]].T @ force
            else:
                self.model.actuator_gainprm[acts, 0] = self._servo_gain[a]
                self.model.actuator_biasprm[acts, :3] = self._servo_bias[a]
                data.ctrl[acts] = _ik(self._hand_cmd[a]) - REST_POSE
        self.event = event
        return event

    def _keep_out_of_shell(self, robot_xy: np.ndarray, *, pressing: int) -> None:
        """Move commanded hand points that lie inside the shell's footprint radially out to its
        surface (the pressing hand: to its press depth). A straight move of the command from one
        contact point to the next would cut through the shell (a chord), and the servo would
        drive the hand deep into it: impulses of a few hundred newtons that tip the robot."""
        surface = C.SHELL_CYLINDER_RADIUS + HAND_RADIUS
        for a in range(2):
            z = SHOULDER_Z + self._hand_cmd[a, 2]
            if not C.SHELL_BOTTOM - HAND_RADIUS <= z <= C.SHELL_TOP + HAND_RADIUS:
                continue
            shoulder = self.xy + self._rot @ self.shoulder_local[a]
            world = shoulder + self._rot @ self._hand_cmd[a, :2]
            rel = world - robot_xy
            radius = float(np.linalg.norm(rel))
            floor = surface - APPROACH_DEPTH if a == pressing else surface + 0.02
            if radius >= floor:
                continue
            out = rel / radius if radius > 1e-6 else -self.left
            self._hand_cmd[a, :2] = self._rot.T @ (robot_xy + out * floor - shoulder)

    def hand_force(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """Ground truth: total contact force of this person's hands on the shell, world, N."""
        total = np.zeros(3)
        for c in range(data.ncon):
            con = data.contact[c]
            g1, g2 = int(con.geom[0]), int(con.geom[1])
            if self.shell_geom not in (g1, g2) or not (
                g1 in self.hand_geoms or g2 in self.hand_geoms
            ):
                continue
            mujoco.mj_contactForce(model, data, c, self._wrench)
            frame = con.frame.reshape(3, 3)
            f = frame.T @ self._wrench[:3]  # force of geom1 on geom2, world frame
            total += f if g2 == self.shell_geom else -f
        return total

    def observe_contact(self, model: mujoco.MjModel, data: mujoco.MjData) -> PushEvent:
        """After the physics step: record the hand force and count pushes."""
        force = self.hand_force(model, data)
        contact = bool(np.linalg.norm(force) > TOUCH_N)
        if contact:
            if data.time - self._last_contact_t > PUSH_MERGE_GAP:
                self.pushes += 1
                self._press_t0 = data.time
            self._last_contact_t = data.time
        self.event.contact = contact
        self.event.force = force
        return self.event
