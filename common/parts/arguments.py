"""The --catalogue and --models flags every command that starts a stack or benches parts shares (as
``common.bus_config.add_bus_arguments`` is for the bus), and their one check at start."""

from __future__ import annotations

import argparse

__all__ = ["add_catalogue_arguments", "catalogue_from_args"]


def add_catalogue_arguments(p: argparse.ArgumentParser) -> None:
    """--catalogue and --models, for the commands that start a stack or run a bench on parts."""
    p.add_argument("--catalogue", default=None, metavar="DIR",
                   help="the parts catalogue every service reads (a directory that binpick part add writes, or a "
                   "catalogue JSON file); default: $BINPICK_CATALOGUE, else ./parts if it exists, else the "
                   "built-in cylinder and square pillar")
    p.add_argument("--models", default=None, metavar="A,B",
                   help="the parts in the bin, which the cell looks for (catalogue ids, comma separated); "
                   "default: the cell's configured ones")


def catalogue_from_args(args: argparse.Namespace):
    """(catalogue, its absolute path or None, the --models tuple or None), checked once: an unknown path or
    model is a one-line error before anything starts."""
    from common.parts.catalogue import open_catalogue

    models = tuple(m.strip() for m in args.models.split(",") if m.strip()) if getattr(args, "models", None) \
        else None
    cat, path = open_catalogue(getattr(args, "catalogue", None), models)
    return cat, path, models
