"""The omnidirectional path follower and force feedback of Sec. 5.4.1 / 5.5.3 (Eq. 5.6-5.7)."""

from __future__ import annotations

import numpy as np
import pytest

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


def test_unpushed_run_keeps_to_the_path_at_the_study_speed() -> None:
    lay = hallway.layout()
    scene = HallwayScene(lay, [Participant("t", 0.8, 1, 0.03, 25.0, 0.66)])
    path = np.array([lay.start_xy + [0, 1.0], lay.start_xy + [-1.5, 1.0]])  # clear of people
    rec = run_pass(scene, path, pushes_enabled=False, max_time=3.0)
    speed = np.linalg.norm(np.diff(rec.xy[50:], axis=0), axis=1) / scene.twin.control_dt
    assert speed.mean() == pytest.approx(navigation.NAV_SPEED, abs=0.03)
    assert np.abs(rec.xy[:, 1] - path[0, 1]).max() < 0.03
