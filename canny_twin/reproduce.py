"""The main job, ``canny-twin reproduce``: every stage of the thesis' chapters on a quick default.

The stages run the model on each floor preset (weight at rest), a demo episode with its rerun
replay, the simulation-speed benchmark, the chapter-3 force filters, chapter 4's collision maps,
and chapter 5 (IRL on the study's real demonstrations, then simulated participants in the twin).
It writes the benchmarks' JSON and PNGs to ``<out>/results/`` (``results/`` in the repository
holds the full runs) and ``<out>/report.md``, which puts the thesis' figures beside ours.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

REPO = Path(__file__).resolve().parent.parent
BENCHMARKS = REPO / "benchmarks"


def _benchmark(name: str) -> ModuleType:
    """Import ``benchmarks/<name>.py`` (benchmarks are scripts, not an installed package)."""
    path = BENCHMARKS / f"{name}.py"
    if not path.exists():
        raise FileNotFoundError(
            f"{path} not found: `canny-twin reproduce` runs from a source checkout "
            "(git clone, then the README's first command)"
        )
    spec = importlib.util.spec_from_file_location(f"canny_benchmark_{name}", path)
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    sys.modules[spec.name] = module  # dataclasses resolve annotations through sys.modules
    spec.loader.exec_module(module)
    return module


def _results(args: argparse.Namespace) -> Path:
    """Where a run of the main job writes its benchmark files: inside its own output folder, so
    a quick reproduction never overwrites the committed ``results/`` of the full runs."""
    path = args.out / "results"
    path.mkdir(parents=True, exist_ok=True)
    return path


def _quick(args: argparse.Namespace) -> list[str]:
    return [] if args.full else ["--quick"]


# --- Stages of the main job: each returns rows (figure, ours, thesis/target) for the report ---


def stage_model(args: argparse.Namespace) -> list[tuple[str, str, str]]:
    """Build the model on every floor and read the shell's weight at rest."""
    from canny_twin import constants as C
    from canny_twin.floors import FLOORS
    from canny_twin.sensors import SensorNoise
    from canny_twin.twin import CannyTwin

    rows = []
    weight = C.SHELL_MASS * C.GRAVITY
    for name in FLOORS:
        twin = CannyTwin(floor=name, noise=SensorNoise.none())
        fz = -twin.ft_raw()[2]
        rows.append((f"shell weight at rest on {name}, N", f"{fz:.2f}", f"m g = {weight:.2f}"))
    return rows


def stage_demo(args: argparse.Namespace) -> list[tuple[str, str, str]]:
    """Demo episodes on every floor; the vinyl one is written as a rerun replay."""
    from canny_twin.demo import run_demo
    from canny_twin.floors import FLOORS

    rows = []
    for name in FLOORS:
        replay = args.out / f"demo_{name}.rrd" if name == "vinyl" else None
        summary = run_demo(floor=name, replay_path=replay)
        if summary.warnings:
            raise RuntimeError(f"MuJoCo warnings in the {name} demo: {summary.warnings}")
        rows.append(
            (f"driving disturbance RMS on {name}, N", f"{summary.disturbance_rms_n:.1f}",
             "unfiltered error (Table 3.3): vinyl 21.2, stone 30.0, carpet 20.0")
        )  # fmt: skip
        rows.append(
            (f"push at rest on {name}: force error N / point error m",
             f"{summary.push_force_error_n[0]:.2f} / {summary.push_point_error_m[0]:.3f}",
             "rest, unfiltered (Sec. 3.5)")
        )  # fmt: skip
        if replay is not None:
            rows.append(("replay", str(summary.replay), "rerun .rrd"))
    return rows


def stage_sim_speed(args: argparse.Namespace) -> list[tuple[str, str, str]]:
    """The simulation-speed benchmark (results/sim_speed.json)."""
    res = _benchmark("sim_speed").main(["--out", str(_results(args))] + _quick(args))
    return [
        ("physics steps/s, free driving", f"{res['mj_steps_per_s_free']:.0f}", ""),
        ("physics steps/s, pushing a wall", f"{res['mj_steps_per_s_contact']:.0f}", ">= 1.0e5"),
        ("control step / raw mj_step", f"{res['control_loop_fraction_of_raw']:.3f}", ">= 0.90"),
        ("Gymnasium Ant-v5 / raw mj_step", f"{res['ant_v5_fraction_of_raw']:.3f}", "about 0.80"),
    ]


def stage_irl_real(args: argparse.Namespace) -> list[tuple[str, str, str]]:
    """Chapter 5: MaxEnt IRL on the study's real passing demonstrations."""
    from canny_twin.passing_demos import default_path

    if not Path(default_path()).exists():  # the study's data is test data beside the clone
        return [("IRL on the real demonstrations", "skipped",
                 f"{default_path()} not found (set CANNY_PASSING_DEMOS)")]  # fmt: skip
    module = _benchmark("social_navigation")
    argv = ["--sections", "real", "--out", str(_results(args))] + _quick(args)
    code = module.main(argv)
    if code:
        raise RuntimeError(f"social_navigation benchmark failed with exit code {code}")
    real = json.loads((_results(args) / "social_navigation.json").read_text())["real"]
    if "skipped" in real:
        return [("IRL on real demonstrations", "skipped", real["skipped"])]
    params = real["params"]
    published = real["params_published"]
    rows = [
        (f"IRL parameter {k}", f"{params[k]:.4f}", f"{published[k]:.4f} (published)")
        for k in ("c", "A", "w", "k")
    ]
    rows.append(("IRL iterations / wall s", f"{real['iterations']} / {real['wall_s']:.2f}",
                 "about 190 / <= 2 s target"))  # fmt: skip
    demos = real["paths"]["demos"]
    learned = real["paths"]["learned"]
    for key, thesis in (("min_dist_m", "0.74 +- 0.10"), ("length_m", "6.76 +- 0.16"),
                        ("area_m2", "2.39 +- 0.45")):  # fmt: skip
        rows.append((f"demo paths {key}", f"{demos[key]['mean']:.2f} +- {demos[key]['std']:.2f}",
                     thesis))  # fmt: skip
        ours = f"{learned[key]['mean']:.2f} +- {learned[key]['std']:.2f}"
        rows.append((f"learned paths {key}", ours, "cell paths sampled from the learned reward"))
    return rows


def _rows(rows: list[tuple]) -> list[tuple[str, str, str]]:
    """Report rows with numbers formatted (benchmarks return floats)."""

    def fmt(value: object) -> str:
        if value is None:
            return ""
        if isinstance(value, float):
            return f"{value:.3g}" if abs(value) < 1e4 else f"{value:.0f}"
        return str(value)

    return [(str(a), fmt(b), fmt(c)) for a, b, c in rows]


def stage_force(args: argparse.Namespace) -> list[tuple[str, str, str]]:
    """Chapter 3: force datasets, the lowpass, Kalman and TDNN filters, Tables 3.2/3.3."""
    bench = _benchmark("force_filters")
    options = bench.Args(
        quick=not args.full,
        data_dir=args.out / "force_data",
        results_dir=_results(args),
        replay=args.out / "force_episode.rrd",
    )
    return _rows(bench.stage(options))


def stage_collision(args: argparse.Namespace) -> list[tuple[str, str, str]]:
    """Chapter 4: rooms, collision events, the dilated FCN and its baselines, navigation."""
    return _rows(_benchmark("collision_maps").stage(args))


def stage_push(args: argparse.Namespace) -> list[tuple[str, str, str]]:
    """Chapter 5 in the twin: simulated participants push, IRL learns their preference."""
    bench = _benchmark("social_navigation")
    twin = bench.run_twin(data=None, quick=not args.full, seed=0, out=_results(args))
    pushes = twin["pushes"]
    learned = twin["paths"]["learned"]["min_dist_m"]["mean"]
    return [
        ("twin: learned min passing distance error, m", f"{twin['min_dist_error_m']:.3f}",
         "<= 0.1 (target)"),
        ("twin: pushes per run, cycle 1 / cycle 2",
         f"{pushes['cycle1']:.2f} / {pushes['cycle2']:.2f}", "cycle 2 < cycle 1 (Sec. 5.5.4)"),
        ("twin: learned paths' min distance, m", f"{learned:.2f}", "0.74 +- 0.10 (real demos)"),
    ]  # fmt: skip


STAGES: dict[str, Callable[[argparse.Namespace], list[tuple[str, str, str]]]] = {
    "model": stage_model,
    "demo": stage_demo,
    "sim_speed": stage_sim_speed,
    "force": stage_force,
    "collision": stage_collision,
    "irl_real": stage_irl_real,
    "push": stage_push,
}


def write_report(path: Path, sections: dict[str, list[tuple[str, str, str]]], wall: dict) -> None:
    """The report: one table per stage, ours beside the thesis' figure or the target."""
    lines = ["# canny-twin reproduction report", ""]
    for name, rows in sections.items():
        lines += [f"## {name} ({wall[name]:.1f} s)", "", "| figure | ours | thesis / target |",
                  "| --- | --- | --- |"]  # fmt: skip
        lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
        lines.append("")
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text("\n".join(lines))
    tmp.replace(path)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``canny-twin reproduce``."""
    parser.add_argument(
        "--full", action="store_true", help="full budgets instead of the quick ones"
    )
    parser.add_argument("--out", type=Path, default=REPO / "runs" / "reproduce",
                        help="folder for the report and replays")  # fmt: skip
    parser.add_argument("--stages", nargs="+", choices=list(STAGES), default=list(STAGES))


def cmd_reproduce(args: argparse.Namespace) -> int:
    args.out.mkdir(parents=True, exist_ok=True)
    sections, wall = {}, {}
    for name in args.stages:
        print(f"== {name}", flush=True)
        start = time.perf_counter()
        sections[name] = STAGES[name](args)
        wall[name] = time.perf_counter() - start
        for row in sections[name]:
            print(f"   {row[0]:52s} {row[1]:>24s}   {row[2]}")
    report = args.out / "report.md"
    write_report(report, sections, wall)
    print(f"report: {report}  ({sum(wall.values()):.0f} s)")
    return 0
