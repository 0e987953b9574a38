"""Model-based external force estimation of thesis Sec. 3.4.1: a Kalman filter on the linearized,
coupled 6-DoF mass-spring-damper of the shell on its F/T sensor (Eq. 3.6-3.28).

Model (sensor frame, q = (x_l, y_l, z_l, x_phi, y_phi, z_phi), Eq. 3.14-3.15)::

    M (q'' + u) + C q' + K q = F_e                       (Eq. 3.8 / 3.15 with the base input)

M couples x_l with y_phi (+m d) and y_l with x_phi (-m d) because the shell's centre of mass lies
d above the mount (Fig. 3.3, Eq. 3.10); z_l and z_phi are single oscillators. The shell stands
*above* its mount, so gravity softens the rocking springs: K = diag(k_l, k_l, k_z, k_phi - m g d,
k_phi - m g d, k_t) (Eq. 3.11 with the sign of an upright pendulum; the thesis' -m g d cos phi is
that of a hanging one). ``u`` is the base acceleration at the mount in the same coordinates,
from the IMU (specific force minus g, lever arm to the mount, rates differentiated); the thesis
dropped it (Eq. 3.18), the filter here takes it as a known input (``use_imu=False`` drops it).

Measurement: the sensor reads the wrench the mount transmits, F_m = K_m q + C q' (Eq. 3.21 with
the damper, which the strain gauges feel as well), where K_m is the joint stiffness plus the
moment of the shell's weight about the sensor origin (tau_y gains m g x_l, tau_x loses m g y_l).

State x = (q, q', F_e), 18-dimensional (Eq. 3.20): the external wrench is a random walk
(Eq. 3.19), its noise enters through Gamma = (B_k; I) (Eq. 3.25-3.26), the measurement noise is
diag(sigma_m^2) (Eq. 3.24). The filter runs with its steady-state gain (the system is
time-invariant, so the gain converges within a few samples anyway); the batch form diagonalizes
the closed loop and runs 18 first-order recursions in C (``scipy.signal.lfilter``).

Identification (Sec. 3.4.1, Fig. 3.4): the mass from the untared sensor at rest, J from the
barrel of Eq. 3.27-3.28, and d, k and c from released pushes recorded in the twin
(:func:`record_step_responses`), fit by least squares to the free response integrated with the
classical Runge-Kutta method (:func:`identify_mount`). The noise deviations are fit on the
training set by minimizing the L1 error of the wrench estimate (:func:`fit_noise`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm, solve_discrete_are
from scipy.optimize import least_squares, minimize
from scipy.signal import lfilter

from canny_twin.learners.force_filters import (
    CONTACT_FORCE_THRESHOLD,
    FloatArray,
    StreamingForceFilter,
    threshold_contact,
)

__all__ = [
    "DEFAULT_PUSHES",
    "KalmanForceFilter",
    "MountModel",
    "Push",
    "StepResponse",
    "base_input",
    "fit_noise",
    "identify_mount",
    "record_step_responses",
    "rk4_response",
]

GRAVITY = 9.81
DT = 0.02  # 50 Hz
RK4_SUBSTEPS = 10  # RK4 steps per sample: h = 2 ms resolves the 20 Hz modes (omega h = 0.25)


# --- The coupled mass-spring-damper --------------------------------------------------------------


@dataclass(frozen=True)
class MountModel:
    """Parameters of the shell on its sensor (Sec. 3.4.1); SI units, sensor frame."""

    mass: float
    """Shell mass m, kg (measured with the sensor at rest)."""
    j_xy: float
    """Moment of inertia about x and y through the CoM, kg m^2 (Eq. 3.27)."""
    j_z: float
    """Moment of inertia about z, kg m^2 (Eq. 3.28)."""
    d: float
    """Height of the CoM above the mount, m."""
    k_l: float
    """Lateral (x_l, y_l) spring, N/m."""
    k_phi: float
    """Rocking (x_phi, y_phi) joint spring, N m/rad (the effective one is k_phi - m g d)."""
    c_l: float
    """Lateral damper, N s/m."""
    c_phi: float
    """Rocking damper, N m s/rad."""
    k_z: float
    """Axial spring, N/m."""
    c_z: float
    """Axial damper, N s/m."""
    k_t: float
    """Twist spring, N m/rad."""
    c_t: float
    """Twist damper, N m s/rad."""
    imu_to_sensor: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Position of the sensor origin relative to the IMU in the base frame, m."""
    g: float = GRAVITY

    def mass_matrix(self) -> FloatArray:
        """M of Eq. 3.15: Eq. 3.10 linearized, coupling x_l/y_phi (+m d) and y_l/x_phi (-m d)."""
        m, d, j = self.mass, self.d, self.j_xy
        mm = np.diag([m, m, m, j + m * d * d, j + m * d * d, self.j_z])
        mm[0, 4] = mm[4, 0] = m * d
        mm[1, 3] = mm[3, 1] = -m * d
        return mm

    def stiffness(self) -> FloatArray:
        """K of Eq. 3.15: joint springs, rocking softened by the upright shell's weight."""
        soft = self.k_phi - self.mass * self.g * self.d
        return np.diag([self.k_l, self.k_l, self.k_z, soft, soft, self.k_t])

    def damping(self) -> FloatArray:
        """C of Eq. 3.15."""
        return np.diag([self.c_l, self.c_l, self.c_z, self.c_phi, self.c_phi, self.c_t])

    def measurement_stiffness(self) -> FloatArray:
        """K_m of the reading F_m = K_m q + C q': joint springs plus the weight's moment."""
        km = np.diag([self.k_l, self.k_l, self.k_z, self.k_phi, self.k_phi, self.k_t])
        w = self.mass * self.g
        km[4, 0] = w  # CoM moved +x_l: its weight pulls tau_y by m g x_l
        km[3, 1] = -w
        return km

    def continuous(self) -> tuple[FloatArray, FloatArray]:
        """A (12, 12) and B (12, 6) of Eq. 3.16 for the state (q, q') and input F."""
        minv = np.linalg.inv(self.mass_matrix())
        a = np.zeros((12, 12))
        a[:6, 6:] = np.eye(6)
        a[6:, :6] = -minv @ self.stiffness()
        a[6:, 6:] = -minv @ self.damping()
        b = np.zeros((12, 6))
        b[6:] = minv
        return a, b

    def discrete(self, dt: float = DT) -> tuple[FloatArray, FloatArray]:
        """A_k = exp(A dt) and B_k = A^-1 (A_k - I) B of Eq. 3.17 (zero-order hold), computed
        with one exponential of the augmented matrix, which needs no inverse of A."""
        a, b = self.continuous()
        aug = np.zeros((18, 18))
        aug[:12, :12] = a
        aug[:12, 12:] = b
        e = expm(aug * dt)
        return e[:12, :12], e[:12, 12:]

    def measurement(self) -> FloatArray:
        """(6, 12) map from (q, q') to the reading."""
        return np.hstack([self.measurement_stiffness(), self.damping()])

    def natural_hz(self) -> FloatArray:
        """Undamped natural frequencies (6,), ascending, Hz."""
        w2 = np.linalg.eigvals(np.linalg.solve(self.mass_matrix(), self.stiffness()))
        return np.sort(np.sqrt(np.abs(w2.real))) / (2.0 * math.pi)

    def to_dict(self) -> dict[str, float | list[float]]:
        """Plain numbers (for JSON and checkpoints)."""
        out: dict[str, float | list[float]] = {}
        for key, value in asdict(self).items():
            out[key] = list(value) if isinstance(value, tuple) else float(value)
        return out


def rk4_response(
    model: MountModel,
    x0: FloatArray,
    steps: int,
    *,
    dt: float = DT,
    force: FloatArray | None = None,
) -> FloatArray:
    """Readings (steps + 1, 6) of the model from state x0 = (q, q'), integrated with classical
    Runge-Kutta (RK4_SUBSTEPS steps per sample).

    ``force`` is the generalized force held over each sample interval: (6,) constant or
    (steps, 6) one per interval (e.g. -M u from the IMU). For the linear ODE x' = A x + B F one
    RK4 step of size h is exactly the matrix polynomial I + hA + (hA)^2/2 + (hA)^3/6 + (hA)^4/24
    applied to x (and h times the cubic of the same series to B F), so the step is built once
    and applied as a matrix.
    """
    a, b = model.continuous()
    h = dt / RK4_SUBSTEPS
    ha = h * a
    eye = np.eye(12)
    step = eye + ha @ (eye + ha @ (eye / 2 + ha @ (eye / 6 + ha / 24)))
    drive = h * (eye + ha @ (eye / 2 + ha @ (eye / 6 + ha / 24))) @ b
    phi = np.linalg.matrix_power(step, RK4_SUBSTEPS)
    gain = sum(np.linalg.matrix_power(step, i) for i in range(RK4_SUBSTEPS)) @ drive
    f = np.zeros(6) if force is None else np.asarray(force, dtype=float)
    drives = np.broadcast_to(f, (steps, 6)) @ gain.T
    cm = model.measurement()
    xs = np.empty((steps + 1, 12))
    xs[0] = x0
    for k in range(steps):
        xs[k + 1] = phi @ xs[k] + drives[k]
    return xs @ cm.T


# --- Base accelerations from the IMU -----------------------------------------------------------


def base_input(imu: FloatArray, lever: Sequence[float], dt: float = DT) -> FloatArray:
    """u (N, 6): the base acceleration at the mount, (linear (3), angular (3)), from the IMU.

    Linear: specific force minus g (the tare reads the level robot at rest) plus the lever
    terms alpha x r + omega x (omega x r) from the IMU to the sensor. Angular: the backward
    difference of the rates (0 on the first sample of a segment). Gravity tilting with the base
    enters through the specific force, exactly as it loads the shell.
    """
    imu = np.asarray(imu, dtype=float)
    r = np.asarray(lever, dtype=float)
    omega = imu[:, 3:]
    alpha = np.zeros_like(omega)
    alpha[1:] = (omega[1:] - omega[:-1]) / dt
    lin = imu[:, :3] - np.array([0.0, 0.0, GRAVITY])
    lin = lin + np.cross(alpha, r) + np.cross(omega, np.cross(omega, r))
    return np.hstack([lin, alpha])


# --- The Kalman filter ----------------------------------------------------------------------------


class KalmanForceFilter(StreamingForceFilter):
    """Steady-state Kalman filter on the 18-state model of Eq. 3.20-3.26.

    Args:
        model: identified mount parameters.
        sigma_m: (6,) measurement noise deviations, N and N m (Eq. 3.24).
        sigma_w: (6,) deviations of the external wrench's random walk per sample (Eq. 3.26).
        use_imu: feed the base acceleration as a known input (else Eq. 3.18: F = F_e).
        threshold: p_contact = 1 where the estimated |F| >= threshold, N.
    """

    name = "kalman"

    def __init__(
        self,
        model: MountModel,
        sigma_m: FloatArray,
        sigma_w: FloatArray,
        *,
        use_imu: bool = True,
        threshold: float = CONTACT_FORCE_THRESHOLD,
        dt: float = DT,
    ) -> None:
        self.model = model
        self.sigma_m = np.broadcast_to(np.asarray(sigma_m, dtype=float), (6,)).copy()
        self.sigma_w = np.broadcast_to(np.asarray(sigma_w, dtype=float), (6,)).copy()
        if not (np.all(self.sigma_m > 0) and np.all(self.sigma_w > 0)):
            raise ValueError("noise deviations must be positive")
        self.use_imu = bool(use_imu)
        self.threshold = float(threshold)
        self.dt = float(dt)
        self.lever = np.asarray(model.imu_to_sensor, dtype=float)
        ak, bk = model.discrete(dt)
        a_hat = np.eye(18)  # Eq. 3.20
        a_hat[:12, :12] = ak
        a_hat[:12, 12:] = bk
        b_u = np.zeros((18, 6))  # the known input -M u enters like a force
        if self.use_imu:
            b_u[:12] = -bk @ model.mass_matrix()
        c = np.zeros((6, 18))  # Eq. 3.21
        c[:, :12] = model.measurement()
        gamma = np.vstack([bk, np.eye(6)])  # Eq. 3.25
        r_proc = gamma @ np.diag(self.sigma_w**2) @ gamma.T  # Eq. 3.26
        r_proc += 1e-12 * np.eye(18) * np.trace(r_proc) / 18  # keeps the Riccati solver regular
        q_meas = np.diag(self.sigma_m**2)  # Eq. 3.24
        p = solve_discrete_are(a_hat.T, c.T, r_proc, q_meas)
        self.gain = p @ c.T @ np.linalg.inv(c @ p @ c.T + q_meas)
        self.a_hat, self.b_u, self.c = a_hat, b_u, c
        # static state explaining a reading: q = K_m^-1 z, rest, F_e = K K_m^-1 z
        km_inv = np.linalg.inv(model.measurement_stiffness())
        self._static = np.zeros((18, 6))
        self._static[:6] = km_inv
        self._static[12:] = model.stiffness() @ km_inv
        self.reset()

    def reset(self) -> None:
        self._prior: FloatArray | None = None
        self._last_rate: FloatArray | None = None

    def _input(self, imu: FloatArray) -> FloatArray:
        omega = imu[3:]
        alpha = np.zeros(3) if self._last_rate is None else (omega - self._last_rate) / self.dt
        self._last_rate = omega.copy()
        r = self.lever
        lin = imu[:3] - np.array([0.0, 0.0, GRAVITY])
        lin = lin + np.cross(alpha, r) + np.cross(omega, np.cross(omega, r))
        return np.concatenate([lin, alpha])

    def update(self, ft: FloatArray, imu: FloatArray) -> tuple[FloatArray, float]:
        z = np.asarray(ft, dtype=float)
        u = self._input(np.asarray(imu, dtype=float))
        prior = self._static @ z if self._prior is None else self._prior
        post = prior + self.gain @ (z - self.c @ prior)
        self._prior = self.a_hat @ post + self.b_u @ u
        w = post[12:].copy()
        return w, float(np.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2) >= self.threshold)

    def _closed_loop(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float]:
        """G = (I - L C) A_hat, its eigendecomposition and the input maps of the posterior."""
        if not hasattr(self, "_modes"):
            ilc = np.eye(18) - self.gain @ self.c
            g = ilc @ self.a_hat
            lam, vec = np.linalg.eig(g)
            self._modes = (lam, vec, np.linalg.inv(vec), ilc @ self.b_u, np.linalg.cond(vec))
        return self._modes

    def _filter_episode(self, ft: FloatArray, imu: FloatArray) -> tuple[FloatArray, FloatArray]:
        lam, vec, vinv, hu, cond = self._closed_loop()
        if cond > 1e8:  # nearly defective closed loop: the modal form would lose precision
            return super()._filter_episode(ft, imu)
        n = len(ft)
        u = base_input(imu, self.lever, self.dt) if self.use_imu else np.zeros((n, 6))
        prior0 = self._static @ ft[0]
        s = np.empty((n, 18))
        s[0] = prior0 + self.gain @ (ft[0] - self.c @ prior0)
        s[1:] = u[:-1] @ hu.T + ft[1:] @ self.gain.T
        # modal inputs (real times complex, split: numpy's mixed-type matmul is slow)
        y_in = (s @ vinv.real.T + 1j * (s @ vinv.imag.T)).T
        y = np.empty_like(y_in)
        for i, li in enumerate(lam):
            y[i] = lfilter([1.0], [1.0, -li], y_in[i])
        out = vec[12:]
        w = (out.real @ y.real - out.imag @ y.imag).T
        return w, threshold_contact(w, self.threshold)


def fit_noise(
    model: MountModel,
    ft: FloatArray,
    imu: FloatArray,
    wrench: FloatArray,
    episode: NDArray[np.integer] | None = None,
    *,
    use_imu: bool = True,
    sigma_m0: FloatArray | None = None,
    sigma_w0: FloatArray | None = None,
    max_evals: int = 400,
) -> tuple[KalmanForceFilter, float]:
    """sigma_m and sigma_w minimizing sum_k ||F_e_hat - F_e||_1 on a training set (Sec. 3.4.1).

    First a coarse grid over one common scale of each vector (the filter's bandwidth depends
    mostly on their ratio), then Nelder-Mead on the 12 log-deviations from the best grid point.
    ``sigma_m0`` and ``sigma_w0`` set the shapes (defaults: forces 10x the torques). Returns
    the filter and the mean L1 error per frame.
    """
    ft = np.asarray(ft, dtype=float)
    imu = np.asarray(imu, dtype=float)
    wrench = np.asarray(wrench, dtype=float)
    sm0 = np.array([0.5, 0.5, 0.5, 0.05, 0.05, 0.05]) if sigma_m0 is None else sigma_m0
    sw0 = np.array([2.0, 2.0, 2.0, 0.5, 0.5, 0.5]) if sigma_w0 is None else sigma_w0

    def loss(theta: FloatArray) -> float:
        theta = np.clip(theta, -12.0, 8.0)
        try:
            filt = KalmanForceFilter(model, np.exp(theta[:6]), np.exp(theta[6:]), use_imu=use_imu)
        except (np.linalg.LinAlgError, ValueError):
            return 1e12
        est, _ = filt.filter_sequence(ft, imu, episode)
        value = float(np.mean(np.sum(np.abs(est - wrench), axis=1)))
        return value if math.isfinite(value) else 1e12

    grid = [(a, b) for a in np.linspace(-2.0, 4.0, 5) for b in np.linspace(-5.0, 1.0, 5)]
    base = np.log(np.concatenate([sm0, sw0]))
    scores = [loss(base + np.r_[np.full(6, a), np.full(6, b)]) for a, b in grid]
    a, b = grid[int(np.argmin(scores))]
    theta0 = base + np.r_[np.full(6, a), np.full(6, b)]
    res = minimize(
        loss,
        theta0,
        method="Nelder-Mead",
        options={"maxfev": max_evals, "xatol": 1e-2, "fatol": 1e-4, "adaptive": True},
    )
    theta = np.clip(res.x, -12.0, 8.0)
    best = KalmanForceFilter(model, np.exp(theta[:6]), np.exp(theta[6:]), use_imu=use_imu)
    return best, float(res.fun)


# --- Identification from released pushes in the twin ---------------------------------------------


@dataclass(frozen=True)
class Push:
    """A constant push for a step response: point and force in the sensor frame."""

    point: tuple[float, float, float]
    force: tuple[float, float, float]

    def wrench(self) -> FloatArray:
        """(F, r x F) about the sensor origin."""
        f = np.asarray(self.force, dtype=float)
        return np.concatenate([f, np.cross(np.asarray(self.point, dtype=float), f)])


# Each pair of coupled DoFs, the axial and the twist oscillator gets at least one push; points
# on the shell (flat face +x at the inradius 0.238 m, a corner at 90 deg, the top at 0.778 m).
DEFAULT_PUSHES = (
    Push((0.238, 0.0, 0.35), (-30.0, 0.0, 0.0)),
    Push((0.0, 0.275, 0.45), (0.0, -30.0, 0.0)),
    Push((-0.238, 0.0, -0.10), (25.0, 0.0, 0.0)),
    Push((0.05, 0.03, 0.778), (0.0, 0.0, -40.0)),
    Push((0.238, 0.0, 0.10), (0.0, 25.0, 0.0)),
    Push((-0.119, -0.206, 0.20), (10.0, 20.0, -10.0)),
)


@dataclass
class StepResponse:
    """A released push: the static reading before the release and the free response after."""

    push: Push
    static: FloatArray
    """(6,) mean tared reading over the last samples of the hold."""
    response: FloatArray
    """(T, 6) tared readings from the first sample after the release on."""
    imu: FloatArray
    """(T + 1, 6) IMU from the last sample of the hold on."""


def record_step_responses(
    make_twin: Callable[[], object],
    pushes: Sequence[Push] = DEFAULT_PUSHES,
    *,
    ramp_s: float = 1.0,
    hold_s: float = 2.0,
    response_s: float = 1.2,
) -> tuple[list[StepResponse], float, tuple[float, float, float]]:
    """Push the resting twin, hold, let go; record the F/T at 50 Hz (thesis Sec. 3.4.1).

    ``make_twin`` builds a :class:`canny_twin.robot.twin.CannyTwin` (noise on, as on the robot). The
    push ramps up to avoid ringing, is held until the oscillation has decayed, and is released
    in one step. Returns the responses, the shell mass measured with the untared sensor at rest
    (m = -F_z / g) and the IMU-to-sensor lever arm of the twin.
    """
    twin = make_twin()
    twin.reset()
    mass = -float(twin.ft_bias[2]) / GRAVITY
    lever = tuple(
        float(v)
        for v in twin.data.site_xpos[twin.ids.ft_site] - twin.data.site_xpos[twin.ids.imu_site]
    )
    still = np.zeros(3)
    out = []
    for push in pushes:
        twin.reset()
        ramp, hold = round(ramp_s / DT), round(hold_s / DT)
        readings = []
        for k in range(ramp + hold):
            scale = min(1.0, (k + 1) / ramp)
            pos, rot = twin.sensor_frame()
            force = rot @ (scale * np.asarray(push.force))
            twin.apply_force(pos + rot @ np.asarray(push.point), force)
            twin.step(still)
            r = twin.read()
            readings.append(r.ft)
        static = np.mean(readings[-10:], axis=0)
        twin.clear_force()
        resp, imu = [], [np.concatenate([r.imu_acc, r.imu_gyro])]
        for _ in range(round(response_s / DT)):
            twin.step(still)
            r = twin.read()
            resp.append(r.ft)
            imu.append(np.concatenate([r.imu_acc, r.imu_gyro]))
        out.append(StepResponse(push, static, np.array(resp), np.array(imu)))
    return out, mass, lever  # type: ignore[return-value]


_FIT_FIELDS = ("d", "k_l", "k_phi", "c_l", "c_phi", "k_z", "c_z", "k_t", "c_t")


def _barrel(mass: float, radius: float, length: float) -> tuple[float, float]:
    """J_xy and J_z of a thin-walled barrel, Eq. 3.27-3.28."""
    return 0.5 * mass * radius**2 + mass * length**2 / 12.0, mass * radius**2


def _physical_start(
    responses: Sequence[StepResponse],
    mass: float,
    j_xy: float,
    j_z: float,
    length: float,
    dt: float,
    zeta: float = 0.05,
) -> FloatArray:
    """A coarse physical guess (log parameters) from the recorded free responses.

    The dominant frequency of the rocking torques (tau_x, tau_y) is taken as the slow coupled
    mode, that of F_z as the axial and that of tau_z as the twist mode; the sway mode is put at
    3.5 times the rocking one (below Nyquist), d at a quarter of the shell length, every mode at
    ``zeta`` of critical. The springs then follow from det(K - w^2 M) = 0 of the coupled pair.
    """

    def dominant(ch: Sequence[int]) -> float:
        best, hz = 0.0, 1.0
        for r in responses:
            y = r.response[:, ch] - r.response[:, ch].mean(axis=0)
            if len(y) < 8:
                continue
            spec = np.abs(np.fft.rfft(y * np.hanning(len(y))[:, None], n=8 * len(y), axis=0))
            freq = np.fft.rfftfreq(8 * len(y), dt)
            spec[freq < 1.0] = 0.0
            i, j = np.unravel_index(int(np.argmax(spec)), spec.shape)
            if spec[i, j] > best:
                best, hz = float(spec[i, j]), float(freq[i])
        return hz

    nyquist = 0.5 / dt
    f_rock = dominant([3, 4])
    f_sway = min(3.5 * f_rock, 0.8 * nyquist)
    f_ax, f_tw = dominant([2]), dominant([5])
    d = 0.25 * length
    w1, w2 = 2.0 * math.pi * f_rock, 2.0 * math.pi * max(f_sway, 1.2 * f_rock)
    prod, total = w1**2 * w2**2 * mass * j_xy, (w1**2 + w2**2) * mass * j_xy
    a = j_xy + mass * d * d
    k_l = (total + math.sqrt(max(total**2 - 4.0 * a * mass * prod, 0.0))) / (2.0 * a)
    k_phi = prod / k_l + mass * GRAVITY * d
    wz, wt = 2.0 * math.pi * f_ax, 2.0 * math.pi * f_tw
    c_l, c_phi = 2.0 * zeta * math.sqrt(k_l * mass), 2.0 * zeta * math.sqrt(k_phi * a)
    return np.log([d, k_l, k_phi, c_l, c_phi, mass * wz**2, 2.0 * zeta * mass * wz,
                   j_z * wt**2, 2.0 * zeta * j_z * wt])  # fmt: skip


def identify_mount(
    responses: Sequence[StepResponse],
    *,
    mass: float,
    radius: float,
    length: float,
    imu_to_sensor: tuple[float, float, float] = (0.0, 0.0, 0.0),
    use_imu: bool = False,
    starts: int = 12,
    seed: int = 0,
    skip: int = 0,
    max_hz: float | None = None,
    dt: float = DT,
) -> tuple[MountModel, float]:
    """Fit d, k_l, k_phi, c_l, c_phi, k_z, c_z, k_t, c_t to released pushes (Fig. 3.4).

    The model starts from the static deflection that explains the reading before the release
    (q = K_m^-1 F_m, at rest) and swings freely; its readings, integrated with RK4
    (:func:`rk4_response`), are fit to the recorded ones by least squares, each channel scaled
    by its spread, from the ``skip``-th sample after the release on (the first samples carry
    the release transient: the push drops within a control step, which the model's
    zero-order hold does not resolve). With ``use_imu`` the recorded base accelerations drive
    the model during the swing (as in the filter); the default leaves them out: in a 1 s swing
    the differentiated gyro and the accelerometer noise (with noise on, as on the robot) drive
    the model more than the base's real motion does, and pull the fit away from the mount.

    A 50 Hz recording cannot tell a mode at f from one at 50 - f (aliasing): without a prior
    the fit happily explains the 5 Hz rocking by a 45 Hz mode with a small d. Natural
    frequencies above ``max_hz`` (default: Nyquist) are therefore penalized. Starts: one coarse
    physical guess from the recorded dominant frequencies (:func:`_physical_start`) plus
    ``starts`` drawn log-uniformly over wide physical ranges; the best fit wins. Returns the
    model and its RMS residual relative to the channel spread.
    """
    j_xy, j_z = _barrel(mass, radius, length)
    max_hz = 0.5 / dt if max_hz is None else max_hz
    recorded = np.concatenate([r.response[skip:] for r in responses])
    scale = np.maximum(recorded.std(axis=0), 1e-3 * np.abs(recorded).max(axis=0) + 1e-9)
    inputs = [base_input(r.imu, imu_to_sensor, dt)[:-1] for r in responses]
    base = MountModel(mass, j_xy, j_z, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0,
                      imu_to_sensor=imu_to_sensor)  # fmt: skip

    def build(theta: FloatArray) -> MountModel:
        values = dict(zip(_FIT_FIELDS, np.exp(theta), strict=True))
        return replace(base, **values)

    def residuals(theta: FloatArray) -> FloatArray:
        model = build(theta)
        km_inv = np.linalg.inv(model.measurement_stiffness())
        mass_matrix = model.mass_matrix()
        res = []
        for r, u in zip(responses, inputs, strict=True):
            x0 = np.concatenate([km_inv @ r.static, np.zeros(6)])
            force = -u @ mass_matrix.T if use_imu else None
            pred = rk4_response(model, x0, len(r.response), dt=dt, force=force)[1:]
            res.append(((pred - r.response) / scale)[skip:].ravel())
        out = np.concatenate(res)
        # aliasing prior: a smooth penalty on modes above max_hz, ~ the whole residual's size
        over = np.maximum(model.natural_hz() / max_hz - 1.0, 0.0)
        out = np.concatenate([out, 10.0 * math.sqrt(out.size) * over])
        return np.where(np.isfinite(out), out, 1e3)

    # ranges: d within the shell, stiffness from soft pads to stiff sensors, damping ratios
    # from 0.5 % to 100 % of critical for those stiffnesses (log-uniform starts)
    lo = np.log([0.02, 1e3, 1e2, 1.0, 0.05, 1e3, 1.0, 1e1, 0.05])
    hi = np.log([0.8, 1e6, 1e5, 1e3, 1e2, 1e6, 1e3, 1e4, 1e2])
    rng = np.random.default_rng(seed)
    guess = np.clip(_physical_start(responses, mass, j_xy, j_z, length, dt), lo, hi)
    best = None
    with np.errstate(all="ignore"):  # wild starts overflow until the penalty pulls them back
        for theta0 in [guess] + [rng.uniform(lo, hi) for _ in range(starts)]:
            try:
                fit = least_squares(residuals, theta0, bounds=(lo - 1.0, hi + 1.0), x_scale=1.0,
                                    max_nfev=300)  # fmt: skip
            except (np.linalg.LinAlgError, ValueError):
                continue
            if best is None or fit.cost < best.cost:
                best = fit
    if best is None:
        raise RuntimeError("mount identification failed from every start")
    n_fit = best.fun.size - 6
    rms = float(np.sqrt(np.sum(best.fun[:n_fit] ** 2) / n_fit))
    return build(best.x), rms
