"""Scale-out on Ray against the local pool: speed, the same bytes, a killed worker survived.

    python benchmarks/scale_out.py [--examples 16000] [--workers 1 2]

Writes ``results/scale_out.json``:

- ``examples_per_s.<local|ray>.<workers>``: collision-data generation (``--examples`` examples in
  the 52 rooms' train split, each room a shard) from scratch into a fresh folder, each run in
  a fresh process (no backend starts with warm caches; a Ray instance is up before the clock);
  ``ray_over_local``: their ratio at the largest worker count (target >= 0.9: the engine's
  overhead stays small);
- ``identical_bytes.<generator>``: the Ray run's dataset has the local run's sha256 (collision
  data; the force suite at ``--force-scale``);
- ``killed_worker.recovered``: a Ray worker SIGKILLed while it drives a room, the task retried,
  and the dataset's sha256 still the local one; ``killed_worker.extra_s`` what it cost;
- ``projection``: the wall time of the thesis-sized 200,000 examples on N nodes of this
  machine's cores, from the measured time per room and the engine's overhead; a projection, not
  a measurement.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import signal
import tempfile
import threading
import time
from pathlib import Path

from canny_twin.atomic import write_json
from canny_twin.backends import Backend
from canny_twin.provenance import REPO, provenance, sha256

RESULTS = REPO / "results"
TARGET_RAY_OVER_LOCAL = 0.9
THESIS_EXAMPLES = 200_000
TRAIN_ROOMS = 34  # of the 52 (Sec. 4.4.1)
FORCE_SETS = ["vinyl_rest_test", "carpet_motion_test"]


def kill_first_task(name: str, killed: list[int], timeout_s: float = 120.0) -> threading.Thread:
    """SIGKILL the first process seen running Ray task ``name`` (Ray titles a worker
    ``ray::<name>`` while it runs one); its pid goes to ``killed``. A thread, started."""
    title = b"ray::" + name.encode()

    def hunt() -> None:
        deadline = time.monotonic() + timeout_s
        while not killed and time.monotonic() < deadline:
            for pid in filter(str.isdigit, os.listdir("/proc")):
                try:
                    cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
                except OSError:
                    continue
                if cmd.startswith(title):
                    os.kill(int(pid), signal.SIGKILL)
                    killed.append(int(pid))
                    return
            time.sleep(0.01)

    thread = threading.Thread(target=hunt, daemon=True)
    thread.start()
    return thread


def _collision_cold(job: tuple[str, int, str, int]) -> tuple[float, str, float]:
    """In a fresh process (so neither backend starts with warm caches): generate the collision
    data on ``kind`` x ``workers``; (wall s, sha256, summed seconds of the rooms themselves)."""
    out, examples, kind, workers = job
    from canny_twin.backends import ensure_ray
    from canny_twin.data import collision_data as cd

    if kind == "ray":
        ensure_ray(Backend("ray", workers))  # started before the clock, as a cluster would be
    config = cd.CollisionConfig(examples=examples, splits=("train",))
    lines: list[str] = []
    start = time.perf_counter()
    path = cd.generate_dataset(out, config, seed=0, backend=Backend(kind, workers),
                               log=lines.append)  # fmt: skip
    wall = time.perf_counter() - start
    rooms = sum(float(line.rsplit(" in ", 1)[1].split()[0]) for line in lines if " in " in line)
    return wall, sha256(path), rooms


def _cold(job: tuple[str, int, str, int]) -> tuple[float, str, float]:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        return pool.submit(_collision_cold, job).result()


def measure(examples: int, workers: list[int], force_scale: float, log=print) -> dict:
    from canny_twin.data import force_data as fd

    res: dict = {"examples": examples, "rooms": TRAIN_ROOMS}
    digests = {}
    scratch = Path(tempfile.mkdtemp(prefix="scale-out-"))
    try:
        for w in workers:
            for kind in ("local", "ray"):
                wall, digests[(kind, w)], rooms = _cold((str(scratch / f"{kind}{w}"), examples,
                                                          kind, w))  # fmt: skip
                res[f"wall_s.{kind}.{w}"] = wall
                res[f"rooms_s.{kind}.{w}"] = rooms
                res[f"examples_per_s.{kind}.{w}"] = examples / wall
                log(f"collision data, {kind} x{w}: {wall:.1f} s, {examples / wall:.0f} examples/s "
                    f"(the rooms themselves {rooms:.1f} s)")  # fmt: skip
        top = max(workers)
        res["ray_over_local"] = (
            res[f"examples_per_s.ray.{top}"] / res[f"examples_per_s.local.{top}"]
        )
        res["identical_bytes.collision"] = len(set(digests.values())) == 1

        killed: list[int] = []
        hunter = kill_first_task("_room_shard", killed)
        wall, digest, _ = _cold((str(scratch / "killed"), examples, "ray", top))
        hunter.join(timeout=1)
        res["killed_worker.killed_pid"] = killed[0] if killed else None
        res["killed_worker.recovered"] = bool(killed) and digest == digests[("local", top)]
        res["killed_worker.extra_s"] = wall - res[f"wall_s.ray.{top}"]
        log(f"killed worker {killed}: recovered {res['killed_worker.recovered']}, "
            f"{res['killed_worker.extra_s']:+.1f} s")  # fmt: skip

        from canny_twin.backends import ensure_ray

        ensure_ray(Backend("ray", top))
        force = {}
        for kind in ("local", "ray"):
            got = fd.generate_suite(
                scratch / f"force-{kind}", scale=force_scale, sets=FORCE_SETS, progress=False,
                backend=Backend(kind, top),
            )  # fmt: skip
            force[kind] = {name: m["sha256"] for name, m in got.items()}
        res["identical_bytes.force"] = force["local"] == force["ray"]
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
        from canny_twin.backends import import_ray

        import_ray().shutdown()
    res["projection"] = projection(res, top)
    return res


def projection(res: dict, workers: int, nodes=(1, 2, 4, 8, 16)) -> dict:
    """Thesis-sized generation (200,000 examples, 34 + 9 + 9 rooms as shards) on N nodes of
    ``workers`` cores each: rooms run in waves of N * workers, a room's time scales with its
    examples, plus the engine's fixed overhead (Ray's wall time beyond the local pool's)."""
    per_room = res[f"rooms_s.local.{workers}"] / TRAIN_ROOMS  # s of one core per room
    room_s = per_room * (THESIS_EXAMPLES / 52) / (res["examples"] / TRAIN_ROOMS)
    overhead = max(0.0, res[f"wall_s.ray.{workers}"] - res[f"wall_s.local.{workers}"])
    return {
        "note": "a projection from the measured time per room, not a measurement",
        "room_s": room_s,
        "overhead_s": overhead,
        "wall_s": {n: math.ceil(52 / (n * workers)) * room_s + overhead for n in nodes},
    }


def targets(res: dict) -> dict:
    return {
        "ray_over_local_ge_0.9": res["ray_over_local"] >= TARGET_RAY_OVER_LOCAL,
        "identical_bytes": res["identical_bytes.collision"] and res["identical_bytes.force"],
        "killed_worker_recovered": res["killed_worker.recovered"],
    }


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--examples", type=int, default=16_000)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--force-scale", type=float, default=0.02)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    if args.examples < TRAIN_ROOMS or min(args.workers) < 1 or not args.force_scale > 0:
        parser.error(f"--examples >= {TRAIN_ROOMS}, --workers >= 1, --force-scale > 0")
    start = time.perf_counter()
    res = measure(args.examples, sorted(set(args.workers)), args.force_scale)
    res["targets"] = targets(res)
    res["wall_s"] = time.perf_counter() - start
    res["provenance"] = provenance()
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(args.out / "scale_out.json", res)
    for key, ok in res["targets"].items():
        print(f"  {key}: {'met' if ok else 'MISSED'}")
    proj = res["projection"]["wall_s"]
    print("  projection (not measured), thesis-sized generation: "
          + ", ".join(f"{n} node{'s' * (n > 1)} {s:.0f} s" for n, s in proj.items()))  # fmt: skip
    print(f"wrote {args.out / 'scale_out.json'}")
    return res
