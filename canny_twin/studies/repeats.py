"""Each chapter's headline figure over training seeds, mean and spread (issue 15 item 4).

    python benchmarks/repeats.py [--seeds 5] [--chapters force collision push] [--backend ray]

Every (chapter, seed) is a shard on the chosen backend (``--backend local|ray``, ``--workers``,
``--address``), trained on one thread wherever it runs. Figures per seed, then mean and sample
standard deviation (``results/repeats.json``):

- ``force``: the TDNN of Sec. 3.4.2 (n = 10, IMU, the full run's epochs) trained with seed s on
  the full Table 3.1 suite of ``--force-data`` (generated with suite seed 0 when missing); e_F on
  the vinyl-motion test set and that over the shipped Kalman filter's (target <= 0.25);
- ``collision``: the dilated FCN at the main job's quick budget (8,000 examples, 3 epochs)
  trained with seed s; its AP on the 9 test rooms against the occupancy map's;
- ``push``: the chapter 5 twin study at the quick size (4 simulated participants, cycles 1 and 2
  with pushes and IRL) with path-sampling seed s; the learned minimum passing distance's mean
  error against the true preferences (target <= 0.1 m) and pushes per run in cycles 1 and 2.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from canny_twin.atomic import write_json
from canny_twin.backends import run_shards
from canny_twin.cli_args import add_backend_arguments, backend_from_args
from canny_twin.provenance import REPO, keep_earlier_sections, provenance

RESULTS = REPO / "results"
CHAPTERS = ("force", "collision", "push")


def _force(job: tuple) -> dict:
    data_dir, seed, kalman_e_f = job
    from canny_twin.learners.force_filters import read_force_set
    from canny_twin.learners.force_metrics import e_force
    from canny_twin.learners.tdnn import TDNNConfig, train_tdnn
    from canny_twin.studies.force_filters import EPOCHS

    sets = {n: read_force_set(Path(data_dir) / f"{n}.h5") for n in
            ("vinyl_motion_train", "vinyl_motion_val", "vinyl_motion_test")}  # fmt: skip
    cfg = TDNNConfig(epochs=EPOCHS, seed=seed, threads=1)  # the full run's TDNN
    filt, _ = train_tdnn(sets["vinyl_motion_train"], sets["vinyl_motion_val"], cfg)  # 1 thread
    test = sets["vinyl_motion_test"]
    w, _ = filt.filter_sequence(test.ft, test.imu, test.episode)
    e_f = e_force(w, test.wrench)
    return {"e_F.nn": e_f, "nn_over_kalman": e_f / kalman_e_f}


def _collision(job: tuple) -> dict:
    data_path, seed, maps = job
    from canny_twin.data.collision_data import load_dataset
    from canny_twin.learners import collision_fcn as fcn
    from canny_twin.scenes.rooms import split_seeds
    from canny_twin.studies import collision_maps as cm

    data = load_dataset(data_path)
    index = data.select(split_seeds("train") + split_seeds("val"))
    cfg = fcn.TrainConfig(epochs=cm.QUICK["epochs"], seed=seed, free_heading="robot")
    model, _ = cm.train_network(("dilated_fcn", data, index, cfg, None, 1))
    preds = [fcn.segment(model, occ) for occ, _ in maps]
    gts = [gt for _, gt in maps]
    fcn_scores = cm.scores_pr(preds, gts)
    occ_scores = cm.scores_pr([occ for occ, _ in maps], gts)
    return {"ap.dilated_fcn": fcn_scores["ap"], "ap.occupancy": occ_scores["ap"],
            "recall.dilated_fcn": fcn_scores["recall"]}  # fmt: skip


def _push(job: tuple) -> dict:
    (seed,) = job
    from canny_twin.scenes import people as people_model
    from canny_twin.studies import social_navigation as sn

    population = people_model.study_population()[:4]
    results = [sn.twin_participant((p, population[0], seed + k, 10, 150))
               for k, p in enumerate(population)]  # fmt: skip
    errors = [r.learned_min_dist - r.participant.preferred_distance_m for r in results]
    return {
        "min_dist_error_m": float(np.mean(np.abs(errors))),
        "pushes.cycle1": float(np.mean([rec.pushes for r in results for rec in r.cycle1])),
        "pushes.cycle2": float(np.mean([rec.pushes for r in results for rec in r.cycle2])),
    }


SHARDS = {"force": _force, "collision": _collision, "push": _push}


def summary(values: list[dict]) -> dict:
    """Per figure: the values in seed order, their mean and sample std (pure)."""
    out = {}
    for key in values[0]:
        xs = np.array([v[key] for v in values], dtype=float)
        out[key] = {
            "values": xs.tolist(),
            "mean": float(xs.mean()),
            "std": float(xs.std(ddof=1)) if len(xs) > 1 else 0.0,
        }
    return out


def _jobs(chapter: str, seeds: list[int], args: argparse.Namespace) -> list[tuple]:
    if chapter == "force":
        from canny_twin.data import force_data
        from canny_twin.learners.force_filters import read_force_set
        from canny_twin.learners.force_metrics import e_force
        from canny_twin.studies.force_filters import shipped_filters

        force_data.generate_suite(args.force_data, seed=0, scale=1.0, backend=args.backend_obj,
                                  progress=False)  # fmt: skip
        test = read_force_set(args.force_data / "vinyl_motion_test.h5")
        w, _ = shipped_filters()["kalman"].filter_sequence(test.ft, test.imu, test.episode)
        kalman = e_force(w, test.wrench)
        return [(str(args.force_data), s, kalman) for s in seeds]
    if chapter == "collision":
        from canny_twin.studies import collision_maps as cm

        path, *_ = cm.dataset(args.collision_data, cm.QUICK["examples"], 0,
                              backend=args.backend_obj)  # fmt: skip
        maps = [(occ, gt) for occ, gt, _ in cm.split_maps("test").values()]
        return [(str(path), s, maps) for s in seeds]
    return [(s,) for s in seeds]


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=5, help="training seeds 0 .. N-1 (>= 2)")
    parser.add_argument("--chapters", nargs="+", choices=CHAPTERS, default=list(CHAPTERS))
    parser.add_argument("--force-data", type=Path, default=REPO / "data" / "force" / "seed0_scale1")
    parser.add_argument("--collision-data", type=Path,
                        default=REPO / "runs" / "collision_data" / "quick")  # fmt: skip
    parser.add_argument("--out", type=Path, default=RESULTS)
    add_backend_arguments(parser)
    args = parser.parse_args(argv)
    if args.seeds < 2:
        parser.error("argument --seeds: at least 2 (a spread needs two)")
    args.backend_obj = backend_from_args(parser, args)
    seeds = list(range(args.seeds))
    res: dict = {"seeds": seeds, "backend": args.backend_obj.describe()}
    for chapter in args.chapters:
        start = time.perf_counter()
        jobs = _jobs(chapter, seeds, args)
        got = dict(run_shards(SHARDS[chapter], jobs, args.backend_obj, fresh=True))
        res[chapter] = summary([got[i] for i in range(len(seeds))])
        res[chapter]["wall_s"] = time.perf_counter() - start
        for key, v in res[chapter].items():
            if isinstance(v, dict):
                print(f"{chapter} {key}: {v['mean']:.4g} +- {v['std']:.2g} over {len(seeds)} seeds")
        res[chapter]["provenance"] = provenance()
    res["provenance"] = provenance()
    args.out.mkdir(parents=True, exist_ok=True)
    target = args.out / "repeats.json"
    if set(args.chapters) != set(CHAPTERS) and target.exists():
        # a run of some chapters keeps the others' last figures (same seeds), each with the
        # provenance of the run that made it
        previous = json.loads(target.read_text())
        if previous.get("seeds") == seeds:
            kept = keep_earlier_sections(res, previous, CHAPTERS, args.chapters)
            res["chapters_kept_from_earlier_runs"] = kept
    write_json(target, res)
    print(f"wrote {target}")
    return res
