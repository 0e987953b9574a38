"""A short demonstration episode of the twin, recorded as a rerun replay.

The robot drives a teleoperation-like course (forward, sideways, turning, stops) on a chosen floor
while a person pushes the shell twice (once at rest, once in motion). Each 50 Hz step logs the
robot, the F/T and IMU readings, the true push at its contact point, the push estimated from the
reading at its impact point (exact hexagon, Eq. 3.1-3.4), and the LED ring showing the force.
The summary it returns is what the main job reports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from canny_twin.replay.recorder import ReplayRecorder
from canny_twin.robot import constants as C
from canny_twin.robot.floors import Floor
from canny_twin.robot.geometry import impact_point_hexagon
from canny_twin.robot.sensors import led_colors
from canny_twin.robot.twin import CannyTwin

ARROW_SCALE = 0.01  # m of arrow per N


@dataclass(frozen=True)
class Push:
    """A push of constant force on the shell between two times, in the sensor frame."""

    start: float
    stop: float
    point: tuple[float, float, float]
    force: tuple[float, float, float]


DEMO_PUSHES = (
    Push(2.0, 3.5, (C.SHELL_INRADIUS, 0.05, 0.45), (-25.0, 0.0, -3.0)),  # at rest, front face
    Push(8.0, 9.5, (-0.12, 0.206, 0.30), (6.0, -22.0, 0.0)),  # driving, left-rear face
)


def demo_command(t: float) -> np.ndarray:
    """The teleoperation course: a pure function of time (vx, vy, omega)."""
    if t < 4.0:
        return np.zeros(3)
    if t < 7.0:
        return np.array([0.5, 0.0, 0.0])
    if t < 10.0:
        return np.array([0.2, 0.3, 0.6 * math.sin(t)])
    if t < 12.0:
        return np.array([-0.3, 0.0, -0.8])
    return np.zeros(3)


@dataclass(frozen=True)
class DemoSummary:
    """Figures of one demo episode."""

    floor: str
    seconds: float
    steps: int
    warnings: dict[str, int]
    push_force_error_n: list[
        float
    ]  # |mean measured - true| force during each push (at rest: small)
    push_point_error_m: list[float]  # exact-hexagon impact point error during each push
    disturbance_rms_n: float  # RMS of the force reading while driving without a push
    replay: str | None


def run_demo(
    *,
    floor: str | Floor = "vinyl",
    seconds: float = 14.0,
    seed: int = 0,
    replay_path: str | Path | None = None,
) -> DemoSummary:
    """Run the demo episode; write a replay when ``replay_path`` is given."""
    twin = CannyTwin(floor=floor, seed=seed)
    steps = round(seconds * C.CONTROL_HZ)
    recorder = (
        ReplayRecorder(twin.model, replay_path, recording_name="canny demo")
        if replay_path
        else None
    )
    force_err: list[list[float]] = [[] for _ in DEMO_PUSHES]
    point_err: list[list[float]] = [[] for _ in DEMO_PUSHES]
    disturbance: list[float] = []
    try:
        for k in range(steps):
            t = k / C.CONTROL_HZ
            active = next((i for i, p in enumerate(DEMO_PUSHES) if p.start <= t < p.stop), None)
            origin, rot = twin.sensor_frame()
            if active is None:
                twin.clear_force()
            else:
                push = DEMO_PUSHES[active]
                twin.apply_force(origin + rot @ np.array(push.point), rot @ np.array(push.force))
            twin.step(demo_command(t))
            reading = twin.read()
            estimate = impact_point_hexagon(reading.ft[:3], reading.ft[3:])
            arrows = {}
            if active is not None:
                push = DEMO_PUSHES[active]
                true_point = origin + rot @ np.array(push.point)
                arrows["push_true"] = (
                    true_point - ARROW_SCALE * rot @ np.array(push.force),
                    ARROW_SCALE * rot @ np.array(push.force),
                )
                if t > push.start + 0.5:  # after the onset ringing
                    force_err[active].append(float(np.linalg.norm(reading.ft[:3] - push.force)))
                    if estimate.valid:
                        point_err[active].append(float(np.linalg.norm(estimate.point - push.point)))
            elif np.any(demo_command(t)):
                disturbance.append(float(np.linalg.norm(reading.ft[:3])))
            if estimate.valid:
                point = origin + rot @ estimate.point
                vector = ARROW_SCALE * (rot @ reading.ft[:3])
                arrows["push_estimate"] = (point - vector, vector)
            if recorder is not None:
                colors = led_colors(reading.ft[:3])
                recorder.log_step(
                    twin.data,
                    scalars={
                        "ft/force": reading.ft[:3],
                        "ft/torque": reading.ft[3:],
                        "imu/acc": reading.imu_acc,
                        "imu/gyro": reading.imu_gyro,
                        "command": twin.twist,
                    },
                    arrows=arrows,
                    geom_colors=dict(zip(twin.ids.led_geoms.tolist(), colors, strict=True)),
                )
    except BaseException:
        if recorder is not None:
            recorder.abort()
        raise
    written = str(recorder.close()) if recorder is not None else None
    return DemoSummary(
        floor=twin.floor.name,
        seconds=seconds,
        steps=steps,
        warnings=twin.warnings(),
        push_force_error_n=[float(np.mean(e)) if e else math.nan for e in force_err],
        push_point_error_m=[float(np.mean(e)) if e else math.nan for e in point_err],
        disturbance_rms_n=float(np.sqrt(np.mean(np.square(disturbance)))) if disturbance else 0.0,
        replay=written,
    )


KNOWN_PUSHES = (  # (face angle deg, height m, direction in the base frame), 30 N each
    (0.0, 1.0, (-1.0, 0.0, 0.0)),  # straight push on the front face
    (60.0, 0.8, (-0.7, -0.5, -0.3)),  # oblique, downward push on a side face
    (180.0, 0.6, (1.0, 0.3, 0.2)),  # from behind, low, slightly upward
)
KNOWN_PUSH_FORCE = 30.0  # N


def face_point(face_angle_deg: float, height: float, tangent_offset: float = 0.05) -> np.ndarray:
    """A point on the side face at ``face_angle_deg``, ``tangent_offset`` m off its centre line,
    ``height`` m above the base (base frame)."""
    a = math.radians(face_angle_deg)
    r = C.SHELL_INRADIUS
    return np.array([r * math.cos(a) - tangent_offset * math.sin(a),
                     r * math.sin(a) + tangent_offset * math.cos(a), height])  # fmt: skip


@dataclass(frozen=True)
class HeldPush:
    """A constant push held on the standing robot until its ringing decayed, in the sensor frame
    at the end: the averaged tared reading and what is true."""

    wrench: np.ndarray
    """(6,) mean reading over the last 0.2 s, N and N m."""
    true_force: np.ndarray
    true_point: np.ndarray


def hold_known_push(
    twin: CannyTwin, point: np.ndarray, force: np.ndarray, seconds: float = 2.0
) -> HeldPush:
    """Press ``force`` (N, base frame) at ``point`` (m, base frame) on the standing ``twin`` for
    ``seconds`` and average the last 10 samples, when the ringing has decayed (quasi-static).

    The applied force keeps its world direction and its offset from the shell's CoM while the
    robot yields a little (it creeps and turns against its velocity servos), so the truth is
    where the shell is at the end, in the sensor frame at the end."""
    origin, rot = twin.sensor_frame()
    point_world = origin + rot @ (np.asarray(point, float) - [0.0, 0.0, C.SENSOR_HEIGHT])
    force_world = rot @ np.asarray(force, float)
    com_before = twin.data.xipos[twin.ids.shell_body].copy()
    twin.apply_force(point_world, force_world)
    samples = []
    for _ in range(round(seconds * C.CONTROL_HZ)):
        twin.step(np.zeros(3))
        samples.append(twin.read().ft)
    origin, rot = twin.sensor_frame()
    shifted = point_world + twin.data.xipos[twin.ids.shell_body] - com_before
    return HeldPush(np.mean(samples[-10:], axis=0), rot.T @ force_world, rot.T @ (shifted - origin))
