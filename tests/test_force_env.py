"""CannyForce-v0: the force stick's contact, its ground truth, the teleoperator and the env API."""

from __future__ import annotations

import math
import pickle
import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from canny_twin.envs import EnvRegistration, register_envs
from canny_twin.envs.force import CannyForceEnv, TeleopPolicy
from canny_twin.robot import constants as C
from canny_twin.robot.geometry import impact_points_hexagon
from canny_twin.robot.sensors import SensorNoise
from canny_twin.scenes import force_stick as fs

ENV_ID = "CannyForce-v0"
register_envs(
    [EnvRegistration(ENV_ID, "canny_twin.envs.force:CannyForceEnv", max_episode_steps=2500)]
)
# short pauses, long holds: every test sees several presses within a few hundred frames
BUSY = fs.PressConfig(idle_s=(0.2, 0.4), hold_s=(0.8, 1.2))


def run(env: CannyForceEnv, frames: int, *, seed: int, teleop_seed: int = 1) -> dict:
    """Roll the env out with the built-in teleoperator; per-frame arrays of obs and info."""
    teleop = TeleopPolicy(teleop_seed)
    _, info = env.reset(seed=seed)
    rows: dict[str, list] = {"obs": [], "push_force": [], "shell_axes": []}
    xmat, ids = env.twin.data.xmat, env.twin.ids
    for _ in range(frames):
        obs, reward, terminated, truncated, info = env.step(teleop(info["pose"]))
        assert not terminated
        rows["obs"].append(obs)
        rows["push_force"].append(env.push_force())
        # the shell's axes in the sensor (tower) frame: it rocks on the compliant mount
        tower = xmat[ids.tower_body].reshape(3, 3)
        rows["shell_axes"].append(tower.T @ xmat[ids.shell_body].reshape(3, 3))
        for key in ("wrench", "impact_point", "contact", "twist", "command"):
            rows.setdefault(key, []).append(info[key])
    return {k: np.array(v) for k, v in rows.items()}


@pytest.fixture(scope="module")
def rest_run() -> dict:
    env = CannyForceEnv(motion=False, press=BUSY)
    return run(env, 600, seed=3)


@pytest.fixture(scope="module")
def motion_run() -> dict:
    env = CannyForceEnv(motion=True, press=BUSY)
    return {**run(env, 600, seed=4), "model": env.twin.model}


@pytest.mark.parametrize("reaction", [False, True])
def test_check_env_passes_with_only_the_unnormalized_twist_warning(reaction: bool) -> None:
    env = gym.make(ENV_ID, press=BUSY, reaction=reaction).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    messages = [str(w.message) for w in caught]
    unexpected = [m for m in messages if "symmetric and normalized space" not in m]
    assert not unexpected, unexpected


def test_same_seed_gives_the_same_rollout_and_another_seed_another() -> None:
    env = CannyForceEnv(press=BUSY)
    a, b, c = (run(env, 120, seed=s)["obs"] for s in (7, 7, 8))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_true_wrench_agrees_with_the_tared_reading_at_rest(rest_run: dict) -> None:
    # A physics fact: standing still, the F/T sensor reads the stick's push (plus noise and
    # the short ringing at each onset); the ground truth comes only from the contact.
    contact = rest_run["contact"]
    assert contact.sum() > 100
    error = np.abs(rest_run["obs"][:, :6] - rest_run["wrench"])
    assert np.median(error[contact, :3]) < 0.5  # N
    assert error[contact, :3].mean() < 1.5
    assert error[contact, 3:].mean() < 0.5  # N m
    assert np.abs(rest_run["obs"][~contact, :3]).mean() < 1.0  # no push, nothing read


def test_stick_presses_with_its_commanded_force_at_rest_and_while_driving(
    rest_run: dict, motion_run: dict
) -> None:
    for data in (rest_run, motion_run):
        force = np.linalg.norm(data["wrench"][:, :3], axis=1)
        pressing = data["push_force"] > 5.0
        assert pressing.sum() > 100
        assert data["contact"][pressing].all()  # the hand follows the driving robot
        assert np.abs(force - data["push_force"])[pressing].mean() < 1.5
    assert np.hypot(*motion_run["twist"][:, :2].T).mean() > 0.15  # it really drove


def test_impact_point_lies_on_the_shell_and_on_the_wrenchs_line_of_action(
    motion_run: dict,
) -> None:
    contact = motion_run["contact"]
    point = motion_run["impact_point"]
    assert (point[~contact] == 0.0).all() and np.isfinite(point[contact]).all()
    assert (motion_run["wrench"][~contact] == 0.0).all()
    p = point[contact]
    side = np.max(
        p[:, :2] @ np.array([[math.cos(a), math.sin(a)] for a in C.SHELL_FACE_ANGLES]).T, axis=1
    )
    top = p[:, 2] - (C.SHELL_TOP - C.SENSOR_HEIGHT)
    # on a side face (support distance = inradius) or on the top, within the contact's depth
    # (the sensor frame has the tower's axes: a shell rocking by 10 mrad moves its face 8 mm)
    on_side = np.abs(side - C.SHELL_INRADIUS) < 0.012
    on_top = np.abs(top) < 0.012
    assert (on_side | on_top).all()
    w = motion_run["wrench"][contact]
    strong = np.linalg.norm(w[:, :3], axis=1) >= 5.0
    entry, valid = impact_points_hexagon(w[strong, :3], w[strong, 3:])
    assert valid.all()
    # The wrench is read in the tower's axes while the pushed shell rocks on its mount: at the
    # press budget in motion (force_stick.TIP_BUDGET_MOTION, 0.55 of the restoring moment) the
    # shell tilts against the tower by up to 9 mrad in contact in this run (shell_axes), which
    # moves a point 0.6 m above the mount by 5.3 mm.
    assert np.linalg.norm(entry - p[strong], axis=1).max() < 0.006


# Angle (rad) by which a contact force may seem to leave its friction cone through rounding and
# collision tolerance alone. With the elliptic cone the solver's force lies in the cone to
# rounding (|f_t| / f_n - mu within 2e-16 for the samples on the cone surface, unchanged with
# a solver tolerance of 1e-14), and the sphere-mesh contact normal is the tilted face's normal
# within 1.1e-7 rad (4.0.1 and 4.1.0); the sliding samples measure 3.5e-9 rad beyond the cone.
# 1e-5 rad is far above both and 1 % of the 1.1e-3 rad by which pushes seemed to leave the cone
# when the check ignored the shell's 2 to 7 mrad rocking on its mount.
CONE_ANGLE_TOL = 1e-5


def friction_cone_half_angle(model: mujoco.MjModel, pair: str) -> float:
    """Largest angle (rad) between the contact force of ``pair`` and its contact normal that the
    compiled model's friction cone admits: atan(mu) with mu the larger sliding friction.

    - condim 1: frictionless, the force is along the normal (0).
    - elliptic cone (``mjCONE_ELLIPTIC``): sum_i f_i^2 / mu_i^2 <= f_n^2 over the tangential
      (and, for condim 4 and 6, torsional and rolling) components, so |f_t| <= max(mu) f_n.
    - pyramidal cone (MuJoCo's default): f = sum_k a_k (n +- mu_i t_i) with a_k >= 0, so
      |f_t| <= mu f_n by the triangle inequality: the pyramid's edges touch the Coulomb cone
      along t1 and t2 and lie inside it in between (sliding diagonally gives mu / sqrt(2)), so
      it is inscribed, never wider than the cone, and the bound is the same.

    ``opt.impratio`` scales the regularisation of the friction rows against the normal one (how
    stiffly the contact sticks), not the cone, so it does not enter.
    """
    k = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PAIR, pair)
    assert k >= 0, f"no contact pair {pair!r}"
    if model.pair_dim[k] == 1:
        return 0.0
    assert model.opt.cone in (mujoco.mjtCone.mjCONE_ELLIPTIC, mujoco.mjtCone.mjCONE_PYRAMIDAL)
    return math.atan(float(max(model.pair_friction[k, :2])))


def angle_outside_cone(forces: np.ndarray, normals: np.ndarray, half_angle: float) -> np.ndarray:
    """How far (rad) each force on the shell lies outside the cone of ``half_angle`` about the
    inward direction -normal (negative: inside)."""
    f = forces / np.linalg.norm(forces, axis=1, keepdims=True)
    cos = np.clip(-(f * normals).sum(axis=1), -1.0, 1.0)
    return np.arccos(cos) - half_angle


def test_push_directions_stay_inside_the_friction_cone(motion_run: dict) -> None:
    # The bound is the tip-shell pair's Coulomb cone as the compiled model has it: this model
    # uses the elliptic cone, mu = 0.8, condim 3, so 38.66 deg (cos 0.7809). The normal is the
    # shell face's normal in its current pose: the wrench is in the sensor (tower) frame, and
    # the shell rocks on its compliant mount by up to 7 mrad relative to the tower. With
    # MuJoCo 4.1.0 two low-force samples (5.4 and 5.9 N) slide (slip 1.5 and 5.9 cm/s), so their
    # force lies on the cone (|f_t| = mu f_n), and against the untilted face normal they seemed
    # 1e-3 rad (cos 0.7802) outside; with 4.0.1 the run's trajectory has no sliding sample.
    half_angle = friction_cone_half_angle(motion_run["model"], fs.STICK_PAIR)
    assert half_angle == pytest.approx(math.atan(fs.TIP_FRICTION))
    contact = motion_run["contact"]
    w = motion_run["wrench"][contact]
    p = motion_run["impact_point"][contact]
    axes = motion_run["shell_axes"][contact]
    strong = np.linalg.norm(w[:, :3], axis=1) > 5.0
    f, p, axes = w[strong, :3], p[strong], axes[strong]
    assert len(f) > 100
    on_top = p[:, 2] > C.SHELL_TOP - C.SENSOR_HEIGHT - 0.003
    face = np.round(np.arctan2(p[:, 1], p[:, 0]) / (math.pi / 3.0)) * (math.pi / 3.0)
    normal = np.where(
        on_top[:, None],
        [0.0, 0.0, 1.0],
        np.column_stack([np.cos(face), np.sin(face), np.zeros(len(face))]),
    )
    normal = np.einsum("kij,kj->ki", axes, normal)  # the face as the mount has tilted it
    outside = angle_outside_cone(f, normal, half_angle)
    assert outside.max() <= CONE_ANGLE_TOL, (
        f"{(outside > CONE_ANGLE_TOL).sum()} of {len(f)} pushes outside the friction cone, "
        f"up to {outside.max():.2e} rad"
    )


def test_cone_check_fails_for_pushes_just_outside_the_cone() -> None:
    half_angle = math.atan(fs.TIP_FRICTION)
    rng = np.random.default_rng(0)
    normal = rng.normal(size=(200, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    side = np.cross(normal, rng.normal(size=(200, 3)))
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    for angle, inside in [(half_angle, True), (half_angle + 2.0 * CONE_ANGLE_TOL, False)]:
        forces = 20.0 * (-math.cos(angle) * normal + math.sin(angle) * side)
        outside = angle_outside_cone(forces, normal, half_angle)
        assert (outside <= CONE_ANGLE_TOL).all() == inside
        assert (outside > CONE_ANGLE_TOL).all() != inside
    # a frictionless pair admits no tangential force; a pyramidal cone is no wider
    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><geom name="a" size="1"/><body><freejoint/><geom name="b" '
        'size="1"/></body></worldbody><contact><pair name="p" geom1="a" geom2="b" '
        'condim="3" friction="0.5 0.3 0.005 0.0001 0.0001"/></contact></mujoco>'
    )
    assert friction_cone_half_angle(model, "p") == pytest.approx(math.atan(0.5))
    model.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    assert friction_cone_half_angle(model, "p") == pytest.approx(math.atan(0.5))
    model.pair_dim[0] = 1
    assert friction_cone_half_angle(model, "p") == 0.0


def test_motion_false_stands_still_whatever_the_action() -> None:
    env = CannyForceEnv(motion=False)
    env.reset(seed=0)
    for _ in range(50):
        _, _, _, _, info = env.step(np.array([0.7, 0.0, 1.0]))
    assert np.abs(info["twist"]).max() < 0.01
    assert (info["command"] == 0.0).all()


def test_observation_and_info_layout_and_reward_terms_sum() -> None:
    env = gym.make(ENV_ID)
    obs, info = env.reset(seed=0)
    assert obs.shape == (12,) and obs.dtype == np.float32
    assert abs(obs[8] - C.GRAVITY) < 0.5  # accelerometer z reads +g at rest
    obs, reward, _, _, info = env.step(np.array([0.2, 0.0, 0.0], dtype=np.float32))
    assert info["wrench"].shape == (6,) and info["impact_point"].shape == (3,)
    assert isinstance(info["contact"], bool) and info["twist"].shape == (3,)
    terms = {k: v for k, v in info.items() if k.startswith("reward_")}
    assert terms and math.isclose(sum(terms.values()), reward)
    assert env.spec is not None and env.spec.max_episode_steps == 2500


@pytest.mark.parametrize("bad", [[np.nan, 0.0, 0.0], [0.0, 0.0], "fast", [[1.0, 2.0, 3.0]]])
def test_bad_actions_raise_and_leave_the_simulation_untouched(bad: object) -> None:
    env = CannyForceEnv()
    env.reset(seed=0)
    for _ in range(60):
        env.step(np.zeros(3))
    qpos, act = env.twin.data.qpos.copy(), env.twin.data.act.copy()
    with pytest.raises(ValueError):
        env.step(bad)
    np.testing.assert_array_equal(env.twin.data.qpos, qpos)
    np.testing.assert_array_equal(env.twin.data.act, act)


def test_teleop_respects_speed_and_acceleration_limits_and_stays_near_the_origin() -> None:
    teleop = TeleopPolicy(0)
    pose = np.zeros(3)
    commands, radius = [], []
    dt = 1.0 / C.CONTROL_HZ
    for _ in range(30_000):  # 10 min, kinematically integrated
        vx, vy, w = command = teleop(pose)
        c, s = math.cos(pose[2]), math.sin(pose[2])
        pose = pose + dt * np.array([c * vx - s * vy, s * vx + c * vy, w])
        commands.append(command)
        radius.append(math.hypot(pose[0], pose[1]))
    u = np.array(commands)
    assert np.hypot(u[:, 0], u[:, 1]).max() <= 0.75 + 1e-9
    assert np.abs(u[:, 2]).max() <= 1.5 + 1e-9
    du = np.diff(u, axis=0) / dt
    assert np.hypot(du[:, 0], du[:, 1]).max() <= C.MAX_LIN_ACC + 1e-6
    assert 0.25 < np.hypot(u[:, 0], u[:, 1]).mean() < 0.45  # Table 3.1: 0.31-0.40 m/s
    assert max(radius) < 4.5  # inside the 10 m tiled square of the stone preset


def test_tipping_moment_of_a_horizontal_push_is_its_height_times_the_edge_cosine() -> None:
    height = 1.0 - C.SENSOR_HEIGHT  # 1 m above the floor
    # pushing +x on the back face: straight over the support edge opposite wheel 1 (at 180 deg)
    moment = fs.tipping_moment_per_newton(np.array([-0.2, 0.0, height]), np.array([1.0, 0, 0]))
    assert math.isclose(moment, 1.0)
    # pushing down on the top centre cannot tip the robot
    down = fs.tipping_moment_per_newton(np.array([0.0, 0.0, 0.778]), np.array([0.0, 0, -1.0]))
    assert down <= 0.0


def test_noise_free_sensors_read_the_contact_within_millinewtons_once_settled() -> None:
    env = CannyForceEnv(motion=False, noise=SensorNoise.none(), press=BUSY)
    data = run(env, 400, seed=11)
    # the middle of long holds: ringing has decayed, the shell moves slowly
    steady = data["contact"] & (np.abs(np.gradient(data["push_force"])) < 0.05)
    steady &= np.convolve(data["contact"], np.ones(41), "same") == 41
    assert steady.sum() > 10
    error = np.abs(data["obs"][steady, :3] - data["wrench"][steady, :3])
    assert error.max() < 0.5


def test_env_pickles_and_continues_identically() -> None:
    env = CannyForceEnv(press=BUSY)
    env.reset(seed=2)
    action = np.array([0.3, 0.1, 0.2])
    for _ in range(60):  # into the first press
        env.step(action)
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(40):
        a = env.step(action)
        b = clone.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[4]["wrench"], b[4]["wrench"])
    assert a[4]["contact"]
