"""Design of the compliant shell mount: spring and damper constants from target frequencies.

The F/T sensor is the only elasticity between base and shell (thesis Sec. 3.4.1). With the shell's
centre of mass a distance d above the mount, translation x_l and rotation y_phi couple (Fig. 3.3):
for small angles the CoM moves by x_l + d*phi, so the mass matrix of (x_l, phi) is

    M = [[m, m d], [m d, J + m d^2]]        (J about the CoM, Eq. 3.27)

and because the shell stands *above* its mount, gravity softens the rocking spring:

    K = diag(k_l, k_phi - m g d).

We choose the two coupled natural frequencies (a slow rocking mode visible in the 50 Hz signal of
Fig. 3.4 and a faster sway mode) and solve det(K - w^2 M) = 0 for k_l and k_phi; the damping
constants follow from the modal damping ratio. The x_phi/y_l pair is the same by symmetry of the
hexagon's inertia. Axial (z_l) and twist (z_phi) are single-DoF oscillators. The numbers in
``assets/canny.xml`` are the output of :func:`design_mount`; ``tests/test_model.py`` checks them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from canny_twin.robot import constants as C


@dataclass(frozen=True)
class MountDesign:
    """Joint stiffness (N/m, N m/rad) and damping (N s/m, N m s/rad) of the six mount joints."""

    k_lin: float  # x_l and y_l
    k_rot: float  # x_phi and y_phi (joint spring; the effective one is k_rot - m g d)
    k_axial: float  # z_l
    k_twist: float  # z_phi
    c_lin: float
    c_rot: float
    c_axial: float
    c_twist: float

    def stiffness(self) -> tuple[float, ...]:
        """Stiffness in the order of ``constants.MOUNT_JOINTS`` (x, y, z, rx, ry, rz)."""
        return (self.k_lin, self.k_lin, self.k_axial, self.k_rot, self.k_rot, self.k_twist)

    def damping(self) -> tuple[float, ...]:
        """Damping in the order of ``constants.MOUNT_JOINTS``."""
        return (self.c_lin, self.c_lin, self.c_axial, self.c_rot, self.c_rot, self.c_twist)


def shell_inertia(
    mass: float = C.SHELL_MASS,
    radius: float = C.SHELL_CYLINDER_RADIUS,
    length: float = C.SHELL_LENGTH,
) -> tuple[float, float]:
    """(J_xy, J_z) of the shell about its CoM as a thin-walled barrel, Eq. 3.27 and 3.28."""
    return 0.5 * mass * radius**2 + mass * length**2 / 12.0, mass * radius**2


def coupled_matrices(
    *, mass: float, inertia: float, d: float, k_lin: float, k_rot: float, g: float = C.GRAVITY
) -> tuple[np.ndarray, np.ndarray]:
    """Mass and stiffness matrices of the coupled (x_l, y_phi) system of Fig. 3.3."""
    m_mat = np.array([[mass, mass * d], [mass * d, inertia + mass * d * d]])
    k_mat = np.diag([k_lin, k_rot - mass * g * d])
    return m_mat, k_mat


def coupled_modes(m_mat: np.ndarray, k_mat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Natural angular frequencies (ascending) and mass-normalised mode shapes (columns)."""
    from scipy.linalg import eigh

    w2, vecs = eigh(k_mat, m_mat)  # generalized symmetric problem; vecs^T M vecs = I
    return np.sqrt(w2), vecs


def design_mount(
    *,
    mass: float = C.SHELL_MASS,
    d: float = C.SHELL_COM_ABOVE_SENSOR,
    rock_hz: float = C.MOUNT_ROCK_HZ,
    sway_hz: float = C.MOUNT_SWAY_HZ,
    axial_hz: float = C.MOUNT_AXIAL_HZ,
    twist_hz: float = C.MOUNT_TWIST_HZ,
    zeta: float = C.MOUNT_DAMPING_RATIO,
    g: float = C.GRAVITY,
) -> MountDesign:
    """Spring and damper constants that give the target frequencies and damping ratio.

    From det(K - w^2 M) = 0: w1^2 w2^2 = k_l k'_phi / (m J) and
    w1^2 + w2^2 = (k_l (J + m d^2) + k'_phi m) / (m J), with k'_phi = k_phi - m g d. Eliminating
    k'_phi gives a quadratic in k_l; we take the stiffer-in-translation root, as a real F/T sensor
    is far stiffer in translation than the tall shell is in rocking, so the slow mode is a rocking
    of the shell about the mount and the fast one mostly translation.
    """
    if not 0.0 < rock_hz < sway_hz:
        raise ValueError(f"need 0 < rock_hz < sway_hz, got {rock_hz}, {sway_hz}")
    j_xy, j_z = shell_inertia(mass)
    w1, w2 = 2.0 * math.pi * rock_hz, 2.0 * math.pi * sway_hz
    prod = w1**2 * w2**2 * mass * j_xy
    total = (w1**2 + w2**2) * mass * j_xy
    a = j_xy + mass * d * d
    disc = total**2 - 4.0 * a * mass * prod
    if disc < 0.0:
        raise ValueError(
            f"rock {rock_hz} Hz and sway {sway_hz} Hz are too close for d={d} m: no real springs"
        )
    k_lin = (total + math.sqrt(disc)) / (2.0 * a)
    k_rot = prod / k_lin + mass * g * d

    # Modal damping: for mass-normalised modes v_i, v_i^T C v_i = 2 zeta w_i with
    # C = diag(c_l, c_phi): two linear equations (the small modal cross terms are neglected,
    # tests measure the resulting decay).
    m_mat, k_mat = coupled_matrices(mass=mass, inertia=j_xy, d=d, k_lin=k_lin, k_rot=k_rot, g=g)
    w, v = coupled_modes(m_mat, k_mat)
    c_lin, c_rot = np.linalg.solve(v.T**2, 2.0 * zeta * w)

    wz, wt = 2.0 * math.pi * axial_hz, 2.0 * math.pi * twist_hz
    return MountDesign(
        k_lin=k_lin,
        k_rot=k_rot,
        k_axial=mass * wz**2,
        k_twist=j_z * wt**2,
        c_lin=float(c_lin),
        c_rot=float(c_rot),
        c_axial=2.0 * zeta * mass * wz,
        c_twist=2.0 * zeta * j_z * wt,
    )


if __name__ == "__main__":  # print the numbers that go into assets/canny.xml
    design = design_mount()
    for field, value in design.__dict__.items():
        print(f"{field:8s} {value:.6g}")
    m_mat, k_mat = coupled_matrices(
        mass=C.SHELL_MASS,
        inertia=shell_inertia()[0],
        d=C.SHELL_COM_ABOVE_SENSOR,
        k_lin=design.k_lin,
        k_rot=design.k_rot,
    )
    w, v = coupled_modes(m_mat, k_mat)
    print("coupled modes, Hz:", w / (2 * math.pi))
    print("mode shapes (x_l, phi):", v.T)
