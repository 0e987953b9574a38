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
