"""The main job, ``canny-twin reproduce``: every thesis finding the full runs reproduce, judged.

Quick (the default) evaluates the models the full runs trained and the project ships
(``models/``, checksums verified) on freshly generated test data with the full runs' seeds, and
runs each chapter's training pipeline at quick budgets to show that it works; ``--full``
retrains everything at the thesis' sizes. Every finding with a target becomes one row
*finding | ours | thesis | target | met?* of ``<out>/report.md``, which ends its table with
"N of M targets met"; the quick training's figures are listed apart and labelled quick (they
are not the thesis' sizes and count towards no target). ``<out>/reproduce.json`` holds the
same: ``wall_s``, ``stages.<name>.wall_s``, ``load_avg``, ``targets.<key>.{ours, target, met,
...}``, ``targets_met``, ``targets_total``, ``versions``, ``mode``. Benchmark JSON and PNGs of
the run go to ``<out>/results/`` (``results/`` in the repository holds the full runs).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from canny_twin.atomic import write_text
from canny_twin.provenance import REPO, provenance, version_drift

SHIPPED = "shipped model, fresh test data"
QUICK = "quick run"
MACHINE = "this machine"
QUICK_COLLISION_SKIPS = ("fig4_6", "lenet")  # of the quick collision pipeline, for time
QUICK_NAV_PAIRS = 10  # start-goal pairs tried per test room with the shipped model (full run: 30)


# --- What a stage returns -----------------------------------------------------------------------


@dataclass
class Finding:
    """One figure with its target: a row of the report's findings (or quick) table."""

    key: str
    """Name in ``reproduce.json`` (``<stage>.<target>``)."""
    finding: str
    ours: str
    thesis: str
    target: str
    met: bool | None
    """None: could not be evaluated (said in ``ours``); counts as not met."""
    basis: str
    """What the figure rests on: shipped model on fresh data, quick run, this machine, ..."""
    value: float | None = None

    def __post_init__(self) -> None:  # numpy comparisons give np.bool_, which `is True` misses
        self.met = None if self.met is None else bool(self.met)
        self.value = None if self.value is None else float(self.value)


@dataclass
class StageResult:
    findings: list[Finding] = field(default_factory=list)
    quick: list[Finding] = field(default_factory=list)
    """Figures of the quick training pipeline: shown, labelled, not counted."""
    rows: list[tuple[str, str, str]] = field(default_factory=list)
    """Further figures (figure, ours, thesis) for the stage's detail table."""
    """What the further figures rest on, when not the stage's findings (e.g. the quick run)."""
    files: list[Path] = field(default_factory=list)


def num(value: float | None, digits: int = 3) -> str:
    """A number rounded to ``digits`` significant figures (thousands separated)."""
    if value is None or not math.isfinite(value):
        return "n/a"
    if abs(value) >= 10 ** (digits - 1):
        return f"{value:,.0f}"
    return f"{value:.{digits}g}" if abs(value) >= 1e-3 else f"{value:.2g}"


def pct(value: float) -> str:
    return f"{100 * value:.1f} %"


class Progress:
    """Progress lines with the time since the main job started."""

    def __init__(self) -> None:
        self.t0 = time.perf_counter()

    def __call__(self, msg: str) -> None:
        print(f"[{time.perf_counter() - self.t0:6.0f} s] {msg}", flush=True)


# --- Stages --------------------------------------------------------------------------------------


def stage_model(args: argparse.Namespace, log: Progress) -> StageResult:
    """Physics facts of the built model: the shell's weight at rest on every floor
    (m g within 1 %); known 30 N pushes held on the standing robot recovered from the tared
    reading, force within 2 % and impact point within 2 cm via the exact hexagon."""
    import numpy as np

    from canny_twin.replay.demo import KNOWN_PUSH_FORCE, KNOWN_PUSHES, face_point, hold_known_push
    from canny_twin.robot import constants as C
    from canny_twin.robot.floors import FLOORS
    from canny_twin.robot.geometry import impact_point_hexagon
    from canny_twin.robot.sensors import SensorNoise
    from canny_twin.robot.twin import CannyTwin

    weight = C.SHELL_MASS * C.GRAVITY
    readings = {}
    for name in FLOORS:
        readings[name] = -CannyTwin(floor=name, noise=SensorNoise.none()).ft_raw()[2]
    worst = max(readings, key=lambda n: abs(readings[n] - weight))
    err = abs(readings[worst] - weight) / weight
    force_err, point_err = [], []
    for angle, height, direction in KNOWN_PUSHES:
        force = KNOWN_PUSH_FORCE * np.asarray(direction) / np.linalg.norm(direction)
        twin = CannyTwin(floor="vinyl", noise=SensorNoise.none(), seed=0)
        held = hold_known_push(twin, face_point(angle, height), force)
        force_err.append(np.linalg.norm(held.wrench[:3] - held.true_force) / KNOWN_PUSH_FORCE)
        point = impact_point_hexagon(held.wrench[:3], held.wrench[3:]).point
        point_err.append(float(np.linalg.norm(point - held.true_point)))
    f, p = max(force_err), max(point_err)
    basis = "the built model (as tests/test_physics.py)"
    out = StageResult()
    out.findings += [
        Finding("model.weight_at_rest_within_1pct",
                "F/T reads the shell's weight at rest (worst floor)",
                f"{readings[worst]:.2f} N on {worst} ({100 * err:.2f} % off)",
                f"m g = {weight:.2f} N", "within 1 %", err <= 0.01, basis, err),
        Finding("model.known_push_force_within_2pct",
                f"{KNOWN_PUSH_FORCE:.0f} N pushes held on 3 faces: force recovered (worst)",
                f"{100 * f:.2f} % off", "", "within 2 %", f <= 0.02, basis, f),
        Finding("model.known_push_point_within_2cm",
                "their impact points via the exact hexagon (worst)",
                f"{100 * p:.2f} cm off", "", "within 2 cm", p <= 0.02, basis, p),
    ]  # fmt: skip
    out.rows = [
        (f"weight at rest on {n}, N", f"{f:.2f}", f"{weight:.2f}") for n, f in readings.items()
    ]
    return out


def stage_demo(args: argparse.Namespace, log: Progress) -> StageResult:
    """Demo episodes on every floor (the vinyl one as a replay): the driving disturbance and a
    push at rest and in motion, as the unfiltered reading sees them while they happen."""
    from canny_twin.replay.demo import run_demo
    from canny_twin.robot.floors import FLOORS

    out = StageResult()
    for name in FLOORS:
        replay = args.out / f"demo_{name}.rrd" if name == "vinyl" else None
        summary = run_demo(floor=name, replay_path=replay)
        if summary.warnings:
            raise RuntimeError(f"MuJoCo warnings in the {name} demo: {summary.warnings}")
        out.rows += [
            (f"driving disturbance RMS on {name}, N", num(summary.disturbance_rms_n),
             "unfiltered e_F (Table 3.3): vinyl 21.2, stone 30.0, carpet 20.0"),
            (f"push at rest on {name}, unfiltered: force error N / point error cm",
             f"{summary.push_force_error_n[0]:.2f} / {100 * summary.push_point_error_m[0]:.1f}",
             "mean over the push, ringing included"),
        ]  # fmt: skip
        if replay is not None:
            out.files.append(replay)
    return out


def stage_sim_speed(args: argparse.Namespace, log: Progress) -> StageResult:
    """The simulation-speed benchmark and its two speed targets."""
    from canny_twin.studies import sim_speed

    res = sim_speed.main(["--out", str(_results(args))] + ([] if args.full else ["--quick"]))
    basis = f"{MACHINE}{'' if args.full else ', quick timing'}"
    out = StageResult(files=[_results(args) / "sim_speed.png"])
    steps, frac = res["mj_steps_per_s_contact"], res["control_loop_fraction_of_raw"]
    out.findings += [
        Finding(
            "sim_speed.steps_per_s_contact",
            "physics steps/s while pushing a wall, both cores",
            num(steps),
            "",
            ">= 100,000",
            steps >= 1e5,
            basis,
            steps,
        ),
        Finding(
            "sim_speed.control_loop_fraction",
            "50 Hz control step / raw mj_step",
            f"{frac:.3f}",
            "",
            ">= 0.90",
            frac >= 0.90,
            basis,
            frac,
        ),
    ]
    out.rows = [
        ("physics steps/s, free driving", num(res["mj_steps_per_s_free"]), ""),
        ("Gymnasium Ant-v5 / raw mj_step", f"{res['ant_v5_fraction_of_raw']:.3f}", "about 0.80"),
    ]
    return out


FORCE_THESIS = {  # target key -> (finding, thesis, target)
    "nn_le_0.25_kalman": ("NN e_F on vinyl-motion / Kalman's", "2.06 / 8.02 = 0.26", "<= 0.25"),
    "nn_le_0.12_unfiltered": (
        "NN e_F on vinyl-motion / unfiltered",
        "2.06 / 21.24 = 0.10",
        "<= 0.12",
    ),
    "nn_stone_le_1.5_vinyl": (
        "NN e_F on unseen stone / its vinyl e_F",
        "2.74 / 2.06 = 1.33",
        "<= 1.5",
    ),
    "nn_carpet_le_1.5_vinyl": (
        "NN e_F on unseen carpet / its vinyl e_F",
        "2.66 / 2.06 = 1.29",
        "<= 1.5",
    ),
    "nn_invalid_motion_le_5pct": ("NN invalid impact points in motion", "3.02 %", "<= 5 %"),
    "tdnn_update_le_30us": ("TDNN streaming update", "", "<= 30 us"),
    "suite_generation_le_60_s": ("whole Table 3.1 suite generated (2 workers)", "", "<= 60 s"),
    "tdnn_training_le_5_min": ("TDNN training on the default set", "", "<= 5 min"),
    "fig3_8_every_nn_beats_kalman": (
        "Fig. 3.8: the worst network of the memory sweep (n, with/without IMU) against the "
        "Kalman filter, e_F on vinyl-motion",
        "every network below Kalman's 8.02, even n = 0",
        "every network below the Kalman filter",
    ),
    "fig3_8_imu_helps_at_every_memory": (
        "Fig. 3.8: e_F with the IMU / without it, at every memory",
        "slightly worse without the IMU",
        "with the IMU <= without, each n",
    ),
}


def _force_ours(key: str, res: dict) -> tuple[str, float]:
    """The figure behind a force target, formatted, and its value."""
    v = res["e_F.nn.vinyl"]
    ratio = {
        "nn_le_0.25_kalman": ("kalman", "vinyl"),
        "nn_le_0.12_unfiltered": ("unfiltered", "vinyl"),
        "nn_stone_le_1.5_vinyl": ("nn", "stone"),
        "nn_carpet_le_1.5_vinyl": ("nn", "carpet"),
    }
    if key in ratio:
        m, floor = ratio[key]
        if m == "nn":
            other = res[f"e_F.nn.{floor}"]
            return f"{other:.2f} / {v:.2f} = {other / v:.2f}", other / v
        other = res[f"e_F.{m}.{floor}"]
        return f"{v:.2f} / {other:.2f} = {v / other:.2f}", v / other
    sweep = res.get("fig3_8")
    if key == "fig3_8_every_nn_beats_kalman":
        worst, k = max(sweep["imu"] + sweep["no_imu"]), res["e_F.kalman.vinyl"]
        return f"{worst:.2f} against {k:.2f} N", worst
    if key == "fig3_8_imu_helps_at_every_memory":
        pairs = zip(sweep["memory"], sweep["imu"], sweep["no_imu"], strict=True)
        text = ", ".join(f"n={n}: {a:.2f} / {b:.2f}" for n, a, b in pairs)
        return text + " N", max(a / b for a, b in zip(sweep["imu"], sweep["no_imu"], strict=True))
    value = {
        "nn_invalid_motion_le_5pct": res["invalid_impact_pct.nn.motion"],
        "tdnn_update_le_30us": res["tdnn_update_us"],
        "suite_generation_le_60_s": res["generation_s"],
        "tdnn_training_le_5_min": res.get("tdnn_train_s", float("nan")),
    }[key]
    unit = {"nn_invalid_motion_le_5pct": " %", "tdnn_update_le_30us": " us"}.get(key, " s")
    return f"{num(value)}{unit}", value


def _force_findings(res: dict, basis: str, prefix: str) -> list[Finding]:
    out = []
    timings = ("tdnn_update_le_30us", "suite_generation_le_60_s")  # of this machine, not a model
    for key, met in res["targets"].items():
        finding, thesis, target = FORCE_THESIS[key]
        ours, value = _force_ours(key, res)
        b = f"{MACHINE} ({basis})" if key in timings else basis
        if key == "tdnn_training_le_5_min" and basis == SHIPPED:
            b = "the shipped model's training run (its manifest)"
        out.append(Finding(f"{prefix}.{key}", finding, ours, thesis, target, met, b, value))
    return out


def stage_force(args: argparse.Namespace, log: Progress) -> StageResult:
    """Chapter 3: the shipped filters on a fresh full-size suite; the quick pipeline."""
    from canny_twin.replay.force import write_force_replay
    from canny_twin.studies import force_filters

    out = StageResult()
    data_dir = args.out / "force_data"
    if not args.full:
        log("force: the shipped TDNN, Kalman and lowpass on a fresh full-size Table 3.1 suite")
        res = force_filters.evaluate_shipped(
            force_filters.Args(
                data_dir=data_dir, results_dir=_results(args), replay=None, **_backend(args)
            ),  # fmt: skip
            log=lambda s: log(f"force: {s}"),
        )
        findings = _force_findings(res, SHIPPED, "force")
        out.findings = findings
    log(
        f"force: {'full' if args.full else 'quick'} training pipeline (suite, lowpass grid, "
        "Kalman identification, TDNN, Fig. 3.8 sweep)"
    )
    options = force_filters.Args(
        quick=not args.full,
        data_dir=data_dir,
        results_dir=_results(args),
        replay=args.out / "force_episode.rrd",
        **_backend(args),
    )
    res = force_filters.run(options, write_replay=write_force_replay)
    trained = _force_findings(res, QUICK if not args.full else "full run", "force")
    if args.full:
        out.findings = trained
    else:
        out.quick = trained
    out.rows = [
        (str(a), num(b) if isinstance(b, float) else str(b), num(c) if c else "")
        for a, b, c in force_filters._figures(res)
        if "replay" not in str(a)
    ]
    if args.full:  # the environments' perception: the same TDNN on the suite and the hands
        log("force: the perception TDNN on the suite and the hallway's hand presses")
        hands = force_filters.run(replace(options, hands=True, replay=None))
        out.rows.append(("perception TDNN (suite + hands), e_F on vinyl motion / the hands",
                         f"{num(hands['e_F.nn.vinyl'])} / {num(hands['e_F.nn.hands'])} N",
                         ""))  # fmt: skip
    out.files = sorted(_results(args).glob("force_filters_*.png")) + [options.replay]
    return out


def _backend(args: argparse.Namespace) -> dict:
    """The backend options (``--workers``, ``--backend``, ``--address``) as keyword arguments
    of a study's arguments (``force_filters.Args``)."""
    return {
        "backend": getattr(args, "backend", "local"),
        "workers": getattr(args, "workers", 2),
        "address": getattr(args, "address", None),
    }


def stage_collision(args: argparse.Namespace, log: Progress) -> StageResult:
    """Chapter 4: the shipped thesis-sized FCNs on freshly mapped test rooms; the quick run."""
    from canny_twin.replay.collision import write_collision_replay
    from canny_twin.studies import collision_maps

    out = StageResult()
    if not args.full:
        log("collision: the shipped thesis-sized models on the 9 test rooms, mapped afresh")
        res = collision_maps.evaluate_shipped(
            _results(args), nav_pairs=QUICK_NAV_PAIRS, log=lambda s: log(f"collision: {s}")
        )
        out.findings = _collision_findings(res)
        models = collision_maps.SHIPPED
        for name in ("occupancy", *(f"{a}.{r}" for r, a in models if a != "lenet"),
                     *(f"fcn_upsample.{r}" for r, a in models if a == "lenet")):  # fmt: skip
            if f"ap.{name}" in res:
                ours = " / ".join(f"{100 * res[f'{k}.{name}']:.1f}" for k in
                                  ("precision", "recall", "ap"))  # fmt: skip
                t = collision_maps.THESIS[name.split(".")[0]]
                out.rows.append((f"Table 4.1 {name}, precision / recall / AP % ({SHIPPED})",
                                 ours, f"{t[0]} / {t[1]} / {t[2]}"))  # fmt: skip
        for missing in res.get("missing", []):  # a model of models/README.md not shipped yet
            out.rows.append((f"Table 4.1 with {missing}", "not evaluated: not shipped yet", ""))
    log(
        f"collision: {'full' if args.full else 'quick'} pipeline (dataset, dilated FCN"
        + (", LeNet, Fig. 4.6" if args.full else "")
        + ", retraining, navigation)"
    )
    # the main job's quick run leaves out Fig. 4.6's sweep and the LeNet baselines (about half
    # its time); `python benchmarks/collision_maps.py --quick` runs them
    argv = (["--skip"] if args.full else ["--quick", "--skip", *QUICK_COLLISION_SKIPS]) + [
        "--out",
        str(_results(args)),
        "--replay",
        str(args.out / "collision_room.rrd"),
        "--workers",
        str(args.workers),
        "--backend",
        args.backend,
        *(["--address", args.address] if args.address else []),
    ]
    res = collision_maps.main(argv, write_replay=write_collision_replay)
    basis = "full run" if args.full else f"{QUICK}, without {' and '.join(res['skipped'])}"
    # AP and recall only: navigation and segmentation time of the quick model are not findings
    quick = [f for f in _map_findings(res, "dilated_fcn", "collision.quick_", basis)
             if f.key.endswith(("plus_10", "ge_0.8"))]  # fmt: skip
    recall = res["retrain_recall"]
    generation = res.get("generation_s_default", res["generation_s_default_estimate"])
    measured = "generation_s_default" in res
    counted = [
        Finding(
            "collision.retraining_raises_recall",
            "retraining in an unseen room raises recall (40 new examples)",
            f"{recall['0']:.2f} -> {recall['40']:.2f}",
            "Fig. 4.8",
            "rises",
            res["targets"]["retraining_raises_recall"],
            basis,
        ),
        Finding(
            "collision.default_generation_le_600_s",
            "default 200k dataset generated",
            f"{num(generation)} s"
            + ("" if measured else f" (extrapolated from the quick {res['examples']:,} examples)"),
            "almost 33 h of exploration",
            "<= 600 s",
            res["targets"]["default_generation_le_600_s"],
            MACHINE if measured else "extrapolated",
            generation,
        ),
    ]
    if args.full:
        out.findings = quick + counted
    else:
        out.quick, out.findings = quick, out.findings + counted
    for m in (m for m in collision_maps.METHODS if f"ap.{m}" in res):
        t = collision_maps.THESIS[m]
        ours = " / ".join(f"{100 * res[f'{k}.{m}']:.1f}" for k in ("precision", "recall", "ap"))
        out.rows.append(
            (
                f"Table 4.1 {m}, precision / recall / AP % ({basis})",
                ours,
                f"{t[0]} / {t[1]} / {t[2]}",
            )
        )
    out.files = sorted(_results(args).glob("collision_maps_*.png"))
    out.files.append(args.out / "collision_room.rrd")
    return out


COLLISION_THESIS = {  # target key (collision_maps.map_targets) -> (finding, thesis, target)
    "ap_dilated_ge_occupancy_plus_10": ("dilated FCN AP vs occupancy AP + 10 (9 test rooms)",
                                        "55.66 vs 49.31 + 10", "AP >= occupancy + 10"),
    "recall_dilated_ge_0.8": ("dilated FCN recall", "82.3 %", ">= 80 %"),
    "nav_learned_half_the_collisions": ("collisions per 100 planned paths, learned vs inflated "
                                        "occupancy map", "fewer (Fig. 4.1)",
                                        "learned <= 50 % of occupancy"),
    "segment_100_le_0.31_s": ("segment a 100x100 map with 8 rotations, CPU", "0.31 s on a GPU",
                              "<= 0.31 s"),
}  # fmt: skip


def _map_findings(res: dict, method: str, prefix: str, basis: str) -> list[Finding]:
    """Findings of :func:`collision_maps.map_targets` for the figures ``res`` holds, ``method``
    being the learned map's key (``dilated_fcn`` or ``dilated_fcn.<recipe>``)."""
    ap, occ, recall = res[f"ap.{method}"], res["ap.occupancy"], res[f"recall.{method}"]
    ours = {
        "ap_dilated_ge_occupancy_plus_10": (f"{pct(ap)} vs {pct(occ + 0.1)}", ap),
        "recall_dilated_ge_0.8": (pct(recall), recall),
    }
    if "nav_pairs_per_room" in res:
        nav_l = res["nav_collisions_per_100.learned"]
        nav_o = res["nav_collisions_per_100.occupancy"]
        ours["nav_learned_half_the_collisions"] = (
            f"{nav_l:.1f} vs {nav_o:.1f} ({res['nav_paths']} paths; "
            f"{res['nav_pairs_per_room']} pairs tried per room)", nav_l)  # fmt: skip
    if "segment_100_s" in res:
        ours["segment_100_le_0.31_s"] = (f"{res['segment_100_s']:.3f} s", res["segment_100_s"])
    out = []
    for key, (text, value) in ours.items():
        finding, thesis, target = COLLISION_THESIS[key]
        b = MACHINE if key == "segment_100_le_0.31_s" else basis
        out.append(Finding(f"{prefix}{key}", finding, text, thesis, target,
                           res["targets"][key], b, value))  # fmt: skip
    return out


def _collision_findings(res: dict) -> list[Finding]:
    """Chapter 4's targets from :func:`collision_maps.evaluate_shipped`."""
    from canny_twin.studies import collision_maps

    name = collision_maps.SHIPPED[collision_maps.SHIPPED_HEADLINE]
    if "targets" not in res:
        missing = f"not evaluated: {name} is not shipped in models/"
        return [
            Finding(f"collision.{key}", finding, missing, thesis, target, None, SHIPPED)
            for key, (finding, thesis, target) in COLLISION_THESIS.items()
        ]
    method = f"dilated_fcn.{collision_maps.SHIPPED_HEADLINE[0]}"
    return _map_findings(res, method, "collision.", f"{SHIPPED} ({name})")


def stage_irl_real(args: argparse.Namespace, log: Progress) -> StageResult:
    """Chapter 5: MaxEnt IRL on the study's real passing demonstrations."""
    from canny_twin.data.passing_demos import default_path

    out = StageResult()
    if not Path(default_path()).exists():  # the study's data is test data beside the clone
        out.findings.append(
            Finding(
                "irl_real.params_within_1pct",
                "IRL on the real demonstrations",
                f"not evaluated: {default_path()} not found (set CANNY_PASSING_DEMOS)",
                "",
                "within 1 %",
                None,
                "study data",
            )
        )
        return out
    from canny_twin.studies import social_navigation

    code = social_navigation.main(
        ["--sections", "real", "--out", str(_results(args))] + ([] if args.full else ["--quick"])
    )
    if code:
        raise RuntimeError(f"social_navigation benchmark failed with exit code {code}")
    real = json.loads((_results(args) / "social_navigation.json").read_text())["real"]
    params, published = real["params"], real["params_published"]
    worst = max(abs(params[k] - published[k]) / abs(published[k]) for k in ("c", "A", "w", "k"))
    ours = ", ".join(f"{params[k]:.4f}" for k in ("c", "A", "w", "k"))
    theirs = ", ".join(f"{published[k]:.4f}" for k in ("c", "A", "w", "k"))
    out.findings += [
        Finding(
            "irl_real.params_within_1pct",
            "(c, A, w, k) learned from the 26 passing_2 demos",
            f"{ours} (worst {100 * worst:.3f} % off)",
            theirs + " (published)",
            "within 1 %",
            worst <= 0.01,
            "the study's real demonstrations",
            worst,
        ),
        Finding(
            "irl_real.wall_le_2_s",
            "one IRL run on the 26 demonstrations",
            f"{real['wall_s']:.2f} s, {real['iterations']} iterations",
            "under 2 min",
            "<= 2 s",
            real["wall_s"] <= 2.0,
            MACHINE,
            real["wall_s"],
        ),
    ]
    demos, learned = real["paths"]["demos"], real["paths"]["learned"]
    for key, thesis in (
        ("min_dist_m", "0.74 +- 0.10"),
        ("length_m", "6.76 +- 0.16"),
        ("area_m2", "2.39 +- 0.45"),
    ):
        out.rows.append(
            (
                f"demo paths {key}",
                f"{num(demos[key]['mean'])} +- {num(demos[key]['std'], 2)}",
                thesis,
            )
        )
        out.rows.append(
            (
                f"learned paths {key}",
                f"{num(learned[key]['mean'])} +- {num(learned[key]['std'], 2)}",
                "paths sampled from the learned reward",
            )
        )
    out.files = sorted(_results(args).glob("social_navigation_real*.png"))
    return out


def stage_push(args: argparse.Namespace, log: Progress) -> StageResult:
    """Chapter 5 in the twin: simulated participants push, IRL learns their preference."""
    from canny_twin.backends import Backend
    from canny_twin.data.shipped import ShippedModelError
    from canny_twin.replay.push import write_push_replay
    from canny_twin.studies import social_navigation

    # the participants run in parallel as shards: the same results as one after another
    options = _backend(args)
    twin = social_navigation.run_twin(
        data=None, quick=not args.full, seed=0, out=_results(args), write_replay=write_push_replay,
        backend=Backend(options["backend"], options["workers"], options["address"]),
    )  # fmt: skip
    people = len(twin.get("per_participant", [])) or None
    basis = f"{'quick run' if not args.full else 'full run'}" + (
        f", {people} simulated participants" if people else ""
    )
    err, pushes = twin["min_dist_error_m"], twin["pushes"]
    out = StageResult()
    out.findings += [
        Finding(
            "push.min_dist_error_le_0.1_m",
            "learned policy's minimum passing distance vs each "
            "person's true preference, mean error",
            f"{err:.3f} m",
            "",
            "<= 0.1 m",
            err <= 0.1,
            basis,
            err,
        ),
        Finding(
            "push.fewer_pushes_in_cycle_2",
            "pushes per run, cycle 1 -> cycle 2",
            f"{pushes['cycle1']:.2f} -> {pushes['cycle2']:.2f}",
            "fewer (Sec. 5.5.4)",
            "cycle 2 < cycle 1",
            pushes["cycle2"] < pushes["cycle1"],
            basis,
        ),
    ]
    p95 = twin["push_force_n"]["p95"]
    out.findings.append(
        Finding(
            "push.hand_force_p95_le_50_n",
            "the simulated people's hands on the shell, p95 over the samples in contact",
            "no contact" if p95 is None else f"{p95:.1f} N",
            "pushes of 0-50 N (Sec. 3.5.1)",
            f"<= {social_navigation.THESIS_PUSH_MAX_N:.0f} N",
            p95 is not None and p95 <= social_navigation.THESIS_PUSH_MAX_N,
            basis,
            p95,
        )
    )
    k = twin["k_combined"]
    out.findings.append(
        Finding(
            "push.k_negative_within_2x",
            "learned path-deviation weight k: one IRL on every participant's cycle 2, as the "
            "real figure is on every participant's passing_2",
            f"{k:.2f} (per participant: mean {twin['k_mean']:.2f}, median {twin['k_median']:.2f})",
            f"{social_navigation.REAL_K:.2f} (real study, passing_2)",
            "< 0, within 2x, distance target met",
            social_navigation.k_matches_real(k, err),
            basis,
            k,
        )
    )
    learned = twin["paths"]["learned"]["min_dist_m"]["mean"]
    out.rows = [
        ("learned paths' min distance, m", num(learned), "0.74 +- 0.10 (real demos)"),
        ("passes in which the robot tipped over", f"{100 * twin['tipped']:.0f} %", "-"),
    ]
    try:
        if args.full:  # retrain the baseline at the shipped one's budget (about 5 minutes)
            log("push: PPO baseline on CannyPush-v0, retrained at the full budget")
            section = social_navigation.run_ppo(data=None, quick=False, seed=0,
                                                out=_results(args))  # fmt: skip
            ppo = section["ppo"]
            what = f"PPO baseline retrained ({section['budget_steps']:,} steps)"
        else:
            ppo, what = social_navigation.evaluate_shipped_ppo(), "shipped PPO baseline"
        log(f"push: {what} on {ppo['episodes']} fresh episodes: {ppo}")
        out.rows.append((
            f"{what} on CannyPush-v0, {ppo['episodes']} fresh episodes: "
            "success / pushes / min distance",
            f"{100 * ppo['success']:.0f} % / {ppo['pushes']:.1f} / {ppo['min_dist_m']:.2f} m",
            "beyond the thesis",
        ))  # fmt: skip
    except ShippedModelError as err:
        out.rows.append(("shipped PPO baseline on CannyPush-v0", f"not evaluated: {err}", "-"))
    out.files = sorted(_results(args).glob("social_navigation_twin*.png"))
    out.files += sorted(_results(args).glob("social_navigation_push*.rrd"))
    return out


MOVING_QUICK_PARTICIPANTS = 2  # one per core


def stage_moving(args: argparse.Namespace, log: Progress) -> StageResult:
    """Beyond the thesis (issue 17 item 4): people who walk; the static reward against the
    time-extended one, learned from the same pushed runs, on fresh walks."""
    from canny_twin.backends import Backend
    from canny_twin.replay.moving import write_moving_replay
    from canny_twin.studies import whole_body

    options = _backend(args)
    backend = Backend(options["backend"], options["workers"], options["address"])
    kept: list = []
    budgets = whole_body.MOVING_FULL if args.full else whole_body.MOVING_QUICK
    participants = 13 if args.full else MOVING_QUICK_PARTICIPANTS
    res = whole_body.moving_section(participants, 0, backend, log=log, keep=kept, **budgets)
    basis = f"{'full' if args.full else 'quick'} run, {participants} simulated participants"
    static, timed, diff = res["static_reward"], res["time_reward"], res["pushes_difference"]
    finding = Finding(
        "moving.fewer_pushes_with_time_reward",
        "people who walk: pushes per run, static -> time-extended reward (paired difference, "
        "95 % interval)",
        f"{static['pushes']:.2f} -> {timed['pushes']:.2f} ({diff['mean']:+.2f}, "
        f"{diff['ci95'][0]:+.2f} to {diff['ci95'][1]:+.2f})",
        "beyond the thesis (Sec. 5.5.5, 5.6)",
        "fewer, interval below 0",
        whole_body.targets({"moving": res})["moving_fewer_pushes_with_time_reward"],
        basis,
        diff["mean"],
    )
    out = StageResult()
    if args.full:
        out.findings = [finding]
    else:
        out.quick = [finding]
    for name in ("static_reward", "time_reward"):
        v = res[name]
        out.rows.append((
            f"{name.replace('_', ' ')}: min distance / time to goal / reached ({basis})",
            f"{v['min_dist_m']:.2f} m / {num(v['time_to_goal_s'], 1)} s / "
            f"{100 * v['reached']:.0f} %", "-",
        ))  # fmt: skip
    committed = REPO / "results" / "whole_body.json"
    try:
        full = json.loads(committed.read_text())["moving"]
        d = full["pushes_difference"]
        out.rows.append((
            f"full run ({full['participants']} participants, results/whole_body.json): pushes "
            "per run, static -> time-extended (paired difference, 95 % interval)",
            f"{full['static_reward']['pushes']:.2f} -> {full['time_reward']['pushes']:.2f} "
            f"({d['mean']:+.2f}, {d['ci95'][0]:+.2f} to {d['ci95'][1]:+.2f})",
            "-",
        ))  # fmt: skip
    except (OSError, KeyError, ValueError) as err:
        out.rows.append(("full run of the moving people", f"not found: {err}", "-"))
    out.files = write_moving_replay(args.out, result=kept[0], kind="crossing")
    return out


CONTACT_EPISODES_PER_KIND = 6  # of the full run's test episodes: about 125 fresh events


def stage_contact(args: argparse.Namespace, log: Progress) -> StageResult:
    """Beyond the thesis (issue 17): contact perception on the TDNN against the raw reading, and
    the shipped contact-type classifier on fresh test events (unseen rooms and presses)."""
    from canny_twin.backends import Backend
    from canny_twin.data.shipped import ShippedModelError
    from canny_twin.studies import contact_types, whole_body

    out = StageResult()
    options = _backend(args)
    backend = Backend(options["backend"], options["workers"], options["address"])
    if args.full:  # retrain: the full run's dataset, network and test split
        log("contact: the full contact-type run (dataset, network, baseline)")
        run = contact_types.run(episodes=contact_types.FULL_EPISODES, seed=0,
                                data_dir=args.out / "contact_types", out=_results(args),
                                backend=backend, quick=False,
                                log=lambda s: log(f"contact: {s}"))  # fmt: skip
        res = {**run["net"], "events": sum(run["counts"]["test"].values())}
        basis = f"full run, {res['events']} test events"
    else:
        try:
            res = contact_types.evaluate_shipped(CONTACT_EPISODES_PER_KIND, backend=backend,
                                                 log=lambda s: log(f"contact: {s}"))  # fmt: skip
        except ShippedModelError as err:
            res = None
            missing = f"not evaluated: {err}"
        basis = f"shipped model on {res['events']} fresh test events" if res else SHIPPED
    mixups = None if res is None else [res["push_as_collision_pct"], res["collision_as_push_pct"]]
    out.findings += [
        Finding("contact.types_accuracy_ge_0.9",
                "contact types (collision, push, lean, nothing), accuracy on unseen rooms and "
                "presses", f"{res['accuracy']:.3f}" if res else missing,
                "proposed in Ch. 6, no figure", ">= 0.9",
                None if res is None else res["accuracy"] >= 0.9, basis,
                None if res is None else res["accuracy"]),
        Finding("contact.push_collision_confused_le_5pct",
                "pushes taken for collisions / collisions for pushes",
                " / ".join(f"{v:.1f} %" for v in mixups) if res else missing,
                "", "<= 5 % each",
                None if res is None else all(v is not None and v <= 5.0 for v in mixups), basis),
    ]  # fmt: skip
    # the full run's budget is whole_body's own (results/whole_body.json false_alarms)
    size = "full" if args.full else "quick"
    budget = whole_body.FULL if args.full else {"episodes": 6, "seconds": 5.0}
    log(f"contact: false alarms of the raw reading and the TDNN perception ({size}: "
        f"{budget['episodes']} episodes of {budget['seconds']:.0f} s per motion type)")  # fmt: skip
    fa = whole_body.false_alarm_section(budget["episodes"], budget["seconds"], seed=0,
                                        log=lambda s: None)  # fmt: skip
    basis_fa = (f"{size} run, {budget['episodes']} episodes of {budget['seconds']:.0f} s per "
                "motion in 3 test rooms")  # fmt: skip
    for motion in ("spinning", "braking"):
        raw, filt = (
            fa[f"false_alarms_per_h.raw.{motion}"],
            fa[f"false_alarms_per_h.filtered.{motion}"],
        )
        out.findings.append(Finding(
            f"contact.fewer_false_alarms_{motion}",
            f"collisions perceived with nothing touched, {motion}: raw reading -> TDNN, per h",
            f"{num(raw)} -> {num(filt)}", "raw reading (Sec. 4.4.1)", "fewer with the TDNN",
            filt < raw if raw > 0 else None, basis_fa, filt))  # fmt: skip
    if res is not None:
        from canny_twin.replay.contact_types import write_contact_replay

        replay = write_contact_replay(_results(args) / "contact_types_push.rrd", "push",
                                      seed=0, seconds=12.0)  # fmt: skip
        out.files.append(replay.path)
        log(f"contact: replay of a push episode, {len(replay.events)} events classified")
    out.rows.append((f"missed contacts, raw / TDNN perception ({size})",
                     f"{num(fa['missed_contacts_pct.raw'])} / "
                     f"{num(fa['missed_contacts_pct.filtered'])} %", ""))  # fmt: skip
    _reaction_in_the_hallway(args, log, backend, out)
    return out


REACTION_QUICK_PARTICIPANTS = 2  # of the 13, two episodes each per condition


def _reaction_in_the_hallway(args, log: Progress, backend, out: StageResult) -> None:
    """The reaction policy in CannyPush-v0 (``reaction=True``) against the study's push
    following: the people's hands taken for collisions (the contact-types bar), and a replay."""
    from canny_twin.replay.reaction import write_reaction_replay
    from canny_twin.studies import whole_body

    participants = 13 if args.full else REACTION_QUICK_PARTICIPANTS
    log(f"contact: the reaction in the hallway, {participants} participants")
    res = whole_body.reaction_push_section(participants, 0, backend, log=lambda s: None)
    r, study = res["reaction"], res["study"]
    basis = f"{'full' if args.full else 'quick'} run, {participants} simulated participants"
    share = r["as_collision_pct"]
    finding = Finding(
        "contact.reaction_hands_as_collision_le_5pct",
        "CannyPush-v0 with the reaction: the people's hand presses taken for collisions",
        "no event" if share is None else f"{share:.1f} % of {sum(r['events'].values())} events",
        "beyond the thesis (Ch. 6)", f"<= {whole_body.PUSH_AS_COLLISION_MAX_PCT:.0f} %",
        whole_body.targets({"reaction_push": res}).get("reaction_push_hands_as_collision_le_5pct"),
        basis,
    )  # fmt: skip
    if args.full:
        out.findings.append(finding)
    else:
        out.quick.append(finding)
    for name, v in (("reaction", r), ("study's v_c = k F on the TDNN", res["study_tdnn"]),
                    ("study's v_c = k F", study)):  # fmt: skip
        out.rows.append((
            f"hallway, {name}: reached / tipped / stopped / pushes per run ({basis})",
            f"{v['reached_pct']:.0f} / {v['tipped_pct']:.0f} / {v['stopped_pct']:.0f} % / "
            f"{v['pushes_per_run']:.2f}", "-",
        ))  # fmt: skip
    replay = write_reaction_replay(_results(args) / "reaction_push.rrd", participant=0, seed=0)
    out.files.append(replay.path)
    log(f"contact: replay of the reaction in the hallway, {len(replay.events)} events classified")


#: Chapter 2's quick dataset in the main job: 48 frames (24 train, 8 test1, 2 sequences of 8).
PEOPLE_QUICK = {"train_frames": 24, "test1_frames": 8, "test2_frames": 16, "test2_sequences": 2}
PEOPLE_GUIDANCE_QUICK = ("pedestrian", "wheelchair")  # one run each: one per goal


def stage_people(args: argparse.Namespace, log: Progress) -> StageResult:
    """Chapter 2: the synthesised Mobility Aids dataset with the thesis' labelling procedure
    beside the truth, and the guidance task with the thesis' policy (on the ground-truth
    stand-in detector until the trained detector ships)."""
    import dataclasses

    from canny_twin.backends import Backend
    from canny_twin.data import mobility_aids as data
    from canny_twin.replay.mobility_aids import write_sequence_replay
    from canny_twin.studies import guidance
    from canny_twin.studies import mobility_aids as study

    out = StageResult()
    folder = args.out / "mobility_aids"
    if args.full:
        log("people: the thesis-sized Mobility Aids dataset (17,118 frames; hours on a CPU)")
        config = data.MobilityAidsConfig()
    else:
        config = dataclasses.replace(data.QUICK, **PEOPLE_QUICK)
        log(f"people: a quick Mobility Aids dataset ({config.train_frames}/"
            f"{config.test1_frames}/{config.test2_frames} frames) and the labelling procedure "
            "beside the truth")  # fmt: skip
    options = _backend(args)
    backend = Backend(options["backend"], options["workers"], options["address"])
    manifest = json.loads(data.generate(folder, config, seed=0, backend=backend,
                                        log=lambda s: log(f"people: {s}")).read_text())  # fmt: skip
    agree = study.heuristic_agreement(manifest["labelling_procedure"])
    pct, boxes = agree["centred_unoccluded"]
    basis = f"{'full' if args.full else 'quick'} dataset, {boxes} unoccluded boxes"
    out.findings.append(Finding(
        "people.labelling_heuristic_ge_97.8_pct",
        "centroid-depth labelling heuristic picks the person's cluster (unoccluded people)",
        f"{pct:.1f} %" if pct is not None else "not evaluated: no unoccluded box",
        "97.8 % (500 hand-checked boxes)", ">= 97.8 %",
        None if pct is None else pct >= study.THESIS["heuristic_agreement_pct"], basis,
        pct))  # fmt: skip
    for reading, what in (("centred", "all people, occluded ones included"),
                          ("printed", "Eq. 2.19 as printed, all people")):  # fmt: skip
        value, n = agree[reading]
        out.rows.append((f"labelling heuristic picks the person's cluster, {what}",
                         f"{value:.1f} % of {n}" if value is not None else "no box",
                         "97.8 %"))  # fmt: skip
    out.rows.append(("people detector (Faster R-CNN with centroid depth), Table 2.2",
                     "not evaluated: not trained at size yet (needs a GPU)",
                     "mAP 0.5 m: 80.8"))  # fmt: skip
    replay = write_sequence_replay(folder, "test2", "test2_00000",
                                   _results(args) / "mobility_aids_test2.rrd")  # fmt: skip
    out.files.append(replay)
    classes = None if args.full else PEOPLE_GUIDANCE_QUICK
    if classes is None:
        log("people: the 20 guidance runs of Sec. 2.4.4 (stand-in detector)")
        res = guidance.run(runs_per_class=4, seed=0, out=_results(args),
                           log=lambda s: log(f"people: {s}"))  # fmt: skip
        rows = res["runs"]
    else:
        log(f"people: guidance, one run each for {', '.join(classes)} (stand-in detector)")
        rows = [guidance.run_guidance(c, 10 * k) for k, c in enumerate(classes)]
    right = sum(r["success"] for r in rows)
    out.findings.append(Finding(
        "people.guidance_right_goal",
        "followers guided to their class' goal (stairs / elevator) and arriving with the robot",
        f"{right} of {len(rows)}", "20 of 20 (right goal)", "every run", right == len(rows),
        f"{'20 runs' if args.full else f'quick, {len(rows)} runs'}, ground-truth stand-in "
        "detector", right / len(rows)))  # fmt: skip
    speeds = ", ".join(f"{r['class']} {num(r['mean_speed'])} m/s" for r in rows)
    out.rows.append(("mean guidance speed", speeds, "0.42 pedestrians, 0.36 aids"))
    return out


def _results(args: argparse.Namespace) -> Path:
    """Where a run of the main job writes its benchmark files: inside its own output folder, so
    a quick reproduction never overwrites the committed ``results/`` of the full runs."""
    path = args.out / "results"
    path.mkdir(parents=True, exist_ok=True)
    return path


STAGES: dict[str, Callable[[argparse.Namespace, Progress], StageResult]] = {
    "model": stage_model,
    "demo": stage_demo,
    "sim_speed": stage_sim_speed,
    "force": stage_force,
    "collision": stage_collision,
    "irl_real": stage_irl_real,
    "push": stage_push,
    "moving": stage_moving,
    "contact": stage_contact,
    "people": stage_people,
}


# --- The report ----------------------------------------------------------------------------------


def _header(summary: dict) -> list[str]:
    prov, load = summary["provenance"], summary["load_avg"]
    versions = ", ".join(f"{k} {v}" for k, v in prov["versions"].items())
    mode = (
        "quick: shipped models evaluated on fresh test data, each chapter's training at "
        "quick budgets"
        if summary["mode"] == "quick"
        else "full: every model retrained at the thesis' sizes"
    )
    lines = [
        "# canny-twin reproduction report",
        "",
        f"- mode: {mode}",
        f"- commit: {prov['commit']}",
        f"- date: {summary['date']}",
        f"- machine: {prov['cpu']['model']}, {prov['cpu']['cores']} cores; load average "
        f"{load['start'][0]:.2f} at the start, {load['end'][0]:.2f} at the end (1 min)",
        f"- versions: {versions}",
        f"- wall time: {summary['wall_s']:.0f} s",
    ]
    drift = summary["version_drift"]
    if drift:
        lines.append(
            "- **versions differ from requirements.lock** (the committed results' set): "
            + ", ".join(f"{k} {a} (lock {b})" for k, (a, b) in drift.items())
        )
    return lines + [""]


def _table(findings: list[Finding]) -> list[str]:
    mark = {True: "met", False: "**missed**", None: "**not evaluated**"}
    lines = [
        "| finding | ours | thesis | target | met? | basis |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    lines += [
        f"| {f.finding} | {f.ours} | {f.thesis} | {f.target} | {mark[f.met]} | {f.basis} |"
        for f in findings
    ]
    return lines


def write_report(path: Path, summary: dict, results: dict[str, StageResult]) -> None:
    """The report a person reads: header, the findings with a verdict each, the quick training,
    the files written, stage timings and each stage's further figures."""
    findings = [f for r in results.values() for f in r.findings]
    quick = [f for r in results.values() for f in r.quick]
    met = sum(f.met is True for f in findings)
    lines = _header(summary)
    lines += ["## Thesis findings", ""] + _table(findings)
    lines += ["", f"**{met} of {len(findings)} targets met.**", ""]
    if quick:
        lines += (
            [
                "## Quick training (the pipeline at quick budgets; not the thesis' sizes, "
                "counted towards no target)",
                "",
            ]
            + _table(quick)
            + [""]
        )
    files = [f for r in results.values() for f in r.files if Path(f).exists()]
    if files:
        lines += ["## Plots and replays", ""]
        for f in files:
            rel = os.path.relpath(f, path.parent)
            if str(f).endswith(".rrd"):
                lines.append(f"- [{rel}]({rel}): open with `rerun {f}`")
            else:
                lines.append(f"- [{rel}]({rel})")
        lines.append("")
    lines += ["## Stage timings", "", "| stage | wall s |", "| --- | --- |"]
    lines += [f"| {n} | {s['wall_s']:.0f} |" for n, s in summary["stages"].items()] + [""]
    for name, r in results.items():
        if r.rows:
            lines += [
                f"## {name}: further figures",
                "",
                "| figure | ours | thesis / reference |",
                "| --- | --- | --- |",
            ]
            lines += [f"| {a} | {b} | {c} |" for a, b, c in r.rows] + [""]
    write_text(path, "\n".join(lines))


def summarize(args, results: dict[str, StageResult], wall: dict, load0, wall_s: float) -> dict:
    """``reproduce.json``: the run's figures, targets and versions."""
    findings = [f for r in results.values() for f in r.findings]
    prov = provenance()
    return {
        "mode": "full" if args.full else "quick",
        "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "wall_s": wall_s,
        "stages": {n: {"wall_s": s} for n, s in wall.items()},
        "load_avg": {"start": list(load0), "end": list(os.getloadavg())},
        "targets": {f.key: asdict(f) for f in findings},
        "targets_met": sum(f.met is True for f in findings),
        "targets_total": len(findings),
        "quick_figures": {f.key: asdict(f) for r in results.values() for f in r.quick},
        "versions": prov["versions"],
        "version_drift": version_drift(prov["versions"]),
        "provenance": prov,
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``canny-twin reproduce``."""
    from canny_twin.cli_args import add_backend_arguments, output_folder

    parser.add_argument(
        "--full", action="store_true", help="retrain every model at the thesis' sizes (hours)"
    )
    parser.add_argument(
        "--out",
        type=output_folder,
        default=str(REPO / "runs" / "reproduce"),
        help="folder for the report, replays and results (created if missing)",
    )
    parser.add_argument("--stages", nargs="+", choices=list(STAGES), default=list(STAGES))
    add_backend_arguments(parser)  # the generators' and sweeps' shards (local pool or Ray)


def cmd_reproduce(args: argparse.Namespace) -> int:
    args.out = Path(args.out)
    args.out.mkdir(parents=True, exist_ok=True)
    log = Progress()
    load0 = os.getloadavg()
    results, wall = {}, {}
    for name in args.stages:
        log(f"== {name}")
        start = time.perf_counter()
        results[name] = STAGES[name](args, log)
        wall[name] = time.perf_counter() - start
        for f in results[name].findings:
            log(
                f"   {f.finding}: {f.ours} (target {f.target}): "
                f"{ {True: 'met', False: 'MISSED', None: 'NOT EVALUATED'}[f.met] }"
            )
        log(f"== {name} done in {wall[name]:.0f} s")
    summary = summarize(args, results, wall, load0, time.perf_counter() - log.t0)
    (_results(args) / "reproduce.json").write_text(
        json.dumps(summary, indent=2, default=str) + "\n"
    )
    report = args.out / "report.md"
    write_report(report, summary, results)
    met, total = summary["targets_met"], summary["targets_total"]
    log(f"{met} of {total} targets met; report: {report}")
    return 0
