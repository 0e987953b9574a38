"""Probabilistic position, velocity and class estimation of thesis Sec. 2.3.2 (Eq. 2.4-2.17,
Table 2.1), and the person guidance laws of Sec. 2.4.4 (Eq. 2.22, 2.23).

The detector (Sec. 2.3.1) reports, per person and frame, the image centre of the bounding box,
the regressed centroid depth and a mobility-aids class (:class:`Detection`). The tracker keeps
one track per perceived person, each with two filters:

* an extended Kalman filter on the world-frame state ``(x, y, z, xdot, ydot)``: constant velocity
  on the ground plane (``F``, Eq. 2.4), piecewise white accelerations and a height error as
  process noise (``Q = Gamma w w^T Gamma^T``, Eq. 2.5-2.8), and the measurement function
  ``h(x) = (project(world_to_optical(x[:3])), depth)`` (Eq. 2.9-2.13) with its analytic Jacobian.
  The observation noise ``R`` is the covariance of detection-minus-label residuals (Eq. 2.14,
  :func:`observation_noise`);
* a hidden Markov model over the five classes plus background (Eq. 2.17), whose measurement
  model is the detector's row-normalised confusion matrix and whose transition model the counted
  class transitions, both with a Dirichlet prior so that nothing possible has probability zero
  (:func:`measurement_model`, :func:`transition_model`).

Data association (Eq. 2.15, 2.16) gates each observation by the Euclidean distance of its
back-projection to a track's predicted position and by the squared Mahalanobis distance of its
innovation, then pairs it to the gated track of highest innovation density; tracks paired with
several observations are updated with each in turn, unpaired observations start tracks, tracks
without an observation only predict and see a background observation in their HMM. A track is
deleted when its ground-plane position standard deviation exceeds 4 m or background is its most
probable class (Table 2.1).

The Mahalanobis gate of Table 2.1 is a 95 % one, so with residuals that really are Gaussian with
covariance R it rejects about 3 % of true detections (measured on a steady walker, for whom Q is
generous); each starts a rival track, and since a missed frame is a background observation the
person's own track dies after a few frames if the rival wins the next ones. Where the residuals
have outliers (Fig. 2.7 shows strong depth outliers), R from Eq. 2.14 is wider than their
Gaussian core and such rejections are rarer; an R tuned down to the core brings them back.

The camera geometry (intrinsics, projection, optical frame) is :mod:`canny_twin.robot.camera`'s;
the caller composes the optical frame's world pose from odometry and the mount (Eq. 2.10), so the
tracker works unchanged on a real robot log. Everything here is deterministic: no random numbers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from canny_twin.mobility_classes import CLASSES
from canny_twin.robot.camera import Intrinsics, optical_to_world, world_to_optical

FloatArray = NDArray[np.float64]

__all__ = [
    "BACKGROUND",
    "CLASSES",
    "DEFAULT_ACCEL",
    "DEFAULT_DEPTH_SIGMA",
    "DEFAULT_PIXEL_SIGMA",
    "DEFAULT_SIGMA_Z",
    "DEFAULT_STAY",
    "DIRICHLET_PRIOR",
    "INIT_VELOCITY_SIGMA",
    "MAX_EUCLIDEAN",
    "MAX_MAHALANOBIS",
    "MAX_POSITION_SIGMA",
    "N_STATES",
    "STATE_NAMES",
    "TARGET_OFFSET",
    "V0_MOBILITY_AID",
    "V0_PEDESTRIAN",
    "V_MAX_GUIDANCE",
    "Detection",
    "PeopleTracker",
    "Track",
    "track_box",
    "associate",
    "default_measurement_model",
    "default_observation_noise",
    "ekf_update",
    "guidance_speed",
    "guidance_target",
    "hmm_correct",
    "hmm_predict",
    "hmm_update",
    "initial_guidance_speed",
    "initial_track",
    "measure",
    "measurement_jacobian",
    "measurement_model",
    "noise_gain",
    "observation_noise",
    "position_sigma",
    "process_noise",
    "transition_matrix",
    "transition_model",
    "turn_rate",
]

# --- classes (Sec. 2.3.2: five mobility-aids classes and background) -----------------------------
#: The HMM's sixth state, and the "observation" of a track that no detection was paired with.
BACKGROUND = len(CLASSES)
N_STATES = len(CLASSES) + 1
STATE_NAMES = (*CLASSES, "background")

# --- Table 2.1 ------------------------------------------------------------------------------------
#: Max. Euclidean distance d, m, between a detection's back-projection and a predicted position.
MAX_EUCLIDEAN = 1.0
#: Max. Mahalanobis distance delta of Table 2.1. 7.815 is the 95 % quantile of the chi-square
#: distribution with 3 degrees of freedom (the dimension of z), so it gates the *squared*
#: distance delta^2 of Eq. 2.15, not its square root.
MAX_MAHALANOBIS = 7.815
#: Max. position uncertainty sigma_xy, m (a track beyond it is deleted).
MAX_POSITION_SIGMA = 4.0

# --- EKF defaults (the thesis gives no values; the reasons are ours) ------------------------------
#: Acceleration standard deviation a_x = a_y of Eq. 2.6, m/s^2 (held over each step, Labbe's
#: piecewise white noise). People stop and start while being guided (Sec. 2.4.4): a walker
#: brakes from 1.2 m/s to standstill at about 2 m/s^2, and the track must survive it. 1 m/s^2
#: does (a test checks it); 0.5 m/s^2 loses such a stop in the Mahalanobis gate. The price is
#: velocity noise: at 15 Hz the filter lets the velocity change by a sqrt(dt * 1 s) = 0.26 m/s
#: within a second (1 sigma), so a constant walker's velocity estimate is noisier.
DEFAULT_ACCEL = 1.0
#: Height error sigma_z of Eq. 2.6, m per filter step (Gamma passes it straight into z): the
#: centroid height changes little (gait bobbing of a few cm, someone sitting down over seconds);
#: 2 cm per step at 15 Hz lets the height drift by ~8 cm in a second.
DEFAULT_SIGMA_Z = 0.02
#: Default observation noise of the bounding-box centre, px (1 sigma, u and v). A stand-in until
#: R is measured with :func:`observation_noise`: a tenth of a standing person's box width
#: (about 100 px at 3 m in the 960 x 540 image).
DEFAULT_PIXEL_SIGMA = 10.0
#: Default observation noise of the regressed centroid depth, m (1 sigma). The thesis plots the
#: depth errors (Fig. 2.7) without tabulating them; 0.3 m lies inside the 0.5 m depth threshold
#: at which Table 2.2 counts a detection as correct. Measure it with :func:`observation_noise`.
DEFAULT_DEPTH_SIGMA = 0.3
#: Initial velocity standard deviation of a new track, m/s per axis: a new track starts at rest
#: (nothing is known about its motion), and 1 m/s covers walking speeds within about 1.4 sigma.
INIT_VELOCITY_SIGMA = 1.0
#: Tracks whose predicted position lies less than this in front of the camera (optical z, m) are
#: not gated: the projection of Eq. 2.12/2.13 is undefined behind the camera and ill-conditioned
#: just in front of it. They only predict until the camera sees them again or they are deleted.
MIN_TRACK_DEPTH = 0.1

# --- HMM defaults ---------------------------------------------------------------------------------
#: Dirichlet pseudo-count added to every cell of counted confusions and transitions (add-one, the
#: uniform Dirichlet prior): it gives unobserved but possible confusions and transitions a small
#: probability (Sec. 2.3.2) and vanishes against the thousands of counted frames of a dataset.
DIRICHLET_PRIOR = 1.0
#: Self-transition probability of the default transition model (no counts given); the rest is
#: spread evenly over the other five states. Classes change rarely (a patient swapping crutches
#: for a wheelchair takes minutes, Sec. 2.3.2), but the leak must not be too small: it bounds how
#: certain a track can become, and so how many frames it takes to turn a wrong class, or to let
#: background win when a person leaves. 0.98 at 15 Hz is an expected dwell of 50 frames (3.3 s);
#: with the default measurement model a well-observed track is deleted after 3 missed frames
#: in a row (0.2 s), one seen once after 2.
DEFAULT_STAY = 0.98
#: Default measurement model (no confusion counts given): a person is detected as her or his
#: class with probability DEFAULT_HIT (Table 2.2's class APs lie between about 0.67 and 0.99),
#: missed with DEFAULT_MISS, and confused with each other class evenly with the rest; background
#: (a frame region without a person) yields a false detection of each class with
#: DEFAULT_FALSE_ALARM.
DEFAULT_HIT = 0.8
DEFAULT_MISS = 0.1
DEFAULT_FALSE_ALARM = 0.01


# --- guidance (Sec. 2.4.4) ------------------------------------------------------------------------
V0_PEDESTRIAN = 0.4  # m/s, initial guidance speed for a pedestrian
V0_MOBILITY_AID = 0.2  # m/s, initial guidance speed for a person with a mobility aid
#: Added to the distance at which the person approached the robot to give the target d_p, m
#: ("to account for the robot driving ahead").
TARGET_OFFSET = 0.2
V_MAX_GUIDANCE = 0.5  # m/s, the upper clamp of Eq. 2.23 (the lower is 0)

_POSE_TOL = 1e-6  # allowed deviation of a rotation matrix from orthonormality
_LOG_2PI_3 = 3.0 * math.log(2.0 * math.pi)


# --- detections ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Detection:
    """One detected person (Sec. 2.3.1): box centre (u, v) px, centroid depth z (the ``c z_p``
    of Eq. 2.1, m, along the optical axis), class index into :data:`CLASSES` and the detector's
    score. The score is carried for the caller's thresholding only: the HMM uses the confusion
    statistics instead, because the network's softmax is over-confident (Sec. 2.3.2)."""

    u: float
    v: float
    z: float
    cls: int
    score: float = 1.0
    width: float = 0.0
    """Box width and height, px: carried for the caller's evaluation in the image (a track
    reports its last paired detection's, :func:`track_box`); the filters do not use them."""
    height: float = 0.0

    def __post_init__(self) -> None:
        for name in ("u", "v", "z", "score", "width", "height"):
            value = getattr(self, name)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"Detection.{name} must be a number, got {value!r}") from None
            if not math.isfinite(value):
                raise ValueError(f"Detection.{name} must be finite, got {value}")
            object.__setattr__(self, name, value)
        if self.z <= 0.0:
            raise ValueError(f"Detection.z (centroid depth) must be > 0 m, got {self.z}")
        if self.width < 0.0 or self.height < 0.0:
            raise ValueError(
                f"Detection box size must be >= 0 px, got {self.width} x {self.height}"
            )
        cls = self.cls
        if isinstance(cls, bool) or not isinstance(cls, (int, np.integer)):
            raise ValueError(f"Detection.cls must be an int class index, got {cls!r}")
        if not 0 <= int(cls) < len(CLASSES):
            raise ValueError(
                f"Detection.cls must be in 0..{len(CLASSES) - 1} ({', '.join(CLASSES)}), got {cls}"
            )
        object.__setattr__(self, "cls", int(cls))

    @property
    def z_vector(self) -> FloatArray:
        """The observation z = (u, v, depth) of Eq. 2.9."""
        return np.array([self.u, self.v, self.z])


# --- EKF model (Eq. 2.4-2.13) -------------------------------------------------------------------


def _check_dt(dt: float) -> float:
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be a finite time step > 0 s, got {dt}")
    return dt


def transition_matrix(dt: float) -> FloatArray:
    """F of Eq. 2.4: constant velocity on the ground plane, constant height."""
    dt = _check_dt(dt)
    f = np.eye(5)
    f[0, 3] = f[1, 4] = dt
    return f


def noise_gain(dt: float) -> FloatArray:
    """Gamma of Eq. 2.7 (5 x 3): how the accelerations and the height error enter the state."""
    dt = _check_dt(dt)
    g = np.zeros((5, 3))
    g[0, 0] = g[1, 1] = 0.5 * dt * dt
    g[2, 2] = 1.0
    g[3, 0] = g[4, 1] = dt
    return g


def process_noise(
    dt: float,
    accel_x: float = DEFAULT_ACCEL,
    accel_y: float = DEFAULT_ACCEL,
    sigma_z: float = DEFAULT_SIGMA_Z,
) -> FloatArray:
    """Q = Gamma w w^T Gamma^T of Eq. 2.8, with w = diag(a_x, a_y, sigma_z) (Eq. 2.6)."""
    for name, value in (("accel_x", accel_x), ("accel_y", accel_y), ("sigma_z", sigma_z)):
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{name} must be finite and >= 0, got {value}")
    g = noise_gain(dt)
    w = np.diag([accel_x, accel_y, sigma_z])
    return g @ w @ w.T @ g.T


def _check_state(state: np.ndarray) -> FloatArray:
    x = np.asarray(state, dtype=float)
    if x.shape != (5,):
        raise ValueError(f"state must have shape (5,) = (x, y, z, xdot, ydot), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"state must be finite, got {x}")
    return x


def measure(state: np.ndarray, intr: Intrinsics, pos: np.ndarray, rot: np.ndarray) -> FloatArray:
    """h(x) of Eq. 2.9: the state's position in the optical frame (Eq. 2.11) projected into the
    image (Eq. 2.12/2.13), plus its depth along the optical axis: (u px, v px, z m)."""
    p = world_to_optical(_check_state(state)[:3], pos, rot)
    return np.array([*intr.project(p), p[2]])


def measurement_jacobian(
    state: np.ndarray, intr: Intrinsics, pos: np.ndarray, rot: np.ndarray
) -> FloatArray:
    """H = dh/dx (3 x 5) of :func:`measure`, analytic: the pinhole's derivative times rot^T (the
    world -> optical rotation); the velocity does not enter h."""
    p = world_to_optical(_check_state(state)[:3], pos, rot)
    x, y, z = p
    if z <= 0.0:
        raise ValueError(f"the state lies behind the camera (optical z = {z:.3f} m)")
    d_proj = np.array(
        [
            [intr.fx / z, 0.0, -intr.fx * x / (z * z)],
            [0.0, intr.fy / z, -intr.fy * y / (z * z)],
            [0.0, 0.0, 1.0],
        ]
    )
    h = np.zeros((3, 5))
    h[:, :3] = d_proj @ np.asarray(rot, dtype=float).T
    return h


def _check_noise(r: np.ndarray) -> FloatArray:
    r = np.asarray(r, dtype=float)
    if r.shape != (3, 3):
        raise ValueError(f"the observation noise R must be 3 x 3, got shape {r.shape}")
    if not np.all(np.isfinite(r)):
        raise ValueError("the observation noise R must be finite")
    if not np.allclose(r, r.T, rtol=1e-9, atol=1e-12):
        raise ValueError("the observation noise R must be symmetric")
    if np.linalg.eigvalsh(r).min() <= 0.0:
        raise ValueError("the observation noise R must be positive definite")
    return r


def default_observation_noise() -> FloatArray:
    """R from DEFAULT_PIXEL_SIGMA and DEFAULT_DEPTH_SIGMA, uncorrelated."""
    return np.diag([DEFAULT_PIXEL_SIGMA**2, DEFAULT_PIXEL_SIGMA**2, DEFAULT_DEPTH_SIGMA**2])


def observation_noise(detections_z: np.ndarray, labels_z: np.ndarray) -> FloatArray:
    """R of Sec. 2.3.2: the covariance of the residual matrix A = [z^(k) - zhat^(k)] (Eq. 2.14).

    ``detections_z`` and ``labels_z`` are (N, 3) arrays of paired detections and labels
    (u px, v px, centroid depth m). As a covariance, the mean residual (the detector's bias) is
    removed; the estimate is the unbiased one (divisor N - 1).
    """
    z = np.asarray(detections_z, dtype=float)
    zhat = np.asarray(labels_z, dtype=float)
    if z.ndim != 2 or z.shape[1] != 3 or z.shape != zhat.shape:
        raise ValueError(
            f"detections_z and labels_z must both have shape (N, 3), got {z.shape} and {zhat.shape}"
        )
    if z.shape[0] < 4:
        raise ValueError(f"a 3 x 3 covariance needs at least 4 pairs, got {z.shape[0]}")
    if not (np.all(np.isfinite(z)) and np.all(np.isfinite(zhat))):
        raise ValueError("detections_z and labels_z must be finite")
    a = (z - zhat).T  # Eq. 2.14: one column per detection-label pair
    r = np.cov(a)
    if np.linalg.eigvalsh(r).min() <= 0.0:
        raise ValueError("the residuals are degenerate: their covariance is not positive definite")
    return r


def initial_track(
    detection: Detection,
    intr: Intrinsics,
    pos: np.ndarray,
    rot: np.ndarray,
    obs_noise: np.ndarray,
    velocity_sigma: float = INIT_VELOCITY_SIGMA,
) -> tuple[FloatArray, FloatArray]:
    """State and covariance of a track started from ``detection``: its back-projection
    (Eq. 2.1/2.2) in the world, at rest. The position covariance is R carried through the
    back-projection's Jacobian (the detection's own uncertainty, in the world frame), the
    velocity covariance ``velocity_sigma^2 I`` and uncorrelated with the position."""
    r = _check_noise(obs_noise)
    uv = np.array([detection.u, detection.v])
    point = optical_to_world(intr.backproject(uv, detection.z), pos, rot)
    # d(optical point)/d(u, v, z) of Eq. 2.1/2.2, then rotated into the world
    g = np.array(
        [
            [detection.z / intr.fx, 0.0, (detection.u - intr.ox) / intr.fx],
            [0.0, detection.z / intr.fy, (detection.v - intr.oy) / intr.fy],
            [0.0, 0.0, 1.0],
        ]
    )
    g = np.asarray(rot, dtype=float) @ g
    cov = np.zeros((5, 5))
    cov[:3, :3] = g @ r @ g.T
    cov[3, 3] = cov[4, 4] = velocity_sigma**2
    return np.array([*point, 0.0, 0.0]), cov


def ekf_update(
    state: np.ndarray,
    cov: np.ndarray,
    z: np.ndarray,
    intr: Intrinsics,
    pos: np.ndarray,
    rot: np.ndarray,
    obs_noise: np.ndarray,
) -> tuple[FloatArray, FloatArray]:
    """One EKF correction with the observation z = (u, v, depth), linearised at ``state``.

    The covariance uses Joseph's form, (I - K H) P (I - K H)^T + K R K^T, which stays symmetric
    and positive definite under rounding where the short form (I - K H) P need not: a track can
    be corrected many times in a row.
    """
    x = _check_state(state)
    p = np.asarray(cov, dtype=float)
    h = measurement_jacobian(x, intr, pos, rot)
    s = h @ p @ h.T + obs_noise
    k = np.linalg.solve(s, h @ p).T  # P H^T S^-1 (S and P symmetric)
    x = x + k @ (np.asarray(z, dtype=float) - measure(x, intr, pos, rot))
    a = np.eye(5) - k @ h
    p = a @ p @ a.T + k @ obs_noise @ k.T
    return x, 0.5 * (p + p.T)


def position_sigma(cov: np.ndarray) -> float:
    """The position standard deviation of the deletion rule (Table 2.1's sigma_xy): the square
    root of the larger eigenvalue of the ground-plane (x, y) block of the covariance, the
    standard deviation along the track's least certain horizontal direction. (The height is
    left out: it is not what loses a person.)"""
    c = np.asarray(cov, dtype=float)
    return float(math.sqrt(max(np.linalg.eigvalsh(c[:2, :2]).max(), 0.0)))


# --- data association (Eq. 2.15, 2.16) ------------------------------------------------------------


def associate(
    observations: np.ndarray,
    observations_world: np.ndarray,
    predictions: Sequence[tuple[np.ndarray, np.ndarray]],
    intr: Intrinsics,
    pos: np.ndarray,
    rot: np.ndarray,
    obs_noise: np.ndarray,
    max_euclidean: float = MAX_EUCLIDEAN,
    max_mahalanobis: float = MAX_MAHALANOBIS,
) -> list[int | None]:
    """Pair each observation with a track: the index into ``predictions`` (predicted state and
    covariance per track) or None where no track passes both gates.

    Gates: the Euclidean distance between the observation's back-projection
    (``observations_world``, (N, 3)) and the track's predicted 3-D position at most
    ``max_euclidean``, and the squared Mahalanobis distance delta^2 of Eq. 2.15 at most
    ``max_mahalanobis``. Among the gated tracks the one of highest density p_ij (Eq. 2.16) wins
    (compared as log densities; ties go to the lower track index). Observations are paired
    independently, so several may go to one track.
    """
    z = np.asarray(observations, dtype=float).reshape(-1, 3)
    world = np.asarray(observations_world, dtype=float).reshape(-1, 3)
    if len(z) != len(world):
        raise ValueError(f"{len(z)} observations but {len(world)} back-projections")
    n_obs = len(z)
    best_log_p = np.full(n_obs, -np.inf)
    pairing: list[int | None] = [None] * n_obs
    for j, (x, p) in enumerate(predictions):
        x = np.asarray(x, dtype=float)
        if world_to_optical(x[:3], pos, rot)[2] < MIN_TRACK_DEPTH:
            continue  # behind (or at) the camera: h is undefined there
        h = measurement_jacobian(x, intr, pos, rot)
        s = h @ np.asarray(p, dtype=float) @ h.T + obs_noise
        s_inv = np.linalg.inv(s)
        _, log_det = np.linalg.slogdet(s)
        innovation = z - measure(x, intr, pos, rot)  # v_ij of Eq. 2.15, one row per observation
        delta2 = np.einsum("ni,ij,nj->n", innovation, s_inv, innovation)
        distance = np.linalg.norm(world - x[:3], axis=1)
        log_p = -0.5 * (delta2 + log_det + _LOG_2PI_3)  # log of Eq. 2.16
        gated = (distance <= max_euclidean) & (delta2 <= max_mahalanobis)
        for i in np.flatnonzero(gated & (log_p > best_log_p)):
            best_log_p[i] = log_p[i]
            pairing[i] = j
    return pairing


# --- HMM (Eq. 2.17) -------------------------------------------------------------------------------


def _states_square(matrix: np.ndarray, name: str, what: str) -> FloatArray:
    """``matrix`` as a float N_STATES x N_STATES array of finite values >= 0 (ValueError naming
    ``name`` and ``what`` it holds otherwise)."""
    m = np.asarray(matrix, dtype=float)
    if m.shape != (N_STATES, N_STATES):
        raise ValueError(
            f"{name} must be {N_STATES} x {N_STATES} (the {len(CLASSES)} classes + background), "
            f"got shape {m.shape}"
        )
    if not np.all(np.isfinite(m)) or m.min() < 0.0:
        raise ValueError(f"{name} must be finite, non-negative {what}")
    return m


def _check_stochastic(matrix: np.ndarray, name: str) -> FloatArray:
    m = _states_square(matrix, name, "probabilities")
    if not np.allclose(m.sum(axis=1), 1.0, atol=1e-9):
        raise ValueError(f"the rows of {name} must sum to 1, got {m.sum(axis=1)}")
    return m


def _dirichlet_rows(counts: np.ndarray, prior: float | np.ndarray, name: str) -> FloatArray:
    c = _states_square(counts, name, "counts")
    a = np.broadcast_to(np.asarray(prior, dtype=float), c.shape)
    if not np.all(np.isfinite(a)) or a.min() <= 0.0:
        raise ValueError(f"the Dirichlet prior must be > 0 everywhere, got {prior}")
    post = c + a
    return post / post.sum(axis=1, keepdims=True)


def measurement_model(
    confusion_counts: np.ndarray, prior: float | np.ndarray = DIRICHLET_PRIOR
) -> FloatArray:
    """p(c'|c) of Eq. 2.17: the row-normalised confusion matrix, M[c, c'] (rows: true state,
    columns: detected class, column BACKGROUND = missed), from 6 x 6 counts plus a Dirichlet
    prior (pseudo-counts, a scalar or 6 x 6) so that no entry is zero.

    Row BACKGROUND counts the false detections of each class and, in its last cell, "no
    detection where there is no person". That cell cannot be counted from detections alone: give
    the number of background proposals or frames scored, since it sets how strongly a missed
    frame argues for background (it is the numerator of the miss likelihood ratio).
    """
    return _dirichlet_rows(confusion_counts, prior, "the confusion matrix")


def transition_model(
    counts: np.ndarray | None = None,
    prior: float | np.ndarray = DIRICHLET_PRIOR,
    stay: float = DEFAULT_STAY,
) -> FloatArray:
    """p(c_t|c_{t-1}) of Eq. 2.17, T[c_prev, c_next]: counted transitions (6 x 6) plus a Dirichlet
    prior, row-normalised. Without counts, the default: ``stay`` on the diagonal and the rest
    spread evenly (see DEFAULT_STAY for why 0.98)."""
    if counts is None:
        if not 0.0 < stay <= 1.0:
            raise ValueError(f"stay must be in (0, 1], got {stay}")
        t = np.full((N_STATES, N_STATES), (1.0 - stay) / (N_STATES - 1))
        np.fill_diagonal(t, stay)
        return t
    return _dirichlet_rows(counts, prior, "the transition counts")


def default_measurement_model() -> FloatArray:
    """The measurement model used when none is given (DEFAULT_HIT, DEFAULT_MISS,
    DEFAULT_FALSE_ALARM): a stand-in until the detector's confusion counts are available."""
    n = len(CLASSES)
    m = np.full((N_STATES, N_STATES), (1.0 - DEFAULT_HIT - DEFAULT_MISS) / (n - 1))
    np.fill_diagonal(m, DEFAULT_HIT)
    m[:n, BACKGROUND] = DEFAULT_MISS
    m[BACKGROUND, :n] = DEFAULT_FALSE_ALARM
    m[BACKGROUND, BACKGROUND] = 1.0 - n * DEFAULT_FALSE_ALARM
    return m


def hmm_predict(belief: np.ndarray, transition: np.ndarray) -> FloatArray:
    """The sum of Eq. 2.17: sum_{c_prev} p(c|c_prev) Bel(c_prev)."""
    return np.asarray(belief, dtype=float) @ transition


def hmm_correct(belief: np.ndarray, observed: int, measurement: np.ndarray) -> FloatArray:
    """eta p(c'|c) Bel(c) of Eq. 2.17 for the observed class c' (BACKGROUND: no detection)."""
    if not 0 <= observed < N_STATES:
        raise ValueError(f"observed class must be in 0..{N_STATES - 1}, got {observed}")
    post = np.asarray(belief, dtype=float) * measurement[:, observed]
    total = post.sum()
    if not total > 0.0:
        raise ValueError(f"observation {observed} has zero probability under every state")
    return post / total


def hmm_update(
    belief: np.ndarray, observed: int, measurement: np.ndarray, transition: np.ndarray
) -> FloatArray:
    """One full step of Eq. 2.17: transition, then the observation of class ``observed``."""
    return hmm_correct(hmm_predict(belief, transition), observed, measurement)


# --- the tracker ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Track:
    """A snapshot of one track after a tracker step (arrays are read-only copies).

    ``age`` counts the steps since the track was started (0 in the step that starts it);
    ``steps_unobserved`` the steps since its last paired observation (0: observed this step).
    """

    id: int
    state: FloatArray
    covariance: FloatArray
    class_probabilities: FloatArray
    age: int
    steps_unobserved: int
    box_size: tuple[float, float] = (0.0, 0.0)
    """(width, height) px of the last paired detection's box (:func:`track_box`)."""
    detected_class: int = 0
    """Class of the last paired detection (the track's class without the HMM)."""

    @property
    def position(self) -> FloatArray:
        """World position (x, y, z), m."""
        return self.state[:3]

    @property
    def velocity(self) -> FloatArray:
        """Ground-plane velocity (xdot, ydot), m/s."""
        return self.state[3:]

    @property
    def position_sigma(self) -> float:
        """sigma_xy of the deletion rule (:func:`position_sigma`), m."""
        return position_sigma(self.covariance)

    @property
    def most_likely_state(self) -> int:
        """Most probable HMM state, BACKGROUND included (live tracks are never background)."""
        return int(np.argmax(self.class_probabilities))

    @property
    def most_likely_class(self) -> int:
        """Most probable mobility-aids class (index into CLASSES), background excluded."""
        return int(np.argmax(self.class_probabilities[:BACKGROUND]))

    @property
    def class_name(self) -> str:
        return CLASSES[self.most_likely_class]


@dataclass
class _TrackState:
    id: int
    x: FloatArray
    p: FloatArray
    belief: FloatArray
    age: int = 0
    unobserved: int = 0
    size: tuple[float, float] = (0.0, 0.0)
    detected: int = 0

    def saw(self, d: Detection) -> None:
        """Remember what the caller's evaluation needs of a paired detection."""
        self.size, self.detected = (d.width, d.height), d.cls

    def snapshot(self) -> Track:
        arrays = [a.copy() for a in (self.x, self.p, self.belief)]
        for a in arrays:
            a.flags.writeable = False
        return Track(self.id, *arrays, self.age, self.unobserved, self.size, self.detected)


def _check_pose(camera_pose) -> tuple[FloatArray, FloatArray]:
    try:
        pos, rot = camera_pose
    except (TypeError, ValueError):
        raise ValueError(
            "camera_pose must be (pos, rot): the optical frame's world position (3,) and "
            "rotation (3, 3) optical -> world"
        ) from None
    pos = np.asarray(pos, dtype=float)
    rot = np.asarray(rot, dtype=float)
    if pos.shape != (3,) or rot.shape != (3, 3):
        raise ValueError(
            f"camera_pose must be pos (3,) and rot (3, 3), got shapes {pos.shape} and {rot.shape}"
        )
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(rot))):
        raise ValueError("camera_pose must be finite")
    if not np.allclose(rot.T @ rot, np.eye(3), atol=_POSE_TOL) or np.linalg.det(rot) < 0.0:
        raise ValueError("camera_pose's rot must be a rotation matrix (orthonormal, det +1)")
    return pos, rot


class PeopleTracker:
    """The multi-person EKF + HMM estimator of Sec. 2.3.2.

    ``step(detections, camera_pose, dt)`` runs one filter cycle: predict every track by ``dt``
    (EKF and HMM transition), associate the detections (:func:`associate`), correct each track
    with its paired detections in the order given (a track without any sees a background
    observation in its HMM), start a track from each unpaired detection, and delete tracks whose
    sigma_xy exceeds ``max_position_sigma`` or whose most probable state is background. It returns
    the surviving tracks, oldest first.

    Defaults: ``obs_noise`` :func:`default_observation_noise`, ``measurement``
    :func:`default_measurement_model`, ``transition`` :func:`transition_model` ().
    """

    def __init__(
        self,
        intrinsics: Intrinsics | None = None,
        *,
        accel_x: float = DEFAULT_ACCEL,
        accel_y: float = DEFAULT_ACCEL,
        sigma_z: float = DEFAULT_SIGMA_Z,
        obs_noise: np.ndarray | None = None,
        measurement: np.ndarray | None = None,
        transition: np.ndarray | None = None,
        velocity_sigma: float = INIT_VELOCITY_SIGMA,
        max_euclidean: float = MAX_EUCLIDEAN,
        max_mahalanobis: float = MAX_MAHALANOBIS,
        max_position_sigma: float = MAX_POSITION_SIGMA,
    ) -> None:
        self.intr = intrinsics or Intrinsics.kinect()
        process_noise(1.0, accel_x, accel_y, sigma_z)  # validates the noise parameters
        self.accel_x, self.accel_y, self.sigma_z = float(accel_x), float(accel_y), float(sigma_z)
        self.obs_noise = _check_noise(
            default_observation_noise() if obs_noise is None else obs_noise
        )
        self.measurement = _check_stochastic(
            default_measurement_model() if measurement is None else measurement,
            "the measurement model",
        )
        self.transition = _check_stochastic(
            transition_model() if transition is None else transition, "the transition model"
        )
        for name, value in (
            ("velocity_sigma", velocity_sigma),
            ("max_euclidean", max_euclidean),
            ("max_mahalanobis", max_mahalanobis),
            ("max_position_sigma", max_position_sigma),
        ):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        self.velocity_sigma = float(velocity_sigma)
        self.max_euclidean = float(max_euclidean)
        self.max_mahalanobis = float(max_mahalanobis)
        self.max_position_sigma = float(max_position_sigma)
        self.reset()

    def reset(self) -> None:
        """Forget every track; ids start again at 0."""
        self._tracks: list[_TrackState] = []
        self._next_id = 0

    @property
    def tracks(self) -> list[Track]:
        return [t.snapshot() for t in self._tracks]

    def step(
        self,
        detections: Sequence[Detection],
        camera_pose: tuple[np.ndarray, np.ndarray],
        dt: float,
    ) -> list[Track]:
        """One filter cycle (see the class docstring); ``camera_pose`` is the optical frame's world
        (pos (3,), rot (3, 3) optical -> world) at the time of ``detections``, ``dt`` > 0 the time
        since the previous step, s. Returns snapshots of the surviving tracks, oldest first."""
        dets = list(detections)
        for d in dets:
            if not isinstance(d, Detection):
                raise ValueError(f"detections must be Detection objects, got {type(d).__name__}")
        pos, rot = _check_pose(camera_pose)
        f = transition_matrix(dt)
        q = process_noise(dt, self.accel_x, self.accel_y, self.sigma_z)

        for t in self._tracks:
            t.x = f @ t.x
            t.p = f @ t.p @ f.T + q
            t.belief = hmm_predict(t.belief, self.transition)
            t.age += 1

        z = np.array([d.z_vector for d in dets]).reshape(-1, 3)
        world = optical_to_world(self.intr.backproject(z[:, :2], z[:, 2]), pos, rot)
        pairing = associate(
            z,
            world,
            [(t.x, t.p) for t in self._tracks],
            self.intr,
            pos,
            rot,
            self.obs_noise,
            self.max_euclidean,
            self.max_mahalanobis,
        )

        paired: dict[int, list[int]] = {}
        for i, j in enumerate(pairing):
            if j is not None:
                paired.setdefault(j, []).append(i)
        for j, t in enumerate(self._tracks):
            obs = paired.get(j, [])
            for i in obs:  # successive updates (Sec. 2.3.2), each re-linearised
                t.x, t.p = ekf_update(t.x, t.p, z[i], self.intr, pos, rot, self.obs_noise)
                t.belief = hmm_correct(t.belief, dets[i].cls, self.measurement)
                t.saw(dets[i])
            if obs:
                t.unobserved = 0
            else:
                t.unobserved += 1
                t.belief = hmm_correct(t.belief, BACKGROUND, self.measurement)

        uniform = np.full(N_STATES, 1.0 / N_STATES)  # the HMM's prior p(c_1)
        for i, j in enumerate(pairing):
            if j is None:
                x, p = initial_track(
                    dets[i], self.intr, pos, rot, self.obs_noise, self.velocity_sigma
                )
                belief = hmm_correct(uniform, dets[i].cls, self.measurement)
                track = _TrackState(self._next_id, x, p, belief)
                track.saw(dets[i])
                self._tracks.append(track)
                self._next_id += 1

        self._tracks = [t for t in self._tracks if not self._expired(t)]
        return self.tracks

    def _expired(self, t: _TrackState) -> bool:
        """The two deletion rules of Sec. 2.3.2 / Table 2.1."""
        return (
            position_sigma(t.p) > self.max_position_sigma or int(np.argmax(t.belief)) == BACKGROUND
        )


def track_box(track: Track, intr: Intrinsics, camera_pose) -> FloatArray | None:
    """A track in the image for the evaluation of Fig. 2.9/2.10 (the thesis does not say how it
    drew tracks as boxes): its last paired detection's box size centred where its position
    projects with ``camera_pose`` (pos, rot), as (x0, y0, x1, y1) px; None behind the camera or
    without a box size."""
    pos, rot = _check_pose(camera_pose)
    w, h = track.box_size
    p = world_to_optical(np.asarray(track.position, dtype=float), pos, rot)
    if p[2] <= 0.0 or w <= 0.0 or h <= 0.0:
        return None
    u, v = intr.project(p)
    return np.array([u - w / 2.0, v - h / 2.0, u + w / 2.0, v + h / 2.0])


# --- guidance (Sec. 2.4.4) ----------------------------------------------------------------------


def _xy(person_xy_robot) -> tuple[float, float]:
    p = np.asarray(person_xy_robot, dtype=float)
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise ValueError(f"person_xy_robot must be a finite (x, y), got {person_xy_robot!r}")
    return float(p[0]), float(p[1])


def turn_rate(person_xy_robot, k_omega: float) -> float:
    """Base rotation rate, rad/s, that turns the rear camera towards the follower (Eq. 2.22).

    Robot frame at ground level, x forward, y left; the camera looks along -x. The bearing of the
    person from the camera axis, counter-clockwise positive, is ``atan2(-y, -x)``; for a person
    behind the robot (x < 0) it is ``-arctan(y / -x)``, the angle of Eq. 2.22, and unlike the
    plain arctan it stays correct (it does not flip sign) for a person beside or in front of the
    robot, so the robot turns the short way round.

    Sign: Eq. 2.22 as printed, ``omega = k_omega arctan(y / -x)``, turns a person behind-left
    (x < 0, y > 0) into a positive, counter-clockwise rate; but counter-clockwise swings the rear
    camera *away* from that person (the camera's right is the robot's left, the person sits on
    the image's right and the camera must pan right, i.e. clockwise). This function therefore
    returns ``k_omega * atan2(-y, -x)``: with k_omega > 0 it closes the loop (a person
    behind-left gives omega < 0, clockwise); it is Eq. 2.22 with the gain's sign folded in.
    """
    x, y = _xy(person_xy_robot)
    if not math.isfinite(k_omega):
        raise ValueError(f"k_omega must be finite, got {k_omega}")
    return float(k_omega * math.atan2(-y, -x))


def guidance_speed(
    v_prev: float,
    distance: float,
    target: float,
    k_v: float,
    v_min: float = 0.0,
    v_max: float = V_MAX_GUIDANCE,
) -> float:
    """Guidance speed of Eq. 2.23, v_t = v_{t-1} + k_v (d_p - |r x_p|), clamped to
    [v_min, v_max] (the thesis: 0 <= v_t <= 0.5 m/s). ``distance`` is the person's coordinate
    r x_p along the robot's x axis (its absolute value is used, as in Eq. 2.23), ``target`` d_p:
    a follower farther than d_p slows the robot down, a closer one speeds it up."""
    values = dict(v_prev=v_prev, distance=distance, target=target, k_v=k_v, v_min=v_min)
    for name, value in {**values, "v_max": v_max}.items():
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value}")
    if v_min > v_max:
        raise ValueError(f"v_min ({v_min}) must not exceed v_max ({v_max})")
    v = v_prev + k_v * (target - abs(distance))
    return float(min(max(v, v_min), v_max))


def guidance_target(approach_distance: float) -> float:
    """d_p of Eq. 2.23: the distance at which the person approached the robot, plus
    TARGET_OFFSET for the robot driving ahead (Sec. 2.4.4)."""
    if not (math.isfinite(approach_distance) and approach_distance >= 0.0):
        raise ValueError(f"approach_distance must be finite and >= 0, got {approach_distance}")
    return float(approach_distance) + TARGET_OFFSET


def initial_guidance_speed(class_index: int) -> float:
    """v_0 of Sec. 2.4.4: V0_PEDESTRIAN for a pedestrian, V0_MOBILITY_AID for any mobility aid."""
    if not 0 <= class_index < len(CLASSES):
        raise ValueError(f"class_index must be in 0..{len(CLASSES) - 1}, got {class_index}")
    return V0_PEDESTRIAN if class_index == CLASSES.index("pedestrian") else V0_MOBILITY_AID
