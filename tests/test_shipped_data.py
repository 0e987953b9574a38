"""The data each shipped model learned from is what today's generators make: the checksum a
model's manifest records is the one a fresh generation on the lock's versions writes (same seed,
same bytes). Slow (minutes each, the collision datasets about 12): ``pytest -m slow
tests/test_shipped_data.py``. A failure means a generator's output changed without its
GENERATOR version (and the model's retraining)."""

from __future__ import annotations

import pytest

from canny_twin.backends import Backend
from canny_twin.model_store import manifest
from canny_twin.provenance import sha256

pytestmark = pytest.mark.slow


def test_the_force_suite_is_the_one_chapter_3_and_the_perception_learned_from(tmp_path) -> None:
    # about 15 s on two cores
    from canny_twin.data.force_data import generate_suite
    from canny_twin.studies.force_filters import PERCEPTION

    generate_suite(tmp_path, seed=0, sets=["vinyl_motion_train"], progress=False)
    made = sha256(tmp_path / "vinyl_motion_train.h5")
    assert made == manifest("force_tdnn")["data"]["sha256"]
    assert made == manifest(PERCEPTION)["data"]["suite"]["sha256"]


def test_the_hand_presses_are_the_ones_the_perception_learned_from(tmp_path) -> None:
    # about 50 s on one core; an extra lean in the recorder's push following (f839017 up to
    # hand_presses.GENERATOR 2) made a different set unnoticed
    from canny_twin.data import hand_presses
    from canny_twin.studies.force_filters import PERCEPTION

    hand_presses.generate(tmp_path, "hands_train", seed=0, backend=Backend(workers=2))
    made = sha256(tmp_path / "hands_train.h5")
    assert made == manifest(PERCEPTION)["data"]["hands"]["sha256"]


def test_the_contact_events_are_the_ones_the_contact_type_net_learned_from(tmp_path) -> None:
    # about 150 s on two cores
    from canny_twin.data import contact_types

    path = contact_types.generate(tmp_path, seed=0, backend=Backend(workers=2), log=lambda s: None)
    assert sha256(path) == manifest("contact_type_net")["data"]["sha256"]


@pytest.mark.parametrize(
    ("model", "near_miss"),
    [("collision_dilated_fcn_thesis", None), ("collision_dilated_fcn_twin", (0.05, 0.10))],
    ids=["thesis_examples", "twin_examples"],
)
def test_the_collision_datasets_are_the_ones_the_fcns_learned_from(
    tmp_path, model: str, near_miss: tuple[float, float] | None
) -> None:
    # about 12 minutes each on two cores alone (both: 1,769 s beside other work), the 200,000
    # examples of benchmarks/collision_full_dilated.py; each recipe's LeNet learned from the
    # same file
    from canny_twin.studies import collision_full, collision_maps

    lenet = model.replace("dilated_fcn", "lenet")
    _, made, _, _ = collision_maps.dataset(
        tmp_path, collision_full.EXAMPLES, 0, near_miss=near_miss, backend=Backend(workers=2)
    )
    assert made["sha256"] == manifest(model)["data"]["sha256"]
    assert made["sha256"] == manifest(lenet)["data"]["sha256"]
