"""Collisions perceived without contact, per motion type: the raw reading against chapter 3's
filters (issue 14 item 6), and how often each motion type tips the robot.

    python benchmarks/false_alarms.py [--episodes 24] [--seconds 10] [--rooms 3]

Every motion type of :mod:`canny_twin.envs.drive_policies` drives ``CannyCollision-v0`` in the
test rooms from random free poses for ``--seconds`` (or until the robot tips). The F/T and IMU
readings and the ground-truth contact are logged at 50 Hz with the perception threshold out of
the way; each estimator then runs causally over every log (``filter_sequence`` from the episode's
start, which is what the env's ``perception`` does step by step; a test checks the two agree),
and its perceived collision is the first sample whose force magnitude exceeds the env's
threshold (50 N). Estimators: ``raw`` the tared reading, the shipped ``lowpass``, ``kalman`` and
``nn`` (the TDNN) filters of the full chapter 3 run, and ``perception``: the environments' own
TDNN (``force_tdnn_hands``, trained on the suite and the hallway's hands; the env's default).

Per policy and estimator (``results/false_alarms.json``):

- ``false_collision_pct``: perceived collisions with no contact in the episode up to them, per
  100 perceived collisions (the issue's "720 of 729");
- ``false_alarms_per_h``: those false alarms per hour of contact-free driving (the time up to
  the first contact, perception or the episode's end);
- ``missed_pct``: episodes with a contact (before any perception) not perceived within
  ``DETECT_WINDOW_S`` of its start, per 100 such episodes; ``delay_s``: mean time from the first
  contact to its perception;
- ``tipped_pct``: episodes in which the robot tipped over (the env terminates them);
  ``tipped_free_pct`` those with no contact before (tipped by its own motion, not by driving on
  into furniture after a collision the estimator did not stop it for: the study does not stop).
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from canny_twin.atomic import write_json
from canny_twin.envs.drive_policies import POLICIES, make_policy
from canny_twin.provenance import REPO, provenance
from canny_twin.robot import constants as C
from canny_twin.scenes.rooms import FORCE_THRESHOLD, split_seeds

RESULTS = REPO / "results"
MOTIONS = tuple(p for p in POLICIES if p != "huge")  # "huge" is the corners clipped: soak only
ESTIMATORS = ("raw", "lowpass", "kalman", "nn", "perception")
FILTERED = "perception"  # what the environments perceive with: the one the targets judge
DETECT_WINDOW_S = 1.0
NEVER = -1
#: The ground-truth contact flag is sampled at the end of each control step, from the last
#: physics substep's contacts, so an impact that begins inside a step shows in that step's F/T
#: reading but may bounce off before the flag is sampled. That was the one forward false alarm
#: every estimator raised at 06a95cd (a diagnostic run that checked every substep of that
#: episode found the touch a step before the crossing and the flag a step after it; the run is
#: not kept as a test). A crossing is therefore that
#: contact's when the flag rises within this many steps after it (tests/test_false_alarms.py).
FLAG_LAG_STEPS = 1


@dataclass
class Log:
    """One episode's 50 Hz log: F/T (n, 6), IMU acc + gyro (n, 6), contact (n,) bool."""

    ft: np.ndarray
    imu: np.ndarray
    contact: np.ndarray
    tipped: bool


def drive(env, policy: str, seed: int, steps: int) -> Log:
    """One episode of ``policy`` in the (unwrapped) collision env with its threshold disabled."""
    env.reset(seed=seed)
    pol = make_policy(policy, env.action_space.high, np.random.default_rng(seed))
    ft, imu, contact = [], [], []
    tipped = False
    for k in range(steps):
        obs, _, terminated, _, info = env.step(pol(k))
        ft.append(obs["ft"])
        imu.append(obs["imu"])
        contact.append(info["contact"])
        if terminated:
            tipped = bool(info["tipped"])
            break
    return Log(np.array(ft), np.array(imu), np.array(contact, dtype=bool), tipped)


def first_crossing(force: np.ndarray, threshold: float = FORCE_THRESHOLD) -> int:
    """Index of the first sample whose |F| (the first three columns) exceeds ``threshold``."""
    above = np.einsum("ij,ij->i", force[:, :3], force[:, :3]) > threshold * threshold
    return int(np.argmax(above)) if above.any() else NEVER


def first_true(flags: np.ndarray) -> int:
    return int(np.argmax(flags)) if flags.any() else NEVER


def episode_outcome(crossing: int, contact: np.ndarray, dt: float = 1.0 / C.CONTROL_HZ) -> dict:
    """What one estimator's perception made of one episode (pure: the rates are sums of these).

    ``false``: perceived with no contact flagged up to :data:`FLAG_LAG_STEPS` after the
    crossing; ``exposure_s``: the contact-free driving time before the first event;
    ``contact``: a contact came first (or with the perception, within the flag's lag);
    ``missed`` / ``delay_s``: of that contact (0 where the flag rose after the crossing)."""
    touch = first_true(contact)
    n = len(contact)
    false = crossing != NEVER and (touch == NEVER or touch > crossing + FLAG_LAG_STEPS)
    events = [i for i in (crossing, touch) if i != NEVER]
    exposure = (min(events) if events else n) * dt
    came_first = touch != NEVER and (crossing == NEVER or crossing >= touch - FLAG_LAG_STEPS)
    window = round(DETECT_WINDOW_S / dt)
    detected = came_first and crossing != NEVER and crossing - touch <= window
    return {
        "perceived": crossing != NEVER,
        "false": bool(false),
        "exposure_s": exposure,
        "contact": bool(came_first),
        "missed": bool(came_first and not detected),
        "delay_s": max(crossing - touch, 0) * dt if detected else None,
    }


def rates(outcomes: list[dict], tipped: list[bool], touched: list[bool]) -> dict:
    """The per-policy figures of one estimator from its episode outcomes, which episodes
    tipped and which had any contact."""
    perceived = sum(o["perceived"] for o in outcomes)
    false = sum(o["false"] for o in outcomes)
    hours = sum(o["exposure_s"] for o in outcomes) / 3600.0
    contacts = sum(o["contact"] for o in outcomes)
    delays = [o["delay_s"] for o in outcomes if o["delay_s"] is not None]
    return {
        "episodes": len(outcomes),
        "perceived": perceived,
        "false": false,
        "false_collision_pct": 100.0 * false / perceived if perceived else 0.0,
        "false_alarms_per_h": false / hours if hours > 0 else 0.0,
        "contact_free_h": hours,
        "contacts": contacts,
        "missed_pct": 100.0 * sum(o["missed"] for o in outcomes) / contacts if contacts else None,
        "delay_s": float(np.mean(delays)) if delays else None,
        "tipped_pct": 100.0 * sum(tipped) / len(tipped) if tipped else 0.0,
        "tipped_free_pct": (
            100.0 * sum(t and not a for t, a in zip(tipped, touched, strict=False)) / len(tipped)
            if tipped
            else 0.0
        ),
    }


def estimators() -> dict:
    """``raw``, the shipped chapter 3 filters and the environments' perception TDNN (checksums
    verified), as :data:`ESTIMATORS` names them."""
    from canny_twin.learners.force_filters import Unfiltered
    from canny_twin.studies.force_filters import perception_tdnn, shipped_filters

    out = {"raw": Unfiltered(), **shipped_filters(), "perception": perception_tdnn()}
    return {name: out[name] for name in ESTIMATORS}


def measure(
    motions=MOTIONS, *, episodes: int = 24, seconds: float = 10.0, rooms: int = 3, seed: int = 0,
    log=print, filters: dict | None = None,
) -> dict:  # fmt: skip
    """Drive every motion type, run every estimator over the logs, return the figures.
    ``filters``: name -> chapter 3 filter (default :func:`estimators`; must hold ``"raw"``)."""
    import gymnasium as gym

    import canny_twin  # noqa: F401  (registers the ids)

    filters = estimators() if filters is None else filters
    room_seeds = split_seeds("test")[:rooms]
    envs = {
        r: gym.make("CannyCollision-v0", room=r, force_threshold=1e9, perception="raw").unwrapped
        for r in room_seeds
    }
    steps = round(seconds * C.CONTROL_HZ)
    res: dict = {"policies": {}}
    for m, motion in enumerate(motions):
        start = time.perf_counter()
        logs = [
            drive(envs[room_seeds[e % rooms]], motion, seed * 1_000_003 + m * 10_007 + e, steps)
            for e in range(episodes)
        ]
        tipped = [lg.tipped for lg in logs]
        touched = [bool(lg.contact.any()) for lg in logs]
        per = {}
        for name, filt in filters.items():
            outcomes = []
            for lg in logs:
                wrench, _ = filt.filter_sequence(lg.ft, lg.imu)
                outcomes.append(episode_outcome(first_crossing(wrench), lg.contact))
            per[name] = rates(outcomes, tipped, touched)
        res["policies"][motion] = per
        took, tip = time.perf_counter() - start, per["raw"]["tipped_pct"]
        log(
            f"{motion:10s} {took:5.1f} s  tipped {tip:5.1f} %  "
            + "  ".join(
                f"{n} false {v['false']}/{v['perceived']} ({v['false_alarms_per_h']:.0f}/h)"
                for n, v in per.items()
            )
        )
    for env in envs.values():
        env.close()
    return res


def targets(res: dict) -> dict:
    """Met (True) or missed: the filtered perception raises fewer false alarms per hour than
    the raw reading for every motion type that raises any, and misses no more of the forward
    drive's collisions (the dataset's runs) than the raw reading plus 5 points."""
    met = {}
    for motion, per in res["policies"].items():
        raw, nn = per["raw"]["false_alarms_per_h"], per[FILTERED]["false_alarms_per_h"]
        if raw > 0:
            met[f"fewer_false_alarms.{motion}"] = nn < raw
    fwd = res["policies"].get("forward")
    if fwd and fwd["raw"]["missed_pct"] is not None and fwd[FILTERED]["missed_pct"] is not None:
        met["forward_missed_within_5_points"] = (
            fwd[FILTERED]["missed_pct"] <= fwd["raw"]["missed_pct"] + 5.0
        )
    return met


def flat(res: dict) -> dict:
    """The closing note's keys: ``false_collision_pct.<policy>.<estimator>`` and the like."""
    out = {}
    for motion, per in res["policies"].items():
        out[f"tipped_pct.{motion}"] = per["raw"]["tipped_pct"]
        out[f"tipped_free_pct.{motion}"] = per["raw"]["tipped_free_pct"]
        for name, v in per.items():
            for key in ("false_collision_pct", "false_alarms_per_h", "missed_pct", "delay_s"):
                out[f"{key}.{motion}.{name}"] = v[key]
    return out


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=24, help="episodes per motion type")
    parser.add_argument("--seconds", type=float, default=10.0, help="length of an episode")
    parser.add_argument("--rooms", type=int, default=3, help="test rooms driven in (of 9)")
    parser.add_argument("--motions", nargs="+", choices=MOTIONS, default=list(MOTIONS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    if args.episodes < 1 or not (0 < args.seconds < math.inf) or not 1 <= args.rooms <= 9:
        parser.error("--episodes >= 1, 0 < --seconds, 1 <= --rooms <= 9")
    start = time.perf_counter()
    res = measure(
        args.motions, episodes=args.episodes, seconds=args.seconds, rooms=args.rooms,
        seed=args.seed,
    )  # fmt: skip
    res.update(
        {
            "episodes": args.episodes,
            "seconds": args.seconds,
            "rooms": args.rooms,
            "seed": args.seed,
            "threshold_n": FORCE_THRESHOLD,
            "wall_s": time.perf_counter() - start,
            "figures": flat(res),
            "targets": targets(res),
            "provenance": provenance(),
        }
    )
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(args.out / "false_alarms.json", res)
    for key, ok in res["targets"].items():
        print(f"  {key}: {'met' if ok else 'MISSED'}")
    print(f"wrote {args.out / 'false_alarms.json'} ({res['wall_s']:.0f} s)")
    return res
