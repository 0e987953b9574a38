"""A rerun replay of a Mobility Aids sequence: what the camera saw and what the labels say.

:func:`write_sequence_replay` records the frames of one scene or video sequence of a generated
dataset (:mod:`canny_twin.data.mobility_aids`) as a ``.rrd`` file, on a ``frame`` timeline at
the sequence's time stamps:

    camera/rgb                   the colour image (the Kinect's pinhole, 960 x 540)
    camera/rgb/labels            each person's visible box, coloured by class, labelled
                                 "<class> z=<centroid depth>" (or "no depth")
    camera/depthjet              the DepthJet image with the DepthJet boxes
    world/robot                  the robot's odometry pose
    world/people                 each person's 3D visible-surface centroid, coloured by class,
                                 with its track id
    world/camera                 the optical frame's pose

Open it with ``rerun <file>.rrd``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import rerun as rr

from canny_twin.data import mobility_aids as data
from canny_twin.mobility_classes import CLASSES

CLASS_COLORS = ((66, 135, 245), (245, 66, 66), (245, 170, 40), (60, 200, 90), (170, 80, 230))


def _image(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"))


def write_sequence_replay(folder: str | Path, split: str, sequence: str, out: str | Path) -> Path:
    """Record ``sequence`` (e.g. ``"test2_00000"``) of ``split`` of the dataset in ``folder``
    into ``out`` (written under a temporary name and renamed when complete)."""
    ds = data.load(folder, split)
    images = [im for im in ds.coco["images"] if im["sequence"] == sequence]
    if not images:
        names = sorted({im["sequence"] for im in ds.coco["images"]})
        raise ValueError(f"{split} has no sequence {sequence!r}; it has {names[:5]}...")
    out = Path(out)
    if out.suffix != ".rrd":
        raise ValueError(f"a replay is a .rrd file, got {out}")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    info = ds.coco["info"]["intrinsics"]
    rec = rr.RecordingStream("canny_twin_mobility_aids", make_default=False,
                             make_thread_default=False)  # fmt: skip
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    try:
        rec.save(tmp)
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for name in ("camera/rgb", "camera/depthjet"):
            rec.log(name, rr.Pinhole(focal_length=[info["fx"], info["fy"]],
                                     principal_point=[info["ox"], info["oy"]],
                                     width=images[0]["width"], height=images[0]["height"]),
                    static=True)  # fmt: skip
        for im in images:
            rec.set_time("frame", sequence=int(im["frame_index"]))
            rec.set_time("time", duration=float(im["time"]))
            labels = ds.labels(im["id"])
            views = (
                ("camera/rgb", "rgb", "bbox"),
                ("camera/depthjet", "depthjet", "bbox_depthjet"),
            )
            for name, modality, key in views:
                rec.log(name, rr.Image(_image(ds.image_path(im, modality))))
                shown = [a for a in labels if a[key]]
                rec.log(f"{name}/labels", rr.Boxes2D(
                    array=np.array([a[key] for a in shown], float).reshape(-1, 4),
                    array_format=rr.Box2DFormat.XYWH,
                    colors=[CLASS_COLORS[a["category_id"] - 1] for a in shown],
                    labels=[f"{CLASSES[a['category_id'] - 1]} "
                            + (f"z={a['depth']:.2f}" if a["depth"] is not None else "no depth")
                            for a in shown]))  # fmt: skip
            x, y, yaw = im["odometry"]
            rec.log("world/robot", rr.Transform3D(
                translation=[x, y, 0.0],
                rotation=rr.RotationAxisAngle(axis=[0, 0, 1], radians=yaw)))  # fmt: skip
            pose = np.array(im["camera_pose"]).reshape(4, 4)
            rec.log("world/camera", rr.Transform3D(translation=pose[:3, 3], mat3x3=pose[:3, :3]))
            seen = [a for a in labels if a["centroid_world"] is not None]
            rec.log("world/people", rr.Points3D(
                np.array([a["centroid_world"] for a in seen], float).reshape(-1, 3),
                colors=[CLASS_COLORS[a["category_id"] - 1] for a in seen], radii=0.08,
                labels=[a["track_id"] for a in seen]))  # fmt: skip
        rec.flush()
        rec.disconnect()
    except BaseException:
        rec.disconnect()
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, out)
    return out
