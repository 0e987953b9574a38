"""The collision replay (canny_twin.replay.collision): room, laser rays, events and map layers."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from canny_twin.replay.collision import write_collision_replay
from canny_twin.replay.recorder import read_entity_paths
from canny_twin.scenes.mapping import ground_truth_map, occupancy_map, room_grid
from canny_twin.scenes.rooms import table_room


def test_replay_holds_rays_events_and_map_layers(tmp_path: Path) -> None:
    room = table_room()
    grid = room_grid(room)
    occ = occupancy_map(room, grid, n_poses=8)
    gt = ground_truth_map(room, grid)
    predicted = np.where(gt == 1, 0.9, 0.1).astype(np.float32)
    path = write_collision_replay(
        tmp_path / "room.rrd",
        room=room,
        occupancy=occ,
        ground_truth=gt,
        predicted=predicted,
        runs=2,
        max_run=3.0,
        laser_every=10,
    )
    assert path.is_file() and not path.with_suffix(".rrd.tmp").exists()
    entities = read_entity_paths(path)
    for name in (
        "world/laser/rays",
        "world/events/free",
        "world/maps/occupancy",
        "world/maps/ground_truth",
        "world/maps/predicted",
        "world/points/robot_trail",
    ):
        assert name in entities, name
    assert any(e.startswith("world/room_") or "/room_" in e for e in entities)  # furniture
