"""People with mobility aids (thesis chapter 2): the five classes of Sec. 2.4.1, seen by the camera.

The classes are those of the Mobility Aids dataset: pedestrian, person in a wheelchair, person
pushing another person in a wheelchair, person using (forearm) crutches, person using a walking
frame. Each person is a set of **kinematic** parts: MuJoCo mocap bodies whose poses a gait
function sets every frame (:meth:`MobilityPeople.apply`). Their geoms collide with nothing
(``contype = conaffinity = 0``), so they never disturb the physics of the robot; they exist for
the camera. (Chapter 5's person, :mod:`canny_twin.scenes.people`, is the opposite: a dynamic
standing body whose arm pushes the shell.)

**Bodies.** Segment lengths are fractions of the body height H after Drillis and Contini, as
tabulated by D. A. Winter, *Biomechanics and Motor Control of Human Movement* (4th ed., Fig. 4.1):
hip 0.530 H, knee 0.285 H, ankle 0.039 H above the floor, shoulder 0.818 H, chin 0.870 H, upper arm
0.186 H, forearm 0.146 H, hand 0.108 H, shoulder width 0.259 H, hip width 0.191 H, foot 0.152 H.
Heights, girth, skin, hair and clothing colours and patterns are drawn per person
(:func:`random_person`).

**Gaits** (sagittal joint angles of a normal gait cycle, shapes after Winter's and Perry's
published curves, amplitudes scaled with speed): hip flexion 10 + 20 cos(2 pi (phi - 0.9)) deg,
knee flexion peaks of 18 deg in loading response and 60 deg in swing, arms swinging against the
legs. The pelvis height keeps the lower foot on the floor. Crutch users swing each crutch with
the opposite leg (a four-point gait) and lean 8 deg forward; walking-frame users lean 15 deg
and either lift a standard frame forward once per stride or roll a rollator; wheelchair users
push the rims once per cycle (push ~45 % of the cycle on the rim from -30 to +45 deg about the
top), and the rear wheels and casters turn with the distance travelled (``distance / radius``);
a pusher walks 0.7 m behind the chair's axle with both hands on its handles.

**Speeds** (:data:`SPEED_RANGES`, m/s, preferred walking or rolling speed, drawn uniformly):
pedestrians 1.0 to 1.45 (R. W. Bohannon, "Comfortable and maximum walking speed of adults aged
20-79 years", Age and Ageing 26, 1997: comfortable 1.27 to 1.46 m/s by age and sex; the lower
end stands for older people). For people with aids the thesis says only that they "tend to walk
slower than people without motion impairments" (Sec. 2.1, its [100]) and guides them at
v0 = 0.2 instead of 0.4 m/s (Sec. 2.4.4); the twin's ranges for them are **assumptions** of that
order: walking frame 0.3-0.6, crutches 0.5-0.9, wheelchair 0.6-1.1, pushed wheelchair 0.8-1.2.

Every geom of person ``k`` (the aid and a pusher included: the dataset's box for the pushing
class covers both people and the chair) is named ``ma<k>_...``; :func:`instance_of_geoms` maps a
compiled model's geoms to people, which turns a segmentation render into exact labels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from canny_twin.mobility_classes import CLASSES

#: Preferred speed ranges, m/s (sources and assumptions in the module docstring).
SPEED_RANGES = {
    "pedestrian": (1.0, 1.45),
    "wheelchair": (0.6, 1.1),
    "push_wheelchair": (0.8, 1.2),
    "crutches": (0.5, 0.9),
    "walking_frame": (0.3, 0.6),
}
PREFIX = "ma"
#: People's geom group: 2, one the planar laser skips like the robot's own (rooms are group 0;
#: people are for the camera, and in CannyGuide-v0 the laser does not see the follower).
GEOM_GROUP = 2

# --- anthropometry (fractions of height; Winter after Drillis and Contini) ------------------------
HIP_Z, KNEE_Z, ANKLE_Z = 0.530, 0.285, 0.039
SHOULDER_Z = 0.818
UPPER_ARM, FOREARM = 0.186, 0.146
SHOULDER_W, HIP_W, FOOT_L = 0.259, 0.191, 0.152
HEIGHT_RANGE = (1.55, 1.95)  # m, adults
GIRTH_RANGE = (0.85, 1.3)  # scales widths and depths, not lengths

# --- gait --------------------------------------------------------------------------------------
REF_SPEED = 1.3  # m/s at which the gait angles have their full amplitude
STRIDE_PER_HEIGHT = 0.8  # stride length / H at REF_SPEED (a 1.75 m person: 1.4 m)
LEAN = {"crutches": math.radians(8.0), "walking_frame": math.radians(15.0)}
PUSH_HZ = 1.0  # wheelchair pushes per second at 1 m/s (assumption)

# --- aids (m) ----------------------------------------------------------------------------------
WHEEL_RADIUS_RANGE = (0.28, 0.31)  # 22 to 24 inch rear wheels
CASTER_RADIUS = 0.075
SEAT_Z = 0.50
CHAIR_TRACK = 0.30  # half the distance between the rear wheels
AXLE_X = -0.05
CASTER_X = 0.42
HANDLE = np.array([-0.18, 0.21, 0.95])  # push handle (left; y mirrored), chair frame
PUSHER_BEHIND = 0.75  # pusher's pelvis behind the chair's origin
FRAME_AHEAD = 0.32  # walking frame's grips ahead of the pelvis
FRAME_HALF_WIDTH = 0.27
FRAME_LIFT = 0.05  # a standard frame is lifted this high while it moves forward
CRUTCH_OUT = 0.14  # crutch tips outside the hips

SKIN = np.array(
    [[0.95, 0.80, 0.69], [0.87, 0.69, 0.55], [0.76, 0.57, 0.42], [0.60, 0.42, 0.29],
     [0.45, 0.31, 0.21], [0.32, 0.22, 0.15]]
)  # fmt: skip
HAIR = np.array(
    [[0.1, 0.08, 0.06], [0.3, 0.2, 0.1], [0.55, 0.4, 0.2], [0.8, 0.7, 0.45], [0.6, 0.6, 0.6],
     [0.9, 0.9, 0.9]]
)  # fmt: skip
PATTERNS = ("plain", "checker", "gradient", "speckle")


@dataclass(frozen=True)
class Body:
    """One person's build and clothes (colours RGB in [0, 1])."""

    height: float = 1.75
    girth: float = 1.0
    skin: tuple[float, float, float] = (0.87, 0.69, 0.55)
    hair: tuple[float, float, float] | None = (0.3, 0.2, 0.1)
    shirt: tuple[float, float, float] = (0.25, 0.35, 0.6)
    shirt2: tuple[float, float, float] = (0.9, 0.9, 0.9)
    pattern: str = "plain"
    long_sleeves: bool = True
    trousers: tuple[float, float, float] = (0.2, 0.2, 0.25)
    shoes: tuple[float, float, float] = (0.1, 0.1, 0.1)

    def __post_init__(self) -> None:
        if not 1.0 <= self.height <= 2.3:
            raise ValueError(f"Body.height must be 1.0-2.3 m, got {self.height!r}")
        if not 0.5 <= self.girth <= 2.0:
            raise ValueError(f"Body.girth must be 0.5-2.0, got {self.girth!r}")
        if self.pattern not in PATTERNS:
            raise ValueError(f"Body.pattern must be one of {PATTERNS}, got {self.pattern!r}")


@dataclass(frozen=True)
class MobilityPerson:
    """A person of one of the five classes: body, aid variant, preferred speed."""

    cls: str
    body: Body = field(default_factory=Body)
    speed: float = 1.2
    wheel_radius: float = 0.30
    aid_rgb: tuple[float, float, float] = (0.3, 0.3, 0.35)
    rollator: bool = False
    occupant: Body | None = None  # push_wheelchair: the person sitting in the chair

    def __post_init__(self) -> None:
        if self.cls not in CLASSES:
            raise ValueError(f"class must be one of {CLASSES}, got {self.cls!r}")
        if not (math.isfinite(self.speed) and 0.0 <= self.speed <= 2.5):
            raise ValueError(f"speed must be 0-2.5 m/s, got {self.speed!r}")
        if self.cls == "push_wheelchair" and self.occupant is None:
            object.__setattr__(self, "occupant", Body(height=1.65, shirt=(0.6, 0.2, 0.2)))

    @property
    def class_id(self) -> int:
        return CLASSES.index(self.cls)


@dataclass
class PersonState:
    """Where a person is and how far through their motion: world xy, heading, gait phase in
    [0, 1), distance travelled (turns the wheels), current speed."""

    xy: np.ndarray
    heading: float = 0.0
    phase: float = 0.0
    distance: float = 0.0
    speed: float = 0.0

    def advance(self, person: MobilityPerson, dt: float) -> None:
        """Move ``dt`` seconds along the heading at the current speed."""
        step = self.speed * dt
        self.xy = self.xy + step * np.array([math.cos(self.heading), math.sin(self.heading)])
        self.distance += step
        self.phase = (self.phase + cycle_rate(person, self.speed) * dt) % 1.0


def cycle_rate(person: MobilityPerson, speed: float) -> float:
    """Gait (or push) cycles per second at ``speed``."""
    if speed <= 0.0:
        return 0.0
    if person.cls == "wheelchair":
        return PUSH_HZ * max(speed, 0.3)
    return speed / stride_length(person.body.height, speed)


def stride_length(height: float, speed: float) -> float:
    """Stride length, m: STRIDE_PER_HEIGHT * H at REF_SPEED, shorter when slower (stride grows
    roughly with the square root of speed over normal walking speeds)."""
    return STRIDE_PER_HEIGHT * height * math.sqrt(max(speed, 0.2) / REF_SPEED)


# --- random people ------------------------------------------------------------------------------
def random_body(rng: np.random.Generator) -> Body:
    skin = SKIN[rng.integers(len(SKIN))] * rng.uniform(0.95, 1.05)
    hair = None if rng.random() < 0.1 else tuple(HAIR[rng.integers(len(HAIR))])
    return Body(
        height=float(rng.uniform(*HEIGHT_RANGE)),
        girth=float(rng.uniform(*GIRTH_RANGE)),
        skin=tuple(np.clip(skin, 0, 1)),
        hair=hair,
        shirt=tuple(rng.uniform(0.05, 0.95, 3)),
        shirt2=tuple(rng.uniform(0.05, 0.95, 3)),
        pattern=PATTERNS[rng.integers(len(PATTERNS))],
        long_sleeves=bool(rng.random() < 0.6),
        trousers=tuple(rng.uniform(0.05, 0.6, 3)),
        shoes=tuple(rng.uniform(0.02, 0.4, 3)),
    )


def random_person(rng: np.random.Generator, cls: str | None = None) -> MobilityPerson:
    """A person of class ``cls`` (any class, uniformly, where None) with random body and aid."""
    cls = CLASSES[rng.integers(len(CLASSES))] if cls is None else cls
    if cls not in CLASSES:
        raise ValueError(f"class must be one of {CLASSES}, got {cls!r}")
    metal = rng.uniform(0.15, 0.8)
    aid = tuple(np.clip(metal + rng.uniform(-0.1, 0.1, 3), 0, 1))
    if rng.random() < 0.3:  # a coloured frame
        aid = tuple(rng.uniform(0.05, 0.9, 3))
    return MobilityPerson(
        cls=cls,
        body=random_body(rng),
        speed=float(rng.uniform(*SPEED_RANGES[cls])),
        wheel_radius=float(rng.uniform(*WHEEL_RADIUS_RANGE)),
        aid_rgb=aid,
        rollator=bool(rng.random() < 0.5),
        occupant=random_body(rng) if cls == "push_wheelchair" else None,
    )


# --- geometry helpers ---------------------------------------------------------------------------
def _rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _align_z(d: np.ndarray) -> np.ndarray:
    """A rotation whose z axis is the direction ``d`` (x kept as level as possible)."""
    z = d / np.linalg.norm(d)
    ref = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(ref, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _bone(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pose of a bone segment from joint ``a`` to joint ``b``: midpoint, z along the bone."""
    return 0.5 * (a + b), _align_z(b - a)


def two_link_ik(
    root: np.ndarray, target: np.ndarray, l1: float, l2: float, pole: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Elbow (or knee) and end point of a two-link chain from ``root`` reaching for ``target``,
    the middle joint bent towards ``pole``; a target out of reach is approached along the line."""
    d_vec = target - root
    d = float(np.linalg.norm(d_vec))
    u = d_vec / d if d > 1e-9 else np.array([0.0, 0.0, -1.0])
    d = min(max(d, abs(l1 - l2) + 1e-4), l1 + l2 - 1e-4)
    cos_a = (l1 * l1 + d * d - l2 * l2) / (2.0 * l1 * d)
    w = pole - np.dot(pole, u) * u
    w = w / np.linalg.norm(w) if np.linalg.norm(w) > 1e-9 else _align_z(u)[:, 0]
    elbow = root + l1 * (cos_a * u + math.sqrt(max(0.0, 1.0 - cos_a * cos_a)) * w)
    end = root + d * u
    return elbow, end


# --- the human -----------------------------------------------------------------------------------
def _gait_angles(phase: float, amp: float) -> tuple[float, float]:
    """Hip and knee flexion (rad) of one leg at gait ``phase`` (0 = its heel strike)."""
    hip = 10.0 + 20.0 * math.cos(2.0 * math.pi * (phase - 0.9))
    dk1 = (phase - 0.15 + 0.5) % 1.0 - 0.5
    dk2 = (phase - 0.72 + 0.5) % 1.0 - 0.5
    knee = 5.0 + 13.0 * math.exp(-((dk1 / 0.07) ** 2)) + 55.0 * math.exp(-((dk2 / 0.11) ** 2))
    return math.radians(amp * hip), math.radians(amp * knee)


def _leg(hip: np.ndarray, h: float, hip_flex: float, knee_flex: float):
    thigh, shank = (HIP_Z - KNEE_Z) * h, (KNEE_Z - ANKLE_Z) * h
    knee = hip + thigh * np.array([math.sin(hip_flex), 0.0, -math.cos(hip_flex)])
    a = hip_flex - knee_flex
    ankle = knee + shank * np.array([math.sin(a), 0.0, -math.cos(a)])
    return knee, ankle


def walking_legs(body: Body, phase: float, speed: float):
    """A walker's legs in their frame: hip points, (knee, ankle) per leg (left, right), the
    pelvis height that keeps the lower foot on the floor, and the legs' (hip, knee) flexions."""
    h = body.height
    amp = min(1.2, speed / REF_SPEED)
    angles = [_gait_angles((phase + 0.5 * i) % 1.0, amp) for i in range(2)]
    if amp == 0.0:
        angles = [(0.0, math.radians(3.0))] * 2
    sides = (1.0, -1.0)
    legs = [
        _leg(np.array([0.0, s * HIP_W * h / 2, 0.0]), h, *a)
        for s, a in zip(sides, angles, strict=True)
    ]
    pelvis_z = ANKLE_Z * h - min(leg[1][2] for leg in legs)
    hip_pts = [np.array([0.0, s * HIP_W * h / 2, pelvis_z]) for s in sides]
    legs = [(k + [0, 0, pelvis_z], a + [0, 0, pelvis_z]) for k, a in legs]
    return hip_pts, legs, pelvis_z, angles


def _foot_centre(ankle: np.ndarray, h: float) -> np.ndarray:
    return ankle + [0.3 * FOOT_L * h, 0.0, -0.5 * ANKLE_Z * h]


def human_pose(
    body: Body,
    *,
    mode: str = "walk",
    phase: float = 0.0,
    speed: float = 0.0,
    lean: float = 0.0,
    hands: tuple[np.ndarray, np.ndarray] | None = None,
    feet: tuple[np.ndarray, np.ndarray] | None = None,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Segment poses (centre, rotation) of a person in their own frame (origin on the floor
    under the pelvis, x forward, y left): walking at ``phase``/``speed`` or sitting
    (``mode="sit"``, pelvis at SEAT_Z), trunk leaning ``lean`` forward, hands on ``hands``
    (left, right; arm IK) or swinging, seated feet on ``feet``."""
    h, g = body.height, body.girth
    amp = min(1.2, speed / REF_SPEED) if mode == "walk" else 0.0
    sides = (1.0, -1.0)
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    if mode == "walk":
        hip_pts, legs, pelvis_z, angles = walking_legs(body, phase, speed)
    elif mode == "sit":
        pelvis_z = SEAT_Z + 0.06
        hip_pts = [np.array([0.05, s * HIP_W * h / 2, pelvis_z]) for s in sides]
        legs = []
        for i, hp in enumerate(hip_pts):
            knee = hp + np.array([(HIP_Z - KNEE_Z) * h, 0.0, 0.0])
            foot = feet[i] if feet is not None else knee + [0.1, 0.0, -0.4]
            _, ankle = two_link_ik(knee, foot, (KNEE_Z - ANKLE_Z) * h, 1e-3, np.array([1.0, 0, 0]))
            legs.append((knee, ankle))
    else:
        raise ValueError(f"mode must be 'walk' or 'sit', got {mode!r}")
    for name, hp, (knee, ankle) in zip(("l", "r"), hip_pts, legs, strict=True):
        out[f"thigh_{name}"] = _bone(hp, knee)
        out[f"shank_{name}"] = _bone(knee, ankle)
        out[f"foot_{name}"] = (_foot_centre(ankle, h), np.eye(3))
    pelvis = np.array([hip_pts[0][0], 0.0, pelvis_z])
    out["pelvis"] = (pelvis, np.eye(3))
    trunk = _rot_y(lean if mode == "walk" else -math.radians(5.0))
    up = (SHOULDER_Z - HIP_Z) * h
    chest = pelvis + trunk @ np.array([0.0, 0.0, 0.55 * up])
    out["torso"] = (chest, trunk)
    neck = pelvis + trunk @ np.array([0.0, 0.0, up + 0.02 * h])
    head = pelvis + trunk @ np.array([0.0, 0.0, up + (1.0 - SHOULDER_Z) * h * 0.62])
    out["neck"] = _bone(neck - trunk @ [0, 0, 0.03 * h], neck + trunk @ [0, 0, 0.03 * h])
    out["head"] = (head, trunk)
    for i, (name, s) in enumerate(zip(("l", "r"), sides, strict=True)):
        shoulder = pelvis + trunk @ np.array([0.0, s * (SHOULDER_W * h / 2 - 0.04 * g), up])
        if hands is not None:
            pole = np.array([-1.0, s * 0.6, -0.4])
            elbow, hand = two_link_ik(shoulder, hands[i], UPPER_ARM * h, FOREARM * h + 0.02, pole)
        else:
            swing = -0.6 * (angles[i][0] - math.radians(10.0 * amp)) if mode == "walk" else 0.2
            a1 = swing + lean
            elbow = shoulder + UPPER_ARM * h * np.array([math.sin(a1), s * 0.08, -math.cos(a1)])
            a2 = a1 + math.radians(15.0 + 15.0 * amp) if mode == "walk" else math.radians(80.0)
            hand = elbow + (FOREARM * h + 0.02) * np.array([math.sin(a2), 0.0, -math.cos(a2)])
        out[f"upper_{name}"] = _bone(shoulder, elbow)
        out[f"fore_{name}"] = _bone(elbow, hand)
        out[f"hand_{name}"] = (
            hand + (hand - elbow) / np.linalg.norm(hand - elbow) * 0.04,
            np.eye(3),
        )
    return out


# --- poses of each class --------------------------------------------------------------------------
def _transform(poses, pos: np.ndarray, rot: np.ndarray, prefix: str = ""):
    return {prefix + k: (rot @ p + pos, rot @ r) for k, (p, r) in poses.items()}


def _wheelchair_parts(person: MobilityPerson, state: PersonState) -> dict:
    """The chair's frame, turning rear wheels and casters, chair frame (origin on the floor)."""
    r = person.wheel_radius
    spin = state.distance / r
    cspin = state.distance / CASTER_RADIUS
    parts = {"chair": (np.zeros(3), np.eye(3))}
    for name, s in (("l", 1.0), ("r", -1.0)):
        axle = np.array([AXLE_X, s * CHAIR_TRACK, r])
        parts[f"wheel_{name}"] = (axle, _rot_y(spin) @ _axle_rot())
        parts[f"caster_{name}"] = (
            np.array([CASTER_X, s * (CHAIR_TRACK - 0.06), CASTER_RADIUS]),
            _rot_y(cspin) @ _axle_rot(),
        )
    return parts


def _axle_rot() -> np.ndarray:
    """Cylinder z axis along the world y axis (a wheel's axle)."""
    return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def _rim_hand(person: MobilityPerson, phase: float, side: float) -> np.ndarray:
    """A wheelchair user's hand on (push) or above (recovery) the push rim, chair frame."""
    r = person.wheel_radius - 0.03
    push = 0.45
    if phase < push:
        psi = math.radians(-30.0 + 75.0 * phase / push)
        lift = 0.0
    else:
        f = (phase - push) / (1.0 - push)
        psi = math.radians(45.0 - 75.0 * f)
        lift = 0.08 * math.sin(math.pi * f)
    axle = np.array([AXLE_X, side * (CHAIR_TRACK + 0.035), person.wheel_radius])
    return axle + np.array(
        [(r + lift) * math.sin(psi), side * lift * 0.5, (r + lift) * math.cos(psi)]
    )


def segment_poses(person: MobilityPerson, state: PersonState) -> dict:
    """World poses (centre, rotation) of every segment of ``person`` in ``state``."""
    rot = _rot_z(state.heading)
    pos = np.array([state.xy[0], state.xy[1], 0.0])
    b, cls = person.body, person.cls
    if cls == "pedestrian":
        local = human_pose(b, phase=state.phase, speed=state.speed)
    elif cls == "wheelchair":
        moving = state.speed > 0.0
        hands = tuple(
            _rim_hand(person, state.phase, s) if moving else np.array([0.3, s * 0.2, 0.62])
            for s in (1.0, -1.0)
        )
        feet = tuple(np.array([0.52, s * 0.1, 0.13]) for s in (1.0, -1.0))
        local = human_pose(b, mode="sit", hands=hands, feet=feet)
        local.update(_wheelchair_parts(person, state))
    elif cls == "push_wheelchair":
        occ = person.occupant
        lap = tuple(np.array([0.3, s * 0.15, 0.62]) for s in (1.0, -1.0))
        feet = tuple(np.array([0.52, s * 0.1, 0.13]) for s in (1.0, -1.0))
        local = human_pose(occ, mode="sit", hands=lap, feet=feet)
        local.update(_wheelchair_parts(person, state))
        back = np.array([-PUSHER_BEHIND, 0.0, 0.0])
        grips = tuple(HANDLE * [1.0, s, 1.0] - back for s in (1.0, -1.0))
        pusher = human_pose(b, phase=state.phase, speed=state.speed, lean=0.1, hands=grips)
        local.update(_transform(pusher, back, np.eye(3), "p_"))
    elif cls == "crutches":
        _, legs, _, _ = walking_legs(b, state.phase, state.speed)
        hands, crutches = [], {}
        for i, (name, s) in enumerate((("l", 1.0), ("r", -1.0))):
            # Each crutch moves with the opposite leg: its tip leads that foot.
            foot_x = float(_foot_centre(legs[1 - i][1], b.height)[0])
            lift = 0.05 * max(0.0, math.sin(2.0 * math.pi * (state.phase + 0.5 * (1 - i))))
            tip = np.array([foot_x + 0.15, s * (HIP_W * b.height / 2 + CRUTCH_OUT), 0.02 + lift])
            grip = np.array([0.12 + 0.3 * foot_x, s * (SHOULDER_W * b.height / 2 + 0.02),
                             0.485 * b.height])  # fmt: skip
            axis = (grip - tip) / np.linalg.norm(grip - tip)
            top = grip + 0.2 * axis
            crutches[f"crutch_{name}"] = _bone(tip, top)
            hands.append(grip)
        local = human_pose(b, phase=state.phase, speed=state.speed, lean=LEAN["crutches"],
                           hands=tuple(hands))  # fmt: skip
        local.update(crutches)
    elif cls == "walking_frame":
        if person.rollator or state.speed == 0.0:
            ahead, lift = FRAME_AHEAD, 0.0
        else:  # a standard frame: lifted and put forward during 30 % of each stride
            f = state.phase
            # From a quarter stride behind its mean place to a quarter ahead while lifted, back
            # while it stands and the person walks up to it: continuous over the cycle.
            saw = f / 0.3 if f < 0.3 else 1.0 - (f - 0.3) / 0.7
            ahead = FRAME_AHEAD + 0.25 * stride_length(b.height, state.speed) * (saw - 0.5)
            lift = FRAME_LIFT * math.sin(math.pi * f / 0.3) if f < 0.3 else 0.0
        grip_z = 0.49 * b.height
        grips = tuple(np.array([ahead, s * FRAME_HALF_WIDTH, grip_z + lift]) for s in (1.0, -1.0))
        local = human_pose(b, phase=state.phase, speed=state.speed, lean=LEAN["walking_frame"],
                           hands=grips)  # fmt: skip
        local["frame"] = (np.array([ahead, 0.0, lift]), np.eye(3))
    else:  # pragma: no cover - MobilityPerson validates the class
        raise ValueError(cls)
    return _transform(local, pos, rot)


# --- MJCF ---------------------------------------------------------------------------------------
def _material(spec: mujoco.MjSpec, name: str, rgb, *, pattern: str = "plain", rgb2=None) -> str:
    mat = spec.add_material(name=name)
    if pattern == "plain":
        mat.rgba = [*rgb, 1.0]
        return name
    builtin = {
        "checker": mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        "gradient": mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        "speckle": mujoco.mjtBuiltin.mjBUILTIN_FLAT,
    }[pattern]
    kwargs = {}
    if pattern == "speckle":
        kwargs = dict(mark=mujoco.mjtMark.mjMARK_RANDOM, random=0.08, markrgb=list(rgb2))
    spec.add_texture(
        name=f"{name}_tex", type=mujoco.mjtTexture.mjTEXTURE_CUBE, builtin=builtin,
        rgb1=list(rgb), rgb2=list(rgb2 if rgb2 is not None else rgb), width=32, height=32,
        **kwargs,
    )  # fmt: skip
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"{name}_tex"
    mat.texrepeat = [4.0, 4.0] if pattern == "checker" else [1.0, 1.0]
    mat.rgba = [1.0, 1.0, 1.0, 1.0]
    return name


def _geom(body, name: str, gtype, size, *, material=None, rgba=None, pos=None, quat=None,
          fromto=None) -> None:  # fmt: skip
    g = body.add_geom(name=name, type=gtype, size=list(size) + [0.0] * (3 - len(size)))
    g.contype, g.conaffinity, g.group = 0, 0, GEOM_GROUP
    if material is not None:
        g.material = material
    if rgba is not None:
        g.rgba = [*rgba, 1.0]
    if fromto is not None:
        g.fromto = list(fromto)
    if pos is not None:
        g.pos = list(pos)
    if quat is not None:
        g.quat = list(quat)


CAP, SPH, BOX, CYL, ELL = (
    mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_BOX,
    mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_ELLIPSOID,
)  # fmt: skip


def _add_human(spec, prefix: str, b: Body) -> list[str]:
    h, g = b.height, b.girth
    shirt = _material(spec, f"{prefix}shirt", b.shirt, pattern=b.pattern, rgb2=b.shirt2)
    trousers = _material(spec, f"{prefix}trousers", b.trousers)
    skin = _material(spec, f"{prefix}skin", b.skin)
    shoes = _material(spec, f"{prefix}shoes", b.shoes)
    names = []

    def seg(name: str):
        body = spec.worldbody.add_body(name=f"{prefix}{name}", mocap=True)
        names.append(f"{prefix}{name}")
        return body

    up = (SHOULDER_Z - HIP_Z) * h
    _geom(seg("pelvis"), f"{prefix}pelvis", ELL, [0.1 * g, HIP_W * h / 2 + 0.03 * g, 0.09],
          material=trousers)  # fmt: skip
    _geom(seg("torso"), f"{prefix}torso", ELL,
          [0.11 * g, SHOULDER_W * h / 2 * (0.8 + 0.1 * g), 0.55 * up], material=shirt)  # fmt: skip
    _geom(seg("neck"), f"{prefix}neck", CAP, [0.045 * g, 0.03 * h], material=skin)
    head = seg("head")
    r_head = 0.062 * h
    _geom(head, f"{prefix}head", ELL, [r_head * 0.95, r_head * 0.85, r_head * 1.08], material=skin)
    if b.hair is not None:
        hair = _material(spec, f"{prefix}hair", b.hair)
        _geom(head, f"{prefix}hair", ELL, [r_head * 0.98, r_head * 0.9, r_head * 0.8],
              material=hair, pos=[-0.012, 0.0, 0.03])  # fmt: skip
    for s in ("l", "r"):
        _geom(seg(f"thigh_{s}"), f"{prefix}thigh_{s}", CAP,
              [0.07 * g, (HIP_Z - KNEE_Z) * h / 2 - 0.02], material=trousers)  # fmt: skip
        _geom(seg(f"shank_{s}"), f"{prefix}shank_{s}", CAP,
              [0.05 * g, (KNEE_Z - ANKLE_Z) * h / 2 - 0.02], material=trousers)  # fmt: skip
        _geom(seg(f"foot_{s}"), f"{prefix}foot_{s}", BOX,
              [FOOT_L * h / 2, 0.045, ANKLE_Z * h / 2], material=shoes)  # fmt: skip
        _geom(seg(f"upper_{s}"), f"{prefix}upper_{s}", CAP, [0.045 * g, UPPER_ARM * h / 2 - 0.02],
              material=shirt)  # fmt: skip
        _geom(seg(f"fore_{s}"), f"{prefix}fore_{s}", CAP, [0.037 * g, FOREARM * h / 2 - 0.01],
              material=shirt if b.long_sleeves else skin)  # fmt: skip
        _geom(seg(f"hand_{s}"), f"{prefix}hand_{s}", ELL, [0.045, 0.025, 0.05], material=skin)
    return names


def _ring(body, name: str, radius: float, thickness: float, z: float, material, n: int) -> None:
    """A torus (tyre, push rim) as ``n`` capsules around the body's z axis at height ``z``."""
    for k in range(n):
        a0, a1 = 2 * math.pi * k / n, 2 * math.pi * (k + 1) / n
        p0 = [radius * math.cos(a0), radius * math.sin(a0), z]
        p1 = [radius * math.cos(a1), radius * math.sin(a1), z]
        _geom(body, f"{name}{k}", CAP, [thickness], material=material, fromto=[*p0, *p1])


def _add_wheelchair(spec, prefix: str, person: MobilityPerson) -> list[str]:
    frame = _material(spec, f"{prefix}chair_frame", person.aid_rgb)
    seat = _material(spec, f"{prefix}chair_seat", (0.08, 0.08, 0.1))
    tyre = _material(spec, f"{prefix}tyre", (0.05, 0.05, 0.05))
    rim = _material(spec, f"{prefix}rim", (0.75, 0.75, 0.78))
    r = person.wheel_radius
    chair = spec.worldbody.add_body(name=f"{prefix}chair", mocap=True)
    _geom(chair, f"{prefix}seat", BOX, [0.22, 0.22, 0.025], material=seat, pos=[0.17, 0, SEAT_Z])
    _geom(
        chair, f"{prefix}back", BOX, [0.02, 0.22, 0.2], material=seat, pos=[-0.08, 0, SEAT_Z + 0.22]
    )
    for s in (1.0, -1.0):
        y = s * 0.23
        for a, b in (
            ([-0.1, y, SEAT_Z - 0.05], [HANDLE[0], y, HANDLE[2]]),  # back post + handle
            ([-0.1, y, SEAT_Z - 0.05], [0.4, y, SEAT_Z - 0.05]),  # seat rail
            ([0.4, y, SEAT_Z - 0.05], [0.5, y, 0.12]),  # front hanger to the footrest
            ([CASTER_X, y, SEAT_Z - 0.05], [CASTER_X, y, 2 * CASTER_RADIUS]),  # caster fork
            ([AXLE_X, y, r], [AXLE_X, s * CHAIR_TRACK, r]),  # axle
            ([-0.02, y, SEAT_Z + 0.2], [0.3, y, SEAT_Z + 0.2]),  # armrest
        ):
            _geom(chair, f"{prefix}tube_{len(chair.geoms)}", CAP, [0.013], material=frame,
                  fromto=[*a, *b])  # fmt: skip
        _geom(chair, f"{prefix}footrest_{int(s)}", BOX, [0.07, 0.09, 0.01], material=frame,
              pos=[0.53, s * 0.11, 0.11])  # fmt: skip
    names = [f"{prefix}chair"]
    for side in ("l", "r"):
        w = spec.worldbody.add_body(name=f"{prefix}wheel_{side}", mocap=True)
        names.append(w.name)
        _ring(w, f"{prefix}tyre_{side}", r - 0.016, 0.016, 0.0, tyre, 20)
        _geom(w, f"{prefix}hub_{side}", CYL, [0.03, 0.03], material=rim)
        for k in range(6):  # spokes (seen through, as on a real wheel) show the rotation
            a = math.pi * k / 6
            e = (r - 0.03) * np.array([math.cos(a), math.sin(a), 0.0])
            _geom(w, f"{prefix}spoke_{side}{k}", CAP, [0.004], material=rim, fromto=[*-e, *e])
        out = 0.035 if side == "l" else -0.035
        _ring(w, f"{prefix}rim_{side}", r - 0.03, 0.008, out, rim, 16)  # the push rim
        c = spec.worldbody.add_body(name=f"{prefix}caster_{side}", mocap=True)
        names.append(c.name)
        _geom(c, f"{prefix}caster_{side}", CYL, [CASTER_RADIUS, 0.015], material=tyre)
    return names


def _add_crutches(spec, prefix: str, person: MobilityPerson) -> list[str]:
    mat = _material(spec, f"{prefix}crutch", person.aid_rgb)
    grip = _material(spec, f"{prefix}crutch_grip", (0.1, 0.1, 0.1))
    names = []
    h = person.body.height
    for s in ("l", "r"):
        c = spec.worldbody.add_body(name=f"{prefix}crutch_{s}", mocap=True)
        names.append(c.name)
        length = 0.485 * h + 0.2  # tip to cuff (the bone's length; see segment_poses)
        _geom(c, f"{prefix}crutch_{s}", CAP, [0.012, length / 2 - 0.012], material=mat)
        _geom(c, f"{prefix}crutch_tip_{s}", CYL, [0.02, 0.02], material=grip,
              pos=[0, 0, -length / 2 + 0.02])  # fmt: skip
        _geom(c, f"{prefix}crutch_grip_{s}", CAP, [0.015], material=grip,
              fromto=[0, 0, length / 2 - 0.2, 0.1, 0, length / 2 - 0.2])  # fmt: skip
        _geom(c, f"{prefix}crutch_cuff_{s}", CYL, [0.04, 0.03], material=mat,
              pos=[0.03, 0, length / 2 - 0.03])  # fmt: skip
    return names


def _add_frame(spec, prefix: str, person: MobilityPerson) -> list[str]:
    mat = _material(spec, f"{prefix}frame", person.aid_rgb)
    dark = _material(spec, f"{prefix}frame_grip", (0.08, 0.08, 0.08))
    f = spec.worldbody.add_body(name=f"{prefix}frame", mocap=True)
    z = 0.49 * person.body.height
    w, front, back = FRAME_HALF_WIDTH, 0.25, -0.08
    foot = 0.06 if person.rollator else 0.01
    for s in (1.0, -1.0):
        y = s * w
        for a, b in (
            ([front, y, foot], [front - 0.03, y, z]),  # front leg
            ([back, y, foot], [back + 0.03, y, z]),  # rear leg
            ([back + 0.03, y, z], [front - 0.03, y, z]),  # side rail / grip
        ):
            _geom(f, f"{prefix}frame_{len(f.geoms)}", CAP, [0.013], material=mat, fromto=[*a, *b])
        _geom(f, f"{prefix}grip_{int(s)}", CAP, [0.02], material=dark,
              fromto=[-0.02, y, z + 0.01, 0.1, y, z + 0.01])  # fmt: skip
        if person.rollator:
            for x in (front, back):
                _geom(f, f"{prefix}fwheel_{len(f.geoms)}", CYL, [0.06, 0.012], material=dark,
                      pos=[x, y, 0.06], quat=[0.7071068, 0.7071068, 0, 0])  # fmt: skip
    _geom(f, f"{prefix}frame_cross", CAP, [0.013], material=mat,
          fromto=[front - 0.02, w, 0.6 * z, front - 0.02, -w, 0.6 * z])  # fmt: skip
    if person.rollator:
        _geom(f, f"{prefix}frame_seat", BOX, [0.12, w - 0.02, 0.01], material=dark,
              pos=[0.08, 0, 0.6 * z])  # fmt: skip
    return [f.name]


def person_prefix(index: int) -> str:
    return f"{PREFIX}{index}_"


def add_mobility_person(spec: mujoco.MjSpec, index: int, person: MobilityPerson) -> list[str]:
    """Add person ``index`` to ``spec`` (before compiling): mocap bodies for every segment, their
    geoms named ``ma<index>_...``. Returns the segment body names."""
    prefix = person_prefix(index)
    human = person.occupant if person.cls == "push_wheelchair" else person.body
    names = _add_human(spec, prefix, human)
    if person.cls in ("wheelchair", "push_wheelchair"):
        names += _add_wheelchair(spec, prefix, person)
    if person.cls == "push_wheelchair":
        names += _add_human(spec, prefix + "p_", person.body)
    elif person.cls == "crutches":
        names += _add_crutches(spec, prefix, person)
    elif person.cls == "walking_frame":
        names += _add_frame(spec, prefix, person)
    return names


def instance_of_geoms(model: mujoco.MjModel) -> np.ndarray:
    """Person index of every geom of ``model`` (-1 for geoms that are not a person's)."""
    out = np.full(model.ngeom, -1, dtype=np.int32)
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if name.startswith(PREFIX) and "_" in name:
            head = name[len(PREFIX) : name.index("_")]
            if head.isdigit():
                out[g] = int(head)
    return out


class MobilityPeople:
    """The people of a compiled model and their motion: writes every segment's mocap pose."""

    def __init__(self, model: mujoco.MjModel, people: list[MobilityPerson] | tuple) -> None:
        self.people = tuple(people)
        self._mocap: list[dict[str, int]] = []
        for k in range(len(self.people)):
            prefix = person_prefix(k)
            ids: dict[str, int] = {}
            for b in range(model.nbody):
                name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or ""
                if name.startswith(prefix) and model.body_mocapid[b] >= 0:
                    ids[name[len(prefix) :]] = int(model.body_mocapid[b])
            if not ids:
                raise KeyError(f"model has no mocap bodies of person {k} (add_mobility_person)")
            self._mocap.append(ids)
        self.geom_instance = instance_of_geoms(model)

    def apply(self, data: mujoco.MjData, states: list[PersonState | None] | tuple) -> None:
        """Set every segment's mocap pose from the people's states (then ``mj_forward`` or
        ``mj_kinematics`` places the geoms); a state of None hides that person (:meth:`hide`)
        without computing a pose."""
        if len(states) != len(self.people):
            raise ValueError(f"{len(self.people)} people but {len(states)} states")
        quat = np.empty(4)
        for k, (person, state, ids) in enumerate(zip(self.people, states, self._mocap,
                                                     strict=True)):  # fmt: skip
            if state is None:
                self.hide(data, k)
                continue
            for name, (p, r) in segment_poses(person, state).items():
                mid = ids[name]
                data.mocap_pos[mid] = p
                mujoco.mju_mat2Quat(quat, np.ascontiguousarray(r).reshape(-1))
                data.mocap_quat[mid] = quat

    def hide(self, data: mujoco.MjData, index: int) -> None:
        """Move person ``index`` far below the floor (out of every view)."""
        for mid in self._mocap[index].values():
            data.mocap_pos[mid] = [0.0, 0.0, -100.0]
