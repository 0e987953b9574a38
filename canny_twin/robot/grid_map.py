"""The occupancy-grid format of the robot's maps (thesis Sec. 4.4.1): the one place both the
mapping scene that writes maps and the collision learner that reads them take it from.

A map is a float array on a :class:`Grid`: ``map[row, col]`` with rows along world y and columns
along world x, cell (r, c) covering ``[x0 + c res, x0 + (c + 1) res) x [y0 + r res,
y0 + (r + 1) res)``; occupancy is ternary: free 0, unknown 0.5, occupied 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FREE, UNKNOWN, OCCUPIED = 0.0, 0.5, 1.0


@dataclass(frozen=True)
class Grid:
    """Placement of a map: world position of cell (0, 0)'s corner, cell size and shape."""

    x0: float
    y0: float
    resolution: float
    rows: int
    cols: int

    @property
    def shape(self) -> tuple[int, int]:
        return (self.rows, self.cols)

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """World x (cols,) and y (rows,) of the cell centres."""
        xs = self.x0 + (np.arange(self.cols) + 0.5) * self.resolution
        ys = self.y0 + (np.arange(self.rows) + 0.5) * self.resolution
        return xs, ys

    def to_cell(self, xy: np.ndarray) -> np.ndarray:
        """(row, col) int indices of world points (N, 2) (may lie outside the grid)."""
        xy = np.asarray(xy, dtype=np.float64)
        col = np.floor((xy[..., 0] - self.x0) / self.resolution).astype(np.int64)
        row = np.floor((xy[..., 1] - self.y0) / self.resolution).astype(np.int64)
        return np.stack([row, col], axis=-1)

    def to_world(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """World (x, y) of cell centres, shape (..., 2)."""
        x = self.x0 + (np.asarray(cols) + 0.5) * self.resolution
        y = self.y0 + (np.asarray(rows) + 0.5) * self.resolution
        return np.stack([x, y], axis=-1)

    def as_tuple(self) -> tuple[float, float, float, int, int]:
        return (self.x0, self.y0, self.resolution, self.rows, self.cols)


# --- patches (network input, Sec. 4.3.1) --------------------------------------------------------


def validate_map(occupancy: object) -> np.ndarray:
    """The map as a 2-D float32 array with values in [0, 1]; ValueError naming the problem."""
    if not isinstance(occupancy, np.ndarray):
        raise ValueError(f"occupancy map must be a numpy array, got {type(occupancy).__name__}")
    if occupancy.dtype.kind != "f":
        raise ValueError(
            f"occupancy map must be float (free 0, unknown 0.5, occupied 1), got {occupancy.dtype}"
        )
    if occupancy.ndim != 2 or min(occupancy.shape) < 1:
        raise ValueError(f"occupancy map must be 2-D (rows, cols), got shape {occupancy.shape}")
    if not np.isfinite(occupancy).all() or occupancy.min() < 0.0 or occupancy.max() > 1.0:
        raise ValueError("occupancy map values must be finite and within [0, 1]")
    return occupancy.astype(np.float32, copy=False)


def patch_offsets(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Patch-frame offsets in cells: forward (n, n) along columns and left along rows, so the
    patch row ``n // 2`` and column ``n // 2`` hold the centre cell."""
    k = np.arange(n) - n // 2
    return np.broadcast_to(k[None, :], (n, n)), np.broadcast_to(k[:, None], (n, n))


def extract_patches(
    occupancy: np.ndarray, grid: Grid, poses: np.ndarray, n: int = 60, *, in_cells: bool = False
) -> np.ndarray:
    """Patches (N, n, n) float32 centred on poses (N, 3) = (x, y, heading) and rotated to the
    heading: patch[i, j] samples the map (nearest cell) at pose + R(heading) (j - n/2, i - n/2)
    cells, so the heading points along the patch columns. Outside the map reads unknown.

    ``in_cells``: poses are given in continuous cell units (x = col + 0.5 at a cell centre).
    """
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    if in_cells:
        u0, v0 = poses[:, 0], poses[:, 1]
    else:
        u0 = (poses[:, 0] - grid.x0) / grid.resolution
        v0 = (poses[:, 1] - grid.y0) / grid.resolution
    fwd, left = patch_offsets(n)
    c, s = np.cos(poses[:, 2])[:, None, None], np.sin(poses[:, 2])[:, None, None]
    u = u0[:, None, None] + c * fwd - s * left
    v = v0[:, None, None] + s * fwd + c * left
    cols = np.floor(u).astype(np.int64)
    rows = np.floor(v).astype(np.int64)
    inside = (rows >= 0) & (rows < occupancy.shape[0]) & (cols >= 0) & (cols < occupancy.shape[1])
    out = np.full(rows.shape, UNKNOWN, dtype=np.float32)
    out[inside] = occupancy[rows[inside], cols[inside]]
    return out
