"""Omnidirectional kinematics of the Robotino base and the twin's velocity command limits.

Wheel i sits at angle theta_i and distance D from the base centre and rolls along the tangent
(-sin theta_i, cos theta_i); its rim speed for a body twist (vx, vy, omega) is

    u_i = -sin(theta_i) vx + cos(theta_i) vy + D omega,

the standard three-wheel omni model (three wheels 120 deg apart make the matrix invertible).
All functions are pure; the twin applies them once per 50 Hz control step.
"""

from __future__ import annotations

import math

import numpy as np

from canny_twin.robot import constants as C


def wheel_matrix(
    angles: tuple[float, ...] = C.WHEEL_ANGLES, distance: float = C.WHEEL_DISTANCE
) -> np.ndarray:
    """The 3x3 matrix J with u = J @ (vx, vy, omega): rows (-sin, cos, D) per wheel."""
    return np.array([[-math.sin(a), math.cos(a), distance] for a in angles])


WHEEL_MATRIX = wheel_matrix()
WHEEL_MATRIX_INV = np.linalg.inv(WHEEL_MATRIX)
_ROWS = tuple(float(v) for v in WHEEL_MATRIX.ravel())  # flat, unpacked once per call


def twist_to_wheel_speeds(twist: np.ndarray) -> np.ndarray:
    """Rim speeds (m/s) of the three wheels for a body twist (vx, vy, omega)."""
    return WHEEL_MATRIX @ np.asarray(twist, dtype=float)


def wheel_speeds_to_twist(speeds: np.ndarray) -> np.ndarray:
    """Body twist (vx, vy, omega) from the three rim speeds (forward kinematics)."""
    return WHEEL_MATRIX_INV @ np.asarray(speeds, dtype=float)


def world_to_body(v_world: np.ndarray, yaw: float) -> np.ndarray:
    """A planar world velocity as body-frame (vx, vy) of a base with heading ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * v_world[0] + s * v_world[1], -s * v_world[0] + c * v_world[1]])


def quat_yaw(q: np.ndarray) -> float:
    """Heading (rotation about z) of a MuJoCo (w, x, y, z) quaternion."""
    return math.atan2(2.0 * (q[0] * q[3] + q[1] * q[2]), 1.0 - 2.0 * (q[2] ** 2 + q[3] ** 2))


def validate_twist(action: object) -> np.ndarray:
    """The action as a float array of shape (3,); ValueError saying what is wrong otherwise.

    Strings, booleans and objects are refused even where NumPy could convert them
    (``["1", "2", "3"]``), so a caller's type error never becomes motion.
    """
    try:
        array = np.asarray(action)
    except (TypeError, ValueError) as err:  # ragged sequences
        raise ValueError(
            f"twist command must be 3 numbers (vx, vy, omega), got {action!r}"
        ) from err
    if array.dtype.kind not in "iuf":
        raise ValueError(
            f"twist command must be numeric (vx, vy, omega), got {action!r} of dtype {array.dtype}"
        )
    if array.shape != (3,):
        raise ValueError(
            f"twist command must have shape (3,) = (vx, vy, omega), got shape {array.shape}"
        )
    twist = array.astype(float)
    if not np.isfinite(twist).all():
        raise ValueError(f"twist command must be finite, got {twist.tolist()}")
    return twist


def twist_floats(action: object) -> tuple[float, float, float]:
    """(vx, vy, omega) of a command as plain floats, checked like :func:`validate_twist`.

    Hot path of every control step: a float (3,) array whose sum is finite is valid (NaN and
    inf propagate into the sum; a finite overflow only sends it to the full check, which then
    passes), so only other inputs pay for the full check.
    """
    if type(action) is np.ndarray and action.shape == _SHAPE3 and action.dtype.kind == "f":
        vx, vy, w = action.tolist()
        if math.isfinite(vx + vy + w):
            return vx, vy, w
    vx, vy, w = validate_twist(action).tolist()
    return vx, vy, w


_SHAPE3 = (3,)


def limit_twist_floats(
    vx: float,
    vy: float,
    w: float,
    px: float,
    py: float,
    pw: float,
    dt: float,
    max_lin_vel: float = C.MAX_LIN_VEL,
    max_ang_vel: float = C.MAX_ANG_VEL,
    max_lin_acc: float = C.MAX_LIN_ACC,
    max_ang_acc: float = C.MAX_ANG_ACC,
    max_wheel_speed: float = C.WHEEL_MAX_SPEED,
) -> tuple[float, float, float, float, float, float]:
    """:func:`limit_twist` on plain floats (the control loop's hot path, no array overhead).

    Returns the executed twist (vx, vy, omega) and the three wheel rim speeds.
    """
    # plain comparisons instead of min/max calls: this runs once per control step
    speed = math.hypot(vx, vy)
    if speed > max_lin_vel:
        vx, vy = vx * max_lin_vel / speed, vy * max_lin_vel / speed
    if w > max_ang_vel:
        w = max_ang_vel
    elif w < -max_ang_vel:
        w = -max_ang_vel
    dx, dy = vx - px, vy - py
    step = math.hypot(dx, dy)
    lin_step = max_lin_acc * dt
    if step > lin_step:
        dx, dy = dx * lin_step / step, dy * lin_step / step
    vx, vy = px + dx, py + dy
    dw, ang_step = w - pw, max_ang_acc * dt
    w = pw + (ang_step if dw > ang_step else -ang_step if dw < -ang_step else dw)
    a0, b0, c0, a1, b1, c1, a2, b2, c2 = _ROWS
    u0, u1, u2 = a0 * vx + b0 * vy + c0 * w, a1 * vx + b1 * vy + c1 * w, a2 * vx + b2 * vy + c2 * w
    peak = u0 if u0 > 0 else -u0
    peak = u1 if u1 > peak else -u1 if -u1 > peak else peak
    peak = u2 if u2 > peak else -u2 if -u2 > peak else peak
    if peak > max_wheel_speed:
        k = max_wheel_speed / peak
        vx, vy, w, u0, u1, u2 = vx * k, vy * k, w * k, u0 * k, u1 * k, u2 * k
    return vx, vy, w, u0, u1, u2


def limit_twist(
    command: np.ndarray,
    previous: np.ndarray,
    dt: float,
    *,
    max_lin_vel: float = C.MAX_LIN_VEL,
    max_ang_vel: float = C.MAX_ANG_VEL,
    max_lin_acc: float = C.MAX_LIN_ACC,
    max_ang_acc: float = C.MAX_ANG_ACC,
    max_wheel_speed: float = C.WHEEL_MAX_SPEED,
) -> np.ndarray:
    """The twist the base executes this step: command clipped to the velocity limits, moved
    from ``previous`` by at most the acceleration limits times ``dt``, and scaled down as a
    whole if a wheel would exceed its rim speed (keeping the direction of motion)."""
    limited = limit_twist_floats(
        float(command[0]), float(command[1]), float(command[2]),
        float(previous[0]), float(previous[1]), float(previous[2]), dt,
        max_lin_vel, max_ang_vel, max_lin_acc, max_ang_acc, max_wheel_speed,
    )  # fmt: skip
    return np.array(limited[:3])
