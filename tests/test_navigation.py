"""The omnidirectional path follower and force feedback of Sec. 5.4.1 / 5.5.3 (Eq. 5.6-5.7)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from canny_twin.robot import constants as C
from canny_twin.robot.sensors import lean_force
from canny_twin.robot.twin import CannyTwin
from canny_twin.scenes import hallway, navigation
from canny_twin.scenes.passing import HallwayScene, run_pass
from canny_twin.scenes.people import Participant

PATH = np.array([[2.0, 0.0], [-4.0, 0.0]])


@pytest.mark.parametrize("offset", [-2.0, -0.1, 0.0, 0.05, 3.0])
def test_follower_limits_along_and_sideways(offset: float) -> None:
    f = navigation.PathFollower(PATH)
    v = f.velocity(np.array([0.0, offset]))
    assert v[0] == pytest.approx(-navigation.NAV_SPEED)  # 0.4 m/s along the path (towards -x)
    assert abs(v[1]) <= navigation.MAX_LATERAL + 1e-12  # sideways correction limited to 0.2 m/s
    assert np.sign(v[1]) == -np.sign(offset) or offset == 0.0
    assert abs(v[1]) == pytest.approx(
        min(navigation.LATERAL_GAIN * abs(offset), navigation.MAX_LATERAL)
    )


def test_follower_stops_at_the_goal_and_progress_is_monotonic() -> None:
    f = navigation.PathFollower(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]))
    f.velocity(np.array([1.5, 0.0]))
    seg, _, _ = f.error(np.array([0.2, 0.0]))  # pushed back: no jump back along the path
    assert seg == 1
    assert np.allclose(f.velocity(np.array([2.0, 0.0])), 0.0)


def test_force_feedback_is_proportional() -> None:
    fb = navigation.ForceFeedback(source="contact", gain=0.03)
    np.testing.assert_allclose(fb.velocity(np.array([10.0, -20.0])), [0.3, -0.6])
    with pytest.raises(ValueError):
        navigation.ForceFeedback(source="nonsense")


def test_ft_filter_ignores_small_forces_and_passes_pushes() -> None:
    filt = navigation.FtForceFilter()
    eye = np.eye(3)
    for _ in range(50):
        out = filt.update_world(np.r_[1.0, 1.0, 0, 0, 0, 0], np.r_[0, 0, 9.81], eye)
    assert np.allclose(out, 0.0)
    for _ in range(50):
        out = filt.update_world(np.r_[0.0, 20.0, 0, 0, 0, 0], np.r_[0, 0, 9.81], eye)
    assert out[1] == pytest.approx(17.0, abs=0.5)


def _tilted(deg: float, axis=(0.6, 0.8, 0.0)) -> np.ndarray:
    """The rotation by ``deg`` about a horizontal unit ``axis`` (3, 3)."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    t = math.radians(deg)
    return np.eye(3) + math.sin(t) * k + (1 - math.cos(t)) * k @ k


def test_lean_force_is_the_shell_s_weight_towards_the_lean() -> None:
    np.testing.assert_allclose(lean_force(np.eye(3)), [0.0, 0.0])
    r = _tilted(5.0, axis=(1.0, 0.0, 0.0))  # about +x: the top leans towards -y
    f = lean_force(r)
    assert f[1] < 0.0 and abs(f[0]) < 1e-12
    assert np.linalg.norm(f) == pytest.approx(C.SHELL_MASS * C.GRAVITY * math.sin(math.radians(5)))
    with pytest.raises(ValueError, match="rotation must be"):
        lean_force(np.eye(2))


def test_the_ft_reading_of_a_held_leaning_shell_is_its_lean_force() -> None:
    """Physics behind ForceFeedback.lean: the base held 4 deg off vertical (wheels off the
    floor) until the mount's rocking has died out; the tared reading, turned into the world,
    then shows the shell's weight towards the lean, m g sin(4 deg) = 6.8 N."""
    twin = CannyTwin(seed=0)
    twin.reset()
    m, d = twin.model, twin.data
    i, j = twin.ids.base_qpos, twin.ids.base_qvel
    axis = np.array([0.6, 0.8, 0.0])
    half = math.radians(4.0) / 2
    quat = np.r_[math.cos(half), math.sin(half) * axis]
    pos = d.qpos[i : i + 3] + np.array([0.0, 0.0, 0.05])
    for _ in range(1500):  # 3 s: the 5 Hz rocking (damping ratio 0.05) decays to about 1 %
        d.qpos[i : i + 3], d.qpos[i + 3 : i + 7], d.qvel[j : j + 6] = pos, quat, 0.0
        mujoco.mj_step(m, d)
    reading = twin.read()
    _, rotation = twin.sensor_frame()
    expected = lean_force(rotation)
    assert np.linalg.norm(expected) > 6.0
    np.testing.assert_allclose((rotation @ reading.ft[:3])[:2], expected, atol=0.5)


class _Leaning:
    """A stand-in twin whose sensor is tilted by ``deg``: all ForceFeedback's lean reads."""

    def __init__(self, deg: float) -> None:
        self.rotation = _tilted(deg)

    def sensor_frame(self):
        return np.zeros(3), self.rotation


def test_every_source_but_the_ft_path_adds_the_lean_past_the_dead_band() -> None:
    twin = _Leaning(6.0)
    lean = lean_force(twin.rotation)
    fb = navigation.ForceFeedback(source="contact")
    fb.reset()
    np.testing.assert_allclose(fb.force(twin, np.zeros(3)),
                               navigation.dead_band(lean, navigation.DEADBAND_N))  # fmt: skip
    assert np.dot(fb.force(twin, np.zeros(3)), lean) > 0.0  # towards the lean: under the shell
    off = navigation.ForceFeedback(source="contact", lean=False)
    off.reset()
    np.testing.assert_allclose(off.force(twin, np.zeros(3)), [0.0, 0.0])
    # a lean within the dead band (1 deg: 1.7 N) moves nothing
    np.testing.assert_allclose(fb.force(_Leaning(1.0), np.zeros(3)), [0.0, 0.0])
    np.testing.assert_allclose(navigation.dead_band(np.array([3.0, 4.0]), 3.0), [1.2, 1.6])


def test_unpushed_run_keeps_to_the_path_at_the_study_speed() -> None:
    lay = hallway.layout()
    scene = HallwayScene(lay, [Participant("t", 0.8, 1, 0.03, 25.0, 0.66)])
    path = np.array([lay.start_xy + [0, 1.0], lay.start_xy + [-1.5, 1.0]])  # clear of people
    rec = run_pass(scene, path, pushes_enabled=False, max_time=3.0)
    speed = np.linalg.norm(np.diff(rec.xy[50:], axis=0), axis=1) / scene.twin.control_dt
    assert speed.mean() == pytest.approx(navigation.NAV_SPEED, abs=0.03)
    assert np.abs(rec.xy[:, 1] - path[0, 1]).max() < 0.03


def test_a_callable_source_is_taken_as_it_is_without_the_lean() -> None:
    # the hand presses' recorder runs the F/T path, whose reading holds the lean already
    class Twin(_Leaning):
        def read(self):
            return None

    twin = Twin(6.0)
    fb = navigation.ForceFeedback(source=lambda reading, rotation: np.array([4.0, -1.0]))
    fb.reset()
    np.testing.assert_allclose(fb.force(twin, np.zeros(3)), [4.0, -1.0])
