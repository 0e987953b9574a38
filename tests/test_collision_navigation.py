"""The collision benchmark's navigation check (Fig. 4.1): A* and the path follower count
ground-truth contacts, not F/T threshold crossings."""

from __future__ import annotations

import math

import numpy as np

from canny_twin.scenes.rooms import table_room
from canny_twin.studies import collision_maps


def test_astar_goes_around_an_obstacle() -> None:
    blocked = np.zeros((10, 10), bool)
    blocked[2:8, 5] = True
    path = collision_maps.astar(blocked, (5, 2), (5, 8))
    assert path[0] == (5, 2) and path[-1] == (5, 8)
    assert not any(blocked[p] for p in path)
    assert collision_maps.astar(blocked, (5, 5), (5, 8)) is None  # the start is blocked


def test_follower_reaches_a_clear_goal_and_stops_at_a_wall() -> None:
    twin = table_room().make_twin(seed=0)
    clear = np.column_stack([np.linspace(0.6, 2.4, 40), np.full(40, 0.55)])  # below the table
    twin.reset(pose=(0.6, 0.55, 0.0))
    assert collision_maps.follow(twin, clear) == (False, True)
    into_wall = np.column_stack([np.full(40, 1.5), np.linspace(0.55, -0.5, 40)])
    twin.reset(pose=(1.5, 0.55, -math.pi / 2))
    collided, reached = collision_maps.follow(twin, into_wall)
    assert collided and not reached
    assert twin.base_pose()[1] < 0.55 - 0.2  # it drove to the wall before the contact ended it


def test_map_targets_judge_the_figures_a_run_holds():
    from canny_twin.studies.collision_maps import map_targets

    res = {"ap.occupancy": 0.577, "ap.dilated_fcn": 0.753, "recall.dilated_fcn": 0.895}
    assert map_targets(res) == {
        "ap_dilated_ge_occupancy_plus_10": True,
        "recall_dilated_ge_0.8": True,
    }
    res |= {"nav_collisions_per_100.learned": 30.0, "nav_collisions_per_100.occupancy": 40.0}
    res |= {"segment_100_s": 0.4, "ap.dilated_fcn": 0.6}
    met = map_targets(res)
    assert met["ap_dilated_ge_occupancy_plus_10"] is False
    assert met["nav_learned_half_the_collisions"] is False  # 30 > 0.5 * 40
    assert met["segment_100_le_0.31_s"] is False
    res["nav_collisions_per_100.occupancy"] = 0.0  # nothing to halve: not judged
    assert map_targets(res)["nav_learned_half_the_collisions"] is None
