"""Evaluation metrics of thesis Sec. 3.5 (Eq. 3.32-3.34, Table 3.2), as small pure functions.

Wrenches are (N, 6) arrays (F then tau, sensor frame); impact points come from the exact
hexagonal shell (:func:`canny_twin.robot.geometry.impact_points_hexagon`), angles are in degrees.
The impact point distance e_r and the force angle e_angle are evaluated on the frames that have
a ground-truth impact, a predicted |F| >= 5 N and a valid predicted impact point for *every*
compared approach (Sec. 3.5.3, "for a fair comparison"): :func:`common_impact_frames` builds
that mask from all methods' predictions at once.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from canny_twin.robot.geometry import IMPACT_MIN_FORCE, impact_points_hexagon

__all__ = [
    "common_impact_frames",
    "e_angle",
    "e_force",
    "e_impact",
    "force_magnitude",
    "invalid_impact_pct",
    "predicted_impacts",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def force_magnitude(wrench: FloatArray) -> FloatArray:
    """||F||_2 per frame (N,)."""
    return np.linalg.norm(np.asarray(wrench, dtype=float)[:, :3], axis=1)


def e_force(pred: FloatArray, true: FloatArray) -> float:
    """e_||F|| (Eq. 3.32): mean |(||F_e|| - ||F^_e||)| over all frames, N."""
    return float(np.mean(np.abs(force_magnitude(pred) - force_magnitude(true))))


def predicted_impacts(pred: FloatArray) -> tuple[FloatArray, BoolArray]:
    """Impact points (N, 3) and validity (N,) of predicted wrenches on the exact hexagon."""
    pred = np.asarray(pred, dtype=float)
    return impact_points_hexagon(pred[:, :3], pred[:, 3:])


def e_impact(points: FloatArray, true_points: FloatArray, mask: BoolArray) -> float:
    """e_r (Eq. 3.33): mean ||r - r^|| over the masked frames, m (NaN if none)."""
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return float("nan")
    return float(np.mean(np.linalg.norm(points[mask] - true_points[mask], axis=1)))


def e_angle(pred: FloatArray, true: FloatArray, mask: BoolArray) -> float:
    """e_angle (Eq. 3.34): mean angle between predicted and true force vectors, degrees."""
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return float("nan")
    a = np.asarray(pred, dtype=float)[mask, :3]
    b = np.asarray(true, dtype=float)[mask, :3]
    # atan2(|a x b|, a . b) is accurate for small and large angles alike
    ang = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.sum(a * b, axis=1))
    return float(np.degrees(np.mean(ang)))


def invalid_impact_pct(pred: FloatArray, min_force: float = IMPACT_MIN_FORCE) -> float:
    """Table 3.2: among frames with predicted ||F|| >= 5 N, the % whose impact point is invalid
    (the line of action misses the shell or enters through its bottom)."""
    strong = force_magnitude(pred) >= min_force
    if not strong.any():
        return float("nan")
    _, valid = predicted_impacts(pred)
    return float(100.0 * np.mean(~valid[strong]))


def common_impact_frames(
    preds: Mapping[str, FloatArray],
    contact: BoolArray,
    true_points: FloatArray,
    min_force: float = IMPACT_MIN_FORCE,
) -> tuple[BoolArray, dict[str, FloatArray]]:
    """Frames for e_r and e_angle, and every method's predicted impact points.

    A frame counts when it has a ground-truth impact (``contact`` and a finite true point) and,
    for every method, the predicted ||F|| >= ``min_force`` and a valid predicted impact point.
    """
    mask = np.asarray(contact, dtype=bool) & np.all(np.isfinite(true_points), axis=1)
    points = {}
    for name, pred in preds.items():
        pts, valid = predicted_impacts(pred)
        points[name] = pts
        mask &= valid & (force_magnitude(pred) >= min_force)
    return mask, points
