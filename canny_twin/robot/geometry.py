"""Shell and wheel geometry of Canny, and impact points from a measured wrench (thesis Sec. 3.3).

Pure numpy (plus trimesh for the meshes). Two things live here:

* meshes: the hexagonal shell (:func:`hexagonal_prism`) and the lobed omni-wheel envelope
  (:func:`lobed_wheel`), written to ``assets/meshes/*.stl`` by ``assets/make_meshes.py``;
* impact points: the line of action of a point contact from the F/T wrench (Eq. 3.1-3.4), its
  entry into the cylinder that approximates the shell (Eq. 3.5), and its exact entry into the
  hexagonal prism itself. Mesh and impact geometry share one set of half-spaces
  (:func:`hexagon_halfspaces`), so they cannot disagree.

Conventions (thesis Sec. 3.3 and ``constants.py``): all impact coordinates are in the sensor
frame (origin at the F/T sensor, SENSOR_HEIGHT above the floor, x forward, z up). ``force`` is
the external force on the shell as the sensor measures it and ``torque`` its moment about the
sensor origin, tau = r x F (Eq. 3.1). A person pushes, so the force points into the shell and the
impact point is where the line of action *enters* the shell when followed along +F.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray

from canny_twin.robot.constants import (
    SENSOR_HEIGHT,
    SHELL_BOTTOM,
    SHELL_CIRCUMRADIUS,
    SHELL_CYLINDER_RADIUS,
    SHELL_FACE_ANGLES,
    SHELL_LENGTH,
    SHELL_TOP,
    WHEEL_CROWN,
    WHEEL_RADIUS,
    WHEEL_RIPPLE,
    WHEEL_ROLLERS,
    WHEEL_WIDTH,
)

__all__ = [
    "FACE_BOTTOM",
    "FACE_NAMES",
    "FACE_NONE",
    "FACE_SIDE",
    "FACE_TOP",
    "IMPACT_MIN_FORCE",
    "IMPACT_Z_MAX",
    "IMPACT_Z_MIN",
    "ImpactPoint",
    "hexagon_cylinder_discrepancy",
    "hexagon_halfspaces",
    "hexagon_vertices",
    "hexagonal_prism",
    "impact_point_cylinder",
    "impact_point_hexagon",
    "impact_points_cylinder",
    "impact_points_hexagon",
    "line_of_action",
    "lobed_wheel",
]

# Smallest force magnitude for which an impact point is computed: the thesis evaluates impact
# points only for force magnitudes above 5 N (Sec. 3.5.3). Candidate for constants.py.
IMPACT_MIN_FORCE = 5.0
# Vertical extent of the shell in the sensor frame.
IMPACT_Z_MIN = SHELL_BOTTOM - SENSOR_HEIGHT
IMPACT_Z_MAX = SHELL_TOP - SENSOR_HEIGHT

# Face codes of the batch functions; FACE_NAMES[code] is the ImpactPoint.face string.
FACE_NONE = 0
FACE_SIDE = 1
FACE_TOP = 2
FACE_BOTTOM = 3
FACE_NAMES = ("none", "side", "top", "bottom")

# Numerical slack: a line counts as parallel to a plane if |n . F| <= _PARALLEL_EPS |F|, and a
# point counts as inside a half-space if it is at most _LENGTH_EPS metres outside it.
_PARALLEL_EPS = 1e-12
_LENGTH_EPS = 1e-12

FloatArray = NDArray[np.float64]


# --- Shared shell geometry ----------------------------------------------------------------------


def hexagon_halfspaces(circumradius: float = SHELL_CIRCUMRADIUS) -> tuple[FloatArray, float]:
    """Side half-spaces ``n_i . (x, y) <= h`` of the regular hexagonal shell.

    The outward normals point at SHELL_FACE_ANGLES (0, 60, ..., 300 degrees: a flat face looks
    forward along +x) and every face lies at the inradius ``h = circumradius cos(30 deg)``.

    Returns:
        ``(normals, h)``: normals (6, 2) unit vectors in face order, and the inradius.
    """
    if not circumradius > 0.0:
        raise ValueError(f"circumradius must be positive, got {circumradius}")
    angles = np.asarray(SHELL_FACE_ANGLES, dtype=float)
    normals = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    half_angle = math.pi / len(angles)  # half the angle between neighbouring face normals
    return normals, circumradius * math.cos(half_angle)


def hexagon_vertices(circumradius: float = SHELL_CIRCUMRADIUS) -> FloatArray:
    """Corners (6, 2) of the hexagon, counter-clockwise, corner i between faces i and i+1.

    Each corner is computed as the intersection of two neighbouring side planes of
    :func:`hexagon_halfspaces`, so it lies at 30, 90, ..., 330 degrees and ``circumradius``.
    """
    normals, h = hexagon_halfspaces(circumradius)
    nxt = np.roll(normals, -1, axis=0)
    system = np.stack([normals, nxt], axis=1)  # (6, 2, 2): rows n_i, n_{i+1}
    return np.linalg.solve(system, np.full((len(normals), 2), h)[..., None])[..., 0]


def _extrude_convex(ring: FloatArray, z0: float, z1: float) -> trimesh.Trimesh:
    """Closed prism over a counter-clockwise convex polygon ``ring`` (M, 2), from z0 to z1.

    The polygon must contain the origin. Vertex order: ring at z0, ring at z1, then the points
    on the z axis at z0 and z1, around which the caps are fanned. All faces wind outward.
    """
    m = len(ring)
    vertices = np.concatenate(
        [
            np.column_stack([ring, np.full(m, z0)]),
            np.column_stack([ring, np.full(m, z1)]),
            [[0.0, 0.0, z0], [0.0, 0.0, z1]],
        ]
    )
    i = np.arange(m)
    j = (i + 1) % m
    bottom_c, top_c = 2 * m, 2 * m + 1
    faces = np.concatenate(
        [
            np.column_stack([i, j, m + j]),
            np.column_stack([i, m + j, m + i]),
            np.column_stack([np.full(m, bottom_c), j, i]),
            np.column_stack([np.full(m, top_c), m + i, m + j]),
        ]
    )
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    if not (mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0.0):
        raise RuntimeError("extruded polygon is not a closed, outward-wound solid")
    return mesh


def hexagonal_prism(
    circumradius: float = SHELL_CIRCUMRADIUS, length: float = SHELL_LENGTH
) -> trimesh.Trimesh:
    """The shell as a watertight hexagonal prism (thesis Sec. 3.3, Fig. 3.2).

    Local frame: axis along z, bottom face at z = 0, top face at z = length, centred on the z
    axis, a flat face pointing along +x (side normals at 0, 60, ..., 300 degrees, corners at 30,
    90, ..., 330 degrees). The side faces are the half-spaces of :func:`hexagon_halfspaces`.

    Vertices (14, deterministic): 6 bottom corners, 6 top corners (counter-clockwise from
    30 degrees), bottom centre, top centre. Faces: 24 triangles. Volume:
    ``3 sqrt(3) / 2 * circumradius**2 * length``.
    """
    if not length > 0.0:
        raise ValueError(f"length must be positive, got {length}")
    return _extrude_convex(hexagon_vertices(circumradius), 0.0, length)


def lobed_wheel(
    radius: float = WHEEL_RADIUS,
    width: float = WHEEL_WIDTH,
    lobes: int = WHEEL_ROLLERS,
    ripple: float = WHEEL_RIPPLE,
    segments_per_lobe: int = 8,
    crown: float = WHEEL_CROWN,
) -> trimesh.Trimesh:
    """Convex envelope of an omni wheel's rollers as a crowned, lobed cylinder.

    The rollers are barrel shaped, so the envelope's edges at z = +-width/2 are ``crown`` smaller
    in radius than its middle ring: the wheel touches a flat floor at one point of the middle
    ring (one contact instead of one per edge, which keeps the contact solve cheap).

    The rim radius is ``r(theta) = radius - ripple (1 - cos(lobes theta)) / 2``: maximal
    (``radius``) over the middle of each roller at theta = 2 pi k / lobes, minimal
    (``radius - ripple``) at the gaps between rollers, so the wheel bobs by ``ripple`` ``lobes``
    times per revolution when it rolls on a flat floor.

    Axis along local z, centred at the origin (z from -width/2 to width/2). The rim is sampled at
    ``lobes * segments_per_lobe`` angles 2 pi k / N starting at theta = 0 (a peak); with an even
    ``segments_per_lobe`` every valley is sampled too, so the vertex radii span exactly
    [radius - ripple, radius]. Between samples the flat facets cut inside the curve by at most
    ``radius (1 - cos(pi / N))``.

    Raises:
        ValueError: for non-positive sizes, ``ripple`` outside [0, radius), an odd or
            non-positive ``segments_per_lobe``, or a ripple so deep that the rim is not convex.
    """
    if not (radius > 0.0 and width > 0.0):
        raise ValueError("radius and width must be positive")
    if not 0.0 <= ripple < radius:
        raise ValueError(f"ripple must lie in [0, radius), got {ripple}")
    if lobes < 1 or segments_per_lobe < 2 or segments_per_lobe % 2:
        raise ValueError("lobes must be >= 1 and segments_per_lobe even and >= 2")
    n = lobes * segments_per_lobe
    theta = 2.0 * np.pi * np.arange(n) / n
    r = radius - ripple * (1.0 - np.cos(lobes * theta)) / 2.0
    ring = np.column_stack([r * np.cos(theta), r * np.sin(theta)])
    edges = np.roll(ring, -1, axis=0) - ring
    nxt = np.roll(edges, -1, axis=0)
    turn = edges[:, 0] * nxt[:, 1] - edges[:, 1] * nxt[:, 0]  # z of edge_k x edge_k+1
    if not np.all(turn > 0.0):
        raise ValueError("ripple too deep for the number of lobes: the rim is not convex")
    if not 0.0 <= crown < radius - ripple:
        raise ValueError(f"crown must lie in [0, radius - ripple), got {crown}")
    if crown == 0.0:
        return _extrude_convex(ring, -0.5 * width, 0.5 * width)
    edge = ring * ((r - crown) / r)[:, None]
    points = np.vstack(
        [
            np.column_stack([edge, np.full(n, -0.5 * width)]),
            np.column_stack([ring, np.zeros(n)]),
            np.column_stack([edge, np.full(n, 0.5 * width)]),
        ]
    )
    hull = trimesh.convex.convex_hull(points)
    hull.fix_normals()
    return hull


def hexagon_cylinder_discrepancy(
    circumradius: float = SHELL_CIRCUMRADIUS, radius: float = SHELL_CYLINDER_RADIUS
) -> float:
    """Largest horizontal distance between the hexagon and the cylinder of Eq. (3.5).

    This is the Hausdorff distance between the hexagon's boundary and the circle of ``radius``
    (by default the equal-area radius SHELL_CYLINDER_RADIUS), which for a hexagon centred on the
    circle equals the largest radial gap, ``max(circumradius - R, R - inradius)`` (25 mm at the
    corners for Canny). A line of action whose horizontal projection passes through the axis hits
    the cylinder and the hexagon this close together horizontally; oblique lines can hit them
    farther apart.
    """
    _, inradius = hexagon_halfspaces(circumradius)
    return float(max(abs(circumradius - radius), abs(radius - inradius)))


# --- Line of action (Eq. 3.1-3.4) -------------------------------------------------------------


def line_of_action(force: ArrayLike, torque: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Line of action of a point contact from the measured wrench (thesis Eq. 3.1-3.4).

    With tau = r x F (Eq. 3.1) every lever arm on the line r_lambda = r0 + lambda F (Eq. 3.3)
    explains the wrench, where r0 = F x tau / |F|^2 (Eq. 3.4) is the point of the line nearest
    the sensor origin.

    Args:
        force: measured force F, shape (..., 3), N.
        torque: measured torque tau about the sensor origin, shape (..., 3), N m.

    Returns:
        ``(r0, direction)``, each (..., 3): the nearest point and the unit vector F / |F|. Both are
        NaN where F = 0.
    """
    f = np.asarray(force, dtype=float)
    tau = np.asarray(torque, dtype=float)
    f2 = np.sum(f * f, axis=-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        r0 = np.where(f2 > 0.0, np.cross(f, tau) / f2, np.nan)
        direction = np.where(f2 > 0.0, f / np.sqrt(f2), np.nan)
    return r0, direction


# --- Impact points ------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ImpactPoint:
    """Where a push entered the shell, in the sensor frame.

    Attributes:
        point: (3,) entry point of the line of action; NaN when ``face == "none"``. For a
            bottom entry it is the point on the bottom face (reported, but not valid).
        valid: True when the line enters through a side face or the top.
        face: "side", "top", "bottom" (the shell sits on the base there, nobody pushes through
            it) or "none" (|F| below the threshold or the line misses the shell).
    """

    point: FloatArray
    valid: bool
    face: str


def _as_batch(forces: ArrayLike, torques: ArrayLike) -> tuple[FloatArray, FloatArray]:
    f = np.asarray(forces, dtype=float)
    tau = np.asarray(torques, dtype=float)
    if f.ndim != 2 or f.shape[1] != 3 or tau.shape != f.shape:
        raise ValueError(f"expected forces and torques of shape (N, 3), got {f.shape}, {tau.shape}")
    return f, tau


def _planes(
    normals: FloatArray, offsets: FloatArray, f: FloatArray, r0: FloatArray, fnorm: FloatArray
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Entry/exit parameters of the lines r0 + lambda F for half-spaces n . x <= b.

    Returns ``(enter, exit, outside)``: enter (N, K) lambda where the line crosses into the
    half-space (-inf if it never does), exit (N, K) where it leaves (+inf if never), and
    ``outside`` (N,) for lines parallel to some plane and wholly outside its half-space.
    """
    # Elementwise products, not matmul: BLAS rounds differently for different N, and the scalar
    # functions must give exactly the batch results.
    denom = np.sum(f[:, None, :] * normals[None, :, :], axis=2)
    num = offsets[None, :] - np.sum(r0[:, None, :] * normals[None, :, :], axis=2)
    parallel = np.abs(denom) <= _PARALLEL_EPS * fnorm[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / denom
    enter = np.where(~parallel & (denom < 0.0), t, -np.inf)
    exit_ = np.where(~parallel & (denom > 0.0), t, np.inf)
    outside = np.any(parallel & (num < -_LENGTH_EPS), axis=1)
    return enter, exit_, outside


def _z_slab(
    f: FloatArray, r0: FloatArray, fnorm: FloatArray, z_min: float, z_max: float
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Top (z <= z_max) and bottom (z >= z_min) half-spaces, in this column order."""
    if not z_min < z_max:
        raise ValueError(f"need z_min < z_max, got {z_min}, {z_max}")
    normals = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    return _planes(normals, np.array([z_max, -z_min]), f, r0, fnorm)


def _clip(
    f: FloatArray,
    r0: FloatArray,
    fnorm: FloatArray,
    enter: FloatArray,
    exit_: FloatArray,
    outside: NDArray[np.bool_],
    codes: NDArray[np.int64],
    min_force: float,
) -> tuple[FloatArray, NDArray[np.int64]]:
    """Cyrus-Beck: the line enters the convex body at the largest entry parameter.

    ``codes[k]`` is the face code of column k. Returns the points (N, 3) and face codes (N,).
    """
    lam_in = np.max(enter, axis=1)
    lam_out = np.min(exit_, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        slack = _LENGTH_EPS / fnorm
    strong = np.isfinite(fnorm) & (fnorm > 0.0) & (fnorm >= min_force)
    hit = strong & ~outside & np.isfinite(lam_in) & (lam_in <= lam_out + slack)
    face = np.where(hit, codes[np.argmax(enter, axis=1)], FACE_NONE)
    with np.errstate(invalid="ignore"):
        points = np.where(hit[:, None], r0 + lam_in[:, None] * f, np.nan)
    return points, face


def _hexagon_faces(
    forces: ArrayLike,
    torques: ArrayLike,
    circumradius: float,
    z_min: float,
    z_max: float,
    min_force: float,
) -> tuple[FloatArray, NDArray[np.int64]]:
    f, tau = _as_batch(forces, torques)
    fnorm = np.linalg.norm(f, axis=1)
    r0, _ = line_of_action(f, tau)
    normals2, h = hexagon_halfspaces(circumradius)
    normals = np.column_stack([normals2, np.zeros(len(normals2))])
    side_in, side_out, side_miss = _planes(normals, np.full(len(normals), h), f, r0, fnorm)
    z_in, z_out, z_miss = _z_slab(f, r0, fnorm, z_min, z_max)
    codes = np.array([FACE_SIDE] * len(normals) + [FACE_TOP, FACE_BOTTOM])
    return _clip(
        f,
        r0,
        fnorm,
        np.concatenate([side_in, z_in], axis=1),
        np.concatenate([side_out, z_out], axis=1),
        side_miss | z_miss,
        codes,
        min_force,
    )


def _cylinder_faces(
    forces: ArrayLike,
    torques: ArrayLike,
    radius: float,
    z_min: float,
    z_max: float,
    min_force: float,
) -> tuple[FloatArray, NDArray[np.int64]]:
    if not radius > 0.0:
        raise ValueError(f"radius must be positive, got {radius}")
    f, tau = _as_batch(forces, torques)
    fnorm = np.linalg.norm(f, axis=1)
    r0, _ = line_of_action(f, tau)
    # Eq. (3.5) with z = (0, 0, 1): v_perp drops the z component.
    f_p, r_p = f[:, :2], r0[:, :2]
    a = np.sum(f_p * f_p, axis=1)
    b = np.sum(f_p * r_p, axis=1)
    c = np.sum(r_p * r_p, axis=1) - radius**2
    vertical = a <= (_PARALLEL_EPS * fnorm) ** 2
    disc = b * b - a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        root = np.sqrt(np.maximum(disc, 0.0))
        lam_r = (-b - root) / a  # Eq. (3.5): the smaller root, where the push enters
        lam_exit = (-b + root) / a
    side_in = np.where(vertical, -np.inf, lam_r)[:, None]
    side_out = np.where(vertical, np.inf, lam_exit)[:, None]
    side_miss = np.where(vertical, c > 2.0 * radius * _LENGTH_EPS, disc < 0.0)
    z_in, z_out, z_miss = _z_slab(f, r0, fnorm, z_min, z_max)
    return _clip(
        f,
        r0,
        fnorm,
        np.concatenate([side_in, z_in], axis=1),
        np.concatenate([side_out, z_out], axis=1),
        side_miss | z_miss,
        np.array([FACE_SIDE, FACE_TOP, FACE_BOTTOM]),
        min_force,
    )


def _valid(face: NDArray[np.int64]) -> NDArray[np.bool_]:
    return (face == FACE_SIDE) | (face == FACE_TOP)


def _scalar(points: FloatArray, face: NDArray[np.int64]) -> ImpactPoint:
    point = points[0].copy()
    point.setflags(write=False)
    return ImpactPoint(point=point, valid=bool(_valid(face)[0]), face=FACE_NAMES[int(face[0])])


def impact_points_hexagon(
    forces: ArrayLike,
    torques: ArrayLike,
    circumradius: float = SHELL_CIRCUMRADIUS,
    z_min: float = IMPACT_Z_MIN,
    z_max: float = IMPACT_Z_MAX,
    min_force: float = IMPACT_MIN_FORCE,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Exact entry points of the lines of action (Eq. 3.3-3.4) into the hexagonal shell, batched.

    Cyrus-Beck clipping of r0 + lambda F against the six side half-spaces of
    :func:`hexagon_halfspaces` and the planes z = z_min, z = z_max (sensor frame): the push
    enters at the largest entering lambda. This replaces the cylinder of Eq. (3.5) by the
    shell's true convex shape.

    Args:
        forces, torques: (N, 3) measured wrenches (F on the shell, tau = r x F about the sensor).
        circumradius: corner radius of the hexagon, m.
        z_min, z_max: bottom and top of the shell in the sensor frame, m.
        min_force: no impact point for |F| < min_force, N.

    Returns:
        ``(points, valid)``: (N, 3) entry points (NaN where the force is too small or the line
        misses; the bottom point for bottom entries) and (N,) True for side or top entries.
    """
    points, face = _hexagon_faces(forces, torques, circumradius, z_min, z_max, min_force)
    return points, _valid(face)


def impact_point_hexagon(
    force: ArrayLike,
    torque: ArrayLike,
    circumradius: float = SHELL_CIRCUMRADIUS,
    z_min: float = IMPACT_Z_MIN,
    z_max: float = IMPACT_Z_MAX,
    min_force: float = IMPACT_MIN_FORCE,
) -> ImpactPoint:
    """Exact entry point of one line of action into the hexagonal shell.

    Scalar form of :func:`impact_points_hexagon` (same code), with the face that was entered.
    """
    f = np.asarray(force, dtype=float).reshape(1, 3)
    tau = np.asarray(torque, dtype=float).reshape(1, 3)
    return _scalar(*_hexagon_faces(f, tau, circumradius, z_min, z_max, min_force))


def impact_points_cylinder(
    forces: ArrayLike,
    torques: ArrayLike,
    radius: float = SHELL_CYLINDER_RADIUS,
    z_min: float = IMPACT_Z_MIN,
    z_max: float = IMPACT_Z_MAX,
    min_force: float = IMPACT_MIN_FORCE,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Impact points on the cylinder that approximates the shell (thesis Eq. 3.5), batched.

    The side entry is Eq. (3.5) with the vertical axis z: lambda_r is the smaller root of
    |(r0 + lambda F)_perp| = R, i.e. where the pushing force enters the cylinder. The cylinder
    is closed by the planes z = z_min and z = z_max; a side point counts when it lies between
    them (the thesis' "inside the shell geometry"), and a line that passes above or below the
    side enters through the top (valid) or the bottom (invalid).

    Args:
        forces, torques: (N, 3) measured wrenches (F on the shell, tau = r x F about the sensor).
        radius: cylinder radius R, m (default: the hexagon's equal-area radius).
        z_min, z_max: bottom and top of the shell in the sensor frame, m.
        min_force: no impact point for |F| < min_force, N.

    Returns:
        ``(points, valid)`` as in :func:`impact_points_hexagon`.
    """
    points, face = _cylinder_faces(forces, torques, radius, z_min, z_max, min_force)
    return points, _valid(face)


def impact_point_cylinder(
    force: ArrayLike,
    torque: ArrayLike,
    radius: float = SHELL_CYLINDER_RADIUS,
    z_min: float = IMPACT_Z_MIN,
    z_max: float = IMPACT_Z_MAX,
    min_force: float = IMPACT_MIN_FORCE,
) -> ImpactPoint:
    """Impact point of one line of action on the shell cylinder (thesis Eq. 3.5).

    Scalar form of :func:`impact_points_cylinder` (same code), with the face that was entered.
    """
    f = np.asarray(force, dtype=float).reshape(1, 3)
    tau = np.asarray(torque, dtype=float).reshape(1, 3)
    return _scalar(*_cylinder_faces(f, tau, radius, z_min, z_max, min_force))
