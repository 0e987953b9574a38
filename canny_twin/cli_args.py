"""Argument types of the ``canny-twin`` command line: each rule lives here, once.

Every function here is an argparse ``type=``: it takes the argument's text and returns the parsed
value, or raises :class:`argparse.ArgumentTypeError`, which argparse prints as one line naming
the argument (``canny-twin replay: error: argument --seed: must be >= 0, got -3``) and exits 2.

Output paths follow one rule for every subcommand (see :mod:`canny_twin.cli`): the type only
checks, it creates nothing, so a bad later argument leaves no folder behind; the command then
creates what is missing with :func:`make_parent` (a file output) or :func:`make_folder` (an
output folder).

- :func:`output_file` (``output_file(".rrd")``): a file to write. It may exist (it is replaced);
  it must not be a folder; it must end in the given suffix; missing parent folders are created.
- :func:`output_folder`: a folder to write into. It may exist (it is added to) or not (it is
  created, with its parents); it must not be a file.
- Either way the nearest existing ancestor must be a folder this process can write to.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

__all__ = [
    "non_negative_int",
    "positive_int",
    "positive_float",
    "output_file",
    "output_folder",
    "name_list",
    "make_parent",
    "make_folder",
]


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None


def non_negative_int(text: str) -> int:
    """An integer >= 0 (seeds)."""
    value = _int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1 (worker processes, counts)."""
    value = _int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0 (durations, scales)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def _writable_ancestor(path: Path) -> None:
    """Raise unless the nearest existing ancestor of ``path`` is a folder we can write into."""
    ancestor = path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise argparse.ArgumentTypeError(
            f"{str(ancestor)!r} is a file, so {str(path)!r} cannot be created under it"
        )
    writable = os.access(ancestor, os.W_OK | os.X_OK)
    if writable:  # os.access says yes to root everywhere: a read-only mount needs a real try
        try:
            with tempfile.TemporaryFile(dir=ancestor):
                pass
        except OSError:
            writable = False
    if not writable:
        raise argparse.ArgumentTypeError(f"cannot write to {str(ancestor)!r} (for {str(path)!r})")


def output_file(suffix: str | None = None) -> Callable[[str], Path]:
    """The ``type=`` of a file to write, ending in ``suffix`` (e.g. ``".rrd"``) when given."""

    def parse(text: str) -> Path:
        if not text:
            raise argparse.ArgumentTypeError("must be a file path, got ''")
        path = Path(text).expanduser()
        if path.is_dir():
            what = f"a {suffix} file" if suffix else "a file"
            raise argparse.ArgumentTypeError(f"{text!r} is a folder; expected {what} path")
        if suffix and path.suffix != suffix:
            raise argparse.ArgumentTypeError(f"must be a {suffix} file, got {text!r}")
        _writable_ancestor(path)
        return path

    parse.__name__ = f"{suffix.lstrip('.')} file" if suffix else "file"
    return parse


def output_folder(text: str) -> Path:
    """The ``type=`` of a folder to write into (created if missing)."""
    if not text:
        raise argparse.ArgumentTypeError("must be a folder path, got ''")
    path = Path(text).expanduser()
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a file; expected a folder")
    if path.is_dir():
        _writable_ancestor(path / "x")  # the folder itself must be writable
    else:
        _writable_ancestor(path)
    return path


def name_list(allowed: Sequence[str], *, every: str = "all") -> Callable[[str], list[str]]:
    """The ``type=`` of a comma-separated list of names from ``allowed``, or ``every`` for all
    of them (in ``allowed``'s order). Empty lists and unknown names are errors listing
    the allowed names; duplicates are dropped."""
    names = list(allowed)
    choices = f"{every!r} or comma-separated names from: {', '.join(names)}"

    def parse(text: str) -> list[str]:
        if text.strip() == every:
            return names
        picked = [s.strip() for s in text.split(",") if s.strip()]
        if not picked:
            raise argparse.ArgumentTypeError(f"empty list {text!r}; give {choices}")
        unknown = [s for s in picked if s not in names]
        if unknown:
            raise argparse.ArgumentTypeError(
                f"unknown name{'s' if len(unknown) > 1 else ''} "
                f"{', '.join(map(repr, unknown))}; give {choices}"
            )
        return list(dict.fromkeys(picked))

    parse.__name__ = "name list"
    return parse


def make_parent(path: Path) -> Path:
    """Create a file output's missing parent folders (the rule of :func:`output_file`)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def make_folder(path: Path) -> Path:
    """Create an output folder if missing (the rule of :func:`output_folder`)."""
    path.mkdir(parents=True, exist_ok=True)
    return path


def add_dataset_arguments(
    parser: argparse.ArgumentParser, default_out: str, seed_help: str = "dataset seed (>= 0)"
) -> None:
    """``--out`` (a folder, created if missing) and ``--seed`` (>= 0) of a dataset generator."""
    parser.add_argument(
        "--out",
        type=output_folder,
        default=default_out,
        help=f"output folder, created if missing (default: {default_out})",
    )
    parser.add_argument("--seed", type=non_negative_int, default=0, help=seed_help)


def add_backend_arguments(parser: argparse.ArgumentParser) -> None:
    """``--workers``, ``--backend local|ray`` and ``--address`` (the shards' backend)."""
    from canny_twin.backends import BACKENDS

    parser.add_argument(
        "--workers", type=positive_int, default=2,
        help="worker processes, or the CPUs of a local Ray instance (>= 1)",
    )  # fmt: skip
    parser.add_argument(
        "--backend", choices=BACKENDS, default="local",
        help="where the shards run: a local process pool (default) or Ray "
        "(pip install 'canny-twin[ray]'); the same seed writes the same bytes on either",
    )  # fmt: skip
    parser.add_argument(
        "--address", default=None,
        help="a running Ray cluster ('auto' or host:port; with --backend ray); without it "
        "--backend ray starts a local instance of --workers CPUs",
    )  # fmt: skip
    parser.add_argument(
        "--gather", action="store_true",
        help="with --backend ray: workers send their shards' files to the driver, which writes "
        "them (for clusters without a shared filesystem)",
    )  # fmt: skip


def backend_from_args(parser: argparse.ArgumentParser, args: argparse.Namespace):
    """The :class:`~canny_twin.backends.Backend` the parsed arguments ask for (exit 2 when they
    do not fit together, or Ray is asked for and missing)."""
    from canny_twin.backends import Backend, import_ray

    if args.address is not None and args.backend != "ray":
        parser.error("argument --address: needs --backend ray")
    gather = bool(getattr(args, "gather", False))
    if gather and args.backend != "ray":
        parser.error("argument --gather: needs --backend ray")
    if args.backend == "ray":
        try:
            import_ray()
        except RuntimeError as err:
            parser.error(f"argument --backend: {err}")
    return Backend(args.backend, args.workers, args.address, gather)
