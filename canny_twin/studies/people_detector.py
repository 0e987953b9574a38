"""Chapter 2's detector on the synthesised Mobility Aids dataset (thesis Sec. 2.4.2, issue 16).

Trains the Faster R-CNN with the centroid-depth output (:mod:`canny_twin.learners.people_detector`)
on the dataset's training split for one backbone and modality, then evaluates it as the thesis
does on test set 1:

- Table 2.2: Pascal VOC 2010 AP per class at IoU 0.5, in 2D and with the 0.5 m depth-error rule,
  and their means (the thesis' Faster R-CNN columns beside ours: ResNet-50 beside ``resnet50``,
  GoogLeNet-xxs, the thesis' light backbone, beside ``mobilenet``);
- Fig. 2.6: mAP against the depth-error threshold;
- Fig. 2.8: forward-pass time per image and mAP for 10, 100 and 1,000 proposals (the thesis
  measured on a GTX TITAN X; ours on whatever device ran, recorded);
- Sec. 2.3.1 / 2.3.2: the class thresholds where the class precision equals the class AP, and the
  confusion counts of the thresholded detections, which give the HMM's measurement model
  (:func:`canny_twin.learners.people_tracker.measurement_model`);
- Fig. 2.9 / 2.10 on test set 2's sequences: precision, recall, F1 and centroid-depth error of
  the thresholded detections, + the EKF, + the HMM (:func:`framework_stages`).

The thesis trains for 60,000 iterations on a GPU. ``--quick`` (the dataset's quick size, a few
hundred iterations on a CPU) shows that the pipeline runs and says so: its figures are not the
thesis' and are marked missed against it like every other figure.

Writes ``results/people_detector_<backbone>_<modality>[_quick|_reduced].json`` (``_reduced``: a
budget below the thesis' training, e.g. a CPU's); the trained network goes to
``runs/people_detector/`` (``--checkpoint``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np

from canny_twin.atomic import write_json
from canny_twin.mobility_classes import CLASSES
from canny_twin.provenance import REPO, provenance

RESULTS = REPO / "results"
#: Table 2.2's Faster R-CNN columns (AP %, test set 1): the thesis' ResNet-50 and its light
#: backbone, GoogLeNet-xxs (beside our MobileNet), per modality; per class (CLASSES' order),
#: then the means. Rows: 0.5 m depth-error rule, then 2D.
THESIS_TABLE_2_2 = {
    ("resnet50", "depthjet"): {"0.5m": [80.6, 92.5, 77.4, 85.6, 67.8, 80.78],
                               "2d": [84.5, 96.6, 84.9, 88.3, 68.6, 84.61]},
    ("mobilenet", "depthjet"): {"0.5m": [77.0, 93.6, 67.3, 84.3, 67.9, 78.01],
                                "2d": [82.8, 94.8, 74.7, 84.7, 69.2, 81.23]},
    ("resnet50", "rgb"): {"0.5m": [84.3, 95.5, 93.9, 95.0, 89.4, 91.62],
                          "2d": [93.5, 98.8, 95.0, 96.8, 98.5, 96.52]},
    ("mobilenet", "rgb"): {"0.5m": [74.6, 91.9, 90.4, 88.4, 94.7, 87.98],
                           "2d": [89.0, 98.1, 96.3, 93.4, 97.3, 94.84]},
}  # fmt: skip
#: Fig. 2.8's proposal counts per image.
PROPOSALS = (10, 100, 1000)
#: Proposals per image of Table 2.2 and Fig. 2.9: torchvision's test-time default.
TABLE_PROPOSALS = 1000
#: Fig. 2.6's depth-error thresholds, m.
DEPTH_THRESHOLDS = (0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0)
#: How far below the thesis' mAP ours may lie and still count as reproducing it, points.
MAP_TOLERANCE = 5.0
#: The thesis' training (Sec. 2.4.2): 60,000 iterations of two images at the camera's size, 2,000
#: RPN proposals and 512 RoIs per image.
FULL = {"iterations": 60_000, "scale": 1.0, "warmup": 500, "proposals_train": 2000,
        "rois_per_image": 512}  # fmt: skip
#: The quick run: the dataset's quick size and a hundred iterations on a CPU at half the
#: camera's resolution, with a quarter of the RoIs (the box head's 1,024-unit layers over 512
#: RoIs of two images take seconds per iteration on 2 CPU cores): a pipeline check, not the
#: thesis' figures.
QUICK = {"iterations": 100, "scale": 0.5, "warmup": 20, "proposals_train": 500,
         "rois_per_image": 128}  # fmt: skip


def _pct(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else round(100.0 * float(x), 2)


def detections_on(model, split, modality: str, size) -> tuple[list, list, list[float]]:
    """The model's detections and the labels of every image of ``split``, as
    :mod:`~canny_twin.learners.detection_metrics` takes them, and each forward pass' seconds."""
    from canny_twin.learners import detection_metrics as dm
    from canny_twin.learners import people_detector as pd
    from canny_twin.studies.mobility_aids import samples

    load, n = samples(split, modality, size)
    dets, labs, seconds = [], [], []
    for i in range(n):
        s = load(i)
        t0 = time.perf_counter()
        (d,) = pd.detect(model, [s.image])
        seconds.append(time.perf_counter() - t0)
        dets.append(dm.ImageDetections(d["boxes"], d["scores"], d["classes"], d["depths"]))
        labs.append(dm.ImageLabels(s.boxes, s.classes, s.depths))
    return dets, labs, seconds


def table_2_2(dets: list, labs: list) -> dict:
    """AP per class (%), 2D and at the 0.5 m depth-error rule, their means, and Fig. 2.6."""
    from canny_twin.learners import detection_metrics as dm

    classes = list(range(len(CLASSES)))
    table = dm.evaluate(dets, labs, classes, depth_thresholds=(None, 0.5))
    curve = dm.map_vs_depth_threshold(dets, labs, classes, list(DEPTH_THRESHOLDS))
    return {
        "ap_2d": {CLASSES[c]: _pct(table["ap"][None][c]) for c in classes},
        "ap_0.5m": {CLASSES[c]: _pct(table["ap"][0.5][c]) for c in classes},
        "map_2d": _pct(table["map"][None]),
        "map_0.5m": _pct(table["map"][0.5]),
        "fig2_6_map_vs_depth_threshold": {f"{t:g}": _pct(v) for t, v in zip(DEPTH_THRESHOLDS,
                                                                            curve, strict=True)},
    }  # fmt: skip


def hmm_measurement(dets: list, labs: list) -> dict:
    """Sec. 2.3.1's class thresholds (precision = AP, 2D) on these images, the confusion counts of
    the detections they keep and the HMM measurement model from them. The background row's last
    cell (no detection where no person is) cannot be counted from detections; it is set to the
    number of images, one background observation per frame (an assumption, stated in the
    results)."""
    from canny_twin.learners import detection_metrics as dm
    from canny_twin.learners import people_tracker as pt

    n = len(CLASSES)
    thresholds = dm.class_thresholds(dets, labs, list(range(n)))
    counts = dm.confusion_counts(dets, labs, n, thresholds)
    counts[n, n] = len(dets)
    return {
        "class_thresholds": {
            CLASSES[c]: (None if math.isinf(t) else float(t)) for c, t in thresholds.items()
        },  # fmt: skip
        "confusion_counts": counts.tolist(),
        "measurement_model": pt.measurement_model(counts).tolist(),
        "background_cell": "number of test images (one background observation per frame)",
        "thresholded": dm.precision_recall_f1(dets, labs, list(range(n)), thresholds),
    }


def proposal_sweep(model, split, modality: str, size,
                   proposals=PROPOSALS) -> tuple[dict, dict[int, tuple[list, list]]]:  # fmt: skip
    """Fig. 2.8: per proposal count, the median forward-pass time per image (ms) and the mAPs;
    and the detections and labels of each count (the model is left at the last count)."""
    from canny_twin.learners import people_detector as pd

    out, detections = {}, {}
    for k in proposals:
        pd.set_proposals(model, k)
        dets, labs, seconds = detections_on(model, split, modality, size)
        t = table_2_2(dets, labs)
        out[str(k)] = {"ms_per_image": 1e3 * float(np.median(seconds)),
                       "map_2d": t["map_2d"], "map_0.5m": t["map_0.5m"]}  # fmt: skip
        detections[k] = (dets, labs)
    return out, detections


STAGES = ("detection", "ekf", "hmm")


def _pose(image: dict) -> tuple[np.ndarray, np.ndarray]:
    """An image's optical-frame world pose (pos, rot optical -> world) from its 4 x 4."""
    m = np.asarray(image["camera_pose"], dtype=float).reshape(4, 4)
    return m[:3, 3], m[:3, :3]


#: IoU a track's box needs with a person's label to count as tracking them (CLEAR MOT), as the
#: detection metrics' pairing.
MOT_IOU = 0.5


def mot_metrics(frames: list[tuple[list, np.ndarray, list, np.ndarray]]) -> dict | None:
    """MOTA, MOTP-free CLEAR MOT counts and IDF1 (``motmetrics``) of one sequence's tracks:
    ``frames`` holds per frame (label ids, label boxes, track ids, track boxes), boxes x0 y0 x1
    y1; a track matches a label where their IoU >= MOT_IOU (class-agnostic). None where
    motmetrics is not installed (it is in ``.venv-vision``)."""
    try:
        import motmetrics as mm
    except ImportError:
        return None
    from canny_twin.learners import detection_metrics as dm

    acc = mm.MOTAccumulator(auto_id=True)
    number: dict = {}  # motmetrics 1.4 takes numeric ids only: each identity's first-seen index
    for label_ids, label_boxes, track_ids, track_boxes in frames:
        label_ids = [number.setdefault(k, len(number)) for k in label_ids]
        overlap = dm.iou(np.reshape(label_boxes, (-1, 4)), np.reshape(track_boxes, (-1, 4)))
        # motmetrics' own iou_matrix uses np.asfarray, which NumPy 2 removed
        acc.update(list(label_ids), list(track_ids),
                   np.where(overlap >= MOT_IOU, 1.0 - overlap, np.nan))  # fmt: skip
    names = ["mota", "idf1", "num_switches", "num_false_positives", "num_misses",
             "num_objects", "mostly_tracked", "mostly_lost"]  # fmt: skip
    summary = mm.metrics.create().compute(acc, metrics=names, name="s")
    return {k: float(summary[k].iloc[0]) for k in names}


def _pool_mot(parts: list[dict]) -> dict | None:
    """Sequences' MOT figures pooled: counts summed, MOTA recomputed from them, IDF1 weighted
    by each sequence's objects (an approximation of IDF1 over the pooled identities)."""
    if not parts or any(p is None for p in parts):
        return None
    total = {k: sum(p[k] for p in parts) for k in parts[0] if k not in ("mota", "idf1")}
    n = total["num_objects"]
    errors = total["num_switches"] + total["num_false_positives"] + total["num_misses"]
    total["mota"] = 1.0 - errors / n if n else float("nan")
    total["idf1"] = sum(p["idf1"] * p["num_objects"] for p in parts) / n if n else float("nan")
    total["sequences"] = len(parts)
    return total


def framework_stages(dets: list, labs: list, images: list[dict], intr, thresholds: dict,
                     measurement: np.ndarray,
                     label_ids: list[list] | None = None) -> dict:  # fmt: skip
    """Fig. 2.9 / 2.10 on test set 2's sequences: precision, recall, F1 (2D) and the mean centroid
    depth error of the thresholded detections (``detection``), of the EKF's tracks drawn as
    boxes with their last detection's class (``ekf``: the tracker with an uninformative HMM,
    which deletes no track) and with the HMM's most likely class (``hmm``: the measurement model
    of test set 1). ``images``: the COCO image entries in the order of ``dets``/``labs`` (their
    sequence, time and camera pose); ``intr``: the detector's image's intrinsics; ``label_ids``:
    per image the labels' person identities (``track_id``), for the trackers' MOTA and IDF1
    (``<stage>_mot``, beyond the thesis; :func:`mot_metrics`)."""
    from canny_twin.learners import detection_metrics as dm
    from canny_twin.learners import people_tracker as pt

    classes = list(range(len(CLASSES)))
    kept = []
    for d in dets:
        keep = dm.image_passes(d, thresholds)
        kept.append(dm.ImageDetections(d.boxes[keep], d.scores[keep], d.classes[keep],
                                       d.depths[keep]))  # fmt: skip
    out = {"detection": dm.precision_recall_f1(kept, labs, classes)}
    by_sequence: dict[str, list[int]] = {}
    for i, im in enumerate(images):
        by_sequence.setdefault(im["sequence"], []).append(i)
    for order in by_sequence.values():
        order.sort(key=lambda i: images[i]["frame_index"])
    uniform = np.full_like(measurement, 1.0 / measurement.shape[1])
    for stage, model in (("ekf", uniform), ("hmm", measurement)):
        tracked: list = [None] * len(dets)
        mot_parts = []
        for order in by_sequence.values():
            mot_frames = []
            tracker = pt.PeopleTracker(intr, measurement=model)
            last_t = None
            for i in order:
                d, im = kept[i], images[i]
                dt = 1.0 / 15.0 if last_t is None else max(im["time"] - last_t, 1e-3)
                last_t = im["time"]
                observations = [
                    pt.Detection(0.5 * (b[0] + b[2]), 0.5 * (b[1] + b[3]), z, int(c),
                                 float(s), width=b[2] - b[0], height=b[3] - b[1])
                    for b, s, c, z in zip(d.boxes, d.scores, d.classes, d.depths, strict=True)
                    if np.isfinite(z) and z > 0.0
                ]  # fmt: skip
                pose = _pose(im)
                boxes, cls, depth, ids = [], [], [], []
                for tr in tracker.step(observations, pose, dt):
                    box = pt.track_box(tr, intr, pose)
                    if box is None:
                        continue
                    boxes.append(box)
                    ids.append(tr.id)
                    cls.append(tr.detected_class if stage == "ekf" else tr.most_likely_class)
                    depth.append(pt.measure(tr.state, intr, *pose)[2])
                tracked[i] = dm.ImageDetections(np.reshape(boxes, (-1, 4)), np.ones(len(boxes)),
                                                np.array(cls, int), np.array(depth))  # fmt: skip
                if label_ids is not None:
                    mot_frames.append((label_ids[i], labs[i].boxes, ids, tracked[i].boxes))
            if label_ids is not None:
                mot_parts.append(mot_metrics(mot_frames))
        out[stage] = dm.precision_recall_f1(tracked, labs, classes)
        if label_ids is not None:
            out[f"{stage}_mot"] = _pool_mot(mot_parts)
    return out


def targets(res: dict) -> dict[str, bool]:
    """Each mAP of Table 2.2 within MAP_TOLERANCE points of the thesis' column, or better."""
    met = {}
    for rule in ("2d", "0.5m"):
        ours = res["table2_2"][f"map_{rule}"]
        thesis = res["thesis"][rule][-1]
        met[f"table2_2_map_{rule}_within_{MAP_TOLERANCE:g}_points"] = (
            ours is not None and ours >= thesis - MAP_TOLERANCE
        )
    return met


def run(data_dir: Path, *, backbone: str, modality: str, iterations: int, scale: float,
        warmup: int, seed: int, quick: bool, checkpoint: Path, proposals_train: int = 2000,
        rois_per_image: int = 512, trained: Path | None = None, log=print) -> dict:  # fmt: skip
    """Train on ``data_dir``'s training split (or take the ``trained`` checkpoint), evaluate on its
    test sets 1 and 2; the results dict."""
    from canny_twin.data import mobility_aids as data
    from canny_twin.learners import people_detector as pd
    from canny_twin.studies.mobility_aids import samples

    manifest_path = Path(data_dir) / "manifest.json"
    if not manifest_path.is_file():
        raise FileNotFoundError(
            f"no Mobility Aids dataset in {data_dir} (no manifest.json): generate it with "
            f"`canny-twin generate mobility-aids` or `python benchmarks/mobility_aids.py`"
        )
    manifest = json.loads(manifest_path.read_text())
    train, test = data.load(data_dir, "train"), data.load(data_dir, "test1")
    width = round(manifest["config"]["width"] * scale)
    height = round(manifest["config"]["height"] * scale)
    size = None if scale == 1.0 else (width, height)
    config = pd.DetectorConfig(backbone=backbone, modality=modality, iterations=iterations,
                               warmup=min(warmup, iterations), seed=seed, min_size=height,
                               max_size=width, proposals_train=proposals_train,
                               rois_per_image=rois_per_image)  # fmt: skip
    load, n = samples(train, modality, size)
    device = str(pd.device())
    if trained is None:
        log(f"detector {backbone}/{modality}: {iterations} iterations on {n} training images "
            f"({width} x {height}) on {device}")  # fmt: skip
        t0 = time.perf_counter()
        model, history = pd.train(load, n, config, log=log, every=max(1, iterations // 10))
        train_s = time.perf_counter() - t0
        checkpoint.parent.mkdir(parents=True, exist_ok=True)
        pd.save(model, checkpoint, config, {"data_images_sha256": manifest["images_sha256"]})
    else:  # evaluate a trained network (its own configuration) on this dataset
        model, trained_config, _ = pd.load(trained)
        if (trained_config.backbone, trained_config.modality) != (backbone, modality):
            raise ValueError(f"{trained} is a {trained_config.backbone}/{trained_config.modality} "
                             f"detector, not {backbone}/{modality}")  # fmt: skip
        if (trained_config.max_size, trained_config.min_size) != (width, height):
            raise ValueError(f"{trained} was trained on {trained_config.max_size} x "
                             f"{trained_config.min_size} images, not {width} x {height}: give "
                             f"the --scale it was trained with")  # fmt: skip
        config, history, train_s, checkpoint = trained_config, [], None, Path(trained)
        log(f"detector {backbone}/{modality}: evaluating {trained} ({width} x {height}) on "
            f"{device}")  # fmt: skip
    # Table 2.2 with torchvision's default 1,000 test-time proposals, Fig. 2.8's last count
    fig2_8, by_count = proposal_sweep(model, test, modality, size)
    dets, labs = by_count[TABLE_PROPOSALS]
    res = {
        "quick": quick,
        "backbone": backbone,
        "modality": modality,
        "config": dataclasses.asdict(config),
        "image_size": [width, height],
        "device": device,
        "data": {
            "path": str(data_dir),
            "images_sha256": manifest["images_sha256"],
            "train_images": n,
            "test1_images": len(dets),
        },  # fmt: skip
        "train_s": train_s,
        "loss_history": history,
        "table2_2": table_2_2(dets, labs),
        "hmm": hmm_measurement(dets, labs),
        "fig2_8": fig2_8,
        "fig2_9_2_10": None,
        "thesis": dict(THESIS_TABLE_2_2[(backbone, modality)]),
        "checkpoint": str(checkpoint),
    }
    # Fig. 2.9 / 2.10 on test set 2 with test set 1's thresholds and measurement model
    from canny_twin.robot.camera import Intrinsics

    test2 = data.load(data_dir, "test2")
    pd.set_proposals(model, TABLE_PROPOSALS)
    dets2, labs2, _ = detections_on(model, test2, modality, size)
    hmm = res["hmm"]
    saved = hmm["class_thresholds"]  # None: a class without detections keeps nothing
    thresholds = {c: math.inf if saved[k] is None else saved[k] for c, k in enumerate(CLASSES)}
    ids = [[a["track_id"] for a in test2.labels(im["id"], modality)] for im in test2.coco["images"]]
    res["fig2_9_2_10"] = framework_stages(
        dets2, labs2, test2.coco["images"], Intrinsics.kinect(width, height), thresholds,
        np.asarray(hmm["measurement_model"]), label_ids=ids,
    )  # fmt: skip
    res["targets"] = targets(res)
    return res


def _size_text(res: dict) -> str:
    c = res["config"]
    budget = (f"{c['iterations']:,} iterations at {res['image_size'][0]} x {res['image_size'][1]}, "
              f"{c['rois_per_image']} RoIs per image, {res['data']['train_images']:,} training "
              f"images on {res['device']}")  # fmt: skip
    if res["quick"]:
        return f"QUICK, a pipeline check: {budget}"
    if res.get("reduced", True):
        return f"REDUCED, not the thesis' training: {budget}"
    return f"the thesis' training: {budget}"


def report(res: dict, log=print) -> None:
    """Table 2.2 beside the thesis' column, Fig. 2.8, the targets."""
    t, thesis = res["table2_2"], res["thesis"]
    log(
        f"Table 2.2, {res['backbone']} / {res['modality']} (AP %, ours | thesis), {_size_text(res)}"
    )
    for i, name in enumerate(CLASSES):
        log(f"  {name:15s} 2D {t['ap_2d'][name]} | {thesis['2d'][i]}   0.5 m "
            f"{t['ap_0.5m'][name]} | {thesis['0.5m'][i]}")  # fmt: skip
    log(
        f"  mAP             2D {t['map_2d']} | {thesis['2d'][-1]}   0.5 m {t['map_0.5m']} | "
        f"{thesis['0.5m'][-1]}"
    )
    for k, v in res["fig2_8"].items():
        log(f"  Fig. 2.8: {k:>4s} proposals {v['ms_per_image']:.0f} ms/image on {res['device']}, "
            f"mAP 2D {v['map_2d']}, 0.5 m {v['map_0.5m']}")  # fmt: skip
    stages = res.get("fig2_9_2_10") or {}
    for stage in STAGES:
        if stage in stages:
            v = stages[stage]
            mot = stages.get(f"{stage}_mot")
            mot_text = "" if not mot else f", MOTA {mot['mota']:.3f}, IDF1 {mot['idf1']:.3f}"
            log(f"  Fig. 2.9/2.10 (test set 2) {stage:9s}: precision {v['precision']:.3f}, recall "
                f"{v['recall']:.3f}, F1 {v['f1']:.3f}, depth error "
                f"{v['mean_abs_depth_error']:.2f} m{mot_text}")  # fmt: skip
    for key, ok in res["targets"].items():
        log(f"  {key}: {'met' if ok else 'MISSED'}")


def main(argv: list[str] | None = None) -> dict:
    from canny_twin.learners import people_detector as pd

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help=f"the quick dataset, {QUICK['iterations']} iterations at half "
                        "resolution with fewer RoIs: a pipeline check")  # fmt: skip
    parser.add_argument("--backbone", choices=pd.BACKBONES, default="mobilenet")
    parser.add_argument("--modality", choices=pd.MODALITIES, default="rgb")
    parser.add_argument(
        "--iterations",
        type=int,
        default=None,
        help="SGD iterations (default: the thesis' 60,000; quick 300)",
    )
    parser.add_argument(
        "--scale",
        type=float,
        default=None,
        help="image scale (default 1: the camera's 960 x 540; quick 0.5)",
    )
    parser.add_argument(
        "--rois",
        type=int,
        default=None,
        help="RoIs per training image (default: the thesis' 512; quick 128)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--data", type=Path, default=None,
                        help="dataset folder (default runs/mobility_aids[_quick]; generated "
                        "when missing)")  # fmt: skip
    parser.add_argument(
        "--checkpoint",
        type=Path,
        default=None,
        help="where the trained network goes (default runs/people_detector/)",
    )
    parser.add_argument(
        "--evaluate",
        type=Path,
        default=None,
        metavar="CHECKPOINT",
        help="evaluate this trained detector instead of training one (with the "
        "--scale and the budget flags it was trained with, for the file name)",
    )
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    if args.evaluate is not None and not args.evaluate.is_file():
        parser.error(f"--evaluate: no file {args.evaluate}")
    if not pd.torchvision_available():
        parser.error(
            "the detector needs torchvision: run it in `bash run.sh vision`'s .venv-vision"
        )
    budget = dict(QUICK if args.quick else FULL)
    for key in ("iterations", "scale"):
        if getattr(args, key) is not None:
            budget[key] = getattr(args, key)
    if args.rois is not None:
        budget["rois_per_image"] = args.rois
    if budget["iterations"] < 1 or budget["rois_per_image"] < 1:
        parser.error("--iterations and --rois must be >= 1")
    if not (math.isfinite(budget["scale"]) and 0.1 <= budget["scale"] <= 1.0):
        parser.error("--scale must be in [0.1, 1]")
    if args.seed < 0:
        parser.error("--seed must be >= 0")
    # a run on a smaller budget than the thesis' writes beside the full run's file, not over it
    size = "_quick" if args.quick else ("" if budget == FULL else "_reduced")
    suffix = f"{args.backbone}_{args.modality}{size}"
    folder = args.data or REPO / "runs" / ("mobility_aids_quick" if args.quick else "mobility_aids")
    if args.data is None and not (folder / "manifest.json").is_file():
        from canny_twin.data import mobility_aids as data

        data.generate(folder, data.QUICK if args.quick else data.MobilityAidsConfig(),
                      seed=args.seed)  # fmt: skip
    checkpoint = args.checkpoint or REPO / "runs" / "people_detector" / f"{suffix}.pt"
    start = time.perf_counter()
    # the code this process runs is the code at its start, not what is checked out at its end
    run_provenance = provenance()
    res = run(folder, backbone=args.backbone, modality=args.modality, quick=args.quick,
              seed=args.seed, checkpoint=checkpoint, trained=args.evaluate, **budget)  # fmt: skip
    res["reduced"] = budget != FULL
    res["wall_s"] = time.perf_counter() - start
    res["provenance"] = run_provenance
    report(res)
    args.out.mkdir(parents=True, exist_ok=True)
    target = args.out / f"people_detector_{suffix}.json"
    write_json(target, res)
    print(f"wrote {target} ({res['wall_s']:.0f} s)")
    return res
