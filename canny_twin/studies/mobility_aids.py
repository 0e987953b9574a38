"""Chapter 2's dataset study: the synthesised Mobility Aids dataset and its labelling procedure.

Generates the dataset (quick or at the thesis' size), then reports what Sec. 2.4.1 reports of the
real one -- frames per split, instances per class and per centroid-depth interval (Fig. 2.5) --
and how often the thesis' centroid-depth labelling heuristic (Eq. 2.18-2.21) picks the person's
own point cluster, measured against the twin's exact segmentation (thesis: 97.8 % agreement
with an experimenter on 500 boxes, 1.78 m mean depth error of the others), for Eq. 2.19 as
printed and with its distance score inverted (see :mod:`canny_twin.data.mobility_aids`).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from canny_twin.atomic import write_json
from canny_twin.cli_args import add_backend_arguments, backend_from_args
from canny_twin.data import mobility_aids as data
from canny_twin.provenance import REPO, provenance

RESULTS = REPO / "results"
THESIS = {"frames": 17_000, "test1_frames": 4_317, "test2_frames": 1_801,
          "heuristic_agreement_pct": 97.8, "heuristic_wrong_depth_error_m": 1.78}  # fmt: skip
DEPTH_BINS = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0)  # m, Fig. 2.5's intervals (roughly)


def depth_histogram(annotations: list[dict]) -> dict[str, int]:
    """Instances per centroid-depth interval (labels without depth counted apart)."""
    z = np.array([a["depth"] for a in annotations if a["depth"] is not None], dtype=float)
    counts, _ = np.histogram(z, bins=DEPTH_BINS)
    out = {f"{lo:g}-{hi:g} m": int(c) for lo, hi, c in zip(DEPTH_BINS, DEPTH_BINS[1:], counts,
                                                          strict=False)}  # fmt: skip
    out["no depth"] = sum(a["depth"] is None for a in annotations)
    return out


READINGS = ("printed", "centred", "printed_unoccluded", "centred_unoccluded")


def heuristic_agreement(labelling_procedure: dict) -> dict[str, tuple[float | None, int]]:
    """Per reading of Eq. 2.19: (% of boxes where the heuristic picks the person's cluster,
    boxes) over every split of a manifest's ``labelling_procedure``."""
    out = {}
    for reading in READINGS:
        parts = [labelling_procedure[s][reading] for s in data.SPLITS]
        boxes = sum(p["boxes"] for p in parts)
        right = sum(p["boxes"] * (p["correct_pct"] or 0.0) / 100.0 for p in parts)
        out[reading] = (100.0 * right / boxes if boxes else None, boxes)
    return out


def run(*, quick: bool, seed: int, data_dir: Path, out: Path, backend=None, log=print) -> dict:
    config = data.QUICK if quick else data.MobilityAidsConfig()
    t0 = time.perf_counter()
    manifest = json.loads(data.generate(data_dir, config, seed=seed, backend=backend,
                                        log=log).read_text())  # fmt: skip
    wall = time.perf_counter() - t0
    frames = sum(c["images"] for c in manifest["counts"].values())
    res: dict = {
        "mode": "quick" if quick else "full",
        "seed": seed,
        "config": manifest["config"],
        "counts": manifest["counts"],
        "frames": frames,
        "generation_s": manifest["generation_s"],
        "shards_s": manifest["shards_s"],
        "frames_per_s": round(frames / max(manifest["shards_s"], 1e-9), 3),  # per worker
        "labelling_procedure": manifest["labelling_procedure"],
        "depth_histogram": {
            s: depth_histogram(data.load(data_dir, s).coco["annotations"]) for s in data.SPLITS
        },  # fmt: skip
        "thesis": THESIS,
        "provenance": provenance(),
        "wall_s": wall,
    }
    both = heuristic_agreement(manifest["labelling_procedure"])
    agree = {r: None if pct is None else round(pct, 2) for r, (pct, _) in both.items()}
    res["heuristic_agreement_pct"] = agree
    res["heuristic_boxes"] = {r: boxes for r, (_, boxes) in both.items()}
    bar = THESIS["heuristic_agreement_pct"]
    res["targets"] = {
        # The thesis' 97.8 % is the bar for the heuristic as it is meant (a dominant cluster);
        # its 500 hand-checked boxes are not said to be occluded or not, so both are judged.
        "heuristic_agreement_unoccluded_ge_97.8_pct": bool(
            (agree["centred_unoccluded"] or 0.0) >= bar
        ),  # fmt: skip
        "heuristic_agreement_all_ge_97.8_pct": bool((agree["centred"] or 0.0) >= bar),
        "frames_ge_17000": bool(frames >= THESIS["frames"]) if not quick else None,
    }
    stem = "mobility_aids_dataset" + ("_quick" if quick else "")
    write_json(out / f"{stem}.json", res)
    return res


# --- the detector on the dataset (Sec. 2.4.2) -----------------------------------------------------
def _image(path: Path, size: tuple[int, int] | None) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        im = im.convert("RGB")
        if size is not None and im.size != size:
            im = im.resize(size, Image.BILINEAR)
        return np.asarray(im)


def samples(split: data.Split, modality: str, size: tuple[int, int] | None = None) -> tuple:
    """The split as detector samples (:class:`canny_twin.learners.people_detector.Sample`
    loaders): boxes x0 y0 x1 y1 (DepthJet boxes for DepthJet; scaled to ``size``), class indices,
    depths (NaN: no depth label, Eq. 2.3's p_z = 0)."""
    from canny_twin.learners import people_detector as pd

    out = []
    for im in split.coco["images"]:
        labels = split.labels(im["id"], modality)
        sx = 1.0 if size is None else size[0] / im["width"]
        sy = 1.0 if size is None else size[1] / im["height"]
        xywh = np.array([a["bbox"] for a in labels], float).reshape(-1, 4)
        boxes = np.column_stack([xywh[:, 0] * sx, xywh[:, 1] * sy, (xywh[:, 0] + xywh[:, 2]) * sx,
                                 (xywh[:, 1] + xywh[:, 3]) * sy])  # fmt: skip
        classes = np.array([a["category_id"] - 1 for a in labels], int)
        depths = np.array([np.nan if a["depth"] is None else a["depth"] for a in labels], float)
        path = split.image_path(im, modality)
        out.append((path, boxes, classes, depths))

    def load(i: int) -> pd.Sample:
        path, boxes, classes, depths = out[i]
        return pd.Sample(_image(path, size), boxes, classes, depths)

    return load, len(out)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help=f"{data.QUICK.train_frames}/{data.QUICK.test1_frames}/"
                        f"{data.QUICK.test2_frames} frames, not the thesis' sizes")  # fmt: skip
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--data", type=Path, default=None,
                        help="dataset folder (default runs/mobility_aids[_quick])")  # fmt: skip
    parser.add_argument("--out", type=Path, default=RESULTS)
    add_backend_arguments(parser)
    args = parser.parse_args(argv)
    if args.seed < 0:
        parser.error("--seed must be >= 0")
    folder = args.data or REPO / "runs" / ("mobility_aids_quick" if args.quick else "mobility_aids")
    res = run(quick=args.quick, seed=args.seed, data_dir=folder, out=args.out,
              backend=backend_from_args(parser, args))  # fmt: skip
    print(f"  frames {res['frames']} ({res['frames_per_s']:.2f} frames/s)")
    for reading, pct in res["heuristic_agreement_pct"].items():
        print(f"  labelling heuristic picks the person's cluster ({reading} Eq. 2.19): {pct} % "
              f"(thesis {THESIS['heuristic_agreement_pct']} %)")  # fmt: skip
    for key, ok in res["targets"].items():
        if ok is not None:
            print(f"  {key}: {'met' if ok else 'MISSED'}")
    print(f"wrote {args.out} ({res['wall_s']:.0f} s)")
    return res
