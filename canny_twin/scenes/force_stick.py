"""The simulated force stick: a person's hand pressing the shell through a real MuJoCo contact.

The thesis' force stick (Sec. 3.5.1, Fig. 3.6) is a wooden stick with a pressure sensor that an
experimenter pressed against the shell while a second one drove the robot; motion capture gave
the impact point and direction. Here the stick is a light body with a rounded (sphere) tip on
three world slide joints, gravity-compensated, held by a *hand impedance*: per axis a spring
``HAND_STIFFNESS`` towards a target point and a damper ``HAND_DAMPING`` on the velocity relative
to the target's velocity. Both run inside MuJoCo at the physics rate: the spring's target is an
integrator actuator state (``act``), set to the exact target once per 50 Hz control step and
moved on by the target's velocity (its ``ctrl``) within the step, so the target follows the
driving robot smoothly instead of jumping every 20 ms.

Force control follows from the impedance: with the target a depth ``F_d / HAND_STIFFNESS`` inside
the shell along the push direction, the tip presses with about ``F_d``. The profile is only the
*command*; the ground truth is the contact itself: a MuJoCo ``contact`` sensor on the
(tip, shell) pair reports the net contact force on the shell and the contact point in the world
frame (no Python per physics step), which :meth:`ForceStick.ground_truth` rotates into the F/T
sensor frame, wrench = (F, r x F) about the sensor origin.

A press is approach, press (rise, a hold with a smooth random variation, release), retreat; the
stick is parked far above the scene between presses. Impact points are drawn where a person
reaches (side faces 0.4 to 1.2 m above the floor, and the top), directions within a cone inside
the tip's friction cone, so the tip does not slide.

Tipping: Canny stands on three wheels 0.175 m from its centre, so its support triangle has an
inradius of only 8.75 cm; the restoring moment is m g e = 28 N m, and a 25 N horizontal push
1.2 m above the floor towards a triangle edge tips the twin over (measured). A person pushing a
robot does not shove it over, so each press' force is capped such that its largest tipping moment
about a support edge stays a safe fraction of m g e (lower in motion, where the base's own
acceleration adds up to m a h_com).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from canny_twin.robot import constants as C
from canny_twin.robot.model import total_robot_mass

# --- names and physical numbers --------------------------------------------------------------
STICK_BODY = "force_stick"
STICK_TIP_GEOM = "force_stick_tip"
STICK_ROD_GEOM = "force_stick_rod"
STICK_JOINTS = ("force_stick_x", "force_stick_y", "force_stick_z")
STICK_SPRINGS = ("force_stick_spring_x", "force_stick_spring_y", "force_stick_spring_z")
STICK_DAMPERS = ("force_stick_damper_x", "force_stick_damper_y", "force_stick_damper_z")
STICK_PAIR = "force_stick_shell"
STICK_SENSOR = "force_stick_contact"

STICK_HOME = (0.0, 0.0, 4.0)  # parking place, far above anything it could touch, m
TIP_RADIUS = 0.015  # rounded tip, m
ROD_LENGTH = 0.45  # visual only, m
STICK_MASS = 0.1  # the wooden stick (the hand behind it acts through the arm's compliance), kg
HAND_STIFFNESS = 500.0  # N/m: a relaxed human arm is a few hundred to a thousand N/m
HAND_DAMPING = 2.0 * math.sqrt(HAND_STIFFNESS * STICK_MASS)  # critical in free motion, N s/m
TIP_FRICTION = 0.8  # rubber tip on acrylic/aluminium
TIP_SOLREF = (0.004, 1.0)  # stiff contact (>= 2 physics steps)
STICK_IMPRATIO = 10.0  # friction-to-normal impedance ratio: a pressed tip does not creep
MAX_PUSH_FORCE = 50.0  # thesis Sec. 3.5.1: forces between 0 and about 50 N

# Support triangle of the three wheels and the tipping budget (see the module docstring).
SUPPORT_INRADIUS = C.WHEEL_DISTANCE * math.cos(math.pi / 3.0)
SUPPORT_EDGE_NORMALS = tuple(a + math.pi for a in C.WHEEL_ANGLES)  # opposite each wheel
RESTORING_MOMENT = total_robot_mass() * C.GRAVITY * SUPPORT_INRADIUS  # N m
TIP_BUDGET_REST = 0.7  # fraction of RESTORING_MOMENT a push may use at rest
TIP_BUDGET_MOTION = 0.55  # in motion (the base's acceleration uses a part of the rest)

_FACE_HALF_WIDTH = 0.5 * C.SHELL_CIRCUMRADIUS  # half the side length of the hexagon


# --- the model -----------------------------------------------------------------------------------
def add_force_stick(spec: mujoco.MjSpec) -> None:
    """Add the stick, its hand impedance, the tip-shell contact pair and contact sensor to a
    scene spec (before compiling)."""
    body = spec.worldbody.add_body(name=STICK_BODY, pos=list(STICK_HOME), gravcomp=1.0)
    for name, axis in zip(STICK_JOINTS, np.eye(3), strict=True):
        body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis.tolist())
    body.add_geom(
        name=STICK_TIP_GEOM,
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[TIP_RADIUS, 0.0, 0.0],
        mass=STICK_MASS,
        contype=0,
        conaffinity=0,  # only the explicit pair with the shell
        group=1,
        rgba=[0.9, 0.4, 0.1, 1.0],
    )
    body.add_geom(
        name=STICK_ROD_GEOM,
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[0.6 * TIP_RADIUS, 0.5 * ROD_LENGTH, 0.0],
        pos=[0.0, 0.0, 0.5 * ROD_LENGTH],
        contype=0,
        conaffinity=0,
        group=1,
        density=0.0,
        rgba=[0.6, 0.45, 0.25, 1.0],
    )
    for joint, spring, damper in zip(STICK_JOINTS, STICK_SPRINGS, STICK_DAMPERS, strict=True):
        act = spec.add_actuator(name=spring, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.dyntype = mujoco.mjtDyn.mjDYN_INTEGRATOR  # act = target position, ctrl = its rate
        act.gainprm[0] = HAND_STIFFNESS
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        act.biasprm[:3] = [0.0, -HAND_STIFFNESS, 0.0]
        act = spec.add_actuator(name=damper, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.gainprm[0] = HAND_DAMPING  # force = kv (ctrl - qvel): damping relative to target
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        act.biasprm[:3] = [0.0, 0.0, -HAND_DAMPING]
    spec.add_pair(
        name=STICK_PAIR,
        geomname1=STICK_TIP_GEOM,
        geomname2=C.SHELL_GEOM,  # geom2: the sensor reports the force on the shell
        condim=3,
        friction=[TIP_FRICTION, TIP_FRICTION, 0.005, 0.0001, 0.0001],
        solref=list(TIP_SOLREF),
    )
    sensor = spec.add_sensor(
        name=STICK_SENSOR,
        type=mujoco.mjtSensor.mjSENS_CONTACT,
        objtype=mujoco.mjtObj.mjOBJ_GEOM,
        objname=STICK_TIP_GEOM,
        reftype=mujoco.mjtObj.mjOBJ_GEOM,
        refname=C.SHELL_GEOM,
    )
    fields = mujoco.mjtConDataField
    sensor.intprm[:3] = [
        sum(
            1 << int(f)
            for f in (fields.mjCONDATA_FOUND, fields.mjCONDATA_FORCE, fields.mjCONDATA_POS)
        ),
        3,  # reduce="netforce": net force on geom2 and its point, world frame
        1,
    ]
    # MuJoCo's soft friction lets a loaded tip creep along the surface (about 1 cm/s at a 20 deg
    # push); a higher impratio stiffens friction relative to the normal direction, and with
    # elliptic cones it stays stable on the vibrating shell (pyramidal cones chatter there). The
    # wheels' floor contacts are frictionless (condim 1), so the stick's pair is the only
    # contact these options change.
    spec.option.impratio = STICK_IMPRATIO
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    key = spec.key(C.HOME_KEY)
    key.qpos = list(key.qpos) + [0.0, 0.0, 0.0]


# --- presses -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PressConfig:
    """How the person presses: timing, force and where (all ranges are uniform draws)."""

    idle_s: tuple[float, float] = (0.6, 1.6)
    """Pause with the stick away between presses, s."""
    approach_s: tuple[float, float] = (0.2, 0.4)
    """From the start gap to touching the shell, s."""
    retreat_s: tuple[float, float] = (0.15, 0.35)
    """From letting go back to the start gap, s."""
    rise_s: tuple[float, float] = (0.15, 0.5)
    """Force rise from touch to the hold level, s."""
    hold_s: tuple[float, float] = (0.3, 1.6)
    """Hold with a smooth random variation, s."""
    release_s: tuple[float, float] = (0.15, 0.45)
    """Force release to zero, s."""
    peak_force: tuple[float, float] = (4.0, 36.0)
    """Hold level, N (then capped by MAX_PUSH_FORCE and the tipping budget)."""
    variation: float = 0.25
    """Relative amplitude of the hold's variation (two random sinusoids, 0.3 to 2 Hz)."""
    gap_m: tuple[float, float] = (0.06, 0.15)
    """Distance of the tip from the shell when approaching and after retreating, m."""
    height_m: tuple[float, float] = (0.4, 1.2)
    """Height of side impact points above the floor, m."""
    top_share: float = 0.15
    """Share of presses on the top face."""
    cone_deg: float = 25.0
    """Largest angle between the push and the inward surface normal (friction cone 38.7 deg)."""
    tip_budget: float | None = None
    """Fraction of the restoring moment a push may use; None: TIP_BUDGET_REST or _MOTION."""

    def __post_init__(self) -> None:
        for name in (
            "idle_s",
            "approach_s",
            "retreat_s",
            "rise_s",
            "hold_s",
            "release_s",
            "peak_force",
            "gap_m",
            "height_m",
        ):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi):
                raise ValueError(f"PressConfig.{name} must be a range 0 <= lo <= hi, got {lo, hi}")
        if min(self.approach_s[0], self.rise_s[0], self.release_s[0]) <= 0.0:
            raise ValueError("approach, rise and release must take a positive time")
        if not (self.height_m[0] > C.SHELL_BOTTOM and self.height_m[1] < C.SHELL_TOP):
            raise ValueError(f"PressConfig.height_m must lie on the shell, got {self.height_m}")
        if not 0.0 <= self.top_share <= 1.0:
            raise ValueError(f"PressConfig.top_share must be in [0, 1], got {self.top_share}")
        if not 0.0 <= self.cone_deg < math.degrees(math.atan(TIP_FRICTION)):
            raise ValueError("PressConfig.cone_deg must lie inside the friction cone")
        if self.peak_force[1] > MAX_PUSH_FORCE:
            raise ValueError(f"PressConfig.peak_force must stay <= {MAX_PUSH_FORCE} N")


@dataclass
class Press:
    """One press, planned per 50 Hz frame, in the sensor frame of the robot."""

    start: int
    """Frame at which the approach starts (after the idle pause)."""
    centre: np.ndarray
    """(3,) tip centre when just touching: surface point + TIP_RADIUS * outward normal."""
    direction: np.ndarray
    """(3,) unit push direction (into the shell)."""
    depth: np.ndarray
    """(L,) target depth along ``direction`` per frame from ``start``, m (negative: away)."""
    force: np.ndarray
    """(L,) commanded press force per frame from ``start``, N (0 in approach and retreat): the
    push in newtons, from which the depth of the press phase was derived."""
    point: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    """(3,) the planned impact point on the surface."""
    local: np.ndarray = field(init=False)
    """(L, 3) hand target per frame, sensor frame."""
    local_rate: np.ndarray = field(init=False)
    """(L, 3) its velocity relative to the robot, m/s."""

    def __post_init__(self) -> None:
        depth = np.asarray(self.depth, dtype=float)
        if np.shape(self.force) != depth.shape:
            raise ValueError(f"Press.force {np.shape(self.force)} must match depth {depth.shape}")
        rate = np.gradient(depth, 1.0 / C.CONTROL_HZ) if len(depth) > 1 else np.zeros_like(depth)
        self.local = self.centre + depth[:, None] * self.direction
        self.local_rate = rate[:, None] * self.direction

    @property
    def end(self) -> int:
        """First frame after the press (stick parked again)."""
        return self.start + len(self.depth)


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(bounds[0], bounds[1]))


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def tipping_moment_per_newton(point: np.ndarray, direction: np.ndarray) -> float:
    """Largest moment (N m per N) a push at ``point`` (sensor frame) along ``direction`` exerts
    about an edge of the wheels' support triangle, positive when it tips the robot over it."""
    p = np.array([point[0], point[1], point[2] + C.SENSOR_HEIGHT])  # floor frame
    worst = 0.0
    for angle in SUPPORT_EDGE_NORMALS:
        u = np.array([math.cos(angle), math.sin(angle), 0.0])
        axis = np.array([-u[1], u[0], 0.0])  # z x u: rotating about it moves the top to +u
        moment = float(np.cross(p - SUPPORT_INRADIUS * u, direction) @ axis)
        worst = max(worst, moment)
    return worst


def sample_impact(
    rng: np.random.Generator, config: PressConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A reachable impact point, its outward normal and a push direction (sensor frame)."""
    margin = 2.0 * TIP_RADIUS
    if rng.random() < config.top_share:
        # top face: a point well inside the hexagon (inradius minus a margin), pushed down
        r = (C.SHELL_INRADIUS - margin) * math.sqrt(rng.random()) * 0.9
        a = rng.uniform(-math.pi, math.pi)
        point = np.array([r * math.cos(a), r * math.sin(a), C.SHELL_TOP - C.SENSOR_HEIGHT])
        normal = np.array([0.0, 0.0, 1.0])
    else:
        face = C.SHELL_FACE_ANGLES[int(rng.integers(len(C.SHELL_FACE_ANGLES)))]
        normal = np.array([math.cos(face), math.sin(face), 0.0])
        along = rng.uniform(-1.0, 1.0) * (_FACE_HALF_WIDTH - margin)
        height = _uniform(rng, config.height_m) - C.SENSOR_HEIGHT
        tangent = np.array([-normal[1], normal[0], 0.0])
        point = C.SHELL_INRADIUS * normal + along * tangent + np.array([0.0, 0.0, height])
    # direction: the inward normal tilted by up to cone_deg (uniform over the cone's area)
    tilt = math.radians(config.cone_deg) * math.sqrt(rng.random())
    azimuth = rng.uniform(-math.pi, math.pi)
    inward = -normal
    helper = np.array([0.0, 0.0, 1.0]) if abs(inward[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(inward, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(inward, e1)
    direction = math.cos(tilt) * inward + math.sin(tilt) * (
        math.cos(azimuth) * e1 + math.sin(azimuth) * e2
    )
    return point, normal, direction


def force_profile(rng: np.random.Generator, config: PressConfig, cap: float) -> np.ndarray:
    """Commanded force per frame of one press phase (rise, varying hold, release), N."""
    dt = 1.0 / C.CONTROL_HZ
    rise, hold, release = (
        _uniform(rng, b) for b in (config.rise_s, config.hold_s, config.release_s)
    )
    n = max(3, round((rise + hold + release) / dt))
    t = np.arange(1, n + 1) * dt
    envelope = _smoothstep(t / rise) * _smoothstep((rise + hold + release - t) / release)
    phases = rng.uniform(0.0, 2.0 * math.pi, 2)
    freqs = rng.uniform(0.3, 2.0, 2)
    amps = rng.uniform(0.0, config.variation, 2)
    variation = 1.0 + np.sum(
        amps[:, None] * np.sin(2.0 * math.pi * freqs[:, None] * t + phases[:, None]), axis=0
    )
    peak = min(_uniform(rng, config.peak_force), cap / (1.0 + float(amps.sum())))
    return np.clip(peak * envelope * variation, 0.0, cap)


def sample_press(
    rng: np.random.Generator, config: PressConfig, start_frame: int, *, moving: bool
) -> Press:
    """The next press: idle pause, approach, press with a force profile, retreat."""
    dt = 1.0 / C.CONTROL_HZ
    point, normal, direction = sample_impact(rng, config)
    budget = config.tip_budget
    if budget is None:
        budget = TIP_BUDGET_MOTION if moving else TIP_BUDGET_REST
    per_newton = tipping_moment_per_newton(point, direction)
    cap = MAX_PUSH_FORCE
    if per_newton > 0.0:
        cap = min(cap, budget * RESTORING_MOMENT / per_newton)
    force = force_profile(rng, config, cap)
    gap = _uniform(rng, config.gap_m)
    n_app = max(2, round(_uniform(rng, config.approach_s) / dt))
    n_ret = max(2, round(_uniform(rng, config.retreat_s) / dt))
    # a cubic ease-in: the tip arrives with almost no speed, so touching adds no impact spike
    approach = -gap * (1.0 - np.arange(1, n_app + 1) / n_app) ** 3
    retreat = -gap * _smoothstep(np.arange(1, n_ret + 1) / n_ret)
    depth = np.concatenate([approach, force / HAND_STIFFNESS, retreat])
    commanded = np.concatenate([np.zeros(n_app), force, np.zeros(n_ret)])
    idle = round(_uniform(rng, config.idle_s) / dt)
    # The target depth is measured along the push from the touching tip centre.
    return Press(
        start=start_frame + idle,
        centre=point + TIP_RADIUS * normal,
        direction=direction,
        depth=depth,
        force=commanded,
        point=point,
    )


# --- runtime -------------------------------------------------------------------------------------
class ForceStick:
    """Drives the stick of a compiled model and reads the contact's ground truth.

    Args:
        model, data: a model built with :func:`add_force_stick`.
        tower_body, base_body, ft_site: ids of the robot's tower, base and F/T site (the sensor
            frame is the F/T site's position with the tower's axes, as ``CannyTwin.sensor_frame``).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        *,
        tower_body: int,
        base_body: int,
        ft_site: int,
        base_qvel: int,
    ) -> None:
        self.model, self.data = model, data
        obj = mujoco.mjtObj
        joints = [mujoco.mj_name2id(model, obj.mjOBJ_JOINT, n) for n in STICK_JOINTS]
        springs = [mujoco.mj_name2id(model, obj.mjOBJ_ACTUATOR, n) for n in STICK_SPRINGS]
        dampers = [mujoco.mj_name2id(model, obj.mjOBJ_ACTUATOR, n) for n in STICK_DAMPERS]
        sensor = mujoco.mj_name2id(model, obj.mjOBJ_SENSOR, STICK_SENSOR)
        if min(joints + springs + dampers + [sensor]) < 0:
            raise KeyError("model has no force stick: build it with add_force_stick(spec)")
        q0, v0 = int(model.jnt_qposadr[joints[0]]), int(model.jnt_dofadr[joints[0]])
        a0 = int(model.actuator_actadr[springs[0]])
        if [int(model.actuator_actadr[a]) for a in springs] != [a0, a0 + 1, a0 + 2]:
            raise ValueError("the stick's spring actuators must have consecutive act states")
        self._adr = (q0, v0, a0, int(model.sensor_adr[sensor]))
        self._bind()
        self._springs = np.array(springs)
        self._dampers = np.array(dampers)
        self._tower, self._base, self._site = tower_body, base_body, ft_site
        self._base_qvel = base_qvel
        self._rod = mujoco.mj_name2id(model, obj.mjOBJ_GEOM, STICK_ROD_GEOM)

    def _bind(self) -> None:
        """Persistent views of MjData for the hot loop (rebuilt after unpickling)."""
        q0, v0, a0, s0 = self._adr
        d = self.data
        self._qpos = d.qpos[q0 : q0 + 3]
        self._qvel = d.qvel[v0 : v0 + 3]
        self._act = d.act[a0 : a0 + 3]
        self._sensor = d.sensordata[s0 : s0 + 7]  # found, force (3), point (3)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for key in ("_qpos", "_qvel", "_act", "_sensor"):
            del state[key]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind()

    def park(self) -> None:
        """Put the stick back at its home, at rest (it touches nothing there)."""
        self._qpos[:] = 0.0
        self._qvel[:] = 0.0
        self._act[:] = 0.0
        self.data.ctrl[self._springs] = 0.0
        self.data.ctrl[self._dampers] = 0.0

    def hold(self, press: Press, k: int, *, teleport: bool = False) -> None:
        """Set the hand target of frame ``k`` of ``press`` (it moves with the robot)."""
        # Plain floats and 3x3 products: this runs every control step (np.cross costs 20 us).
        d = self.data
        rot = d.xmat[self._tower].reshape(3, 3)
        ax, ay, az = (rot @ press.local[k]).tolist()  # target relative to the sensor origin
        ox, oy, oz = d.site_xpos[self._site].tolist()
        bx, by, bz = d.xpos[self._base].tolist()
        v = d.qvel[self._base_qvel : self._base_qvel + 6]
        wx, wy, wz = (d.xmat[self._base].reshape(3, 3) @ v[3:]).tolist()  # local -> world
        rx, ry, rz = ox + ax - bx, oy + ay - by, oz + az - bz  # target relative to the base
        ux, uy, uz = (rot @ press.local_rate[k]).tolist()
        vx, vy, vz = v[:3].tolist()
        carried = (vx + wy * rz - wz * ry, vy + wz * rx - wx * rz, vz + wx * ry - wy * rx)
        hx, hy, hz = STICK_HOME
        act = self._act
        act[0], act[1], act[2] = ox + ax - hx, oy + ay - hy, oz + az - hz
        ctrl = d.ctrl
        # The spring's target moves on with the robot and the planned depth; the damper only
        # damps motion relative to the robot (with the depth rate in it, it would add
        # HAND_DAMPING * depth rate to the contact force: a 50 ms lead over the profile).
        ctrl[self._springs] = (carried[0] + ux, carried[1] + uy, carried[2] + uz)
        ctrl[self._dampers] = carried
        if teleport:  # start of a press: the hand is there, moving with the target
            self._qpos[:] = act
            self._qvel[:] = (carried[0] + ux, carried[1] + uy, carried[2] + uz)

    def ground_truth(self) -> tuple[np.ndarray, np.ndarray, bool]:
        """(wrench (6,), contact point (3,), contact) in the sensor frame: the stick's contact
        force on the shell F and its moment r x F about the sensor origin; NaN point and a zero
        wrench without contact."""
        s = self._sensor
        if s[0] <= 0.0:
            return np.zeros(6), np.full(3, np.nan), False
        d = self.data
        rot = d.xmat[self._tower].reshape(3, 3)
        fx, fy, fz = (s[1:4] @ rot).tolist()  # R^T F
        if fx == 0.0 and fy == 0.0 and fz == 0.0:
            return np.zeros(6), np.full(3, np.nan), False
        point = (s[4:7] - d.site_xpos[self._site]) @ rot
        px, py, pz = point.tolist()
        wrench = np.array((fx, fy, fz, py * fz - pz * fy, pz * fx - px * fz, px * fy - py * fx))
        return wrench, point, True

    def orient_rod(self, direction_world: np.ndarray) -> None:
        """Point the (visual) rod back along -direction from the tip (for rendering)."""
        z = -np.asarray(direction_world, dtype=float)
        quat = np.empty(4)
        mujoco.mju_quatZ2Vec(quat, z)
        self.model.geom_quat[self._rod] = quat
        self.model.geom_pos[self._rod] = 0.5 * ROD_LENGTH * z
