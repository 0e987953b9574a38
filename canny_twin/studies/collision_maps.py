"""Benchmark of chapter 4: collision maps from collision events (Table 4.1, Figs. 4.5, 4.6, 4.8).

    python benchmarks/collision_maps.py --quick     # a few minutes on 2 CPU cores
    python benchmarks/collision_maps.py             # thesis-sized: 200k examples, 10 epochs

Generates the collision dataset in MuJoCo (train + validation rooms), trains the dilated FCN and
the LeNet baseline, segments the occupancy maps of the test rooms and reports precision, recall
(threshold 0.5) and average precision per method against the ground-truth collision maps; the
time to segment a 100 x 100 map with 8 rotations; AP against the receptive field (Fig. 4.6);
retraining in an unseen room with new collision examples (Sec. 4.4.4, Fig. 4.8); and
navigation: A* paths on the inflated occupancy map and on the learned collision map, driven in
MuJoCo with a path follower, collisions per 100 paths. Writes ``results/collision_maps.json``
and PNGs, and a rerun replay of one test room (``runs/collision_maps/room.rrd``); prints the
thesis' numbers beside ours.

``--quick`` keeps the training recipe (SGD 0.025 halved per epoch, batches of 32, collision
weight 2) but cuts the budgets (:data:`QUICK`): 8,000 examples instead of 200,000, 3 epochs
instead of 10, Fig. 4.6 with n = 20, 40, 60, 80, 100 and 2 epochs, retraining warm-started from
the trained model for 1 epoch on the new examples (x100) and as many old ones (the thesis retrained
from scratch), navigation in the 9 test rooms with 10 path pairs each. The dataset and every model
are cached under ``--data`` (keyed by the dataset's checksum), so a repeated run evaluates only.

``--recipe twin`` (:data:`RECIPES`; not in the thesis) trains every network on the twin's
examples: a near miss per collision (``CollisionConfig.near_miss``) and free patches cut at
random headings (``fcn.TrainConfig.free_heading``). Its results go to
``results/collision_maps_twin.json`` and ``collision_maps_twin_*.png``. At the thesis' size it
lifts the dilated FCN's AP from 59.8 to 75.3 (``collision_full_dilated.py``); the quick budgets
are too small for it, so the default recipe stays the thesis'.
"""

from __future__ import annotations

import argparse
import dataclasses
import heapq
import json
import math
import time
from pathlib import Path

import numpy as np
import torch
from scipy import ndimage

from canny_twin.atomic import write_json, write_text
from canny_twin.backends import BACKENDS, Backend, run_shards
from canny_twin.cli_args import backend_from_args
from canny_twin.data.collision_data import (
    NEAR_MISS,
    CollisionConfig,
    CollisionDataset,
    RoomContact,
    drive_room,
    generate_dataset,
    load_dataset,
)
from canny_twin.learners import collision_fcn as fcn
from canny_twin.learners.seeding import torch_threads
from canny_twin.provenance import REPO, provenance, sha256
from canny_twin.robot import constants as C
from canny_twin.robot.grid_map import UNKNOWN, Grid, extract_patches
from canny_twin.scenes.mapping import (
    ground_truth_map,
    occupancy_map,
    reachable_poses_mask,
    room_grid,
    sample_free_poses,
)
from canny_twin.scenes.navigation import PathFollower, navigation_twist
from canny_twin.scenes.rooms import generate_room, split_seeds

RESULTS = REPO / "results"
METHODS = ("occupancy", "lenet_patch", "fcn_upsample", "dilated_fcn")
LENET_METHODS = ("lenet_patch", "fcn_upsample")  # the rows one LeNet serves (--skip lenet)
SKIPPABLE = ("fig4_6", "lenet")
THESIS = {  # Table 4.1 (prec., recall, AP in %, GPU time s per 100 x 100 map)
    "occupancy": (87.90, 53.27, 49.31, None),
    "lenet_patch": (34.47, 82.22, 51.70, 181.07),
    "fcn_upsample": (31.06, 81.40, 35.50, 0.0825),
    "dilated_fcn": (33.32, 82.33, 55.66, 0.3118),
}
THESIS_GENERATION = "206,532 examples, almost 33 h of exploration"


# --- metrics -----------------------------------------------------------------------------------


def average_precision(scores: np.ndarray, labels: np.ndarray) -> float:
    """AP as the area under the step precision-recall curve (sklearn's definition)."""
    order = np.argsort(-scores, kind="stable")
    s, y = scores[order], labels[order].astype(bool)
    if not y.any():
        return float("nan")
    distinct = np.r_[np.flatnonzero(np.diff(s)), len(s) - 1]
    tp = np.cumsum(y)[distinct]
    fp = (distinct + 1) - tp
    precision = tp / (tp + fp)
    recall = tp / y.sum()
    return float(np.sum(np.diff(np.r_[0.0, recall]) * precision))


def scores_pr(pred: list[np.ndarray], gts: list[np.ndarray]) -> dict[str, float]:
    """Pixel-wise precision, recall (> 0.5) and AP over the labelled cells of all maps."""
    s = np.concatenate([p[g >= 0] for p, g in zip(pred, gts, strict=True)])
    y = np.concatenate([g[g >= 0] for g in gts]).astype(bool)
    hit = s > 0.5
    tp = float((hit & y).sum())
    return {
        "precision": float(tp / max(hit.sum(), 1)),
        "recall": float(tp / max(y.sum(), 1)),
        "ap": average_precision(s, y),
    }


# --- training data -----------------------------------------------------------------------------


def patch_source(
    data: CollisionDataset,
    index: np.ndarray,
    n: int,
    extra: list[tuple[np.ndarray, Grid, np.ndarray, np.ndarray]] = (),
    free_heading: str = "robot",
    seed: int = 0,
):
    """``patches_of(i)`` for :func:`fcn.train` over the examples ``index`` (plus extra examples
    given as (map, grid, poses, labels)), cutting patches from the stored maps on the fly.

    ``free_heading``: :attr:`fcn.TrainConfig.free_heading`."""
    if free_heading not in fcn.FREE_HEADINGS:
        raise ValueError(f"free_heading must be one of {fcn.FREE_HEADINGS}, got {free_heading!r}")
    rng = np.random.default_rng([seed, 0x4EAD])
    rooms = data.examples["room"][index]
    poses = data.examples["pose"][index].astype(np.float64)
    labels = data.examples["label"][index].astype(np.int64)
    sources = [(data.occupancy[int(r)], data.grids[int(r)]) for r in np.unique(rooms)]
    room_of = np.searchsorted(np.unique(rooms), rooms)
    for occ, grid, p, lab in extra:
        sources.append((occ, grid))
        room_of = np.r_[room_of, np.full(len(p), len(sources) - 1)]
        poses = np.r_[poses, p]
        labels = np.r_[labels, lab]

    def patches_of(i: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = np.empty((len(i), n, n), dtype=np.float32)
        src = room_of[i]
        at = poses[i]
        if free_heading == "random":
            free = labels[i] == 0
            at[free, 2] = rng.uniform(-math.pi, math.pi, int(free.sum()))
        for k in np.unique(src):
            sel = src == k
            occ, grid = sources[int(k)]
            out[sel] = extract_patches(occ, grid, at[sel], n)
        return out, labels[i]

    patches_of.rng = rng  # the random headings' generator, for fcn.train's resume state
    return patches_of, len(labels)


def model_suffix(cfg: fcn.TrainConfig) -> str:
    """What a cached model's file name adds for a training option off the thesis recipe."""
    return "" if cfg.free_heading == "robot" else f"_{cfg.free_heading}"


def train_model(
    arch: str,
    data: CollisionDataset,
    index: np.ndarray,
    cfg: fcn.TrainConfig,
    n: int = fcn.PATCH,
    extra=(),
    *,
    cache: Path | None = None,
    init: torch.nn.Module | None = None,
) -> tuple[torch.nn.Module, dict]:
    """Train (or load from ``cache``, a checkpoint path, with its info beside it) a model.
    ``init``: start from these weights (``cfg.warm_start``)."""
    info_path = None if cache is None else cache.with_suffix(".json")
    if cache is not None and cache.is_file() and info_path.is_file():
        try:
            info = json.loads(info_path.read_text())
            if info.get("sha256") != sha256(cache):  # an edited, truncated or foreign file
                raise ValueError(f"{cache.name} does not match the checksum in {info_path.name}")
            return fcn.load_checkpoint(cache), {**info, "cached": True}
        except ValueError as err:
            print(f"  {arch} (n={n}): cached checkpoint not used ({err}); training again")
    model = fcn.ARCHS[arch](n)
    if init is not None:
        model.load_state_dict(init.state_dict())
    source, count = patch_source(
        data, index, n, list(extra), free_heading=cfg.free_heading, seed=cfg.seed
    )
    resume = None if cache is None else cache.with_name(cache.stem + ".resume.pt")
    if resume is not None:
        resume.parent.mkdir(parents=True, exist_ok=True)
    info = fcn.train(
        model,
        source,
        count,
        cfg,
        log=lambda s: print(f"  {arch} (n={n}): {s}", flush=True),
        resume=resume,
    )
    if cache is not None:
        fcn.save_checkpoint(model, cache)
        write_text(info_path, json.dumps({**info, "sha256": sha256(cache)}) + "\n")
        resume.unlink(missing_ok=True)  # the final model is saved: nothing left to resume
    return model, {**info, "cached": False}


def train_network(job: tuple) -> tuple[torch.nn.Module, dict]:
    """:func:`train_model` as a shard: ``(arch, data, index, cfg, cache, threads)``, trained on
    ``threads`` torch threads (restored afterwards)."""
    arch, data, index, cfg, cache, threads = job
    with torch_threads(threads):
        return train_model(arch, data, index, cfg, cache=cache)


# --- navigation (Fig. 4.1) ---------------------------------------------------------------------


def astar(
    blocked: np.ndarray, start: tuple[int, int], goal: tuple[int, int]
) -> list[tuple[int, int]] | None:
    """8-connected A* on a boolean obstacle grid; the cell path or None."""
    rows, cols = blocked.shape
    if blocked[start] or blocked[goal]:
        return None
    moves = [
        (-1, 0, 1.0),
        (1, 0, 1.0),
        (0, -1, 1.0),
        (0, 1, 1.0),
        (-1, -1, math.sqrt(2)),
        (-1, 1, math.sqrt(2)),
        (1, -1, math.sqrt(2)),
        (1, 1, math.sqrt(2)),
    ]
    g = {start: 0.0}
    parent: dict[tuple[int, int], tuple[int, int]] = {}
    heap = [(0.0, start)]
    while heap:
        _, cur = heapq.heappop(heap)
        if cur == goal:
            path = [cur]
            while cur in parent:
                cur = parent[cur]
                path.append(cur)
            return path[::-1]
        for dr, dc, cost in moves:
            nxt = (cur[0] + dr, cur[1] + dc)
            if not (0 <= nxt[0] < rows and 0 <= nxt[1] < cols) or blocked[nxt]:
                continue
            ng = g[cur] + cost
            if ng < g.get(nxt, math.inf):
                g[nxt] = ng
                parent[nxt] = cur
                h = math.hypot(nxt[0] - goal[0], nxt[1] - goal[1])
                heapq.heappush(heap, (ng + h, nxt))
    return None


def inflate(collision: np.ndarray, grid: Grid, radius: float) -> np.ndarray:
    """Cells within ``radius`` of a collision cell (the robot's configuration obstacles)."""
    dist = ndimage.distance_transform_edt(~collision) * grid.resolution
    return dist <= radius


def follow(twin, path_xy: np.ndarray, *, timeout: float = 40.0) -> tuple[bool, bool]:
    """Drive a path with the robot's path follower (:class:`PathFollower`, DESIGN.md: 0.4 m/s
    along it, sideways correction up to 0.2 m/s), facing along the path; returns (collided,
    reached). A collision is a ground-truth contact of any robot geom with the room (the run
    ends there): the F/T threshold would also count the follower's own turns and braking, which
    rock the shell past the threshold without touching anything
    (``benchmarks/collision_diagnostics.py --sections navigation`` counts them)."""
    contact = RoomContact(twin.model, twin.ids.robot_bodies)
    follower = PathFollower(np.asarray(path_xy, dtype=float))
    for _ in range(round(timeout / twin.control_dt)):
        x, y, yaw = twin.base_pose()
        if follower.at_goal((x, y)):
            return False, True
        v = follower.velocity((x, y))
        twin.step(navigation_twist(v, yaw=yaw, yaw_ref=follower.heading))
        if contact(twin.data)[0]:
            return True, False
    return False, False


def navigation(
    room_seed: int,
    occ: np.ndarray,
    learned: np.ndarray,
    grid: Grid,
    pairs: int,
    rng: np.random.Generator,
) -> dict[str, float]:
    """Collisions per 100 planned paths on the inflated occupancy map and on the learned map."""
    room = generate_room(room_seed)
    radius = C.SHELL_CIRCUMRADIUS + 0.05
    blocked = {
        "occupancy": inflate(occ == 1.0, grid, radius) | (occ == np.float32(UNKNOWN)),
        "learned": inflate(learned > 0.5, grid, radius) | (occ == np.float32(UNKNOWN)),
    }
    free = reachable_poses_mask(room, grid) & ~blocked["occupancy"] & ~blocked["learned"]
    twin = room.make_twin()
    out = {m: {"collisions": 0, "planned": 0, "reached": 0} for m in blocked}
    tries = 0
    while out["occupancy"]["planned"] < pairs and tries < pairs * 10:
        tries += 1
        a, b = sample_free_poses(free, grid, 2, rng)
        if np.hypot(*(a[:2] - b[:2])) < 1.5:
            continue
        ca, cb = grid.to_cell(a[:2]), grid.to_cell(b[:2])
        plans = {m: astar(blocked[m], tuple(ca), tuple(cb)) for m in blocked}
        if any(p is None for p in plans.values()):
            continue
        for m, plan in plans.items():
            xy = grid.to_world(np.array([p[0] for p in plan]), np.array([p[1] for p in plan]))
            start_yaw = math.atan2(*(xy[min(5, len(xy) - 1)] - xy[0])[::-1])
            twin.reset(pose=(float(a[0]), float(a[1]), start_yaw))
            collided, reached = follow(twin, xy)
            out[m]["planned"] += 1
            out[m]["collisions"] += int(collided)
            out[m]["reached"] += int(reached)
    return out


def navigation_figures(
    rooms: list[tuple[int, np.ndarray, Grid]],
    learned: list[np.ndarray],
    pairs: int,
    rng: np.random.Generator,
) -> dict[str, float]:
    """:func:`navigation` over ``rooms`` (seed, occupancy, grid) with their learned maps:
    ``nav_collisions_per_100.<map>``, ``nav_reached_per_100.<map>`` and ``nav_paths``."""
    nav = {m: {"collisions": 0, "planned": 0, "reached": 0} for m in ("occupancy", "learned")}
    for (seed, occ, grid), pred in zip(rooms, learned, strict=False):
        out = navigation(seed, occ, pred, grid, pairs, rng)
        for m in nav:
            for key in nav[m]:
                nav[m][key] += out[m][key]
    res: dict[str, float] = {}
    for m, n in nav.items():
        res[f"nav_collisions_per_100.{m}"] = 100.0 * n["collisions"] / max(n["planned"], 1)
        res[f"nav_reached_per_100.{m}"] = 100.0 * n["reached"] / max(n["planned"], 1)
    res["nav_paths"] = nav["occupancy"]["planned"]
    return res


# --- main --------------------------------------------------------------------------------------


def split_maps(split: str = "test") -> dict[int, tuple[np.ndarray, np.ndarray, Grid]]:
    """Each room of ``split`` by seed (in seed order): its laser occupancy map, ground-truth
    collision map and grid, generated from the seed as the dataset's are."""
    maps = {}
    for seed in split_seeds(split):
        room = generate_room(seed)
        grid = room_grid(room)
        maps[seed] = (occupancy_map(room, grid), ground_truth_map(room, grid), grid)
    return maps


def dataset(
    data_dir: Path,
    examples: int,
    seed: int,
    log=lambda s: None,
    near_miss: tuple[float, float] | None = None,
    backend: Backend | None = None,
    perception: str | None = None,
) -> tuple[Path, dict, float, bool]:
    """Generate (or reuse) the collision dataset in ``data_dir``: (path, manifest, generation
    seconds, fresh). The generation time of the run that made it is kept beside it in
    ``generation_time.json``, so a reused dataset still reports it. ``near_miss``: see
    :attr:`CollisionConfig.near_miss` (off: the thesis' examples); ``perception``: see
    :attr:`CollisionConfig.perception` (off: the thesis' raw reading)."""
    t0 = time.perf_counter()
    config = CollisionConfig(examples=examples, near_miss=near_miss, perception=perception)
    path = generate_dataset(data_dir, config, seed=seed, log=log, backend=backend)
    elapsed = time.perf_counter() - t0
    manifest = json.loads((data_dir / "manifest.json").read_text())
    timing = data_dir / "generation_time.json"
    fresh = manifest["generation_s_this_run"] > 0.5  # shards were generated by this run
    if fresh:
        timing.write_text(json.dumps({"generation_s": elapsed, "examples": examples}) + "\n")
    if timing.is_file():
        elapsed = json.loads(timing.read_text())["generation_s"]
    return path, manifest, elapsed, fresh


SHIPPED = {  # (recipe, architecture) -> name of the shipped thesis-sized model (models/)
    ("twin", "dilated_fcn"): "collision_dilated_fcn_twin",
    ("twin", "lenet"): "collision_lenet_twin",
    ("thesis", "dilated_fcn"): "collision_dilated_fcn_thesis",
    ("thesis", "lenet"): "collision_lenet_thesis",
}
SHIPPED_HEADLINE = ("twin", "dilated_fcn")  # the model the chapter's targets are judged on


def evaluate_shipped(out: Path | None, nav_pairs: int = 30, log=print) -> dict:
    """The shipped thesis-sized models on the test rooms, their maps generated afresh from the
    rooms' seeds: precision, recall and AP per model against occupancy, navigation with the
    headline model (:data:`SHIPPED_HEADLINE`; ``nav_pairs`` start-goal pairs tried per test
    room, rng seed 0 as in ``collision_full_dilated.py``), and the 100 x 100 segmentation
    time. Models that are not shipped are listed under ``missing``. Writes
    ``collision_maps_shipped.json`` to ``out`` when given."""
    from canny_twin.data import shipped

    res: dict = {"models": {}, "missing": [], "nav_pairs_per_room": nav_pairs}
    models = {}
    for (recipe, arch), name in SHIPPED.items():
        if name not in shipped.names():
            res["missing"].append(name)
            continue
        models[(recipe, arch)] = fcn.load_checkpoint(shipped.verified_file(name))
        res["models"][f"{recipe}.{arch}"] = name
    t0 = time.perf_counter()
    maps = split_maps("test")
    log(f"{len(maps)} test rooms mapped in {time.perf_counter() - t0:.0f} s")
    preds: dict[str, list[np.ndarray]] = {"occupancy": [occ for occ, _, _ in maps.values()]}
    for (recipe, arch), model in models.items():
        for occ, _, _ in maps.values():
            if arch == "dilated_fcn":
                preds.setdefault(f"dilated_fcn.{recipe}", []).append(fcn.segment(model, occ))
            else:  # patch by patch is 47 s a map: the upsampled FCN row only
                preds.setdefault(f"fcn_upsample.{recipe}", []).append(
                    fcn.segment_upsampled(model, occ)
                )
        log(f"segmented the test rooms with {SHIPPED[(recipe, arch)]}")
    gts = [gt for _, gt, _ in maps.values()]
    for name, p in preds.items():
        for k, v in scores_pr(p, gts).items():
            res[f"{k}.{name}"] = v
    if SHIPPED_HEADLINE in models:
        headline = models[SHIPPED_HEADLINE]
        key = f"dilated_fcn.{SHIPPED_HEADLINE[0]}"
        rooms = [(seed, occ, grid) for seed, (occ, _, grid) in maps.items()]
        t0 = time.perf_counter()
        res.update(navigation_figures(rooms, preds[key], nav_pairs, np.random.default_rng(0)))
        log(f"navigation: {res['nav_paths']} paths per map in {time.perf_counter() - t0:.0f} s")
        occ100 = np.full((100, 100), UNKNOWN, dtype=np.float32)
        first = next(iter(maps.values()))[0]
        occ100[: min(100, first.shape[0]), : min(100, first.shape[1])] = first[:100, :100]
        torch.set_num_threads(2)
        res["segment_100_s"] = _timeit(lambda: fcn.segment(headline, occ100), repeat=7)
        res["targets"] = map_targets(res, key)
    res["provenance"] = provenance()
    if out is not None:
        Path(out).mkdir(parents=True, exist_ok=True)
        write_json(Path(out) / "collision_maps_shipped.json", res)
    return res


def _timeit(fn, repeat: int = 5) -> float:
    """Median wall time of ``repeat`` calls after one warm-up call."""
    fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


RECIPES = {  # --recipe: (CollisionConfig.near_miss, TrainConfig.free_heading)
    "thesis": (None, "robot"),  # the thesis' and the public code's examples
    "twin": (NEAR_MISS, "random"),  # plus a near miss per collision, free patches at any heading
}

DEFAULT_RECIPE = "thesis"

QUICK = {  # the --quick budgets (the defaults are the thesis' recipe)
    "examples": 8_000,
    "epochs": 3,
    "fig4_6_epochs": 2,
    "fig4_6_sizes": (20, 40, 60, 80, 100),
    "retrain": "warm start: 1 epoch on the new examples (x100) and as many old ones",
    "nav_rooms": 9,
    "nav_pairs": 10,
}


def _retrain_examples(
    data: CollisionDataset,
    index: np.ndarray,
    count: int,
    rng: np.random.Generator,
    quick: bool,
) -> np.ndarray:
    """Old examples to retrain with: all (thesis, from scratch) or, in quick mode, ``count``
    drawn at random (the warm-started model only needs reminding of them)."""
    if not quick:
        return index
    return np.sort(rng.choice(index, size=min(count, len(index)), replace=False))


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small budgets (a few minutes)")
    parser.add_argument("--examples", type=int, default=None, help="dataset size override")
    parser.add_argument("--epochs", type=int, default=None)
    parser.add_argument("--data", type=Path, default=REPO / "runs" / "collision_data")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--recipe",
        choices=tuple(RECIPES),
        default=DEFAULT_RECIPE,
        help="training examples: 'thesis' as the public code samples them; 'twin' adds a near "
        "miss per collision and cuts free patches at random headings (see RECIPES)",
    )
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument(
        "--replay", type=Path, default=REPO / "runs" / "collision_maps" / "room.rrd"
    )
    parser.add_argument(
        "--skip",
        nargs="*",
        choices=SKIPPABLE,
        default=[],
        help="parts left out: fig4_6 (the receptive-field sweep), lenet (the LeNet baselines of "
        "Table 4.1); the main job's quick run skips both to stay within its time",
    )
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch threads for training (1: small convolutions only contend on 2 shared cores)",
    )
    parser.add_argument(
        "--workers", type=int, default=2,
        help="processes (or Ray CPUs) for the dataset's rooms and the Fig. 4.6 sweep's networks "
        "(one thread each)",
    )  # fmt: skip
    parser.add_argument("--backend", choices=BACKENDS, default="local",
                        help="where the sweep's networks train: local or ray")  # fmt: skip
    parser.add_argument("--address", default=None, help="a running Ray cluster (with ray)")
    return parser


def _data_dir(args: argparse.Namespace, examples: int, near_miss) -> Path:
    """Where a run's dataset and models live: quick, full or a custom size, per recipe."""
    quick = args.quick
    data_dir = args.data / ("quick" if quick else "full")
    if args.examples and args.examples != (QUICK["examples"] if quick else 200_000):
        data_dir = args.data / f"examples_{examples}"
    if near_miss is not None:
        data_dir = data_dir.with_name(data_dir.name + "_near_miss")
    return data_dir


def _dataset_stage(
    args: argparse.Namespace, data_dir: Path, examples: int, near_miss, res: dict
) -> tuple[CollisionDataset, dict]:
    """1. The dataset, generated once and reused (the per-room shards make it resumable)."""
    path, manifest, res["generation_s"], fresh = dataset(
        data_dir, examples, args.seed, near_miss=near_miss,
        backend=Backend(args.backend, args.workers, args.address),
    )  # fmt: skip
    res["generation_cached"] = not fresh
    res["generation_s_per_1000"] = 1000.0 * res["generation_s"] / examples
    res["generation_s_default_estimate"] = res["generation_s_per_1000"] * 200.0
    full_timing = args.data / "full" / "generation_time.json"  # a default-size run, if made
    if full_timing.is_file():
        full = json.loads(full_timing.read_text())
        if full.get("examples") == 200_000:
            res["generation_s_default"] = full["generation_s"]
    res["dataset"] = manifest["counts"]
    print(
        f"dataset: {manifest['counts']} in {res['generation_s']:.1f} s"
        f"{' (cached)' if not fresh else ''}; {res['generation_s_per_1000']:.1f} s per 1000 "
        f"examples, default 200k about {res['generation_s_default_estimate'] / 60:.0f} min "
        f"(thesis: {THESIS_GENERATION})"
    )
    if "generation_s_default" in res:
        print(f"default 200k dataset generated in {res['generation_s_default']:.0f} s (measured)")
    return load_dataset(path), manifest


def _table_4_1(dilated, lenet, methods: list[str], test_rooms, maps, res: dict) -> dict:
    """3. Table 4.1 on the test rooms: each method's maps, their precision, recall and AP."""
    preds: dict[str, list[np.ndarray]] = {m: [] for m in methods}
    mean_fused = []  # beside Eq. 4.3's maximum over the eight headings: their mean (not in thesis)
    for seed in test_rooms:
        occ = maps[seed][0]
        preds["occupancy"].append(occ)
        fused = fcn.segment_fusions(dilated, occ, ("max", "mean"))
        preds["dilated_fcn"].append(fused["max"])
        mean_fused.append(fused["mean"])
        if lenet is not None:
            preds["lenet_patch"].append(fcn.segment_patchwise(lenet, occ))
            preds["fcn_upsample"].append(fcn.segment_upsampled(lenet, occ))
    gts = [maps[s][1] for s in test_rooms]
    for m in methods:
        for k, v in scores_pr(preds[m], gts).items():
            res[f"{k}.{m}"] = v
    for k, v in scores_pr(mean_fused, gts).items():
        res[f"{k}.dilated_fcn_mean_fusion"] = v
    return preds


def _segmentation_times(dilated, lenet, occ: np.ndarray, rng, threads: int, res: dict) -> None:
    """The segmentation time of a 100 x 100 map with 8 rotations on 2 threads (the machine's
    cores), and with LeNet patch by patch (sampled)."""
    occ100 = np.full((100, 100), UNKNOWN, dtype=np.float32)
    occ100[: min(100, occ.shape[0]), : min(100, occ.shape[1])] = occ[:100, :100]
    torch.set_num_threads(2)
    res["segment_100_s"] = _timeit(lambda: fcn.segment(dilated, occ100), repeat=7)
    res["segment_100_s.direct_conv"] = _timeit(
        lambda: fcn.segment_rotations(dilated, occ100, method="direct"), repeat=3
    )
    if lenet is not None:
        res["segment_100_s.fcn_upsample"] = _timeit(lambda: fcn.segment_upsampled(lenet, occ100))
        res["segment_100_s.lenet_patch_stitched"] = _timeit(
            lambda: fcn.segment_patchwise(lenet, occ100), repeat=1
        )
        sample = 200
        rows = rng.integers(0, 100, sample)
        cols = rng.integers(0, 100, sample)
        patches = fcn.patches_for_cells(occ100, rows, cols, 0.0)
        t = time.perf_counter()
        for i in range(0, sample, 1):  # one patch at a time, as patch classification does
            fcn.classify_patches(lenet, patches[i : i + 1])
        res["segment_100_s.lenet_patch"] = (time.perf_counter() - t) / sample * 100 * 100 * 8
    torch.set_num_threads(threads)


def fig4_6_network(job: tuple) -> tuple[float, float]:
    """One network of Fig. 4.6 (a shard of the sweep): the dilated FCN of receptive field ``n``
    trained (or loaded from ``cache``) on one thread, and its AP on the known and unknown
    examples."""
    data, fit, known, unknown, cfg, n, cache = job
    with torch_threads(1):  # the same figures wherever it runs
        model, _ = train_model("dilated_fcn", data, fit, cfg, n=n, cache=cache)
        aps = []
        for sel in (known, unknown):
            src, _ = patch_source(data, sel, n)
            p, y = src(np.arange(len(sel)))
            aps.append(average_precision(fcn.classify_patches(model, p), y))
    return aps[0], aps[1]


def _fig4_6(
    data: CollisionDataset, perm: np.ndarray, val_rooms, cfg, quick: bool, models: Path, tag: str,
    backend: Backend | None = None,
) -> dict:  # fmt: skip
    """4. Fig. 4.6: AP against the receptive field, on held-out train examples (known) and the
    validation rooms (unknown); ``perm`` is the shuffled train-room index. Each network is a
    shard on ``backend`` (default: in this process)."""
    sizes = QUICK["fig4_6_sizes"] if quick else (20, 32, 40, 48, 60, 80, 100)
    fig_cfg = dataclasses.replace(cfg, epochs=QUICK["fig4_6_epochs"] if quick else cfg.epochs)
    known, fit = perm[: len(perm) // 5], perm[len(perm) // 5 :]
    unknown = data.select(val_rooms)
    fig46 = {"n": list(sizes), "known": [], "unknown": [], "epochs": fig_cfg.epochs}
    jobs = [
        (data, fit, known, unknown, fig_cfg, n, models / f"fig46_n{n}_e{fig_cfg.epochs}_{tag}.pt")
        for n in sizes
    ]
    aps = dict(run_shards(fig4_6_network, jobs, backend or Backend(workers=1), fresh=True))
    fig46["known"] = [aps[i][0] for i in range(len(sizes))]
    fig46["unknown"] = [aps[i][1] for i in range(len(sizes))]
    for name, sel in (("known", known), ("unknown", unknown)):
        src, _ = patch_source(data, sel, 2)
        p, y = src(np.arange(len(sel)))  # the centre cell of a 2 x 2 patch is the pose's cell
        fig46[f"occupancy_{name}"] = average_precision(p[:, 1, 1], y)
    return fig46


def _retraining(
    data: CollisionDataset,
    index: np.ndarray,
    dilated,
    cfg,
    room_map: tuple[int, tuple],
    near_miss,
    args: argparse.Namespace,
    rng: np.random.Generator,
    models: Path,
    tag: str,
    res: dict,
) -> dict[str, float]:
    """5. Retraining in an unseen room (Sec. 4.4.4): its first 10, 20, 40 collision examples,
    100 copies each, added to the training set; recall and precision in that room."""
    quick, epochs = args.quick, cfg.epochs
    new_room, (occ, gt, grid) = room_map
    config = CollisionConfig(examples=res["examples"], near_miss=near_miss)
    new = drive_room(generate_room(new_room), config, 600, seed=args.seed + 1)
    pos = np.flatnonzero(new["label"] == 1)
    retrain, retrain_precision = {}, {}
    if quick:  # continue the schedule where it ended, from the trained model
        rcfg = dataclasses.replace(cfg, epochs=1, lr=fcn.LEARNING_RATE / 2**epochs, warm_start=True)
    else:
        rcfg = cfg
    res["retrain_mode"] = QUICK["retrain"] if quick else "from scratch, the training recipe"
    for k in (0, 10, 20, 40):
        model = dilated
        if k:
            take = pos[:k]
            poses = np.repeat(new["pose"][take].astype(np.float64), 100, axis=0)
            extra = [(occ, grid, poses, np.ones(100 * len(take), dtype=np.int64))]
            old = _retrain_examples(data, index, 100 * len(take), rng, quick)
            mode = "warm" if quick else "scratch"
            model, _ = train_model(
                "dilated_fcn",
                data,
                old,
                rcfg,
                extra=extra,
                init=dilated if quick else None,
                cache=models / f"retrain_{new_room}_k{k}_{mode}_{tag}.pt",
            )
        sc = scores_pr([fcn.segment(model, occ)], [gt])
        retrain[str(k)] = sc["recall"]
        retrain_precision[str(k)] = sc["precision"]
    res["retrain_recall"] = retrain
    res["retrain_precision"] = retrain_precision
    res["retrain_recall_occupancy"] = scores_pr([occ], [gt])["recall"]
    res["retrain_room"] = new_room
    return retrain


def main(argv: list[str] | None = None, *, write_replay=None) -> dict:
    """The benchmark's command line (``benchmarks/collision_maps.py``): dataset, training,
    evaluation, navigation, plots and results; returns the results dictionary.

    ``write_replay`` writes the rerun replay of the first test room (the caller passes
    :func:`canny_twin.replay.collision.write_collision_replay`: a study imports no replay);
    without it, no replay is written."""
    args = _parser().parse_args(argv)
    torch.set_num_threads(args.threads)
    quick = args.quick
    examples = args.examples or (QUICK["examples"] if quick else 200_000)
    epochs = args.epochs or (QUICK["epochs"] if quick else fcn.EPOCHS)
    near_miss, free_heading = RECIPES[args.recipe]
    data_dir = _data_dir(args, examples, near_miss)
    stem = "collision_maps" + ("" if args.recipe == DEFAULT_RECIPE else f"_{args.recipe}")
    rng = np.random.default_rng(args.seed)
    res: dict = {"quick": quick, "examples": examples, "epochs": epochs, "recipe": args.recipe,
                 "skipped": sorted(args.skip)}  # fmt: skip
    if quick:
        res["quick_budgets"] = {k: list(v) if isinstance(v, tuple) else v for k, v in QUICK.items()}
    wall0 = time.perf_counter()
    data, manifest = _dataset_stage(args, data_dir, examples, near_miss, res)
    cfg = fcn.TrainConfig(epochs=epochs, seed=args.seed, free_heading=free_heading)
    tag = f"{manifest['sha256'][:12]}_s{args.seed}{model_suffix(cfg)}"
    models = data_dir / "models"

    # 2. training (train + val rooms, as the final thesis model)
    train_rooms, val_rooms = split_seeds("train"), split_seeds("val")
    index = data.select(train_rooms + val_rooms)
    dilated, info = train_model(
        "dilated_fcn", data, index, cfg, cache=models / f"dilated_fcn_e{epochs}_{tag}.pt"
    )
    res["train_s"] = info["wall_s"]
    res["train_examples_per_s"] = info["examples_per_s"]
    lenet = None
    if "lenet" not in args.skip:
        lenet, _ = train_model(
            "lenet", data, index, cfg, cache=models / f"lenet_e{epochs}_{tag}.pt"
        )
    methods = [m for m in METHODS if lenet is not None or m not in LENET_METHODS]
    fcn.save_checkpoint(dilated, data_dir / "dilated_fcn.pt")
    print(
        f"trained the dilated FCN in {res['train_s']:.1f} s "
        f"({info['examples_per_s']:.0f} examples/s){' (cached)' if info['cached'] else ''}"
    )

    test_rooms = split_seeds("test")
    maps = split_maps("test")
    preds = _table_4_1(dilated, lenet, methods, test_rooms, maps, res)
    _segmentation_times(dilated, lenet, maps[test_rooms[0]][0], rng, args.threads, res)
    perm = rng.permutation(data.select(train_rooms))  # drawn even when skipped: same later draws
    fig46 = None
    if "fig4_6" not in args.skip:
        res["fig4_6"] = fig46 = _fig4_6(
            data, perm, val_rooms, cfg, quick, models, tag, backend_from_args(_parser(), args)
        )
    new_room = test_rooms[0]
    retrain = _retraining(data, index, dilated, cfg, (new_room, maps[new_room]), near_miss,
                          args, rng, models, tag, res)  # fmt: skip

    # 6. navigation
    pairs = QUICK["nav_pairs"] if quick else 50
    rooms = test_rooms[: QUICK["nav_rooms"] if quick else len(test_rooms)]
    res.update(
        navigation_figures(
            [(seed, *maps[seed][::2]) for seed in rooms], preds["dilated_fcn"], pairs, rng
        )
    )

    # 7. plots, replay, results
    args.out.mkdir(parents=True, exist_ok=True)
    _plots(args.out, stem, maps, test_rooms, preds, fig46, retrain)
    if write_replay is not None:
        args.replay.parent.mkdir(parents=True, exist_ok=True)
        occ, gt, _ = maps[test_rooms[0]]
        write_replay(args.replay, room_seed=test_rooms[0], occupancy=occ, ground_truth=gt,
                     predicted=preds["dilated_fcn"][0], seed=args.seed)  # fmt: skip
        res["replay"] = str(args.replay)
    res["targets"] = _targets(res)
    res["provenance"] = provenance()
    res["wall_s"] = time.perf_counter() - wall0
    write_json(args.out / f"{stem}.json", res)
    _print(res)
    return res


def map_targets(res: dict, key: str = "dilated_fcn") -> dict[str, bool | None]:
    """The learned map's targets from a results dictionary, met or not, for the figures it
    holds: AP >= occupancy AP + 10 points and recall >= 0.8 of method ``key`` on the test rooms;
    where navigated, planned paths on the learned map collide at most half as often as on the
    occupancy map (None when the occupancy map's paths never collide); where timed, a 100 x 100
    map segmented with 8 rotations in <= 0.31 s."""
    met: dict[str, bool | None] = {
        "ap_dilated_ge_occupancy_plus_10": res[f"ap.{key}"] >= res["ap.occupancy"] + 0.10,
        "recall_dilated_ge_0.8": res[f"recall.{key}"] >= 0.8,
    }
    if "nav_collisions_per_100.learned" in res:
        occ_nav = res["nav_collisions_per_100.occupancy"]
        learned = res["nav_collisions_per_100.learned"]
        met["nav_learned_half_the_collisions"] = learned <= 0.5 * occ_nav if occ_nav > 0 else None
    if "segment_100_s" in res:
        met["segment_100_le_0.31_s"] = res["segment_100_s"] <= 0.31
    return {k: None if v is None else bool(v) for k, v in met.items()}


def _targets(res: dict) -> dict[str, bool | None]:
    """The quick or full run's targets: the map's (:func:`map_targets`), retraining and the
    default dataset's generation time."""
    recall = res["retrain_recall"]
    generation = res.get("generation_s_default", res["generation_s_default_estimate"])
    return {
        **map_targets(res),
        "retraining_raises_recall": bool(recall["40"] > recall["0"]),
        "default_generation_le_600_s": bool(generation <= 600.0),
    }


def _print(res: dict) -> None:
    print(f"{'method':14s} {'prec':>7s} {'recall':>7s} {'AP':>7s}   thesis prec/recall/AP")
    for m in (m for m in METHODS if f"ap.{m}" in res):
        t = THESIS[m]
        print(
            f"{m:14s} {100 * res[f'precision.{m}']:7.2f} {100 * res[f'recall.{m}']:7.2f} "
            f"{100 * res[f'ap.{m}']:7.2f}   {t[0]:.2f}/{t[1]:.2f}/{t[2]:.2f}"
        )
    m = "dilated_fcn_mean_fusion"
    print(
        f"{'dilated, mean':14s} {100 * res[f'precision.{m}']:7.2f} {100 * res[f'recall.{m}']:7.2f} "
        f"{100 * res[f'ap.{m}']:7.2f}   (the headings averaged instead of Eq. 4.3's maximum)"
    )
    lenet = res.get("segment_100_s.lenet_patch")
    print(
        f"segment 100x100, 8 rotations: {res['segment_100_s']:.3f} s CPU (thesis 0.3118 s GPU)"
        + ("" if lenet is None else f"; patch-by-patch LeNet {lenet:.1f} s (thesis 181.07 s)")
    )
    f46 = res.get("fig4_6")
    if f46 is not None:
        print(
            "Fig. 4.6 example AP by patch size n "
            + ", ".join(
                f"{n}: {k:.2f}/{u:.2f}"
                for n, k, u in zip(f46["n"], f46["known"], f46["unknown"], strict=True)
            )
            + f" (known/unknown rooms; occupancy {f46['occupancy_known']:.2f}/"
            f"{f46['occupancy_unknown']:.2f}; thesis: above occupancy at every n, unknown rooms "
            "drop beyond n = 40)"
        )
    print(
        f"retraining recall by new examples: {res['retrain_recall']} "
        f"(occupancy {res['retrain_recall_occupancy']:.3f}; thesis Fig. 4.8: rises with examples)"
    )
    print(
        f"navigation collisions per 100 paths: occupancy "
        f"{res['nav_collisions_per_100.occupancy']:.1f}, learned "
        f"{res['nav_collisions_per_100.learned']:.1f} ({res['nav_paths']} paths each)"
    )
    print(f"generation {res['generation_s']:.1f} s, training {res['train_s']:.1f} s")


def _plots(out: Path, prefix: str, maps, test_rooms, preds, fig46, retrain) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 3, figsize=(10, 10))
    for col, seed in enumerate(test_rooms[:3]):
        occ, gt, _ = maps[seed]
        i = test_rooms.index(seed)
        axes[0, col].imshow(occ, origin="lower", cmap="gray_r")
        axes[0, col].set_title(f"room {seed}: occupancy")
        axes[1, col].imshow(np.where(gt < 0, np.nan, gt), origin="lower", cmap="coolwarm")
        axes[1, col].set_title("ground truth")
        axes[2, col].imshow(preds["dilated_fcn"][i], origin="lower", cmap="magma", vmin=0, vmax=1)
        axes[2, col].set_title("dilated FCN")
    for ax in axes.flat:
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(out / f"{prefix}_fig4_5.png", dpi=80)
    plt.close(fig)
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    if fig46 is None:
        ax[0].set_axis_off()
        ax[0].text(0.5, 0.5, "Fig. 4.6 skipped in this run", ha="center")
    else:
        ax[0].plot(fig46["n"], fig46["known"], "o-", label="known env")
        ax[0].plot(fig46["n"], fig46["unknown"], "s-", label="unknown env")
        ax[0].axhline(fig46["occupancy_known"], ls="--", c="gray", label="occupancy, known")
        ax[0].axhline(fig46["occupancy_unknown"], ls=":", c="gray", label="occupancy, unknown")
        ax[0].set_xlabel("receptive field n (cells)")
        ax[0].set_ylabel("AP")
        ax[0].legend()
        ax[0].set_title("Fig. 4.6")
    ks = [int(k) for k in retrain]
    ax[1].plot(ks, [retrain[str(k)] for k in ks], "o-")
    ax[1].set_xlabel("new collision examples")
    ax[1].set_ylabel("recall")
    ax[1].set_title("Fig. 4.8")
    fig.tight_layout()
    fig.savefig(out / f"{prefix}_fig4_6_4_8.png", dpi=80)
    plt.close(fig)
