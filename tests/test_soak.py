"""The soak test's bookkeeping on a short shard, and (slow) a longer soak of every env."""

from __future__ import annotations

import pytest

from canny_twin.studies import soak


def test_a_short_shard_counts_its_steps_and_episodes() -> None:
    part = soak.run_shard("CannyCollision-v0", "sign_flip", 400, seed=7)
    assert part["steps"] == 400
    assert part["crashes"] == 0 and part["nonfinite"] == 0 and part["mujoco_warnings"] == 0
    # the sign-flip drive runs into the room's furniture (a perceived collision, with contact)
    # or tips over long before the 750-step limit: every episode but the shard's last ends so
    # (which of the two ends which episode moves with the physics' last bits: mujoco 4.0.1 tips
    # once in these five, 4.1.0 not at all)
    assert part["episodes"] >= 2
    assert part["perceived"] + part["tipped"] >= part["episodes"] - 1
    # most perceived collisions touched something: all of 4.0.1's four, four of 4.1.0's five
    # (of the raw reading's in the sign-flip soak, 98.6 % touched nothing: results/soak.json)
    assert 2 * part["perceived_free"] < part["perceived"], "the TDNN perceives collisions"


def test_shards_split_the_steps_evenly_over_envs_and_policies() -> None:
    jobs = soak.shards(["A", "B"], ["p", "q", "r"], 1000, 100)
    per = {}
    for env_id, policy, steps, _ in jobs:
        per[(env_id, policy)] = per.get((env_id, policy), 0) + steps
    assert set(per.values()) == {167} and len({seed for *_, seed in jobs}) == len(jobs)


def test_the_summary_marks_what_failed() -> None:
    part = {"env": "CannyCollision-v0", "policy": "huge", "steps": 10, "episodes": 2,
            "crashes": 1, "errors": ["ValueError: x"], "nonfinite": 0, "mujoco_warnings": 0,
            "tipped": 1, "perceived": 2, "perceived_free": 1}  # fmt: skip
    res = soak.summarise([part], ["huge"])
    assert res["soak.tipped_pct.huge"] == 50.0 and res["false_collision_pct.huge"] == 50.0
    met = soak.targets(res)
    assert not met["no_crashes"] and not met["steps_ge_1e6"] and met["no_nonfinite"]


@pytest.mark.slow
def test_every_env_soaks_four_thousand_steps_per_policy_cleanly() -> None:
    from canny_twin.envs import REGISTRATIONS

    parts = [
        soak.run_shard(reg.id, policy, 4000, seed=i)
        for i, reg in enumerate(REGISTRATIONS)
        for policy in soak.SOAK_POLICIES
    ]
    res = soak.summarise(parts, soak.SOAK_POLICIES)
    assert res["soak.steps"] == 4000 * len(parts)
    assert res["soak.crashes"] == 0, res["errors"]
    assert res["soak.nonfinite"] == 0 and res["soak.mujoco_warnings"] == 0
