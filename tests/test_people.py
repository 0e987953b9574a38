"""Simulated participants: their body, their preferences and their pushes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from canny_twin.robot import constants as C
from canny_twin.scenes import hallway
from canny_twin.scenes import people as people_model
from canny_twin.scenes.passing import HallwayScene

PUSHER = people_model.Participant("t", 0.8, 1, 0.03, 25.0, 0.66)


@pytest.fixture(scope="module")
def scene() -> HallwayScene:
    return HallwayScene(hallway.layout(), [PUSHER])


def _hold(
    scene: HallwayScene, rel: tuple[float, float], steps: int = 60
) -> list[people_model.PushEvent]:
    person = scene.people[0]
    scene.reset(person.xy + np.array(rel))
    events = []
    for _ in range(steps):
        scene.people_act()
        scene.twin.step(np.zeros(3))
        scene.observe()
        events.append(person.event)
    return events


def test_person_in_reach_with_violated_preference_pushes_through_contact(scene) -> None:
    events = _hold(scene, (0.6, -0.3))  # ahead, 0.3 m right: the person prefers 0.8 m left
    assert events[-1].engaged and events[-1].in_reach and events[-1].contact
    force = np.mean([e.force for e in events[-20:]], axis=0)
    assert force[1] < -5.0  # pushed further right, away from the person (clearly right side)
    # the F/T sensor sees the same push (rotated into the world plane)
    _, rot = scene.twin.sensor_frame()
    ft = rot @ scene.twin.read().ft[:3]
    assert np.sign(ft[1]) == np.sign(force[1]) and abs(ft[1]) > 5.0


def test_a_press_rises_to_the_participants_strength_and_holds_it(scene) -> None:
    # the robot stands (zero twist) beside a person who wants it further away: from the first
    # touch the hand's force rises over PUSH_RISE_S (smoothstep) to push_strength_n, 25 N
    events = _hold(scene, (0.6, -0.3), steps=150)
    f = np.array([np.linalg.norm(e.force[:2]) for e in events])
    first = int(np.argmax(f > 0.5))
    rise = round(people_model.PUSH_RISE_S * C.CONTROL_HZ)
    assert 0 < first < 60
    assert f[first + rise // 3] < 0.6 * PUSHER.push_strength_n  # still rising a third in
    held = f[first + 2 * rise :]
    assert np.all(np.abs(held - PUSHER.push_strength_n) < 0.05 * PUSHER.push_strength_n)
    assert f.max() < 1.1 * PUSHER.push_strength_n  # no impact spike on a standing robot
    assert scene.people[0].pushes == 1


def test_person_out_of_reach_does_not_push(scene) -> None:
    events = _hold(scene, (2.0, 0.2), steps=40)
    assert events[-1].engaged and not events[-1].in_reach
    assert not any(e.contact for e in events)


def test_comfortable_robot_is_left_alone(scene) -> None:
    events = _hold(scene, (0.6, 1.0), steps=20)  # already 1 m to the preferred left
    assert not any(e.engaged or e.contact for e in events)


def test_rest_pose_is_the_zero_pose() -> None:
    assert people_model._fk(people_model.REST_POSE)[2] < -0.55  # hanging below the shoulder
    q = people_model._ik(np.array([0.45, 0.1, -0.3]))
    np.testing.assert_allclose(people_model._fk(q), [0.45, 0.1, -0.3], atol=1e-9)


def test_population_is_reproducible_and_has_study_size() -> None:
    assert len(people_model.study_population()) == people_model.STUDY_SIZE
    assert people_model.random_population(5, seed=1) == people_model.random_population(5, seed=1)
    assert people_model.random_population(5, seed=1) != people_model.random_population(5, seed=2)


def test_bad_preferences_raise() -> None:
    with pytest.raises(ValueError):
        people_model.Participant("x", 0.8, 0, 0.03, 25.0, 0.6)
    with pytest.raises(ValueError):
        people_model.Participant("x", 0.8, 1, 0.03, 25.0, 2.0)


def test_preferred_path_passes_at_the_preferred_distance_on_the_preferred_side() -> None:
    lay = hallway.layout()
    path = people_model.preferred_path(
        PUSHER, person_xy=lay.people_xy[0], start_xy=lay.start_xy, goal_xy=lay.goal_xy
    )
    d = np.linalg.norm(path - lay.people_xy[0], axis=1)
    assert d.min() == pytest.approx(PUSHER.preferred_distance_m, abs=0.01)
    assert path[np.argmin(d), 1] > lay.people_xy[0, 1]  # left of a person facing +x is +y
    assert math.isinf(
        people_model.predicted_distance(
            lay.start_xy + [5, 0],
            lay.people_xy[0],
            course=np.array([-1.0, 0]),
            left=np.array([0, 1.0]),
        )
    )


def test_a_person_eases_off_a_robot_that_starts_to_tip() -> None:
    e = people_model.EASE_OFF_TILT
    assert people_model.ease_off(0.0) == 1.0 and people_model.ease_off(e) == 1.0
    assert people_model.ease_off(1.5 * e) == pytest.approx(0.5)
    assert people_model.ease_off(2.0 * e) == 0.0 and people_model.ease_off(math.pi) == 0.0
