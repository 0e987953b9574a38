"""Diagnostics behind chapter 4's modelling choices (the figures the README and notes quote).

    python benchmarks/collision_diagnostics.py                 # all but oracle and near_miss
    python benchmarks/collision_diagnostics.py --sections heading
    python benchmarks/collision_diagnostics.py --sections oracle  # trains two proxies
    python benchmarks/collision_diagnostics.py --sections near_miss  # trains four

``heading`` (a minute, no model): drive runs in 3 train rooms as the dataset does; at each
perceived collision, the angle between the true contact normal (MuJoCo's contact frame) and
the positive's heading, from the impact (the perceived force flipped) and from the robot, for
the contact friction of the twin (0.4) and MuJoCo's default (1).

``impact`` (half a minute, no model): the same kind of drive runs in 6 train rooms, with and
without the removal of the shell's inertia (``CollisionConfig.inertia``): the distance of the
perceived impact point from MuJoCo's true contact point, and where the positives fall against
the ground truth (border cell, the free space in front of it, inside an object).

``fusion`` and ``navigation`` need the thesis-sized dilated FCN that
``benchmarks/collision_full_dilated.py`` trains and caches (``--model`` picks a checkpoint; on a
fresh clone the shipped ``models/collision_dilated_fcn_thesis.pt``):
the precision of its Eq. 4.3 map at fixed recalls on the test rooms, where its most confident
false positives lie, and the AP with the laser's occupied cells ranked first (a what-if, not
the thesis' method); and, for the navigation check, how many F/T threshold crossings of the
path follower touched nothing.

``oracle`` (about 40 min on 2 cores): what the perception noise of the impact point costs. Two
proxy datasets of ``--oracle-examples`` examples from the same rooms and seed, one with the
perceived impact points of the default data (``impact="hexagon"``), one with MuJoCo's true
contact points and normals (``impact="contact"``, which no robot has); the dilated FCN trained
on each with the thesis recipe; the test rooms' AP of Eq. 4.3's map from each, and where the
positives lie against the ground truth (border, free, inside an object).

``near_miss`` (about 45 min on 2 cores): the twin's two additions to the thesis' training
examples on the same kind of proxy data, each alone and both: a near-miss free example per
collision (``CollisionConfig.near_miss``) and free patches cut at random headings
(``TrainConfig.free_heading``), against the thesis recipe.

Writes ``results/collision_diagnostics.json`` (sections not run keep their previous values).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import torch
from scipy import ndimage

from canny_twin.atomic import write_json
from canny_twin.backends import Backend, run_shards
from canny_twin.cli_args import add_backend_arguments, backend_from_args
from canny_twin.data.collision_data import (
    NEAR_MISS,
    CollisionConfig,
    RoomContact,
    generate_dataset,
    load_dataset,
    perceives_collision,
    stop_and_perceive,
)
from canny_twin.learners import collision_fcn as fcn
from canny_twin.learners.seeding import torch_threads
from canny_twin.provenance import REPO, provenance
from canny_twin.scenes.mapping import (
    ground_truth_map,
    reachable_poses_mask,
    room_grid,
    sample_free_poses,
)
from canny_twin.scenes.rooms import generate_room, split_seeds
from canny_twin.studies import collision_maps

SECTIONS = ("heading", "impact", "fusion", "navigation", "oracle", "near_miss")
#: The thesis-sized dilated FCN of ``fusion`` and ``navigation`` when no ``--model`` is given
#: and ``runs/`` holds none (``models/``, trained by ``collision_full_dilated.py --ship``).
SHIPPED_THESIS_MODEL = "collision_dilated_fcn_thesis"


def first_collisions(config: CollisionConfig, rooms: int, runs: int, friction: float | None = None):
    """Drive runs as the dataset does in the first ``rooms`` train rooms: at each run's first
    F/T threshold crossing yield ``(twin, reading, contact, grid, gt)``; the caller perceives
    (or not) before the next run starts. ``friction``: set on every robot and room geom."""
    for seed in split_seeds("train")[:rooms]:
        room = generate_room(seed)
        grid = room_grid(room)
        gt = ground_truth_map(room, grid)
        mask = reachable_poses_mask(room, grid)
        rng = np.random.default_rng(seed)
        twin = room.make_twin(floor=config.floor, seed=1)
        m = twin.model
        contact = RoomContact(m, twin.ids.robot_bodies)
        if friction is not None:
            robot = np.isin(m.geom_bodyid, np.asarray(twin.ids.robot_bodies))
            m.geom_friction[(robot & ((m.geom_contype & 1) > 0)) | contact.room, 0] = friction
        cmd = np.array([config.drive_speed, 0.0, 0.0])
        for _ in range(runs):
            twin.reset(pose=tuple(float(v) for v in sample_free_poses(mask, grid, 1, rng)[0]))
            for _ in range(round(config.max_run / twin.control_dt)):
                twin.step(cmd)
                reading = twin.read()
                if perceives_collision(reading.ft):
                    yield twin, reading, contact, grid, gt
                    break


def heading_errors(friction: float, rooms: int = 3, runs: int = 40) -> dict[str, float]:
    """Median and 90th percentile angle (deg) between the true contact normal and the impact
    heading / the robot's heading, with every robot and room geom at ``friction``."""
    config = CollisionConfig()
    errors: dict[str, list[float]] = {"impact": [], "robot": []}
    for twin, reading, contact, _, _ in first_collisions(config, rooms, runs, friction):
        truth = contact.pose(twin.data)
        yaw = twin.base_pose()[2]
        point = stop_and_perceive(twin, reading, config)
        if truth is not None:
            for key, h in (("impact", point[2]), ("robot", yaw)):
                errors[key].append(abs(math.remainder(h - truth[2], 2 * math.pi)))
    out: dict[str, float] = {"collisions": len(errors["impact"])}
    for key, e in errors.items():
        deg = np.degrees(e)
        out[f"{key}_median_deg"] = float(np.median(deg))
        out[f"{key}_p90_deg"] = float(np.percentile(deg, 90))
    return out


def impact_cells(inertia: bool, rooms: int = 6, runs: int = 40) -> dict[str, float]:
    """Perceived impact points against the true contact (cm) and the ground-truth labels of
    their cells, with or without the removal of the shell's inertia."""
    config = CollisionConfig(inertia=inertia)
    errors, labels = [], []
    for twin, reading, contact, grid, gt in first_collisions(config, rooms, runs):
        truth = contact.pose(twin.data)
        point = stop_and_perceive(twin, reading, config)
        if truth is not None:
            errors.append(100.0 * np.linalg.norm(point[:2] - truth[:2]))
            r, c = grid.to_cell(point[None, :2])[0]
            labels.append(gt[r, c])
    e, lab = np.asarray(errors), np.asarray(labels)
    return {
        "collisions": len(e),
        "error_median_cm": float(np.median(e)),
        "error_p90_cm": float(np.percentile(e, 90)),
        "in_border": float(np.mean(lab == 1)),
        "in_free": float(np.mean(lab == 0)),
        "inside": float(np.mean(lab == -1)),
    }


def fusion(model: torch.nn.Module) -> dict:
    """Precision at fixed recalls of the Eq. 4.3 map on the test rooms, the distance to the
    nearest border (cells) of free cells scored above 0.99, and the what-if AP."""
    scores, labels, occupied, dists = [], [], [], []
    for occ, gt, _ in collision_maps.split_maps("test").values():
        pred = fcn.segment(model, occ)
        keep = gt >= 0
        scores.append(pred[keep])
        labels.append(gt[keep] == 1)
        occupied.append(occ[keep] == 1.0)
        confident_free = (gt == 0) & (pred > 0.99)
        dists.append(ndimage.distance_transform_edt(gt != 1)[confident_free])
    s, y, o = np.concatenate(scores), np.concatenate(labels), np.concatenate(occupied)
    d = np.rint(np.concatenate(dists)).astype(int)
    order = np.argsort(-s, kind="stable")
    tp = np.cumsum(y[order])
    precision, recall = tp / np.arange(1, len(s) + 1), tp / y.sum()
    at = {f"{r:.1f}": float(precision[np.searchsorted(recall, r)]) for r in (0.1, 0.5, 0.8, 0.9)}
    return {
        "precision_at_recall": at,
        "confident_free_cells": int(len(d)),
        "confident_free_by_distance": {str(k): int((d == k).sum()) for k in range(1, 9)},
        "ap": collision_maps.average_precision(s, y),
        "ap_occupied_first": collision_maps.average_precision(np.where(o, 1.0, s), y),
    }


def navigation_alarms(model: torch.nn.Module, pairs: int) -> dict[str, int]:
    """The navigation check of collision_full_dilated.py, counting the F/T threshold crossings
    the path follower would have reported as collisions, and how many of them touched."""
    counts = {"crossings": 0, "touching": 0}
    real_step = collision_maps.follow

    def follow(twin, path_xy, **kw):
        contact = RoomContact(twin.model, twin.ids.robot_bodies)
        step = twin.step

        def watched(cmd):
            step(cmd)
            if perceives_collision(twin.read().ft) and not watched.done:
                watched.done = True  # the first crossing ends a run on the robot
                counts["crossings"] += 1
                counts["touching"] += int(contact(twin.data)[0])

        watched.done = False
        twin.step = watched
        try:
            return real_step(twin, path_xy, **kw)
        finally:
            del twin.step

    collision_maps.follow = follow
    try:
        maps, preds = [], []
        for seed, (occ, _, grid) in collision_maps.split_maps("test").items():
            maps.append((seed, occ, grid))
            preds.append(fcn.segment(model, occ))
        collision_maps.navigation_figures(maps, preds, pairs, np.random.default_rng(0))
    finally:
        collision_maps.follow = real_step
    return counts


def positive_cells(data) -> dict[str, float]:
    """Fractions of the positives whose cell is a ground-truth border, free or unlabelled."""
    counts = {"border": 0, "free": 0, "unlabelled": 0}
    pos = data.examples["label"] == 1
    for room in np.unique(data.examples["room"]):
        sel = pos & (data.examples["room"] == room)
        grid, gt = data.grids[int(room)], data.ground_truth[int(room)]
        rc = grid.to_cell(data.examples["pose"][sel, :2])
        lab = gt[np.clip(rc[:, 0], 0, grid.rows - 1), np.clip(rc[:, 1], 0, grid.cols - 1)]
        counts["border"] += int((lab == 1).sum())
        counts["free"] += int((lab == 0).sum())
        counts["unlabelled"] += int((lab == -1).sum())
    total = max(sum(counts.values()), 1)
    return {k: v / total for k, v in counts.items()}


PROXIES = {  # mode: (dataset folder, CollisionConfig options, TrainConfig.free_heading)
    "hexagon": ("hexagon", {"impact": "hexagon"}, "robot"),  # the default data and training
    "contact": ("contact", {"impact": "contact"}, "robot"),  # MuJoCo's true contact points
    "near_miss": ("near_miss", {"near_miss": NEAR_MISS}, "robot"),  # plus a near miss per hit
    "random_heading": ("hexagon", {"impact": "hexagon"}, "random"),  # free patches, any heading
    "near_miss_random_heading": ("near_miss", {"near_miss": NEAR_MISS}, "random"),  # both
}


def proxy_network(job: tuple) -> dict:
    """One proxy of :func:`proxies` as a shard: the dilated FCN trained (or loaded from its
    cache) on the proxy dataset at ``data_path`` on ``threads`` torch threads, and its test-room
    scores."""
    data_path, free_heading, tests, threads = job
    with torch_threads(threads):
        return _proxy_scores(data_path, free_heading, tests)


def _proxy_scores(data_path: str, free_heading: str, tests: list) -> dict:
    from canny_twin.learners.collision_fcn import EPOCHS, TrainConfig

    data = load_dataset(data_path)
    index = data.select(split_seeds("train") + split_seeds("val"))
    cfg = TrainConfig(epochs=EPOCHS, seed=0, free_heading=free_heading)
    cache = (
        Path(data_path).parent
        / "models"
        / (f"dilated_fcn_e{EPOCHS}{collision_maps.model_suffix(cfg)}.pt")
    )
    model, info = collision_maps.train_model("dilated_fcn", data, index, cfg, cache=cache)
    fused = [fcn.segment_fusions(model, occ) for occ, _ in tests]
    scores = collision_maps.scores_pr([f["max"] for f in fused], [g for _, g in tests])
    return {
        **scores,
        "ap_mean_fusion": collision_maps.scores_pr(
            [f["mean"] for f in fused], [g for _, g in tests]
        )["ap"],
        "positives": positive_cells(data),
        "train_s": info["wall_s"],
    }


def proxies(
    modes: tuple[str, ...], examples: int, data_root: Path, backend: Backend | None = None
) -> dict:
    """Test-room AP of the dilated FCN trained with the thesis recipe (10 epochs) on proxy
    datasets of ``examples`` examples from the same rooms and seed, one per mode of
    :data:`PROXIES`. The datasets are generated first (modes share them), then each network
    is a shard on ``backend`` (in parallel on one thread each; default: here, on two)."""
    from canny_twin.learners.collision_fcn import EPOCHS

    backend = backend or Backend(workers=1)
    tests = [(occ, gt) for occ, gt, _ in collision_maps.split_maps("test").values()]
    out: dict = {"examples": examples, "epochs": EPOCHS}
    paths: dict[str, Path] = {}
    for mode in modes:
        data_name, options, _ = PROXIES[mode]
        if data_name not in paths:
            config = CollisionConfig(examples=examples, **options)
            folder = data_root / f"oracle_{data_name}_{examples}"
            paths[data_name] = generate_dataset(folder, config, seed=0, backend=backend)
    threads = 1 if backend.kind == "ray" or backend.workers > 1 else 2
    jobs = [(str(paths[PROXIES[m][0]]), PROXIES[m][2], tests, threads) for m in modes]
    done = dict(run_shards(proxy_network, jobs, backend, fresh=True))
    for i, mode in enumerate(modes):
        out[mode] = done[i]
        print(
            f"{mode}: AP {done[i]['ap']:.3f} (mean fusion {done[i]['ap_mean_fusion']:.3f}), "
            f"precision {done[i]['precision']:.3f}, recall {done[i]['recall']:.3f}; positives "
            f"{done[i]['positives']}",
            flush=True,
        )
    occ_scores = collision_maps.scores_pr([occ for occ, _ in tests], [g for _, g in tests])
    out["ap_occupancy"] = occ_scores["ap"]
    return out


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sections", nargs="+", choices=SECTIONS, default=list(SECTIONS[:4]))
    parser.add_argument("--model", type=Path, default=None, help="dilated FCN checkpoint")
    parser.add_argument("--nav-pairs", type=int, default=30)
    parser.add_argument("--oracle-examples", type=int, default=40_000)
    parser.add_argument("--out", type=Path, default=collision_maps.RESULTS)
    add_backend_arguments(parser)  # the proxies' datasets and networks (oracle, near_miss)
    args = parser.parse_args(argv)
    backend = backend_from_args(parser, args)
    torch.set_num_threads(2)
    out = args.out / "collision_diagnostics.json"
    res: dict = json.loads(out.read_text()) if out.is_file() else {}
    # each section names the run that made it (the commit at this run's start); a section kept
    # from a run before this rule says it has no provenance rather than borrowing this one's
    run_provenance = provenance()
    for name in SECTIONS:
        if isinstance(res.get(name), dict):
            res[name].setdefault("provenance", None)
    root = REPO / "runs" / "collision_data"
    if "oracle" in args.sections:
        res["oracle"] = proxies(("hexagon", "contact"), args.oracle_examples, root, backend)
    if "near_miss" in args.sections:
        modes = ("hexagon", "near_miss", "random_heading", "near_miss_random_heading")
        res["near_miss"] = proxies(modes, args.oracle_examples, root, backend)
    if "heading" in args.sections:
        res["heading"] = {str(mu): heading_errors(mu) for mu in (0.4, 1.0)}
        for mu, h in res["heading"].items():
            print(
                f"friction {mu}: {h['collisions']} collisions; heading off the contact normal, "
                f"impact {h['impact_median_deg']:.1f} deg median ({h['impact_p90_deg']:.1f} "
                f"p90), robot {h['robot_median_deg']:.1f} ({h['robot_p90_deg']:.1f})"
            )
    if "impact" in args.sections:
        res["impact"] = {
            name: impact_cells(inertia) for name, inertia in (("raw", False), ("inertia", True))
        }
        for name, h in res["impact"].items():
            print(
                f"impact points, {name}: {h['collisions']} collisions, {h['error_median_cm']:.1f}"
                f" cm from the true contact median ({h['error_p90_cm']:.1f} p90); in the border "
                f"cell {h['in_border']:.2f}, in front of it {h['in_free']:.2f}, inside "
                f"{h['inside']:.2f}"
            )
    if {"fusion", "navigation"} & set(args.sections):
        path = args.model
        if path is None:
            found = sorted((REPO / "runs/collision_data/full/models").glob("dilated_fcn_e10_*.pt"))
            path = max(found, key=lambda p: p.stat().st_mtime) if found else None
        if path is None:  # a fresh clone: the shipped thesis-recipe model, checksum verified
            from canny_twin.data.shipped import verified_file

            path = verified_file(SHIPPED_THESIS_MODEL)
        if not path.is_file():
            raise SystemExit(f"no dilated FCN checkpoint at {path}")
        model = fcn.load_checkpoint(path)
        res.pop("model", None)  # each section names the checkpoint it used
        name = str(path.relative_to(REPO)) if path.is_relative_to(REPO) else str(path)
        if "fusion" in args.sections:
            res["fusion"] = fu = {**fusion(model), "model": name}
            print(
                f"Eq. 4.3 map: precision at recall {fu['precision_at_recall']}; free cells above"
                f" 0.99: {fu['confident_free_cells']}, by distance to the border (cells) "
                f"{fu['confident_free_by_distance']}; AP {fu['ap']:.3f}, with occupied cells "
                f"first {fu['ap_occupied_first']:.3f}"
            )
        if "navigation" in args.sections:
            res["navigation"] = nav = {
                **navigation_alarms(model, args.nav_pairs),
                "model": name,
            }
            print(
                f"navigation: {nav['crossings']} F/T threshold crossings, "
                f"{nav['touching']} of them touching the room"
            )
    for name in args.sections:
        res[name]["provenance"] = run_provenance
    res["provenance"] = run_provenance  # of the last run, whichever sections it ran
    write_json(out, res)
    return res
