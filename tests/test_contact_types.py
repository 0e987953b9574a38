"""Contact types (issue 17 item 2): the event rules, the generator's labels and bytes, and the
classifiers' inputs, checkpoints and figures."""

from __future__ import annotations

import json

import numpy as np
import pytest

from canny_twin.backends import Backend
from canny_twin.data import contact_types as data
from canny_twin.learners import contact_types as ct
from canny_twin.studies import contact_types as study


def _quiet(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.zeros((n, 6)), np.zeros((n, 6)), np.zeros(n, bool)


def test_an_event_starts_on_either_perception_and_waits_for_quiet() -> None:
    est, raw, contact = _quiet(200)
    est[20:40, 0] = 10.0  # a push on the estimate
    raw[45, 1] = 60.0  # 5 samples after it: the same event's refractory time
    raw[100, 2] = 60.0  # a motion spike on the raw reading, long after
    contact[20:40] = True
    assert data.onsets(est, raw, contact) == [20, 100]
    assert data.event_label(20, contact, "push") == data.CLASSES.index("push")
    assert data.event_label(100, contact, "push") == data.CLASSES.index("nothing")
    # a room drive of the "nothing" kind that touches furniture has collided
    assert data.event_label(20, contact, "nothing") == data.CLASSES.index("collision")


def test_a_window_starts_PRE_samples_before_the_onset_and_repeats_the_edges() -> None:
    log = np.arange(30, dtype=float)[:, None].repeat(2, axis=1)
    w = data.window(log, 5)
    assert w.shape == (data.WINDOW, 2)
    assert w[0, 0] == 0.0 and w[data.PRE - 5, 0] == 0.0 and w[data.PRE, 0] == 5.0
    assert w[-1, 0] == 29.0


def test_each_kind_of_episode_gives_its_events() -> None:
    cfg = data.ContactTypesConfig(episodes=2, seconds=12.0)
    seen = {}
    for kind in data.KINDS:
        res = data.run_episode((kind, "train", 0, 7, cfg))
        assert res["windows"].shape[1:] == (data.WINDOW, len(data.CHANNELS))
        assert np.isfinite(res["windows"]).all()
        seen[kind] = set(res["label"].tolist())
    assert data.CLASSES.index("push") in seen["push"]
    assert data.CLASSES.index("lean") in seen["lean"]
    assert data.CLASSES.index("collision") in seen["collision"]
    assert seen["nothing"] <= {data.CLASSES.index("nothing"), data.CLASSES.index("collision")}


def test_a_lean_presses_down_on_the_top_and_a_push_on_the_sides() -> None:
    cfg = data.ContactTypesConfig(episodes=2, seconds=20.0)
    feats = {}
    for kind in ("push", "lean"):
        res = data.run_episode((kind, "train", 0, 11, cfg))
        mine = res["label"] == data.CLASSES.index(kind)
        feats[kind] = ct.features(res["windows"][mine])
    vertical = ct.FEATURES.index("vertical_share")
    assert np.median(feats["lean"][:, vertical]) > 0.7
    assert np.median(feats["push"][:, vertical]) < 0.5


def test_the_same_seed_writes_the_same_bytes_and_a_damaged_file_is_refused(tmp_path) -> None:
    cfg = data.ContactTypesConfig(episodes=2, seconds=2.5)
    a = data.generate(tmp_path / "a", cfg, seed=1, backend=Backend(workers=1), log=lambda s: None)
    b = data.generate(tmp_path / "b", cfg, seed=1, backend=Backend(workers=2), log=lambda s: None)
    assert a.read_bytes() == b.read_bytes()
    loaded = data.load(a)
    assert set(np.unique(loaded.split)) == {0, 1}
    # a stored dataset is stale once the TDNN it was perceived with is not the one shipped now
    assert data.stale_reason(tmp_path / "b", cfg) is None
    assert "another configuration" in data.stale_reason(tmp_path / "b", data.ContactTypesConfig())
    manifest = json.loads((tmp_path / "b" / "manifest.json").read_text())
    manifest["perception_sha256"] = "0" * 64
    (tmp_path / "b" / "manifest.json").write_text(json.dumps(manifest))
    assert "another TDNN runtime" in data.stale_reason(tmp_path / "b", cfg)
    blob = bytearray(a.read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    a.write_bytes(bytes(blob))
    with pytest.raises(ValueError, match="does not match its manifest"):
        data.load(a)
    (tmp_path / "b" / "manifest.json").unlink()
    with pytest.raises(FileNotFoundError, match="no manifest"):
        data.load(b)


def _toy(n: int = 120, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Windows whose class is the channel a 30 N bump is on (a learnable toy problem)."""
    rng = np.random.default_rng(seed)
    x = rng.normal(0.0, 1.0, (n, data.WINDOW, len(data.CHANNELS))).astype(np.float32)
    y = rng.integers(0, len(data.CLASSES), n)
    for i, c in enumerate(y):
        x[i, data.PRE : data.PRE + 10, c] += 30.0
    return x, y


def test_the_net_learns_a_toy_problem_and_round_trips_its_checkpoint(tmp_path) -> None:
    x, y = _toy()
    net, info = ct.train_net(x, y, ct.ContactTypeConfig(epochs=12, seed=3))
    xt, yt = _toy(60, seed=1)
    assert (net.predict(xt) == yt).mean() > 0.9
    path = ct.save_checkpoint(net, tmp_path / "net.pt")
    back = ct.load_checkpoint(path)
    np.testing.assert_array_equal(back.predict(xt), net.predict(xt))
    again, _ = ct.train_net(x, y, ct.ContactTypeConfig(epochs=12, seed=3))
    np.testing.assert_array_equal(again.predict(xt), net.predict(xt))  # deterministic
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(ValueError, match="corrupt or truncated"):
        ct.load_checkpoint(path)


def test_bad_windows_and_labels_are_refused_with_what_is_wrong() -> None:
    x, y = _toy(10)
    with pytest.raises(ValueError, match="windows must have shape"):
        ct.train_net(x[:, :10], y)
    bad = x.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        ct.features(bad)
    with pytest.raises(ValueError, match="index CLASSES"):
        ct.train_net(x, np.full(10, 7))
    with pytest.raises(ValueError, match="labels must be 10 integers"):
        ct.train_net(x, y[:5])


def test_scores_and_targets() -> None:
    push, coll = data.CLASSES.index("push"), data.CLASSES.index("collision")
    truth = np.array([push] * 10 + [coll] * 10 + [0] * 5)
    pred = truth.copy()
    pred[0] = coll  # one push of ten taken for a collision
    s = study.scores(truth, pred)
    assert s["accuracy"] == pytest.approx(24 / 25)
    assert s["push_as_collision_pct"] == pytest.approx(10.0) and s["collision_as_push_pct"] == 0
    assert s["recall"]["lean"] is None
    met = study.targets({"net": s})
    assert met["accuracy_ge_0.9"] and not met["push_collision_confused_le_5pct"]


def test_the_replay_shows_each_event_with_its_verdict_and_the_estimate_at_its_impact_point(
    tmp_path,
) -> None:
    from canny_twin.replay.contact_types import write_contact_replay
    from canny_twin.replay.recorder import read_entity_paths

    summary = write_contact_replay(tmp_path / "lean.rrd", "lean", seed=3, seconds=8.0)
    assert summary.path.is_file() and summary.steps == 400
    assert summary.events and all(truth == "lean" for _, _, truth in summary.events)
    log, contact, onsets = data.episode(
        ("lean", "test", 0, 3, data.ContactTypesConfig(seconds=8.0))
    )
    assert [k for k, _, _ in summary.events] == onsets  # recording changes nothing
    paths = read_entity_paths(summary.path)
    assert {"events", "world/arrows/tdnn", "world/points/events", "plots/force/tdnn"} <= paths
    with pytest.raises(ValueError, match="kind must be one of"):
        write_contact_replay(tmp_path / "x.rrd", "hug")
    assert not (tmp_path / "x.rrd").exists()


def test_the_default_config_is_stored_as_before_and_a_runtime_is_named() -> None:
    # the shipped TDNN's datasets keep their stored config (and so their bytes); a comparison
    # on another TDNN runtime names it in the config its files store
    import json

    from canny_twin.data.contact_types import ContactTypesConfig

    assert json.loads(ContactTypesConfig().to_json()) == {"episodes": 60, "seconds": 20.0}
    other = json.loads(ContactTypesConfig(tdnn_runtime="/x/r.npz").to_json())
    assert other["tdnn_runtime"] == "/x/r.npz"
