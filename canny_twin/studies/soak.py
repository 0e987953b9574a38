"""Soak test: every environment under violent scripted drivers for a million steps (issue 14).

    python benchmarks/soak.py [--steps 1000000] [--workers 2] [--backend local|ray]

Each registered id runs each soak policy of :mod:`canny_twin.envs.drive_policies` (uniform,
corners, sign-flip, spinning, huge: actions up to 1e6, which the env clips) for an equal share
of ``--steps``, in shards of ``--shard`` steps spread over worker processes; episodes run to their
end (termination or the registration's TimeLimit) and reset from a seed drawn per shard. Counted
(``results/soak.json``):

- ``soak.steps``: env steps taken; ``soak.crashes``: exceptions out of ``reset`` or ``step``
  (each recorded with its message; the shard goes on with a reset);
- ``soak.nonfinite``: steps whose observation or reward holds a NaN or inf;
- ``soak.mujoco_warnings``: MuJoCo's warning counters (``data.warning``: unstable simulation,
  contact buffer full, bad qacc, ...) summed over every episode;
- ``soak.tipped_pct.<policy>``: episodes that ended tipped over, per 100, all envs;
- ``false_collision_pct.<policy>``: CannyCollision-v0's perceived collisions with no contact in
  the episode, per 100 perceived (the raw reading; ``benchmarks/false_alarms.py`` compares it
  with the filtered estimate).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from canny_twin.atomic import write_json
from canny_twin.backends import run_shards
from canny_twin.cli_args import add_backend_arguments, backend_from_args
from canny_twin.provenance import REPO, provenance
from canny_twin.workers import stop_on_signals

RESULTS = REPO / "results"
SOAK_POLICIES = ("uniform", "corners", "sign_flip", "spinning", "huge")
TARGET_STEPS = 1_000_000
MAX_ERRORS_KEPT = 20


def _mujoco_warnings(data) -> int:
    return int(sum(w.number for w in data.warning))


def _finite(obs) -> bool:
    if isinstance(obs, dict):
        return all(bool(np.isfinite(v).all()) for v in obs.values())
    return bool(np.isfinite(obs).all())


def run_shard(env_id: str, policy: str, steps: int, seed: int) -> dict:
    """``steps`` env steps of ``policy`` in ``env_id`` from ``seed``: the shard's counts."""
    import gymnasium as gym

    import canny_twin  # noqa: F401  (registers the ids)
    from canny_twin.envs.drive_policies import make_policy

    rng = np.random.default_rng(seed)
    kwargs = {"room": int(rng.integers(34))} if env_id == "CannyCollision-v0" else {}
    env = gym.make(env_id, **kwargs)
    base = env.unwrapped
    out = {
        "env": env_id, "policy": policy, "steps": 0, "episodes": 0, "crashes": 0, "errors": [],
        "nonfinite": 0, "mujoco_warnings": 0, "tipped": 0, "perceived": 0, "perceived_free": 0,
    }  # fmt: skip
    episode_seed = int(rng.integers(2**31))
    need_reset = True
    touched = False
    pol = None
    k = 0
    while out["steps"] < steps:
        try:
            if need_reset:
                env.reset(seed=episode_seed)
                pol = make_policy(
                    policy, env.action_space.high, np.random.default_rng(episode_seed)
                )
                episode_seed += 1
                need_reset, touched, k = False, False, 0
            obs, reward, terminated, truncated, info = env.step(pol(k))
        except Exception as err:  # the soak counts what escapes, and carries on
            out["crashes"] += 1
            if len(out["errors"]) < MAX_ERRORS_KEPT:
                out["errors"].append(f"{type(err).__name__}: {err}")
            need_reset = True
            out["steps"] += 1
            continue
        out["steps"] += 1
        k += 1
        if not (_finite(obs) and math.isfinite(float(reward))):
            out["nonfinite"] += 1
        touched = touched or bool(info.get("contact", False))
        if terminated or truncated:
            out["episodes"] += 1
            out["mujoco_warnings"] += _mujoco_warnings(base.twin.data)
            out["tipped"] += bool(info["tipped"])
            if info.get("perceived"):
                out["perceived"] += 1
                out["perceived_free"] += not touched
            need_reset = True
    if not need_reset:  # the last, unfinished episode's warnings count too
        out["mujoco_warnings"] += _mujoco_warnings(base.twin.data)
    env.close()
    return out


def _shard(job: tuple[str, str, int, int]) -> dict:
    return run_shard(*job)


def shards(env_ids, policies, total: int, shard: int) -> list[tuple[str, str, int, int]]:
    """(env_id, policy, steps, seed) shards: an equal share of ``total`` per (env, policy)."""
    per = math.ceil(total / (len(env_ids) * len(policies)))
    jobs = []
    for e, env_id in enumerate(env_ids):
        for p, policy in enumerate(policies):
            n = math.ceil(per / shard)
            for s in range(n):
                steps = min(shard, per - s * shard)
                jobs.append((env_id, policy, steps, 1_000_003 * e + 10_007 * p + s))
    return jobs


def summarise(parts: list[dict], policies) -> dict:
    """The figures of the issue from the shards' counts."""
    tot = {k: sum(p[k] for p in parts) for k in ("steps", "episodes", "crashes", "nonfinite",
                                                 "mujoco_warnings")}  # fmt: skip
    res = {f"soak.{k}": v for k, v in tot.items()}
    for policy in policies:
        mine = [p for p in parts if p["policy"] == policy]
        episodes = sum(p["episodes"] for p in mine)
        res[f"soak.tipped_pct.{policy}"] = (
            100.0 * sum(p["tipped"] for p in mine) / episodes if episodes else 0.0
        )
        coll = [p for p in mine if p["env"] == "CannyCollision-v0"]
        perceived = sum(p["perceived"] for p in coll)
        res[f"false_collision_pct.{policy}"] = (
            100.0 * sum(p["perceived_free"] for p in coll) / perceived if perceived else 0.0
        )
    res["errors"] = sorted({e for p in parts for e in p["errors"]})[:MAX_ERRORS_KEPT]
    return res


def targets(res: dict) -> dict:
    return {
        "steps_ge_1e6": res["soak.steps"] >= TARGET_STEPS,
        "no_mujoco_warnings": res["soak.mujoco_warnings"] == 0,
        "no_nonfinite": res["soak.nonfinite"] == 0,
        "no_crashes": res["soak.crashes"] == 0,
    }


def main(argv: list[str] | None = None) -> dict:
    from canny_twin.envs import REGISTRATIONS

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=TARGET_STEPS, help="env steps in all")
    parser.add_argument("--shard", type=int, default=20_000, help="steps per worker task")
    add_backend_arguments(parser)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    if args.steps < 1 or args.shard < 1:
        parser.error("--steps and --shard must be >= 1")
    ids = [reg.id for reg in REGISTRATIONS]
    jobs = shards(ids, SOAK_POLICIES, args.steps, args.shard)
    start = time.perf_counter()
    parts = []
    backend = backend_from_args(parser, args)
    with stop_on_signals():
        for i, (_, part) in enumerate(run_shards(_shard, jobs, backend), 1):
            parts.append(part)
            done = sum(p["steps"] for p in parts)
            rate = done / (time.perf_counter() - start)
            line = f"{i}/{len(jobs)} shards, {done:,} steps, {rate:,.0f} steps/s"
            print("\r" + line, end="", flush=True)
    print()
    res = summarise(parts, SOAK_POLICIES)
    res.update(
        {
            "wall_s": time.perf_counter() - start,
            "steps_per_s": res["soak.steps"] / (time.perf_counter() - start),
            "workers": args.workers,
            "backend": backend.describe(),
            "per_env": {
                env_id: {
                    policy: {
                        k: sum(p[k] for p in parts if p["env"] == env_id and p["policy"] == policy)
                        for k in ("steps", "episodes", "tipped", "perceived", "perceived_free")
                    }
                    for policy in SOAK_POLICIES
                }
                for env_id in ids
            },
            "provenance": provenance(),
        }
    )
    res["targets"] = targets(res)
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(args.out / "soak.json", res)
    for key, value in res.items():
        if key.startswith(("soak.", "false_collision_pct.")):
            print(f"  {key}: {value:g}")
    for key, ok in res["targets"].items():
        print(f"  {key}: {'met' if ok else 'MISSED'}")
    print(f"wrote {args.out / 'soak.json'} ({res['wall_s']:.0f} s)")
    return res
