"""Facts of the force filters (thesis Sec. 3.4-3.5): lowpass delay and response, the Kalman
filter recovering a constant wrench, streaming equal to batch, and the metrics by hand."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.signal import freqz

from canny_twin.learners.force_filters import (
    ForceFilter,
    ForceSet,
    Unfiltered,
    advance,
    read_force_set,
)
from canny_twin.learners.force_metrics import (
    common_impact_frames,
    e_angle,
    e_force,
    e_impact,
    invalid_impact_pct,
)
from canny_twin.learners.kalman import (
    KalmanForceFilter,
    MountModel,
    Push,
    identify_mount,
    record_step_responses,
    rk4_response,
)
from canny_twin.learners.lowpass import FIRLowpass, design_lowpass, grid_search_lowpass
from canny_twin.robot import constants as C
from canny_twin.robot.mount import design_mount, shell_inertia
from canny_twin.robot.sensors import SensorNoise
from canny_twin.robot.twin import CannyTwin

FS = 50.0


def _design_model() -> MountModel:
    """The twin's mount as designed (tests use it instead of a slow identification)."""
    dm = design_mount()
    j_xy, j_z = shell_inertia()
    return MountModel(
        C.SHELL_MASS, j_xy, j_z, C.SHELL_COM_ABOVE_SENSOR, dm.k_lin, dm.k_rot, dm.c_lin,
        dm.c_rot, dm.k_axial, dm.c_axial, dm.k_twist, dm.c_twist, imu_to_sensor=(0.0, 0.0, 0.4),
    )  # fmt: skip


def _synthetic(n: int = 600, seed: int = 0, episodes: int = 2) -> ForceSet:
    """Pushes plus an IMU-driven disturbance and noise, with episode boundaries."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    contact = np.sin(2 * np.pi * 0.2 * t + rng.uniform(0, 6)) > 0.2
    direction = np.array([-0.8, 0.3, -0.2])
    point = np.array([C.SHELL_INRADIUS, 0.0, 0.3])
    mag = 20.0 * contact
    force = mag[:, None] * direction
    wrench = np.hstack([force, np.cross(point, force)])
    imu = np.zeros((n, 6))
    imu[:, 0] = 0.8 * np.sin(2 * np.pi * 1.3 * t)
    imu[:, 2] = C.GRAVITY
    ft = wrench.copy()
    ft[:, 0] += -C.SHELL_MASS * imu[:, 0] + 0.1 * rng.standard_normal(n)
    ft[:, 4] += -C.SHELL_MASS * C.SHELL_COM_ABOVE_SENSOR * imu[:, 0]
    points = np.where(contact[:, None], point, np.nan)
    episode = np.repeat(np.arange(episodes), math.ceil(n / episodes))[:n]
    return ForceSet(ft, imu, wrench, contact, points, episode)


# --- interface ---------------------------------------------------------------------------------


def test_every_filter_satisfies_the_protocol() -> None:
    for f in (Unfiltered(), FIRLowpass.from_cutoffs(4, np.full(6, 5.0)),
              KalmanForceFilter(_design_model(), np.full(6, 0.1), np.full(6, 0.1))):  # fmt: skip
        assert isinstance(f, ForceFilter)


def test_unfiltered_is_the_reading_with_a_threshold_contact() -> None:
    d = _synthetic()
    w, p = Unfiltered().filter_sequence(d.ft, d.imu, d.episode)
    np.testing.assert_array_equal(w, d.ft)
    np.testing.assert_array_equal(p, np.linalg.norm(d.ft[:, :3], axis=1) >= 5.0)


def test_advance_shifts_within_episodes_and_holds_the_tail() -> None:
    x = np.arange(6.0)
    np.testing.assert_array_equal(advance(x, 2, np.array([0, 0, 0, 1, 1, 1])), [2, 2, 2, 5, 5, 5])


def test_read_force_set_reads_the_documented_hdf5(tmp_path) -> None:
    h5py = pytest.importorskip("h5py")
    d = _synthetic(50)
    with h5py.File(tmp_path / "x.h5", "w") as h5:
        for key in ("ft", "imu", "wrench", "impact_point"):
            h5[key] = getattr(d, key).astype(np.float32)
        h5["contact"] = d.contact.astype(np.uint8)
        h5["episode"] = d.episode.astype(np.int32)
    with pytest.raises(ValueError, match="has no manifest"):  # not a verified set
        read_force_set(tmp_path / "x.h5")
    s = read_force_set(tmp_path / "x.h5", verified=False)
    np.testing.assert_allclose(s.ft, d.ft, rtol=1e-6, atol=1e-5)
    assert s.contact.dtype == bool and len(s) == 50


# --- lowpass (Sec. 3.5.2) ----------------------------------------------------------------------


def test_lowpass_passes_dc_and_stops_above_the_cutoff() -> None:
    taps = design_lowpass(40, 2.0)
    _, h = freqz(taps, worN=[0.0, 0.3, 2.0, 10.0, 20.0], fs=FS)
    gain = np.abs(h)
    assert gain[0] == pytest.approx(1.0, abs=1e-12)
    assert gain[1] > 0.98
    assert gain[2] == pytest.approx(0.5, abs=0.05)  # a windowed ideal lowpass: -6 dB at f_c
    assert gain[3] < 0.01 and gain[4] < 0.01


def test_lowpass_delays_a_slow_sine_by_half_its_order() -> None:
    m = 30
    t = np.arange(600) / FS
    x = np.sin(2 * np.pi * 0.3 * t)
    ft = np.tile(x[:, None], (1, 6))
    filt = FIRLowpass.from_cutoffs(m, np.full(6, 3.0))
    out, _ = filt.filter_sequence(ft, np.zeros_like(ft))
    assert filt.delay == m // 2
    # the output at k + M/2 is the input at k (linear phase), away from the episode's ends
    np.testing.assert_allclose(advance(out, m // 2)[50:-50, 0], x[50:-50], atol=0.01)


def test_lowpass_streaming_equals_batch() -> None:
    d = _synthetic(300)
    filt = FIRLowpass.from_cutoffs(10, [2.0, 2.0, 2.0, 1.0, 3.0, 5.0])
    batch, pb = filt.filter_sequence(d.ft, d.imu, d.episode)
    first = d.episode == 0
    stream = np.array([filt.update(d.ft[k], d.imu[k])[0] for k in np.flatnonzero(first)])
    np.testing.assert_allclose(stream, batch[first], atol=1e-9)


def test_lowpass_grid_search_finds_the_cutoff_of_a_slow_push() -> None:
    d = _synthetic(1000, episodes=1)
    res = grid_search_lowpass(
        d.ft, d.wrench, d.episode, orders=(4, 20, 40), cutoffs_hz=(0.5, 1.0, 5.0)
    )
    assert res.e_force < e_force(d.ft, d.wrench)
    assert res.order in (4, 20, 40) and len(res.cutoffs_hz) == 6


# --- Kalman filter (Sec. 3.4.1) -------------------------------------------------------------------


def test_kalman_recovers_a_constant_wrench_from_its_own_model() -> None:
    model = _design_model()
    wrench = Push((0.238, 0.0, 0.3), (-20.0, 5.0, -3.0)).wrench()
    readings = rk4_response(model, np.zeros(12), 150, force=wrench)[1:]
    rng = np.random.default_rng(0)
    ft = readings + rng.normal(0.0, 0.05, readings.shape)
    imu = np.tile([0.0, 0.0, C.GRAVITY, 0.0, 0.0, 0.0], (len(ft), 1))
    kf = KalmanForceFilter(model, np.full(6, 0.05), np.array([1.0, 1.0, 1.0, 0.3, 0.3, 0.3]))
    est, p = kf.filter_sequence(ft, imu)
    np.testing.assert_allclose(est[-20:].mean(axis=0), wrench, atol=0.1)
    assert p[-1] == 1.0


def test_kalman_recovers_a_push_on_the_resting_twin() -> None:
    twin = CannyTwin(floor="vinyl", seed=0)
    kf = KalmanForceFilter(_design_model(), np.full(6, 0.2), np.array([1, 1, 1, 0.3, 0.3, 0.3]))
    push = Push((0.238, 0.0, 0.3), (-15.0, 0.0, 0.0))
    est = []
    for _ in range(100):
        pos, rot = twin.sensor_frame()
        twin.apply_force(pos + rot @ np.asarray(push.point), rot @ np.asarray(push.force))
        twin.step(np.zeros(3))
        r = twin.read()
        est.append(kf.update(r.ft, np.concatenate([r.imu_acc, r.imu_gyro]))[0])
    np.testing.assert_allclose(np.mean(est[-25:], axis=0), push.wrench(), atol=0.5)


def test_kalman_streaming_equals_batch() -> None:
    d = _synthetic(300)
    kf = KalmanForceFilter(_design_model(), np.full(6, 0.3), np.full(6, 0.5))
    batch, _ = kf.filter_sequence(d.ft, d.imu, d.episode)
    first = np.flatnonzero(d.episode == 0)
    stream = np.array([kf.update(d.ft[k], d.imu[k])[0] for k in first])
    np.testing.assert_allclose(stream, batch[first], atol=1e-8)


def test_identification_recovers_the_mount_height_from_released_pushes() -> None:
    responses, mass, lever = record_step_responses(
        lambda: CannyTwin(floor="vinyl", seed=0, noise=SensorNoise.none()), response_s=0.8
    )
    model, _ = identify_mount(responses, mass=mass, radius=C.SHELL_CYLINDER_RADIUS,
                              length=C.SHELL_LENGTH, imu_to_sensor=lever, starts=3)  # fmt: skip
    assert mass == pytest.approx(C.SHELL_MASS, rel=1e-3)
    assert model.d == pytest.approx(C.SHELL_COM_ABOVE_SENSOR, rel=0.1)
    assert model.natural_hz()[0] == pytest.approx(C.MOUNT_ROCK_HZ, rel=0.15)


def test_identification_with_sensor_noise_finds_the_designed_modes() -> None:
    """With noise on (as on the robot) the aliasing prior and the physical start keep the fit
    off the 45 Hz / small-d solution that explains the 5 Hz rocking as well."""
    responses, mass, lever = record_step_responses(
        lambda: CannyTwin(floor="vinyl", seed=0), response_s=0.8
    )
    model, _ = identify_mount(responses, mass=mass, radius=C.SHELL_CYLINDER_RADIUS,
                              length=C.SHELL_LENGTH, imu_to_sensor=lever, starts=2)  # fmt: skip
    hz = model.natural_hz()
    assert model.d == pytest.approx(C.SHELL_COM_ABOVE_SENSOR, rel=0.2)
    assert hz[0] == pytest.approx(C.MOUNT_ROCK_HZ, rel=0.1)
    assert hz.max() < 25.0  # below Nyquist


# --- metrics (Eq. 3.32-3.34, Table 3.2) -----------------------------------------------------------


def test_e_force_is_the_mean_magnitude_error() -> None:
    pred = np.array([[3.0, 4.0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0]])
    true = np.array([[0.0, 0.0, 2.0, 0, 0, 0], [0, 1.0, 0, 0, 0, 0]])
    assert e_force(pred, true) == pytest.approx((3.0 + 1.0) / 2)


def test_e_angle_of_orthogonal_and_parallel_forces() -> None:
    pred = np.array([[10.0, 0, 0, 0, 0, 0], [0, 7.0, 0, 0, 0, 0]])
    true = np.array([[0, 10.0, 0, 0, 0, 0], [0, 3.0, 0, 0, 0, 0]])
    assert e_angle(pred, true, np.array([True, True])) == pytest.approx(45.0)


def test_e_impact_is_the_mean_distance_on_the_mask() -> None:
    pts = np.array([[0.0, 0, 0], [1.0, 0, 0], [5.0, 5, 5]])
    true = np.array([[0.0, 0.3, 0.4], [1.0, 0, 0], [0.0, 0, 0]])
    assert e_impact(pts, true, np.array([True, True, False])) == pytest.approx(0.25)


def _push_wrench(point: np.ndarray, force: np.ndarray) -> np.ndarray:
    return np.concatenate([force, np.cross(point, force)])


def test_invalid_share_counts_strong_forces_whose_line_misses_the_shell() -> None:
    hit = _push_wrench(np.array([C.SHELL_INRADIUS, 0.0, 0.3]), np.array([-20.0, 0.0, 0.0]))
    # the same force with a line of action 2 m beside the shell
    miss = _push_wrench(np.array([C.SHELL_INRADIUS, 2.0, 0.3]), np.array([-20.0, 0.0, 0.0]))
    weak = _push_wrench(np.array([C.SHELL_INRADIUS, 2.0, 0.3]), np.array([-2.0, 0.0, 0.0]))
    assert invalid_impact_pct(np.stack([hit, miss, weak, hit])) == pytest.approx(100.0 / 3)


def test_common_frames_need_contact_and_a_valid_point_for_every_method() -> None:
    p = np.array([C.SHELL_INRADIUS, 0.0, 0.3])
    good = _push_wrench(p, np.array([-20.0, 0.0, 0.0]))
    weak = _push_wrench(p, np.array([-3.0, 0.0, 0.0]))
    a = np.stack([good, good, good])
    b = np.stack([good, weak, good])
    contact = np.array([True, True, False])
    true_points = np.array([p, p, [np.nan] * 3])
    mask, points = common_impact_frames({"a": a, "b": b}, contact, true_points)
    np.testing.assert_array_equal(mask, [True, False, False])
    np.testing.assert_allclose(points["a"][0], p, atol=1e-12)


# --- Fig. 3.8 from shipped sweep networks -------------------------------------------------------


def test_shipped_sweep_is_evaluated_per_memory_and_verified(tmp_path) -> None:
    from canny_twin.data import shipped
    from canny_twin.learners.tdnn import TDNNConfig, save_checkpoint, train_tdnn
    from canny_twin.model_store import ShippedModelError
    from canny_twin.studies import force_filters as ff

    train, test = _synthetic(400, seed=1), _synthetic(300, seed=2)
    expected = {}
    for use_imu in (True, False):
        cfg = TDNNConfig(memory=1, use_imu=use_imu, hidden=16, head=8, epochs=1)
        net, _ = train_tdnn(train, config=cfg)
        w, _ = net.filter_sequence(test.ft, test.imu, test.episode)
        expected[use_imu] = e_force(w, test.wrench)
        path = tmp_path / f"{ff.sweep_name(1, use_imu)}.pt"
        save_checkpoint(net, path)
        shipped.publish(ff.sweep_name(1, use_imu), path, kind="tdnn", description="test",
                        command="test", data={}, figures={"memory": 1, "use_imu": use_imu},
                        root=tmp_path / "models")  # fmt: skip
    res = ff.evaluate_shipped_sweep(test, root=tmp_path / "models")
    assert res["memory"] == [1]
    assert res["imu"] == [pytest.approx(expected[True])]
    assert res["no_imu"] == [pytest.approx(expected[False])]
    # the pair is incomplete: no figure, not half of one
    (tmp_path / "models" / f"{ff.sweep_name(1, False)}.manifest.json").unlink()
    assert ff.evaluate_shipped_sweep(test, root=tmp_path / "models") is None
    # an edited checkpoint is refused by its checksum
    shipped.publish(ff.sweep_name(1, False), tmp_path / f"{ff.sweep_name(1, False)}.pt",
                    kind="tdnn", description="test", command="test", data={},
                    figures={"memory": 1, "use_imu": False}, root=tmp_path / "models")  # fmt: skip
    with open(tmp_path / "models" / f"{ff.sweep_name(1, True)}.pt", "ab") as f:
        f.write(b"x")
    with pytest.raises(ShippedModelError):
        ff.evaluate_shipped_sweep(test, root=tmp_path / "models")


def test_fig3_8_targets_need_every_network_below_kalman_and_the_imu_to_help() -> None:
    from canny_twin.studies import force_filters as ff

    base = {"e_F.nn.vinyl": 1.0, "e_F.kalman.vinyl": 4.5, "e_F.unfiltered.vinyl": 18.0,
            "e_F.nn.stone": 1.4, "e_F.nn.carpet": 0.8, "invalid_impact_pct.nn.motion": 0.3,
            "tdnn_update_us": 20.0, "generation_s": 40.0}  # fmt: skip
    good = {"memory": [0, 10], "imu": [4.0, 1.1], "no_imu": [4.4, 1.9]}
    met = ff.targets({**base, "fig3_8": good})
    assert met["fig3_8_every_nn_beats_kalman"] and met["fig3_8_imu_helps_at_every_memory"]
    worse = {"memory": [0, 10], "imu": [4.6, 1.1], "no_imu": [4.4, 1.9]}  # n=0 with IMU: 4.6
    met = ff.targets({**base, "fig3_8": worse})
    assert not met["fig3_8_every_nn_beats_kalman"]
    assert not met["fig3_8_imu_helps_at_every_memory"]
    assert "fig3_8_every_nn_beats_kalman" not in ff.targets(base)


def test_a_residual_tdnn_adds_the_reading_back_in_every_form(tmp_path) -> None:
    # TDNNConfig.residual: the network regresses wrench - reading; its torch network, the
    # streaming runtime, the batch form and a saved-and-loaded runtime give the same estimate,
    # p (F_m + F~_e); a thesis-form network's runtime file has no residual flag, and a
    # checkpoint written before the field loads as the thesis' form
    import torch

    from canny_twin.learners.tdnn import (
        TDNNConfig,
        load_checkpoint,
        save_checkpoint,
        train_tdnn,
        windows,
    )
    from canny_twin.robot.perception import TDNNRuntime

    data = _synthetic(300, seed=3)
    cfg = TDNNConfig(memory=2, hidden=16, head=8, epochs=1, residual=True)
    net, _ = train_tdnn(data, config=cfg)
    batch, p = net.filter_sequence(data.ft, data.imu, data.episode)
    with torch.no_grad():
        x = torch.from_numpy((windows(data.ft, data.imu, data.episode, cfg) - net.mean) / net.std)
        reg, logit = net.model(x)
    torch_est = torch.sigmoid(logit).numpy()[:, None] * (reg.numpy() * net.target_scale + data.ft)
    np.testing.assert_allclose(batch, torch_est, atol=2e-3)
    net.runtime.save(tmp_path / "r.npz")
    back = TDNNRuntime.load(tmp_path / "r.npz")
    assert back.residual
    ep = data.episode == data.episode[0]
    stream = np.array(
        [back.update(f, i)[0] for f, i in zip(data.ft[ep], data.imu[ep], strict=True)]
    )
    np.testing.assert_allclose(stream, batch[ep], atol=2e-3)
    assert not TDNNConfig().residual  # the thesis' form is the default
    thesis = TDNNConfig(memory=2, hidden=16, head=8, epochs=1)
    plain, _ = train_tdnn(data, config=thesis)
    plain.runtime.save(tmp_path / "p.npz")
    with np.load(tmp_path / "p.npz") as f:
        assert "residual" not in f.files
    assert not TDNNRuntime.load(tmp_path / "p.npz").residual
    save_checkpoint(plain, tmp_path / "old.pt")
    payload = torch.load(tmp_path / "old.pt", weights_only=True)
    del payload["config"]["residual"]  # as every checkpoint before the field
    torch.save(payload, tmp_path / "old.pt")
    old = load_checkpoint(tmp_path / "old.pt")
    assert not old.config.residual
    np.testing.assert_allclose(old.filter_sequence(data.ft, data.imu, data.episode)[0],
                               plain.filter_sequence(data.ft, data.imu, data.episode)[0],
                               atol=1e-5)  # fmt: skip


def test_two_sets_concatenate_without_sharing_an_episode() -> None:
    # the hands' sets join the stick's for training (--hands): the second set's episode ids move
    # past the first's, so no TDNN window spans the two; fields missing in either are dropped
    a, b = _synthetic(100, seed=1, episodes=2), _synthetic(60, seed=2, episodes=3)
    both = a.concat(b)
    assert len(both) == 160 and both.twist is None
    np.testing.assert_array_equal(both.ft, np.vstack([a.ft, b.ft]))
    assert set(both.episode[:100]) == {0, 1} and set(both.episode[100:]) == {2, 3, 4}
    np.testing.assert_array_equal(both.contact[100:], b.contact)


def test_comparison_runs_name_their_files_and_ship_nothing() -> None:
    from canny_twin.studies import force_filters as ff

    assert ff._stem(ff.Args(hands=True, residual=True)) == "force_filters_residual_hands"
    assert ff.comparison_runtime(ff.Args(hands=True)).name == "tdnn_hands.npz"
    assert ff._stem(ff.Args(hands=True, hands_weight=1.0)) == "force_filters_hands_w1"
    assert ff._stem(ff.Args()) == "force_filters" and not ff._comparison(ff.Args())
    # only --hands alone ships (the perception); refused before any data is generated
    for bad in (
        ff.Args(hands=True, residual=True, ship=True),
        ff.Args(residual=True, ship=True),
        ff.Args(hands=True, finetune=True, ship=True),
        ff.Args(hands=True, ship_sweep=True),
    ):
        with pytest.raises(ValueError, match="they ship nothing"):
            ff.run(bad)
    for weight in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="--hands-weight must be a positive number"):
            ff.run(ff.Args(hands=True, hands_weight=weight))


def test_a_warm_start_keeps_the_network_and_its_units_and_refuses_another_shape() -> None:
    from canny_twin.learners.tdnn import TDNNConfig, train_tdnn

    data = _synthetic(300, seed=4)
    cfg = TDNNConfig(memory=2, hidden=16, head=8, epochs=2)
    base, _ = train_tdnn(data, config=cfg)
    other = _synthetic(300, seed=9)  # other data: other normalization if computed anew
    tuned, _ = train_tdnn(other, config=dataclasses.replace(cfg, lr=1e-9, epochs=1), init=base)
    np.testing.assert_array_equal(tuned.mean, base.mean)
    np.testing.assert_array_equal(tuned.target_scale, base.target_scale)
    a = base.filter_sequence(data.ft, data.imu, data.episode)[0]
    b = tuned.filter_sequence(data.ft, data.imu, data.episode)[0]
    np.testing.assert_allclose(b, a, atol=1e-3)  # a vanishing rate: the same estimates
    with pytest.raises(ValueError, match="warm start needs"):
        train_tdnn(other, config=dataclasses.replace(cfg, hidden=32), init=base)
