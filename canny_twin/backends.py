"""Where the shards of a generator or sweep run: a local process pool (the default; needs no Ray)
or a Ray cluster (``pip install canny-twin[ray]``).

A shard is an idempotent unit of work (a room, a force set, a network of a sweep, a seed) that
writes its own output through :mod:`canny_twin.atomic` and returns a small summary, so where it
runs does not change a byte: :func:`run_shards` hands the same jobs to either backend and yields
``(index, result)`` as shards finish. On Ray each shard is a task of one CPU retried up to
:data:`RAY_RETRIES` times when its worker process dies (Ray's task retries), so a killed worker
costs the shard's time, not the run; a stopped driver leaves the finished shards for a rerun.

Ray's outputs go where the jobs say: with a cluster, give ``--out`` on a filesystem every node
mounts (NFS or the like); the driver merges the shards there. ``address``: ``None`` starts a
local Ray instance with ``workers`` CPUs, ``"auto"`` or ``"host:port"`` joins a running cluster
(``ray start --head`` / ``ray start --address``), whose CPUs then set the parallelism.
"""

from __future__ import annotations

import functools
import multiprocessing
import os
import platform
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from canny_twin.atomic import atomic_path
from canny_twin.checks import require_int
from canny_twin.workers import die_with_parent

BACKENDS = ("local", "ray")
RAY_RETRIES = 3  # a shard's worker may die this many times before the run fails
RAY_MISSING = (
    "the ray backend needs Ray: pip install 'canny-twin[ray]' (or pip install ray), "
    "or use --backend local"
)


@dataclass(frozen=True)
class Backend:
    """``kind`` ``"local"`` or ``"ray"``; ``workers`` processes (local) or CPUs of a local Ray
    instance; ``address`` of a running Ray cluster (ray only; None starts a local one)."""

    kind: str = "local"
    workers: int = 2
    address: str | None = None
    gather: bool = False
    """Ray only: a shard writes into a scratch folder on its worker and sends the files to the
    driver, which writes them under the run's output (for clusters without a shared
    filesystem). Outputs only: a sweep that reads a dataset needs it on every node."""

    def __post_init__(self) -> None:
        if self.kind not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {self.kind!r}")
        require_int("Backend", "workers", self.workers, low=1)
        if self.address is not None and self.kind != "ray":
            raise ValueError("an address is a Ray cluster's: use it with backend 'ray'")
        if self.gather and self.kind != "ray":
            raise ValueError("gather sends Ray workers' files to the driver: use backend 'ray'")

    def describe(self) -> str:
        if self.kind == "local":
            return f"local ({self.workers} process{'es' if self.workers > 1 else ''})"
        return f"ray ({self.address or f'local instance, {self.workers} CPUs'})"


def _call(fn: Callable[[Any], Any], item: tuple[int, Any]) -> tuple[int, Any]:
    index, job = item
    return index, fn(job)


def _pool_init(initializer: Callable[..., None] | None, initargs: tuple) -> None:
    die_with_parent()  # no orphan writes on after a killed parent
    if initializer is not None:
        initializer(*initargs)


def _local(
    fn: Callable[[Any], Any],
    jobs: Sequence[Any],
    workers: int,
    initializer: Callable[..., None] | None,
    initargs: tuple,
    fresh: bool,
) -> Iterator[tuple[int, Any]]:
    if workers <= 1 or len(jobs) <= 1:
        if initializer is not None:
            initializer(*initargs)
        for index, job in enumerate(jobs):
            yield index, fn(job)
        return
    fork = platform.system() == "Linux" and not fresh
    ctx = multiprocessing.get_context("fork" if fork else "spawn")
    with ctx.Pool(min(workers, len(jobs)), _pool_init, (initializer, initargs)) as pool:
        yield from pool.imap_unordered(functools.partial(_call, fn), list(enumerate(jobs)))


def import_ray() -> Any:
    try:
        import ray
    except ImportError as err:
        raise RuntimeError(RAY_MISSING) from err
    return ray


def ensure_ray(backend: Backend) -> Any:
    """Ray, connected: to ``backend.address``, or to a local instance of ``workers`` CPUs that
    this process starts (once; later calls reuse it)."""
    ray = import_ray()
    if not ray.is_initialized():
        if backend.address is None:
            # Ray runs its workers at nice 15 (its raylet stays responsive); on a machine of
            # our own that starves the shards next to any other work, so a local instance's
            # workers get the driver's priority, as the local pool's processes do.
            os.environ.setdefault("RAY_worker_niceness", "0")
        ray.init(
            address=backend.address,
            num_cpus=None if backend.address else backend.workers,
            include_dashboard=False,
            configure_logging=False,
            log_to_driver=False,
        )
    return ray


def _ray(
    fn: Callable[..., Any], jobs: Sequence[Any], backend: Backend, lead: tuple = ()
) -> Iterator[tuple[int, Any]]:
    """``fn(*lead, job)`` as a Ray task per job (``lead``: arguments every task shares)."""
    ray = ensure_ray(backend)
    task = ray.remote(num_cpus=1, max_retries=RAY_RETRIES)(fn)
    index = {task.remote(*lead, job): i for i, job in enumerate(jobs)}
    pending = list(index)
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                yield index[ref], ray.get(ref)
    finally:
        for ref in pending:  # a stopped driver cancels what has not finished
            ray.cancel(ref, force=True)


def in_scratch(fn: Callable[[Any], Any], output: tuple[int, bool], job: tuple) -> tuple:
    """Run ``fn`` with its output (``job[output[0]]``, a folder if ``output[1]``, else a file)
    moved into a scratch folder of this worker; return ``(result, {relative path: bytes})`` of
    everything it wrote there, the paths relative to the real output's parent."""
    import tempfile

    index, is_dir = output
    real = Path(job[index])
    with tempfile.TemporaryDirectory(prefix="canny-shard-") as tmp:
        scratch = Path(tmp) / real.name
        if is_dir:
            scratch.mkdir()
        result = fn((*job[:index], str(scratch), *job[index + 1 :]))
        files = {
            str(p.relative_to(tmp)): p.read_bytes() for p in sorted(Path(tmp).rglob("*"))
            if p.is_file()
        }  # fmt: skip
    return result, files


def _write_gathered(files: dict[str, bytes], parent: Path) -> None:
    """The shard's files under ``parent``, each atomically, manifests (JSON) last: a manifest
    never names a file that is not complete."""
    for rel in sorted(files, key=lambda name: (name.endswith(".json"), name)):
        dest = parent / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(dest) as tmp:
            Path(tmp).write_bytes(files[rel])


def run_shards(
    fn: Callable[[Any], Any],
    jobs: Sequence[Any],
    backend: Backend | None = None,
    *,
    initializer: Callable[..., None] | None = None,
    initargs: tuple = (),
    fresh: bool = False,
    output: tuple[int, bool] | None = None,
) -> Iterator[tuple[int, Any]]:
    """``(index, fn(jobs[index]))`` for every job, in the order they finish.

    ``fn`` must be a module-level function of one picklable argument that writes its output
    atomically (a rerun of a shard is then harmless). ``initializer(*initargs)`` runs once in
    every local worker process (not on Ray, where per-worker state is not shared). ``fresh``:
    local workers are spawned, not forked (for shards that train with torch: a fork of a
    process whose OpenMP threads ran may hang in the child). ``output``: where a job names its
    output (index, is a folder), for ``backend.gather``."""
    backend = backend or Backend()
    if backend.kind == "ray" and backend.gather and output is not None:
        return _gathered(fn, jobs, backend, output)
    if backend.kind == "ray":
        return _ray(fn, jobs, backend)
    return _local(fn, jobs, backend.workers, initializer, initargs, fresh)


def _gathered(
    fn: Callable[[Any], Any], jobs: Sequence[Any], backend: Backend, output: tuple[int, bool]
) -> Iterator[tuple[int, Any]]:
    for index, (result, files) in _ray(in_scratch, jobs, backend, lead=(fn, output)):
        _write_gathered(files, Path(jobs[index][output[0]]).parent)
        yield index, result
