"""Contact events in the robot layer (issue 17 item 2): the streaming detector finds the events
the dataset's rule finds, and the numpy runtime classifies as the shipped network does."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from canny_twin.data import contact_types as data
from canny_twin.data import shipped
from canny_twin.learners import contact_types as ct
from canny_twin.robot import contact_events as ce


def _log(seed: int, n: int = 400) -> np.ndarray:
    """A synthetic perception log: noise with presses (estimate bursts) and a raw spike."""
    rng = np.random.default_rng(seed)
    est = rng.normal(0.0, 1.0, (n, 6))
    for start, length, force in ((5, 30, 20.0), (60, 3, 8.0), (75, 40, 30.0), (300, 8, 12.0)):
        est[start : start + length, 0] += force
    raw = rng.normal(0.0, 5.0, (n, 6))
    raw[200, 1] = 80.0  # a collision's raw spike with a quiet estimate
    return ce.channels(est, rng.random(n), raw, rng.normal(size=(n, 6)), rng.normal(size=(n, 3)))


@pytest.mark.parametrize("seed", [0, 1])
def test_the_streaming_detector_finds_the_batch_rules_events_and_windows(seed) -> None:
    log = _log(seed)
    detector = ce.EventDetector()
    found = [e for row in log for e in detector.update(row)] + detector.flush()
    expected = ce.onsets(log[:, :6], log[:, 7:13])
    assert [k for k, _ in found] == expected and len(expected) >= 4
    for k, window in found:  # the dataset's windows, edge rows repeated
        np.testing.assert_array_equal(window, data.window(log, k))


def test_the_dataset_rule_differs_only_by_the_ground_truth() -> None:
    log = _log(0)
    est, raw = log[:, :6], log[:, 7:13]
    assert ce.onsets(est, raw, np.zeros(len(log), bool)) == ce.onsets(est, raw)
    touching = np.zeros(len(log), bool)
    touching[35:80] = True  # a contact the perception does not show keeps the robot busy
    assert len(ce.onsets(est, raw, touching)) < len(ce.onsets(est, raw))


def test_the_runtime_classifies_as_the_shipped_network() -> None:
    net = ct.load_checkpoint(shipped.verified_file("contact_type_net"))
    runtime = ce.ContactTypeRuntime.load(shipped.verified_file("contact_type_runtime"))
    windows = np.stack([data.window(_log(s), k) for s in (0, 1) for k in (5, 75, 200)])
    windows = windows.astype(np.float32)
    with torch.no_grad():
        ref = net(torch.from_numpy(windows)).numpy()
    np.testing.assert_allclose(runtime.logits(windows), ref, rtol=1e-4, atol=1e-4)
    assert (runtime.classify(windows) == ref.argmax(axis=1)).all()
    np.testing.assert_allclose(runtime.probabilities(windows).sum(axis=1), 1.0)


def test_bad_rows_windows_and_files_are_refused(tmp_path) -> None:
    with pytest.raises(ValueError, match="finite channels"):
        ce.EventDetector().update(np.zeros(3))
    with pytest.raises(ValueError, match="finite channels"):
        ce.EventDetector().update(np.full(len(ce.CHANNELS), np.nan))
    runtime = ce.ContactTypeRuntime.load(shipped.verified_file("contact_type_runtime"))
    with pytest.raises(ValueError, match="finite values"):
        runtime.logits(np.zeros((2, ce.WINDOW, 3)))
    cut = tmp_path / "cut.npz"
    cut.write_bytes(shipped.verified_file("contact_type_runtime").read_bytes()[:300])
    with pytest.raises(ValueError, match="unreadable"):
        ce.ContactTypeRuntime.load(cut)
