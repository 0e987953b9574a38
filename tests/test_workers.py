"""A generation stopped by SIGTERM takes its workers with it: nothing is written after the parent
has exited, and a rerun resumes from the finished sets."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from canny_twin.data.force_format import load


def _children(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True)
    return [int(p) for p in out.stdout.split()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return not (stat.exists() and stat.read_text().split()[2] == "Z")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="ps --ppid and /proc")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_a_stopped_generation_leaves_no_orphan_writing(tmp_path: Path, sig) -> None:
    cmd = [sys.executable, "-m", "canny_twin.data.force_data", "--out", str(tmp_path),
           "--workers", "2", "--scale", "0.5", "--quiet",
           "--sets", "stone_motion_test,carpet_motion_test"]  # fmt: skip
    parent = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    workers: list[int] = []
    deadline = time.monotonic() + 60
    while len(workers) < 2 and time.monotonic() < deadline:  # wait until both work
        workers = [p for p in _children(parent.pid) if Path(f"/proc/{p}").exists()]
        time.sleep(0.2)
    assert len(workers) >= 2, "the pool did not start"
    time.sleep(1.0)
    parent.send_signal(sig)
    code = parent.wait(timeout=30)
    stopped_at = time.time()
    assert code == 128 + sig, parent.stderr.read()[-2000:]
    time.sleep(1.5)
    assert not [p for p in workers if _alive(p)], "workers outlived their parent"
    late = [p.name for p in tmp_path.iterdir() if p.stat().st_mtime > stopped_at + 0.05]
    assert late == [], f"written after the parent exited: {late}"
    finished = sorted(p.stem for p in tmp_path.glob("*.h5"))
    assert len(finished) < 2, "the stop came after the work: nothing was interrupted"
    for name in finished:  # a set that is there finished before the stop, and verifies
        load(tmp_path / f"{name}.h5")


def _sleep() -> None:
    time.sleep(30)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork")
def test_a_worker_forked_inside_the_block_dies_of_sigterm_as_by_default() -> None:
    # it inherits the parent's stop handler; raising Stopped there unwound the worker's own loop
    # instead of ending it, and the parent's pool.terminate() waited on it forever
    import multiprocessing

    from canny_twin.workers import stop_on_signals

    with stop_on_signals():
        child = multiprocessing.get_context("fork").Process(target=_sleep)
        child.start()
        time.sleep(0.2)
        child.terminate()  # SIGTERM
        child.join(10)
    assert child.exitcode == -signal.SIGTERM
