"""Contact perception in the loop (issue 17 item 1): the collision generator on the TDNN's
estimate, push following on it, and the whole-body benchmark's pure figures."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from canny_twin.data.collision_data import CollisionConfig, drive_room
from canny_twin.model_store import manifest
from canny_twin.robot import constants as C
from canny_twin.robot.perception import SHIPPED_RUNTIME
from canny_twin.scenes.navigation import ForceFeedback
from canny_twin.scenes.rooms import generate_room
from canny_twin.studies import whole_body as wb


def test_the_thesis_recipe_keeps_its_stored_configuration() -> None:
    """``perception`` off is absent from the stored configuration, so the thesis' datasets keep
    their bytes (and the checksums trained models are cached under)."""
    assert "perception" not in json.loads(CollisionConfig().to_json())
    stored = json.loads(CollisionConfig(perception="tdnn").to_json())
    assert stored["perception"] == "tdnn"
    # and the TDNN runtime it perceives with: a re-shipped TDNN makes the stored shards stale
    assert stored["perception_sha256"] == manifest(SHIPPED_RUNTIME)["sha256"]
    with pytest.raises(ValueError, match="perception must be one of"):
        CollisionConfig(perception="nn")


def test_the_generator_perceives_on_the_tdnn_the_same_way_twice() -> None:
    room = generate_room(0)
    cfg = CollisionConfig(perception="tdnn")
    a = drive_room(room, cfg, 120, seed=3)
    b = drive_room(room, cfg, 120, seed=3)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    raw = drive_room(room, dataclasses.replace(cfg, perception=None), 120, seed=3)
    assert a["label"].sum() >= 1 and raw["label"].sum() >= 1
    # driving forward at 0.4 m/s the two perceive the same runs' collisions, but the positives'
    # impact points come from different estimates
    assert not np.array_equal(a["pose"], raw["pose"])


def _feedback_forces(source: str) -> np.ndarray:
    """|F| (N) push following reacts to while the base starts (0.3 m/s) and stops, untouched."""
    from canny_twin.robot.twin import CannyTwin

    twin = CannyTwin(floor="vinyl", seed=2)
    twin.reset()
    feedback = ForceFeedback(source=source)
    feedback.reset(twin)
    out = []
    for k in range(150):
        twin.step(np.array([0.3, 0.0, 0.0]) if k < 100 else np.zeros(3))
        out.append(float(np.linalg.norm(feedback.force(twin, np.zeros(3)))))
    return np.array(out)


def test_push_following_on_the_tdnn_feels_less_of_its_own_motion_than_the_ft_path() -> None:
    """Nothing touches the robot: every newton is a velocity command (v_c = k F) the base gives
    itself. The F/T path (inertia compensated from the IMU, low-pass, 3 N dead band) passes
    the rocking after the start and the stop; the TDNN only a one-sample transient."""
    tdnn, ft = _feedback_forces("tdnn"), _feedback_forces("ft")
    assert tdnn.max() < 5.0 and tdnn.mean() < 0.2
    assert tdnn.mean() < ft.mean() / 4 and (tdnn > 2.0).sum() < (ft > 2.0).sum() / 4
    with pytest.raises(ValueError, match="force source must be one of"):
        ForceFeedback(source="nn")


def test_pooled_weights_the_motion_types_by_their_contacts() -> None:
    per = {
        "forward": {"x": {"contacts": 10, "missed_pct": 10.0, "delay_s": 0.02}},
        "turning": {"x": {"contacts": 30, "missed_pct": 0.0, "delay_s": 0.04}},
        "spinning": {"x": {"contacts": 0, "missed_pct": None, "delay_s": None}},
    }
    p = wb.pooled(per, "x")
    assert p["contacts"] == 40
    assert p["missed_contacts_pct"] == pytest.approx(2.5)
    assert p["detection_delay_ms"] == pytest.approx(1000 * (0.02 * 9 + 0.04 * 30) / 39)


def test_force_stats_count_only_samples_in_contact() -> None:
    forces = [np.array([[0.0, 0.0], [3.0, 4.0], [0.1, 0.1]]), np.array([[30.0, 40.0]])]
    s = wb.force_stats(forces)
    assert s["samples"] == 2 and s["max"] == 50.0 and s["p50"] == pytest.approx(27.5)
    assert wb.force_stats([np.zeros((3, 2))])["p95"] is None


def test_reaction_stats_weigh_what_the_robot_yielded_to_against_the_hands() -> None:
    from types import SimpleNamespace

    from canny_twin.studies.social_navigation import reaction_stats

    hand = np.array([[10.0, 0.0], [0.0, 10.0], [0.0, 0.0], [0.2, 0.0]])
    yielded = np.array([[10.0, 0.0], [0.0, 10.0], [3.0, 4.0], [5.0, 0.0]])
    s = reaction_stats([SimpleNamespace(force=hand, reaction=yielded)])
    assert s["impulse_over_hand"] == pytest.approx(30.0 / 20.2)
    assert s["impulse_without_hand_pct"] == pytest.approx(100.0 * 10.0 / 30.0)
    with pytest.raises(ValueError, match="reaction samples"):
        reaction_stats([SimpleNamespace(force=hand, reaction=yielded[:3])])
    with pytest.raises(ValueError, match="has no reaction"):
        reaction_stats([SimpleNamespace(force=hand, reaction=None)])


def test_targets_mark_what_the_sections_measured() -> None:
    res = {
        "false_alarms": {
            "false_alarms_per_h.raw.spinning": 100.0,
            "false_alarms_per_h.filtered.spinning": 0.0,
            "false_alarms_per_h.raw.forward": 0.0,
            "false_alarms_per_h.filtered.forward": 3.0,
            "missed_contacts_pct.raw": 2.0,
            "missed_contacts_pct.filtered": 8.0,
        },
        "push": {
            "ft": {
                "min_dist_error_m": 0.08,
                "push_force_n": {"p95": 53.0},
                "theta_mean": [0, 0, 0, -1.2],  # the per-participant mean is not the target
                "theta_combined": [0, 0, 0, 0.0],
            },
            "tdnn": {
                "min_dist_error_m": 0.1,
                "push_force_n": {"p95": 40.0},
                "theta_mean": [0, 0, 0, 0.0],
                "theta_combined": [0, 0, 0, -1.2],
            },
        },
    }
    met = wb.targets(res)
    assert met["fewer_false_alarms.spinning"] and "fewer_false_alarms.forward" not in met
    assert not met["missed_contacts_within_5_points"]
    assert met["push_tdnn_distance_error_within_5cm"]
    assert not met["push_force_p95_le_50.ft"] and met["push_force_p95_le_50.tdnn"]
    assert not met["k_negative_within_2x.ft"] and met["k_negative_within_2x.tdnn"]
    assert "table4_1_filtered_ap_not_worse" not in met
    res["push"]["tdnn"]["min_dist_error_m"] = 0.3  # the same k from runs that miss 0.1 m
    assert not wb.targets(res)["k_negative_within_2x.tdnn"]


def test_reaction_rates_count_stops_after_a_touch_and_false_stops_before_one() -> None:
    p = np.array([1.0, 2.0, 0.5])

    def ep(touch, stop, steps=500, mark=(1.1, 2.0, 0.5)):
        return {"touch": touch, "touch_point": None if touch is None else p[:2], "stop": stop,
                "mark": np.array(mark), "kinds": ["collision"] if stop else [], "tipped": False,
                "steps": steps}  # fmt: skip

    r = wb.reaction_rates([ep(100, 140), ep(200, None), ep(None, 50, steps=51), ep(None, None)])
    assert r["touched"] == 2 and r["stopped_at_collision_pct"] == 50.0
    assert r["false_stops"] == 1  # stopped with nothing touched
    free_s = (100 + 200 + 51 + 500) * 0.02  # driving before any touch
    assert r["false_stops_per_h"] == pytest.approx(3600.0 / free_s)
    assert r["stop_delay_ms"] == pytest.approx(800.0) and r["mark_error_m"] == pytest.approx(0.1)


def test_steady_press_reading_feeds_the_press_wrench() -> None:
    """An estimator that returns its reading reads every steady press at its force; the
    wrench fed is a press at the face's inward normal (torque r x F at the sensor)."""
    seen = []

    class Identity:
        def reset(self) -> None:
            pass

        def update(self, ft, imu):
            seen.append(np.array(ft))
            return np.array(ft), 1.0

    res = wb.steady_press_reading(Identity())
    assert res["min"] == pytest.approx(1.0) and res["max"] == pytest.approx(1.0)
    assert len(res["1.05m_25N"]) == len(C.SHELL_FACE_ANGLES)
    f, tau = seen[-1][:3], seen[-1][3:]
    assert np.linalg.norm(f) == pytest.approx(wb.STEADY_FORCES_N[-1])
    lever = wb.STEADY_HEIGHTS_M[-1] - C.SENSOR_HEIGHT  # horizontal push: |tau_xy| = |F| h
    assert np.linalg.norm(tau[:2]) == pytest.approx(np.linalg.norm(f) * lever, rel=1e-9)


def test_reaction_push_summary_counts_classes_and_collision_share() -> None:
    ep = {"reached": True, "tipped": False, "stopped": False, "pushes": 2, "min_dist_m": 0.7,
          "time_s": 20.0, "kinds": ["push", "push", "nothing"],
          "pressed": [(0.5, 1.0), (0.2, 0.8), (2.0, 0.5), (7.0, 0.1)]}  # fmt: skip
    stuck = {**ep, "reached": False, "stopped": True, "time_s": 40.0, "kinds": ["collision"],
             "min_dist_m": 0.5, "pushes": 1}  # fmt: skip
    s = wb.reaction_push_summary([ep, stuck])
    assert s["reached_pct"] == 50.0 and s["stopped_pct"] == 50.0 and s["tipped_pct"] == 0.0
    assert s["time_to_goal_s"] == 20.0  # only the run that reached the goal
    assert s["events"] == {"nothing": 1, "collision": 1, "push": 2, "lean": 0}
    assert s["as_collision_pct"] == 25.0 and s["pushes_per_run"] == 1.5
    # the TDNN's reading of the hands by base tilt: medians per bin, both episodes' samples
    by_tilt = s["tdnn_over_hand_by_tilt"]
    assert by_tilt["0-1"] == {"median": pytest.approx(0.9), "samples": 4}
    assert by_tilt["1-3"]["median"] == 0.5 and by_tilt["3-6"] == {"median": None, "samples": 0}
    assert by_tilt["6-15"]["samples"] == 2
    res = {"reaction_push": {"reaction": s}}
    assert not wb.targets(res)["reaction_push_hands_as_collision_le_5pct"]
    res["reaction_push"]["reaction"] = wb.reaction_push_summary([ep])
    assert wb.targets(res)["reaction_push_hands_as_collision_le_5pct"]
    assert wb.reaction_push_summary([{**ep, "kinds": []}])["as_collision_pct"] is None


def test_a_run_of_some_sections_keeps_the_others_with_their_own_provenance() -> None:
    from canny_twin.provenance import keep_earlier_sections

    previous = {"provenance": {"commit": "old"}, "a": {"x": 1},
                "b": {"x": 2, "provenance": {"commit": "b's"}}, "c": {"x": 3}}  # fmt: skip
    res = {"a": {"x": 10, "provenance": {"commit": "new"}}}
    kept = keep_earlier_sections(res, previous, ("a", "b", "c", "d"), ran=["a"])
    assert kept == ["b", "c"]  # d was never run: nothing to keep
    assert res["a"] == {"x": 10, "provenance": {"commit": "new"}}  # this run's own stays
    assert res["b"]["provenance"] == {"commit": "b's"}
    assert res["c"]["provenance"] == {"commit": "old"}  # from before per-section provenance


def test_contact_dropouts_count_single_samples_lost_between_two_in_contact() -> None:
    from canny_twin.studies.whole_body import contact_dropouts

    # a lone sample below the people's 0.5 N touch inside a press counts (twice here, one of
    # them 0.3 N); a gap of two samples and the press's two ends do not
    forces = np.array([0.0, 20.0, 0.0, 22.0, 21.0, 0.0, 0.0, 19.0, 0.3, 18.0, 0.0])
    assert contact_dropouts(forces) == (2, 5)
    assert contact_dropouts(np.zeros(4)) == (0, 0)


def test_tdnn_reading_reports_a_run_without_presses_instead_of_failing(monkeypatch) -> None:
    # a hand that never presses above PRESS_MIN_N (a contact too soft to register, as a softer
    # hand aimed at the equal-area cylinder was) leaves no ratio: the section says so
    monkeypatch.setattr(wb, "PRESS_MIN_N", 1e9)
    lines: list[str] = []
    out = wb.tdnn_reading_section(1, 1, log=lines.append)
    assert out["tdnn_over_hand.driving"] is None and out["samples.driving"] == 0
    assert any("driving n/a (0 samples)" in line for line in lines)


def test_push_seed_summary_pairs_each_participant_on_both_sources() -> None:
    def run(ft, tdnn, contact):
        return {
            name: {"min_dist_error_m": float(np.mean(np.abs(e))), "min_dist_errors_m": e,
                   "pushes_per_run": 1.0}
            for name, e in (("ft", ft), ("tdnn", tdnn), ("contact", contact))
        }  # fmt: skip

    per_seed = {
        0: run([0.02, -0.04], [-0.10, -0.12], [-0.08, -0.06]),
        1000: run([-0.06, 0.0], [-0.08, -0.06], [-0.07, -0.09]),
    }
    s = wb.push_seed_summary(per_seed)
    assert s["seeds"] == [0, 1000]
    assert s["tdnn"]["min_dist_error_m"] == pytest.approx([0.11, 0.07])
    assert s["tdnn"]["sd_m"] == pytest.approx(np.std([0.11, 0.07], ddof=1))
    d = s["tdnn_minus_ft"]
    assert d["per_seed_m"] == pytest.approx([0.08, 0.04]) and d["within_bar_share"] == 0.5
    # the pairs' mean is the difference of the sources' mean absolute errors
    assert d["pairs"] == 4 and d["mean"] == pytest.approx(0.06)
    assert d["ci95"][0] <= d["mean"] <= d["ci95"][1]
    met = wb.targets({"push_seeds": s})
    assert not met["push_tdnn_distance_error_within_5cm.seed_mean"]
    with pytest.raises(ValueError, match="at least 2 seeds"):
        wb.push_seed_summary({0: per_seed[0]})
