"""Worker processes that stop with their parent: SIGINT, SIGTERM and SIGHUP end a generation
cleanly (the pool is terminated, finished parts are kept), and a worker whose parent dies is
killed by the kernel instead of writing on as an orphan."""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)  # SIGINT already raises KeyboardInterrupt
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


class Stopped(SystemExit):
    """Raised in the main process when a stop signal arrives (exit status 128 + signal)."""


_OWNER_PID: int | None = None  # the process that installed the handlers


def _raise(signum: int, _frame) -> None:
    if os.getpid() != _OWNER_PID:
        # a worker forked inside the block inherited the handler; raising here unwinds the
        # worker's own loop instead of ending it, and pool.terminate() then waited on workers
        # that never exited (a stopped generation hung): die as the default handler would
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)
        return
    raise Stopped(128 + signum)


@contextmanager
def stop_on_signals() -> Iterator[None]:
    """In the block, SIGTERM and SIGHUP raise :class:`Stopped` in the main thread, so ``with``
    blocks unwind: a ``multiprocessing`` pool is terminated and temporary files are removed.
    Outside the main thread (where handlers cannot be set) it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    global _OWNER_PID
    _OWNER_PID = os.getpid()
    previous = {s: signal.signal(s, _raise) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def die_with_parent() -> None:
    """For a pool's initializer: the kernel sends this worker SIGKILL when its parent exits
    (Linux ``PR_SET_PDEATHSIG``; elsewhere a no-op), so no worker writes after the parent."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    # a worker leaves stopping to its parent: SIGINT from the terminal goes to the whole group,
    # and the parent's terminate() (SIGTERM) ends it at once
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for s in STOP_SIGNALS:
        signal.signal(s, signal.SIG_DFL)
