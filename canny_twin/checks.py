"""Input checks shared by every layer: a bad argument, config or dataset, or a diverging loss,
stops with an error that names what is wrong, before anything is simulated or trained."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def require_int(owner: str, name: str, value: Any, *, low: int) -> None:
    """``owner.name`` must be an integer >= ``low`` (bool is not an integer here)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{owner}.{name} must be an integer >= {low}, got {value!r}")


def require_real(
    owner: str, name: str, value: Any, *, low: float, high: float = math.inf, open_low=False
) -> None:
    """``owner.name`` must be a finite number in [low, high] ((low, high] with ``open_low``)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = math.nan
    bad = not math.isfinite(x) or x > high or (x <= low if open_low else x < low)
    if isinstance(value, bool) or bad:
        interval = f"{'(' if open_low else '['}{low:g}, {high:g}]"
        raise ValueError(f"{owner}.{name} must be a finite number in {interval}, got {value!r}")


def require_bool(owner: str, name: str, value: Any) -> None:
    """``owner.name`` must be a bool (a string such as ``"no"`` is not false)."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{owner}.{name} must be True or False, got {value!r}")


def require_instance(owner: str, name: str, value: Any, kind: type | tuple[type, ...]) -> None:
    """``owner.name`` must be an instance of ``kind`` (None is allowed only if it is in kind)."""
    if not isinstance(value, kind):
        kinds = kind if isinstance(kind, tuple) else (kind,)
        names = " or ".join("None" if k is type(None) else k.__name__ for k in kinds)
        raise TypeError(f"{owner}.{name} must be {names}, got {type(value).__name__} {value!r}")


def require_rows(name: str, array: Any, *, cols: int | None = None, ndim: int = 2) -> np.ndarray:
    """``array`` as a float array with at least one row, ``ndim`` dimensions, ``cols`` columns
    (when given) and only finite values; the error names the first bad row."""
    try:
        a = np.asarray(array, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be numeric: {err}") from None
    if a.ndim != ndim or len(a) == 0 or (cols is not None and a.shape[1] != cols):
        want = f"(N >= 1, {cols})" if cols is not None else f"{ndim}-D with N >= 1 rows"
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    finite = np.isfinite(a).reshape(len(a), -1).all(axis=1)
    if not finite.all():
        raise ValueError(
            f"{name} holds NaN or inf in {int((~finite).sum())} rows (first: row "
            f"{int(np.flatnonzero(~finite)[0])})"
        )
    return a


def check_loss(learner: str, loss: float, *, epoch: int, batch: int) -> None:
    """Stop a training run whose loss is no longer finite, naming where it diverged."""
    if not math.isfinite(loss):
        raise FloatingPointError(
            f"{learner}: the training loss became {loss} in epoch {epoch + 1}, batch {batch + 1} "
            "(lower the learning rate, or check the data for extreme values)"
        )
