"""Thesis-sized Table 4.1 (all four methods) and navigation.

    python benchmarks/collision_full_dilated.py                 # about 80 min on 2 CPU cores
    python benchmarks/collision_full_dilated.py --no-baselines  # the dilated FCN only
    python benchmarks/collision_full_dilated.py --near-miss 0.05 0.10 --free-heading random

The full ``collision_maps.py`` run (every baseline, Fig. 4.6's seven networks, four retrainings
from scratch) takes many hours on a 2-core CPU. This script runs the part that decides the
chapter's targets at the thesis' size: the default 200,000-example dataset (generated once,
shared with ``collision_maps.py`` under ``runs/collision_data/full``), the dilated FCN trained
with the thesis recipe (10 epochs, cached there too), then on the test rooms precision, recall
and AP of Eq. 4.3's maximum fusion, of the mean over headings, and of occupancy alone, and
collisions per 100 planned paths (30 pairs tried in each test room). Unless ``--no-baselines``,
also the original LeNet trained with the same recipe and data (cached too), segmented patch by
patch (``lenet_patch``) and fully convolutionally with bilinear upsampling (``fcn_upsample``),
as in the thesis one network serves both rows. Writes ``results/collision_full_dilated.json``.

``--near-miss LO HI`` and ``--free-heading random`` train on the twin's examples instead (not in
the thesis: ``CollisionConfig.near_miss``, ``fcn.TrainConfig.free_heading``); the dataset then
lives under ``full_near_miss`` and the results go to ``collision_full_<variant>.json``, e.g.
``collision_full_near_miss_random_heading.json``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

from canny_twin.atomic import write_json
from canny_twin.backends import run_shards
from canny_twin.cli_args import add_backend_arguments, backend_from_args
from canny_twin.data.collision_data import load_dataset
from canny_twin.learners import collision_fcn as fcn
from canny_twin.provenance import REPO, provenance
from canny_twin.scenes.rooms import split_seeds
from canny_twin.studies import collision_maps

EXAMPLES = 200_000
ARCHS = ("dilated_fcn", "lenet")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=REPO / "runs" / "collision_data")
    parser.add_argument("--out", type=Path, default=collision_maps.RESULTS)
    parser.add_argument("--nav-pairs", type=int, default=30, help="path pairs per test room")
    parser.add_argument("--threads", type=int, default=2)
    add_backend_arguments(parser)  # the dataset's rooms, then the two networks as shards
    parser.add_argument(
        "--ship", action="store_true", help="publish the trained models to models/ (manifests)"
    )
    parser.add_argument(
        "--no-baselines", action="store_true", help="skip the thesis-sized LeNet rows"
    )
    parser.add_argument(
        "--only",
        choices=ARCHS,
        default=None,
        help="train (or load from the cache) and evaluate one network only; results then go "
        "to collision_full[_variant]_<arch>.json, and without the dilated FCN there is no "
        "navigation check",
    )
    parser.add_argument(
        "--near-miss",
        type=float,
        nargs=2,
        metavar=("LO", "HI"),
        default=None,
        help="add a near-miss free example per collision, LO-HI m short of it (not in the "
        "thesis; CollisionConfig.near_miss): data under full_near_miss",
    )
    parser.add_argument(
        "--free-heading",
        choices=fcn.FREE_HEADINGS,
        default="robot",
        help="heading free examples are cut at in training (TrainConfig.free_heading; "
        "'random' is not in the thesis)",
    )
    return parser


def _segment_test_rooms(model, lenet) -> tuple[dict, list, list]:
    """Each method's maps of the test rooms, their ground truths and (seed, occupancy, grid)."""
    names = ["occupancy"] + ([] if model is None else ["dilated_fcn", "mean_fusion"])
    names += [] if lenet is None else ["lenet_patch", "fcn_upsample"]
    preds: dict[str, list[np.ndarray]] = {name: [] for name in names}
    gts, maps = [], []
    for seed, (occ, gt, grid) in collision_maps.split_maps("test").items():
        maps.append((seed, occ, grid))
        gts.append(gt)
        preds["occupancy"].append(occ)
        if model is not None:
            fused = fcn.segment_fusions(model, occ, ("max", "mean"))
            preds["dilated_fcn"].append(fused["max"])
            preds["mean_fusion"].append(fused["mean"])
        if lenet is not None:
            preds["lenet_patch"].append(fcn.segment_patchwise(lenet, occ))
            preds["fcn_upsample"].append(fcn.segment_upsampled(lenet, occ))
    return preds, gts, maps


def main(argv: list[str] | None = None) -> dict:
    parser = _parser()
    args = parser.parse_args(argv)
    backend = backend_from_args(parser, args)
    torch.set_num_threads(args.threads)
    near_miss = None if args.near_miss is None else tuple(args.near_miss)
    # the default folder is the one collision_maps.py's default run shares
    data_dir = args.data / ("full" if near_miss is None else "full_near_miss")
    variant = "_".join(
        (["near_miss"] if near_miss else [])
        + (["random_heading"] if args.free_heading != "robot" else [])
    )
    path, manifest, generation_s, _ = collision_maps.dataset(
        data_dir, EXAMPLES, 0, log=print, near_miss=near_miss, backend=backend
    )
    res: dict = {
        "examples": EXAMPLES,
        "near_miss": near_miss,
        "free_heading": args.free_heading,
        "dataset": manifest["counts"],
        "generation_s": generation_s,
    }
    data = load_dataset(path)
    tag = f"{manifest['sha256'][:12]}_s0"
    index = data.select(split_seeds("train") + split_seeds("val"))
    cfg = fcn.TrainConfig(epochs=fcn.EPOCHS, seed=0, free_heading=args.free_heading)
    tag += collision_maps.model_suffix(cfg)
    # the dilated FCN and the LeNet are two shards: in parallel on one thread each, or one
    # after the other on --threads threads with a single worker
    archs = ["dilated_fcn"] + ([] if args.no_baselines else ["lenet"])
    if args.only is not None:
        archs = [args.only]
    parallel = backend.kind == "ray" or (backend.workers > 1 and len(archs) > 1)
    jobs = [
        (arch, data, index, cfg, data_dir / "models" / f"{arch}_e10_{tag}.pt",
         1 if parallel else args.threads)
        for arch in archs
    ]  # fmt: skip
    done = dict(run_shards(collision_maps.train_network, jobs, backend, fresh=True))
    nets = {arch: done[i] for i, arch in enumerate(archs)}
    res["epochs"] = cfg.epochs
    model = lenet = None
    if "dilated_fcn" in nets:
        model, info = nets["dilated_fcn"]
        res["train_s"] = info["wall_s"]
        res["train_examples_per_s"] = info["examples_per_s"]
    if "lenet" in nets:
        lenet, info = nets["lenet"]
        res["train_s.lenet"] = info["wall_s"]

    preds, gts, maps = _segment_test_rooms(model, lenet)
    for name, p in preds.items():
        for k, v in collision_maps.scores_pr(p, gts).items():
            res[f"{k}.{name}"] = v

    if model is not None:
        res.update(
            collision_maps.navigation_figures(
                maps, preds["dilated_fcn"], args.nav_pairs, np.random.default_rng(0)
            )
        )
        res["targets"] = collision_maps.map_targets(res)
    else:
        res["targets"] = {}
    res["provenance"] = provenance()
    args.out.mkdir(parents=True, exist_ok=True)
    stem = f"collision_full_{variant}" if variant else "collision_full_dilated"
    out = args.out / (f"{stem}.json" if args.only is None else f"{stem}_{args.only}.json")
    write_json(out, res)
    _print_table(res, preds)
    if args.ship:
        recipe = "twin" if variant else "thesis"
        trained = {arch: data_dir / "models" / f"{arch}_e10_{tag}.pt" for arch in nets}
        ship(res, manifest, trained, recipe, command="python benchmarks/collision_full_dilated.py "
             + " ".join(argv if argv is not None else sys.argv[1:]))  # fmt: skip
    return res


def _print_table(res: dict, preds: dict) -> None:
    """Table 4.1 beside the thesis' figures, the navigation check and the targets."""
    print(f"{'method':24s} {'prec':>7s} {'recall':>7s} {'AP':>7s}   thesis prec/recall/AP")
    labels = {
        "occupancy": "occupancy",
        "lenet_patch": "LeNet patch",
        "fcn_upsample": "FCN LeNet + upsample",
        "dilated_fcn": "dilated FCN (Eq. 4.3 max)",
        "mean_fusion": "dilated FCN, mean",
    }
    for name, label in labels.items():
        if name not in preds:
            continue
        t = collision_maps.THESIS.get(name)
        thesis = f"{t[0]:.2f}/{t[1]:.2f}/{t[2]:.2f}" if t else "not in thesis"
        print(
            f"{label:24s} {100 * res[f'precision.{name}']:7.2f} {100 * res[f'recall.{name}']:7.2f}"
            f" {100 * res[f'ap.{name}']:7.2f}   {thesis}"
        )
    if "nav_paths" in res:
        print(
            f"navigation collisions per 100 paths: occupancy "
            f"{res['nav_collisions_per_100.occupancy']:.1f}, learned "
            f"{res['nav_collisions_per_100.learned']:.1f} ({res['nav_paths']} paths each)"
        )
    took = ", ".join(f"{k} {v:.0f} s" for k, v in res.items() if k.startswith("train_s"))
    print(f"training {took}; targets {res['targets']}")


def ship(res: dict, manifest: dict, trained: dict[str, Path], recipe: str, command: str) -> None:
    """Publish the thesis-sized models of one run to ``models/`` (canny_twin.data.shipped), each
    with the dataset's checksum and the run's Table 4.1 figures."""
    from canny_twin.data import shipped

    data = {"sha256": manifest["sha256"], "counts": manifest["counts"], "examples": EXAMPLES,
            "near_miss": res["near_miss"], "free_heading": res["free_heading"]}  # fmt: skip
    figures = {k: v for k, v in res.items() if k.split(".")[0] in (
        "precision", "recall", "ap", "nav_collisions_per_100", "nav_paths", "train_s")}  # fmt: skip
    figures["targets"] = res["targets"]
    labels = {"dilated_fcn": "dilated FCN (Sec. 4.3.2, Eq. 4.3)",
              "lenet": "LeNet patch classifier (Sec. 4.3.1)"}  # fmt: skip
    for arch, path in trained.items():
        name = collision_maps.SHIPPED[(recipe, arch)]
        shipped.publish(name, path, kind="collision_fcn", command=command, data=data,
                        figures=figures, trained_with=res.get("provenance"),
                        description=f"{labels[arch]}, {EXAMPLES:,} examples, 10 epochs, "
                        f"{recipe} recipe")  # fmt: skip
        print(f"shipped {name}")
