"""The rerun replay of the reaction policy in the hallway (issue 17 item 5)."""

from __future__ import annotations

import pytest

from canny_twin.replay.reaction import write_reaction_replay
from canny_twin.replay.recorder import read_entity_paths, read_time_points


def test_reaction_replay_shows_the_classes_and_the_estimate_at_its_impact_point(tmp_path) -> None:
    # participant 0 from seed 0 presses the robot as it comes close: the replay holds the
    # estimate's arrow, the hand's, the classified events and their perceived points
    path = tmp_path / "reaction.rrd"
    summary = write_reaction_replay(path, participant=0, seed=0, max_steps=500)
    assert path.exists() and not path.with_suffix(".rrd.tmp").exists()
    assert summary.steps == 500 and summary.events  # the hand pressed within 10 s
    assert {kind for _, kind, _ in summary.events} <= {"push", "lean", "nothing", "collision"}
    assert any(kind == "push" for _, kind, _ in summary.events)
    entities = read_entity_paths(path)
    wanted = ("world/arrows/tdnn", "world/arrows/hand", "world/points/events", "events",
              "plots/force/tdnn", "plots/force/hand", "plots/p_push", "plots/mode")  # fmt: skip
    for entity in wanted:
        assert entity in entities, entity
    steps = read_time_points(path, "step", entity="events")
    assert [int(s) for s in steps] == [k for k, _, _ in summary.events]
    with pytest.raises(ValueError, match="max_steps"):
        write_reaction_replay(tmp_path / "x.rrd", max_steps=0)
