"""A rerun replay of the reaction policy in the study's hallway (issue 17 item 5).

:func:`write_reaction_replay` records one ``CannyPush-v0`` episode with ``reaction=True``
(:class:`canny_twin.envs.reaction.ContactReaction`), the robot driven by the study's path
follower on the straight line to the goal (:class:`canny_twin.envs.drive_policies.
HallwayFollower`), as a ``.rrd`` file (:class:`canny_twin.replay.recorder.ReplayRecorder`):

* the hallway, the robot and the articulated person moving;
* the hands' true force on the shell as arrows at their contact points;
* the TDNN's estimate (what the reaction acts on) as an arrow ending at the impact point it
  implies, while the point is valid;
* at every classified event, a text entry with its class and what the robot does next, and a
  marker at the point where it was perceived;
* |F| of the hands and of the estimate, p(push) and the reaction's mode as time series.

Entities (besides the recorder's ``world/<body>/...``)::

    world/arrows/hand            the hands' force at their contact points, ARROW_SCALE m/N
    world/arrows/tdnn            the estimate at its impact point, ARROW_SCALE m/N
    world/points/events          the perceived impact points of the classified events (static)
    events                       TextLog: "<class> -> <mode>" at each event's classification
    plots/force/<hand|tdnn>      |F|, N
    plots/p_push                 the TDNN's push probability
    plots/mode                   the reaction's mode, its index in MODES
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from canny_twin.replay.contact_types import ARROW_SCALE, estimate_arrow


@dataclass
class ReactionReplaySummary:
    """What a written replay holds."""

    path: Path
    steps: int
    events: list[tuple[int, str, str]]
    """(step, class, the reaction's mode after it) per classified event."""
    reached: bool
    stopped: bool


def write_reaction_replay(
    path: str | Path, *, participant: int | str = 0, seed: int = 0, max_steps: int = 2000
) -> ReactionReplaySummary:
    """Record one reaction episode of ``participant`` from ``seed`` to ``path`` (.rrd), at most
    ``max_steps`` control steps (the registration's 2,000 by default)."""
    import rerun as rr

    from canny_twin.envs.drive_policies import HallwayFollower
    from canny_twin.envs.push import CannyPushEnv
    from canny_twin.envs.reaction import MODES
    from canny_twin.replay.push import contact_points
    from canny_twin.replay.recorder import ReplayRecorder

    if int(max_steps) < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps}")
    path = Path(path)
    env = CannyPushEnv(participant=participant, reaction=True)
    rec = None
    try:
        _, info = env.reset(seed=seed)
        policy = HallwayFollower(info["robot_xy"], info["goal_xy"], env.action_space.high)
        rec = ReplayRecorder(env.twin.model, path, recording_name="reaction in the hallway")
        events, marks = [], []
        terminated = truncated = False
        k = 0
        while k < max_steps and not (terminated or truncated):
            _, _, terminated, truncated, info = env.step(
                policy(env.twin.base_pose()).astype(np.float32)
            )
            percept = env.percept
            origin, rotation = env.twin.sensor_frame()
            arrow = estimate_arrow(percept, origin, rotation)
            arrows = {} if arrow is None else {"tdnn": arrow}
            points, forces = contact_points(env.scene)
            if len(points):
                arrows["hand"] = (points - ARROW_SCALE * forces, ARROW_SCALE * forces)
            scalars = {
                "force/hand": float(np.linalg.norm(info["hand_force"])),
                "force/tdnn": percept.force,
                "p_push": percept.p_push,
                "mode": float(MODES.index(info["reaction_mode"])),
            }
            rec.log_step(env.twin.data, scalars=scalars, arrows=arrows)
            if info["contact_type"]:
                event = env.reaction.last_event
                events.append((k, info["contact_type"], info["reaction_mode"]))
                rec.log_text("events", f"{info['contact_type']} -> {info['reaction_mode']}",
                             step=k)  # fmt: skip
                if np.isfinite(event.impact_point).all():
                    marks.append(event.impact_point)
            k += 1
        if marks:
            rec.log_static("world/points/events", rr.Points3D(np.array(marks), radii=0.03))
        rec.close()
    except BaseException:
        if rec is not None:
            rec.abort()
        raise
    finally:
        env.close()
    return ReactionReplaySummary(
        path=path,
        steps=k,
        events=events,
        reached=bool(info["is_success"]),
        stopped=info["reaction_mode"] == "stopped",
    )
