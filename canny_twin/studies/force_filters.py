"""Benchmark of thesis Sec. 3.5: the force filters on the CannyForce suite (Tables 3.2, 3.3,
Fig. 3.8-3.10).

Pipeline: generate the suite of Table 3.1 (``canny_twin.data.force_data.generate_suite``), then on
``vinyl_motion_train`` (validation set for model selection):

* lowpass: order and cut-offs by grid search, delay compensated (Sec. 3.5.2);
* Kalman: mount parameters identified from released pushes recorded in the twin (RK4 fit),
  noise deviations fit on (part of) the training set (Sec. 3.4.1);
* NN: the TDNN with n = 10 and the IMU (Sec. 3.4.2), plus the memory sweep of Fig. 3.8 with
  and without the IMU;

evaluate every method on every test set, write ``results/force_filters.json`` and the plots
``results/force_filters_fig3_8.png``, ``..._fig3_9.png``, ``..._fig3_10.png``,
``..._table3_3.png``, and print the thesis' numbers beside ours.

Delay: the lowpass output is compared at k + M/2 with the truth at k (Sec. 3.5.2); the other
filters are scored as they run.

Usage: ``python benchmarks/force_filters.py [--quick] [--seed 0] [--scale 1.0]``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from canny_twin.atomic import write_json
from canny_twin.backends import Backend, run_shards
from canny_twin.data import force_data
from canny_twin.learners.force_filters import (
    FORCE_SETS,
    ForceSet,
    Unfiltered,
    advance,
    read_force_set,
)
from canny_twin.learners.force_metrics import (
    common_impact_frames,
    e_angle,
    e_force,
    e_impact,
    invalid_impact_pct,
)
from canny_twin.learners.kalman import fit_noise, identify_mount, record_step_responses
from canny_twin.learners.lowpass import grid_search_lowpass
from canny_twin.learners.tdnn import TDNNConfig, export_runtime, save_checkpoint, train_tdnn
from canny_twin.provenance import REPO, provenance
from canny_twin.robot import constants as C

METHODS = ("unfiltered", "lowpass", "kalman", "nn")
#: TDNN epochs of the full run and of the quick one.
EPOCHS, QUICK_EPOCHS = 15, 10
HANDS_WEIGHT = 0.3
"""Weight of a hand-press frame against a suite frame in the TDNN's loss and validation error
(``--hands``). Measured with ``--hands-weight`` and ``whole_body.py --sections push
--tdnn-runtime`` (15 epochs each): the hands' test error barely moves with it (3.76 N at 0.1,
3.74 at 0.3, 3.87 at 1; the stick-only network: 6.0 N), the stick's vinyl-motion error grows
with it (1.27, 1.46, 1.91 N; stick-only 1.11), and push following on the estimate needs more
than a little of the hands (at 0.1: 15 % of the passes tip; at 0.3 and 1 none or 4 %, the
learned distance error 0.13 and 0.11 m, within the runs' spread)."""
GENERATION_TARGET_S = 60.0  # s, the whole default suite on the 2-core machine
TRAINING_TARGET_S = 300.0  # s, TDNN training on the default set on the CPU
FLOORS = {  # floor key -> test set
    "vinyl": "vinyl_motion_test",
    "stone": "stone_motion_test",
    "carpet": "carpet_motion_test",
    "vinyl_rest": "vinyl_rest_test",
}
# Thesis Table 3.3 (e_||F|| in N) and Table 3.2 (invalid impact points in %).
THESIS_E_F = {
    "unfiltered": {"vinyl": 21.24, "stone": 30.04, "carpet": 20.00},
    "lowpass": {"vinyl": 12.52, "stone": 15.93, "carpet": 8.29},
    "kalman": {"vinyl": 8.02, "stone": 10.12, "carpet": 7.02},
    "nn": {"vinyl": 2.06, "stone": 2.74, "carpet": 2.66},
}
THESIS_INVALID = {
    "unfiltered": {"rest": 8.74, "motion": 21.87},
    "lowpass": {"rest": 9.21, "motion": 11.91},
    "kalman": {"rest": 9.05, "motion": 13.22},
    "nn": {"rest": 3.42, "motion": 3.02},
}


@dataclass
class Args:
    """Command line of the force filter benchmark."""

    quick: bool = False
    """Small suite (scale 0.15), fewer epochs and memories: a few minutes."""
    seed: int = 0
    """Seed of the data suite, the identification and the training."""
    scale: float | None = None
    """Suite size relative to Table 3.1 (default 1.0, quick 0.15)."""
    data_dir: Path = Path("data/force")
    """Where the suite is generated (reused when complete)."""
    results_dir: Path = Path("results")
    """Where the JSON, the plots and the checkpoint go."""
    workers: int = 2
    """Processes for dataset generation and the Fig. 3.8 sweep (CPUs of a local Ray instance)."""
    backend: Literal["local", "ray"] = "local"
    """Where the generation's and the sweep's shards run: ``local`` or ``ray``."""
    address: str | None = None
    """A running Ray cluster (``auto`` or host:port) for ``--backend ray``."""
    epochs: int | None = None
    """TDNN epochs over the mirror-augmented training set (default 15, quick 10)."""
    sweep_epochs: int | None = None
    """TDNN epochs per memory of Fig. 3.8 (default 10, quick 6)."""
    memories: tuple[int, ...] | None = None
    """Memories n of Fig. 3.8 (default 0, 2, 5, 10, 15, 20; quick 0, 5, 10, 20)."""
    noise_fit_frames: int = 15_000
    """Training frames the Kalman noise fit runs on (whole episodes from the start)."""
    fig: bool = True
    """Write the PNG plots."""
    replay: Path | None = Path("runs/force_filters/force.rrd")
    """Where the rerun replay of a vinyl-motion episode with all filters goes (None: none)."""
    replay_seconds: float = 30.0
    """Length of the replayed episode, s."""
    ship: bool = False
    """Publish the trained TDNN, Kalman and lowpass to ``models/`` (with manifests)."""
    ship_sweep: bool = False
    """Publish the Fig. 3.8 sweep's networks to ``models/`` (``force_tdnn_sweep_n<n>_<imu|
    noimu>``, with manifests): the main job evaluates them on fresh test data."""
    residual: bool = False
    """Train the TDNN on the wrench minus the reading (``TDNNConfig.residual``, not in the
    thesis) and write ``force_filters_residual.json`` (Table 3.3 and the network's reading of
    steady presses) and its runtime to ``runs/force_filters/tdnn_residual.npz`` (for
    ``whole_body.py --sections push --tdnn-runtime``); no sweep, plots, replay or shipping (a
    comparison, not the chapter's run)."""
    hands: bool = False
    """Train the TDNN on the hallway's hand presses too (:mod:`canny_twin.data.hand_presses`,
    generated into ``<data-dir>/hands_seed<seed>`` unless complete), beside the stick's suite
    (each hand frame weighted ``--hands-weight``), and report every filter's e_F on the hands'
    test set: ``force_filters_hands.json`` (with ``--residual``:
    ``force_filters_residual_hands.json``) and its runtime to ``runs/force_filters/tdnn_hands
    .npz``; no sweep, plots or replay. With ``--ship`` it becomes the environments' contact
    perception (``models/force_tdnn_hands`` and its runtime); the chapter's own ``force_tdnn``
    stays the stick-only network of Table 3.3."""
    hands_weight: float = HANDS_WEIGHT
    """With ``--hands``: weight of a hand-press frame against a suite frame in the TDNN's loss
    and its validation error (:data:`HANDS_WEIGHT`)."""
    finetune: bool = False
    """With ``--hands``: start from the shipped TDNN (its weights, input normalization and
    target units) at a tenth of the learning rate instead of from scratch, so the stick's
    chapter keeps what it learned (``_finetune`` in the file names)."""
    export_runtime: bool = False
    """Only derive the environments' contact perception runtime
    (``models/force_tdnn_hands_runtime.npz``, :mod:`canny_twin.robot.perception`) from the
    shipped ``force_tdnn_hands`` checkpoint (:data:`PERCEPTION`), and exit."""

    def backend_spec(self) -> Backend:
        """The :class:`~canny_twin.backends.Backend` of ``backend``, ``workers``, ``address``."""
        return Backend(self.backend, self.workers, self.address)

    def resolved(self) -> Args:
        """Defaults that depend on ``quick`` filled in."""
        q = self.quick
        return Args(
            quick=q,
            seed=self.seed,
            scale=self.scale if self.scale is not None else (0.15 if q else 1.0),
            data_dir=self.data_dir,
            results_dir=self.results_dir,
            workers=self.workers,
            backend=self.backend,
            address=self.address,
            epochs=self.epochs if self.epochs is not None else (QUICK_EPOCHS if q else EPOCHS),
            sweep_epochs=self.sweep_epochs if self.sweep_epochs is not None else (6 if q else 10),
            memories=self.memories
            if self.memories is not None
            else ((0, 5, 10, 20) if q else (0, 2, 5, 10, 15, 20)),
            noise_fit_frames=self.noise_fit_frames // (3 if q else 1),
            fig=self.fig,
            replay=self.replay,
            replay_seconds=self.replay_seconds,
            ship=self.ship,
            residual=self.residual,
            hands=self.hands,
            hands_weight=self.hands_weight,
            finetune=self.finetune,
            ship_sweep=self.ship_sweep,
            export_runtime=self.export_runtime,
        )


# --- Data ---------------------------------------------------------------------------------------


def generate(args: Args) -> tuple[Path, float | None, str]:
    """The suite in ``args.data_dir`` (generated unless complete); the seconds it took (None
    where every set was complete already: a reused suite times nothing) and generator name."""
    out = Path(args.data_dir) / f"seed{args.seed}_scale{args.scale:g}"
    t0 = time.perf_counter()
    sets = force_data.generate_suite(
        out, seed=args.seed, scale=args.scale, workers=args.workers, backend=args.backend_spec()
    )
    source = "canny_twin.data.force_data"
    reused = all(m.get("skipped") for m in sets.values())
    return out, None if reused else time.perf_counter() - t0, source


def _generation_text(seconds: float | None) -> str:
    return "reused, not generated" if seconds is None else f"{seconds:.1f} s"


# --- Evaluation ---------------------------------------------------------------------------------


def evaluate(preds: dict[str, np.ndarray], data: ForceSet) -> dict[str, float]:
    """e_F per method, and e_r / e_angle on the frames common to all methods."""
    out = {}
    for name, pred in preds.items():
        out[f"e_F.{name}"] = e_force(pred, data.wrench)
        out[f"invalid.{name}"] = invalid_impact_pct(pred)
    mask, points = common_impact_frames(preds, data.contact, data.impact_point)
    for name, pred in preds.items():
        out[f"e_r.{name}"] = e_impact(points[name], data.impact_point, mask)
        out[f"e_angle.{name}"] = e_angle(pred, data.wrench, mask)
    contact = data.contact & np.all(np.isfinite(data.impact_point), axis=1)
    out["evaluated_pct"] = float(100.0 * mask.sum() / max(1, contact.sum()))
    return out


def _predict(filters: dict, data: ForceSet) -> dict[str, np.ndarray]:
    preds = {}
    for name, filt in filters.items():
        w, _ = filt.filter_sequence(data.ft, data.imu, data.episode)
        preds[name] = advance(w, filt.delay, data.episode)
    return preds


def _time_update(filt, data: ForceSet, n: int = 3000, repeats: int = 5) -> float:
    """Microseconds per streaming ``update``: the median over ``repeats`` runs of the mean over
    n samples (after a warm-up), so one run slowed by other work on the machine does not set
    the figure."""
    filt.reset()
    for k in range(200):
        filt.update(data.ft[k], data.imu[k])
    ft, imu = data.ft[:n], data.imu[:n]
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for k in range(len(ft)):
            filt.update(ft[k], imu[k])
        runs.append((time.perf_counter() - t0) / len(ft) * 1e6)
    filt.reset()
    return float(np.median(runs))


# --- The stage ------------------------------------------------------------------------------------


def _fit_lowpass(train: ForceSet, res: dict):
    """The lowpass filter's grid search (Sec. 3.5.2) on the training set."""
    t0 = time.perf_counter()
    search = grid_search_lowpass(train.ft, train.wrench, train.episode)
    res["lowpass"] = {"order": search.order, "cutoffs_hz": list(search.cutoffs_hz),
                      "fit_s": time.perf_counter() - t0}  # fmt: skip
    print(f"lowpass: M={search.order}, cut-offs {search.cutoffs_hz} Hz")
    return search.build()


def _fit_kalman(args: Args, train: ForceSet, res: dict):
    """The Kalman filter (Sec. 3.4.1): the mount identified from the twin's step responses, the
    noise fitted on the training set, with and without the IMU."""
    from canny_twin.robot.twin import CannyTwin

    t0 = time.perf_counter()
    responses, mass, lever = record_step_responses(lambda: CannyTwin(floor="vinyl", seed=args.seed))
    model, rms = identify_mount(
        responses, mass=mass, radius=C.SHELL_CYLINDER_RADIUS, length=C.SHELL_LENGTH,
        imu_to_sensor=lever, seed=args.seed, starts=12,
    )  # fmt: skip
    fit_set = train.first_episodes(args.noise_fit_frames)
    evals = 250 if args.quick else 500
    kalman, l1 = fit_noise(model, fit_set.ft, fit_set.imu, fit_set.wrench, fit_set.episode,
                           max_evals=evals)  # fmt: skip
    kalman_noimu, l1_noimu = fit_noise(model, fit_set.ft, fit_set.imu, fit_set.wrench,
                                       fit_set.episode, use_imu=False, max_evals=evals)  # fmt: skip
    res["kalman"] = {
        "model": model.to_dict(), "fit_rms": rms, "natural_hz": model.natural_hz().tolist(),
        "sigma_m": kalman.sigma_m.tolist(), "sigma_w": kalman.sigma_w.tolist(),
        "train_l1": l1, "train_l1_noimu": l1_noimu, "fit_s": time.perf_counter() - t0,
        "design": _design_mount(),
    }  # fmt: skip
    print(f"kalman: d={model.d:.3f} m, modes {np.round(model.natural_hz(), 1)} Hz, "
          f"fit rms {rms:.3f}; L1 {l1:.2f} (IMU) / {l1_noimu:.2f} (no IMU)")  # fmt: skip
    return kalman, kalman_noimu


def _stem(args: Args) -> str:
    """The name the run's results and checkpoint start with (``--residual``, ``--hands``: a
    comparison's)."""
    suffix = "_residual" * args.residual + "_hands" * args.hands + "_finetune" * args.finetune
    if args.hands and args.hands_weight != HANDS_WEIGHT:  # a weight study's run beside the default
        suffix += f"_w{args.hands_weight:g}"
    return "force_filters" + suffix


def _comparison(args: Args) -> bool:
    """A run beside the chapter's (``--residual``, ``--hands``): no sweep, plots or replay; only
    ``--hands`` alone ships (the contact perception)."""
    return args.residual or args.hands


def comparison_runtime(args: Args) -> Path:
    """Where a comparison writes its network's runtime (for ``whole_body.py --tdnn-runtime``)."""
    return REPO / "runs" / "force_filters" / f"tdnn{_stem(args).removeprefix('force_filters')}.npz"


def _train_nn(args: Args, train: ForceSet, val: ForceSet, res: dict,
              weights: tuple[np.ndarray, np.ndarray] | None = None):  # fmt: skip
    """The TDNN (Sec. 3.4.2), its training time and update time; its checkpoint in results.
    ``weights``: per-frame weights of ``train`` and ``val`` (None: all 1)."""
    config = TDNNConfig(epochs=args.epochs, seed=args.seed, residual=args.residual)
    init = None
    if args.finetune:  # the shipped network, in its own form, at a tenth of the rate
        init = shipped_tdnn()
        config = dataclasses.replace(config, residual=init.config.residual, lr=config.lr / 10)
    weight, val_weight = weights or (None, None)
    nn_filter, info = train_tdnn(train, val, config, init=init, weight=weight,
                                 val_weight=val_weight)  # fmt: skip
    res["tdnn_train_s"] = info.train_s
    res["tdnn_train_s_per_epoch"] = info.train_s / max(1, config.epochs)
    res["tdnn_best_epoch"] = info.best_epoch
    res["tdnn_update_us"] = _time_update(nn_filter, train)
    args.results_dir.mkdir(parents=True, exist_ok=True)
    save_checkpoint(nn_filter, args.results_dir / f"{_stem(args)}_tdnn.pt", train_s=info.train_s)
    if _comparison(args):  # its runtime, for whole_body.py --sections push --tdnn-runtime
        runtime = export_runtime(nn_filter, comparison_runtime(args))
        res["runtime"] = str(runtime.relative_to(REPO) if runtime.is_relative_to(REPO) else runtime)
    print(f"tdnn: {info.train_s:.1f} s training, best epoch {info.best_epoch}, "
          f"update {res['tdnn_update_us']:.1f} us")  # fmt: skip
    return nn_filter


def _hand_sets(args: Args, data_dir: Path, res: dict) -> dict[str, ForceSet]:
    """The hand-press sets (generated unless complete) in ``<data-dir>/hands_seed<seed>``."""
    from canny_twin.data import hand_presses

    folder = Path(args.data_dir) / f"hands_seed{args.seed}"
    out, t0 = {}, time.perf_counter()
    for name in hand_presses.SETS:
        path = folder / f"{name}.h5"
        if not hand_presses.is_complete(path, name, args.seed):
            hand_presses.generate(folder, name, seed=args.seed, backend=args.backend_spec())
        out[name] = read_force_set(path)
    res["hands"] = {
        "dir": str(folder),
        "frames": {k: len(v) for k, v in out.items()},
        "contact_frames": {k: int(v.contact.sum()) for k, v in out.items()},
    }
    # beside the record of the data, not in it: a shipped model's manifest keeps that record
    res["hands_s"] = time.perf_counter() - t0
    print(f"hand presses in {folder}: {res['hands']['frames']} frames")
    return out


def _evaluate_floors(filters: dict, kalman_noimu, sets: dict, res: dict) -> dict:
    """Table 3.2's errors of every filter on each floor's test set; the predictions by floor."""
    preds_by_floor = {}
    for floor, set_name in FLOORS.items():
        data = sets[set_name]
        preds = _predict(filters, data)
        preds_by_floor[floor] = preds
        ev = evaluate(preds, data)
        for m in METHODS:
            res[f"e_F.{m}.{floor}"] = ev[f"e_F.{m}"]
            res[f"e_r.{m}.{floor}"] = ev[f"e_r.{m}"]
            res[f"e_angle.{m}.{floor}"] = ev[f"e_angle.{m}"]
            if floor in ("vinyl", "vinyl_rest"):
                key = "rest" if floor == "vinyl_rest" else "motion"
                res[f"invalid_impact_pct.{m}.{key}"] = ev[f"invalid.{m}"]
        res[f"evaluated_pct.{floor}"] = ev["evaluated_pct"]
        w, _ = kalman_noimu.filter_sequence(data.ft, data.imu, data.episode)
        res[f"e_F.kalman_noimu.{floor}"] = e_force(w, data.wrench)
    return preds_by_floor


def sweep_network(job: tuple) -> float | tuple[float, bytes]:
    """One network of Fig. 3.8 (a shard of the sweep): the TDNN of memory ``n`` with or without
    the IMU trained on the suite in ``data_dir`` and its e_F on the vinyl test set. The job:
    ``(data_dir, n, use_imu, epochs, seed, threads)``, and ``True`` after it to get the
    checkpoint's bytes back too (shards may run on other nodes: the bytes travel, not a path)."""
    import tempfile

    data_dir, n, use_imu, epochs, seed, threads, *keep = job
    sets = {name: read_force_set(Path(data_dir) / f"{name}.h5") for name in SWEEP_SETS}
    cfg = TDNNConfig(memory=n, use_imu=use_imu, epochs=epochs, seed=seed, threads=threads)
    f, _ = train_tdnn(sets["vinyl_motion_train"], sets["vinyl_motion_val"], cfg)
    test = sets["vinyl_motion_test"]
    w, _ = f.filter_sequence(test.ft, test.imu, test.episode)
    value = e_force(w, test.wrench)
    if not (keep and keep[0]):
        return value
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "sweep.pt"
        save_checkpoint(f, path)
        return value, path.read_bytes()


def sweep_name(n: int, use_imu: bool) -> str:
    """The shipped name of Fig. 3.8's network of memory ``n`` with or without the IMU."""
    return f"force_tdnn_sweep_n{n}_{'imu' if use_imu else 'noimu'}"


SWEEP_SHIP_COMMAND = (
    "python benchmarks/force_filters.py --memories 0 5 10 20 --sweep-epochs 8 --ship-sweep"
)


SWEEP_SETS = ("vinyl_motion_train", "vinyl_motion_val", "vinyl_motion_test")


def _memory_sweep(args: Args, data_dir: Path) -> dict:
    """Fig. 3.8: the TDNN's e_F on the vinyl test set against its memory, with and without IMU;
    each network a shard on ``args.backend``, trained on one thread wherever it runs, so every
    backend and worker count gives the same figures."""
    backend = args.backend_spec()
    jobs = [
        (str(data_dir), n, use_imu, args.sweep_epochs, args.seed, 1, args.ship_sweep)
        for n in args.memories
        for use_imu in (True, False)
    ]
    e_f, checkpoints = {}, {}
    for i, value in run_shards(sweep_network, jobs, backend, fresh=True):
        if args.ship_sweep:
            value, checkpoints[i] = value
        e_f[i] = value
        _, n, use_imu, *_ = jobs[i]
        print(f"fig 3.8: n={n} {'with' if use_imu else 'without'} IMU: e_F {value:.2f} N")
    out = {
        "memory": list(args.memories),
        "imu": [e_f[i] for i, job in enumerate(jobs) if job[2]],
        "no_imu": [e_f[i] for i, job in enumerate(jobs) if not job[2]],
        "epochs": args.sweep_epochs,
    }
    if args.ship_sweep:
        _ship_sweep(jobs, e_f, checkpoints, data_dir, args)
    return out


def _ship_sweep(jobs: list, e_f: dict, checkpoints: dict, data_dir: Path, args: Args) -> None:
    """Publish each sweep network to ``models/`` with its figure (its e_F on the vinyl test)."""
    import tempfile

    from canny_twin.data import shipped

    manifest = json.loads((Path(data_dir) / "vinyl_motion_train.json").read_text())
    data = {"path": f"{data_dir}/vinyl_motion_train.h5", "sha256": manifest.get("sha256"),
            "seed": args.seed, "scale": args.scale}  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        for i, (_, n, use_imu, epochs, *_) in enumerate(jobs):
            path = Path(tmp) / f"{sweep_name(n, use_imu)}.pt"
            path.write_bytes(checkpoints[i])
            shipped.publish(
                sweep_name(n, use_imu), path, kind="tdnn", command=SWEEP_SHIP_COMMAND,
                data=data, figures={"e_F.vinyl": e_f[i], "memory": n, "use_imu": use_imu,
                                    "epochs": epochs},
                description=f"Fig. 3.8's TDNN, n = {n} {'with' if use_imu else 'without'} the "
                f"IMU, {epochs} epochs",
            )  # fmt: skip
            print(f"shipped {sweep_name(n, use_imu)}")


def run(args: Args, write_replay=None) -> dict:
    """Everything: data, fitting, evaluation, plots; returns the results dictionary.

    ``write_replay`` writes the rerun replay of ``args.replay`` (the caller passes
    :func:`canny_twin.replay.force.write_force_replay`: a study imports no replay); without it,
    no replay is written."""
    args = args.resolved()
    if args.export_runtime:
        return {"runtime_manifest": str(ship_runtime())}
    if args.finetune and not args.hands:
        raise ValueError("--finetune goes with --hands (it fine-tunes on the hands' sets)")
    if ((args.residual or args.finetune) and args.ship) or (_comparison(args) and args.ship_sweep):
        raise ValueError("--residual and --finetune are comparisons and --hands trains no sweep: "
                         "they ship nothing (drop --ship/--ship-sweep)")  # fmt: skip
    if not (math.isfinite(args.hands_weight) and args.hands_weight > 0):
        raise ValueError(f"--hands-weight must be a positive number, not {args.hands_weight}")
    res: dict = {"quick": args.quick, "seed": args.seed, "scale": args.scale}
    data_dir, res["generation_s"], res["data_source"] = generate(args)
    print(f"suite in {data_dir} ({res['data_source']}): {_generation_text(res['generation_s'])}")
    sets = {name: read_force_set(data_dir / f"{name}.h5") for name in FORCE_SETS}
    train, val = sets["vinyl_motion_train"], sets["vinyl_motion_val"]
    res["frames"] = {name: len(s) for name, s in sets.items()}
    lowpass = _fit_lowpass(train, res)
    kalman, kalman_noimu = _fit_kalman(args, train, res)
    hands = _hand_sets(args, data_dir, res) if args.hands else None
    if hands is not None:  # the TDNN learns from both; the lowpass and Kalman fits stay the stick's
        joined = (train.concat(hands["hands_train"]), val.concat(hands["hands_val"]))
        weights = tuple(
            np.r_[np.ones(len(own)), np.full(len(h), args.hands_weight)]
            for own, h in ((train, hands["hands_train"]), (val, hands["hands_val"]))
        )
        res["hands"]["weight"] = args.hands_weight
        nn_filter = _train_nn(args, *joined, res, weights=weights)  # fmt: skip
    else:
        nn_filter = _train_nn(args, train, val, res)
    filters = {"unfiltered": Unfiltered(), "lowpass": lowpass, "kalman": kalman, "nn": nn_filter}
    res["kalman_update_us"] = _time_update(kalman, train)
    preds_by_floor = _evaluate_floors(filters, kalman_noimu, sets, res)
    if hands is not None:  # every filter, and the shipped TDNN, on the hands' test set
        test = hands["hands_test"]
        others = {"nn_shipped": shipped_tdnn()}
        for name, pred in _predict({**filters, **others}, test).items():
            res[f"e_F.{name}.hands"] = e_force(pred, test.wrench)
    from canny_twin.studies.whole_body import steady_press_reading

    res["residual"] = args.residual
    # what the network makes of a press held still (issue 17's hands; the reading's own 1.0)
    res["steady_press"] = steady_press_reading(nn_filter.runtime)
    if not _comparison(args):
        res["fig3_8"] = _memory_sweep(args, data_dir)
    res["targets"] = targets(res)
    if args.replay is not None and write_replay is not None and not _comparison(args):
        # a fresh episode (seed not in the suite); resets the filters
        args.replay.parent.mkdir(parents=True, exist_ok=True)
        summary = write_replay(
            args.replay, filters, floor="vinyl", seed=10_000 + args.seed,
            seconds=args.replay_seconds,
        )  # fmt: skip
        res["replay"] = str(summary.path)
        res["replay_mean_force_error"] = summary.mean_force_error
        print(f"replay: {summary.path} ({summary.frames} frames, {summary.contact_frames} "
              f"with contact)")  # fmt: skip
    res["provenance"] = provenance()
    res["data_dir"] = str(data_dir)
    _write_json(args.results_dir / f"{_stem(args)}.json", res)
    if args.ship and args.hands:
        ship_perception(res, args.results_dir / f"{_stem(args)}_tdnn.pt", args)
    elif args.ship:
        ship(res, args.results_dir / "force_filters_tdnn.pt", args)
    if args.fig and not _comparison(args):
        _plots(args.results_dir, res, sets, preds_by_floor, filters)
    _print_table(res)
    return res


def targets(res: dict) -> dict[str, bool]:
    """The chapter's targets, met or not, from a results dictionary of :func:`run` or
    :func:`evaluate_shipped` (the training-time target only where the run trained)."""
    met = {
        "nn_le_0.25_kalman": res["e_F.nn.vinyl"] <= 0.25 * res["e_F.kalman.vinyl"],
        "nn_le_0.12_unfiltered": res["e_F.nn.vinyl"] <= 0.12 * res["e_F.unfiltered.vinyl"],
        "nn_stone_le_1.5_vinyl": res["e_F.nn.stone"] <= 1.5 * res["e_F.nn.vinyl"],
        "nn_carpet_le_1.5_vinyl": res["e_F.nn.carpet"] <= 1.5 * res["e_F.nn.vinyl"],
        "nn_invalid_motion_le_5pct": res["invalid_impact_pct.nn.motion"] <= 5.0,
        "tdnn_update_le_30us": res["tdnn_update_us"] <= 30.0,
    }
    if res.get("generation_s") is not None:  # only where the run generated the suite
        met["suite_generation_le_60_s"] = res["generation_s"] <= GENERATION_TARGET_S
    if "tdnn_train_s" in res:
        met["tdnn_training_le_5_min"] = res["tdnn_train_s"] <= TRAINING_TARGET_S
    sweep = res.get("fig3_8")
    if sweep:  # Sec. 3.5.2 on Fig. 3.8: every network beats the Kalman filter, even n = 0, and
        # the networks without the IMU do slightly worse
        nets = sweep["imu"] + sweep["no_imu"]
        met["fig3_8_every_nn_beats_kalman"] = max(nets) < res["e_F.kalman.vinyl"]
        met["fig3_8_imu_helps_at_every_memory"] = all(
            a <= b for a, b in zip(sweep["imu"], sweep["no_imu"], strict=True)
        )
    return {k: bool(v) for k, v in met.items()}


def evaluate_shipped_sweep(test: ForceSet, root: Path | None = None) -> dict | None:
    """Fig. 3.8 from the shipped sweep networks (``--ship-sweep``) on the vinyl-motion test set
    ``test``: e_F per memory with and without the IMU, as :func:`_memory_sweep` reports it;
    None where none is shipped. Each checkpoint is verified against its manifest first."""
    from canny_twin.data import shipped
    from canny_twin.learners.tdnn import load_checkpoint
    from canny_twin.model_store import MODELS_DIR

    root = MODELS_DIR if root is None else Path(root)
    found = {}
    for name in shipped.names(root):
        if name.startswith("force_tdnn_sweep_"):
            fig = shipped.manifest(name, root)["figures"]
            found[(int(fig["memory"]), bool(fig["use_imu"]))] = name
    memories = sorted({n for n, _ in found})
    if not memories or any((n, imu) not in found for n in memories for imu in (True, False)):
        return None
    out: dict = {"memory": memories, "imu": [], "no_imu": []}
    for n in memories:
        for use_imu in (True, False):
            net = load_checkpoint(shipped.verified_file(found[(n, use_imu)], root))
            w, _ = net.filter_sequence(test.ft, test.imu, test.episode)
            out["imu" if use_imu else "no_imu"].append(e_force(w, test.wrench))
    return out


# --- Shipped models (models/force_*.pt|json, canny_twin.data.shipped) -----------------------------

SHIPPED = {"nn": "force_tdnn", "kalman": "force_kalman", "lowpass": "force_lowpass"}
"""Filter -> name of its shipped model, trained by the full run (``--ship`` publishes them)."""
SHIP_COMMAND = "python benchmarks/force_filters.py --memories 0 5 10 20 --sweep-epochs 8 --ship"
PERCEPTION = "force_tdnn_hands"
"""The shipped TDNN the environments perceive contact with (its runtime:
:data:`canny_twin.robot.perception.SHIPPED_RUNTIME`): trained on the suite and the hallway's
hand presses (``--hands --ship``), as a stick-only network reads a hand on a base that tilts
under it low, and lower the more it tilts (``whole_body.py --sections reaction_push``)."""
PERCEPTION_SHIP_COMMAND = "python benchmarks/force_filters.py --hands --ship"


def shipped_tdnn(name: str = SHIPPED["nn"]):
    """A shipped TDNN from ``models/`` (default: the full run's, chapter 3's) after its checksum
    is verified (``weights_only``)."""
    from canny_twin.data import shipped
    from canny_twin.learners.tdnn import load_checkpoint

    return load_checkpoint(shipped.verified_file(name))


def perception_tdnn():
    """The environments' shipped TDNN (:data:`PERCEPTION`) as a torch filter, checksum verified:
    what the shipped runtime was folded from."""
    return shipped_tdnn(PERCEPTION)


def shipped_filters() -> dict:
    """The full run's TDNN, Kalman filter and lowpass, from ``models/`` after their checksums
    are verified (ShippedModelError otherwise); the TDNN loads with ``weights_only=True``."""
    from canny_twin.data import shipped
    from canny_twin.learners.kalman import KalmanForceFilter, MountModel
    from canny_twin.learners.lowpass import FIRLowpass

    k = shipped.load_json_model(SHIPPED["kalman"])
    mount = {key: tuple(v) if isinstance(v, list) else v for key, v in k["model"].items()}
    lp = shipped.load_json_model(SHIPPED["lowpass"])
    return {
        "lowpass": FIRLowpass.from_cutoffs(lp["order"], np.array(lp["cutoffs_hz"])),
        "kalman": KalmanForceFilter(MountModel(**mount), k["sigma_m"], k["sigma_w"]),
        "nn": shipped_tdnn(),
    }


def evaluate_shipped(args: Args, log=print) -> dict:
    """The shipped filters on a freshly generated suite with the full run's seed and size
    (``args.scale``, default 1.0): Table 3.3's e_F, the invalid impact points, the update time
    and the generation time; writes ``force_filters_shipped.json`` to ``args.results_dir``."""
    from canny_twin.data import shipped

    args = Args(**{**vars(args), "quick": False}).resolved()
    res: dict = {"seed": args.seed, "scale": args.scale, "models": dict(SHIPPED)}
    data_dir, res["generation_s"], _ = generate(args)
    log(f"suite (scale {args.scale:g}, seed {args.seed}): {_generation_text(res['generation_s'])}")
    filters = {"unfiltered": Unfiltered(), **shipped_filters()}
    trained = shipped.manifest(SHIPPED["nn"])["figures"]
    if "tdnn_train_s" in trained:  # the training time of the run that made the shipped TDNN
        res["tdnn_train_s"] = trained["tdnn_train_s"]
    for floor, set_name in FLOORS.items():
        data = read_force_set(data_dir / f"{set_name}.h5")
        ev = evaluate(_predict(filters, data), data)
        for m in METHODS:
            res[f"e_F.{m}.{floor}"] = ev[f"e_F.{m}"]
            if floor in ("vinyl", "vinyl_rest"):
                key = "rest" if floor == "vinyl_rest" else "motion"
                res[f"invalid_impact_pct.{m}.{key}"] = ev[f"invalid.{m}"]
        log(f"{set_name}: e_F nn {ev['e_F.nn']:.2f} N, kalman {ev['e_F.kalman']:.2f} N")
    res["tdnn_update_us"] = _time_update(filters["nn"], data)
    sweep = evaluate_shipped_sweep(read_force_set(data_dir / f"{FLOORS['vinyl']}.h5"))
    if sweep is not None:
        res["fig3_8"] = sweep
        imu, no_imu = ([round(v, 2) for v in sweep[k]] for k in ("imu", "no_imu"))
        log(f"fig 3.8 from the shipped sweep: with IMU {imu}, without {no_imu} N "
            f"(n = {sweep['memory']})")  # fmt: skip
    res["targets"] = targets(res)
    res["provenance"] = provenance()
    args.results_dir.mkdir(parents=True, exist_ok=True)
    _write_json(args.results_dir / "force_filters_shipped.json", res)
    return res


def ship(res: dict, checkpoint: Path, args: Args) -> None:
    """Publish the run's TDNN, Kalman and lowpass to ``models/`` with their figures."""
    import tempfile

    from canny_twin.data import shipped

    manifest = json.loads((Path(res["data_dir"]) / "vinyl_motion_train.json").read_text())
    data = {"path": f"{res['data_dir']}/vinyl_motion_train.h5", "sha256": manifest.get("sha256"),
            "seed": args.seed, "scale": args.scale, "frames": res["frames"]}  # fmt: skip
    figures = {k: v for k, v in res.items() if k.startswith(("e_F.", "invalid_impact_pct."))}
    for key in ("tdnn_train_s", "tdnn_update_us", "generation_s", "tdnn_best_epoch"):
        figures[key] = res[key]
    figures["targets"] = res["targets"]
    common = {"command": SHIP_COMMAND, "data": data, "figures": figures,
              "trained_with": res.get("provenance")}  # fmt: skip
    shipped.publish(SHIPPED["nn"], checkpoint, kind="tdnn", **common,
                    description="TDNN force filter, n = 10 with the IMU (Sec. 3.4.2), "
                    f"{res['tdnn_train_s']:.0f} s training")  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        params = {
            SHIPPED["kalman"]: {k: res["kalman"][k] for k in ("model", "sigma_m", "sigma_w")},
            SHIPPED["lowpass"]: {k: res["lowpass"][k] for k in ("order", "cutoffs_hz")},
        }
        descriptions = {
            SHIPPED["kalman"]: "Kalman filter: identified mount, fitted noise (Sec. 3.4.1)",
            SHIPPED["lowpass"]: "FIR lowpass from the grid search (Sec. 3.5.2)",
        }
        for name, values in params.items():
            path = Path(tmp) / f"{name}.json"
            path.write_text(json.dumps(values, indent=2, sort_keys=True) + "\n")
            kind = name.removeprefix("force_")
            shipped.publish(name, path, kind=kind, description=descriptions[name], **common)


def ship_perception(res: dict, checkpoint: Path, args: Args) -> None:
    """Publish a ``--hands`` run's TDNN as :data:`PERCEPTION` with its figures (Table 3.3's
    e_F beside the hands'), then its runtime, the environments' contact perception."""
    from canny_twin.data import shipped

    def data_of(folder: str, name: str) -> dict:
        manifest = json.loads((Path(folder) / f"{name}.json").read_text())
        return {"path": f"{folder}/{name}.h5", "sha256": manifest.get("sha256")}

    data = {"suite": {**data_of(res["data_dir"], "vinyl_motion_train"), "scale": args.scale,
                      "frames": res["frames"]},
            "hands": {**data_of(res["hands"]["dir"], "hands_train"), **res["hands"]},
            "seed": args.seed}  # fmt: skip
    figures = {k: v for k, v in res.items() if k.startswith(("e_F.", "invalid_impact_pct."))}
    for key in ("tdnn_train_s", "tdnn_update_us", "tdnn_best_epoch", "targets"):
        figures[key] = res[key]
    figures["hands_weight"] = args.hands_weight
    shipped.publish(
        PERCEPTION, checkpoint, kind="tdnn", data=data,
        command=PERCEPTION_SHIP_COMMAND + ("" if args.hands_weight == HANDS_WEIGHT
                                           else f" --hands-weight {args.hands_weight:g}"),
        figures=figures, trained_with=res.get("provenance"),
        description="TDNN force filter, n = 10 with the IMU (Sec. 3.4.2), trained on the Table "
        f"3.1 suite and the hallway's hand presses (weight {args.hands_weight:g}): the "
        "environments' contact perception",
    )  # fmt: skip
    ship_runtime()


RUNTIME_COMMAND = "python benchmarks/force_filters.py --export-runtime"


def ship_runtime() -> Path:
    """Publish the perception TDNN's numpy runtime (:data:`PERCEPTION`'s, the estimate the
    environments perceive contact on): derived from the verified checkpoint, so its manifest
    names that file's checksum and carries the training run's provenance and figures."""
    import tempfile

    from canny_twin.data import shipped
    from canny_twin.robot.perception import SHIPPED_RUNTIME

    source = shipped.manifest(PERCEPTION)
    filt = perception_tdnn()
    trained_with = {k: source[k] for k in ("commit", "versions", "cpu") if k in source}
    with tempfile.TemporaryDirectory() as tmp:
        path = export_runtime(filt, Path(tmp) / f"{SHIPPED_RUNTIME}.npz")
        return shipped.publish(
            SHIPPED_RUNTIME,
            path,
            kind="tdnn_runtime",
            description=f"numpy runtime of {PERCEPTION} (folded float32 weights, no torch): "
            "the contact perception of every environment",
            command=f"{RUNTIME_COMMAND} (after: {source['command']})",
            data={"model": PERCEPTION, "sha256": source["sha256"], "trained_on": source["data"]},
            figures=source.get("figures", {}),
            trained_with=trained_with,
        )


def _write_json(path: Path, res: dict) -> None:
    write_json(path, _jsonable(res))


def _design_mount() -> dict:
    """The twin's designed mount (canny_twin/robot/mount.py), to compare the identification with."""
    from canny_twin.robot.mount import design_mount

    dm = design_mount()
    return {"d": C.SHELL_COM_ABOVE_SENSOR, "k_l": dm.k_lin, "k_phi": dm.k_rot, "c_l": dm.c_lin,
            "c_phi": dm.c_rot, "k_z": dm.k_axial, "c_z": dm.c_axial, "k_t": dm.k_twist,
            "c_t": dm.c_twist,
            "natural_hz": sorted([C.MOUNT_ROCK_HZ, C.MOUNT_ROCK_HZ, C.MOUNT_SWAY_HZ,
                                  C.MOUNT_SWAY_HZ, C.MOUNT_AXIAL_HZ, C.MOUNT_TWIST_HZ]),
            }  # fmt: skip


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return None if not math.isfinite(float(value)) else float(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    return value


def _figures(res: dict) -> list[tuple[str, float, float | None]]:
    rows = []
    for m in METHODS:
        for floor in ("vinyl", "stone", "carpet"):
            rows.append((f"e_F.{m}.{floor} (Table 3.3, N)", res[f"e_F.{m}.{floor}"],
                         THESIS_E_F[m][floor]))  # fmt: skip
        rows.append((f"e_F.{m}.vinyl_rest (N)", res[f"e_F.{m}.vinyl_rest"], None))
    for m in METHODS:
        for key in ("rest", "motion"):
            rows.append((f"invalid_impact_pct.{m}.{key} (Table 3.2, %)",
                         res[f"invalid_impact_pct.{m}.{key}"], THESIS_INVALID[m][key]))  # fmt: skip
    for m in METHODS:
        for floor in ("vinyl_rest", "vinyl"):
            rows.append((f"e_r.{m}.{floor} (Fig. 3.10, m)", res[f"e_r.{m}.{floor}"], None))
            rows.append((f"e_angle.{m}.{floor} (Fig. 3.10, deg)", res[f"e_angle.{m}.{floor}"],
                         None))  # fmt: skip
    rows.append(("generation_s", res["generation_s"], None))
    rows.append(("tdnn_train_s", res["tdnn_train_s"], None))
    rows.append(("tdnn_update_us", res["tdnn_update_us"], None))
    if "replay" in res:
        rows.append(("replay (rerun .rrd)", res["replay"], None))
    return rows


def _print_table(res: dict) -> None:
    print(f"\n{'figure':58s} {'ours':>9s} {'thesis':>9s}")
    for name, ours, thesis in _figures(res):
        t = "" if thesis is None else f"{thesis:9.2f}"
        if isinstance(ours, str):
            o = ours
        else:
            o = "nan" if ours is None or not math.isfinite(ours) else f"{ours:9.3f}"
        print(f"{name:58s} {o:>9s} {t:>9s}")
    print("targets:", res["targets"])


# --- Plots ----------------------------------------------------------------------------------------


def _plots(out: Path, res: dict, sets: dict, preds_by_floor: dict, filters: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # Fig. 3.8
    sweep = res["fig3_8"]
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.plot(sweep["memory"], sweep["imu"], "o-", label="NN with IMU")
    ax.plot(sweep["memory"], sweep["no_imu"], "s--", label="NN without IMU")
    ax.axhline(res["e_F.kalman.vinyl"], color="k", ls=":", label="Kalman")
    ax.set_xlabel("network memory n")
    ax.set_ylabel("e_||F|| on vinyl-motion test (N)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "force_filters_fig3_8.png", dpi=120)
    plt.close(fig)

    # Fig. 3.9: F_x traces at rest and in motion (the lowpass as it runs, i.e. delayed)
    fig, axes = plt.subplots(2, 3, figsize=(12, 5), sharey="row")
    for row, floor in enumerate(("vinyl_rest", "vinyl")):
        data = sets[FLOORS[floor]]
        contact = np.flatnonzero(data.contact)
        a = int(max(0, contact[0] - 50)) if len(contact) else 0
        sl = slice(a, min(len(data), a + 750))
        t = np.arange(sl.stop - sl.start) / C.CONTROL_HZ
        for col, name in enumerate(("lowpass", "kalman", "nn")):
            ax = axes[row, col]
            w, _ = filters[name].filter_sequence(data.ft[sl], data.imu[sl], data.episode[sl])
            ax.plot(t, data.ft[sl, 0], color="0.7", lw=0.8, label="unfiltered")
            ax.plot(t, w[:, 0], lw=1.0, label=name)
            ax.plot(t, data.wrench[sl, 0], "k", lw=1.0, label="true")
            ax.set_title(f"{name}, {'rest' if floor == 'vinyl_rest' else 'motion'}")
            if col == 0:
                ax.set_ylabel("F_e,x (N)")
            ax.set_xlabel("t (s)")
            ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(out / "force_filters_fig3_9.png", dpi=120)
    plt.close(fig)

    # Fig. 3.10: bars of e_F, e_r, e_angle at rest and in motion
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.2))
    x = np.arange(len(METHODS))
    for ax, (metric, unit) in zip(axes, (("e_F", "N"), ("e_r", "m"), ("e_angle", "deg")),
                                  strict=True):  # fmt: skip
        rest = [res[f"{metric}.{m}.vinyl_rest"] or np.nan for m in METHODS]
        motion = [res[f"{metric}.{m}.vinyl"] or np.nan for m in METHODS]
        ax.bar(x - 0.2, rest, 0.4, label="rest")
        ax.bar(x + 0.2, motion, 0.4, label="motion")
        ax.set_xticks(x, METHODS)
        ax.set_ylabel(f"{metric} ({unit})")
        ax.legend()
    fig.tight_layout()
    fig.savefig(out / "force_filters_fig3_10.png", dpi=120)
    plt.close(fig)

    # Table 3.3 as bars, ours beside the thesis
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.2), sharey=True)
    for ax, floor in zip(axes, ("vinyl", "stone", "carpet"), strict=True):
        ax.bar(x - 0.2, [res[f"e_F.{m}.{floor}"] for m in METHODS], 0.4, label="twin")
        ax.bar(x + 0.2, [THESIS_E_F[m][floor] for m in METHODS], 0.4, label="thesis")
        ax.set_xticks(x, METHODS)
        ax.set_title(floor)
        ax.legend()
    axes[0].set_ylabel("e_||F|| (N)")
    fig.tight_layout()
    fig.savefig(out / "force_filters_table3_3.png", dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None, *, write_replay=None) -> None:
    """Parse the command line (tyro) and run (``write_replay``: as :func:`run`'s)."""
    import tyro

    args = tyro.cli(Args, args=argv)
    run(args, write_replay=write_replay)
