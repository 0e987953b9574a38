"""A rerun replay of one CannyForce-v0 episode with the force filters running on it (chapter 3).

:func:`write_force_replay` drives the robot with the built-in teleoperator while the force stick
presses the shell, feeds every 50 Hz F/T and IMU sample to each filter through its streaming
``update`` (exactly as on the robot), and records as a ``.rrd`` file
(:class:`canny_twin.replay.recorder.ReplayRecorder`):

* the robot, the floor and the stick moving;
* the true force as an arrow ending at its true impact point (from the stick's contact), and
  each filter's estimate as an arrow ending at the impact point it implies (the exact hexagon,
  Eq. 3.1-3.4, :func:`canny_twin.robot.geometry.impact_point_hexagon`), drawn while the filter
  reports a contact (``p >= 0.5``) and the point is valid;
* the LED ring showing the shown filter's estimate (:func:`canny_twin.robot.sensors.led_colors`), as
  the robot's own LEDs show what it perceives;
* the raw F/T reading, every filter's output and the truth as time series, one plot per wrench
  component, plus each filter's contact probability against the true contact.

Entities (besides the recorder's ``world/<body>/...``)::

    world/arrows/true                 true force at its impact point, ARROW_SCALE m/N
    world/arrows/<filter>             a filter's estimate at its impact point
    plots/wrench/<Fx|Fy|Fz|tx|ty|tz>/<raw|true|filter>   N or N m, sensor frame
    plots/contact/<true|filter>       1 while the stick touches / the filter's probability

The lowpass filter runs causally here, so its curve lags the truth by its group delay (the
benchmark's evaluation compensates the delay; a replay shows what the robot would see).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from canny_twin.robot.constants import CONTROL_HZ
from canny_twin.robot.geometry import impact_point_hexagon
from canny_twin.robot.sensors import led_colors

ARROW_SCALE = 0.01  # m of arrow per N
COMPONENTS = ("Fx", "Fy", "Fz", "tx", "ty", "tz")
CONTACT_P = 0.5  # a filter's contact probability from which its estimate is drawn


@dataclass(frozen=True)
class ForceReplaySummary:
    """What a written force replay holds."""

    path: Path
    frames: int
    contact_frames: int
    """Frames in which the stick touched the shell."""
    mean_force_error: dict[str, float]
    """Per series (``raw`` and each filter): mean |‖F_est‖ - ‖F_true‖| over all frames, N."""


def _arrow(rot: np.ndarray, origin: np.ndarray, point: np.ndarray, force: np.ndarray):
    """(origin, vector) in the world of a force (sensor frame) whose head is at ``point``."""
    head = origin + rot @ point
    vector = ARROW_SCALE * (rot @ force)
    return head - vector, vector


def _blueprint():
    """Default layout: the robot beside the force components and the contact probabilities."""
    import rerun.blueprint as rrb

    plots = [rrb.TimeSeriesView(origin=f"plots/wrench/{c}", name=c) for c in ("Fx", "Fy", "Fz")]
    plots.append(rrb.TimeSeriesView(origin="plots/contact", name="contact"))
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Spatial3DView(origin="world", name="Canny"), rrb.Vertical(*plots)),
        collapse_panels=True,
    )


def _check_arguments(filters: Mapping[str, object], show: str | None, seconds: float) -> str:
    """The filter names, the shown one (default ``"nn"`` if present, else the last) and the
    length; returns the shown filter's name."""
    if not filters:
        raise ValueError("write_force_replay needs at least one filter")
    for name in filters:
        if name in ("raw", "true"):
            raise ValueError(f"filter name {name!r} is reserved for the raw and true series")
    if show is None:
        show = "nn" if "nn" in filters else list(filters)[-1]
    if show not in filters:
        raise ValueError(f"show={show!r} is not one of the filters {sorted(filters)}")
    if not (np.isfinite(seconds) and seconds > 0):
        raise ValueError(f"seconds must be positive, got {seconds}")
    return show


def _run_filters(filters, ft, imu, frame, show, series, probs, arrows) -> np.ndarray:
    """One sample through every filter: its estimate and contact probability into ``series``
    and ``probs``, an arrow at its impact point when it sees contact; returns the force the
    LED ring shows (the ``show`` filter's, zero without contact)."""
    rot, origin = frame
    led_force = np.zeros(3)
    for name, f in filters.items():
        est, p = f.update(ft, imu)
        est = np.asarray(est, dtype=np.float64)
        series[name], probs[name] = est, float(p)
        if p >= CONTACT_P:
            hit = impact_point_hexagon(est[:3], est[3:])
            if hit.valid:
                arrows[name] = _arrow(rot, origin, hit.point, est[:3])
            if name == show:
                led_force = est[:3]
    return led_force


def write_force_replay(
    path: str | Path,
    filters: Mapping[str, object],
    *,
    floor: str = "vinyl",
    motion: bool = True,
    seed: int = 0,
    seconds: float = 20.0,
    show: str | None = None,
) -> ForceReplaySummary:
    """Record a ``seconds`` long CannyForce-v0 episode with ``filters`` to ``path`` (.rrd).

    ``filters`` maps names to :class:`canny_twin.learners.force_filters.ForceFilter` objects;
    each is reset first. ``show`` names the filter the LED ring displays (default: ``"nn"`` if
    present, else the last one). The episode is reproducible from ``seed`` (environment reset,
    teleoperator and press schedule).
    """
    from canny_twin.envs.force import CannyForceEnv, TeleopPolicy
    from canny_twin.replay.recorder import ReplayRecorder

    show = _check_arguments(filters, show, seconds)
    frames = max(1, round(seconds * CONTROL_HZ))
    env = CannyForceEnv(floor=floor, motion=motion)
    twin = env.twin
    ids = twin.ids
    for f in filters.values():
        f.reset()
    teleop = TeleopPolicy(seed)
    _, info = env.reset(seed=seed)
    zero = np.zeros(3)
    errors = {name: 0.0 for name in ("raw", *filters)}
    contact_frames = 0
    path = Path(path)
    with ReplayRecorder(twin.model, path, recording_name=f"force {floor}") as rec:
        rec.send_blueprint(_blueprint())
        for _ in range(frames):
            obs, _, tipped, _, info = env.step(teleop(info["pose"]) if motion else zero)
            ft, imu = obs[:6].astype(np.float64), obs[6:].astype(np.float64)
            origin, rot = twin.sensor_frame()  # the frame of the reading and the ground truth
            true = np.asarray(info["wrench"], dtype=np.float64)
            contact = bool(info["contact"])
            contact_frames += contact
            true_norm = float(np.linalg.norm(true[:3]))
            series = {"raw": ft, "true": true}
            probs = {"true": float(contact)}
            arrows = {}
            if contact:
                arrows["true"] = _arrow(rot, origin, np.asarray(info["impact_point"]), true[:3])
            led_force = _run_filters(filters, ft, imu, (rot, origin), show, series, probs, arrows)
            for name in errors:
                errors[name] += abs(float(np.linalg.norm(series[name][:3])) - true_norm)
            scalars = {
                f"wrench/{c}/{name}": float(v[i])
                for name, v in series.items()
                for i, c in enumerate(COMPONENTS)
            }
            scalars.update({f"contact/{name}": p for name, p in probs.items()})
            rec.log_step(
                twin.data,
                scalars=scalars,
                arrows=arrows,
                geom_colors=dict(zip(ids.led_geoms.tolist(), led_colors(led_force), strict=True)),
            )
            if tipped:
                break
    env.close()
    n = rec.n_steps
    return ForceReplaySummary(
        path=path,
        frames=n,
        contact_frames=int(contact_frames),
        mean_force_error={k: v / n for k, v in errors.items()},
    )
