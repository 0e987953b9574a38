"""Physics facts of the Canny twin: each test states one fact that a wrong model would break."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from canny_twin.replay.demo import KNOWN_PUSH_FORCE, KNOWN_PUSHES, face_point, hold_known_push
from canny_twin.robot import constants as C
from canny_twin.robot.floors import FLOORS, Floor
from canny_twin.robot.geometry import (
    hexagon_cylinder_discrepancy,
    impact_point_cylinder,
    impact_point_hexagon,
)
from canny_twin.robot.kinematics import (
    limit_twist,
    twist_to_wheel_speeds,
    wheel_speeds_to_twist,
)
from canny_twin.robot.model import Box, total_robot_mass
from canny_twin.robot.sensors import SensorNoise, laser_directions, laser_scan, led_colors
from canny_twin.robot.twin import CannyTwin

WEIGHT = C.SHELL_MASS * C.GRAVITY


def _twin(floor: str | Floor = "vinyl", **kw) -> CannyTwin:
    return CannyTwin(floor=floor, noise=SensorNoise.none(), seed=0, **kw)


def _hold(twin: CannyTwin, seconds: float) -> np.ndarray:
    """Stand still for ``seconds``; returns the tared F/T samples at 50 Hz."""
    samples = []
    for _ in range(round(seconds * C.CONTROL_HZ)):
        twin.step(np.zeros(3))
        samples.append(twin.read().ft)
    return np.array(samples)


# --- Stepping every floor --------------------------------------------------------------------


CUSTOM_FLOOR = Floor(
    name="bumpy",
    roughness_rms=0.0005,
    roughness_wavelength=0.04,
    tile_size=0.3,
    grout_depth=0.002,
    lippage=0.001,
    timeconst=0.01,
    dampratio=1.2,
    friction=0.5,
    extent=8.0,
    resolution=0.02,
    seed=3,
)


@pytest.mark.parametrize("floor", [*FLOORS, CUSTOM_FLOOR], ids=[*FLOORS, "custom"])
def test_ten_seconds_of_random_and_extreme_commands_step_cleanly(floor):
    twin = _twin(floor)
    rng = np.random.default_rng(1)
    steps = round(10.0 * C.CONTROL_HZ)
    extremes = np.array([[1e3, 0, 0], [-1e3, 0, 0], [0, 1e3, -1e3], [0, -1e3, 1e3]])
    for k in range(steps):
        if k < steps // 2:  # random teleoperation
            command = rng.uniform(-1.5, 1.5, 3) * [C.MAX_LIN_VEL, C.MAX_LIN_VEL, C.MAX_ANG_VEL]
        else:  # far beyond the limits, reversing every 0.2 s
            command = extremes[(k // 10) % 4]
        twin.step(command)
        if k % 50 == 0:
            twin.set_pose(0.0, 0.0, twin.base_pose()[2])  # stay on the textured area
    d = twin.data
    assert np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()
    assert np.isfinite(d.sensordata).all()
    assert twin.warnings() == {}
    tilt = 1.0 - 2.0 * (d.qpos[4] ** 2 + d.qpos[5] ** 2)  # base z-axis . world z
    assert tilt > math.cos(math.radians(5.0)), "the base must stay on its wheels"


# --- Statics ---------------------------------------------------------------------------------


@pytest.mark.parametrize("floor", list(FLOORS))
def test_sensor_reads_the_shell_weight_at_rest(floor):
    twin = _twin(floor)
    reading = twin.ft_raw()
    assert reading[2] == pytest.approx(-WEIGHT, rel=0.01)
    assert np.hypot(reading[0], reading[1]) < 0.02 * WEIGHT


def test_imu_reads_gravity_at_rest():
    twin = _twin()
    assert twin.read().imu_acc[2] == pytest.approx(C.GRAVITY, rel=0.01)
    assert np.abs(twin.read().imu_gyro).max() < 1e-3


@pytest.mark.parametrize("face_angle_deg, height, direction", KNOWN_PUSHES)
def test_known_push_is_recovered_with_its_impact_point(face_angle_deg, height, direction):
    twin = _twin()
    point_base = face_point(face_angle_deg, height)
    force = KNOWN_PUSH_FORCE * np.asarray(direction) / np.linalg.norm(direction)
    held = hold_known_push(twin, point_base, force)
    wrench, true_point = held.wrench, held.true_point
    np.testing.assert_allclose(wrench[:3], held.true_force, atol=0.02 * KNOWN_PUSH_FORCE)
    hexagon = impact_point_hexagon(wrench[:3], wrench[3:])
    assert hexagon.valid and hexagon.face == "side"
    assert np.linalg.norm(hexagon.point - true_point) < 0.02
    cylinder = impact_point_cylinder(wrench[:3], wrench[3:])
    assert cylinder.valid
    assert np.linalg.norm(cylinder.point - true_point) < hexagon_cylinder_discrepancy() + 0.02


# --- Dynamics --------------------------------------------------------------------------------


def _dominant_frequency(signal: np.ndarray, rate: float) -> float:
    signal = signal - signal.mean()
    spectrum = np.abs(np.fft.rfft(signal * np.hanning(len(signal)), n=16 * len(signal)))
    return float(np.fft.rfftfreq(16 * len(signal), 1.0 / rate)[np.argmax(spectrum)])


def test_released_push_rings_at_the_designed_rocking_frequency_with_coupled_fx_and_tau_y():
    twin = _twin()
    origin, rot = twin.sensor_frame()
    twin.apply_force(origin + rot @ [C.SHELL_INRADIUS, 0.0, 0.4], rot @ [-40.0, 0.0, 0.0])
    _hold(twin, 2.0)
    twin.clear_force()  # release at t = 0
    m, d = twin.model, twin.data
    fx, tau_y = [], []
    for _ in range(round(1.6 / m.opt.timestep)):
        mujoco.mj_step(m, d)
        reading = twin.ft_raw() - twin.ft_bias
        fx.append(reading[0])
        tau_y.append(reading[4])
    fx, tau_y = np.array(fx), np.array(tau_y)
    rate = 1.0 / m.opt.timestep
    assert _dominant_frequency(fx, rate) == pytest.approx(C.MOUNT_ROCK_HZ, rel=0.08)
    assert _dominant_frequency(tau_y, rate) == pytest.approx(C.MOUNT_ROCK_HZ, rel=0.08)
    # Coupled (Fig. 3.4): the rocking shows in both channels, in phase or anti-phase.
    assert abs(np.corrcoef(fx, tau_y)[0, 1]) > 0.8
    # Damped: the envelope decays as exp(-zeta w t) near the mount's designed damping ratio (the
    # base rocking on its soft wheel contacts adds a little: about 0.14 against 0.10 designed).
    period = round(rate / C.MOUNT_ROCK_HZ)
    peaks = [np.abs(fx[i * period : (i + 1) * period]).max() for i in range(1, 6)]
    zeta = np.log(peaks[0] / peaks[-1]) / (2 * math.pi * (len(peaks) - 1))
    assert C.MOUNT_DAMPING_RATIO * 0.8 < zeta < C.MOUNT_DAMPING_RATIO * 1.8


def _disturbance_rms(floor: str, speed: float = 0.3) -> float:
    twin = _twin(floor)
    samples = []
    for k in range(round(4.0 * C.CONTROL_HZ)):
        twin.step(np.array([speed, 0.0, 0.0]))
        if k >= C.CONTROL_HZ:  # after the acceleration ramp
            samples.append(twin.read().ft[:3])
    return float(np.sqrt(np.mean(np.sum(np.square(samples), axis=1))))


def test_stone_excites_the_sensor_more_than_vinyl_at_the_same_speed():
    vinyl, stone = _disturbance_rms("vinyl"), _disturbance_rms("stone")
    assert vinyl > 0.05, "roller ripple must excite the shell on a smooth floor too"
    assert stone > 1.1 * vinyl  # 1.21x: the tiles' steps and joints every 0.4 m


def test_driving_executes_the_commanded_twist():
    twin = _twin()
    command = np.array([0.3, -0.2, 0.5])
    for _ in range(round(2.0 * C.CONTROL_HZ)):
        twin.step(command)
    measured = np.mean([_step_twist(twin, command) for _ in range(25)], axis=0)
    np.testing.assert_allclose(measured, command, atol=0.02)


def _step_twist(twin: CannyTwin, command: np.ndarray) -> np.ndarray:
    twin.step(command)
    return twin.base_twist()


def test_acceleration_is_limited():
    twin = _twin()
    speeds = []
    for _ in range(10):
        twin.step(np.array([1.0, 0.0, 0.0]))
        speeds.append(twin.base_twist()[0])
    accel = np.diff(speeds) * C.CONTROL_HZ
    assert accel.max() < 1.3 * C.MAX_LIN_ACC
    assert speeds[-1] == pytest.approx(10 * C.MAX_LIN_ACC / C.CONTROL_HZ, rel=0.25)


# --- Kinematics and commands -------------------------------------------------------------------


def test_omni_kinematics_round_trips_twist_to_wheels_and_back():
    rng = np.random.default_rng(0)
    for twist in rng.normal(size=(100, 3)):
        np.testing.assert_allclose(wheel_speeds_to_twist(twist_to_wheel_speeds(twist)), twist)


def test_pure_rotation_drives_all_wheels_equally_and_translation_sums_to_zero():
    np.testing.assert_allclose(twist_to_wheel_speeds([0, 0, 1.0]), C.WHEEL_DISTANCE)
    assert abs(twist_to_wheel_speeds([0.4, -0.3, 0.0]).sum()) < 1e-12


def test_limits_keep_direction_and_respect_wheel_speed():
    twist = limit_twist(np.array([5.0, 5.0, 0.0]), np.array([0.7, 0.7, 0.0]), 1.0)
    assert twist[0] == pytest.approx(twist[1])
    assert np.hypot(twist[0], twist[1]) <= C.MAX_LIN_VEL + 1e-12
    assert np.abs(twist_to_wheel_speeds(twist)).max() <= C.WHEEL_MAX_SPEED + 1e-12


@pytest.mark.parametrize(
    "bad",
    [np.zeros(2), np.zeros((3, 1)), [0.1, np.nan, 0.0], [np.inf, 0, 0], "fast", None],
    ids=["shape2", "shape3x1", "nan", "inf", "string", "none"],
)
def test_bad_commands_raise_and_leave_the_simulation_untouched(bad):
    twin = _twin()
    twin.step([0.2, 0.0, 0.0])
    before = (twin.data.qpos.copy(), twin.data.qvel.copy(), twin.data.ctrl.copy(), twin.data.time)
    twist_before = twin.twist.copy()
    with pytest.raises(ValueError, match="twist command"):
        twin.step(bad)
    np.testing.assert_array_equal(twin.data.qpos, before[0])
    np.testing.assert_array_equal(twin.data.qvel, before[1])
    np.testing.assert_array_equal(twin.data.ctrl, before[2])
    assert twin.data.time == before[3]
    np.testing.assert_array_equal(twin.twist, twist_before)


# --- Laser and LEDs --------------------------------------------------------------------------


def test_laser_measures_a_wall_and_never_sees_the_robot():
    wall = Box("wall", pos=(2.0, 0.0, 0.5), size=(0.05, 2.0, 0.5))
    twin = _twin(obstacles=[wall])
    directions = laser_directions()
    ranges = laser_scan(twin.model, twin.data, twin.ids.laser_site, directions)
    forward = int(np.argmin(np.abs(np.arctan2(directions[:, 1], directions[:, 0]))))
    assert ranges[forward] == pytest.approx(2.0 - 0.05 - C.LASER_FORWARD, abs=0.01)
    backward = int(np.argmax(np.abs(np.arctan2(directions[:, 1], directions[:, 0]))))
    assert ranges[backward] == C.LASER_RANGE  # the tower and shell are invisible


def test_leds_light_on_the_side_the_push_comes_from():
    colors = led_colors(np.array([-30.0, 0.0, 0.0]))  # pushed on the front face
    facing = np.cos(np.radians(7.5 + 15.0 * np.arange(C.LED_COUNT)))
    assert colors[facing > 0.9, 0].min() > 0.5  # front LEDs glow red
    np.testing.assert_allclose(colors[facing < 0.0, :3], 0.1)  # the back stays off
    np.testing.assert_allclose(led_colors(np.zeros(3))[:, :3], 0.1)


# --- Sensor noise and state ------------------------------------------------------------------


def test_sensor_noise_has_the_configured_sigma_and_is_seeded():
    noise = SensorNoise(force_sigma=0.5, torque_sigma=0.02, acc_sigma=0.1, gyro_sigma=0.01)
    twin = CannyTwin(noise=noise, seed=7)
    clean = CannyTwin(noise=SensorNoise.none(), seed=7)
    samples, truth = [], []
    for _ in range(600):
        for t in (twin, clean):
            t.step(np.zeros(3))
        samples.append(np.r_[twin.read()])
        truth.append(np.r_[clean.read()])
    error = np.array(samples) - np.array(truth)
    np.testing.assert_allclose(error.std(axis=0), noise.sigmas(), rtol=0.15)
    again = CannyTwin(noise=noise, seed=7)
    again.step(np.zeros(3))
    first = CannyTwin(noise=noise, seed=7)
    first.step(np.zeros(3))
    np.testing.assert_array_equal(np.r_[again.read()], np.r_[first.read()])


def test_twin_pickles_and_continues_identically():
    import pickle

    twin = _twin()
    twin.step(np.array([0.3, 0.1, 0.2]))
    copy = pickle.loads(pickle.dumps(twin))
    for t in (twin, copy):
        for _ in range(20):
            t.step(np.array([0.3, 0.1, 0.2]))
    np.testing.assert_array_equal(copy.data.qpos, twin.data.qpos)
    np.testing.assert_array_equal(np.r_[copy.read()], np.r_[twin.read()])


def test_tipping_moment_of_the_wheel_triangle():
    # The front wheel pair's edge lies D/2 = 8.75 cm ahead of the centre: a push from behind at
    # 1.2 m tips the robot once F * 1.2 m exceeds m g D/2 = 28 N m (about 23 N).
    limit = total_robot_mass() * C.GRAVITY * C.WHEEL_DISTANCE / 2.0 / 1.2
    for force, tips in ((0.8 * limit, False), (1.2 * limit, True)):
        twin = _twin()
        origin, rot = twin.sensor_frame()
        point = origin + rot @ np.array([-C.SHELL_INRADIUS, 0.0, 1.2 - C.SENSOR_HEIGHT])
        twin.apply_force(point, rot @ np.array([force, 0.0, 0.0]))
        tilt = 0.0
        for _ in range(100):
            twin.step(np.zeros(3))
            tilt = max(tilt, twin.tilt())
        assert (tilt > math.radians(15.0)) is tips, (force, math.degrees(tilt))


def test_fast_twist_limits_equal_a_plain_reference_implementation():
    def reference(cmd, prev, dt):
        v = np.array(cmd[:2], dtype=float)
        if np.linalg.norm(v) > C.MAX_LIN_VEL:
            v *= C.MAX_LIN_VEL / np.linalg.norm(v)
        w = np.clip(cmd[2], -C.MAX_ANG_VEL, C.MAX_ANG_VEL)
        dv = v - prev[:2]
        if np.linalg.norm(dv) > C.MAX_LIN_ACC * dt:
            dv *= C.MAX_LIN_ACC * dt / np.linalg.norm(dv)
        dw = np.clip(w - prev[2], -C.MAX_ANG_ACC * dt, C.MAX_ANG_ACC * dt)
        twist = np.r_[prev[:2] + dv, prev[2] + dw]
        peak = np.abs(twist_to_wheel_speeds(twist)).max()
        return twist * min(1.0, C.WHEEL_MAX_SPEED / peak) if peak > 0 else twist

    rng = np.random.default_rng(3)
    for _ in range(500):
        cmd, prev = rng.normal(size=3) * 2.0, rng.normal(size=3) * 0.7
        dt = rng.choice([0.02, 0.5])
        np.testing.assert_allclose(limit_twist(cmd, prev, dt), reference(cmd, prev, dt), atol=1e-12)
