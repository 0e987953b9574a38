"""Tipping over: the physics behind C.TIPPED_TILT, and every environment ending on it (issue 14)."""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import canny_twin  # noqa: F401  (registers the ids)
from canny_twin.envs import REGISTRATIONS
from canny_twin.envs.drive_policies import make_policy
from canny_twin.robot import constants as C
from canny_twin.robot.twin import CannyTwin

EDGE = C.WHEEL_DISTANCE * math.cos(math.pi / 3.0)  # support triangle's inradius


def _com_height(twin: CannyTwin) -> float:
    base = mujoco.mj_name2id(twin.model, mujoco.mjtObj.mjOBJ_BODY, C.BASE_BODY)
    return float(twin.data.subtree_com[base][2])


def test_tipped_tilt_lies_just_past_the_static_tipping_angle() -> None:
    twin = CannyTwin(seed=0)
    twin.reset()
    h = _com_height(twin)
    assert 0.30 < h < 0.37, h  # 32.7 kg, most of the shell's 10 kg high up
    static = math.atan(EDGE / h)
    assert static < C.TIPPED_TILT < static + math.radians(1.5), math.degrees(static)
    assert 2.3 < C.GRAVITY * EDGE / h < 2.8  # m/s^2 that lifts a wheel, steady
    assert C.GRAVITY * EDGE / h > C.MAX_LIN_ACC  # the controller's ramp alone cannot tip it


def test_full_braking_towards_a_support_edge_stays_upright() -> None:
    """Braking from full forward speed puts the inertial load on the +x edge (the nearest, 0.0875
    m): the ramp of 1.5 m/s^2 is below the 2.55 m/s^2 that tips, so the base hardly tilts."""
    twin = CannyTwin(seed=0)
    twin.reset()
    worst = 0.0
    for k in range(250):
        twin.step(np.array([C.MAX_LIN_VEL if k < 150 else 0.0, 0.0, 0.0]))
        worst = max(worst, twin.tilt())
    assert worst < math.radians(3.0), math.degrees(worst)


def test_a_turning_sign_flip_tips_the_bare_twin() -> None:
    """In range, but the centripetal v * omega adds to the lateral ramp: it falls (the reason
    every env terminates on tipping rather than the controller forbidding it)."""
    twin = CannyTwin(seed=0)
    twin.reset()
    policy = make_policy("sign_flip", np.array([0.75, 0.75, 1.5]), np.random.default_rng(0))
    tilts = []
    for k in range(400):
        twin.step(policy(k))
        tilts.append(twin.tilt())
    assert max(tilts[:100]) < math.radians(2.0)  # the first second is harmless
    assert max(tilts) > math.radians(45.0)


@pytest.mark.parametrize("env_id", [reg.id for reg in REGISTRATIONS])
def test_every_env_ends_the_episode_when_the_robot_tips(env_id: str) -> None:
    env = gym.make(env_id)
    base = env.unwrapped
    env.reset(seed=3)
    policy = make_policy("sign_flip", env.action_space.high, np.random.default_rng(0))
    ended_tipped = False
    for k in range(600):
        _, _, terminated, truncated, info = env.step(policy(k).astype(np.float32))
        assert isinstance(info["tipped"], bool)
        assert info["tipped"] == (base.twin.tilt() > C.TIPPED_TILT)
        if not terminated:
            assert base.twin.tilt() <= C.TIPPED_TILT  # never on with the robot falling
        if terminated or truncated:
            ended_tipped = info["tipped"]
            break
    env.close()
    if env_id == "CannyForce-v0":  # an open floor: nothing but the fall can end the drive
        assert ended_tipped, f"{env_id}: the sign-flip drive did not end tipped"


@pytest.mark.parametrize(
    ("direction_deg", "force_n", "tips"),
    [(0.0, 24.0, False), (0.0, 27.0, True), (60.0, 50.0, False)],
)
def test_a_steady_push_at_hand_height_tips_the_standing_robot_past_the_static_limit(
    direction_deg: float, force_n: float, tips: bool
) -> None:
    """A push held at the simulated people's hand height on a robot whose wheels hold still: the
    couple F * HAND_Z against m g * (support edge) tips it at m g EDGE / HAND_Z = 27 N towards
    the nearest edge (+x, between two wheels) and at twice that towards a wheel (60 deg), the
    figures scenes.people.EASE_OFF_TILT's comment gives."""
    from canny_twin.scenes import people

    twin = CannyTwin(seed=0)
    twin.reset()
    d = np.array([math.cos(math.radians(direction_deg)), math.sin(math.radians(direction_deg)), 0])
    tilt = 0.0
    for k in range(150):  # 0.5 s ramp, then held: 3 s
        x = twin.base_pose()
        point = np.array([x[0], x[1], people.HAND_Z]) - d * C.SHELL_INRADIUS
        twin.apply_force(point, force_n * min(1.0, k / 25) * d)
        twin.step(np.zeros(3))
        tilt = max(tilt, twin.tilt())
    assert (tilt > C.TIPPED_TILT) is tips, math.degrees(tilt)
