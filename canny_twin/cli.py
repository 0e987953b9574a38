"""The ``canny-twin`` command line: the main reproduction job and replays.

    canny-twin reproduce [--full] [--out runs/reproduce]   generate, train, evaluate, report
    canny-twin replay [--floor stone] [--seconds 14] --out demo.rrd
    canny-twin info                                        the model's key figures

``reproduce`` runs every stage on a quick default that finishes in minutes: the model on each
floor preset (weight at rest), a demo episode with its rerun replay, the simulation-speed
benchmark, the chapter-3 force filters, and chapter 5 (IRL on the study's real demonstrations,
then simulated participants in the twin). It writes the benchmarks' JSON and PNGs to
``<out>/results/`` (``results/`` in the repository holds the full runs) and ``<out>/report.md``,
which puts the thesis' figures beside ours. Each chapter adds its stage to ``STAGES``.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from canny_twin.reproduce import add_arguments as add_reproduce_arguments
from canny_twin.reproduce import cmd_reproduce


def cmd_replay(args: argparse.Namespace) -> int:
    from canny_twin.demo import run_demo

    if not math.isfinite(args.seconds) or args.seconds <= 0:
        raise SystemExit(f"--seconds must be a positive number, got {args.seconds}")
    if not args.out.parent.exists():
        raise SystemExit(f"output folder {args.out.parent} does not exist")
    summary = run_demo(floor=args.floor, seconds=args.seconds, seed=args.seed,
                       replay_path=args.out)  # fmt: skip
    print(f"wrote {summary.replay}: {summary.steps} steps on {summary.floor}")
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    from canny_twin import constants as C
    from canny_twin.model import build_model
    from canny_twin.mount import design_mount

    model = build_model(floor=args.floor)
    print(f"bodies {model.nbody}  dofs {model.nv}  actuators {model.nu}  sensors {model.nsensor}")
    print(f"timestep {model.opt.timestep} s, control {C.CONTROL_HZ:.0f} Hz")
    print(f"mount: {design_mount()}")
    return 0


GENERATORS = {"force": "canny_twin.force_data"}  # dataset kind -> module with main(argv)


def cmd_generate(args: argparse.Namespace) -> int:
    import importlib

    return int(importlib.import_module(GENERATORS[args.kind]).main(args.rest) or 0)


def build_parser() -> argparse.ArgumentParser:
    from canny_twin.floors import FLOORS

    parser = argparse.ArgumentParser(prog="canny-twin", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="the main job: data, training, evaluation, report")
    add_reproduce_arguments(rep)
    rep.set_defaults(func=cmd_reproduce)
    rpl = sub.add_parser("replay", help="write a rerun replay of the demo episode")
    rpl.add_argument("--floor", choices=list(FLOORS), default="vinyl")
    rpl.add_argument("--seconds", type=float, default=14.0)
    rpl.add_argument("--seed", type=int, default=0)
    rpl.add_argument("--out", type=Path, required=True, help="the .rrd file to write")
    rpl.set_defaults(func=cmd_replay)
    gen = sub.add_parser("generate", help="generate a dataset (force: the Table 3.1 suite)",
                         add_help=False)  # fmt: skip
    gen.add_argument("kind", choices=list(GENERATORS))
    gen.add_argument("rest", nargs=argparse.REMAINDER, help="the generator's own arguments")
    gen.set_defaults(func=cmd_generate)
    info = sub.add_parser("info", help="print the model's key figures")
    info.add_argument("--floor", choices=list(FLOORS), default="vinyl")
    info.set_defaults(func=cmd_info)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
