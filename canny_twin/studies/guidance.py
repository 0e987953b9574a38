"""Sec. 2.4.4's person guidance experiment on ``CannyGuide-v0``: perceive, pick up, guide.

The thesis' robot behaviour as a policy over the environment's camera and odometry
(:class:`GuidancePolicy`):

1. **Perception**: detections of each new camera frame (15 Hz) go through the EKF + HMM tracker
   (:class:`canny_twin.learners.people_tracker.PeopleTracker`) in the world frame of odometry.
2. **Pick-up**: the first track in the area of interest (3 m, +-20 deg of the camera axis)
   slower than 0.25 m/s is the follower; its most likely HMM class picks the goal (stairs for a
   pedestrian, elevator otherwise), v0 (0.4 or 0.2 m/s) and d_p = its distance + 0.2 m.
3. **Guidance**: an omnidirectional path follower along the straight path to the goal at v_t
   (Eq. 2.23 at every frame, 0 <= v_t <= 0.5 m/s), while the base turns the rear camera to the
   follower (Eq. 2.22); a lost follower (track deleted) makes the robot turn its front to the
   path and drive on at v0.

**Detections.** Until a trained detector is shipped (issue 16 item 4: it trains from scratch and
needs a GPU at the thesis' size), ``detector="truth"`` stands in for it: the twin's ground-truth
follower position through the camera model, with half the sigmas of the tracker's default
observation noise, a class confusion of 90 % correct and 5 % missed frames. Figures made with it
measure the tracker and the guidance laws, not a detector; every result says which detector it
used.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np

from canny_twin.atomic import write_json
from canny_twin.learners import people_tracker as pt
from canny_twin.mobility_classes import CLASSES
from canny_twin.provenance import REPO, provenance
from canny_twin.robot import camera as K
from canny_twin.robot.kinematics import world_to_body
from canny_twin.scenes import guidance as G
from canny_twin.scenes.navigation import wrap_angle

RESULTS = REPO / "results"
PICKUP_SPEED = 0.25  # m/s (Sec. 2.4.4)
K_OMEGA = 1.0  # 1/s, Eq. 2.22's gain (the thesis gives none)
K_V = 0.05  # 1/s per frame, Eq. 2.23's gain (the thesis gives none)
LATERAL_GAIN = 1.0  # 1/s: the path follower's correction towards the path
LATERAL_MAX = 0.2  # m/s (DESIGN.md: sideways correction limited to 0.2 m/s)
CENTROID_HEIGHT = 0.85  # m: the truth detector's centroid above the floor
TRUTH_NOISE = 0.5  # of the tracker's observation-noise sigmas: R, measured by Eq. 2.14 on a
# detector with outliers, is wider than the core of its residuals
TRUTH_CORRECT = 0.9
TRUTH_MISS = 0.05
THESIS = {"correct_class_runs": 20, "correct_goal_runs": 20, "kept_track_runs": 17,
          "class_correct_frames_pct": 92.9, "mean_speed": 0.38, "mean_speed_aids": 0.36,
          "mean_speed_pedestrians": 0.42}  # fmt: skip


def truth_detections(info: dict, pose, intr: K.Intrinsics, rng: np.random.Generator) -> list:
    """The stand-in detector: the follower's true position seen through the camera model."""
    if rng.random() < TRUTH_MISS:
        return []
    pos, rot = K.optical_pose_from_odometry(*pose, facing="rear")
    p = K.world_to_optical(np.array([*info["follower_xy"], CENTROID_HEIGHT]), pos, rot)
    if not (K.MIN_DEPTH <= p[2] <= K.MAX_DEPTH):
        return []
    u, v = intr.project(p)
    if not (0 <= u < intr.width and 0 <= v < intr.height):
        return []
    sigma = TRUTH_NOISE * np.sqrt(np.diag(pt.default_observation_noise()))
    u, v, z = np.array([u, v, p[2]]) + sigma * rng.standard_normal(3)
    true = CLASSES.index(info["follower_class"])
    cls = true if rng.random() < TRUTH_CORRECT else int(rng.choice(
        [c for c in range(len(CLASSES)) if c != true]))  # fmt: skip
    return [pt.Detection(float(u), float(v), float(max(z, 0.2)), cls)]


@dataclass
class GuidancePolicy:
    """The thesis' guidance behaviour (module docstring) as a stateful policy."""

    intr: K.Intrinsics
    tracker: pt.PeopleTracker = field(init=False)
    follower: int | None = None
    goal: str | None = None
    v: float = 0.0
    v0: float = 0.0
    target: float = 0.0
    lost: bool = False
    classes_seen: list = field(default_factory=list)
    _rel: np.ndarray | None = None  # the follower in the robot frame, at the last frame

    def __post_init__(self) -> None:
        self.tracker = pt.PeopleTracker(self.intr)

    def observe(self, detections, pose, dt: float) -> None:
        camera = K.optical_pose_from_odometry(*pose, facing="rear")
        tracks = self.tracker.step(detections, camera, dt)
        if self.follower is None:
            for t in tracks:
                speed = float(np.hypot(*t.velocity))
                slow = t.age >= 3 and speed < PICKUP_SPEED
                if slow and G.in_area_of_interest(t.position[:2], pose):
                    self.follower = t.id
                    cls = t.most_likely_class
                    self.goal = G.goal_for(CLASSES[cls])
                    self.v0 = pt.initial_guidance_speed(cls)
                    self.v = self.v0
                    # d_p in the frame Eq. 2.23 measures in: the robot's x (the camera sits
                    # 0.29 m behind the centre; a camera distance here would stall the robot).
                    rel = _to_robot(t.position[:2], pose)
                    self.target = pt.guidance_target(abs(float(rel[0])))
                    break
            return
        mine = [t for t in tracks if t.id == self.follower]
        if not mine:
            self.lost = True
            return
        t = mine[0]
        self.classes_seen.append(t.most_likely_class)
        rel = _to_robot(t.position[:2], pose)
        self.v = pt.guidance_speed(self.v, rel[0], self.target, K_V)
        self._rel = rel

    def action(self, pose) -> np.ndarray:
        if self.goal is None:
            return np.zeros(3)
        goal = G.GOALS[self.goal]
        start = np.array(G.WAIT_POSE[:2])
        along = (goal - start) / np.linalg.norm(goal - start)
        xy = np.array(pose[:2])
        normal = np.array([-along[1], along[0]])
        off = float(np.dot(xy - start, normal))
        speed = self.v0 if self.lost else self.v
        world = (
            speed * along - float(np.clip(LATERAL_GAIN * off, -LATERAL_MAX, LATERAL_MAX)) * normal
        )
        body = world_to_body(world, pose[2])
        if self.lost:  # turn the front to the path
            omega = K_OMEGA * wrap_angle(math.atan2(along[1], along[0]) - pose[2])
        else:  # the rear camera to the follower (none seen yet: no turn)
            omega = 0.0 if self._rel is None else pt.turn_rate(self._rel, K_OMEGA)
        return np.array([body[0], body[1], omega], dtype=np.float32)


def _to_robot(xy, pose) -> np.ndarray:
    """A world point in the robot frame (x forward, y left) of ``pose``."""
    return world_to_body(np.asarray(xy, float) - np.asarray(pose[:2], float), pose[2])


def _pose(obs) -> tuple[float, float, float]:
    odo = obs["odometry"] if isinstance(obs, dict) else obs
    return float(odo[0]), float(odo[1]), math.atan2(float(odo[3]), float(odo[2]))


def run_guidance(cls: str, seed: int, *, detector: str = "truth", camera_size=(480, 270),
                 max_steps: int = 3000) -> dict:  # fmt: skip
    """One guidance run with a follower of class ``cls``; returns the run's figures."""
    if detector != "truth":
        raise ValueError(
            f"detector must be 'truth' until a trained detector ships, got {detector!r}"
        )
    env = gym.make("CannyGuide-v0", follower_class=cls, camera_size=camera_size,
                   max_episode_steps=max_steps)  # fmt: skip
    intr = K.Intrinsics.kinect(*(camera_size or (K.WIDTH, K.HEIGHT)))
    rng = np.random.default_rng([seed, 0x6D1])
    obs, info = env.reset(seed=seed)
    policy = GuidancePolicy(intr)
    frame_dt, next_frame, t = 1.0 / K.FPS, 0.0, 0.0
    speeds, picked_at, steps, end = [], None, 0, None
    try:
        while steps < max_steps:
            steps += 1
            pose = _pose(obs)
            if t + 1e-9 >= next_frame:
                policy.observe(truth_detections(info, pose, intr, rng), pose, frame_dt)
                next_frame += frame_dt
                if policy.goal is not None and picked_at is None:
                    picked_at = t
            obs, _, terminated, truncated, info = env.step(policy.action(pose))
            t += env.unwrapped.dt
            if policy.goal is not None:
                speeds.append(float(np.hypot(*obs["odometry"][4:6]))
                              if isinstance(obs, dict) else 0.0)  # fmt: skip
            if terminated or truncated:
                end = "terminated" if terminated else "truncated"
                break
    finally:
        env.close()
    true = CLASSES.index(cls)
    seen = policy.classes_seen
    return {
        "class": cls, "seed": seed, "detector": detector,
        "perceived_goal": policy.goal, "correct_goal": G.goal_for(cls),
        "reached_goal": info["reached_goal"], "success": bool(info["is_success"]),
        "kept_track": not policy.lost and policy.goal is not None,
        "class_correct_frames_pct": 100.0 * float(np.mean(np.array(seen) == true))
        if seen else None,
        "mean_speed": float(np.mean(speeds)) if speeds else None,
        "pickup_s": picked_at, "steps": steps, "end": end,
    }  # fmt: skip


def run(*, runs_per_class: int, seed: int, out: Path, log=print) -> dict:
    t0 = time.perf_counter()
    rows = []
    for c, cls in enumerate(CLASSES):
        for i in range(runs_per_class):
            row = run_guidance(cls, seed * 1000 + 10 * c + i)
            rows.append(row)
            log(f"  {cls} run {i}: goal {row['perceived_goal']} (right: {row['correct_goal']}), "
                f"reached {row['reached_goal']}, kept track {row['kept_track']}, "
                f"mean speed {row['mean_speed']}")  # fmt: skip
    aids = [r["mean_speed"] for r in rows if r["class"] != "pedestrian" and r["mean_speed"]]
    peds = [r["mean_speed"] for r in rows if r["class"] == "pedestrian" and r["mean_speed"]]
    frames = [
        r["class_correct_frames_pct"] for r in rows if r["class_correct_frames_pct"] is not None
    ]
    res = {
        "detector": "truth",
        "runs": rows,
        "correct_goal_runs": sum(r["perceived_goal"] == r["correct_goal"] for r in rows),
        "reached_correct_goal_runs": sum(r["success"] for r in rows),
        "kept_track_runs": sum(r["kept_track"] for r in rows),
        "class_correct_frames_pct": float(np.mean(frames)) if frames else None,
        "mean_speed_aids": float(np.mean(aids)) if aids else None,
        "mean_speed_pedestrians": float(np.mean(peds)) if peds else None,
        "n_runs": len(rows),
        "thesis": THESIS,
        "provenance": provenance(),
        "wall_s": time.perf_counter() - t0,
    }
    res["targets"] = {
        "every_run_to_the_right_goal": res["correct_goal_runs"] == len(rows),
        "aids_guided_slower": bool(aids and peds and np.mean(aids) < np.mean(peds)),
    }
    write_json(out / f"guidance{'_quick' if runs_per_class < 4 else ''}.json", res)
    return res


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="1 run per class instead of 4")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    if args.seed < 0:
        parser.error("--seed must be >= 0")
    res = run(runs_per_class=1 if args.quick else 4, seed=args.seed, out=args.out)
    print(f"  right goal chosen in {res['correct_goal_runs']} of {res['n_runs']} runs "
          f"(thesis 20 of 20); reached with the follower {res['reached_correct_goal_runs']}; "
          f"track kept {res['kept_track_runs']} (thesis 17 of 20)")  # fmt: skip
    for key, ok in res["targets"].items():
        print(f"  {key}: {'met' if ok else 'MISSED'}")
    print(f"wrote {args.out} ({res['wall_s']:.0f} s)")
    return res
