"""Where a result came from: library versions, the CPU, the commit, and the locked set.

Every results JSON, model manifest and reproduction report records :func:`provenance`, so a
figure can be traced to the versions and the machine that produced it; hosts differ (one had
AMX and bf16, the next did not) and so do dependency releases. :func:`version_drift` compares
the running versions with ``requirements.lock``, the set the tests and committed results use.
"""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
LOCK_FILE = REPO / "requirements.lock"

# The libraries whose releases change figures (physics, learning, geometry, numerics) or files.
PACKAGES = (
    "mujoco",
    "torch",
    "numpy",
    "scipy",
    "gymnasium",
    "stable-baselines3",
    "dm-control",
    "trimesh",
    "h5py",
    "rerun-sdk",
    "matplotlib",
)


def _own_version() -> str:
    from canny_twin import __version__  # the package itself, editable installs included

    return __version__


def versions() -> dict[str, str]:
    """Installed versions of this package, :data:`PACKAGES` and Python (``"missing"`` when a
    package is not installed): what every results JSON and dataset manifest records."""
    out = {"python": platform.python_version(), "canny-twin": _own_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name).split("+")[0]  # torch's "+cpu" is a build label
        except metadata.PackageNotFoundError:
            out[name] = "missing"
    return out


#: The libraries whose release changes a generated dataset's bytes (the physics and the arrays):
#: a cached dataset made with other versions of these is regenerated, not reused.
DATA_PACKAGES = ("mujoco", "numpy")


def stale_versions(recorded: dict[str, str] | None) -> dict[str, tuple[str, str]]:
    """``{package: (recorded, installed)}`` for the :data:`DATA_PACKAGES` whose version in a
    dataset's manifest (``recorded``) is not the installed one; empty when the data is current."""
    now = versions()
    recorded = recorded or {}
    return {
        name: (str(recorded.get(name, "missing")).split("+")[0], now[name])
        for name in DATA_PACKAGES
        if str(recorded.get(name, "missing")).split("+")[0] != now[name]
    }


def cpu() -> dict[str, object]:
    """The processor: model name and flags that change speed or numerics, and the core count."""
    model, flags = platform.processor() or platform.machine(), set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name":
                model = value.strip()
            elif key.strip() == "flags":
                flags = set(value.split())
    except OSError:
        pass
    wanted = ("avx2", "avx512f", "avx512_bf16", "amx_bf16", "amx_tile", "fma")
    return {
        "model": model,
        "cores": os.cpu_count(),
        "flags": sorted(f for f in wanted if f in flags),
    }


#: Tracked paths whose changes do not change what a run computes (git pathspecs): the results
#: that earlier runs wrote and the prose. A run right after another one at the same commit is
#: then not marked dirty for the results file the first one rewrote.
NOT_CODE = (":(exclude)results", ":(exclude,glob)**/*.md")


def git_commit() -> str:
    """The checkout's commit, with ``+dirty`` when the work tree's code differs from it (any
    tracked change outside :data:`NOT_CODE`); ``unknown`` outside a git checkout."""
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=REPO,
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", ".", *NOT_CODE],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("+dirty" if dirty.strip() else "")


def provenance() -> dict[str, object]:
    """What a result records about how it was made."""
    return {"versions": versions(), "cpu": cpu(), "commit": git_commit()}


def keep_earlier_sections(res: dict, previous: dict, sections, ran) -> list[str]:
    """Copy into ``res`` the sections of an earlier results file (``previous``) that this run
    did not make (in ``sections`` but not in ``ran``), each keeping the provenance of the run
    that made it (the file's own for files from before per-section provenance); returns their
    names in ``sections``' order. A benchmark run of some sections thus leaves the others'
    last figures in its file, and says which they are."""
    kept = [k for k in sections if k not in ran and k in previous]
    for k in kept:
        res[k] = previous[k]
        res[k].setdefault("provenance", previous.get("provenance"))
    return kept


def locked_versions(path: Path = LOCK_FILE) -> dict[str, str]:
    """``name -> version`` pinned in the lock file (empty when there is none)."""
    if not path.is_file():
        return {}
    pins = {}
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if "==" in line:
            name, version = line.split("==", 1)
            pins[name.strip().lower().replace("_", "-")] = version.strip()
    return pins


def version_drift(running: dict[str, str] | None = None) -> dict[str, tuple[str, str]]:
    """``package -> (running, locked)`` for every package of :data:`PACKAGES` whose running
    version differs from ``requirements.lock``."""
    running = versions() if running is None else running
    locked = locked_versions()
    return {
        name: (running[name], locked[name])
        for name in PACKAGES
        if name in locked and running.get(name) != locked[name]
    }


def sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
