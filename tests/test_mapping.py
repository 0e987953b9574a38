"""Occupancy and ground-truth collision maps (canny_twin.scenes.mapping, thesis Sec. 4.4.1)."""

from __future__ import annotations

import numpy as np
import pytest

from canny_twin.robot.grid_map import FREE, OCCUPIED, UNKNOWN, Grid, extract_patches, validate_map
from canny_twin.scenes.mapping import (
    count_rays,
    ground_truth_map,
    occupancy_map,
    room_grid,
    ternary_map,
)
from canny_twin.scenes.rooms import small_room, table_room


def test_same_room_same_map_bytes() -> None:
    room = small_room(3)
    assert occupancy_map(room, n_poses=20).tobytes() == occupancy_map(room, n_poses=20).tobytes()


def test_counting_model_on_a_hand_made_scene() -> None:
    """Two beams east from (0.025, 0.025) on a 1 x 10 grid: one ends in cell 5, one runs out.

    Cells 0-4 are passed twice (misses), cell 5 once passed and once hit (p = 0.5 > 0.25:
    occupied), cells 6-9 passed once by the max-range beam, nothing beyond its end."""
    grid = Grid(0.0, 0.0, 0.05, 1, 12)
    origins = np.array([[0.025, 0.025]])
    hits, misses = count_rays(
        grid, origins, np.zeros((1, 2)), np.array([[0.27, 0.5]]), max_range=0.5
    )
    assert hits[0].tolist() == [0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0]
    assert misses[0].tolist() == [2, 2, 2, 2, 2, 1, 1, 1, 1, 1, 0, 0]
    occ = ternary_map(hits, misses)
    assert occ[0, 5] == OCCUPIED and occ[0, 4] == FREE and occ[0, 11] == UNKNOWN


def test_table_top_absent_from_occupancy_present_in_ground_truth() -> None:
    room = table_room()
    grid = room_grid(room)
    occ, gt = occupancy_map(room, grid, n_poses=40), ground_truth_map(room, grid)
    # a cell under the edge of the 1.2 x 0.8 m top at (1.5, 1.5), between two legs
    r, c = grid.to_cell(np.array([1.5, 1.5 + 0.39]))
    assert gt[r, c] == 1
    assert occ[r, c] == FREE
    # the top's interior is no border: unlabelled; a leg is seen by the laser
    r, c = grid.to_cell(np.array([1.5, 1.5]))
    assert gt[r, c] == -1
    r, c = grid.to_cell(np.array([1.5 - 0.55, 1.5 - 0.35]))
    assert occ[r - 1 : r + 2, c - 1 : c + 2].max() == OCCUPIED


def test_ground_truth_labels_borders_free_and_unlabelled() -> None:
    room = table_room()
    gt = ground_truth_map(room)
    assert set(np.unique(gt).tolist()) == {-1, 0, 1}
    assert gt[0, 0] == -1  # outside the walls


def test_occupancy_baseline_sees_about_half_the_collision_border() -> None:
    """Thesis Table 4.1: occupancy alone has high precision and recall near 53 %."""
    room = small_room(0)
    grid = room_grid(room)
    occ, gt = occupancy_map(room, grid, n_poses=60), ground_truth_map(room, grid)
    lab = gt >= 0
    tp = ((occ == OCCUPIED) & (gt == 1)).sum()
    assert tp / ((occ == OCCUPIED) & lab).sum() > 0.75
    assert 0.2 < tp / (gt == 1).sum() < 0.95


def test_patch_at_heading_zero_is_the_map_window() -> None:
    grid = Grid(0.0, 0.0, 0.05, 20, 20)
    occ = np.arange(400, dtype=np.float32).reshape(20, 20) / 400
    pose = np.array([[grid.x0 + 10.5 * 0.05, grid.y0 + 8.5 * 0.05, 0.0]])
    patch = extract_patches(occ, grid, pose, 8)[0]
    np.testing.assert_array_equal(patch, occ[4:12, 6:14])
    turned = extract_patches(occ, grid, pose * [1, 1, 0] + [0, 0, np.pi / 2], 8)[0]
    assert turned[4, 5] == occ[9, 10]  # one cell forward is one cell north
    assert extract_patches(occ, grid, np.array([[-5.0, -5.0, 0.0]]), 4).max() == UNKNOWN


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((4, 4), dtype=np.int64),
        np.zeros((2, 3, 4), np.float32),
        np.full((3, 3), 2.0),
        [[0.0]],
    ],
)
def test_bad_maps_raise(bad: object) -> None:
    with pytest.raises(ValueError, match="occupancy map"):
        validate_map(bad)
