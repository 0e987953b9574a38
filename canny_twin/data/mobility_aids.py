"""The Mobility Aids dataset (thesis Sec. 2.4.1), synthesised: RGB-D frames with exact labels.

``canny-twin generate mobility-aids`` renders people of the five classes
(:mod:`canny_twin.scenes.mobility_aids`) in the twin's furnished rooms, large halls and
corridors (:func:`canny_twin.scenes.rooms.generate_room`), 1 to 6 people per scene, occluding one
another and occluded by furniture, seen by Canny's Kinect (:mod:`canny_twin.robot.camera`) with
the robot standing or driving. Splits as the thesis': ``train``; ``test1``, single frames (4,317
in the thesis); ``test2``, four video sequences at 15 frames/s (1,801 frames in all) whose labels
include occluded people. Rooms, people and their draws are disjoint between the splits.

**Labels** (exact, from a segmentation render): per person the visible extent in RGB (``bbox``,
COCO ``[x, y, w, h]`` px) and in DepthJet (``bbox_depthjet``: the visible pixels that have a
valid depth; null where the person is beyond the depth range or outside the depth camera's
field, the thesis' "people visible in the RGB images are not visible in the DepthJet images"),
``area`` (visible pixels), ``truncation`` (share of the person's projected extent outside the
image, from the bounding spheres of their parts), ``occlusion`` (share of their in-image pixels
hidden by other people or furniture, against a render of the person alone), the 3D centroid of
their visible surface (mean of the back-projected exact depth of their pixels, the quantity the
thesis' point-cluster centroid estimates) in the optical and the world frame, ``depth`` (its z:
the thesis' centroid depth ``c z_p``; null where the person is not visible in DepthJet, which
deactivates the depth loss as Eq. 2.3's ``p_z = 0``), the body centre in the world (the
tracker's truth) and a ``track_id`` constant over a sequence.

**The thesis' labelling procedure beside the truth** (Sec. 2.4.1, Eq. 2.18-2.21): the measured
(noisy) depth inside the DepthJet box becomes a point cloud, the ground plane is removed (points
below GROUND_CUT above the floor, the plane known from the camera mount), the rest is clustered
(DBSCAN, scikit-learn) and the cluster with the best product of the three scores is the label.
``heuristic`` records its depth and whether the chosen cluster is the person's (the majority of
its pixels belong to them in the segmentation) for two readings of Eq. 2.19: ``printed`` uses
s_xy as printed (distance / diagonal, which *rewards* a cluster far from the box centre, against
the text's "ensure that the heuristic selects a dominant cluster") and ``centred`` uses
1 - distance / diagonal. The thesis reports 97.8 % agreement with an experimenter's choice.

**Format** (COCO-style as the public conversion of the real dataset, with a ``depth`` field)::

    <out>/annotations/<split>.json   COCO: images, annotations, categories (ids 1..5)
    <out>/images/<split>/<scene>/<frame>_{rgb,depthjet,depth}.png
                                     colour; DepthJet; depth as uint16 mm (0 = none)
    <out>/manifest.json              format, generator, seed, config, counts, sha256 of every
                                     annotation file and of every image, versions

Each scene is a shard written atomically (its folder appears complete or not at all) and a rerun
skips finished shards; the annotation files and the manifest are written last. Same seed and
config, same annotation bytes; image bytes are the same on the same renderer (software GL
renders the same pixels on every machine with the same Mesa; a GPU may differ in the last bit of
some pixels, which the manifest's image checksums then show).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import shutil
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from canny_twin.atomic import folder_lock, write_json
from canny_twin.backends import Backend, run_shards
from canny_twin.mobility_classes import CLASS_TITLES, CLASSES
from canny_twin.provenance import sha256, versions
from canny_twin.robot import camera as K
from canny_twin.scenes import mobility_aids as MA
from canny_twin.scenes.rooms import Room, generate_room

FORMAT = "canny_twin.mobility_aids/1"
GENERATOR = 1
SPLITS = ("train", "test1", "test2")
CATEGORIES = [{"id": i + 1, "name": c, "title": CLASS_TITLES[c]} for i, c in enumerate(CLASSES)]
MIN_VISIBLE_PIXELS = 200  # a person with fewer visible pixels is not labelled (test2: occluded)
GROUND_CUT = 0.05  # m above the floor: the ground plane's points removed before clustering
CLUSTER_EPS = 0.12  # m, DBSCAN neighbourhood of the labelling procedure (assumption)
CLUSTER_MIN_POINTS = 8
CLUSTER_POINTS = 2500  # the box's pixels are subsampled on a grid to at most this many points
FRAME_DT = 1.0 / K.FPS
CEILING = 2.6  # m: a visual ceiling and wall extension (the rooms' walls are 1.5 m for the laser)
PERSON_CLEARANCE = {"wheelchair": 0.45, "push_wheelchair": 0.5}  # else 0.3 m
PEOPLE_GAP = 0.8  # m between people's centres when placed
VIEW_HALF_ANGLE = math.radians(40.0)  # people are placed within this bearing of the optical axis
PERSON_RANGE = (0.8, 10.0)  # m from the camera
SHARD_LABELS = "labels.json"
UNOCCLUDED = 0.1  # occlusion below which a person counts as unoccluded in the agreement figures


@dataclass(frozen=True)
class MobilityAidsConfig:
    """Sizes of the splits (frames) and of the scenes they are cut into."""

    train_frames: int = 11_000
    test1_frames: int = 4_317  # thesis: test set 1
    test2_frames: int = 1_801  # thesis: test set 2, in test2_sequences sequences
    test2_sequences: int = 4
    frames_per_scene: int = 8  # train / test1: frames kept per scene
    frame_stride: int = 5  # train / test1: video frames between kept frames (1/3 s)
    max_people: int = 6
    width: int = K.WIDTH
    height: int = K.HEIGHT

    def __post_init__(self) -> None:
        for name in ("train_frames", "test1_frames", "test2_frames", "test2_sequences",
                     "frames_per_scene", "frame_stride", "max_people", "width",
                     "height"):  # fmt: skip
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"MobilityAidsConfig.{name} must be an int >= 1, got {value!r}")
        if self.test2_frames < self.test2_sequences:
            raise ValueError("test2_frames must be at least test2_sequences")
        if self.max_people > 6:
            raise ValueError(f"max_people is at most 6 (Sec. 2.4.1 scenes), got {self.max_people}")

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), sort_keys=True)


QUICK = MobilityAidsConfig(train_frames=48, test1_frames=16, test2_frames=32, frames_per_scene=8)


# --- scenes --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ScenePlan:
    split: str
    scene: int
    seed: int
    frames: int
    stride: int
    room: Room
    people: tuple
    starts: tuple  # (x, y, heading, moving) per person
    robot: tuple  # (x, y, yaw, forward speed, yaw rate)
    width: int = K.WIDTH
    height: int = K.HEIGHT

    @property
    def intrinsics(self) -> K.Intrinsics:
        return K.Intrinsics.kinect(self.width, self.height)


def _free(room: Room, xy: np.ndarray, clearance: float) -> bool:
    """Whether a disc of ``clearance`` at ``xy`` lies inside the room and off every part that
    reaches below 1.5 m (what a person or the robot could bump)."""
    x, y = float(xy[0]), float(xy[1])
    if not (clearance <= x <= room.width - clearance and clearance <= y <= room.depth - clearance):
        return False
    for part in room.parts:
        if part.z_range[0] > 1.5:
            continue
        dx, dy = x - part.pos[0], y - part.pos[1]
        if part.shape == "box":
            c, s = math.cos(part.yaw), math.sin(part.yaw)
            lx, ly = abs(c * dx + s * dy), abs(-s * dx + c * dy)
            ex, ey = max(lx - part.size[0], 0.0), max(ly - part.size[1], 0.0)
            if math.hypot(ex, ey) < clearance:
                return False
        elif math.hypot(dx, dy) < part.size[0] + clearance:
            return False
    return True


def _room_for(rng: np.random.Generator, room_seed: int) -> Room:
    kind = rng.choice(3, p=[0.45, 0.3, 0.25])
    if kind == 0:  # an ordinary furnished room, 4-7 m
        return generate_room(room_seed)
    if kind == 1:  # a hall: a large room, people up to ~10 m away
        size = (round(float(rng.uniform(8.0, 14.0)), 2), round(float(rng.uniform(6.0, 10.0)), 2))
        return generate_room(room_seed, category="living_room", size=size)
    size = (round(float(rng.uniform(12.0, 20.0)), 2), round(float(rng.uniform(2.4, 3.6)), 2))
    return generate_room(room_seed, category="office", size=size)  # a corridor


def plan_scene(
    split: str, scene: int, seed: int, frames: int, stride: int, max_people: int,
    size: tuple[int, int] = (K.WIDTH, K.HEIGHT),
) -> ScenePlan:  # fmt: skip
    """The deterministic plan of one scene: room, robot pose and motion, people and starts."""
    s = SPLITS.index(split)
    rng = np.random.default_rng([seed, s, scene, 0x2A1D])
    room_seed = 1_000_000 * (s + 1) + 1000 * seed + scene  # rooms disjoint between splits
    for _ in range(20):
        room = _room_for(rng, room_seed)
        robot = None
        for _ in range(200):
            xy = rng.uniform([0.4, 0.4], [room.width - 0.4, room.depth - 0.4])
            if not _free(room, xy, 0.45):
                continue
            centre = np.array([room.width / 2, room.depth / 2])
            yaw = math.atan2(*(centre - xy)[::-1]) if np.linalg.norm(centre - xy) > 0.5 else 0.0
            # Look along the room's long side in a corridor, at its interior elsewhere.
            if min(room.width, room.depth) < 4.0:
                yaw = 0.0 if xy[0] < room.width / 2 else math.pi
            yaw += float(rng.uniform(-0.4, 0.4))
            robot = (float(xy[0]), float(xy[1]), yaw)
            break
        if robot is None:
            room_seed += 7919
            continue
        moving = rng.random() < 0.4
        speed = float(rng.uniform(0.1, 0.4)) if moving else 0.0
        rate = float(rng.uniform(-0.3, 0.3)) if moving else 0.0
        n = int(rng.integers(1, max_people + 1))
        people, starts = [], []
        cam = K.lens_xy(*robot)
        for _ in range(n):
            person = MA.random_person(rng)
            clear = PERSON_CLEARANCE.get(person.cls, 0.3)
            for _ in range(100):
                dist = float(rng.uniform(*PERSON_RANGE))
                bearing = robot[2] + float(rng.uniform(-VIEW_HALF_ANGLE, VIEW_HALF_ANGLE))
                xy = cam + dist * np.array([math.cos(bearing), math.sin(bearing)])
                if not _free(room, xy, clear):
                    continue
                if any(np.hypot(*(xy - st[:2])) < PEOPLE_GAP for st in starts):
                    continue
                if np.hypot(*(xy - np.array(robot[:2]))) < 1.0:
                    continue
                starts.append((float(xy[0]), float(xy[1]), float(rng.uniform(-math.pi, math.pi)),
                               bool(rng.random() < 0.75)))  # fmt: skip
                people.append(person)
                break
        if people:
            return ScenePlan(split, scene, seed, frames, stride, room, tuple(people),
                             tuple(starts), (*robot, speed, rate), *size)  # fmt: skip
        room_seed += 7919
    raise RuntimeError(f"no scene with people found for {split} scene {scene}")


def build_scene(plan: ScenePlan) -> tuple[mujoco.MjModel, MA.MobilityPeople]:
    """Compile the scene: Canny with the Kinect, the room, a visual ceiling, the people."""
    spec = plan.room.build_spec()
    w, d, t = plan.room.width, plan.room.depth, 0.1
    rgba = [0.86, 0.85, 0.8, 1.0]
    for pos, size in (
        ([w / 2, -t / 2, 0.75 + CEILING / 2], [w / 2 + t, t / 2, CEILING / 2 - 0.75]),
        ([w / 2, d + t / 2, 0.75 + CEILING / 2], [w / 2 + t, t / 2, CEILING / 2 - 0.75]),
        ([-t / 2, d / 2, 0.75 + CEILING / 2], [t / 2, d / 2, CEILING / 2 - 0.75]),
        ([w + t / 2, d / 2, 0.75 + CEILING / 2], [t / 2, d / 2, CEILING / 2 - 0.75]),
        ([w / 2, d / 2, CEILING + t / 2], [w / 2 + t, d / 2 + t, t / 2]),
    ):
        g = spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, pos=pos, size=size, rgba=rgba)
        g.contype, g.conaffinity, g.group = 0, 0, 1
    spec.stat.extent = max(w, d)
    for k, person in enumerate(plan.people):
        MA.add_mobility_person(spec, k, person)
    K.add_camera(spec, facing="front", intr=plan.intrinsics)
    light = spec.worldbody.add_light(pos=[w / 2, d / 2, CEILING - 0.1], dir=[0, 0, -1])
    light.diffuse = [0.5, 0.5, 0.5]
    model = spec.compile()
    # Shadows triple a software render's time (the CPU machines this runs on have no GPU) and a
    # mirror-like floor doubles every person: both off, the lights stay.
    model.light_castshadow[:] = 0
    model.mat_reflectance[:] = 0.0
    rng = np.random.default_rng([plan.seed, plan.scene, 0xC01])
    for g in range(model.ngeom):  # furniture and walls in this scene's colours
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if name.startswith("room_"):
            piece = name.split("_")[1]
            tone = np.random.default_rng([plan.seed, plan.scene, int(piece)]).uniform(0.2, 0.9, 3)
            model.geom_rgba[g, :3] = tone if "_wall_" not in name else 0.6 + 0.35 * rng.random(3)
    return model, MA.MobilityPeople(model, plan.people)


def _set_robot(model, data, x: float, y: float, yaw: float) -> None:
    data.qpos[0:2] = (x, y)
    data.qpos[3:7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


class _Motion:
    """People walking straight, turning back where the room or the robot is in their way."""

    def __init__(self, plan: ScenePlan) -> None:
        self.plan = plan
        self.states = [
            MA.PersonState(xy=np.array(st[:2]), heading=st[2], phase=float(i) / 7 % 1.0,
                           speed=p.speed if st[3] else 0.0)
            for i, (p, st) in enumerate(zip(plan.people, plan.starts, strict=True))
        ]  # fmt: skip
        self.robot = np.array(plan.robot[:3], dtype=float)

    def step(self, dt: float) -> None:
        room = self.plan.room
        v, w = self.plan.robot[3], self.plan.robot[4]
        nxt = self.robot + dt * np.array(
            [v * math.cos(self.robot[2]), v * math.sin(self.robot[2]), w]
        )
        if _free(room, nxt[:2], 0.45):
            self.robot = nxt
        else:
            self.robot[2] += dt * w
        for person, state in zip(self.plan.people, self.states, strict=True):
            clear = PERSON_CLEARANCE.get(person.cls, 0.3)
            ahead = state.xy + 0.5 * np.array([math.cos(state.heading), math.sin(state.heading)])
            if state.speed > 0 and (
                not _free(room, ahead, clear) or np.hypot(*(ahead - self.robot[:2])) < 0.8
            ):
                state.heading += math.pi
            state.advance(person, dt)


# --- labels --------------------------------------------------------------------------------------
def _box(cols: np.ndarray, rows: np.ndarray) -> list[float] | None:
    if cols.size == 0:
        return None
    x0, x1 = int(cols.min()), int(cols.max()) + 1
    y0, y1 = int(rows.min()), int(rows.max()) + 1
    return [x0, y0, x1 - x0, y1 - y0]


def _projected_extent(model, data, geoms: np.ndarray, pos, rot, intr) -> list[float] | None:
    """The person's projected extent (x0, y0, x1, y1), unclipped, from their parts' bounding
    spheres (None where no part is in front of the camera)."""
    pts = K.world_to_optical(data.geom_xpos[geoms], pos, rot)
    r = model.geom_rbound[geoms]
    front = pts[:, 2] > 0.1
    if not front.any():
        return None
    pts, r = pts[front], r[front]
    uv = intr.project(pts)
    pad = intr.fx * r / pts[:, 2]
    return [float((uv[:, 0] - pad).min()), float((uv[:, 1] - pad).min()),
            float((uv[:, 0] + pad).max()), float((uv[:, 1] + pad).max())]  # fmt: skip


def _truncation(ext: list[float] | None, intr) -> float:
    if ext is None:
        return 1.0
    x0, y0, x1, y1 = ext
    area = max(x1 - x0, 1e-9) * max(y1 - y0, 1e-9)
    ix = max(0.0, min(x1, intr.width) - max(x0, 0.0))
    iy = max(0.0, min(y1, intr.height) - max(y0, 0.0))
    return float(np.clip(1.0 - ix * iy / area, 0.0, 1.0))


def cluster_scores(n: np.ndarray, centres_uv: np.ndarray, z: np.ndarray, box: Sequence[float],
                   *, centred: bool) -> np.ndarray:  # fmt: skip
    """Eq. 2.18-2.20's product per cluster: size share, distance of the cluster's image centre
    to the box centre over the box diagonal (``centred``: one minus that), 1 - z / z_max."""
    x, y, w, h = box
    s_n = n / n.sum()
    dist = np.hypot(centres_uv[:, 0] - (x + w / 2), centres_uv[:, 1] - (y + h / 2))
    s_xy = dist / math.hypot(w, h)
    if centred:
        s_xy = 1.0 - s_xy
    s_z = 1.0 - z / K.MAX_DEPTH
    return s_n * s_xy * s_z


def labelling_procedure(
    depth: np.ndarray, owner: np.ndarray, person: int, box: Sequence[float], pos, rot, intr
) -> dict:
    """Sec. 2.4.1's centroid-depth labelling on the measured ``depth`` inside ``box``: returns
    per reading of Eq. 2.19 the chosen cluster's depth and whether it is ``person``'s."""
    from sklearn.cluster import DBSCAN

    x, y, w, h = (int(v) for v in box)
    stride = max(1, math.ceil(math.sqrt(w * h / CLUSTER_POINTS)))
    rows = np.arange(y, y + h, stride)
    cols = np.arange(x, x + w, stride)
    rr, cc = np.meshgrid(rows, cols, indexing="ij")
    z = depth[rr, cc].astype(float)
    ok = z > 0
    if ok.sum() < CLUSTER_MIN_POINTS:
        return {}
    uv = np.stack([cc[ok], rr[ok]], -1).astype(float)
    opt = intr.backproject(uv, z[ok])
    world = K.optical_to_world(opt, pos, rot)
    keep = world[:, 2] > GROUND_CUT  # the ground plane removed
    if keep.sum() < CLUSTER_MIN_POINTS:
        return {}
    opt, uv, who = opt[keep], uv[keep], owner[rr[ok][keep], cc[ok][keep]]
    labels = DBSCAN(eps=CLUSTER_EPS, min_samples=CLUSTER_MIN_POINTS).fit_predict(opt)
    ids = np.unique(labels[labels >= 0])
    if ids.size == 0:
        return {}
    n = np.array([(labels == i).sum() for i in ids], dtype=float)
    centres = np.array([uv[labels == i].mean(0) for i in ids])
    zc = np.array([opt[labels == i, 2].mean() for i in ids])
    mine = np.array([(who[labels == i] == person).mean() > 0.5 for i in ids])
    out = {}
    for reading, centred in (("printed", False), ("centred", True)):
        j = int(np.argmax(cluster_scores(n, centres, zc, box, centred=centred)))
        out[reading] = {"depth": round(float(zc[j]), 4), "correct": bool(mine[j])}
    return out


def frame_labels(model, data, people: MA.MobilityPeople, states, cam: K.RGBDCamera,
                 frame: K.Frame, amodal_renderer: mujoco.Renderer, *,
                 occluded_too: bool) -> list[dict]:  # fmt: skip
    """The labels of every person in ``frame`` (see the module docstring)."""
    intr = cam.intr
    pos, rot = K.optical_pose(model, data, cam.camera)
    inst = people.geom_instance
    owner = np.where(frame.geom >= 0, inst[np.maximum(frame.geom, 0)], -1)
    valid = frame.depth > 0
    # Amodal masks: the scene rendered once per person with every other geom moved away.
    amodal_renderer.update_scene(data, camera=cam.camera)
    scn = amodal_renderer.scene
    saved = np.array([scn.geoms[i].pos.copy() for i in range(scn.ngeom)])
    kinds = np.array([scn.geoms[i].objtype for i in range(scn.ngeom)])
    objids = np.array([scn.geoms[i].objid for i in range(scn.ngeom)])
    is_geom = kinds == int(mujoco.mjtObj.mjOBJ_GEOM)
    scale = intr.width / amodal_renderer.width
    amodal_renderer.enable_segmentation_rendering()
    out = []
    for k, person in enumerate(people.people):
        geoms = np.flatnonzero(inst == k)
        mask = owner == k
        rows, cols = np.nonzero(mask)
        n_vis = int(rows.size)
        for i in range(scn.ngeom):
            mine = is_geom[i] and inst[objids[i]] == k
            scn.geoms[i].pos[:] = saved[i] if mine else (0.0, 0.0, -1e4)
        seg = amodal_renderer.render()
        amask = (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)) & (seg[..., 0] >= 0)
        amask &= inst[np.maximum(seg[..., 0], 0)] == k
        n_amodal = float(amask.sum()) * scale * scale
        ext = _projected_extent(model, data, geoms, pos, rot, intr)
        truncation = _truncation(ext, intr)
        occlusion = float(np.clip(1.0 - n_vis / n_amodal, 0.0, 1.0)) if n_amodal > 0 else 1.0
        occluded_label = False
        if n_vis >= MIN_VISIBLE_PIXELS:
            bbox = _box(cols, rows)
        elif occluded_too and n_amodal >= MIN_VISIBLE_PIXELS:
            ar, ac = np.nonzero(amask)
            bbox = [round(v * scale) for v in _box(ac, ar)]
            occluded_label = True
        else:
            continue
        dmask = mask & valid
        drows, dcols = np.nonzero(dmask)
        jet_box = _box(dcols, drows) if drows.size >= MIN_VISIBLE_PIXELS else None
        centroid = None
        if n_vis > 0:
            pts = intr.backproject(np.stack([cols, rows], -1) + 0.5, frame.true_depth[rows, cols])
            centroid = pts.mean(0)
        ann = {
            "category_id": person.class_id + 1,
            "bbox": bbox,
            "area": n_vis,
            "bbox_depthjet": jet_box,
            "area_depthjet": int(drows.size),
            "occluded": occluded_label,
            "occlusion": round(occlusion, 4),
            "truncation": round(truncation, 4),
            "depth": None if (jet_box is None or centroid is None)
            else round(float(centroid[2]), 4),
            "centroid_optical": None if centroid is None
            else [round(float(v), 4) for v in centroid],
            "centroid_world": None if centroid is None
            else [round(float(v), 4) for v in K.optical_to_world(centroid, pos, rot)],
            "ground_xy": [round(float(v), 4) for v in states[k].xy],
            "heading": round(float(states[k].heading), 4),
            "speed": round(float(states[k].speed), 4),
            "person": k,
        }  # fmt: skip
        if jet_box is not None:
            ann["heuristic"] = labelling_procedure(frame.depth, owner, k, jet_box, pos, rot, intr)
        out.append(ann)
    amodal_renderer.disable_segmentation_rendering()
    return out


# --- shards --------------------------------------------------------------------------------------
def _png(path: Path, array: np.ndarray) -> str:
    """Write a PNG deterministically (no time stamp, fixed compression); returns its sha256."""
    from PIL import Image

    Image.fromarray(np.ascontiguousarray(array)).save(
        path, format="PNG", compress_level=3, optimize=False
    )
    return sha256(path)


def scene_name(split: str, scene: int) -> str:
    return f"{split}_{scene:05d}"


def run_scene(job: tuple) -> dict:
    """One shard: ``(out, plan)`` -> its frames rendered and labelled into
    ``<out>/images/<split>/<scene>/`` (atomically: a temporary folder renamed when complete)."""
    out, plan = job
    folder = Path(out) / "images" / plan.split / scene_name(plan.split, plan.scene)
    done = folder / SHARD_LABELS
    if done.is_file():
        return json.loads(done.read_text())
    tmp = folder.with_name(folder.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    t0 = time.perf_counter()
    model, people = build_scene(plan)
    data = mujoco.MjData(model)
    intr = plan.intrinsics
    cam = K.RGBDCamera(model, intr=intr)
    amodal = mujoco.Renderer(model, intr.height // 2, intr.width // 2)
    motion = _Motion(plan)
    frames = []
    try:
        for f in range(plan.frames):
            if f:
                for _ in range(plan.stride):
                    motion.step(FRAME_DT)
            _set_robot(model, data, *motion.robot)
            people.apply(data, motion.states)
            mujoco.mj_forward(model, data)
            rng = np.random.default_rng([plan.seed, SPLITS.index(plan.split), plan.scene, f])
            frame = cam.render(data, rng)
            labels = frame_labels(model, data, people, motion.states, cam, frame, amodal,
                                  occluded_too=plan.split == "test2")  # fmt: skip
            pos, rot = K.optical_pose(model, data)
            stem = f"{f:04d}"
            depth_mm = np.round(frame.depth * 1000.0).astype(np.uint16)
            files = {
                "rgb": _png(tmp / f"{stem}_rgb.png", frame.rgb),
                "depthjet": _png(tmp / f"{stem}_depthjet.png", K.depth_jet(frame.depth)),
                "depth": _png(tmp / f"{stem}_depth.png", depth_mm),
            }
            frames.append({
                "frame": f,
                "time": round(f * plan.stride * FRAME_DT, 6),
                "odometry": [round(float(v), 6) for v in motion.robot],
                "camera_pose": [round(float(v), 6) for v in
                                np.vstack([np.hstack([rot, pos[:, None]]), [0, 0, 0, 1]]).ravel()],
                "files": files,
                "labels": labels,
            })  # fmt: skip
    finally:
        cam.close()
        amodal.close()
    result = {
        "split": plan.split,
        "scene": plan.scene,
        "room": {"seed": plan.room.seed, "category": plan.room.category,
                 "size": [plan.room.width, plan.room.depth]},
        "people": [dataclasses.asdict(p) for p in plan.people],
        "frames": frames,
        "render_s": round(time.perf_counter() - t0, 3),  # this shard's own time, when it ran
    }  # fmt: skip
    (tmp / SHARD_LABELS).write_text(json.dumps(result, sort_keys=True))
    shutil.rmtree(folder, ignore_errors=True)
    tmp.rename(folder)
    return result


def plans(config: MobilityAidsConfig, seed: int) -> list[ScenePlan]:
    """Every shard's plan: train and test1 cut into scenes of ``frames_per_scene`` frames,
    test2 into ``test2_sequences`` sequences of consecutive video frames."""
    out = []
    for split, total in (("train", config.train_frames), ("test1", config.test1_frames)):
        n_scenes = math.ceil(total / config.frames_per_scene)
        for i in range(n_scenes):
            frames = min(config.frames_per_scene, total - i * config.frames_per_scene)
            out.append(plan_scene(split, i, seed, frames, config.frame_stride, config.max_people,
                                  (config.width, config.height)))  # fmt: skip
    per = [config.test2_frames // config.test2_sequences] * config.test2_sequences
    for i in range(config.test2_frames % config.test2_sequences):
        per[i] += 1
    for i, frames in enumerate(per):
        out.append(plan_scene("test2", i, seed, frames, 1, config.max_people,
                              (config.width, config.height)))  # fmt: skip
    return out


def _coco(split: str, results: list[dict], config: MobilityAidsConfig) -> dict:
    images, annotations = [], []
    for res in results:
        scene = scene_name(split, res["scene"])
        for fr in res["frames"]:
            image_id = len(images) + 1
            base = f"images/{split}/{scene}/{fr['frame']:04d}"
            images.append({
                "id": image_id, "width": config.width, "height": config.height,
                "file_name": f"{base}_rgb.png", "depthjet_file": f"{base}_depthjet.png",
                "depth_file": f"{base}_depth.png", "sequence": scene, "frame_index": fr["frame"],
                "time": fr["time"], "odometry": fr["odometry"], "camera_pose": fr["camera_pose"],
            })  # fmt: skip
            for lab in fr["labels"]:
                ann = dict(lab)
                ann["id"] = len(annotations) + 1
                ann["image_id"] = image_id
                ann["iscrowd"] = 0
                ann["track_id"] = f"{scene}/{lab['person']}"
                annotations.append(ann)
    intr = K.Intrinsics.kinect(config.width, config.height)
    return {
        "info": {"format": FORMAT, "generator": GENERATOR, "split": split,
                 "intrinsics": {"fx": intr.fx, "fy": intr.fy, "ox": intr.ox, "oy": intr.oy},
                 "max_depth": K.MAX_DEPTH},
        "categories": CATEGORIES,
        "images": images,
        "annotations": annotations,
    }  # fmt: skip


def heuristic_agreement(annotations: list[dict]) -> dict:
    """How often the labelling procedure picks the person's own cluster, per reading of
    Eq. 2.19, and the mean depth error of its wrong picks (thesis: 97.8 %, 1.78 m); also for
    the boxes of people less than UNOCCLUDED hidden (the thesis' scenes had few occluders)."""
    out = {}
    for reading in ("printed", "centred"):
        for subset, keep in (("all", lambda a: True), ("unoccluded", lambda a: a["occlusion"]
                             < UNOCCLUDED)):  # fmt: skip
            picks = [(a["heuristic"][reading], a["depth"]) for a in annotations
                     if a.get("heuristic") and reading in a["heuristic"]
                     and a["depth"] is not None and keep(a)]  # fmt: skip
            wrong = [abs(p["depth"] - d) for p, d in picks if not p["correct"]]
            key = reading if subset == "all" else f"{reading}_unoccluded"
            out[key] = {
                "boxes": len(picks),
                "correct_pct": round(100.0 * (1 - len(wrong) / len(picks)), 2) if picks else None,
                "wrong_mean_depth_error_m": round(float(np.mean(wrong)), 3) if wrong else None,
            }
    return out


def generate(
    out: Path,
    config: MobilityAidsConfig = MobilityAidsConfig(),
    *,
    seed: int = 0,
    backend: Backend | None = None,
    log=print,
) -> Path:
    """Generate the dataset into ``out``; returns the manifest's path. A rerun continues."""
    out = Path(out)
    with folder_lock(out):
        t0 = time.perf_counter()
        todo = [(str(out), p) for p in plans(config, seed)]
        done: dict[int, dict] = {}
        # Spawned workers: a forked child of a process that has rendered inherits its GL state
        # and can hang in it.
        shards = run_shards(run_scene, todo, backend, fresh=True)
        for n, (i, res) in enumerate(shards, start=1):
            done[i] = res
            if n % max(1, len(todo) // 10) == 0:
                log(f"  {n}/{len(todo)} scenes ({time.perf_counter() - t0:.0f} s)")
        (out / "annotations").mkdir(exist_ok=True)
        files, counts, agreement = {}, {}, {}
        image_digest = hashlib.sha256()
        for split in SPLITS:
            results = [done[i] for i, (_, p) in enumerate(todo) if p.split == split]
            coco = _coco(split, results, config)
            path = out / "annotations" / f"{split}.json"
            write_json(path, coco)
            files[f"annotations/{split}.json"] = sha256(path)
            counts[split] = {
                "images": len(coco["images"]),
                "annotations": len(coco["annotations"]),
                "per_class": {c["name"]: sum(a["category_id"] == c["id"]
                                             for a in coco["annotations"])
                              for c in CATEGORIES},
                "with_depth": sum(a["depth"] is not None for a in coco["annotations"]),
                "occluded_labels": sum(a["occluded"] for a in coco["annotations"]),
            }  # fmt: skip
            agreement[split] = heuristic_agreement(coco["annotations"])
            for res in results:
                for fr in res["frames"]:
                    for kind in ("rgb", "depthjet", "depth"):
                        image_digest.update(fr["files"][kind].encode())
        manifest = {
            "format": FORMAT,
            "generator": GENERATOR,
            "seed": seed,
            "config": json.loads(config.to_json()),
            "annotations": files,
            "images_sha256": image_digest.hexdigest(),
            "counts": counts,
            "labelling_procedure": agreement,
            "generation_s": round(time.perf_counter() - t0, 1),
            # CPU time of the shards when they ran (a resumed run reuses finished shards)
            "shards_s": round(sum(done[i]["render_s"] for i in done), 1),
            "versions": versions(),
        }
        write_json(out / "manifest.json", manifest)
        return out / "manifest.json"


# --- reading -------------------------------------------------------------------------------------
@dataclass
class Split:
    """One split of a loaded dataset: the COCO dict and the folder its paths are relative to."""

    name: str
    coco: dict
    root: Path

    def image_path(self, image: dict, modality: str = "rgb") -> Path:
        key = {"rgb": "file_name", "depthjet": "depthjet_file", "depth": "depth_file"}[modality]
        return self.root / image[key]

    def labels(self, image_id: int, modality: str = "rgb") -> list[dict]:
        """The image's labels seen in ``modality`` (DepthJet: only people with depth, their
        DepthJet box)."""
        anns = [a for a in self.coco["annotations"] if a["image_id"] == image_id]
        if modality == "depthjet":
            return [dict(a, bbox=a["bbox_depthjet"]) for a in anns if a["bbox_depthjet"]]
        return anns


def load(folder: str | Path, split: str) -> Split:
    """Read ``split`` of the dataset in ``folder`` after checking its annotation file against the
    manifest (ValueError on a mismatch, a truncated file or another format; FileNotFoundError
    where the dataset is incomplete)."""
    from canny_twin.data.manifests import read_manifest

    folder = Path(folder)
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    path = folder / "annotations" / f"{split}.json"
    manifest = read_manifest(folder / "manifest.json", path, missing=FileNotFoundError,
                             hint="rerun `canny-twin generate mobility-aids` to finish "
                             "it")  # fmt: skip
    if manifest.get("format") != FORMAT or manifest.get("generator") != GENERATOR:
        raise ValueError(f"{folder} is not a {FORMAT} dataset of generator {GENERATOR}")
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing: the dataset is incomplete")
    digest = sha256(path)
    if digest != manifest["annotations"].get(f"annotations/{split}.json"):
        raise ValueError(f"{path} does not match its manifest (sha256 {digest[:12]}...)")
    return Split(split, json.loads(path.read_text()), folder)


def main(argv: Sequence[str] | None = None) -> int:
    """``canny-twin generate mobility-aids``: the dataset into ``--out``."""
    from canny_twin.cli_args import (
        add_backend_arguments,
        add_dataset_arguments,
        backend_from_args,
        make_folder,
    )

    parser = argparse.ArgumentParser(
        prog="canny-twin generate mobility-aids",
        description="Render the Mobility Aids dataset (thesis Sec. 2.4.1) in the twin: RGB, "
        "DepthJet and depth PNGs with COCO-style labels (class, visible box, occlusion, "
        "truncation, centroid depth) for train, test1 and test2 (video sequences).",
    )
    add_dataset_arguments(parser, "data/mobility_aids")
    parser.add_argument("--quick", action="store_true",
                        help=f"a quick size ({QUICK.train_frames}/{QUICK.test1_frames}/"
                        f"{QUICK.test2_frames} frames) instead of the thesis' "
                        "11,000/4,317/1,801")  # fmt: skip
    for split in SPLITS:
        full = getattr(MobilityAidsConfig, f"{split}_frames")
        parser.add_argument(
            f"--{split}-frames",
            type=int,
            default=None,
            help=f"frames of {split} (the thesis' {full:,}; overrides --quick)",
        )
    add_backend_arguments(parser)
    args = parser.parse_args(argv)
    backend = backend_from_args(parser, args)
    config = QUICK if args.quick else MobilityAidsConfig()
    sizes = {f"{split}_frames": getattr(args, f"{split}_frames") for split in SPLITS}
    try:
        config = dataclasses.replace(config, **{k: v for k, v in sizes.items() if v is not None})
    except ValueError as err:  # MobilityAidsConfig names the size that is wrong
        parser.error(str(err))
    start = time.perf_counter()
    path = generate(make_folder(args.out), config, seed=args.seed, backend=backend)
    manifest = json.loads(path.read_text())
    print(f"wrote {args.out} in {time.perf_counter() - start:.1f} s: "
          f"{ {s: c['images'] for s, c in manifest['counts'].items()} } frames; labelling "
          f"procedure picks the person's cluster: {manifest['labelling_procedure']}")  # fmt: skip
    return 0
