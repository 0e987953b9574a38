"""The force replay (canny_twin.replay.force): true and estimated arrows, wrench series, LEDs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from canny_twin.learners.force_filters import Unfiltered
from canny_twin.learners.lowpass import FIRLowpass
from canny_twin.replay.force import write_force_replay
from canny_twin.replay.recorder import read_entity_paths, read_time_points


def _filters() -> dict:
    return {"unfiltered": Unfiltered(), "lowpass": FIRLowpass.from_cutoffs(20, (2.0,) * 6)}


def test_replay_holds_true_and_estimated_forces_and_leds(tmp_path: Path) -> None:
    summary = write_force_replay(
        tmp_path / "force.rrd", _filters(), motion=False, seconds=8.0, show="unfiltered"
    )
    path = summary.path
    assert path.is_file() and not path.with_suffix(".rrd.tmp").exists()
    assert summary.frames == 400
    assert summary.contact_frames > 50  # the stick pressed within 8 s
    entities = read_entity_paths(path)
    for name in ("world/arrows/true", "world/arrows/unfiltered", "world/arrows/lowpass"):
        assert name in entities, name
    for c in ("Fx", "Fy", "Fz", "tx", "ty", "tz"):
        for series in ("raw", "true", "unfiltered", "lowpass"):
            assert f"plots/wrench/{c}/{series}" in entities
    assert "plots/contact/true" in entities and "plots/contact/lowpass" in entities
    # at rest the raw reading is the external wrench up to noise: the unfiltered error is small
    assert summary.mean_force_error["raw"] < 1.5
    # the true arrow appears only while the stick touches (cleared between presses)
    steps = read_time_points(path, entity="world/arrows/true")
    assert summary.contact_frames <= len(steps) < summary.frames
    # the LED ring changes colour with the shown estimate
    led = [e for e in entities if "led" in e.rsplit("/", 1)[-1].lower()]
    assert led
    assert max(len(read_time_points(path, entity=e)) for e in led) > 10


def test_bad_arguments_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="at least one filter"):
        write_force_replay(tmp_path / "a.rrd", {})
    with pytest.raises(ValueError, match="show"):
        write_force_replay(tmp_path / "a.rrd", _filters(), show="nn")
    with pytest.raises(ValueError, match="reserved"):
        write_force_replay(tmp_path / "a.rrd", {"raw": Unfiltered()})
    with pytest.raises(ValueError, match="seconds"):
        write_force_replay(tmp_path / "a.rrd", _filters(), seconds=float("nan"))
    with pytest.raises(FileNotFoundError):
        write_force_replay(tmp_path / "no" / "a.rrd", _filters(), seconds=0.1)
    assert not list(tmp_path.rglob("*.rrd*"))
    np.testing.assert_equal(len(list(tmp_path.iterdir())), 0)
