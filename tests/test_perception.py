"""The robot's contact perception (canny_twin.robot.perception): the shipped TDNN's numpy runtime
recovers a known push at its impact point, ignores the shell's weight at rest, and refuses a
damaged file; the one contact test is the chapter's."""

from __future__ import annotations

import hashlib
from types import SimpleNamespace

import numpy as np
import pytest

from canny_twin.model_store import ShippedModelError
from canny_twin.robot import constants as C
from canny_twin.robot.perception import (
    ContactPerception,
    RawReading,
    TDNNRuntime,
    exceeds,
    make_estimator,
)
from canny_twin.robot.twin import CannyTwin
from canny_twin.scenes.rooms import perceives_collision


def _push(perception: ContactPerception, force_n: float, point_local: np.ndarray, seed: int = 3):
    """Rest 2 s, then a push ramped over 0.5 s and held 2.5 s; the mean percept of the last
    second (wrench (6,), impact point (3,), p)."""
    twin = CannyTwin(floor="vinyl", seed=seed)
    twin.reset()
    perception.reset()
    for _ in range(100):
        twin.step(np.zeros(3))
        perception.read(twin.read())
    origin, rotation = twin.sensor_frame()
    point = origin + rotation @ point_local
    inward = -point_local[:2] / np.linalg.norm(point_local[:2])
    late = []
    for k in range(150):
        scale = min(1.0, k / 25)
        twin.apply_force(point, rotation @ np.r_[inward * force_n * scale, 0.0])
        twin.step(np.zeros(3))
        p = perception.read(twin.read())
        if k >= 100:
            late.append((p.wrench, p.impact_point, p.p_push))
    return (
        np.mean([w for w, _, _ in late], axis=0),
        np.nanmean([ip for _, ip, _ in late], axis=0),
        float(np.mean([q for _, _, q in late])),
    )


# a point on the front face (the hexagon's flat face is at +x, its apothem R cos 30 deg from the
# axis) 0.30 m above the sensor, 5 cm off the centre line
FACE_POINT = np.array([C.SHELL_CIRCUMRADIUS * np.cos(np.pi / 6), 0.05, 0.30])


def test_the_shipped_tdnn_recovers_a_known_push_at_its_impact_point() -> None:
    """30 N pressed on the front face: the default perception's external force within 10 % and
    its impact point within 4 cm of the true one, with p(push) near 1 (thesis Table 3.3: the
    TDNN's e_F is 1-3 N on pushes of up to 50 N). 4 cm: the shipped perception's mean e_r on
    the presses at rest is 3.3 cm (``force_tdnn_hands``'s manifest; the stick-only network's
    2.4 cm), and this press is placed 3.6 cm off, mostly in height."""
    wrench, point, p = _push(ContactPerception(), 30.0, FACE_POINT)
    assert abs(np.linalg.norm(wrench[:3]) - 30.0) < 3.0, wrench
    assert wrench[0] < -25.0, "the push is along -x (onto the front face)"
    assert np.linalg.norm(point - FACE_POINT) < 0.04, point
    assert p > 0.99


def test_at_rest_the_tdnn_perceives_nothing_and_the_raw_reading_only_its_noise() -> None:
    twin = CannyTwin(floor="vinyl", seed=4)
    twin.reset()
    tdnn, raw = ContactPerception(), ContactPerception("raw")
    for _ in range(150):
        twin.step(np.zeros(3))
        reading = twin.read()
        p, q = tdnn.read(reading), raw.read(reading)
    assert p.force < 1.0 and not p.push and not p.crossed
    assert q.force < 1.0, "the tared reading at rest is the sensor noise (the weight is tared)"
    assert not np.isfinite(p.impact_point).any(), "no impact point below 5 N"


def test_exceeds_is_the_chapters_collision_test() -> None:
    rng = np.random.default_rng(0)
    for f in rng.normal(0.0, 40.0, (500, 6)):
        assert exceeds(f, 50.0) == perceives_collision(f, 50.0)
    assert not exceeds(np.array([50.0, 0, 0]), 50.0) and exceeds(np.array([50.0, 0.1, 0]), 50.0)


def test_raw_perception_passes_the_reading_through() -> None:
    cp = ContactPerception("raw", threshold=20.0)
    ft = np.array([-25.0, 0.0, 0.0, 0.0, -7.5, 0.0])
    p = cp.update(ft, np.array([0.0, 0.0, C.GRAVITY]), np.zeros(3))
    np.testing.assert_array_equal(p.wrench, ft)
    assert p.crossed and p.push and p.force == 25.0
    assert isinstance(make_estimator(None), RawReading)


def test_each_tdnn_perception_has_its_own_delay_line() -> None:
    a, b = ContactPerception(), ContactPerception()
    ft = np.array([-30.0, 0.0, 0.0, 0.0, -9.0, 0.0])
    imu = np.array([0.0, 0.0, C.GRAVITY])
    for _ in range(20):
        pa = a.update(ft, imu, np.zeros(3))
    pb = b.update(np.zeros(6), imu, np.zeros(3))
    assert pa.force > 10.0 and pb.force < 5.0


def test_a_runtime_round_trips_and_exports_to_the_same_bytes(tmp_path) -> None:
    rt = TDNNRuntime.shipped()
    rt.save(tmp_path / "a.npz")
    rt.save(tmp_path / "b.npz")
    a, b = (hashlib.sha256((tmp_path / n).read_bytes()).hexdigest() for n in ("a.npz", "b.npz"))
    assert a == b
    back = TDNNRuntime.load(tmp_path / "a.npz")
    for key, value in rt.arrays().items():
        np.testing.assert_array_equal(back.arrays()[key], value, err_msg=key)


def test_a_damaged_runtime_is_refused_with_its_path(tmp_path) -> None:
    TDNNRuntime.shipped().save(tmp_path / "rt.npz")
    data = (tmp_path / "rt.npz").read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="cut.npz"):
        TDNNRuntime.load(tmp_path / "cut.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="not a canny_twin.tdnn-runtime"):
        TDNNRuntime.load(tmp_path / "other.npz")
    bad = dict(np.load(tmp_path / "rt.npz"))
    bad["w2"] = bad["w2"][:-1]
    np.savez(tmp_path / "shape.npz", **bad)
    with pytest.raises(ValueError, match="w2 has shape"):
        TDNNRuntime.load(tmp_path / "shape.npz")
    with pytest.raises(FileNotFoundError):
        TDNNRuntime.load(tmp_path / "missing.npz")


def test_an_edited_shipped_runtime_is_refused(tmp_path, monkeypatch) -> None:
    import shutil

    from canny_twin import model_store
    from canny_twin.robot import perception

    name = perception.SHIPPED_RUNTIME
    info = model_store.manifest(name)
    shutil.copy(model_store.manifest_path(name), tmp_path)
    data = bytearray((model_store.MODELS_DIR / info["file"]).read_bytes())
    data[len(data) // 2] ^= 0xFF
    (tmp_path / info["file"]).write_bytes(bytes(data))
    monkeypatch.setattr(model_store, "MODELS_DIR", tmp_path)
    monkeypatch.setattr(model_store.verified_file, "__defaults__", (tmp_path,))
    with pytest.raises(ShippedModelError, match=name):
        TDNNRuntime.shipped()


def test_every_tdnn_perception_is_the_shipped_runtime_in_its_own_form() -> None:
    # make_estimator("tdnn") hands each user a fresh delay line over the shipped weights: with
    # the shipped network's form (a residual network run without adding the reading back reads
    # a held press as nearly nothing) and the same estimates, sample for sample
    shipped, copy = TDNNRuntime.shipped(), make_estimator("tdnn")
    assert copy is not shipped and copy.residual == shipped.residual
    rng = np.random.default_rng(2)
    imu = np.array([0.0, 0.0, C.GRAVITY, 0.0, 0.0, 0.0])
    for k in range(40):
        ft = np.array([-25.0, 3.0, 0.0, 0.0, -7.5, 0.5]) * (k > 5) + rng.normal(0.0, 0.3, 6)
        a, pa = shipped.update(ft, imu)
        b, pb = copy.update(ft, imu)
        np.testing.assert_array_equal(a, b)
        assert pa == pb


def test_a_pickled_runtime_streams_as_the_original() -> None:
    # a runtime (or a perception holding one) sent to a worker process is pickled: its delay
    # line must still be the window the network reads, mid-stream too
    import pickle

    rng = np.random.default_rng(5)
    imu = np.array([0.0, 0.0, C.GRAVITY, 0.0, 0.0, 0.0])
    a = TDNNRuntime.shipped()
    for _ in range(7):  # mid-stream: the copy carries the window it was sent with
        a.update(rng.normal(0.0, 2.0, 6), imu)
    b = pickle.loads(pickle.dumps(a))
    c = pickle.loads(pickle.dumps(ContactPerception(TDNNRuntime.shipped())))
    c.start(SimpleNamespace(ft=np.zeros(6), imu_acc=imu[:3], imu_gyro=imu[3:]))
    fresh = TDNNRuntime.shipped()
    fresh.update(np.zeros(6), imu)
    for k in range(40):
        ft = np.array([-25.0, 3.0, 0.0, 0.0, -7.5, 0.5]) * (k > 5) + rng.normal(0.0, 0.3, 6)
        np.testing.assert_array_equal(a.update(ft, imu)[0], b.update(ft, imu)[0])
        reading = SimpleNamespace(ft=ft, imu_acc=imu[:3], imu_gyro=imu[3:])
        np.testing.assert_allclose(c.read(reading).wrench, fresh.update(ft, imu)[0], atol=1e-9)
