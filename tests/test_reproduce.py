"""The main job's report: every finding judged, quick figures apart, files linked."""

from __future__ import annotations

import argparse
import json

import numpy as np

from canny_twin import cli, reproduce
from canny_twin.reproduce import Finding, StageResult, num, summarize, write_report


def _results(tmp_path):
    replay = tmp_path / "demo.rrd"
    replay.write_bytes(b"x")
    plot = tmp_path / "results" / "fig.png"
    plot.parent.mkdir()
    plot.write_bytes(b"x")
    good = Finding("a.good", "good finding", "1.00", "1.0", "<= 2", np.float64(1.0) <= 2, "b")
    bad = Finding("a.bad", "bad finding", "3.00", "1.0", "<= 2", np.float64(3.0) <= 2, "b")
    missing = Finding("a.none", "missing model", "not evaluated", "", "<= 2", None, "b")
    quick = Finding("a.quick", "quick finding", "9.00", "", "<= 2", False, "quick run")
    return {
        "a": StageResult(
            findings=[good, bad, missing],
            quick=[quick],
            files=[replay, plot],
            rows=[("extra", "1.23", "")],
        ),  # fmt: skip
    }


def test_report_counts_only_findings_and_marks_each(tmp_path):
    results = _results(tmp_path)
    args = argparse.Namespace(full=False, out=tmp_path)
    summary = summarize(args, results, {"a": 1.5}, (0.5, 0.5, 0.5), 2.0)
    assert (summary["targets_met"], summary["targets_total"]) == (1, 3)
    assert summary["targets"]["a.bad"]["met"] is False  # np.bool_ becomes a JSON bool
    assert summary["mode"] == "quick" and "mujoco" in summary["versions"]
    json.dumps(summary, default=str)
    write_report(tmp_path / "report.md", summary, results)
    text = (tmp_path / "report.md").read_text()
    assert "**1 of 3 targets met.**" in text
    assert "| bad finding | 3.00 | 1.0 | <= 2 | **missed** | b |" in text
    assert "**not evaluated**" in text
    quick_part = text[text.index("## Quick training") :]
    assert (
        "quick finding" in quick_part and "quick finding" not in text[: len(text) - len(quick_part)]
    )
    assert "[demo.rrd](demo.rrd): open with `rerun " in text
    assert "[results/fig.png](results/fig.png)" in text
    assert "commit:" in text and "load average" in text


def test_numbers_are_rounded_to_what_they_mean():
    assert num(0.123456789) == "0.123"
    assert num(130840.123) == "130,840"
    assert num(float("nan")) == "n/a"
    assert num(12.3456) == "12.3"


def test_model_stage_writes_report_and_json(tmp_path):
    assert cli.main(["reproduce", "--stages", "model", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "results" / "reproduce.json").read_text())
    assert data["targets_total"] == 3 and data["targets_met"] == 3, data["targets"]
    for key in ("wall_s", "stages", "load_avg", "versions", "mode"):
        assert key in data
    assert data["stages"]["model"]["wall_s"] > 0
    assert "3 of 3 targets met" in (tmp_path / "report.md").read_text()


def test_every_stage_is_reachable_from_the_command_line():
    parser = cli.build_parser()
    args = parser.parse_args(["reproduce", "--stages", *reproduce.STAGES])
    assert args.stages == list(reproduce.STAGES)


def test_collision_findings_without_and_with_the_shipped_model():
    missing = reproduce._collision_findings({"missing": ["collision_dilated_fcn_twin"]})
    assert len(missing) == 4 and all(f.met is None for f in missing)
    assert "not shipped" in missing[0].ours
    res = {"ap.occupancy": 0.577, "ap.dilated_fcn.twin": 0.753, "recall.dilated_fcn.twin": 0.895,
           "nav_collisions_per_100.learned": 1.9, "nav_collisions_per_100.occupancy": 46.7,
           "nav_paths": 90, "nav_pairs_per_room": 10, "segment_100_s": 0.2}  # fmt: skip
    from canny_twin.studies.collision_maps import map_targets

    res["targets"] = map_targets(res, "dilated_fcn.twin")
    found = {f.key: f for f in reproduce._collision_findings(res)}
    assert all(f.met for f in found.values()) and len(found) == 4
    assert found["collision.ap_dilated_ge_occupancy_plus_10"].ours == "75.3 % vs 67.7 %"
    assert found["collision.segment_100_le_0.31_s"].basis == reproduce.MACHINE


def test_the_full_force_stage_retrains_the_perception_tdnn_too(tmp_path, monkeypatch):
    """``--full`` retrains every shipped model: chapter 3's run, then the perception TDNN on the
    suite and the hands (its figures in the stage's rows); the quick mode trains no hands."""
    from canny_twin.studies import force_filters

    runs = []

    def fake_run(options, write_replay=None):
        runs.append(options)
        return {"e_F.nn.vinyl": 1.5, "e_F.nn.hands": 3.7}

    monkeypatch.setattr(force_filters, "run", fake_run)
    monkeypatch.setattr(force_filters, "evaluate_shipped", lambda *a, **k: {})
    monkeypatch.setattr(force_filters, "_figures", lambda res: [])
    monkeypatch.setattr(reproduce, "_force_findings", lambda *a: [])
    for full in (True, False):
        runs.clear()
        args = argparse.Namespace(full=full, out=tmp_path, workers=1, backend="local",
                                  address=None)  # fmt: skip
        out = reproduce.stage_force(args, log=lambda s: None)
        assert [o.hands for o in runs] == ([False, True] if full else [False])
        assert any("perception TDNN" in row[0] for row in out.rows) == full


def test_the_full_push_stage_retrains_the_ppo_baseline(tmp_path, monkeypatch):
    """``--full`` retrains the PPO baseline at its shipped budget; the quick mode evaluates the
    shipped policy (both shown in the stage's rows, labelled)."""
    from canny_twin.studies import social_navigation

    twin = {"min_dist_error_m": 0.05, "pushes": {"cycle1": 1.6, "cycle2": 1.2},
            "push_force_n": {"p95": 40.0}, "k_combined": -0.9, "k_mean": -1.0, "k_median": -1.0,
            "paths": {"learned": {"min_dist_m": {"mean": 0.7}}}, "tipped": 0.0}  # fmt: skip
    metrics = {"min_dist_m": 0.9, "pushes": 0.3, "success": 0.8, "return": 6.0, "episodes": 10}
    calls = []
    monkeypatch.setattr(social_navigation, "run_twin", lambda **k: twin)
    monkeypatch.setattr(social_navigation, "run_ppo", lambda **k: calls.append(("train", k))
                        or {"ppo": metrics, "budget_steps": 150_000})  # fmt: skip
    monkeypatch.setattr(social_navigation, "evaluate_shipped_ppo",
                        lambda: calls.append(("shipped", {})) or metrics)  # fmt: skip
    for full in (True, False):
        calls.clear()
        args = argparse.Namespace(full=full, out=tmp_path, workers=1, backend="local",
                                  address=None)  # fmt: skip
        out = reproduce.stage_push(args, log=lambda s: None)
        assert [c[0] for c in calls] == (["train"] if full else ["shipped"])
        if full:
            assert calls[0][1]["quick"] is False
        row = next(r for r in out.rows if "PPO" in r[0])
        assert ("retrained (150,000 steps)" in row[0]) == full and row[1] == "80 % / 0.3 / 0.90 m"


def test_the_full_contact_stage_counts_false_alarms_at_the_full_budget(tmp_path, monkeypatch):
    from canny_twin.studies import contact_types, whole_body

    budgets = []
    fa = {f"false_alarms_per_h.{s}.{m}": v for s, v in (("raw", 10.0), ("filtered", 0.0))
          for m in ("spinning", "braking")}  # fmt: skip
    fa.update({"missed_contacts_pct.raw": 0.0, "missed_contacts_pct.filtered": 0.0})

    def fake_false_alarms(episodes, seconds, seed, log=print):
        budgets.append((episodes, seconds))
        return fa

    monkeypatch.setattr(whole_body, "false_alarm_section", fake_false_alarms)
    monkeypatch.setattr(contact_types, "run", lambda **k: {
        "net": {"accuracy": 0.95, "push_as_collision_pct": 0.5, "collision_as_push_pct": 2.0},
        "counts": {"test": {"push": 10}}})  # fmt: skip
    monkeypatch.setattr(contact_types, "evaluate_shipped", lambda *a, **k: {
        "accuracy": 0.95, "push_as_collision_pct": 0.5, "collision_as_push_pct": 2.0,
        "events": 10})  # fmt: skip
    monkeypatch.setattr(reproduce, "_reaction_in_the_hallway", lambda *a: None)
    import canny_twin.replay.contact_types as replay

    monkeypatch.setattr(replay, "write_contact_replay", lambda *a, **k: argparse.Namespace(
        path=tmp_path / "x.rrd", events=[]))  # fmt: skip
    for full in (True, False):
        budgets.clear()
        args = argparse.Namespace(full=full, out=tmp_path, workers=1, backend="local",
                                  address=None)  # fmt: skip
        out = reproduce.stage_contact(args, log=lambda s: None)
        want = (whole_body.FULL["episodes"], whole_body.FULL["seconds"]) if full else (6, 5.0)
        assert budgets == [want]
        spin = next(f for f in out.findings if f.key == "contact.fewer_false_alarms_spinning")
        assert spin.basis.startswith("full run" if full else "quick run") and spin.met
