"""Whole-body contact perception in the loop (issue 17): the robot's filtered forces against the
raw reading, in the collision data of chapter 4 and the push following of chapter 5.

    python benchmarks/whole_body.py                               # about 40 min on 2 CPU cores
    python benchmarks/whole_body.py --quick                       # a few minutes
    python benchmarks/whole_body.py --sections false_alarms push

Every environment perceives contact through one function,
:class:`canny_twin.robot.perception.ContactPerception`, on the shipped TDNN's external-force
estimate by default (``raw``: the tared reading the thesis' chapter 4 thresholds). Sections
(``--sections``), each a comparison of the two on the same seeds:

* ``false_alarms``: the motion types of Sec. 4.4's driving (forward, turning, spinning, braking)
  in the test rooms, logged once and perceived by both (:mod:`canny_twin.studies.false_alarms`):
  false alarms per hour of contact-free driving, missed contacts and detection delay, pooled
  over the motion types;
* ``table4_1``: the collision dataset generated twice with the same seed, thresholding the raw
  reading (the thesis) and the TDNN's estimate (``CollisionConfig.perception``), the twin's
  examples (near misses, free patches at random headings), the dilated FCN trained on each with
  the same recipe, and Table 4.1's precision, recall and AP on the test rooms; beside it how
  many of each set's perceived collisions touched something;
* ``push``: the twin study of chapter 5 (cycles 1 and 2 with pushes, IRL) with v_c = k F on the
  TDNN's estimate (``force_source="tdnn"``), on the F/T path the study uses (``"ft"``) and on
  the hands' true force (``"contact"``, the bound for a perception): the
  learned passing distance's error, pushes, goals reached, the people's hand forces (p50, p95,
  max), how many passes tipped, and the learned (c, A, w, k);
* ``reaction``: ``CannyCollision-v0``'s reaction policy (``reaction=True``) on the four motion
  types in the test rooms: collisions stopped after a touch, false stops, delay, map marks;
* ``reaction_push``: the reaction policy in ``CannyPush-v0`` (``reaction=True``) against the
  study's own push following (v_c = k F on the F/T path), each participant on the same seeds:
  goals reached, tipped, stopped, pushes, the smallest distance, the events' classes;
* ``tdnn_reading``: the TDNN's estimate of the simulated hands' presses against their true
  force, while the robot drives and yields and on a standing robot; and of steady presses
  normal to each face fed as their ideal reading (:func:`steady_press_reading`);
* ``push_seeds`` (not in a plain run): the push section on ``--push-seeds`` path-sampling seeds,
  each source's error per seed and the TDNN's and the true force's error minus the F/T path's
  with a 95 % interval over the (seed, participant) pairs: how far the 5 cm bar's point figure
  moves with the seed;
* ``moving``: people who walk the hallway (oncoming, crossing, overtaking) and push; per
  participant the static reward and the time-extended one learned from the same pushed runs,
  each driven by its planner past new walks, pushed and relearned (the thesis' cycle 2), then
  both planners on fresh walks (:mod:`canny_twin.studies.moving_people`): pushes per run,
  the smallest distance, the time to the goal.

Writes ``results/whole_body.json`` with the keys of issue 17 (``false_alarms_per_h.<raw|
filtered>.<motion>``, ``missed_contacts_pct.<raw|filtered>``, ``detection_delay_ms.<raw|
filtered>``, ``table4_1.<raw|filtered>.ap``, ``push.<ft|tdnn>.*``, ``reaction.motions.*``,
``tdnn_reading.*``, ``moving.<static_reward|time_reward>.<pushes|min_dist_m|time_to_goal_s>``)
and what is marked met or missed. A run of some sections keeps the other sections' last results
in the file (each with its own provenance).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from canny_twin.atomic import write_json
from canny_twin.backends import Backend, run_shards
from canny_twin.cli_args import add_backend_arguments, backend_from_args
from canny_twin.provenance import REPO, keep_earlier_sections, provenance
from canny_twin.robot import constants as C
from canny_twin.studies.social_navigation import THESIS_PUSH_MAX_N, force_stats, k_matches_real

RESULTS = REPO / "results"
SECTIONS = (
    "false_alarms", "table4_1", "push", "reaction", "reaction_push", "tdnn_reading", "moving",
    "push_seeds",
)  # fmt: skip
#: What a plain run measures: push_seeds repeats the push study on --push-seeds seeds (14 min).
DEFAULT_SECTIONS = tuple(s for s in SECTIONS if s != "push_seeds")
MOTIONS = ("forward", "turning", "spinning", "braking")  # the four
PERCEPTIONS = {"raw": None, "filtered": "tdnn"}  # CollisionConfig.perception per name
FORCE_SOURCES = ("ft", "tdnn")  # push following: the study's F/T path, the TDNN
#: The push section's sources: those and, as the bound a perception could reach, the ground
#: truth of the hands' force (``"contact"``; reported, no target of its own)
PUSH_SOURCES = (*FORCE_SOURCES, "contact")

FULL = {"episodes": 24, "seconds": 10.0, "examples": 40_000, "epochs": 5, "participants": 13}
QUICK = {"episodes": 6, "seconds": 5.0, "examples": 6_000, "epochs": 2, "participants": 3}
#: The moving-people section per size: demonstrations and evaluation walks per walk kind and
#: participant, IRL steps at most (both learners).
MOVING_FULL = {"demos_per_kind": 2, "evals_per_kind": 2, "max_iterations": 200}
MOVING_QUICK = {"demos_per_kind": 1, "evals_per_kind": 1, "max_iterations": 100}


# --- false alarms ---------------------------------------------------------------------------------


def pooled(per_motion: dict, name: str) -> dict:
    """Missed contacts (%) and mean detection delay (ms) of estimator ``name`` pooled over the
    motion types, weighted by their contacts (pure: from false_alarms' per-policy rates)."""
    contacts = sum(v[name]["contacts"] for v in per_motion.values())
    missed = sum(
        v[name]["missed_pct"] * v[name]["contacts"] / 100.0
        for v in per_motion.values()
        if v[name]["missed_pct"] is not None
    )
    delays = [  # (mean delay, detected contacts) per motion type
        (v[name]["delay_s"], v[name]["contacts"] * (1.0 - v[name]["missed_pct"] / 100.0))
        for v in per_motion.values()
        if v[name]["delay_s"] is not None
    ]
    detected = sum(w for _, w in delays)
    return {
        "contacts": contacts,
        "missed_contacts_pct": 100.0 * missed / contacts if contacts else None,
        "detection_delay_ms": 1000.0 * sum(d * w for d, w in delays) / detected
        if detected
        else None,
    }


def false_alarm_section(episodes: int, seconds: float, seed: int, log=print) -> dict:
    """Both perceptions on the same logs of the issue's four motion types."""
    from canny_twin.learners.force_filters import Unfiltered
    from canny_twin.studies import false_alarms as fa
    from canny_twin.studies.force_filters import perception_tdnn

    filters = {"raw": Unfiltered(), "filtered": perception_tdnn()}
    res = fa.measure(MOTIONS, episodes=episodes, seconds=seconds, seed=seed, log=log,
                     filters=filters)  # fmt: skip
    out: dict = {"episodes": episodes, "seconds": seconds, "policies": res["policies"]}
    for name in filters:
        for motion, per in res["policies"].items():
            out[f"false_alarms_per_h.{name}.{motion}"] = per[name]["false_alarms_per_h"]
        p = pooled(res["policies"], name)
        out[f"missed_contacts_pct.{name}"] = p["missed_contacts_pct"]
        out[f"detection_delay_ms.{name}"] = p["detection_delay_ms"]
        out[f"contacts.{name}"] = p["contacts"]
    return out


# --- how the TDNN reads a simulated hand ---------------------------------------------------------


#: A hand presses (its samples count in the TDNN's reading of hands), N.
PRESS_MIN_N = 10.0
#: The steady presses of :func:`steady_press_reading`: heights above the floor (the stick's
#: 0.4-1.2 m range and the hands' HAND_Z), forces (the stick's range and a hand's), N.
STEADY_HEIGHTS_M = (0.5, 0.8, 1.05)
STEADY_FORCES_N = (8.0, 25.0)
STEADY_SAMPLES = 30  # three times the window (n = 10): the estimate has settled


def steady_press_reading(runtime=None) -> dict:
    """The TDNN's planar |estimate| / |force| for a steady press along the inward normal of each
    shell face, at each of :data:`STEADY_HEIGHTS_M` and :data:`STEADY_FORCES_N`, fed as the ideal
    reading of it (the wrench at the sensor, IMU at rest): what the network makes of a press
    held still, free of the scene's dynamics. Keys ``"<height>m_<force>N"`` -> six ratios (one
    per face, :data:`~canny_twin.robot.constants.SHELL_FACE_ANGLES`), ``min``, ``max``."""
    from canny_twin.robot.perception import TDNNRuntime

    runtime = runtime or TDNNRuntime.shipped()
    imu = np.array([0.0, 0.0, C.GRAVITY, 0.0, 0.0, 0.0])
    out: dict = {}
    for height in STEADY_HEIGHTS_M:
        for force in STEADY_FORCES_N:
            row = []
            for face in C.SHELL_FACE_ANGLES:
                normal = np.array([np.cos(face), np.sin(face), 0.0])
                point = C.SHELL_INRADIUS * normal + np.array([0.0, 0.0, height - C.SENSOR_HEIGHT])
                f = -force * normal
                ft = np.concatenate([f, np.cross(point, f)])
                runtime.reset()
                for _ in range(STEADY_SAMPLES):
                    wrench, _ = runtime.update(ft, imu)
                row.append(float(np.linalg.norm(wrench[:2]) / force))
            out[f"{height:g}m_{force:g}N"] = row
    ratios = [r for v in out.values() for r in v]
    out.update({"min": min(ratios), "max": max(ratios)})
    return out


def contact_dropouts(forces: np.ndarray, touch_n: float | None = None) -> tuple[int, int]:
    """(samples without contact between two with it, samples with contact) of one pass's 50 Hz
    hand forces |F| (pure): how often the ground truth loses a press for a single sample.
    ``touch_n``: the contact threshold, N (default the people's own, ``people.TOUCH_N``)."""
    from canny_twin.scenes.people import TOUCH_N

    on = np.asarray(forces, dtype=float) > (TOUCH_N if touch_n is None else touch_n)
    return int((~on[1:-1] & on[:-2] & on[2:]).sum()), int(on.sum())


def tdnn_reading_section(participants: int = 6, seed: int = 1, log=print,
                         tdnn_runtime: Path | None = None) -> dict:  # fmt: skip
    """The TDNN's estimate of the simulated people's presses, beside the hands' true force: a
    shadow perception takes its own reading (its own noise draw, so the passes are not bit for
    bit those of the push section) of each step of push following on the F/T path, for cycle 1's
    two passes of each participant (the robot drives and yields), and for a press on a standing
    robot (a 25 N participant beside it, wheels holding still). Medians of |estimate| / |hand|,
    and of the tared F/T reading's planar force / |hand|, over the samples where the hand
    presses with more than 10 N. ``tdnn_runtime``: read with that TDNN runtime (.npz) instead
    of the shipped one."""
    from canny_twin.robot.perception import ContactPerception, TDNNRuntime
    from canny_twin.scenes import hallway, passing
    from canny_twin.scenes import people as people_model

    lay = hallway.layout()
    pop = people_model.study_population()[:participants]
    ratios: dict[str, list[float]] = {"driving": [], "standing": []}
    raw: dict[str, list[float]] = {"driving": [], "standing": []}  # the tared F/T reading
    hands: list[float] = []  # the pass's planar |hand| per step, for contact_dropouts

    def reader(key: str):
        estimator = "tdnn" if tdnn_runtime is None else TDNNRuntime.load(tdnn_runtime)
        shadow = ContactPerception(estimator)
        started = []

        def on_step(scene, hand) -> None:
            if not started:
                shadow.read(scene.twin.read())  # starts at the first sample, as push following
                started.append(True)
            reading = scene.twin.read()
            percept = shadow.read(reading)
            _, rotation = scene.twin.sensor_frame()
            h = float(np.linalg.norm(hand[:2]))
            hands.append(h)
            if h > PRESS_MIN_N:
                ratios[key].append(float(np.linalg.norm((rotation @ percept.wrench[:3])[:2]) / h))
                raw[key].append(float(np.linalg.norm((rotation @ reading.ft[:3])[:2]) / h))

        return on_step

    dropouts = [0, 0]
    for k, participant in enumerate(pop):
        scene = passing.HallwayScene(lay, [participant])
        for s, start in enumerate(hallway.CYCLE1_START_CELLS):
            path = np.stack([hallway.cell_centre(start), lay.goal_xy])
            hands.clear()
            passing.run_pass(scene, path, force_source="ft", seed=seed + 2 * k + s,
                             on_step=reader("driving"))  # fmt: skip
            gaps, touching = contact_dropouts(np.array(hands))
            dropouts[0] += gaps
            dropouts[1] += touching
    pusher = people_model.Participant("standing", 0.8, 1, 0.03, 25.0, 0.66)
    scene = passing.HallwayScene(lay, [pusher])
    scene.reset(scene.people[0].xy + np.array([0.6, -0.3]), seed=seed)
    on_step = reader("standing")
    for _ in range(200):
        scene.people_act()
        scene.twin.step(np.zeros(3))
        on_step(scene, scene.observe())

    def median(values: list[float]) -> float | None:
        return float(np.median(values)) if values else None

    out: dict = {f"tdnn_over_hand.{key}": median(v) for key, v in ratios.items()}
    out.update({f"raw_over_hand.{key}": median(v) for key, v in raw.items()})
    out.update({f"samples.{key}": len(v) for key, v in ratios.items()})
    # the hands' ground truth itself: MuJoCo's default contact holds a press 0.1-0.5 mm deep,
    # and the shell's rocking lifts the hand off it for a few 2 ms physics steps now and then
    out["hand_dropouts_pct.driving"] = 100.0 * dropouts[0] / max(dropouts[1], 1)
    out["steady_press"] = steady = steady_press_reading(
        None if tdnn_runtime is None else TDNNRuntime.load(tdnn_runtime)
    )
    log(
        f"TDNN / force of a steady press normal to a face, ideal reading: "
        f"{steady['min']:.2f}-{steady['max']:.2f} over faces, heights "
        f"{STEADY_HEIGHTS_M} m and forces {STEADY_FORCES_N} N; at 1.05 m and 25 N "
        f"{min(steady['1.05m_25N']):.2f}-{max(steady['1.05m_25N']):.2f}"
    )

    def ratio(key: str) -> str:  # a pass with no press above PRESS_MIN_N has no ratio
        return "n/a" if out[key] is None else f"{out[key]:.2f}"

    log(
        f"TDNN / hand force, median: driving {ratio('tdnn_over_hand.driving')} "
        f"({out['samples.driving']} samples), standing {ratio('tdnn_over_hand.standing')} "
        f"({out['samples.standing']}); the tared F/T reading / hand: driving "
        f"{ratio('raw_over_hand.driving')}, standing {ratio('raw_over_hand.standing')}"
    )
    log(
        f"hands' ground truth: {out['hand_dropouts_pct.driving']:.1f} % of the samples in "
        f"contact while driving read no contact between two that do ({dropouts[1]} samples)"
    )
    return out


# --- the reaction policy -------------------------------------------------------------------------


def reaction_episode(env, motion: str, seed: int, steps: int) -> dict:
    """One drive of ``motion`` in the (unwrapped) collision env with ``reaction=True``: the first
    ground-truth contact (step and world point), the stop (step, mark), the classified events."""
    from canny_twin.envs.drive_policies import make_policy

    env.reset(seed=seed)
    policy = make_policy(motion, env.action_space.high, np.random.default_rng(seed))
    touch_step, touch_point, stop_step, mark, kinds, tipped = None, None, None, None, [], False
    for k in range(steps):
        _, _, terminated, _, info = env.step(policy(k))
        if info["contact"] and touch_step is None:
            touch_step, touch_point = k, np.asarray(info["impact_point"], float).copy()
        if info["contact_type"]:
            kinds.append(info["contact_type"])
        if terminated:
            tipped = bool(info["tipped"])
            if info["reaction_mode"] == "stopped":
                stop_step, mark = k, np.asarray(info["collision_mark"], float).copy()
            break
    return {"touch": touch_step, "touch_point": touch_point, "stop": stop_step, "mark": mark,
            "kinds": kinds, "tipped": tipped, "steps": k + 1}  # fmt: skip


def reaction_rates(episodes: list[dict], dt: float = 1.0 / C.CONTROL_HZ) -> dict:
    """Per motion type (pure): how many drives touched the room and were stopped at a classified
    collision after the touch, false stops (no touch before the stop) per hour of driving before
    a touch, the delay from the first touch to the stop, the map mark's distance from the first
    touch, and the tipped share."""
    touched = [e for e in episodes if e["touch"] is not None]
    stopped = [e for e in touched if e["stop"] is not None and e["stop"] >= e["touch"]]

    def early(e: dict) -> bool:  # stopped before anything touched
        return e["stop"] is not None and (e["touch"] is None or e["stop"] < e["touch"])

    false = [e for e in episodes if early(e)]
    free_s = sum((e["touch"] if e["touch"] is not None else e["steps"]) * dt for e in episodes)
    marked = [float(np.linalg.norm(e["mark"][:2] - e["touch_point"][:2]))
              for e in stopped if np.any(e["mark"] != 0.0)]  # fmt: skip
    return {
        "episodes": len(episodes),
        "touched": len(touched),
        "stopped_at_collision_pct": 100.0 * len(stopped) / len(touched) if touched else None,
        "false_stops": len(false),
        "false_stops_per_h": 3600.0 * len(false) / free_s if free_s > 0 else None,
        "stop_delay_ms": float(np.mean([(e["stop"] - e["touch"]) * dt * 1e3 for e in stopped]))
        if stopped
        else None,
        "mark_error_m": float(np.median(marked)) if marked else None,
        "tipped_pct": 100.0 * float(np.mean([e["tipped"] for e in episodes])),
        "events": {
            k: sum(x == k for e in episodes for x in e["kinds"])
            for k in ("nothing", "collision", "push", "lean")
        },  # fmt: skip
    }


def reaction_section(episodes: int, seconds: float, seed: int, rooms: int = 3, log=print) -> dict:
    """``CannyCollision-v0``'s reaction policy on the motion types of Sec. 4.4's driving in the
    test rooms (the false-alarm study's rooms and seeds)."""
    import gymnasium as gym

    import canny_twin  # noqa: F401  (registers the ids)
    from canny_twin.scenes.rooms import split_seeds

    room_seeds = split_seeds("test")[:rooms]
    envs = {r: gym.make("CannyCollision-v0", room=r, reaction=True).unwrapped for r in room_seeds}
    steps = round(seconds * C.CONTROL_HZ)
    out: dict = {"episodes": episodes, "seconds": seconds, "rooms": rooms, "motions": {}}
    for m, motion in enumerate(MOTIONS):
        t0 = time.perf_counter()
        eps = [reaction_episode(envs[room_seeds[e % rooms]], motion,
                                seed * 1_000_003 + m * 10_007 + e, steps)
               for e in range(episodes)]  # fmt: skip
        out["motions"][motion] = r = reaction_rates(eps)
        log(f"reaction {motion:9s} touched {r['touched']}/{r['episodes']}, stopped at the "
            f"collision {r['stopped_at_collision_pct']}, false stops {r['false_stops']} "
            f"({r['false_stops_per_h']}/h), delay {r['stop_delay_ms']} ms, mark error "
            f"{r['mark_error_m']} m ({time.perf_counter() - t0:.0f} s)")  # fmt: skip
    for env in envs.values():
        env.close()
    return out


# --- Table 4.1 ------------------------------------------------------------------------------------


def table4_1_section(
    examples: int, epochs: int, seed: int, data_root: Path, backend: Backend, log=print
) -> dict:
    """The twin-recipe dataset perceived both ways, a dilated FCN on each, Table 4.1 on the test
    rooms (occupancy alone beside them)."""
    from canny_twin.data.collision_data import NEAR_MISS, load_dataset
    from canny_twin.learners import collision_fcn as fcn
    from canny_twin.provenance import sha256
    from canny_twin.scenes.rooms import split_seeds
    from canny_twin.studies import collision_maps as cm

    test_rooms = split_seeds("test")
    maps = cm.split_maps("test")
    gts = [maps[s][1] for s in test_rooms]
    out: dict = {"examples": examples, "epochs": epochs, "recipe": "twin"}
    for k, v in cm.scores_pr([maps[s][0] for s in test_rooms], gts).items():
        out[f"occupancy.{k}"] = v
    cfg = fcn.TrainConfig(epochs=epochs, seed=seed, free_heading="random")
    for name, perception in PERCEPTIONS.items():
        t0 = time.perf_counter()
        data_dir = data_root / f"whole_body_{name}_{examples}"
        path, manifest, gen_s, _ = cm.dataset(
            data_dir, examples, seed, near_miss=NEAR_MISS, backend=backend, perception=perception,
            log=lambda s: None,
        )  # fmt: skip
        data = load_dataset(path)
        index = data.select(split_seeds("train") + split_seeds("val"))
        tag = f"{sha256(path)[:12]}_s{seed}_random"
        cache = data_dir / "models" / f"dilated_e{epochs}_{tag}.pt"
        model, info = cm.train_model("dilated_fcn", data, index, cfg, cache=cache)
        preds = [fcn.segment_fusions(model, maps[s][0], ("max",))["max"] for s in test_rooms]
        scores = cm.scores_pr(preds, gts)
        counts = manifest["counts"]
        out[name] = {
            **scores,
            "generation_s": gen_s,
            "train_s": info["wall_s"],
            "positives": counts["positives"],
            "positives_touching_pct": 100.0
            * counts["positives_with_gt_contact"]
            / max(counts["positives"], 1),
            "data_sha256": manifest["sha256"],
        }
        log(
            f"table 4.1 {name:8s}: AP {100 * scores['ap']:.1f} (occupancy "
            f"{100 * out['occupancy.ap']:.1f}), {counts['positives']} perceived collisions, "
            f"{out[name]['positives_touching_pct']:.1f} % touching "
            f"({time.perf_counter() - t0:.0f} s)"
        )
    return out


# --- push following -------------------------------------------------------------------------------


def push_section(
    participants: int, seed: int, backend: Backend, log=print, tdnn_runtime: Path | None = None
) -> dict:
    """The chapter 5 twin study per force source, the same participants and seeds;
    ``tdnn_runtime``: a TDNN runtime (.npz) the ``"tdnn"`` source perceives with instead of the
    shipped one (e.g. ``TDNNConfig.residual``'s)."""
    from canny_twin.scenes import hallway, passing
    from canny_twin.scenes import people as people_model
    from canny_twin.studies.interaction import combined_irl
    from canny_twin.studies.social_navigation import reaction_stats, twin_participant

    population = people_model.study_population()[:participants]
    out: dict = {"participants": participants}
    for source in PUSH_SOURCES:
        t0 = time.perf_counter()
        force = source
        if source == "tdnn" and tdnn_runtime is not None:
            from canny_twin.robot.perception import ContactPerception, TDNNRuntime

            force = ContactPerception(TDNNRuntime.load(tdnn_runtime))
            out["tdnn_runtime"] = str(tdnn_runtime)
        jobs = [(p, population[0], seed + k, 20, 500, force) for k, p in enumerate(population)]
        done = dict(run_shards(twin_participant, jobs, backend))
        results = [done[k] for k in range(len(jobs))]
        errors = [r.learned_min_dist - r.participant.preferred_distance_m for r in results]
        passes = [rec for r in results for rec in r.cycle1 + r.cycle2]
        thetas = np.array([r.theta2 for r in results], dtype=float)
        scene = passing.HallwayScene(hallway.layout(), [population[0]])
        combined = combined_irl(scene.free, results, np.array(scene.layout.people_cells))
        out[source] = {
            "min_dist_error_m": float(np.mean(np.abs(errors))),
            "min_dist_errors_m": [float(e) for e in errors],  # per participant, signed
            "min_dist_bias_m": float(np.mean(errors)),
            "pushes_per_run": float(np.mean([rec.pushes for rec in passes])),
            "reached": float(np.mean([rec.reached for rec in passes])),
            "tipped": float(np.mean([rec.tipped for rec in passes])),
            "run_time_s": float(np.mean([rec.duration_s for rec in passes])),
            "min_dist_m": float(np.mean([_min_dist(rec) for rec in passes])),
            "push_force_n": force_stats([rec.force for rec in passes]),
            # why the F/T path's robot keeps further away than one that feels the hands alone
            "reaction": reaction_stats(passes),
            "theta_mean": thetas.mean(axis=0).tolist(),
            # the real figure's fit: one IRL on everyone's cycle 2 (the target's k)
            "theta_combined": [float(x) for x in combined.theta],
            "wall_s": time.perf_counter() - t0,
        }
        v = out[source]
        over, alone = (
            float("nan") if v["reaction"][key] is None else v["reaction"][key]
            for key in ("impulse_over_hand", "impulse_without_hand_pct")
        )
        log(
            f"push {source:7s}: learned distance error {v['min_dist_error_m']:.3f} m, "
            f"{v['pushes_per_run']:.2f} pushes/run, reached {100 * v['reached']:.0f} %, tipped "
            f"{100 * v['tipped']:.0f} %, hand force "
            f"p95 {v['push_force_n']['p95']:.1f} N, yielded to {over:.2f} x the hands' "
            f"impulse ({alone:.0f} % with no hand on the shell), k {v['theta_combined'][-1]:.2f} "
            f"(per-participant mean {v['theta_mean'][-1]:.2f})  "
            f"({v['wall_s']:.0f} s)"
        )
    return out


#: The push study's seeds in ``push_seeds``: seed + PUSH_SEED_STRIDE * i, i < --push-seeds, far
#: enough apart that no two runs share a participant's path-sampling seed (seed + k, k < 13).
PUSH_SEED_STRIDE = 1000
#: Of the push study's sources, the ones compared with the F/T path in ``push_seeds``.
PUSH_COMPARED = ("tdnn", "contact")


def push_seed_summary(per_seed: dict[int, dict], *, bar_m: float = 0.05, seed: int = 0) -> dict:
    """The push study's learned-distance error over seeds, from ``push_section`` results keyed by
    seed: per source the mean error per seed and their mean and sample spread; per compared
    source its error minus the F/T path's, per seed and over every (seed, participant) pair (the
    same participant, path seeds and people on both sources: :func:`paired_difference`'s 95 %
    bootstrap interval), and the share of seeds on which it lies within ``bar_m``."""
    from canny_twin.studies.moving_people import paired_difference

    if len(per_seed) < 2:
        raise ValueError(f"a spread over seeds needs at least 2 seeds, got {len(per_seed)}")
    seeds = sorted(per_seed)
    out: dict = {"seeds": seeds, "bar_m": bar_m}
    for source in PUSH_SOURCES:
        errors = [per_seed[s][source]["min_dist_error_m"] for s in seeds]
        out[source] = {
            "min_dist_error_m": errors,
            "mean_m": float(np.mean(errors)),
            "sd_m": float(np.std(errors, ddof=1)),
            "pushes_per_run": [per_seed[s][source]["pushes_per_run"] for s in seeds],
        }
    for source in PUSH_COMPARED:
        per = [per_seed[s][source]["min_dist_error_m"] - per_seed[s]["ft"]["min_dist_error_m"]
               for s in seeds]  # fmt: skip
        ft = np.concatenate([np.abs(per_seed[s]["ft"]["min_dist_errors_m"]) for s in seeds])
        other = np.concatenate([np.abs(per_seed[s][source]["min_dist_errors_m"]) for s in seeds])
        out[f"{source}_minus_ft"] = {
            "per_seed_m": per,
            "within_bar_share": float(np.mean(np.asarray(per) <= bar_m)),
            **paired_difference(ft, other, seed=seed),
        }
    return out


def push_seeds_section(
    participants: int, seeds: int, seed: int, backend: Backend, log=print
) -> dict:
    """The push study (:func:`push_section`) on ``seeds`` path-sampling seeds: is the TDNN's miss
    of the 5 cm bar larger than what another seed changes? (:func:`push_seed_summary`)"""
    per_seed = {}
    for i in range(seeds):
        s = seed + PUSH_SEED_STRIDE * i
        per_seed[s] = push_section(
            participants, s, backend, log=lambda m, s=s: log(f"[seed {s}] {m}")
        )
    out = {"participants": participants, **push_seed_summary(per_seed, seed=seed)}
    for source in PUSH_COMPARED:
        d = out[f"{source}_minus_ft"]
        lo, hi = d["ci95"]
        log(f"push over {seeds} seeds: {source} minus ft {d['mean']:+.3f} m (95 % interval "
            f"{lo:+.3f} to {hi:+.3f}, {d['pairs']} pairs), within {out['bar_m']:.2f} m on "
            f"{100 * d['within_bar_share']:.0f} % of the seeds")  # fmt: skip
    return out


def moving_section(participants: int, seed: int, backend: Backend, *, demos_per_kind: int,
                   evals_per_kind: int, max_iterations: int, log=print,
                   keep: list | None = None) -> dict:  # fmt: skip
    """Static against time-extended reward with people who walk, the same participants, walks
    and seeds for both (:mod:`canny_twin.studies.moving_people`); ``keep`` receives each
    participant's :class:`~canny_twin.studies.moving_people.MovingResult`."""
    from canny_twin.scenes import people as people_model
    from canny_twin.studies import moving_people as mp

    population = people_model.study_population()[:participants]
    jobs = [(p, seed + k, demos_per_kind, evals_per_kind, max_iterations)
            for k, p in enumerate(population)]  # fmt: skip
    done = dict(run_shards(mp.moving_participant, jobs, backend))
    results = [done[k] for k in range(len(jobs))]
    if keep is not None:
        keep.extend(results)
    demos = [rec for r in results for rec in r.demos]
    out: dict = {
        "participants": participants,
        "demos_per_kind": demos_per_kind,
        "evals_per_kind": evals_per_kind,
        "max_iterations": max_iterations,
        "cycles": mp.CYCLES,
        "demos": {**mp.summarise(demos), "push_force_n": force_stats([r.force for r in demos])},
        # cycle 2: each reward's planner on its cycle-1 reward, pushed (what it relearned from)
        "cycle2": {
            name: mp.summarise([rec for r in results for rec in r.cycle2[name]])
            for name in mp.REWARDS
            if all(r.cycle2.get(name) for r in results)
        },
        "theta1_static_mean": np.mean(
            [r.theta1["static_reward"] for r in results], axis=0
        ).tolist(),
        "theta1_time_mean": np.mean([r.theta1["time_reward"] for r in results], axis=0).tolist(),
        "theta_static_mean": np.mean([r.theta_static for r in results], axis=0).tolist(),
        "theta_time_mean": np.mean([r.theta_time for r in results], axis=0).tolist(),
        "irl_iterations_mean": np.mean([r.iterations for r in results], axis=0).tolist(),
    }
    for name in mp.REWARDS:
        passes = [rec for r in results for rec in r.passes[name]]
        out[name] = mp.summarise(passes)
        out[name]["push_force_n"] = force_stats([rec.force for rec in passes])
        out[name]["per_kind"] = {
            kind: mp.summarise([rec for r in results
                                for k, rec in zip(r.kinds, r.passes[name], strict=True)
                                if k == kind])
            for kind in sorted(set(results[0].kinds))
        }  # fmt: skip
        out[name]["pushes_per_run"] = [rec.pushes for rec in passes]
        v = out[name]
        log(f"moving {name}: {v['pushes']:.2f} pushes/run, min distance {v['min_dist_m']:.2f} m, "
            f"time to goal {v['time_to_goal_s'] or float('nan'):.1f} s, reached "
            f"{100 * v['reached']:.0f} % ({v['runs']} runs)")  # fmt: skip
    # the same walks and seeds for both planners: the difference per pair, with its interval
    out["pushes_difference"] = mp.paired_difference(
        out["static_reward"]["pushes_per_run"], out["time_reward"]["pushes_per_run"], seed=seed
    )
    d = out["pushes_difference"]
    lo, hi = d["ci95"]
    log(f"moving: pushes per run, time-extended minus static {d['mean']:+.2f} "
        f"(95 % interval {lo:+.2f} to {hi:+.2f}, {d['pairs']} pairs)")  # fmt: skip
    return out


def _min_dist(rec) -> float:
    return float(np.min(np.linalg.norm(rec.xy - rec.people_xy[0], axis=1)))


# --- targets and figures --------------------------------------------------------------------------


# --- the reaction policy in the hallway --------------------------------------------------------

#: The contact-types target's bar (issue 17): pushes taken for collisions, at most this share.
PUSH_AS_COLLISION_MAX_PCT = 5.0
#: Episodes per participant and condition (the env draws the start offset within +-0.4 m).
REACTION_PUSH_EPISODES = 2
#: The conditions of ``reaction_push``: the study's v_c = k F on the F/T path, the same on the
#: TDNN's estimate, and the reaction (on the TDNN's estimate too).
REACTION_PUSH_CONDITIONS = ("study", "study_tdnn", "reaction")
#: Base tilt bins (deg) of the TDNN's reading of the hands in ``reaction_push``.
TILT_BINS_DEG = (0.0, 1.0, 3.0, 6.0, 15.0)
MAX_PUSH_EPISODE_STEPS = 2000  # CannyPush-v0's registered TimeLimit: 40 s at 50 Hz


def reaction_push_episode(env, seed: int) -> dict:
    """One ``CannyPush-v0`` episode (unwrapped env) driven by the study's path follower on the
    straight line from where the robot starts to the goal (v_n of Sec. 5.5.3 as the action):
    goal reached, tipped, stopped at a classified collision, pushes, smallest distance to the
    person, time, and the classes of the events the reaction classified (none without it)."""
    from canny_twin.envs.drive_policies import HallwayFollower

    _, info = env.reset(seed=seed)
    policy = HallwayFollower(info["robot_xy"], info["goal_xy"], env.action_space.high)
    kinds, terminated, truncated, steps = [], False, False, 0
    pressed: list[tuple[float, float]] = []  # (base tilt deg, TDNN |F| / hand |F|) under a hand
    while not (terminated or truncated) and steps < MAX_PUSH_EPISODE_STEPS:
        action = policy(env.twin.base_pose()).astype(np.float32)
        _, _, terminated, truncated, info = env.step(action)
        steps += 1
        if info.get("contact_type"):
            kinds.append(info["contact_type"])
        percept = env.percept if env.percept is not None else env.feedback.last_percept
        hand = float(np.linalg.norm(info["hand_force"][:2]))
        if percept is not None and hand > PRESS_MIN_N:  # both planar in the world, as the hand's
            _, rotation = env.twin.sensor_frame()
            estimate = float(np.linalg.norm((rotation @ percept.wrench[:3])[:2]))
            pressed.append((math.degrees(env.twin.tilt()), estimate / hand))
    return {
        "reached": bool(info["is_success"]),
        "tipped": bool(info["tipped"]),
        "stopped": info.get("reaction_mode") == "stopped",
        "pushes": int(info["pushes"]),
        "min_dist_m": float(info["min_person_distance"]),
        "time_s": steps * env.dt,
        "kinds": kinds,
        "pressed": pressed,
    }


def reaction_push_participant(job: tuple) -> dict:
    """A shard: participant ``index``'s episodes with the study's v_c = k F on the F/T path and
    with the reaction policy (the same seeds, so the same start offsets). The job:
    ``(index, seed, episodes)``, optionally followed by a TDNN runtime and a contact-type
    runtime (.npz paths) the reaction perceives and classifies with instead of the shipped."""
    from canny_twin.envs.push import CannyPushEnv
    from canny_twin.envs.reaction import ContactReaction
    from canny_twin.robot.contact_events import ContactTypeRuntime
    from canny_twin.robot.perception import DEFAULT_ESTIMATOR, ContactPerception, TDNNRuntime

    index, seed, episodes, *rest = job
    tdnn, classifier, on_action = (rest + [None, None, False])[:3]
    perception = DEFAULT_ESTIMATOR if tdnn is None else TDNNRuntime.load(tdnn)
    out: dict = {}
    for name in REACTION_PUSH_CONDITIONS:
        reaction, source = name == "reaction", "ft"
        if reaction and (classifier is not None or on_action):
            runtime = None if classifier is None else ContactTypeRuntime.load(classifier)
            reaction = ContactReaction(runtime=runtime, comply_on_action=bool(on_action))
        if name == "study_tdnn":  # the study's v_c = k F on the reaction's own perception
            source = "tdnn" if tdnn is None else ContactPerception(perception)
        env = CannyPushEnv(participant=index, reaction=reaction, perception=perception,
                           force_source=source)  # fmt: skip
        out[name] = [reaction_push_episode(env, seed + 1000 * index + e) for e in range(episodes)]
        env.close()
    return out


def ratio_by_tilt(pressed: list[tuple[float, float]]) -> dict:
    """The median TDNN |F| / hand |F| of the samples under a hand (pure), per base tilt bin of
    :data:`TILT_BINS_DEG` (``"<lo>-<hi>"`` -> median or None, and the sample count)."""
    out: dict = {}
    for lo, hi in zip(TILT_BINS_DEG[:-1], TILT_BINS_DEG[1:], strict=True):
        r = [ratio for tilt, ratio in pressed if lo <= tilt < hi]
        out[f"{lo:g}-{hi:g}"] = {"median": float(np.median(r)) if r else None, "samples": len(r)}
    return out


def reaction_push_summary(episodes: list[dict]) -> dict:
    """Rates over a condition's episodes (pure): reached, tipped and stopped shares, pushes per
    run, the smallest distance, the time of the runs that reached the goal, the classified
    events per class and the share of them taken for collisions."""
    classes = ("nothing", "collision", "push", "lean")
    events = {k: sum(x == k for e in episodes for x in e["kinds"]) for k in classes}
    total = sum(events.values())
    reached = [e["time_s"] for e in episodes if e["reached"]]
    return {
        "episodes": len(episodes),
        "tdnn_over_hand_by_tilt": ratio_by_tilt([x for e in episodes for x in e["pressed"]]),
        "reached_pct": 100.0 * float(np.mean([e["reached"] for e in episodes])),
        "tipped_pct": 100.0 * float(np.mean([e["tipped"] for e in episodes])),
        "stopped_pct": 100.0 * float(np.mean([e["stopped"] for e in episodes])),
        "pushes_per_run": float(np.mean([e["pushes"] for e in episodes])),
        "min_dist_m": float(np.mean([e["min_dist_m"] for e in episodes])),
        "time_to_goal_s": float(np.mean(reached)) if reached else None,
        "events": events,
        "as_collision_pct": 100.0 * events["collision"] / total if total else None,
    }


def reaction_push_section(
    participants: int, seed: int, backend: Backend, log=print,
    tdnn_runtime: Path | None = None, contact_runtime: Path | None = None,
    comply_on_action: bool = False,
) -> dict:  # fmt: skip
    """The reaction policy in ``CannyPush-v0`` against the study's own push following, per
    participant on the same seeds: the people's hands are the only contacts, so every event the
    reaction takes for a collision stops the robot in front of a person. ``tdnn_runtime`` and
    ``contact_runtime``: what the reaction perceives and classifies with instead of the
    shipped TDNN and classifier; ``comply_on_action``: the reaction's compliance adds to the
    path follower instead of suspending it (``ContactReaction.comply_on_action``)."""
    extra = [str(tdnn_runtime) if tdnn_runtime else None,
             str(contact_runtime) if contact_runtime else None, comply_on_action]  # fmt: skip
    jobs = [(k, seed, REACTION_PUSH_EPISODES, *extra) for k in range(participants)]
    done = dict(run_shards(reaction_push_participant, jobs, backend))
    runs = [done[k] for k in range(len(jobs))]
    out: dict = {"participants": participants, "episodes_per_participant": REACTION_PUSH_EPISODES,
                 "tdnn_runtime": extra[0], "contact_runtime": extra[1],
                 "comply_on_action": comply_on_action}  # fmt: skip
    for name in REACTION_PUSH_CONDITIONS:
        out[name] = summary = reaction_push_summary([e for r in runs for e in r[name]])
        log(
            f"reaction in the hallway, {name:8s}: reached {summary['reached_pct']:.0f} %, "
            f"tipped {summary['tipped_pct']:.0f} %, stopped {summary['stopped_pct']:.0f} %, "
            f"{summary['pushes_per_run']:.2f} pushes/run, closest {summary['min_dist_m']:.2f} m, "
            f"events {summary['events']}"
        )
    return out


def targets(res: dict) -> dict[str, bool]:
    """Met (True) or missed, for the sections that ran: fewer false alarms per hour filtered
    than raw for each motion type that raises any; no more than 5 points more missed contacts;
    the filtered perception's Table 4.1 AP within 2 points of the raw reading's or better (the
    learned map does not lose by it); push following on the TDNN learns the passing distance as
    well as the F/T path (error within 0.05 m); the hands' p95 within the thesis' 50 N; k < 0
    within a factor of 2 of the real study's -0.87, counted only where the learned passing distance
    meets chapter 5's 0.1 m; over seeds (``push_seeds``), the TDNN's mean error within 0.05 m of
    the F/T path's."""
    met: dict[str, bool] = {}
    fa = res.get("false_alarms")
    if fa:
        for motion in MOTIONS:
            raw = fa.get(f"false_alarms_per_h.raw.{motion}")
            if raw:
                filtered = fa[f"false_alarms_per_h.filtered.{motion}"]
                met[f"fewer_false_alarms.{motion}"] = filtered < raw
        raw_m, filt_m = fa.get("missed_contacts_pct.raw"), fa.get("missed_contacts_pct.filtered")
        if raw_m is not None and filt_m is not None:
            met["missed_contacts_within_5_points"] = filt_m <= raw_m + 5.0
    tb = res.get("table4_1")
    if tb:
        met["table4_1_filtered_ap_not_worse"] = tb["filtered"]["ap"] >= tb["raw"]["ap"] - 0.02
    push = res.get("push")
    if push:
        met["push_tdnn_distance_error_within_5cm"] = (
            push["tdnn"]["min_dist_error_m"] <= push["ft"]["min_dist_error_m"] + 0.05
        )
        for source in FORCE_SOURCES:
            p95 = push[source]["push_force_n"]["p95"]
            met[f"push_force_p95_le_50.{source}"] = p95 is not None and p95 <= THESIS_PUSH_MAX_N
            k, error = push[source]["theta_combined"][-1], push[source]["min_dist_error_m"]
            met[f"k_negative_within_2x.{source}"] = k_matches_real(k, error)
    seeds = res.get("push_seeds")
    if seeds:
        # the same bar on the mean over seeds (the point figure above is seed 0's alone)
        met["push_tdnn_distance_error_within_5cm.seed_mean"] = (
            seeds["tdnn_minus_ft"]["mean"] <= seeds["bar_m"]
        )
    rp = res.get("reaction_push")
    if rp and rp["reaction"]["as_collision_pct"] is not None:
        # the contact-types bar on the people's own hands: pushes taken for collisions
        met["reaction_push_hands_as_collision_le_5pct"] = (
            rp["reaction"]["as_collision_pct"] <= PUSH_AS_COLLISION_MAX_PCT
        )
    moving = res.get("moving")
    if moving:
        # fewer by more than chance: the paired difference's 95 % interval lies below zero
        met["moving_fewer_pushes_with_time_reward"] = moving["pushes_difference"]["ci95"][1] < 0.0
    return met


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small sizes (a few minutes)")
    parser.add_argument(
        "--sections",
        nargs="+",
        choices=SECTIONS,
        default=list(DEFAULT_SECTIONS),
        help="default: all but push_seeds (the push study again on more seeds)",
    )
    parser.add_argument("--episodes", type=int, default=None, help="episodes per motion type")
    parser.add_argument("--seconds", type=float, default=None, help="length of an episode, s")
    parser.add_argument("--examples", type=int, default=None, help="collision examples per set")
    parser.add_argument("--epochs", type=int, default=None, help="dilated FCN epochs")
    parser.add_argument("--participants", type=int, default=None, help="of the 13 (push)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--push-seeds", type=int, default=5, help="push_seeds: the push study's seeds (>= 2)"
    )
    parser.add_argument("--data", type=Path, default=REPO / "runs" / "collision_data")
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument(
        "--tdnn-runtime", type=Path, default=None,
        help="the push section's 'tdnn' source, reaction_push's TDNN conditions and tdnn_reading "
        "perceive with this TDNN runtime (.npz) instead of the shipped one; results go to "
        "whole_body_<its name>.json",
    )  # fmt: skip
    parser.add_argument(
        "--comply-on-action", action="store_true",
        help="reaction_push: the reaction's compliance adds to the path follower instead of "
        "suspending it; results go to whole_body_comply_on_action.json (or _<runtime>_...)",
    )  # fmt: skip
    parser.add_argument(
        "--contact-runtime", type=Path, default=None,
        help="with --tdnn-runtime: reaction_push's reaction classifies with this contact-type "
        "runtime (.npz) instead of the shipped one",
    )  # fmt: skip
    add_backend_arguments(parser)
    args = parser.parse_args(argv)
    budgets = dict(QUICK if args.quick else FULL)
    for key in budgets:
        if getattr(args, key) is not None:
            budgets[key] = getattr(args, key)
    if budgets["episodes"] < 1 or budgets["seconds"] <= 0 or budgets["examples"] < 100:
        parser.error("--episodes >= 1, --seconds > 0, --examples >= 100")
    if args.push_seeds < 2:
        parser.error("--push-seeds >= 2 (a spread over seeds)")
    if budgets["epochs"] < 1 or not 1 <= budgets["participants"] <= 13:
        parser.error("--epochs >= 1, 1 <= --participants <= 13")
    if args.tdnn_runtime is not None:
        if not set(args.sections) <= {"push", "reaction_push", "tdnn_reading"}:
            parser.error(
                "--tdnn-runtime goes with --sections push, reaction_push and tdnn_reading only"
            )
        for path in (args.tdnn_runtime, args.contact_runtime):
            if path is not None and not path.is_file():
                parser.error(f"no file {path}")
    elif args.contact_runtime is not None:
        parser.error("--contact-runtime needs --tdnn-runtime (the classifier's perception)")
    if args.comply_on_action and set(args.sections) != {"reaction_push"}:
        parser.error("--comply-on-action goes with --sections reaction_push only")
    backend = backend_from_args(parser, args)
    start = time.perf_counter()
    # the code this process runs is the code at its start: each section names that commit, not
    # the one checked out when it ends (a long run outlives commits made beside it)
    run_provenance = provenance()
    res: dict = {"quick": args.quick, "budgets": budgets, "seed": args.seed, "stages": {}}
    for section in args.sections:
        t0 = time.perf_counter()
        if section == "false_alarms":
            res[section] = false_alarm_section(budgets["episodes"], budgets["seconds"], args.seed)
        elif section == "table4_1":
            res[section] = table4_1_section(
                budgets["examples"], budgets["epochs"], args.seed, args.data, backend
            )
        elif section == "tdnn_reading":
            res[section] = tdnn_reading_section(min(6, budgets["participants"]), args.seed + 1,
                                                tdnn_runtime=args.tdnn_runtime)  # fmt: skip
        elif section == "reaction":
            res[section] = reaction_section(budgets["episodes"], budgets["seconds"], args.seed)
        elif section == "reaction_push":
            res[section] = reaction_push_section(
                budgets["participants"], args.seed, backend,
                tdnn_runtime=args.tdnn_runtime, contact_runtime=args.contact_runtime,
                comply_on_action=args.comply_on_action,
            )  # fmt: skip
        elif section == "moving":
            res[section] = moving_section(
                budgets["participants"],
                args.seed,
                backend,
                **(MOVING_QUICK if args.quick else MOVING_FULL),
            )
        elif section == "push_seeds":
            res[section] = push_seeds_section(
                budgets["participants"], args.push_seeds, args.seed, backend
            )
        else:
            res[section] = push_section(budgets["participants"], args.seed, backend,
                                        tdnn_runtime=args.tdnn_runtime)  # fmt: skip
        res["stages"][section] = {"wall_s": time.perf_counter() - t0}
        res[section]["provenance"] = run_provenance
        print(f"[{section}] done in {res['stages'][section]['wall_s']:.0f} s", flush=True)
    name = "whole_body_quick.json" if args.quick else "whole_body.json"
    if args.tdnn_runtime is not None:  # a comparison: never the study's own file
        name = f"whole_body_{args.tdnn_runtime.stem}.json"
    if args.comply_on_action:
        name = name.replace(".json", "_comply_on_action.json")
    target = args.out / name
    if set(args.sections) != set(SECTIONS) and target.exists():
        # a run of some sections keeps the others' last results, each with its own provenance
        previous = json.loads(target.read_text())
        kept = keep_earlier_sections(res, previous, SECTIONS, args.sections)
        res["stages"].update({k: previous.get("stages", {}).get(k) for k in kept})
        res["sections_kept_from_earlier_runs"] = sorted(kept)
    res["targets"] = targets(res)
    res["targets_met"] = sum(res["targets"].values())
    res["targets_total"] = len(res["targets"])
    res["wall_s"] = time.perf_counter() - start
    res["provenance"] = run_provenance
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(target, res)
    for key, ok in res["targets"].items():
        print(f"  {key}: {'met' if ok else 'MISSED'}")
    print(f"{res['targets_met']} of {res['targets_total']} targets met; wrote {args.out / name} "
          f"({res['wall_s']:.0f} s)")  # fmt: skip
    return res
