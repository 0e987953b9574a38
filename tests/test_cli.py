"""The command line: a replay of the twin is written headless, and bad arguments fail clearly."""

from __future__ import annotations

import argparse
import ast
import importlib
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from canny_twin import cli, cli_args
from canny_twin.replay.recorder import read_entity_paths, read_time_points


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


def test_replay_into_a_missing_folder_creates_it(tmp_path):
    # the output rule (canny_twin.cli): a file output's missing parent folders are created
    out = tmp_path / "no" / "such" / "demo.rrd"
    assert cli.main(["replay", "--seconds", "0.2", "--out", str(out)]) == 0
    assert out.is_file()


BENCHMARKS = sorted((Path(__file__).resolve().parents[1] / "benchmarks").glob("*.py"))


@pytest.mark.parametrize("script", BENCHMARKS, ids=[p.stem for p in BENCHMARKS])
def test_every_benchmark_is_a_thin_script_over_its_study(script):
    # a benchmark imports its pipeline from canny_twin.studies (the module the main job calls)
    tree = ast.parse(script.read_text())
    studies = [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
               and (n.module or "").startswith("canny_twin.studies.")]  # fmt: skip
    assert len(studies) == 1, studies
    study = importlib.import_module(studies[0])
    assert callable(study.main)
    run = subprocess.run([sys.executable, str(script), "--help"], capture_output=True, text=True,
                         timeout=300, cwd=script.parents[1])  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "usage" in run.stdout.lower() and "--help" in run.stdout


# --- help ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "shows"),
    [
        ([], ["reproduce", "replay", "generate", "info"]),
        (["reproduce"], ["--stages", "--out"]),
        (["replay"], ["--seconds", "--seed", "--out", ".rrd"]),
        (["generate"], ["force", "collision"]),
        (["generate", "force"], ["--sets", "--scale", "--workers", "vinyl_rest_test"]),
        (["generate", "collision"], ["--examples", "--splits", "--workers"]),
        (["generate", "hand-presses"], ["--sets", "--workers", "hands_train", "hands_test"]),
        (["info"], ["--floor"]),
    ],
)
def test_every_help_exits_0_and_lists_the_options(argv, shows, capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main([*argv, "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: canny-twin")
    for text in shows:
        assert text in out, text


# --- bad arguments: exit 2, one line naming the argument and what is allowed, no traceback --------


def _bad(argv: list[str], capsys) -> str:
    """Run ``argv``, expect exit 2, return the one error line."""
    with pytest.raises(SystemExit) as exit_:
        cli.main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if "error:" in line]
    assert len(lines) == 1, err
    return lines[0]


@pytest.fixture
def a_file(tmp_path: Path) -> Path:
    path = tmp_path / "notes.txt"
    path.write_text("not a folder\n")
    return path


REPLAY = ["replay", "--seconds", "0.2"]
FORCE = ["generate", "force", "--quiet", "--workers", "1"]
COLLISION = ["generate", "collision", "--quiet", "--workers", "1"]


@pytest.mark.parametrize(
    ("args", "name", "allowed"),
    [
        (["--seed", "-3"], "--seed", ">= 0, got -3"),
        (["--seed", "two"], "--seed", "integer"),
        (["--seconds", "0"], "--seconds", "> 0"),
        (["--seconds", "-1"], "--seconds", "> 0"),
        (["--seconds", "nan"], "--seconds", "finite"),
        (["--seconds", "inf"], "--seconds", "finite"),
        (["--seconds", "abc"], "--seconds", "number"),
    ],
)
def test_replay_rejects_bad_numbers(args, name, allowed, tmp_path, capsys):
    line = _bad([*REPLAY, *args, "--out", str(tmp_path / "demo.rrd")], capsys)
    assert f"argument {name}:" in line and allowed in line
    assert not (tmp_path / "demo.rrd").exists()


def test_replay_out_must_be_an_rrd_file_in_a_writable_place(tmp_path, a_file, capsys):
    line = _bad([*REPLAY, "--out", str(tmp_path)], capsys)  # an existing folder
    assert "argument --out:" in line and "is a folder" in line and ".rrd" in line
    line = _bad([*REPLAY, "--out", str(tmp_path / "demo.txt")], capsys)  # wrong suffix
    assert "argument --out:" in line and "must be a .rrd file" in line
    line = _bad([*REPLAY, "--out", str(a_file / "demo.rrd")], capsys)  # a file as its folder
    assert "argument --out:" in line and "is a file" in line
    line = _bad([*REPLAY, "--out", str(tmp_path / "new" / "demo.rrd"), "--seed", "-1"], capsys)
    assert "argument --seed:" in line
    assert not (tmp_path / "new").exists()  # parsing creates nothing


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses /proc as read-only")
def test_an_unwritable_output_location_is_an_error_naming_the_argument(capsys):
    line = _bad([*REPLAY, "--out", "/proc/canny-twin/demo.rrd"], capsys)
    assert "argument --out:" in line and "cannot write" in line
    line = _bad([*FORCE, "--out", "/proc/canny-twin"], capsys)
    assert "argument --out:" in line and "cannot write" in line


def test_an_unwritable_folder_is_an_error_even_where_os_access_says_yes(tmp_path, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir()

    def refuse(*args, **kwargs):
        raise PermissionError("read-only")

    monkeypatch.setattr(cli_args.tempfile, "TemporaryFile", refuse)
    with pytest.raises(argparse.ArgumentTypeError, match="cannot write to"):
        cli_args.output_folder(str(locked))
    with pytest.raises(argparse.ArgumentTypeError, match="cannot write to"):
        cli_args.output_file(".rrd")(str(locked / "a" / "demo.rrd"))


@pytest.mark.parametrize(
    ("args", "name", "allowed"),
    [
        (["--workers", "0"], "--workers", ">= 1, got 0"),
        (["--workers", "-2"], "--workers", ">= 1, got -2"),
        (["--seed", "-1"], "--seed", ">= 0"),
        (["--scale", "0"], "--scale", "> 0"),
        (["--scale", "-0.5"], "--scale", "> 0"),
        (["--scale", "nan"], "--scale", "finite"),
        (["--sets", ","], "--sets", "vinyl_motion_train"),
        (["--sets", ""], "--sets", "vinyl_motion_train"),
        (["--sets", "marble_motion_test"], "--sets", "carpet_motion_test"),
        (["--sets", "vinyl_rest_test,marble"], "--sets", "'marble'"),
    ],
)
def test_generate_force_rejects_bad_arguments(args, name, allowed, tmp_path, capsys):
    line = _bad([*FORCE, "--out", str(tmp_path / "force"), *args], capsys)
    assert f"argument {name}:" in line and allowed in line
    assert line.startswith("canny-twin generate force: error:")
    assert not (tmp_path / "force").exists()


def test_generate_force_out_must_be_a_folder(a_file, capsys):
    line = _bad([*FORCE, "--out", str(a_file)], capsys)
    assert "argument --out:" in line and "is a file; expected a folder" in line
    line = _bad([*FORCE, "--out", str(a_file / "force")], capsys)
    assert "argument --out:" in line and "is a file" in line


@pytest.mark.parametrize(
    ("args", "name", "allowed"),
    [
        (["--workers", "0"], "--workers", ">= 1"),
        (["--seed", "-5"], "--seed", ">= 0"),
        (["--examples", "0"], "--examples", ">= 1"),
        (["--splits", ","], "--splits", "train, val, test"),
        (["--splits", "holdout"], "--splits", "train, val, test"),
        (["--floor", "marble"], "--floor", "vinyl"),
    ],
)
def test_generate_collision_rejects_bad_arguments(args, name, allowed, tmp_path, capsys):
    line = _bad([*COLLISION, "--out", str(tmp_path / "c"), *args], capsys)
    assert f"argument {name}:" in line and allowed in line


def test_generate_collision_out_must_be_a_folder(a_file, capsys):
    line = _bad([*COLLISION, "--out", str(a_file)], capsys)
    assert "argument --out:" in line and "expected a folder" in line


def test_unknown_kind_and_unknown_option_exit_2(capsys):
    line = _bad(["generate", "marble"], capsys)
    assert "KIND" in line and "force" in line and "collision" in line
    line = _bad(["info", "--bogus"], capsys)
    assert "--bogus" in line


# --- generate collision: the options reach generate_dataset; the output folder is created -------


def test_generate_collision_passes_options_and_creates_its_folder(tmp_path, monkeypatch, capsys):
    import canny_twin.data.collision_data as cd

    calls = {}

    def fake(out_dir, config, *, seed, log, backend, progress):
        calls.update(out=Path(out_dir), config=config, seed=seed, workers=backend.workers)
        assert backend.kind == "local" and backend.address is None
        assert Path(out_dir).is_dir()
        counts = {"examples": config.examples, "positives": 3}
        (Path(out_dir) / "manifest.json").write_text(json.dumps({"counts": counts}))
        return Path(out_dir) / "collisions.h5"

    monkeypatch.setattr(cd, "generate_dataset", fake)
    out = tmp_path / "data" / "collision"
    argv = ["--out", str(out), "--examples", "40", "--splits", "test,val,test", "--seed", "7"]
    assert cli.main([*COLLISION, *argv, "--floor", "stone"]) == 0
    assert calls["out"] == out and calls["seed"] == 7 and calls["workers"] == 1
    assert calls["config"].examples == 40 and calls["config"].splits == ("test", "val")
    assert calls["config"].floor == "stone"
    assert "40 examples" in capsys.readouterr().out


HANDS = ["generate", "hand-presses", "--workers", "1"]


@pytest.mark.parametrize(
    ("args", "name", "allowed"),
    [
        (["--workers", "0"], "--workers", ">= 1"),
        (["--seed", "-1"], "--seed", ">= 0"),
        (["--sets", ","], "--sets", "hands_train"),
        (["--sets", "hands_holdout"], "--sets", "hands_val"),
    ],
)
def test_generate_hand_presses_rejects_bad_arguments(args, name, allowed, tmp_path, capsys):
    line = _bad([*HANDS, "--out", str(tmp_path / "h"), *args], capsys)
    assert f"argument {name}:" in line and allowed in line
    assert line.startswith("canny-twin generate hand-presses: error:")
    assert not (tmp_path / "h").exists()


def test_generate_hand_presses_passes_its_sets_seed_and_folder(tmp_path, monkeypatch, capsys):
    import canny_twin.data.hand_presses as hp

    calls = []

    def fake(out_dir, name, *, seed, backend):
        calls.append((Path(out_dir), name, seed, backend.workers))
        path = Path(out_dir) / f"{name}.h5"
        hp.manifest_path(path).write_text(json.dumps(
            {"frames": 10, "episodes": 2, "tipped_episodes": 1}))  # fmt: skip
        return path

    monkeypatch.setattr(hp, "generate", fake)
    out = tmp_path / "hands"
    assert (
        cli.main([*HANDS, "--out", str(out), "--sets", "hands_test,hands_val", "--seed", "3"]) == 0
    )
    assert calls == [(out, "hands_test", 3, 1), (out, "hands_val", 3, 1)]
    assert "hands_test" in capsys.readouterr().out


# --- the helpers themselves ----------------------------------------------------------------------


def test_name_list_all_keeps_the_allowed_order_and_drops_duplicates():
    parse = cli_args.name_list(["a", "b", "c"])
    assert parse("all") == ["a", "b", "c"]
    assert parse(" c, a ,c,") == ["c", "a"]


def test_output_helpers_check_only_and_the_command_creates(tmp_path):
    target = cli_args.output_file(".rrd")(str(tmp_path / "x" / "y" / "demo.rrd"))
    folder = cli_args.output_folder(str(tmp_path / "f" / "g"))
    assert not (tmp_path / "x").exists() and not (tmp_path / "f").exists()
    assert cli_args.make_parent(target) == target and target.parent.is_dir()
    assert cli_args.make_folder(folder) == folder and folder.is_dir()
    existing = tmp_path / "old.rrd"
    existing.write_bytes(b"")
    assert cli_args.output_file(".rrd")(str(existing)) == existing  # replaced, not refused
    assert math.isclose(cli_args.positive_float("1e-3"), 1e-3)


def test_generate_collision_writes_a_small_dataset_end_to_end(tmp_path, capsys):
    from canny_twin.data.collision_data import load_dataset

    out = tmp_path / "new" / "collision"
    argv = ["--out", str(out), "--examples", "9", "--splits", "test"]
    assert cli.main([*COLLISION, *argv]) == 0
    assert len(load_dataset(out / "collisions.h5")) == 9
    assert "wrote" in capsys.readouterr().out
