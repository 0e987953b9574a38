"""Force datasets of thesis Table 3.1 from CannyForce-v0: generation, format, loading.

``python -m canny_twin.data.force_data --out data/force`` (``canny-twin generate force``) writes the
six sets of Table 3.1 with the thesis' sizes: vinyl-motion train/validation/test, vinyl-rest,
stone-motion and carpet-motion. Each set is recorded in episodes of 30 to 60 s, each from a new
reset of the environment, while :class:`~canny_twin.envs.force.TeleopPolicy` drives (or the
robot stands still) and the force stick presses the shell with the set's press statistics
(impact sequences, impact share and mean force of Table 3.1). Unlike the thesis, every set has
impact points and directions.

Format ``canny-force-v1``: one HDF5 file per set, ``<out>/<set>.h5``, uncompressed, with the
datasets (N frames at 50 Hz, all in the F/T sensor frame unless noted)

==============  =======  =====================================================================
``ft``          (N, 6)   float32, tared noisy F/T reading Fx, Fy, Fz (N), tau_x, tau_y, tau_z (N m)
``imu``         (N, 6)   float32, accelerometer xyz (m/s^2, specific force), gyro xyz (rad/s)
``wrench``      (N, 6)   float32, true external wrench (F, r x F about the sensor origin)
``contact``     (N,)     uint8, 1 while the stick touches the shell with a positive force
``impact_point``(N, 3)   float32, contact point (m), NaN without contact
``twist``       (N, 3)   float32, measured base twist vx, vy (m/s), omega (rad/s), base frame
``command``     (N, 3)   float32, commanded twist (zero at rest)
``episode``     (N,)     int32, index of the continuous recording (reset filters with memory)
==============  =======  =====================================================================

and root attributes ``format``, ``rate_hz``, ``floor``, ``motion``, ``seed``, ``frames``,
``set``, ``episodes``. Row k holds the sensors and ground truth after control step k of its
episode and the command of that step. Next to it ``<out>/<set>.json`` is the manifest: seed,
full configuration (floor parameters, press statistics, noise, stick), package versions, the
sha256 and size of the ``.h5``, frame count and statistics.

Reproducible: each set's seed derives from the suite seed and the set's name, each episode's from
(set seed, episode index); HDF5 is written without timestamps, so the same seed gives the same
bytes. Atomic: the file is written under a temporary name and renamed (:mod:`canny_twin.atomic`),
and the manifest is written last, so a file without a verifying manifest is never taken as complete.
Resumable by set: a suite run skips the sets whose file and manifest exist and verify, and
regenerates any other set from its start (a set takes seconds, so finer resumption would not pay).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import multiprocessing as mp
import os
import queue
import sys
import threading
import time
import zlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from canny_twin.atomic import FolderLocked, atomic_path, folder_lock, write_json
from canny_twin.backends import Backend, run_shards
from canny_twin.cli_args import (
    add_backend_arguments,
    add_dataset_arguments,
    backend_from_args,
    make_folder,
    name_list,
    positive_float,
)
from canny_twin.data.force_format import (  # noqa: F401 (load, ForceDataset: read through here too)
    FIELDS,
    FORMAT,
    ForceDataset,
    load,
    manifest_path,
    sha256,
)
from canny_twin.provenance import stale_versions, versions
from canny_twin.robot import constants as C
from canny_twin.robot.floors import Floor, get_floor
from canny_twin.scenes.force_stick import TIP_BUDGET_MOTION, TIP_BUDGET_REST, PressConfig
from canny_twin.workers import stop_on_signals

RATE_HZ = round(C.CONTROL_HZ)
EPISODE_FRAMES = (1500, 3000)  # 30 to 60 s
MAX_DISCARDS = 20  # tipped episodes redrawn per set before giving up
SEQUENCE_GAP = 10  # frames without contact that separate two impact sequences (0.2 s)


@dataclass(frozen=True)
class ForceSet:
    """One set of Table 3.1: its floor, motion, size and press statistics."""

    name: str
    floor: str
    motion: bool
    frames: int
    press: PressConfig
    thesis: dict[str, float] = field(default_factory=dict)
    """Table 3.1's row: impact_frames, impact_sequences, mean_force, mean_v, mean_omega."""


def _press(
    hold: tuple[float, float],
    idle: tuple[float, float],
    peak: tuple[float, float],
    *,
    top_share: float = 0.25,
    moving: bool = True,
) -> PressConfig:
    # Timing from Table 3.1: impact frames / sequences is the contact time of a press (rise
    # 0.33 s + hold + release 0.3 s on average), frames / sequences the whole cycle (plus
    # approach 0.3 s, retreat 0.25 s and the idle pause). Peak ranges calibrated on the twin for
    # the mean force over impact frames.
    return PressConfig(
        hold_s=hold,
        idle_s=idle,
        peak_force=peak,
        top_share=top_share,
        tip_budget=TIP_BUDGET_MOTION if moving else TIP_BUDGET_REST,
    )


def _row(frames: int, impact: int, seqs: int, force: float, v: float, w: float) -> dict:
    return {
        "frames": frames,
        "impact_frames": impact,
        "impact_sequences": seqs,
        "impact_share": impact / frames,
        "mean_force": force,
        "mean_v": v,
        "mean_omega": w,
    }


SUITE: dict[str, ForceSet] = {
    s.name: s
    for s in (
        ForceSet(
            "vinyl_motion_train",
            "vinyl",
            True,
            42180,
            _press((0.55, 2.0), (0.35, 1.5), (9.3, 39.0)),
            _row(42180, 21889, 251, 17.54, 0.34, 0.13),
        ),
        ForceSet(
            "vinyl_motion_val",
            "vinyl",
            True,
            12545,
            _press((0.55, 1.95), (0.65, 2.0), (7.0, 37.8)),
            _row(12545, 5774, 67, 15.66, 0.40, 0.12),
        ),
        ForceSet(
            "vinyl_motion_test",
            "vinyl",
            True,
            26334,
            _press((0.5, 1.75), (0.4, 1.55), (7.4, 39.6)),
            _row(26334, 12912, 161, 15.93, 0.32, 0.12),
        ),
        ForceSet(
            "vinyl_rest_test",
            "vinyl",
            False,
            32847,
            _press((0.65, 2.22), (0.75, 2.1), (4.7, 37.2), top_share=0.15, moving=False),
            _row(32847, 15566, 163, 14.78, 0.0, 0.0),
        ),
        ForceSet(
            "stone_motion_test",
            "stone",
            True,
            13370,
            _press((0.4, 1.38), (0.3, 1.2), (8.6, 42.7)),
            _row(13370, 6475, 95, 16.43, 0.35, 0.13),
        ),
        ForceSet(
            "carpet_motion_test",
            "carpet",
            True,
            10539,
            _press((0.75, 2.5), (1.25, 3.2), (3.1, 22.6)),
            _row(10539, 4422, 42, 9.78, 0.31, 0.23),
        ),
    )
}
COST = {"stone": 2.3}  # relative cost per frame (the tile contacts), for scheduling workers


def set_seed(suite_seed: int, name: str) -> int:
    """The seed of one set, from the suite seed and the set's name (independent of order)."""
    ss = np.random.SeedSequence(entropy=int(suite_seed), spawn_key=(zlib.crc32(name.encode()),))
    return int(ss.generate_state(1, np.uint32)[0])


def _episode_seeds(
    seed: int, episode: int, attempt: int
) -> tuple[int, np.random.SeedSequence, int]:
    """(env reset seed, teleop seed, frames) of one episode."""
    ss = np.random.SeedSequence(entropy=int(seed), spawn_key=(episode, attempt))
    env_ss, teleop_ss, length_ss = ss.spawn(3)
    frames = int(
        np.random.default_rng(length_ss).integers(EPISODE_FRAMES[0], EPISODE_FRAMES[1] + 1)
    )
    return int(env_ss.generate_state(1, np.uint32)[0]), teleop_ss, frames


# --- generation ----------------------------------------------------------------------------------
def _resolve(
    set_name: str,
    frames: int | None,
    floor: str | Floor | None,
    motion: bool | None,
    press: PressConfig | None,
) -> tuple[ForceSet, Floor]:
    base = SUITE.get(set_name)
    if base is None and (floor is None or motion is None):
        raise ValueError(
            f"unknown set {set_name!r} (sets: {sorted(SUITE)}); a custom set needs floor and motion"
        )
    floor_obj = get_floor(floor if floor is not None else base.floor)  # type: ignore[union-attr]
    spec = ForceSet(
        name=set_name,
        floor=floor_obj.name,
        motion=bool(motion if motion is not None else base.motion),  # type: ignore[union-attr]
        frames=int(frames if frames is not None else base.frames),  # type: ignore[union-attr]
        press=press if press is not None else (base.press if base else PressConfig()),
        thesis=base.thesis if base else {},
    )
    if spec.frames < 1:
        raise ValueError(f"frames must be >= 1, got {spec.frames}")
    return spec, floor_obj


def _record(
    spec: ForceSet, floor: Floor, seed: int, report: Callable[[int], None] | None
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Run the environment and return the arrays of the format and generation facts."""
    from canny_twin.envs.force import CannyForceEnv, TeleopPolicy

    # NaN marks 'no contact point' in the format (the env's default is a finite 0)
    env = CannyForceEnv(
        floor=floor, motion=spec.motion, press=spec.press, no_contact_point=math.nan
    )
    n = spec.frames
    obs_buf = np.empty((n, 12), np.float32)
    out = {name: np.empty((n, *shape), dtype) for name, (shape, dtype) in FIELDS.items()}
    wrench, point, contact = out["wrench"], out["impact_point"], out["contact"]
    twist, command, episode = out["twist"], out["command"], out["episode"]
    zero = np.zeros(3)
    k = ep = discarded = 0
    while k < n:
        attempt = 0
        while True:
            reset_seed, teleop_seed, length = _episode_seeds(seed, ep, attempt)
            length = min(length, n - k)
            teleop = TeleopPolicy(teleop_seed)
            _, info = env.reset(seed=reset_seed)
            step = env.step
            for j in range(k, k + length):
                obs, _, tipped, _, info = step(teleop(info["pose"]) if spec.motion else zero)
                if tipped:
                    break
                obs_buf[j] = obs
                wrench[j] = info["wrench"]
                point[j] = info["impact_point"]
                contact[j] = info["contact"]
                twist[j] = info["twist"]
                command[j] = info["command"]
            else:
                break
            discarded += 1  # the robot tipped: redraw the episode (never seen with the caps)
            attempt += 1
            if discarded > MAX_DISCARDS:
                raise RuntimeError(
                    f"set {spec.name}: more than {MAX_DISCARDS} episodes tipped over"
                )
        episode[k : k + length] = ep
        k += length
        ep += 1
        if report is not None:
            report(length)
    warnings = env.twin.warnings()
    env.close()
    out["ft"][:] = obs_buf[:, :6]
    out["imu"][:] = obs_buf[:, 6:]
    return out, {"episodes": ep, "discarded_episodes": discarded, "mujoco_warnings": warnings}


def statistics(arrays: dict[str, np.ndarray] | ForceDataset) -> dict[str, float]:
    """Table 3.1's statistics of a set, and the unfiltered force error e_F (Eq. 3.32)."""
    get = arrays.__getitem__ if isinstance(arrays, dict) else lambda k: getattr(arrays, k)
    contact = get("contact").astype(bool)
    episode = get("episode")
    force = np.linalg.norm(get("wrench")[:, :3].astype(np.float64), axis=1)
    measured = np.linalg.norm(get("ft")[:, :3].astype(np.float64), axis=1)
    twist = get("twist").astype(np.float64)
    # an impact sequence starts with contact after at least SEQUENCE_GAP frames without it (or
    # at an episode start): a tip that loses touch for a frame or two is the same press
    n = len(contact)
    recent = np.zeros(n, bool)
    for lag in range(1, SEQUENCE_GAP + 1):
        recent[lag:] |= contact[:-lag] & (episode[lag:] == episode[:-lag])
    onsets = contact & ~recent
    return {
        "frames": n,
        "impact_frames": int(contact.sum()),
        "impact_sequences": int(onsets.sum()),
        "impact_share": float(contact.mean()) if n else math.nan,
        "mean_force": float(force[contact].mean()) if contact.any() else math.nan,
        "max_force": float(force.max()) if n else math.nan,
        "mean_v": float(np.hypot(twist[:, 0], twist[:, 1]).mean()) if n else math.nan,
        "mean_omega": float(np.abs(twist[:, 2]).mean()) if n else math.nan,
        "e_F_unfiltered": float(np.abs(measured - force).mean()) if n else math.nan,
    }


def write_h5(path: Path, arrays: dict[str, np.ndarray], attrs: dict[str, Any]) -> None:
    """Write a set in the suite's HDF5 layout (:mod:`canny_twin.data.force_format`): the
    suite and the hand presses (:mod:`canny_twin.data.hand_presses`) share it."""
    import h5py

    # Same bytes for the same data: no timestamps, a fixed file format version, no filters.
    with h5py.File(path, "w", libver=("v110", "v110"), track_order=False) as f:
        for key in ("format", "set", "floor", "motion", "seed", "frames", "rate_hz", "episodes"):
            f.attrs[key] = attrs[key]
        for name in FIELDS:
            f.create_dataset(name, data=arrays[name], track_times=False)


def _configuration(spec: ForceSet, floor: Floor) -> dict[str, Any]:
    from canny_twin.robot.sensors import SensorNoise
    from canny_twin.scenes import force_stick as fs

    return {
        "set": spec.name,
        "floor": dataclasses.asdict(floor),
        "motion": spec.motion,
        "frames": spec.frames,
        "press": dataclasses.asdict(spec.press),
        "noise": dataclasses.asdict(SensorNoise()),
        "stick": {
            "tip_radius": fs.TIP_RADIUS,
            "mass": fs.STICK_MASS,
            "hand_stiffness": fs.HAND_STIFFNESS,
            "hand_damping": fs.HAND_DAMPING,
            "friction": fs.TIP_FRICTION,
            "solref": list(fs.TIP_SOLREF),
            "max_force": fs.MAX_PUSH_FORCE,
        },
        "teleop": {"max_lin_vel": C.TELEOP_MAX_LIN_VEL, "max_ang_vel": C.TELEOP_MAX_ANG_VEL},
        "episode_frames": list(EPISODE_FRAMES),
        "rate_hz": RATE_HZ,
        "thesis_table_3_1": spec.thesis,
    }


def _is_complete(path: Path, spec: ForceSet, floor: Floor, seed: int) -> bool:
    """Whether ``path`` and its manifest exist, describe this set and verify."""
    mpath = manifest_path(path)
    if not (path.is_file() and mpath.is_file()):
        return False
    try:
        manifest = json.loads(mpath.read_text())
    except (OSError, ValueError):
        return False
    expected = json.loads(json.dumps(_configuration(spec, floor)))
    return (
        not stale_versions(manifest.get("versions"))  # made with these mujoco and numpy
        and manifest.get("format") == FORMAT
        and manifest.get("seed") == seed
        and manifest.get("config") == expected
        and manifest.get("bytes") == path.stat().st_size
        and manifest.get("sha256") == sha256(path)
    )


def _generate(
    spec: ForceSet, floor: Floor, out_dir: Path, seed: int, report: Callable[[int], None] | None
) -> dict[str, Any]:
    """Generate one set atomically; returns its manifest."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{spec.name}.h5"
    mpath = manifest_path(path)
    mpath.unlink(missing_ok=True)  # no stale manifest may vouch for a new file
    start = time.perf_counter()
    arrays, facts = _record(spec, floor, seed, report)
    attrs = {
        "format": FORMAT,
        "set": spec.name,
        "floor": floor.name,
        "motion": spec.motion,
        "seed": seed,
        "frames": spec.frames,
        "rate_hz": RATE_HZ,
        "episodes": facts["episodes"],
    }
    own = {"seed": seed, "frames": spec.frames, **facts, "config": _configuration(spec, floor)}
    return write_set(path, arrays, attrs, own, start)


def write_set(path: Path, arrays: dict[str, np.ndarray], attrs: dict[str, Any],
              manifest: dict[str, Any], start: float) -> dict[str, Any]:  # fmt: skip
    """Write a set's HDF5 (:func:`write_h5`, atomically), then its manifest: ``manifest``'s
    own keys beside the format, file, checksum, size, statistics, versions and the time since
    ``start`` (``time.perf_counter()``). The manifest goes last: the set is complete from
    there on. The suite and the hand presses (:mod:`canny_twin.data.hand_presses`) share it;
    returns the manifest."""
    with atomic_path(path) as tmp:
        write_h5(tmp, arrays, attrs)
    full = {
        "format": FORMAT,
        "file": path.name,
        "sha256": sha256(path),
        "bytes": path.stat().st_size,
        **manifest,
        "statistics": statistics(arrays),
        "versions": versions(),
        "generation_s": round(time.perf_counter() - start, 3),
    }
    write_json(manifest_path(path), full)
    return full


def generate(
    set_name: str,
    *,
    out_dir: str | os.PathLike,
    seed: int,
    frames: int | None = None,
    floor: str | Floor | None = None,
    motion: bool | None = None,
    press: PressConfig | None = None,
    progress: bool = True,
) -> Path:
    """Generate one set (a name of :data:`SUITE`, or a custom name with floor and motion) into
    ``<out_dir>/<set_name>.h5`` with its manifest; returns the path of the ``.h5``.

    ``seed`` is the set's own seed (:func:`set_seed` derives it from a suite seed); ``frames``,
    ``floor``, ``motion`` and ``press`` override the set's defaults. Always regenerates (the
    suite skips complete sets).
    """
    spec, floor_obj = _resolve(set_name, frames, floor, motion, press)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=spec.frames, desc=spec.name, unit="frame", unit_scale=True)
    try:
        with folder_lock(out_dir):
            _generate(spec, floor_obj, Path(out_dir), int(seed), bar.update if bar else None)
    finally:
        if bar is not None:
            bar.close()
    return Path(out_dir) / f"{spec.name}.h5"


_QUEUE: Any = None


def _init_worker(q: Any) -> None:
    global _QUEUE
    _QUEUE = q


def _worker(job: tuple[str, int, int, str]) -> tuple[str, dict[str, Any]]:
    name, frames, seed, out_dir = job
    spec, floor = _resolve(name, frames, None, None, None)
    report = (lambda k: _QUEUE.put(k)) if _QUEUE is not None else None
    return name, _generate(spec, floor, Path(out_dir), seed, report)


class _BarQueue:
    """A queue look-alike that updates the progress bar directly (one process, no pool)."""

    def __init__(self, bar: Any) -> None:
        self.put = bar.update if bar is not None else (lambda k: None)


def _run_jobs(jobs: list, backend: Backend, bar: Any) -> Iterator[tuple[str, dict[str, Any]]]:
    """(name, manifest) of every job as it finishes. Frames reach the bar as they are recorded
    (through a queue from local workers), on Ray when a whole set is done."""
    frames = {job[0]: job[1] for job in jobs}
    pool = backend.kind == "local" and backend.workers > 1 and len(jobs) > 1
    if not pool:
        for _, (name, manifest) in run_shards(
            _worker, jobs, backend, initializer=_init_worker, initargs=(_BarQueue(bar),),
            output=(3, True),
        ):  # fmt: skip
            if backend.kind == "ray" and bar is not None:
                bar.update(frames[name])
            yield name, manifest
        return
    q = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else None).Queue()
    stop = threading.Event()

    def drain() -> None:
        while not stop.is_set():
            try:
                done = q.get(timeout=0.1)
            except queue.Empty:
                continue
            if bar is not None:
                bar.update(done)

    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    try:
        for _, result in run_shards(
            _worker, jobs, backend, initializer=_init_worker, initargs=(q,)
        ):
            yield result
    finally:
        stop.set()
        reader.join()


def generate_suite(
    out_dir: str | os.PathLike,
    seed: int = 0,
    scale: float = 1.0,
    workers: int = 2,
    *,
    sets: Sequence[str] | None = None,
    progress: bool = True,
    backend: Backend | None = None,
) -> dict[str, dict[str, Any]]:
    """Generate the sets of Table 3.1 (all, or ``sets``) at ``scale`` times the thesis' sizes,
    in ``workers`` processes or on ``backend`` (a :class:`~canny_twin.backends.Backend`, e.g.
    Ray: the same bytes); sets whose file and manifest exist and verify are skipped. Returns the
    manifests by set name (``"skipped": True`` for the ones already complete)."""
    backend = Backend(workers=workers) if backend is None else backend
    if not (math.isfinite(scale) and scale > 0.0):
        raise ValueError(f"scale must be positive, got {scale}")
    names = list(SUITE) if sets is None else list(sets)
    unknown = [n for n in names if n not in SUITE]
    if unknown:
        raise ValueError(f"unknown sets {unknown}; sets are {list(SUITE)}")
    out = Path(out_dir)
    # one writer per folder (stale temporaries removed); SIGTERM/SIGHUP stop the pool too
    with folder_lock(out), stop_on_signals():
        results: dict[str, dict[str, Any]] = {}
        jobs = []
        for name in names:
            frames = max(1, round(SUITE[name].frames * scale))
            spec, floor = _resolve(name, frames, None, None, None)
            s = set_seed(seed, name)
            path = out / f"{name}.h5"
            if _is_complete(path, spec, floor, s):
                results[name] = {**json.loads(manifest_path(path).read_text()), "skipped": True}
            else:
                jobs.append((name, frames, s, str(out)))
        # longest first (an uneven floor costs more per frame): the two workers finish together
        jobs.sort(key=lambda j: -j[1] * COST.get(SUITE[j[0]].floor, 1.0))
        total = sum(j[1] for j in jobs)
        bar = None
        if progress and jobs:
            from tqdm import tqdm

            bar = tqdm(total=total, desc="force suite", unit="frame", unit_scale=True)
        try:
            for name, manifest in _run_jobs(jobs, backend, bar):
                results[name] = manifest
        finally:
            if bar is not None:
                bar.close()
        return {name: results[name] for name in names}


# --- command line --------------------------------------------------------------------------------
def main(argv: Sequence[str] | None = None) -> int:
    """``canny-twin generate force``: the suite of Table 3.1 (or some sets of it)."""
    parser = argparse.ArgumentParser(
        prog="canny-twin generate force",
        description="Generate the force datasets of thesis Table 3.1 (HDF5 + JSON manifest).",
    )
    add_dataset_arguments(parser, "data/force", "suite seed (each set derives its own)")
    parser.add_argument(
        "--scale", type=positive_float, default=1.0, help="fraction of the thesis' sizes (> 0)"
    )
    parser.add_argument(
        "--sets",
        type=name_list(SUITE),
        default="all",
        help=f"comma-separated set names, or 'all' (default); sets: {', '.join(SUITE)}",
    )
    add_backend_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    backend = backend_from_args(parser, args)
    make_folder(args.out)
    sets = args.sets
    start = time.perf_counter()
    try:
        manifests = generate_suite(
            args.out,
            seed=args.seed,
            scale=args.scale,
            workers=args.workers,
            backend=backend,
            sets=sets,
            progress=not args.quiet,
        )
    except ValueError as err:
        parser.error(str(err))
    except FolderLocked as err:
        print(f"canny-twin generate force: {err}", file=sys.stderr)
        return 1
    elapsed = time.perf_counter() - start
    print(
        f"{'set':20s} {'frames':>7s} {'impact':>7s} {'seqs':>5s} {'mean|F|':>8s} "
        f"{'|v|':>5s} {'|w|':>5s} {'e_F raw':>8s}  (thesis impact / mean|F|)"
    )
    for name, m in manifests.items():
        s, t = m["statistics"], SUITE[name].thesis
        note = " (skipped: complete)" if m.get("skipped") else ""
        print(
            f"{name:20s} {s['frames']:7d} {s['impact_share']:7.3f} {s['impact_sequences']:5d} "
            f"{s['mean_force']:8.2f} {s['mean_v']:5.2f} {s['mean_omega']:5.2f} "
            f"{s['e_F_unfiltered']:8.2f}  ({t['impact_share']:.3f} / {t['mean_force']:.2f})"
            f"{note}"
        )
    print(f"wrote {args.out} in {elapsed:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
