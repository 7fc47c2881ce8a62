"""``shoulder-stability``: the command-line interface of shoulder_ros.

Each subcommand lives in its own module under :mod:`shoulder_ros.commands`, exposing
``add_parser(subparsers)`` (which registers the subcommand and sets ``func``) and the function
that runs it. Modules are imported only when their subcommand is used, so ``--help`` and the
offline commands do not import ROS.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from . import __version__

#: subcommand name -> module under shoulder_ros.commands
COMMANDS = {
    "simulate": "simulate",
    "demo": "demo",
    "bag": "bag",
    "bench": "bench",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="shoulder-stability",
        description="Glenohumeral stability estimation with the six-muscle shoulder model: simulate "
                    "motions, run the live demo, process and replay bags, benchmark.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module in COMMANDS.items():
        try:
            mod = importlib.import_module(f"shoulder_ros.commands.{module}")
        except ModuleNotFoundError as err:
            if err.name != f"shoulder_ros.commands.{module}":
                raise
            continue  # subcommand not available in this build
        mod.add_parser(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
