"""How the collision benchmark turns a dataset into training patches (``patch_source``)."""

from __future__ import annotations

import numpy as np
import pytest

from canny_twin.data.collision_data import CollisionDataset
from canny_twin.learners import collision_fcn as fcn
from canny_twin.robot.grid_map import Grid, extract_patches
from canny_twin.studies import collision_maps


def _dataset() -> CollisionDataset:
    """One 40x40 room, a wall along its east side, a positive facing it and two free points."""
    occ = np.zeros((40, 40), np.float32)
    occ[:, 30:] = 1.0
    grid = Grid(0.0, 0.0, 0.05, 40, 40)
    gt = np.where(occ == 1.0, 1, 0).astype(np.int8)
    poses = np.array([[1.5, 1.0, 0.0], [1.0, 1.0, 0.0], [0.8, 1.2, 0.0]], np.float32)
    examples = {
        "room": np.zeros(3, np.int16),
        "pose": poses,
        "label": np.array([1, 0, 0], np.uint8),
        "kind": np.array([2, 0, 1], np.uint8),
        "run": np.zeros(3, np.int32),
        "gt_contact": np.array([1, 0, 0], np.uint8),
    }
    return CollisionDataset(examples, {0: occ}, {0: gt}, {0: grid}, {})


def test_robot_headings_cut_the_stored_poses() -> None:
    data = _dataset()
    patches_of, count = collision_maps.patch_source(data, np.arange(3), 20)
    patches, labels = patches_of(np.arange(3))
    assert count == 3 and labels.tolist() == [1, 0, 0]
    want = extract_patches(data.occupancy[0], data.grids[0], data.examples["pose"], 20)
    assert np.array_equal(patches, want)


def test_random_free_headings_turn_only_the_free_patches() -> None:
    """With ``free_heading="random"`` a free example is cut at a new heading each draw (the
    wall it sees moves about the patch), a positive keeps the heading it was recorded with,
    and the same seed draws the same headings."""
    data = _dataset()
    fixed = extract_patches(data.occupancy[0], data.grids[0], data.examples["pose"], 20)
    patches_of, _ = collision_maps.patch_source(
        data, np.arange(3), 20, free_heading="random", seed=3
    )
    draws = [patches_of(np.arange(3))[0] for _ in range(4)]
    assert all(np.array_equal(d[0], fixed[0]) for d in draws)  # the positive
    assert not all(np.array_equal(d[1], draws[0][1]) for d in draws[1:])
    again, _ = collision_maps.patch_source(data, np.arange(3), 20, free_heading="random", seed=3)
    assert np.array_equal(again(np.arange(3))[0], draws[0])
    assert np.array_equal(data.examples["pose"][:, 2], np.zeros(3))  # the dataset is untouched


def test_bad_free_heading_raises() -> None:
    with pytest.raises(ValueError, match="free_heading"):
        fcn.TrainConfig(free_heading="north")
    with pytest.raises(ValueError, match="free_heading"):
        collision_maps.patch_source(_dataset(), np.arange(3), 20, free_heading="north")
