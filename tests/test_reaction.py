"""The reaction policy (issue 17 item 2): yield to a push, stop and mark at a collision, ignore a
lean; in CannyCollision-v0 as ``reaction=True``."""

from __future__ import annotations

from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest

import canny_twin  # noqa: F401  (registers the ids)
from canny_twin.envs.drive_policies import make_policy
from canny_twin.envs.reaction import ContactReaction
from canny_twin.robot import contact_events as ce


class _Always:
    """A stand-in classifier that gives every window one class."""

    def __init__(self, kind: str) -> None:
        self.kind = kind

    def classify(self, windows: np.ndarray) -> np.ndarray:
        return np.full(len(windows), ce.CLASSES.index(self.kind))


def _sample(force_x: float):
    percept = SimpleNamespace(wrench=np.r_[force_x, 0.0, 0.0, 0.0, 0.0, 0.0], p_push=1.0,
                              impact_point=np.array([0.24, 0.0, 0.5]))  # fmt: skip
    reading = SimpleNamespace(ft=np.zeros(6), imu_acc=np.zeros(3), imu_gyro=np.zeros(3))
    return percept, reading


def _run(reaction: ContactReaction, forces) -> list[str]:
    modes = []
    for f in forces:
        percept, reading = _sample(f)
        reaction.observe(percept, reading, np.zeros(3), np.eye(3), np.zeros(3))
        modes.append(reaction.mode)
    return modes


def test_a_push_is_complied_with_then_yielded_to_until_it_ends() -> None:
    reaction = ContactReaction(runtime=_Always("push"))
    after = ce.WINDOW - ce.PRE
    quiet = round(ce.REFRACTORY * 50)  # control steps at 50 Hz
    # a hand that presses, lets go for a moment (a yielding shell slips from it) and presses
    # again is one push: the yield lasts until the shell has been quiet for REFRACTORY
    forces = [0.0] * 5 + [20.0] * (after + 10) + [0.0] * (quiet - 5) + [20.0] * 10
    modes = _run(reaction, forces + [0.0] * (quiet + 1))
    assert modes[4] == "drive" and modes[5] == "comply"  # the onset: compliant at once
    assert modes[5 + after - 1] == "yield"  # classified a push when its window was full
    assert set(modes[5 + after - 1 : len(forces)]) == {"yield"}  # the gap did not end it
    assert modes[len(forces) + quiet - 1] == "yield" and modes[-1] == "drive"  # it is over
    assert len(reaction.events) == 1
    reaction.mode = "comply"
    reaction._force_world = np.array([20.0, 0.0])
    # v = k F in the body frame: a robot facing +y is pushed to its right (-y body); while the
    # event is not classified the action is suspended, once it is a push it is added (Eq. 5.6)
    np.testing.assert_allclose(reaction.command(np.ones(3), yaw=np.pi / 2), [0.0, -0.6, 0.0],
                               atol=1e-12)  # fmt: skip
    reaction.mode = "yield"
    np.testing.assert_allclose(reaction.command(np.array([0.3, 0.2, 0.1]), yaw=np.pi / 2),
                               [0.3, -0.4, 0.1], atol=1e-12)  # fmt: skip


def test_a_collision_stops_and_marks_a_lean_hands_back() -> None:
    stop = ContactReaction(runtime=_Always("collision"))
    _run(stop, [0.0] * 3 + [60.0] * 50)
    assert stop.stopped and np.allclose(stop.marks[0], [0.24, 0.0, 0.5])
    assert np.all(stop.command(np.ones(3), yaw=0.0) == 0.0)
    lean = ContactReaction(runtime=_Always("lean"))
    modes = _run(lean, [0.0] * 3 + [30.0] * 50)
    assert modes[3] == "comply" and modes[-1] == "drive" and not lean.marks


def test_a_collision_perceived_without_a_point_at_its_onset_is_marked_where_it_gets_one() -> None:
    # the first samples of a press can lie below the 5 N from which an estimate has an impact
    # point: the event keeps the first point perceived before it is classified
    stop = ContactReaction(runtime=_Always("collision"))
    reading = SimpleNamespace(ft=np.zeros(6), imu_acc=np.zeros(3), imu_gyro=np.zeros(3))
    for k in range(3 + 50):
        force = 0.0 if k < 3 else 60.0
        point = np.array([0.24, 0.1, 0.6]) if k >= 6 else np.full(3, np.nan)
        percept = SimpleNamespace(wrench=np.r_[force, 0.0, 0.0, 0.0, 0.0, 0.0], p_push=1.0,
                                  impact_point=point)  # fmt: skip
        stop.observe(percept, reading, np.zeros(3), np.eye(3), np.array([1.0, 2.0, 0.0]))
    assert stop.stopped and len(stop.events) == 1
    np.testing.assert_allclose(stop.marks[0], [1.24, 2.1, 0.6])


def test_driving_into_furniture_stops_at_a_classified_collision_marked_where_it_hit() -> None:
    env = gym.make("CannyCollision-v0", room=1, reaction=True, max_episode_steps=600)
    env.reset(seed=1)
    policy = make_policy("forward", env.action_space.high, np.random.default_rng(1))
    first_touch = None
    for k in range(600):
        _, _, terminated, truncated, info = env.step(policy(k))
        if info["contact"] and first_touch is None:
            first_touch = info["impact_point"].copy()
        if terminated or truncated:
            break
    assert terminated and not info["tipped"] and info["contact_type"] == "collision"
    assert info["reaction_mode"] == "stopped" and first_touch is not None
    assert np.linalg.norm(info["collision_mark"][:2] - first_touch) < 0.15


def test_spinning_in_place_is_not_stopped() -> None:
    env = gym.make("CannyCollision-v0", room=1, reaction=True, max_episode_steps=400)
    env.reset(seed=1)
    policy = make_policy("spinning", env.action_space.high, np.random.default_rng(1))
    kinds = []
    for k in range(400):
        _, _, terminated, truncated, info = env.step(policy(k))
        kinds += [info["contact_type"]] if info["contact_type"] else []
        assert not terminated
    assert kinds and set(kinds) == {"nothing"}  # the raw reading's false alarms, classified


def test_bad_reaction_arguments_are_refused() -> None:
    with pytest.raises(TypeError, match="reaction must be True, False or a ContactReaction"):
        gym.make("CannyCollision-v0", reaction="yes")
    with pytest.raises(ValueError, match="needs a TDNN perception"):
        gym.make("CannyCollision-v0", reaction=True, perception="raw")
    with pytest.raises(ValueError, match="needs a TDNN perception"):  # a given reaction too
        gym.make("CannyCollision-v0", reaction=ContactReaction(), perception=None)


def test_the_push_env_s_reaction_yields_to_a_person_and_never_stops() -> None:
    # CannyPush-v0 with the reaction: the robot drives past the study's standing person; their
    # hand presses are classified as pushes (the network never saw a hand, only the force stick)
    # and no press is taken for a collision that would stop the robot in front of them
    env = gym.make("CannyPush-v0", reaction=True, participant=0)
    env.reset(seed=0)
    kinds, modes = [], set()
    for _ in range(800):
        _, _, terminated, truncated, info = env.step(np.array([0.4, 0.0, 0.0], np.float32))
        kinds += [info["contact_type"]] if info["contact_type"] else []
        modes.add(info["reaction_mode"])
        assert not (terminated and not info["is_success"])
        if terminated or truncated:
            break
    assert info["pushes"] >= 1 and "push" in kinds and "collision" not in kinds
    assert "comply" in modes and "stopped" not in modes
    with pytest.raises(TypeError, match="reaction must be True, False or a ContactReaction"):
        gym.make("CannyPush-v0", reaction=1)
    env.close()


def test_the_force_env_s_reaction_yields_along_the_stick_s_push() -> None:
    # CannyForce-v0 with the reaction: the robot drives on while the force stick presses; every
    # contact is a push, so none may be taken for a collision, and while the reaction yields the
    # executed planar twist less the action points along the stick's true force (v = k F on the
    # TDNN's estimate, added to the action)
    env = gym.make("CannyForce-v0", reaction=True, max_episode_steps=700)
    env.reset(seed=0)
    kinds, cosines = [], []
    action = np.array([0.2, 0.0, 0.0], np.float32)
    for _ in range(700):
        _, _, terminated, truncated, info = env.step(action)
        kinds += [info["contact_type"]] if info["contact_type"] else []
        force, command = info["wrench"][:2], info["command"][:2] - action[:2]
        if info["reaction_mode"] == "yield" and np.linalg.norm(force) > 5.0:
            # the wrench is in the sensor frame, whose axes are the base's up to the shell's rock
            cosines.append(command @ force / np.linalg.norm(command) / np.linalg.norm(force))
        assert not terminated
        if truncated:
            break
    assert kinds.count("push") >= 3 and "collision" not in kinds
    assert len(cosines) > 50 and np.median(cosines) > 0.95
    env.close()
    with pytest.raises(ValueError, match="needs motion=True"):
        gym.make("CannyForce-v0", reaction=True, motion=False)
    with pytest.raises(TypeError, match="reaction must be True, False or a ContactReaction"):
        gym.make("CannyForce-v0", reaction="on")


def test_the_push_env_s_reaction_runs_on_given_runtimes_as_on_the_shipped_ones() -> None:
    # CannyPush-v0 takes the reaction's perception and a ContactReaction on any runtimes: on the
    # shipped ones, given explicitly, the episode is the default reaction's, step for step
    from canny_twin.model_store import verified_file
    from canny_twin.robot.perception import TDNNRuntime

    runtime = ce.ContactTypeRuntime.load(verified_file("contact_type_runtime"))
    given = gym.make("CannyPush-v0", participant=0, perception=TDNNRuntime.shipped(),
                     reaction=ContactReaction(runtime=runtime))  # fmt: skip
    default = gym.make("CannyPush-v0", participant=0, reaction=True)
    a, _ = given.reset(seed=3)
    b, _ = default.reset(seed=3)
    kinds = []
    for _ in range(400):
        action = np.array([0.4, 0.0, 0.0], np.float32)
        a, *_, info_a = given.step(action)
        b, *_, info_b = default.step(action)
        np.testing.assert_array_equal(a, b)
        assert info_a["reaction_mode"] == info_b["reaction_mode"]
        kinds += [info_a["contact_type"]] if info_a["contact_type"] else []
    assert kinds  # the hand pressed: the runtimes were used
    with pytest.raises(ValueError, match="CannyPushEnv"):
        gym.make("CannyPush-v0", reaction=True, perception="no such estimator")


def test_compliance_on_the_action_adds_the_push_to_it() -> None:
    reaction = ContactReaction(runtime=_Always("push"), comply_on_action=True)
    reaction.mode = "comply"
    reaction._force_world = np.array([20.0, 0.0])
    np.testing.assert_allclose(reaction.command(np.array([0.3, 0.2, 0.1]), yaw=np.pi / 2),
                               [0.3, -0.4, 0.1], atol=1e-12)  # fmt: skip
    assert ContactReaction(runtime=_Always("push")).comply_on_action is False


def test_compliance_follows_the_perceived_force_plus_the_shell_s_lean() -> None:
    """Where the reaction runs v = k F, F holds the lean of a tilted shell past the dead band
    (ForceFeedback does the same for the study's push following); ``lean=False`` leaves it out."""
    from canny_twin.robot.sensors import lean_force
    from canny_twin.scenes.navigation import DEADBAND_N, dead_band

    c, s = np.cos(np.radians(6.0)), np.sin(np.radians(6.0))
    tilted = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])  # the top leans to -y
    lean = dead_band(lean_force(tilted), DEADBAND_N)
    assert lean[1] < -5.0
    for on in (True, False):
        reaction = ContactReaction(runtime=_Always("push"), lean=on)
        percept, reading = _sample(20.0)  # in the sensor frame: turned by ``tilted``
        reaction.observe(percept, reading, np.zeros(3), tilted, np.zeros(3))
        assert reaction.mode == "comply"
        expected = (tilted @ np.r_[20.0, 0.0, 0.0])[:2] + (lean if on else 0.0)
        np.testing.assert_allclose(reaction.command(np.ones(3), yaw=0.0)[:2],
                                   reaction.gain * expected, atol=1e-12)  # fmt: skip
