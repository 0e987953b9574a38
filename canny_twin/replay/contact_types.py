"""A rerun replay of contact events and what the robot makes of them (issue 17).

:func:`write_contact_replay` records one episode of the contact-type dataset
(:func:`canny_twin.data.contact_types.episode`: a collision drive in a room, the force stick's
pushes or leans, or the robot's own violent motion) as a ``.rrd`` file
(:class:`canny_twin.replay.recorder.ReplayRecorder`):

* the robot and its surroundings moving;
* the TDNN's external-force estimate as an arrow ending at the impact point it implies (the
  robot's contact perception, :class:`canny_twin.robot.perception.ContactPerception`), while the
  point is valid;
* at every event the robot perceives, a text entry with the classifier's verdict beside the
  ground truth (the shipped :mod:`contact_type_net <canny_twin.learners.contact_types>`), and a
  marker at the estimate's impact point;
* |F| of the raw reading and of the estimate, and p(push), as time series.

Entities (besides the recorder's ``world/<body>/...``)::

    world/arrows/tdnn            the estimate at its impact point, ARROW_SCALE m/N
    world/points/events          the impact points of the events perceived so far
    events                       TextLog: "<predicted> (truth <label>)" at each event's onset
    plots/force/<raw|tdnn>       |F|, N
    plots/p_push                 the TDNN's push probability
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr

from canny_twin.data import contact_types as data

ARROW_SCALE = 0.01  # m per N: a 50 N push draws half a metre


def estimate_arrow(percept, origin: np.ndarray, rotation: np.ndarray):
    """The perceived force as a world arrow (start, vector) ending at the impact point it
    implies, ARROW_SCALE m/N; None while the percept has no valid point."""
    point = percept.impact_point
    if not np.isfinite(point).all():
        return None
    tip = origin + rotation @ point
    force = rotation @ percept.wrench[:3]
    return tip - ARROW_SCALE * force, ARROW_SCALE * force


@dataclass
class ContactReplaySummary:
    """What a written replay holds."""

    path: Path
    steps: int
    events: list[tuple[int, str, str]]
    """(onset step, predicted class, true class) per event."""


class _Recording:
    """The observer of :func:`canny_twin.data.contact_types.episode` that records each step."""

    def __init__(self, path: Path, name: str) -> None:
        self.path, self.name = path, name
        self.rec = None
        self.points: list[np.ndarray] = []

    def start(self, env) -> None:
        from canny_twin.replay.recorder import ReplayRecorder

        self.twin = env.twin
        self.rec = ReplayRecorder(self.twin.model, self.path, recording_name=self.name)

    def step(self, env, percept, info, ft) -> None:
        origin, rotation = self.twin.sensor_frame()
        arrow = estimate_arrow(percept, origin, rotation)
        arrows = {} if arrow is None else {"tdnn": arrow}
        point = percept.impact_point
        scalars = {
            "force/raw": float(np.linalg.norm(np.asarray(ft, float)[:3])),
            "force/tdnn": percept.force,
            "p_push": percept.p_push,
        }
        self.rec.log_step(self.twin.data, scalars=scalars, arrows=arrows)
        self.points.append(
            origin + rotation @ point if np.isfinite(point).all() else np.full(3, np.nan)
        )


def write_contact_replay(
    path: str | Path, kind: str = "lean", *, seed: int = 0, seconds: float = 20.0, net=None
) -> ContactReplaySummary:
    """Record one ``kind`` episode (of :data:`canny_twin.data.contact_types.KINDS`) of the test
    split with ``seed`` to ``path`` (.rrd), classifying its events with ``net`` (default: the
    shipped contact-type net, checksum verified)."""
    if kind not in data.KINDS:
        raise ValueError(f"kind must be one of {data.KINDS}, got {kind!r}")
    if net is None:
        from canny_twin.data.shipped import verified_file
        from canny_twin.learners.contact_types import load_checkpoint
        from canny_twin.studies.contact_types import SHIPPED

        net = load_checkpoint(verified_file(SHIPPED))
    path = Path(path)
    recording = _Recording(path, f"contact types: {kind}")
    job = (kind, "test", 0, seed, data.ContactTypesConfig(seconds=seconds))
    try:
        log, contact, onsets = data.episode(job, observer=recording)
        windows = np.array([data.window(log, k) for k in onsets], dtype=np.float32).reshape(
            -1, data.WINDOW, len(data.CHANNELS)
        )
        predicted = net.predict(windows) if len(windows) else np.zeros(0, int)
        events = []
        rec = recording.rec
        for k, p in zip(onsets, predicted, strict=True):
            truth = data.CLASSES[data.event_label(k, contact, kind)]
            events.append((int(k), data.CLASSES[int(p)], truth))
            rec.log_text("events", f"{data.CLASSES[int(p)]} (truth {truth})", step=int(k))
        marks = np.array([recording.points[k] for k, _, _ in events]).reshape(-1, 3)
        marks = marks[np.isfinite(marks).all(axis=1)]
        if len(marks):
            rec.log_static("world/points/events", rr.Points3D(marks, radii=0.03))
        rec.close()
    except BaseException:
        if recording.rec is not None:
            recording.rec.abort()
        raise
    return ContactReplaySummary(path=path, steps=len(contact), events=events)
