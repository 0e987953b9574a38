"""The hallway's hands as force data (issue 17 item 1): the twin's ground truth of what touches
the shell, and the hand-press sets in the suite's format."""

from __future__ import annotations

import json

import numpy as np
import pytest

from canny_twin.data import hand_presses as hp
from canny_twin.data.force_format import manifest_path
from canny_twin.envs.force import CannyForceEnv
from canny_twin.learners.force_filters import read_force_set
from canny_twin.scenes.people import STUDY_SEED, random_population


def test_the_shell_contact_wrench_is_the_force_stick_s_own_ground_truth() -> None:
    # the stick is the only thing that touches the shell of a standing CannyForce-v0 robot: the
    # twin's sum over the shell's contacts gives the stick's force and its moment about the
    # sensor, and its point, where the stick touches
    env = CannyForceEnv(motion=False)
    env.reset(seed=2)
    pressed = 0
    for _ in range(400):
        _, _, _, _, info = env.step(np.zeros(3, np.float32))
        wrench, point, contact = env.twin.shell_contact_wrench()
        assert contact == bool(info["contact"])
        if contact:
            pressed += 1
            np.testing.assert_allclose(wrench, info["wrench"], atol=1e-6)
            assert np.linalg.norm(point - info["impact_point"]) < 1e-6
        else:
            assert not wrench.any() and np.isnan(point).all()
    env.close()
    assert pressed > 50


def test_a_pass_records_the_hands_in_the_suite_s_fields() -> None:
    person = random_population(1, seed=hp.SETS["hands_train"][0])[0]
    arrays, facts = hp.record_pass(person, seed=5)
    n = len(arrays["ft"])
    assert n > 100 and set(arrays) == set(hp.FIELDS)
    contact = arrays["contact"].astype(bool)
    assert contact.any() and facts["pushes"] >= 1
    # a hand presses the upper shell (the hands' 1.05 m, the sensor at 0.522 m) with the
    # thesis' 0-50 N at most samples; the tared reading holds that force and the shell's motion
    force = np.linalg.norm(arrays["wrench"][contact, :3], axis=1)
    assert np.median(force) < 50.0
    assert np.nanmedian(arrays["impact_point"][contact, 2]) > 0.4
    assert np.isnan(arrays["impact_point"][~contact]).all()
    assert np.isnan(arrays["command"]).all() and not arrays["episode"].any()
    assert hp.YIELD_RANGE[0] <= facts["yield_factor"] <= hp.YIELD_RANGE[1]


def test_the_sets_never_hold_the_study_s_participants(tmp_path, monkeypatch) -> None:
    study = {p.preferred_distance_m for p in random_population(13, seed=STUDY_SEED)}
    for name in hp.SETS:
        people = {job[0].preferred_distance_m for job in hp.jobs(name, seed=0)}
        assert not people & study
    # a tiny set in the format: read back verified; a changed byte makes it incomplete
    monkeypatch.setitem(hp.SETS, "hands_val", (72, 1, 1))
    path = hp.generate(tmp_path, "hands_val", seed=0)
    data = read_force_set(path)
    assert hp.is_complete(path, "hands_val", 0) and len(data) > 100
    assert not hp.is_complete(path, "hands_val", 1)
    # made with another mujoco, the set is stale (its bytes would differ); a corrupt manifest
    # vouches for nothing; neither raises
    mpath = manifest_path(path)
    manifest = json.loads(mpath.read_text())
    mpath.write_text(json.dumps({**manifest, "versions": {**manifest["versions"],
                                                          "mujoco": "3.9.9"}}))  # fmt: skip
    assert not hp.is_complete(path, "hands_val", 0)
    mpath.write_text(json.dumps(manifest)[:40])
    assert not hp.is_complete(path, "hands_val", 0)
    mpath.write_text(json.dumps(manifest))
    assert hp.is_complete(path, "hands_val", 0)
    with pytest.raises(ValueError, match="unknown hand-press set"):
        hp.generate(tmp_path, "hands_all")
