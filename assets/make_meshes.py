"""Write the shell and wheel meshes of the Canny twin as binary STL files.

Usage::

    python assets/make_meshes.py          # (re)write assets/meshes/shell.stl and wheel.stl
    python assets/make_meshes.py --check  # exit 1 if the files on disk are missing or stale

The meshes come from :mod:`canny_twin.robot.geometry` with the default dimensions of
:mod:`canny_twin.robot.constants`: binary STL with an all-zero header, float32 normals and vertices
in the functions' deterministic order. Each mesh is checked to be watertight, consistently wound
and of positive volume before it is written.

A file counts as current when its geometry matches the regenerated mesh within
:data:`TOLERANCE` (1 micrometre), not when its bytes do. The bytes depend on the last bits of
the floating point of numpy's LAPACK: the shell's corners at 90 and 270 degrees are solved as
the intersection of two side planes (``np.linalg.solve``), and their x coordinate, 0 in exact
arithmetic, comes out as round-off of about 1e-16 m whose value depends on the OpenBLAS kernel
the CPU selects (5.55e-17 and -1.11e-16 m with the Haswell or Zen kernels, 6.15e-17 and
-8.74e-17 m with SkylakeX, the values in the committed shell.stl). float32 stores such tiny numbers
exactly, so they change the file's bytes but not the geometry. Without ``--check`` a file is
only rewritten when it is stale or missing (``--force`` rewrites it anyway), so regenerating on
another machine does not churn the committed meshes.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import cKDTree
from trimesh.exchange.stl import export_stl

from canny_twin.robot.constants import SHELL_MESH
from canny_twin.robot.geometry import hexagonal_prism, lobed_wheel

ASSETS = Path(__file__).resolve().parent
MESHES = {
    ASSETS / SHELL_MESH: hexagonal_prism,
    ASSETS / "meshes" / "wheel.stl": lobed_wheel,
}

# Largest vertex offset (m, per coordinate) at which a file still counts as current. It must
# exceed the float32 spacing of the stored coordinates (at most 1.2e-7 m below 2 m; the meshes
# lie within 1 m of their origin), since a float64 change in the last bits can flip a float32
# rounding by one step; and it must lie far below any real change of a dimension: a 1 mm change
# moves vertices by 1000 times this. A micrometre is also far below what the physics resolves
# (the wheel's flat facets already cut 0.05 mm inside the rim curve).
TOLERANCE = 1e-6

_STL_RECORD = np.dtype([("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attr", "<u2")])


def mesh_bytes(mesh: trimesh.Trimesh) -> bytes:
    """Binary STL of ``mesh`` after checking that it is a closed, outward-wound solid."""
    if not (mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0.0):
        raise RuntimeError("mesh is not a watertight, consistently wound solid")
    data = export_stl(mesh)
    # Round trip through the STL reader: float32 storage must keep the mesh closed.
    loaded = trimesh.load_mesh(trimesh.util.wrap_as_stream(data), file_type="stl")
    if not loaded.is_watertight:
        raise RuntimeError("mesh is not watertight after the STL round trip")
    return data


def stl_triangles(data: bytes) -> np.ndarray:
    """Triangles (n, 3, 3) of a binary STL, vertices in the file's order, as float64."""
    if len(data) < 84:
        raise ValueError("not a binary STL: shorter than its 84-byte header")
    count = int(np.frombuffer(data, "<u4", count=1, offset=80)[0])
    if len(data) != 84 + count * _STL_RECORD.itemsize:
        raise ValueError(f"not a binary STL of {count} triangles: {len(data)} bytes")
    return np.frombuffer(data, _STL_RECORD, offset=84)["vertices"].astype(np.float64)


def mesh_deviation(a: np.ndarray, b: np.ndarray) -> float:
    """Largest vertex offset (m, max norm) between triangle sets ``a`` and ``b`` (n, 3, 3).

    Each triangle of ``a`` is matched to the nearest triangle of ``b`` in any of its three
    cyclic vertex orders (the same winding, so a flipped face does not match), in the max norm
    over its nine coordinates. The result does not depend on the order of the triangles or on
    which vertex a triangle starts at. It is infinite when the triangle counts differ or the
    matching is not one to one (a triangle of ``b`` left without a partner).
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 3 or a.shape[1:] != (3, 3):
        return math.inf
    n = len(b)
    if n == 0:
        return 0.0
    rotations = np.concatenate([np.roll(b, -k, axis=1) for k in range(3)]).reshape(3 * n, 9)
    distance, index = cKDTree(rotations).query(a.reshape(n, 9), p=np.inf)
    if len(np.unique(index % n)) != n:
        return math.inf
    return float(distance.max())


def is_current(path: Path, data: bytes, tolerance: float = TOLERANCE) -> bool:
    """Whether the STL at ``path`` holds the geometry of ``data`` within ``tolerance`` (m)."""
    if not path.is_file():
        return False
    try:
        on_disk = stl_triangles(path.read_bytes())
    except ValueError:
        return False
    return mesh_deviation(on_disk, stl_triangles(data)) <= tolerance


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same folder and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the usual file mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only check the files are current")
    parser.add_argument(
        "--force", action="store_true", help="rewrite the files even where they are current"
    )
    args = parser.parse_args(argv)
    stale = []
    for path, build in MESHES.items():
        mesh = build()
        data = mesh_bytes(mesh)
        name = path.relative_to(ASSETS)
        current = is_current(path, data)
        if args.check:
            if not current:
                stale.append(str(name))
            continue
        if current and not args.force:
            print(f"{name}: current (geometry within {TOLERANCE:g} m), not rewritten")
            continue
        write_atomic(path, data)
        lo, hi = mesh.bounds
        print(
            f"{name}: {len(mesh.vertices)} vertices, {len(mesh.faces)} faces, "
            f"volume {mesh.volume:.6g} m^3, bounds {lo.round(6).tolist()} .. "
            f"{hi.round(6).tolist()}, {len(data)} bytes"
        )
    if stale:
        print("stale or missing (run python assets/make_meshes.py):", ", ".join(stale))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
