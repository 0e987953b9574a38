"""The rerun replay of a simulated participant: the hallway, the push and the learned layers."""

from __future__ import annotations

import numpy as np

from canny_twin.learners import grid_mdp
from canny_twin.learners import maxent_irl as mi
from canny_twin.replay.push import write_push_replay
from canny_twin.replay.recorder import read_entity_paths
from canny_twin.scenes import hallway
from canny_twin.scenes.people import Participant
from canny_twin.studies import interaction as social

PERSON = Participant("t", 0.8, 1, 0.03, 25.0, 0.66)


def _result() -> social.ParticipantResult:
    """A participant result without the (slow) cycles: straight demos, the published start."""
    lay = hallway.layout()
    free = hallway.hallway_grid(lay)
    theta = np.array(mi.PUBLISHED_INIT)
    sol = mi.solve_policy(theta=theta, free=free, start=lay.start_cell, goal=lay.goal_cell,
                          people=np.array(lay.people_cells))  # fmt: skip
    rng = np.random.default_rng(0)
    samples = [grid_mdp.sample_path(policy=sol.policy, start=lay.start_cell,
                                    goal=lay.goal_cell, rng=rng) for _ in range(3)]  # fmt: skip
    straight = np.array(
        [(i, lay.start_cell[1]) for i in range(lay.start_cell[0], lay.goal_cell[0] - 1, -1)]
    )
    return social.ParticipantResult(
        participant=PERSON,
        demos1=samples[:2],
        demos2=samples[1:],
        theta1=None,  # the replay then drives learned_paths[0]: straight at the person
        theta2=theta,
        learned_paths=[straight, *samples],
        learned_mode=social.most_likely_path(sol.policy, start=lay.start_cell, goal=lay.goal_cell),
        preferred_xy=np.stack([lay.start_xy, lay.goal_xy]),
    )


def test_replay_has_robot_person_push_paths_and_map_layers(tmp_path) -> None:
    out = write_push_replay(tmp_path / "push.rrd", result=_result(), max_time=10.0)
    assert out.exists() and out.stat().st_size > 10_000
    entities = read_entity_paths(out)
    for entity in (
        "world/base",
        "world/person0",
        "world/arrows/push",
        "world/points/robot_trail",
        "world/paths/demos/cycle1_0",
        "world/paths/demos/cycle2_1",
        "world/paths/learned",
        "world/paths/learned_mode",
        "world/paths/preferred",
        "world/map/reward",
        "world/map/policy",
        "plots/force/x",
    ):
        assert entity in entities, entity
