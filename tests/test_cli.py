"""The command line: a replay of the twin is written headless, and bad arguments fail clearly."""

from __future__ import annotations

import pytest

from canny_twin import cli, reproduce
from canny_twin.replay import read_entity_paths, read_time_points


def test_replay_command_writes_robot_plots_and_force_arrows(tmp_path):
    out = tmp_path / "demo.rrd"
    assert cli.main(["replay", "--seconds", "2.5", "--out", str(out)]) == 0
    assert out.exists() and not out.with_suffix(".rrd.tmp").exists()
    paths = read_entity_paths(out)
    expected = ["world/base", "world/shell", "world/shell/led_0", "world/arrows/push_true"]
    expected += ["world/arrows/push_estimate", "plots/ft/force/x", "plots/imu/acc/z"]
    for entity in expected:
        assert entity in paths, entity
    assert len(read_time_points(out)) == 125  # 2.5 s at 50 Hz


def test_replay_into_a_missing_folder_fails_clearly(tmp_path):
    with pytest.raises(SystemExit, match="does not exist"):
        cli.main(["replay", "--seconds", "1", "--out", str(tmp_path / "no" / "demo.rrd")])


def test_reproduce_model_stage_writes_a_report(tmp_path):
    assert cli.main(["reproduce", "--stages", "model", "--out", str(tmp_path)]) == 0
    report = (tmp_path / "report.md").read_text()
    assert "shell weight at rest on stone" in report


@pytest.mark.parametrize(
    "name", ["sim_speed", "social_navigation", "force_filters", "collision_maps"]
)
def test_every_benchmark_imports_as_a_main_job_stage(name):
    module = reproduce._benchmark(name)
    assert hasattr(module, "main")
