"""Procedural rooms (canny_twin.scenes.rooms): reproducible, split as the thesis, furnished."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from canny_twin.robot import constants as C
from canny_twin.scenes.rooms import CATEGORIES, N_ROOMS, generate_room, split_seeds, table_room


def test_same_seed_gives_the_same_room() -> None:
    assert generate_room(7) == generate_room(7)
    assert generate_room(7) != generate_room(8)


def test_split_is_34_train_9_val_9_test_disjoint() -> None:
    splits = [split_seeds(s) for s in ("train", "val", "test")]
    assert [len(s) for s in splits] == [34, 9, 9]
    assert sorted(sum(splits, [])) == list(range(N_ROOMS))


def test_five_categories_and_sizes_4_to_7_m() -> None:
    rooms = [generate_room(s) for s in range(10)]
    assert {r.category for r in rooms} == set(CATEGORIES)
    assert all(4.0 <= r.width <= 7.0 and 4.0 <= r.depth <= 7.0 for r in rooms)


def test_rooms_hold_parts_the_laser_cannot_see() -> None:
    """Every category has furniture parts in the shell's band but above the scan plane."""
    for seed in range(5):
        hidden = [
            p
            for p in generate_room(seed).parts
            if p.overlaps(C.SHELL_BOTTOM, C.SHELL_TOP) and not p.crosses(C.LASER_HEIGHT)
        ]
        assert hidden, f"room {seed} has nothing hidden from the laser"


def test_room_compiles_with_static_colliding_geoms() -> None:
    room = table_room()
    model = room.build_model()
    names = [model.geom(i).name for i in range(model.ngeom)]
    ids = [i for i, n in enumerate(names) if n.startswith("room_")]
    assert len(ids) == len(room.parts)
    assert all(model.geom_bodyid[i] == 0 and model.geom_contype[i] == 1 for i in ids)
    assert all(model.geom_group[i] == 0 for i in ids)
    assert isinstance(model, mujoco.MjModel)


def test_make_twin_rests_unloaded_in_a_room() -> None:
    """The twin settles outside the walls' reach, so its tare is the shell's weight alone."""
    twin = table_room().make_twin()
    fz = -twin.ft_raw()[2]
    assert fz == pytest.approx(C.SHELL_MASS * C.GRAVITY, rel=0.02)
    assert np.isfinite(twin.ft_bias).all()


def test_bad_seed_and_category_raise() -> None:
    with pytest.raises(ValueError, match="seed"):
        generate_room(-1)
    with pytest.raises(ValueError, match="category"):
        generate_room(0, category="garage")


def test_a_collision_is_perceived_strictly_above_the_threshold():
    from canny_twin.scenes.rooms import FORCE_THRESHOLD, perceives_collision

    assert FORCE_THRESHOLD == 50.0
    assert not perceives_collision([30.0, 40.0, 0.0, 9.0, 9.0, 9.0])  # |F| = 50 N, torques ignored
    assert perceives_collision([30.0, 40.0, 0.5, 0.0, 0.0, 0.0])
    assert perceives_collision([0.0, 0.0, -21.0], threshold=20.0)
