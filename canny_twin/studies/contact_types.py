"""Contact types (issue 17 item 2): collision, push, lean or nothing, told apart from the robot's
own perception, on rooms and presses never seen in training.

    python benchmarks/contact_types.py            # about 15 min on 2 CPU cores
    python benchmarks/contact_types.py --quick    # about 2 min

Generates the labelled events (:mod:`canny_twin.data.contact_types`: collisions in the thesis'
train rooms, the force stick's pushes and leans, the robot's own violent motion; the test split
from the test rooms and unseen press draws), trains the 1-D convolutional classifier and the
feature + gradient-boosting baseline (:mod:`canny_twin.learners.contact_types`) on the train
split, and reports on the test split: accuracy, the confusion matrix (rows the truth) and the
share of pushes taken for collisions and collisions for pushes. Writes
``results/contact_types.json`` (``contact_types.accuracy``, ``contact_types.confusion``) and
``results/contact_types_confusion.png``; the thesis has no figure to compare with (Ch. 6 names
the task only), so the issue's targets are the bar: accuracy >= 0.9, push and collision confused
in <= 5 % of each.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from canny_twin.atomic import write_json
from canny_twin.cli_args import add_backend_arguments, backend_from_args
from canny_twin.data import contact_types as data
from canny_twin.learners import contact_types as ct
from canny_twin.provenance import REPO, provenance

RESULTS = REPO / "results"
TARGET_ACCURACY = 0.9
TARGET_PUSH_COLLISION_PCT = 5.0
FULL_EPISODES = 60
QUICK_EPISODES = 10


def scores(truth: np.ndarray, pred: np.ndarray) -> dict:
    """Accuracy, per-class recall, the confusion matrix and the push/collision mix-ups (pure)."""
    m = ct.confusion(truth, pred)
    rows = m.sum(axis=1)
    push, coll = data.CLASSES.index("push"), data.CLASSES.index("collision")
    return {
        "accuracy": float(np.trace(m) / max(m.sum(), 1)),
        "recall": {
            c: float(m[i, i] / rows[i]) if rows[i] else None for i, c in enumerate(data.CLASSES)
        },  # fmt: skip
        "confusion": m.tolist(),
        "push_as_collision_pct": 100.0 * m[push, coll] / rows[push] if rows[push] else None,
        "collision_as_push_pct": 100.0 * m[coll, push] / rows[coll] if rows[coll] else None,
    }


def targets(res: dict) -> dict[str, bool]:
    """The issue's bar for the network (the model the reaction policy would use)."""
    net = res["net"]
    mixups = [net["push_as_collision_pct"], net["collision_as_push_pct"]]
    return {
        "accuracy_ge_0.9": net["accuracy"] >= TARGET_ACCURACY,
        "push_collision_confused_le_5pct": all(
            v is not None and v <= TARGET_PUSH_COLLISION_PCT for v in mixups
        ),
    }


def _plot(path: Path, res: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 4))
    for ax, name in zip(axes, ("net", "boosting"), strict=True):
        m = np.array(res[name]["confusion"], dtype=float)
        share = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
        ax.imshow(share, vmin=0, vmax=1, cmap="Blues")
        for i in range(len(m)):
            for j in range(len(m)):
                ax.text(j, i, f"{int(m[i, j])}", ha="center", va="center",
                        color="white" if share[i, j] > 0.5 else "black")  # fmt: skip
        ax.set_xticks(range(len(m)), data.CLASSES, rotation=30)
        ax.set_yticks(range(len(m)), data.CLASSES)
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
        ax.set_title(f"{name}: accuracy {res[name]['accuracy']:.3f}")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _pct(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.1f} %"


def run(*, episodes: int, seed: int, data_dir: Path, out: Path, backend, quick: bool,
        log=print, tdnn_runtime: Path | None = None) -> dict:  # fmt: skip
    """Generate (or reuse) the dataset, train both classifiers, score them on the test split;
    ``tdnn_runtime``: the robot perceives with that TDNN runtime instead of the shipped one (a
    comparison: its own dataset folder and ``contact_types_<its name>.json``)."""
    t0 = time.perf_counter()
    runtime = None if tdnn_runtime is None else str(Path(tdnn_runtime).resolve())
    config = data.ContactTypesConfig(episodes=episodes, tdnn_runtime=runtime)
    variant = "" if tdnn_runtime is None else f"_{Path(tdnn_runtime).stem}"  # a comparison's
    folder = data_dir / f"seed{seed}_episodes{episodes}{variant}"
    path = folder / "contact_types.h5"
    if path.is_file() and (folder / "manifest.json").is_file():
        try:
            dataset = data.load(path)
            stale = data.stale_reason(folder, config)
            if stale is not None:
                raise ValueError(stale)
            log(f"reusing {path}")
        except ValueError as err:
            log(f"regenerating {path}: {err}")
            dataset = data.load(data.generate(folder, config, seed=seed, backend=backend, log=log))
    else:
        dataset = data.load(data.generate(folder, config, seed=seed, backend=backend, log=log))
    generation_s = time.perf_counter() - t0
    xtr, ytr = dataset.part("train")
    xte, yte = dataset.part("test")
    res: dict = {
        "quick": quick, "episodes": episodes, "seed": seed, "data_sha256": dataset.sha256,
        "generation_s": generation_s,
        "counts": {split: {c: int((y == i).sum()) for i, c in enumerate(data.CLASSES)}
                   for split, y in (("train", ytr), ("test", yte))},
    }  # fmt: skip
    log(f"{len(ytr)} train and {len(yte)} test events: {res['counts']}")
    t1 = time.perf_counter()
    net, info = ct.train_net(xtr, ytr, ct.ContactTypeConfig(seed=seed), log=log)
    res["net"] = {**scores(yte, net.predict(xte)), "train_s": info["wall_s"]}
    res["net"]["train_accuracy"] = float((net.predict(xtr) == ytr).mean())
    t2 = time.perf_counter()
    boost = ct.train_boosting(xtr, ytr, seed=seed)
    res["boosting"] = {**scores(yte, boost.predict(ct.features(xte))),
                       "train_s": time.perf_counter() - t2}  # fmt: skip
    res["training_s"] = time.perf_counter() - t1
    ct.save_checkpoint(net, folder / "contact_type_net.pt")
    if tdnn_runtime is not None:  # for whole_body.py --sections reaction_push --contact-runtime
        res["runtime"] = str(ct.export_runtime(net, folder / "contact_type_runtime.npz"))
    for name in ("net", "boosting"):
        r = res[name]
        log(f"{name:8s}: accuracy {r['accuracy']:.3f}, push as collision "
            f"{_pct(r['push_as_collision_pct'])}, collision as push "
            f"{_pct(r['collision_as_push_pct'])}")  # fmt: skip
    res["checkpoint"] = str(folder / "contact_type_net.pt")
    res["contact_types.accuracy"] = res["net"]["accuracy"]
    res["contact_types.confusion"] = res["net"]["confusion"]
    res["targets"] = targets(res)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"{'contact_types_quick' if quick else 'contact_types'}{variant}"
    if tdnn_runtime is not None:
        res["tdnn_runtime"] = str(tdnn_runtime)
    _plot(out / f"{stem}_confusion.png", res)
    res["plot"] = f"{stem}_confusion.png"
    res["wall_s"] = time.perf_counter() - t0
    res["provenance"] = provenance()
    import sklearn  # the baseline's library (not among provenance's packages)

    res["provenance"]["versions"]["scikit-learn"] = sklearn.__version__
    write_json(out / f"{stem}.json", res)
    return res


SHIPPED = "contact_type_net"
"""Name of the shipped network in ``models/`` (the full run's, ``--ship``)."""
SHIP_COMMAND = "python benchmarks/contact_types.py --ship"


def ship(res: dict) -> Path:
    """Publish the run's network to ``models/`` with its dataset checksum and test figures."""
    from canny_twin.data import shipped

    figures: dict = {}
    for name in ("net", "boosting"):
        for key in ("accuracy", "push_as_collision_pct", "collision_as_push_pct", "confusion"):
            figures[f"{name}.{key}"] = res[name][key]
    figures["targets"] = res["targets"]
    return shipped.publish(
        SHIPPED,
        Path(res["checkpoint"]),
        kind="contact_types",
        description="contact-type classifier (1-D conv over the 1 s perception window): "
        f"collision, push, lean, nothing; {sum(res['counts']['train'].values())} training events",
        command=SHIP_COMMAND,
        data={
            "sha256": res["data_sha256"],
            "episodes": res["episodes"],
            "seed": res["seed"],
            "counts": res["counts"],
        },  # fmt: skip
        figures=figures,
        trained_with=res["provenance"],
    )


RUNTIME = "contact_type_runtime"
"""Name of the network's numpy runtime in ``models/`` (robot.contact_events)."""
RUNTIME_COMMAND = "python benchmarks/contact_types.py --export-runtime"


def ship_runtime() -> Path:
    """Publish the shipped network's numpy runtime (``contact_type_runtime.npz``), derived from
    the verified checkpoint: its manifest names that file's checksum and carries the training
    run's provenance and figures."""
    import tempfile

    from canny_twin.data import shipped

    source = shipped.manifest(SHIPPED)
    net = ct.load_checkpoint(shipped.verified_file(SHIPPED))
    trained_with = {k: source[k] for k in ("commit", "versions", "cpu") if k in source}
    with tempfile.TemporaryDirectory() as tmp:
        path = ct.export_runtime(net, Path(tmp) / f"{RUNTIME}.npz")
        return shipped.publish(
            RUNTIME,
            path,
            kind="contact_types_runtime",
            description=f"numpy runtime of {SHIPPED} (no torch): the environments' streaming "
            "contact-type classification (canny_twin.robot.contact_events)",
            command=f"{RUNTIME_COMMAND} (after: {source['command']})",
            data={"model": SHIPPED, "sha256": source["sha256"], "trained_on": source["data"]},
            figures=source.get("figures", {}),
            trained_with=trained_with,
        )


def evaluate_shipped(episodes_per_kind: int = 3, *, backend=None, log=print) -> dict:
    """The shipped network on freshly generated test events: the first ``episodes_per_kind``
    test episodes of each kind of the full run (its seeds, rooms and presses; collision and
    lean episodes scaled as there), so the figures are comparable with its test split's."""
    from canny_twin.backends import run_shards
    from canny_twin.data import shipped

    t0 = time.perf_counter()
    info = shipped.manifest(SHIPPED)
    full = data.ContactTypesConfig(episodes=int(info["data"]["episodes"]))
    seed = int(info["data"]["seed"])
    taken: dict[str, int] = {}
    todo = []
    for job in data.jobs(full, seed):
        kind, split = job[0], job[1]
        limit = episodes_per_kind * data.EPISODES_PER[kind]
        if split == "test" and taken.get(kind, 0) < limit:
            taken[kind] = taken.get(kind, 0) + 1
            todo.append(job)
    parts = dict(run_shards(data.run_episode, todo, backend))
    windows = np.concatenate([parts[i]["windows"] for i in range(len(todo))])
    labels = np.concatenate([parts[i]["label"] for i in range(len(todo))])
    net = ct.load_checkpoint(shipped.verified_file(SHIPPED))
    res = {**scores(labels, net.predict(windows)), "events": int(len(labels)),
           "episodes": len(todo), "wall_s": time.perf_counter() - t0}  # fmt: skip
    log(f"shipped contact-type net on {len(labels)} fresh test events: accuracy "
        f"{res['accuracy']:.3f} ({res['wall_s']:.0f} s)")  # fmt: skip
    return res


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help=f"{QUICK_EPISODES} episodes per kind")
    parser.add_argument("--episodes", type=int, default=None,
                        help=f"train episodes per kind (default {FULL_EPISODES})")  # fmt: skip
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--data", type=Path, default=REPO / "runs" / "contact_types")
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument(
        "--ship", action="store_true", help=f"publish the network to models/{SHIPPED}.pt"
    )
    parser.add_argument(
        "--tdnn-runtime", type=Path, default=None,
        help="perceive with this TDNN runtime (.npz) instead of the shipped one (a comparison: "
        "contact_types_<its name>.json, nothing shipped)",
    )  # fmt: skip
    runtime_help = f"only derive models/{RUNTIME}.npz from the shipped network"
    parser.add_argument("--export-runtime", action="store_true", help=runtime_help)
    add_backend_arguments(parser)
    args = parser.parse_args(argv)
    if args.export_runtime:
        print(f"shipped {ship_runtime()}")
        return {}
    episodes = args.episodes or (QUICK_EPISODES if args.quick else FULL_EPISODES)
    if episodes < 2 or args.seed < 0:
        parser.error("--episodes >= 2, --seed >= 0")
    if args.tdnn_runtime is not None and (args.ship or not args.tdnn_runtime.is_file()):
        parser.error("--tdnn-runtime: an existing .npz, and a comparison only (no --ship)")
    res = run(episodes=episodes, seed=args.seed, data_dir=args.data, out=args.out,
              backend=backend_from_args(parser, args), quick=args.quick,
              tdnn_runtime=args.tdnn_runtime)  # fmt: skip
    for key, ok in res["targets"].items():
        print(f"  {key}: {'met' if ok else 'MISSED'}")
    print(f"wrote {args.out} ({res['wall_s']:.0f} s)")
    if args.ship:
        print(f"shipped {ship(res)}")
        print(f"shipped {ship_runtime()}")
    return res
