"""``binpick scene --objects N --seed S [--models A,B] -o FILE``: write a random pile spec (mixed cylinders and
pillars, or the given parts of the catalogue)."""

from __future__ import annotations

import argparse

from cli.stack import add_catalogue_arguments, catalogue_from_args

__all__ = ["add_scene_parser"]


def add_scene_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("scene", help="write a seeded random pile scene spec (JSON) for binpick run")
    p.add_argument("--objects", type=int, default=10, help="number of objects")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("-o", "--output", required=True, help="the JSON file to write")
    add_catalogue_arguments(p)
    p.set_defaults(func=cmd_scene)


def cmd_scene(args: argparse.Namespace) -> int:
    from sim.scene import write_random_scene

    _, _, models = catalogue_from_args(args)  # the models checked against the catalogue
    scene = write_random_scene(args.objects, args.seed, args.output, models)
    counts = scene.pile.counts if scene.pile else {}
    print(f"wrote {args.output}: scene '{scene.name}', {sum(counts.values())} objects "
          f"({', '.join(f'{n} {k}' for k, n in counts.items())})")
    return 0
