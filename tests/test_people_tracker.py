"""The people tracker of thesis Sec. 2.3.2 (EKF Eq. 2.4-2.16, HMM Eq. 2.17, Table 2.1) and the
guidance laws of Sec. 2.4.4 (Eq. 2.22, 2.23).

Simulated detections are the exact measurement h(x) of a true position plus Gaussian noise from
a seeded generator. Their standard deviations are half those of the tracker's default R: R is the
covariance of the detector's residuals (Eq. 2.14), which outliers widen beyond the residuals'
Gaussian core. (With noise exactly R, the 95 % gate of Table 2.1 rejects about 3 % of true
detections by design, and each starts a rival track.)
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from canny_twin.learners import people_tracker as pt
from canny_twin.robot.camera import Intrinsics, world_to_optical

DT = 1.0 / 15.0  # the Kinect's 15 Hz (Sec. 2.4.1)
INTR = Intrinsics.kinect()
NOISE = 0.5 * np.sqrt(np.diag(pt.default_observation_noise()))  # (5 px, 5 px, 0.15 m)
HEIGHT = 0.9  # centroid height of a standing person, m


def camera_pose(x: float, y: float, yaw: float, height: float = 1.0):
    """Optical frame (x right, y down, z forward) of a level camera at (x, y, height) whose axis
    points along world yaw ``yaw``: (pos, rot optical -> world)."""
    right = [math.sin(yaw), -math.cos(yaw), 0.0]
    forward = [math.cos(yaw), math.sin(yaw), 0.0]
    return np.array([x, y, height]), np.column_stack([right, [0.0, 0.0, -1.0], forward])


def detect(position, pose, rng=None, cls=0, noise=NOISE) -> pt.Detection:
    z = pt.measure(np.r_[position, 0.0, 0.0], INTR, *pose)
    if rng is not None:
        z = z + rng.normal(0.0, noise)
    return pt.Detection(*z, cls=cls)


# --- EKF ----------------------------------------------------------------------------------------


def test_jacobian_matches_finite_differences():
    rng = np.random.default_rng(0)
    for _ in range(20):
        pose = camera_pose(*rng.uniform(-2, 2, 2), rng.uniform(-math.pi, math.pi))
        pos, rot = pose
        # a state 1-7 m in front of the camera, off axis, any velocity
        optical = np.array([rng.uniform(-2, 2), rng.uniform(-0.5, 0.5), rng.uniform(1, 7)])
        state = np.r_[optical @ rot.T + pos, rng.normal(size=2)]
        h = pt.measurement_jacobian(state, INTR, pos, rot)
        eps = 1e-6
        numeric = np.column_stack(
            [
                (
                    pt.measure(state + eps * e, INTR, pos, rot)
                    - pt.measure(state - eps * e, INTR, pos, rot)
                )
                / (2 * eps)
                for e in np.eye(5)
            ]
        )
        np.testing.assert_allclose(h, numeric, rtol=1e-6, atol=1e-6)
        assert np.all(h[:, 3:] == 0.0)  # the velocity does not enter h


def test_process_noise_is_gamma_w_w_gamma():
    q = pt.process_noise(0.1, accel_x=2.0, accel_y=1.0, sigma_z=0.05)
    # piecewise white acceleration (Eq. 2.7/2.8): var x = (dt^2/2)^2 a^2, cov(x, xdot) =
    # dt^3/2 a^2, var xdot = dt^2 a^2; the height error enters z alone
    assert q[0, 0] == pytest.approx(0.005**2 * 4.0)
    assert q[0, 3] == pytest.approx(0.005 * 0.1 * 4.0)
    assert q[4, 4] == pytest.approx(0.01 * 1.0)
    assert q[2, 2] == pytest.approx(0.05**2)
    assert q[0, 1] == q[2, 3] == 0.0
    f = pt.transition_matrix(0.1)
    np.testing.assert_allclose(f @ [1, 2, 3, 4, 5], [1.4, 2.5, 3, 4, 5])


def test_new_track_projects_back_onto_its_detection():
    pose = camera_pose(1.0, -0.5, 0.7)
    det = pt.Detection(700.0, 300.0, 3.2, cls=2)
    x, p = pt.initial_track(det, INTR, *pose, pt.default_observation_noise())
    np.testing.assert_allclose(pt.measure(x, INTR, *pose), [700.0, 300.0, 3.2])
    assert np.all(x[3:] == 0.0)
    assert p[3, 3] == p[4, 4] == pt.INIT_VELOCITY_SIGMA**2
    # the position covariance is R seen through the back-projection: H P H^T = R
    h = pt.measurement_jacobian(x, INTR, *pose)
    np.testing.assert_allclose(h @ p @ h.T, pt.default_observation_noise(), rtol=1e-9, atol=1e-9)


def test_walker_seen_from_a_moving_camera_is_tracked_with_accurate_velocity():
    velocity = np.array([0.5, 0.4])
    start = np.array([4.0, -1.0, HEIGHT])
    for seed in range(4):
        rng = np.random.default_rng(seed)
        # a person at constant velocity is modelled best with small accelerations
        tracker = pt.PeopleTracker(INTR, accel_x=0.5, accel_y=0.5)
        for k in range(round(3.0 / DT) + 1):  # 3 s at 15 Hz
            t = k * DT
            # the robot drives and turns: the camera pose changes every step
            pose = camera_pose(0.3 * t, 0.1 * t, 0.2 * math.sin(t))
            tracks = tracker.step([detect(start + np.r_[velocity * t, 0], pose, rng)], pose, DT)
        assert [tr.id for tr in tracks] == [0]
        assert np.linalg.norm(tracks[0].velocity - velocity) < 0.1
        assert np.linalg.norm(tracks[0].position - start - np.r_[velocity * 3.0, 0]) < 0.2


def test_track_survives_a_walker_braking_to_a_stop():
    """The default accelerations let the track follow a stop from 1.2 m/s at 2 m/s^2 (with
    a_x = a_y = 0.5 m/s^2 the gate loses it)."""

    def walked(t):
        if t < 2.0:
            return 1.2 * t
        tb = min(t - 2.0, 0.6)
        return 2.4 + 1.2 * tb - 1.0 * tb * tb

    pose = camera_pose(0.0, 0.0, 0.0)
    for seed in range(4):
        rng = np.random.default_rng(seed)
        tracker = pt.PeopleTracker(INTR)
        for k in range(90):  # 6 s: walk 2 s, brake 0.6 s, stand
            position = [4.0, -1.8 + walked(k * DT), HEIGHT]
            tracks = tracker.step([detect(position, pose, rng)], pose, DT)
        assert [tr.id for tr in tracks] == [0]
        assert np.linalg.norm(tracks[0].velocity) < 0.2


def test_a_track_is_drawn_with_its_last_detections_box_where_it_is_now():
    """track_box: the box of the last paired detection, centred on the track's projection; an
    unobserved track's box moves with its prediction (how Fig. 2.9 counts occluded people)."""
    pose = camera_pose(0.0, 0.0, 0.0)
    tracker = pt.PeopleTracker(INTR)
    position = np.array([4.0, 0.0, HEIGHT])
    for k, size in enumerate([(80.0, 200.0), (90.0, 210.0)]):
        d = detect(position + [0.0, 0.1 * k, 0.0], pose, cls=3)
        (track,) = tracker.step([pt.Detection(d.u, d.v, d.z, 3, width=size[0], height=size[1])],
                                pose, DT)  # fmt: skip
    assert track.box_size == (90.0, 210.0) and track.detected_class == 3
    box = pt.track_box(track, INTR, pose)
    u, v = INTR.project(np.array(pose[1]).T @ (track.position - pose[0]))
    np.testing.assert_allclose(box, [u - 45.0, v - 105.0, u + 45.0, v + 105.0])
    (unseen,) = tracker.step([], pose, DT)  # no detection: predicted on along its velocity
    assert unseen.steps_unobserved == 1 and unseen.box_size == (90.0, 210.0)
    assert pt.track_box(unseen, INTR, pose)[0] != box[0]
    behind = camera_pose(0.0, 0.0, math.pi)
    assert pt.track_box(unseen, INTR, behind) is None
    with pytest.raises(ValueError, match="box size"):
        pt.Detection(100.0, 100.0, 2.0, 0, width=-1.0)


# --- data association -----------------------------------------------------------------------------


def test_crossing_people_keep_their_ids():
    start_a, vel_a = np.array([2.5, -2.0]), np.array([0.3, 0.8])
    start_b, vel_b = np.array([5.2, 2.0]), np.array([-0.3, -0.8])
    times = np.arange(84) * DT  # 5.5 s
    gap = np.linalg.norm((start_b - start_a) + np.outer(times, vel_b - vel_a), axis=1)
    assert 1.0 < gap.min() < 1.2  # paths cross in the image, > 1 m apart at closest approach
    rng = np.random.default_rng(1)
    tracker = pt.PeopleTracker(INTR)
    for t in times:
        pose = camera_pose(0.1 * t, 0.0, 0.05 * math.sin(t))
        a = np.r_[start_a + vel_a * t, HEIGHT]
        b = np.r_[start_b + vel_b * t, HEIGHT]
        dets = [detect(a, pose, rng, cls=0), detect(b, pose, rng, cls=1)]
        tracks = tracker.step(dets, pose, DT)
        by_id = {tr.id: tr for tr in tracks}
        assert sorted(by_id) == [0, 1]
        assert np.linalg.norm(by_id[0].position - a) < 0.5
        assert np.linalg.norm(by_id[1].position - b) < 0.5
    assert by_id[0].class_name == "pedestrian"
    assert by_id[1].class_name == "wheelchair"


def test_euclidean_gate_starts_a_new_track():
    """A detection 1.5 m behind a track passes the Mahalanobis gate (depth sigma 1 m) but not the
    1 m Euclidean gate, so it starts a track; with the gate at 2 m it would have been paired."""
    r = np.diag([10.0**2, 10.0**2, 1.0**2])
    pose = camera_pose(0.0, 0.0, 0.0)
    for max_euclidean, n_tracks in ((pt.MAX_EUCLIDEAN, 2), (2.0, 1)):
        tracker = pt.PeopleTracker(INTR, obs_noise=r, max_euclidean=max_euclidean)
        tracker.step([detect([4.0, 0.0, HEIGHT], pose)], pose, DT)
        tracks = tracker.step([detect([5.5, 0.0, HEIGHT], pose)], pose, DT)
        assert len(tracks) == n_tracks
    # and 0.8 m behind pairs under the default gate
    tracker = pt.PeopleTracker(INTR, obs_noise=r)
    tracker.step([detect([4.0, 0.0, HEIGHT], pose)], pose, DT)
    assert len(tracker.step([detect([4.8, 0.0, HEIGHT], pose)], pose, DT)) == 1


def test_mahalanobis_gate_is_on_the_squared_distance():
    pose = camera_pose(0.0, 0.0, 0.0)
    r = np.diag([1.0, 1.0, 0.01])
    x, p = np.array([4.0, 0.0, HEIGHT, 0.0, 0.0]), np.diag([1e-4, 1e-4, 1e-4, 0.0, 0.0])
    s = pt.measurement_jacobian(x, INTR, *pose) @ p @ pt.measurement_jacobian(x, INTR, *pose).T
    sigma_u = math.sqrt(s[0, 0] + r[0, 0])
    z0 = pt.measure(x, INTR, *pose)
    world = np.array([x[:3]] * 2)  # well inside the Euclidean gate
    # delta = 2.7 sigma in u: delta^2 = 7.3 passes 7.815, delta = 2.9: delta^2 = 8.4 does not
    obs = np.array([z0 + [2.7 * sigma_u, 0, 0], z0 + [2.9 * sigma_u, 0, 0]])
    assert pt.associate(obs, world, [(x, p)], INTR, *pose, r) == [0, None]


def test_observation_goes_to_the_track_of_highest_density():
    pose = camera_pose(0.0, 0.0, 0.0)
    r = pt.default_observation_noise()
    near = np.array([4.0, 0.0, HEIGHT, 0.0, 0.0])
    far = np.array([4.0, 0.3, HEIGHT, 0.0, 0.0])
    p_small = np.diag([0.01, 0.01, 0.01, 0.1, 0.1])
    obs = pt.measure(near + [0, 0.1, 0, 0, 0], INTR, *pose)[None]
    world = np.array([[4.0, 0.1, HEIGHT]])
    assert pt.associate(obs, world, [(far, p_small), (near, p_small)], INTR, *pose, r) == [1]
    assert pt.associate(obs, world, [(near, p_small), (far, p_small)], INTR, *pose, r) == [0]


def test_two_detections_of_one_person_update_one_track_successively():
    pose = camera_pose(0.0, 0.0, 0.0)
    position = [3.0, 0.5, HEIGHT]
    one, two = pt.PeopleTracker(INTR), pt.PeopleTracker(INTR)
    for tracker in (one, two):
        tracker.step([detect(position, pose)], pose, DT)
    rng = np.random.default_rng(3)
    (single,) = one.step([detect(position, pose, rng)], pose, DT)
    (double,) = two.step([detect(position, pose, rng), detect(position, pose, rng)], pose, DT)
    assert double.id == single.id == 0
    assert np.trace(double.covariance[:3, :3]) < np.trace(single.covariance[:3, :3])


def test_track_behind_the_camera_only_predicts():
    pose = camera_pose(0.0, 0.0, 0.0)
    tracker = pt.PeopleTracker(INTR)
    tracker.step([detect([2.0, 0.0, HEIGHT], pose)], pose, DT)
    turned = camera_pose(0.0, 0.0, math.pi)  # the robot turned round: the track is behind it
    tracks = tracker.step([detect([-2.0, 0.0, HEIGHT], turned)], turned, DT)
    assert [tr.steps_unobserved for tr in tracks] == [1, 0]


# --- deletion -----------------------------------------------------------------------------------


def test_unobserved_track_is_deleted_when_its_position_sigma_exceeds_4_m():
    """With a miss likelihood equal in every state (and no class transitions) the HMM never
    turns to background, so the position rule alone deletes; it does so the step sigma_xy first
    exceeds 4 m, propagated here independently of the module."""
    n = pt.N_STATES
    m = np.full((n, n), 0.025)
    np.fill_diagonal(m, 0.8)
    m[:, pt.BACKGROUND] = 0.1
    m[pt.BACKGROUND, : pt.BACKGROUND] = 0.18
    tracker = pt.PeopleTracker(INTR, measurement=m, transition=np.eye(n))
    pose = camera_pose(0.0, 0.0, 0.0)
    (track,) = tracker.step([detect([4.0, 0.0, HEIGHT], pose)], pose, DT)
    cov = track.covariance.copy()
    f = np.eye(5)
    f[0, 3] = f[1, 4] = DT
    gamma = np.array([[DT**2 / 2, 0], [0, DT**2 / 2], [0, 0], [DT, 0], [0, DT]])
    q = gamma @ np.diag([pt.DEFAULT_ACCEL**2] * 2) @ gamma.T
    q[2, 2] = pt.DEFAULT_SIGMA_Z**2
    expected_steps = 0
    while math.sqrt(np.linalg.eigvalsh(cov[:2, :2]).max()) <= pt.MAX_POSITION_SIGMA:
        cov = f @ cov @ f.T + q
        expected_steps += 1
    assert 40 < expected_steps < 100  # a few seconds of prediction
    for step in range(1, expected_steps + 1):
        tracks = tracker.step([], pose, DT)
        assert len(tracks) == (0 if step == expected_steps else 1), step
        if tracks:
            assert tracks[0].most_likely_class == 0
            assert tracks[0].steps_unobserved == step


def test_unobserved_track_is_deleted_when_background_dominates():
    """With the default HMM, missed frames are background observations: a well-observed track
    dies on its third missed frame in a row, a track seen once on its second (DEFAULT_STAY's
    comment), long before its position sigma nears 4 m (that rule is disabled here)."""
    pose = camera_pose(0.0, 0.0, 0.0)
    rng = np.random.default_rng(4)
    for observed, lives in ((30, 3), (1, 2)):
        tracker = pt.PeopleTracker(INTR, max_position_sigma=1e9)
        for _ in range(observed):
            tracks = tracker.step([detect([4.0, 0.0, HEIGHT], pose, rng, cls=3)], pose, DT)
        assert tracks[0].most_likely_class == 3
        history = [tracker.step([], pose, DT) for _ in range(lives)]
        assert [len(t) for t in history] == [1] * (lives - 1) + [0]
        for (track,) in history[:-1]:
            assert track.most_likely_state == 3 and track.position_sigma < 0.5


def test_position_sigma_is_the_larger_eigenvalue_of_the_xy_block():
    c, s = math.cos(0.6), math.sin(0.6)
    rot = np.array([[c, -s], [s, c]])
    cov = np.zeros((5, 5))
    cov[:2, :2] = rot @ np.diag([17.0, 1.0]) @ rot.T  # sigma 4.12 along one axis, 1 across
    cov[2, 2] = 100.0  # the height does not count
    assert pt.position_sigma(cov) == pytest.approx(math.sqrt(17.0))
    assert pt.position_sigma(cov) > pt.MAX_POSITION_SIGMA  # mean-variance sigma (3 m) would not


# --- HMM ----------------------------------------------------------------------------------------


def _confusion_counts_70() -> np.ndarray:
    """Per 100 examples of each class: 70 right, 10 missed, 5 as each other class; background:
    5 false detections of each class, 75 nothing."""
    n = pt.N_STATES
    counts = np.full((n, n), 5.0)
    np.fill_diagonal(counts, 70.0)
    counts[: pt.BACKGROUND, pt.BACKGROUND] = 10.0
    counts[pt.BACKGROUND, pt.BACKGROUND] = 75.0
    return counts


def test_hmm_converges_to_the_true_class():
    """Detections right 70 % of the time: after 10 frames the filtered class is right in at least
    95 % of the frames (the thesis' robot: 92.9 %, Sec. 2.4.4), and the belief is a distribution."""
    m = pt.measurement_model(_confusion_counts_70())
    t = pt.transition_model()
    true_class = pt.CLASSES.index("crutches")
    right = []
    for seed in range(10):
        rng = np.random.default_rng(seed)
        belief = np.full(pt.N_STATES, 1.0 / pt.N_STATES)
        for step in range(100):
            observed = rng.choice(pt.N_STATES, p=m[true_class])
            belief = pt.hmm_update(belief, observed, m, t)
            assert belief.sum() == pytest.approx(1.0, abs=1e-12)
            assert np.all(belief > 0.0)
            if step >= 10:
                right.append(int(np.argmax(belief)) == true_class)
    assert np.mean(right) >= 0.95
    raw = m[true_class, true_class]  # what a single detection gets right
    assert raw < 0.7


def test_missed_observation_pushes_towards_background():
    m = pt.measurement_model(_confusion_counts_70())
    belief = np.full(pt.N_STATES, 1.0 / pt.N_STATES)
    for _ in range(3):
        belief = pt.hmm_correct(belief, 1, m)
    missed = pt.hmm_correct(belief, pt.BACKGROUND, m)
    assert missed[pt.BACKGROUND] > belief[pt.BACKGROUND]
    assert missed[1] < belief[1]
    assert missed.sum() == pytest.approx(1.0)


def test_measurement_model_is_the_dirichlet_smoothed_confusion():
    counts = _confusion_counts_70()
    counts[0, 3] = 0.0  # an unobserved confusion
    m = pt.measurement_model(counts, prior=1.0)
    np.testing.assert_allclose(m.sum(axis=1), 1.0)
    assert m[0, 3] == pytest.approx(1.0 / (counts[0].sum() + pt.N_STATES))
    assert m[2, 2] == pytest.approx(71.0 / 106.0)
    np.testing.assert_allclose(pt.measurement_model(np.zeros((6, 6))), 1.0 / 6.0)


def test_transition_model():
    default = pt.transition_model()
    np.testing.assert_allclose(default.sum(axis=1), 1.0)
    assert np.all(np.diag(default) == pt.DEFAULT_STAY)
    assert default[0, 1] == pytest.approx((1.0 - pt.DEFAULT_STAY) / 5.0)
    counts = np.eye(6) * 994.0
    counts[3, 0] = 6.0  # crutches -> pedestrian seen six times
    t = pt.transition_model(counts, prior=1.0)
    assert t[3, 0] == pytest.approx(7.0 / 1006.0)
    assert t[1, 4] == pytest.approx(1.0 / 1000.0)  # unobserved but possible


def test_observation_noise_is_the_residual_covariance():
    rng = np.random.default_rng(5)
    true_r = np.array([[64.0, 10.0, 0.5], [10.0, 36.0, 0.0], [0.5, 0.0, 0.09]])
    labels = rng.uniform([0, 0, 1], [960, 540, 8], size=(20000, 3))
    residuals = rng.multivariate_normal([3.0, -2.0, 0.1], true_r, size=20000)  # biased
    r = pt.observation_noise(labels + residuals, labels)
    np.testing.assert_allclose(r, true_r, rtol=0.05, atol=0.02)
    small = residuals[:7]
    centred = small - small.mean(axis=0)
    np.testing.assert_allclose(
        pt.observation_noise(labels[:7] + small, labels[:7]), centred.T @ centred / 6
    )


# --- the tracker as a whole ---------------------------------------------------------------------


def test_deterministic_and_reset():
    pose = camera_pose(0.0, 0.0, 0.0)

    def run(tracker):
        out = []
        for k in range(10):
            dets = [pt.Detection(480 + 3 * k, 300, 3.0, cls=1), pt.Detection(200, 280, 5.0, 4)]
            out.append(tracker.step(dets, pose, DT))
        return out

    a, b = pt.PeopleTracker(INTR), pt.PeopleTracker(INTR)
    first = run(a)
    for ta, tb in zip(first, run(b), strict=True):
        for x, y in zip(ta, tb, strict=True):
            assert x.id == y.id
            np.testing.assert_array_equal(x.state, y.state)
            np.testing.assert_array_equal(x.class_probabilities, y.class_probabilities)
    assert [t.id for t in first[-1]] == [0, 1]
    assert first[-1][0].age == 9 and first[-1][0].steps_unobserved == 0
    a.reset()
    assert a.tracks == []
    again = run(a)
    np.testing.assert_array_equal(again[-1][0].state, first[-1][0].state)
    with pytest.raises(ValueError):
        first[-1][0].state[0] = 1.0  # snapshots are read-only


@pytest.mark.parametrize(
    "make",
    [
        lambda: pt.Detection(float("nan"), 100.0, 2.0, 0),
        lambda: pt.Detection(100.0, 100.0, -1.0, 0),
        lambda: pt.Detection(100.0, 100.0, 2.0, pt.BACKGROUND),
        lambda: pt.Detection(100.0, 100.0, 2.0, 0, score=float("inf")),
        lambda: pt.PeopleTracker(INTR).step([], camera_pose(0, 0, 0), 0.0),
        lambda: pt.PeopleTracker(INTR).step([], camera_pose(0, 0, 0), float("nan")),
        lambda: pt.PeopleTracker(INTR).step([], (np.zeros(2), np.eye(3)), DT),
        lambda: pt.PeopleTracker(INTR).step([], (np.zeros(3), 2.0 * np.eye(3)), DT),
        lambda: pt.PeopleTracker(INTR).step([(480, 270, 2.0, 0)], camera_pose(0, 0, 0), DT),
        lambda: pt.PeopleTracker(INTR, measurement=np.full((5, 5), 0.2)),
        lambda: pt.PeopleTracker(INTR, obs_noise=np.eye(2)),
        lambda: pt.measurement_model(np.ones((5, 6))),
        lambda: pt.measurement_model(-np.ones((6, 6))),
        lambda: pt.transition_model(np.ones((6, 5))),
        lambda: pt.observation_noise(np.zeros((10, 2)), np.zeros((10, 2))),
        lambda: pt.turn_rate([float("nan"), 0.0], 1.0),
        lambda: pt.guidance_speed(0.3, 1.0, 1.5, 0.5, v_min=0.6, v_max=0.5),
    ],
)
def test_bad_input_raises_value_error(make):
    with pytest.raises(ValueError):
        make()


# --- guidance (Sec. 2.4.4) ------------------------------------------------------------------------


def test_turn_rate_turns_the_rear_camera_towards_a_person_behind_left():
    # behind-left (x < 0, y > 0): the rear camera must pan right, i.e. the base turns clockwise
    assert pt.turn_rate([-2.0, 1.0], k_omega=1.0) == pytest.approx(-math.atan(1.0 / 2.0))
    assert pt.turn_rate([-2.0, -1.0], k_omega=1.0) == pytest.approx(math.atan(1.0 / 2.0))
    assert pt.turn_rate([-2.0, 0.0], k_omega=1.0) == 0.0
    # in front-left the short way round is still clockwise (a plain arctan flips sign here)
    assert pt.turn_rate([1.0, 1.0], k_omega=1.0) == pytest.approx(-0.75 * math.pi)
    # closed loop: the rear camera ends up pointing at the person
    person = np.array([-2.0, 1.5, HEIGHT])
    yaw = 0.0
    for _ in range(500):  # 10 s at 50 Hz: the bearing decays as exp(-k t)
        c, s = math.cos(yaw), math.sin(yaw)
        in_robot = np.array([[c, s], [-s, c]]) @ person[:2]
        yaw += pt.turn_rate(in_robot, k_omega=1.0) * 0.02
    rear = camera_pose(0.0, 0.0, yaw + math.pi)
    optical = world_to_optical(person, *rear)
    assert optical[2] > 0 and abs(optical[0] / optical[2]) < 1e-3


def test_guidance_speed_follows_eq_2_23_and_is_clamped():
    assert pt.guidance_speed(0.3, 1.7, 1.5, 0.5) == pytest.approx(0.2)  # too far: slow down
    assert pt.guidance_speed(0.3, -1.7, 1.5, 0.5) == pytest.approx(0.2)  # |x| (behind)
    assert pt.guidance_speed(0.3, 1.3, 1.5, 0.5) == pytest.approx(0.4)  # close: speed up
    assert pt.guidance_speed(0.45, 0.5, 1.5, 0.5) == pt.V_MAX_GUIDANCE == 0.5
    assert pt.guidance_speed(0.1, 3.0, 1.5, 0.5) == 0.0
    assert pt.guidance_target(1.8) == pytest.approx(2.0)
    assert pt.initial_guidance_speed(0) == pt.V0_PEDESTRIAN == 0.4
    assert pt.initial_guidance_speed(pt.CLASSES.index("walking_frame")) == pt.V0_MOBILITY_AID


def test_class_order_is_the_one_of_the_scenes_and_the_dataset():
    """One class tuple (canny_twin.mobility_classes) for people, dataset and tracker: the
    detector's class indices mean the same thing everywhere."""
    from canny_twin import mobility_classes
    from canny_twin.scenes import mobility_aids

    assert pt.CLASSES is mobility_classes.CLASSES is mobility_aids.CLASSES
    assert len(mobility_classes.CLASSES) + 1 == pt.N_STATES
