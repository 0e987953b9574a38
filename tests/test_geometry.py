"""Shell and wheel meshes, line of action and impact points (thesis Eq. 3.1-3.5)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

from canny_twin.robot.constants import (
    SHELL_CIRCUMRADIUS,
    SHELL_CYLINDER_RADIUS,
    SHELL_INRADIUS,
    SHELL_LENGTH,
    WHEEL_CROWN,
    WHEEL_RADIUS,
    WHEEL_RIPPLE,
    WHEEL_ROLLERS,
    WHEEL_WIDTH,
)
from canny_twin.robot.geometry import (
    IMPACT_MIN_FORCE,
    IMPACT_Z_MAX,
    IMPACT_Z_MIN,
    hexagon_cylinder_discrepancy,
    hexagon_halfspaces,
    hexagon_vertices,
    hexagonal_prism,
    impact_point_cylinder,
    impact_point_hexagon,
    impact_points_cylinder,
    impact_points_hexagon,
    line_of_action,
    lobed_wheel,
)

ASSETS = Path(__file__).resolve().parents[1] / "assets"
TOL = 1e-9
MARGIN = 0.01  # keep sample points this far from edges so the entered face is unambiguous


def _wrench(point: np.ndarray, force: np.ndarray) -> np.ndarray:
    """Torque about the sensor origin of ``force`` applied at ``point`` (Eq. 3.1)."""
    return np.cross(point, force)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _side_samples(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Points on the side faces of the hexagon and pushes into them, some tilted up or down."""
    normals, h = hexagon_halfspaces()
    face = rng.integers(0, 6, n)
    nrm = np.column_stack([normals[face], np.zeros(n)])
    tangent = np.column_stack([-nrm[:, 1], nrm[:, 0], np.zeros(n)])
    half_width = 0.5 * SHELL_CIRCUMRADIUS - MARGIN  # a side is as long as the circumradius
    s = rng.uniform(-half_width, half_width, n)
    z = rng.uniform(IMPACT_Z_MIN + MARGIN, IMPACT_Z_MAX - MARGIN, n)
    points = h * nrm + s[:, None] * tangent + z[:, None] * np.array([0.0, 0.0, 1.0])
    tilt = rng.uniform(0.0, math.radians(70.0), n)  # angle from the inward normal
    turn = rng.uniform(0.0, 2.0 * math.pi, n)
    up = np.array([0.0, 0.0, 1.0])
    direction = (
        -np.cos(tilt)[:, None] * nrm
        + (np.sin(tilt) * np.cos(turn))[:, None] * tangent
        + (np.sin(tilt) * np.sin(turn))[:, None] * up
    )
    forces = rng.uniform(10.0, 50.0, n)[:, None] * direction
    return points, forces


def _cap_samples(
    rng: np.random.Generator, n: int, z: float, downward: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Points on a cap (inside the hexagon's inscribed circle) and forces through it."""
    radius = SHELL_INRADIUS - MARGIN
    rho = radius * np.sqrt(rng.uniform(0.0, 1.0, n))
    phi = rng.uniform(0.0, 2.0 * math.pi, n)
    points = np.column_stack([rho * np.cos(phi), rho * np.sin(phi), np.full(n, z)])
    tilt = rng.uniform(0.0, math.radians(70.0), n)
    turn = rng.uniform(0.0, 2.0 * math.pi, n)
    sign = -1.0 if downward else 1.0
    direction = np.column_stack(
        [np.sin(tilt) * np.cos(turn), np.sin(tilt) * np.sin(turn), sign * np.cos(tilt)]
    )
    direction[0] = [0.0, 0.0, sign]  # one exactly vertical push
    forces = rng.uniform(10.0, 50.0, n)[:, None] * direction
    return points, forces


# --- Meshes ---------------------------------------------------------------------------------------


def test_shell_is_watertight_convex_with_hexagon_volume():
    mesh = hexagonal_prism()
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.is_convex
    area = 1.5 * math.sqrt(3.0) * SHELL_CIRCUMRADIUS**2
    assert mesh.volume == pytest.approx(area * SHELL_LENGTH, rel=1e-12)


def test_shell_has_flat_face_forward_and_corners_at_30_degrees():
    mesh = hexagonal_prism()
    side = np.abs(mesh.face_normals[:, 2]) < 1e-12
    angles = np.degrees(np.arctan2(mesh.face_normals[side, 1], mesh.face_normals[side, 0]))
    np.testing.assert_allclose(np.unique(np.round(angles % 360.0, 9)), 60.0 * np.arange(6))
    corners = mesh.vertices[np.hypot(mesh.vertices[:, 0], mesh.vertices[:, 1]) > 0.1]
    corner_angles = np.degrees(np.arctan2(corners[:, 1], corners[:, 0])) % 360.0
    np.testing.assert_allclose(np.unique(np.round(corner_angles, 9)), 30.0 + 60.0 * np.arange(6))
    np.testing.assert_allclose(np.hypot(corners[:, 0], corners[:, 1]), SHELL_CIRCUMRADIUS)
    np.testing.assert_allclose(
        mesh.bounds,
        [[-SHELL_INRADIUS, -SHELL_CIRCUMRADIUS, 0.0], [SHELL_INRADIUS, SHELL_CIRCUMRADIUS, 1.0]],
        atol=1e-15,
    )


def test_shell_faces_lie_on_the_impact_halfspaces():
    mesh = hexagonal_prism()
    normals, h = hexagon_halfspaces()
    planes = {(round(float(a), 9), round(float(b), 9), 0.0, round(h, 9)) for a, b in normals}
    planes |= {(0.0, 0.0, 1.0, round(SHELL_LENGTH, 9)), (0.0, 0.0, -1.0, 0.0)}
    for normal, triangle in zip(mesh.face_normals, mesh.triangles, strict=True):
        offsets = triangle @ normal
        np.testing.assert_allclose(offsets, offsets[0], atol=1e-15)
        key = (*(round(float(c), 9) + 0.0 for c in normal), round(float(offsets[0]), 9) + 0.0)
        assert key in planes


def test_hexagon_vertices_are_the_side_plane_corners():
    normals, h = hexagon_halfspaces()
    corners = hexagon_vertices()
    assert np.all(normals @ corners.T <= h + 1e-15)
    assert np.allclose(np.sort(normals @ corners.T, axis=0)[-2:], h)  # each on two planes


def test_shell_is_deterministic():
    a, b = hexagonal_prism(), hexagonal_prism()
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)


def test_wheel_is_watertight_and_convex():
    mesh = lobed_wheel()
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.is_convex
    np.testing.assert_allclose(mesh.bounds[:, 2], [-0.5 * WHEEL_WIDTH, 0.5 * WHEEL_WIDTH])


def test_wheel_rim_radius_spans_radius_minus_ripple_to_radius():
    mesh = lobed_wheel()
    middle = mesh.vertices[np.abs(mesh.vertices[:, 2]) < 1e-12]  # the crowned middle ring
    rim = np.hypot(middle[:, 0], middle[:, 1])
    assert rim.max() == pytest.approx(WHEEL_RADIUS, abs=1e-15)
    edges = mesh.vertices[np.abs(mesh.vertices[:, 2]) > 1e-12]
    assert np.hypot(edges[:, 0], edges[:, 1]).max() < WHEEL_RADIUS - WHEEL_CROWN + 1e-15
    assert rim.min() == pytest.approx(WHEEL_RADIUS - WHEEL_RIPPLE, abs=1e-15)


def test_wheel_rim_follows_the_lobe_formula_with_one_peak_per_roller():
    mesh = lobed_wheel()
    ring = mesh.vertices[np.abs(mesh.vertices[:, 2]) < 1e-12]  # middle ring, touches the floor
    ring = ring[np.argsort(np.arctan2(ring[:, 1], ring[:, 0]))]
    theta = np.arctan2(ring[:, 1], ring[:, 0])
    r = np.hypot(ring[:, 0], ring[:, 1])
    expected = WHEEL_RADIUS - WHEEL_RIPPLE * (1.0 - np.cos(WHEEL_ROLLERS * theta)) / 2.0
    np.testing.assert_allclose(r, expected, atol=1e-15)
    peaks = (r > np.roll(r, 1)) & (r > np.roll(r, -1))
    assert peaks.sum() == WHEEL_ROLLERS


@pytest.mark.parametrize(
    "kwargs", [{"ripple": 0.03}, {"segments_per_lobe": 7}, {"ripple": WHEEL_RADIUS}]
)
def test_wheel_rejects_non_convex_or_unsampled_rims(kwargs):
    with pytest.raises(ValueError):
        lobed_wheel(**kwargs)


def _make_meshes():
    spec = importlib.util.spec_from_file_location("make_meshes", ASSETS / "make_meshes.py")
    make_meshes = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make_meshes)
    return make_meshes


def test_stl_files_are_current_and_watertight():
    # Current means the same geometry within make_meshes.TOLERANCE (1 um), not the same bytes:
    # the shell's corners at 90 and 270 degrees have x = 0 up to LAPACK round-off (~1e-16 m)
    # whose value depends on the OpenBLAS kernel, and float32 keeps such tiny numbers exactly.
    make_meshes = _make_meshes()
    assert make_meshes.main(["--check"]) == 0
    for name, mesh_now in [("shell.stl", hexagonal_prism()), ("wheel.stl", lobed_wheel())]:
        path = ASSETS / "meshes" / name
        on_disk = make_meshes.stl_triangles(path.read_bytes())
        regenerated = make_meshes.stl_triangles(make_meshes.mesh_bytes(mesh_now))
        assert make_meshes.mesh_deviation(on_disk, regenerated) <= make_meshes.TOLERANCE
        mesh = trimesh.load_mesh(path)
        assert mesh.is_watertight and len(mesh.faces) == len(mesh_now.faces)


def test_mesh_tolerance_lies_between_float32_steps_and_a_millimetre():
    make_meshes = _make_meshes()
    largest = max(np.abs(m.vertices).max() for m in (hexagonal_prism(), lobed_wheel()))
    # One float32 step of the largest coordinate (a last-bit change can flip a rounding) passes,
    assert np.spacing(np.float32(largest)) < 0.2 * make_meshes.TOLERANCE
    # and a 1 mm change of a dimension is 1000 tolerances.
    assert make_meshes.TOLERANCE <= 1e-6


@pytest.mark.parametrize("name", ["shell.stl", "wheel.stl"])
def test_mesh_comparison_ignores_order_and_round_off_but_not_a_millimetre(tmp_path, name):
    make_meshes = _make_meshes()
    build = {"shell.stl": hexagonal_prism, "wheel.stl": lobed_wheel}[name]
    data = make_meshes.mesh_bytes(build())
    tri = make_meshes.stl_triangles(data)
    rng = np.random.default_rng(9)
    # Same geometry: triangles shuffled and each started at another vertex (same winding),
    # plus one float32 step and the ~1e-16 m LAPACK round-off seen on zero coordinates.
    shuffled = np.roll(tri[rng.permutation(len(tri))], 1, axis=1)
    assert make_meshes.mesh_deviation(shuffled, tri) == 0.0
    noisy = tri + np.spacing(np.abs(tri).astype(np.float32)) * rng.choice([-1, 1], tri.shape)
    noisy += 1e-16 * rng.choice([-1, 1], tri.shape)
    assert 0.0 < make_meshes.mesh_deviation(noisy, tri) <= make_meshes.TOLERANCE
    # A flipped face, a missing face, or any dimension changed by 1 mm is stale.
    flipped = tri.copy()
    flipped[0] = flipped[0, ::-1]
    assert make_meshes.mesh_deviation(flipped, tri) > make_meshes.TOLERANCE
    assert make_meshes.mesh_deviation(tri[1:], tri) == math.inf
    # (change in m, mesh): the ripple changes by 0.1 mm only, more makes the rim non-convex.
    if name == "shell.stl":
        changed = [
            (1e-3, hexagonal_prism(SHELL_CIRCUMRADIUS + 1e-3)),
            (1e-3, hexagonal_prism(length=SHELL_LENGTH + 1e-3)),
        ]
    else:
        changed = [
            (1e-3, lobed_wheel(radius=WHEEL_RADIUS + 1e-3)),
            (1e-3, lobed_wheel(width=WHEEL_WIDTH + 1e-3)),
            (1e-3, lobed_wheel(crown=WHEEL_CROWN + 1e-3)),
            (1e-4, lobed_wheel(ripple=WHEEL_RIPPLE + 1e-4)),
        ]
    path = tmp_path / name
    path.write_bytes(data)
    assert make_meshes.is_current(path, data)
    for change, mesh in changed:
        stale = make_meshes.mesh_bytes(mesh)
        deviation = make_meshes.mesh_deviation(make_meshes.stl_triangles(stale), tri)
        assert deviation >= 0.5 * change  # a width change moves each edge ring by half of it
        assert not make_meshes.is_current(path, stale)
    assert not make_meshes.is_current(tmp_path / "missing.stl", data)


# --- Line of action (Eq. 3.1-3.4) ---------------------------------------------------------------


def test_line_of_action_is_nearest_point_and_explains_the_torque():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(50, 3))
    forces = rng.normal(size=(50, 3)) * 20.0
    r0, direction = line_of_action(forces, _wrench(points, forces))
    np.testing.assert_allclose(np.sum(r0 * direction, axis=1), 0.0, atol=1e-12)  # r0 _|_ F
    np.testing.assert_allclose(np.cross(r0, forces), _wrench(points, forces), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(direction, axis=1), 1.0)
    np.testing.assert_allclose(np.cross(points - r0, direction), 0.0, atol=1e-12)  # on line


# --- Exact hexagon ------------------------------------------------------------------------------


def test_hexagon_recovers_points_on_every_side_face():
    points, forces = _side_samples(np.random.default_rng(1), 600)
    got, valid = impact_points_hexagon(forces, _wrench(points, forces))
    assert valid.all()
    np.testing.assert_allclose(got, points, atol=TOL)
    for p, f in zip(points[:12], forces[:12], strict=True):
        hit = impact_point_hexagon(f, _wrench(p, f))
        assert hit.valid and hit.face == "side"


def test_hexagon_recovers_points_on_the_top():
    points, forces = _cap_samples(np.random.default_rng(2), 300, IMPACT_Z_MAX, downward=True)
    got, valid = impact_points_hexagon(forces, _wrench(points, forces))
    assert valid.all()
    np.testing.assert_allclose(got, points, atol=TOL)
    assert impact_point_hexagon(forces[0], _wrench(points[0], forces[0])).face == "top"


def test_hexagon_bottom_entry_is_invalid():
    points, forces = _cap_samples(np.random.default_rng(3), 100, IMPACT_Z_MIN, downward=False)
    got, valid = impact_points_hexagon(forces, _wrench(points, forces))
    assert not valid.any()
    np.testing.assert_allclose(got, points, atol=TOL)  # the bottom point is still reported
    hit = impact_point_hexagon(forces[0], _wrench(points[0], forces[0]))
    assert hit.face == "bottom" and not hit.valid


def test_hexagon_agrees_with_ray_casting_on_the_mesh():
    rng = np.random.default_rng(4)
    points, forces = _side_samples(rng, 200)
    direction = _unit(forces)
    mesh = hexagonal_prism()
    offset = np.array([0.0, 0.0, IMPACT_Z_MIN])  # mesh frame -> sensor frame
    origins = points - offset - 5.0 * direction
    locations, rays, _ = mesh.ray.intersects_location(origins, direction, multiple_hits=True)
    first = np.empty_like(points)
    for k in range(len(points)):
        hits = locations[rays == k]
        first[k] = hits[np.argmin((hits - origins[k]) @ direction[k])]
    got, _ = impact_points_hexagon(forces, _wrench(points, forces))
    np.testing.assert_allclose(got, first + offset, atol=1e-9)


def test_push_enters_on_the_near_side_not_the_far_side():
    f = np.array([-20.0, 0.0, 0.0])  # pushing backwards on the front face
    p = np.array([SHELL_INRADIUS, 0.05, 0.3])
    for fn in (impact_point_hexagon, impact_point_cylinder):
        assert fn(f, _wrench(p, f)).point[0] > 0.0
        assert fn(-f, _wrench(p, -f)).point[0] < 0.0  # a pull is read as a push from behind


@pytest.mark.parametrize("fn", [impact_point_hexagon, impact_point_cylinder])
def test_line_missing_the_shell_is_invalid(fn):
    f = np.array([-20.0, 0.0, 0.0])
    beside = fn(f, _wrench(np.array([0.5, SHELL_CIRCUMRADIUS + 0.01, 0.3]), f))
    above = fn(f, _wrench(np.array([0.5, 0.0, IMPACT_Z_MAX + 0.01]), f))
    down = np.array([0.0, 0.0, -20.0])
    outside_down = fn(down, _wrench(np.array([SHELL_CIRCUMRADIUS + 0.01, 0.0, 0.0]), down))
    for hit in (beside, above, outside_down):
        assert not hit.valid and hit.face == "none" and np.isnan(hit.point).all()


@pytest.mark.parametrize("fn", [impact_point_hexagon, impact_point_cylinder])
def test_force_below_min_force_is_invalid(fn):
    p = np.array([SHELL_INRADIUS, 0.0, 0.3])
    weak = np.array([-0.99 * IMPACT_MIN_FORCE, 0.0, 0.0])
    assert fn(weak * 1.02, _wrench(p, weak * 1.02)).valid  # just above threshold
    for f in (weak, np.zeros(3)):
        hit = fn(f, _wrench(p, f))
        assert not hit.valid and hit.face == "none" and np.isnan(hit.point).all()


# --- Cylinder, Eq. (3.5) --------------------------------------------------------------------------


def test_cylinder_recovers_points_on_the_cylinder_and_its_top():
    rng = np.random.default_rng(5)
    n = 400
    theta = rng.uniform(0.0, 2.0 * math.pi, n)
    radial = np.column_stack([np.cos(theta), np.sin(theta), np.zeros(n)])
    tangent = np.column_stack([-np.sin(theta), np.cos(theta), np.zeros(n)])
    z = rng.uniform(IMPACT_Z_MIN + MARGIN, IMPACT_Z_MAX - MARGIN, n)
    points = SHELL_CYLINDER_RADIUS * radial + np.column_stack([np.zeros((n, 2)), z])
    tilt, turn = rng.uniform(0.0, math.radians(70.0), n), rng.uniform(0.0, 2.0 * math.pi, n)
    direction = (
        -np.cos(tilt)[:, None] * radial
        + (np.sin(tilt) * np.cos(turn))[:, None] * tangent
        + np.column_stack([np.zeros((n, 2)), np.sin(tilt) * np.sin(turn)])
    )
    forces = 30.0 * direction
    got, valid = impact_points_cylinder(forces, _wrench(points, forces))
    assert valid.all()
    np.testing.assert_allclose(got, points, atol=TOL)

    top, down = _cap_samples(rng, 100, IMPACT_Z_MAX, downward=True)
    got, valid = impact_points_cylinder(down, _wrench(top, down))
    assert valid.all()
    np.testing.assert_allclose(got, top, atol=TOL)


def test_cylinder_matches_hexagon_within_the_discrepancy():
    rng = np.random.default_rng(6)
    n = 721
    theta = np.linspace(0.0, 2.0 * math.pi, n)  # includes every corner and face middle
    normals, h = hexagon_halfspaces()
    radial = np.column_stack([np.cos(theta), np.sin(theta)])
    rim = h / np.max(radial @ normals.T, axis=1)  # hexagon radius in direction theta
    z = rng.uniform(IMPACT_Z_MIN + 0.1, IMPACT_Z_MAX - 0.1, n)
    points = np.column_stack([rim[:, None] * radial, z])
    elevation = rng.uniform(-0.5, 0.5, n)  # horizontal projection through the axis
    forces = 25.0 * np.column_stack(
        [-np.cos(elevation)[:, None] * radial, np.sin(elevation)[:, None]]
    )
    hex_points, hex_valid = impact_points_hexagon(forces, _wrench(points, forces))
    cyl_points, cyl_valid = impact_points_cylinder(forces, _wrench(points, forces))
    assert hex_valid.all() and cyl_valid.all()
    gap = np.hypot(*(hex_points - cyl_points)[:, :2].T)
    bound = hexagon_cylinder_discrepancy()
    assert gap.max() <= bound + 1e-12
    assert gap.max() >= bound - 1e-9  # reached at the corners: the bound is tight


def test_discrepancy_is_the_largest_radial_gap():
    theta = np.linspace(0.0, 2.0 * math.pi, 100001)
    normals, h = hexagon_halfspaces()
    radial = np.column_stack([np.cos(theta), np.sin(theta)])
    rim = h / np.max(radial @ normals.T, axis=1)
    gap = np.abs(rim - SHELL_CYLINDER_RADIUS).max()
    assert hexagon_cylinder_discrepancy() == pytest.approx(gap, abs=1e-12)
    assert hexagon_cylinder_discrepancy() == pytest.approx(
        SHELL_CIRCUMRADIUS - SHELL_CYLINDER_RADIUS
    )


# --- Batch, scalar and invariance ---------------------------------------------------------------


def _mixed_wrenches(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Random wrenches: hits, misses, bottom entries, weak forces."""
    rng = np.random.default_rng(7)
    points = rng.uniform([-0.4, -0.4, -0.4], [0.4, 0.4, 0.9], (n, 3))
    forces = rng.normal(size=(n, 3)) * rng.uniform(0.0, 40.0, (n, 1))
    return forces, _wrench(points, forces)


@pytest.mark.parametrize(
    ("batch", "scalar"),
    [
        (impact_points_hexagon, impact_point_hexagon),
        (impact_points_cylinder, impact_point_cylinder),
    ],
)
def test_batch_equals_scalar(batch, scalar):
    forces, torques = _mixed_wrenches(300)
    points, valid = batch(forces, torques)
    assert 0.2 < valid.mean() < 0.9  # the sample really mixes valid and invalid cases
    for k in range(len(forces)):
        hit = scalar(forces[k], torques[k])
        assert hit.valid == valid[k]
        np.testing.assert_array_equal(hit.point, points[k])


@pytest.mark.parametrize("batch", [impact_points_hexagon, impact_points_cylinder])
def test_moving_the_point_along_the_line_changes_nothing(batch):
    forces, torques = _mixed_wrenches(300)
    rng = np.random.default_rng(8)
    r0, direction = line_of_action(forces, torques)
    moved = r0 + rng.uniform(-2.0, 2.0, (len(forces), 1)) * direction
    points, valid = batch(forces, torques)
    points_moved, valid_moved = batch(forces, _wrench(moved, forces))
    np.testing.assert_array_equal(valid, valid_moved)
    np.testing.assert_allclose(points_moved[valid], points[valid], atol=TOL)
