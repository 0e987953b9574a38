"""Hands on a yielding shell: force data of the hallway's simulated people pressing the robot
(issue 17, item 1), in the format of chapter 3's suite (:mod:`canny_twin.data.force_format`).

The TDNN of chapter 3 learns from the force stick's presses on a robot that drives (Table 3.1)
and reads the hallway's hands low, lower still as the base tilts under a press
(``benchmarks/whole_body.py --sections reaction_push``: 0.75 of the hand's force upright, 0.46
beyond 6 deg); push following on it tips the robot. These sets are what the stick never gives:
a person's hand pressing a robot that follows the push, and a robot that yields too little and
tilts. Each episode is one pass of the study's hallway (``scenes.passing``): the robot starts
within ``START_OFFSET_M`` of the centre line (as ``CannyPush-v0``), drives the straight line to
the goal with the path follower, and yields to the hands with v_c = a k F on the F/T path
(``scenes.navigation.FtForceFilter``, the study's source, which reads a hand's force), where the
yield factor a is drawn per episode from :data:`YIELD_RANGE`: below 1 the robot holds against
the hand and tilts, as it does on the TDNN. A pass ends at the goal, after ``MAX_TIME_S`` or
when the base tilts past ``C.TIPPED_TILT`` (its frames up to then are kept: the tilting states
are the point).

Ground truth (``wrench``, ``impact_point``, ``contact``) is the twin's
:meth:`~canny_twin.robot.twin.CannyTwin.shell_contact_wrench`: every contact of the shell with
something that is not the robot (the hands, a torso, a wall), in the sensor frame, for the same
state as the reading. ``command`` is not recorded (NaN). The participants are drawn from their
own population seeds per split (:data:`SETS`), none of them the study's 13 (seed
``people.STUDY_SEED``) that the in-the-loop benchmarks evaluate on.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from canny_twin.atomic import folder_lock
from canny_twin.backends import Backend, run_shards
from canny_twin.data.force_data import write_set
from canny_twin.data.force_format import FIELDS, FORMAT, manifest_path
from canny_twin.provenance import sha256, stale_versions
from canny_twin.robot import constants as C

#: split -> (participant population seed, participants, passes per participant)
SETS = {
    "hands_train": (71, 24, 2),
    "hands_val": (72, 6, 2),
    "hands_test": (73, 6, 2),
}
#: Yield factor a of v_c = a k F, drawn per pass.
YIELD_RANGE = (0.3, 1.0)
START_OFFSET_M = 0.4  # CannyPush-v0's start_offset (hallway.CYCLE1_START_OFFSET)
MAX_TIME_S = 30.0
#: Bump when the recorded episodes change. 2: the recorder's F/T-path yield no longer gets the
#: shell's lean added a second time (ForceFeedback added it to every callable source from
#: f839017 on; the shipped perception TDNN learned from sets made before that, as 2 makes them).
GENERATOR = 2


class _Recorder:
    """The push-following force source of one pass that also records each reading: called by
    ``ForceFeedback`` with the step's reading (before the step), it stores the reading, the
    twin's ground truth of the same state and the measured twist, and returns a k F of the F/T
    path."""

    def __init__(self, twin, factor: float) -> None:
        from canny_twin.scenes.navigation import FtForceFilter

        self.twin, self.factor = twin, float(factor)
        self.ft_path = FtForceFilter()
        self.rows: dict[str, list] = {k: [] for k in ("ft", "imu", "wrench", "impact_point",
                                                      "contact", "twist")}  # fmt: skip

    def __call__(self, reading, rotation: np.ndarray) -> np.ndarray:
        wrench, point, contact = self.twin.shell_contact_wrench()
        rows = self.rows
        rows["ft"].append(reading.ft)
        rows["imu"].append(np.r_[reading.imu_acc, reading.imu_gyro])
        rows["wrench"].append(wrench)
        rows["impact_point"].append(point)
        rows["contact"].append(contact)
        rows["twist"].append(self.twin.base_twist())
        return self.factor * self.ft_path.update_world(reading.ft, reading.imu_acc, rotation)


def record_pass(participant, *, seed: int) -> tuple[dict[str, np.ndarray], dict]:
    """One pass of ``participant`` (a :class:`~canny_twin.scenes.people.Participant`) from the
    seed's start offset and yield factor: the format's arrays (one episode, id 0) and facts."""
    from canny_twin.scenes import hallway
    from canny_twin.scenes.passing import HallwayScene, run_pass

    rng = np.random.default_rng(seed)
    offset = float(rng.uniform(-START_OFFSET_M, START_OFFSET_M))
    factor = float(rng.uniform(*YIELD_RANGE))
    lay = hallway.layout()
    scene = HallwayScene(lay, [participant])
    recorder = _Recorder(scene.twin, factor)
    line = np.stack([lay.start_xy + np.array([0.0, offset]), lay.goal_xy])
    rec = run_pass(scene, line, force_source=recorder, seed=seed, max_time=MAX_TIME_S)
    n = len(recorder.rows["ft"])
    out = {name: np.asarray(recorder.rows[name]) for name in recorder.rows}
    out["command"] = np.full((n, 3), np.nan)
    out["episode"] = np.zeros(n, dtype=np.int64)
    facts = {"reached": bool(rec.reached), "tipped": bool(rec.tipped), "yield_factor": factor,
             "start_offset_m": offset, "pushes": int(rec.pushes)}  # fmt: skip
    return out, facts


def _pass_job(job: tuple) -> tuple[dict[str, np.ndarray], dict]:
    participant, seed = job
    return record_pass(participant, seed=seed)


def jobs(name: str, seed: int) -> list[tuple]:
    """The passes of set ``name``: (participant, pass seed) in order."""
    from canny_twin.scenes.people import random_population

    pop_seed, people, passes = SETS[name]
    population = random_population(people, seed=pop_seed + 1000 * seed)
    return [(p, 100_000 * (seed + 1) + pop_seed * 1000 + 10 * i + k)
            for i, p in enumerate(population) for k in range(passes)]  # fmt: skip


def is_complete(path: Path, name: str, seed: int) -> bool:
    """Whether ``path`` holds set ``name`` as this generator writes it for ``seed`` with the
    installed mujoco and numpy (their releases change the bytes, as for the suite's sets): its
    manifest readable and complete, the file its size and checksum."""
    mpath = manifest_path(path)
    if not (path.is_file() and mpath.is_file()):
        return False
    try:
        manifest = json.loads(mpath.read_text())
    except (OSError, ValueError):  # a truncated or corrupt manifest vouches for nothing
        return False
    return (not stale_versions(manifest.get("versions"))
            and manifest.get("generator") == GENERATOR and manifest.get("seed") == seed
            and manifest.get("config", {}).get("population") == list(SETS[name])
            and manifest.get("bytes") == path.stat().st_size
            and manifest.get("sha256") == sha256(path))  # fmt: skip


def generate(out_dir: str | Path, name: str, *, seed: int = 0,
             backend: Backend | None = None) -> Path:  # fmt: skip
    """Generate set ``name`` of :data:`SETS` into ``<out_dir>/<name>.h5`` with its manifest
    (the suite's format; the passes are shards on ``backend``); returns the ``.h5``."""
    if name not in SETS:
        raise ValueError(f"unknown hand-press set {name!r}; sets are {list(SETS)}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.h5"
    with folder_lock(out):
        mpath = manifest_path(path)
        mpath.unlink(missing_ok=True)  # no stale manifest may vouch for a new file
        t0 = time.perf_counter()
        todo = jobs(name, seed)
        done = dict(run_shards(_pass_job, todo, backend or Backend(workers=1)))
        parts = [done[i] for i in range(len(todo))]
        arrays = {}
        for field, (_, dtype) in FIELDS.items():
            chunks = [p[0][field] for p in parts]
            if field == "episode":
                chunks = [np.full(len(c), i) for i, c in enumerate(chunks)]
            arrays[field] = np.concatenate(chunks).astype(dtype)
        frames = len(arrays["ft"])
        facts = [p[1] for p in parts]
        attrs = {"format": FORMAT, "set": name, "floor": "vinyl", "motion": True, "seed": seed,
                 "frames": frames, "rate_hz": C.CONTROL_HZ, "episodes": len(parts)}  # fmt: skip
        write_set(path, arrays, attrs, {
            "seed": seed, "frames": frames, "episodes": len(parts), "generator": GENERATOR,
            "tipped_episodes": int(sum(f["tipped"] for f in facts)),
            "reached_episodes": int(sum(f["reached"] for f in facts)),
            "max_tilt_deg": math.degrees(C.TIPPED_TILT),
            "config": {"set": name, "population": SETS[name], "yield_range": YIELD_RANGE,
                       "start_offset_m": START_OFFSET_M, "max_time_s": MAX_TIME_S},
        }, t0)  # fmt: skip
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """``canny-twin generate hand-presses``: the hand-press sets (or some of them)."""
    import argparse

    from canny_twin.atomic import FolderLocked
    from canny_twin.cli_args import (
        add_backend_arguments,
        add_dataset_arguments,
        backend_from_args,
        make_folder,
        name_list,
    )

    parser = argparse.ArgumentParser(
        prog="canny-twin generate hand-presses",
        description="Generate the hallway's hand presses on a yielding shell in chapter 3's "
        "format (HDF5 + JSON manifest per set; the TDNN's perception trains on them).",
    )
    add_dataset_arguments(parser, "data/force/hands_seed0", "population seed (each set derives "
                          "its own participants; the study's 13 are never among them)")  # fmt: skip
    parser.add_argument("--sets", type=name_list(SETS), default="all",
                        help=f"comma-separated set names, or 'all' (default); sets: "
                        f"{', '.join(SETS)}")  # fmt: skip
    add_backend_arguments(parser)
    args = parser.parse_args(argv)
    backend = backend_from_args(parser, args)
    make_folder(args.out)
    for name in args.sets:
        t0 = time.perf_counter()
        try:
            path = generate(args.out, name, seed=args.seed, backend=backend)
        except FolderLocked as err:
            print(f"canny-twin generate hand-presses: {err}", file=sys.stderr)
            return 1
        manifest = json.loads(manifest_path(path).read_text())
        print(f"{name:12s} {manifest['frames']:>7d} frames, {manifest['episodes']:>3d} passes "
              f"({manifest['tipped_episodes']} tipped) in {time.perf_counter() - t0:.0f} s: "
              f"{path}")  # fmt: skip
    return 0
