"""The ``canny-twin`` command line: the main reproduction job, replays and datasets.

    canny-twin reproduce [--full] [--out runs/reproduce]   generate, train, evaluate, report
    canny-twin replay [--floor stone] [--seconds 14] --out demo.rrd
    canny-twin generate force [--out data/force] [--sets all] [--scale 1]   Table 3.1 suite
    canny-twin generate collision [--out data/collision] [--examples 200000]   Sec. 4.4.1 data
    canny-twin info                                        the model's key figures

``reproduce`` runs every stage on a quick default that finishes in minutes: the model on each
floor preset (weight at rest), a demo episode with its rerun replay, the simulation-speed
benchmark, the chapter-3 force filters, and chapter 5 (IRL on the study's real demonstrations,
then simulated participants in the twin). It writes the benchmarks' JSON and PNGs to
``<out>/results/`` (``results/`` in the repository holds the full runs) and ``<out>/report.md``,
which puts the thesis' figures beside ours. Each chapter adds its stage to ``STAGES``.

``generate <kind> ...`` hands the rest of the command line to the generator's own ``main``
(``canny-twin generate force --help`` lists its options); the kinds are :data:`GENERATORS`.

Arguments are checked when they are parsed, by the ``type=`` functions of
:mod:`canny_twin.cli_args`, the same ones for every subcommand: a bad one ends the command with
one line naming it and what is allowed, exit code 2. Seeds are integers >= 0, worker counts
>= 1, durations and scales finite and > 0, name lists (``--sets``) non-empty and known.

Output paths, one rule for every subcommand:

- a file output (``replay --out demo.rrd``) may exist and is then replaced; its missing parent
  folders are created; it must carry its format's suffix (``.rrd`` for replays);
- an output folder (``generate ... --out``, ``reproduce --out``) is created, with its parents,
  if missing, and added to if it exists;
- an existing path of the wrong kind (a folder where a file is expected, a file where a folder
  is, or a file among the parents) or a location this process cannot write to is an error
  naming the argument, before anything runs.
"""

from __future__ import annotations

import argparse
import sys

from canny_twin.cli_args import make_parent, non_negative_int, output_file, positive_float
from canny_twin.reproduce import add_arguments as add_reproduce_arguments
from canny_twin.reproduce import cmd_reproduce


def cmd_replay(args: argparse.Namespace) -> int:
    from canny_twin.replay.demo import run_demo

    summary = run_demo(floor=args.floor, seconds=args.seconds, seed=args.seed,
                       replay_path=make_parent(args.out))  # fmt: skip
    print(f"wrote {summary.replay}: {summary.steps} steps on {summary.floor}")
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    from canny_twin.robot import constants as C
    from canny_twin.robot.model import build_model
    from canny_twin.robot.mount import design_mount

    model = build_model(floor=args.floor)
    print(f"bodies {model.nbody}  dofs {model.nv}  actuators {model.nu}  sensors {model.nsensor}")
    print(f"timestep {model.opt.timestep} s, control {C.CONTROL_HZ:.0f} Hz")
    print(f"mount: {design_mount()}")
    return 0


def _generate_force(argv: list[str]) -> int | None:
    from canny_twin.data import force_data

    return force_data.main(argv)


def _generate_collision(argv: list[str]) -> int | None:
    from canny_twin.data import collision_data

    return collision_data.main(argv)


def _generate_contact_types(argv: list[str]) -> int | None:
    from canny_twin.data import contact_types

    return contact_types.main(argv)


def _generate_hand_presses(argv: list[str]) -> int | None:
    from canny_twin.data import hand_presses

    return hand_presses.main(argv)


def _generate_mobility_aids(argv: list[str]) -> int | None:
    from canny_twin.data import mobility_aids

    return mobility_aids.main(argv)


GENERATORS = {  # dataset kind -> its generator's main(argv), imported when called
    "force": _generate_force,
    "collision": _generate_collision,
    "contact-types": _generate_contact_types,
    "hand-presses": _generate_hand_presses,
    "mobility-aids": _generate_mobility_aids,
}
GENERATOR_HELP = {
    "force": "the force datasets of thesis Table 3.1 (HDF5 + JSON manifest per set)",
    "collision": "collision examples and maps of Sec. 4.4.1 in furnished rooms (HDF5 + manifest)",
    "contact-types": "labelled contact events: collision, push, lean, nothing (HDF5 + manifest)",
    "hand-presses": "the hallway's hands pressing a yielding shell, chapter 3's format (HDF5)",
    "mobility-aids": "RGB-D frames of people with mobility aids, Sec. 2.4.1 (COCO JSON + PNGs)",
}


def cmd_generate(args: argparse.Namespace) -> int:
    return int(GENERATORS[args.kind](args.rest) or 0)


def build_parser() -> argparse.ArgumentParser:
    from canny_twin.robot.floors import FLOORS

    parser = argparse.ArgumentParser(prog="canny-twin", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="the main job: data, training, evaluation, report")
    add_reproduce_arguments(rep)
    rep.set_defaults(func=cmd_reproduce)
    rpl = sub.add_parser("replay", help="write a rerun replay of the demo episode")
    rpl.add_argument("--floor", choices=list(FLOORS), default="vinyl")
    rpl.add_argument("--seconds", type=positive_float, default=14.0, help="episode length, s")
    rpl.add_argument("--seed", type=non_negative_int, default=0, help="episode seed (>= 0)")
    rpl.add_argument("--out", type=output_file(".rrd"), required=True,
                     help="the .rrd file to write (missing folders are created)")  # fmt: skip
    rpl.set_defaults(func=cmd_replay)
    gen = sub.add_parser(
        "generate",
        help="generate a dataset: " + ", ".join(GENERATORS),
        description="Generate a dataset. `canny-twin generate KIND --help` lists KIND's options.",
    )
    kinds = gen.add_subparsers(dest="kind", required=True, metavar="KIND")
    for kind, text in GENERATOR_HELP.items():
        # no options of its own: the generator's main() parses the rest (its --help included)
        kinds.add_parser(kind, help=text, add_help=False)
    gen.set_defaults(func=cmd_generate)
    info = sub.add_parser("info", help="print the model's key figures")
    info.add_argument("--floor", choices=list(FLOORS), default="vinyl")
    info.set_defaults(func=cmd_info)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    # argparse.REMAINDER cannot take a generator's options when they come first (`generate force
    # --out x`), so the generators' arguments are the ones no parser here knows
    args, rest = parser.parse_known_args(argv)
    if args.command == "generate":
        args.rest = rest
    elif rest:
        parser.error(f"unrecognized arguments: {' '.join(rest)}")
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
