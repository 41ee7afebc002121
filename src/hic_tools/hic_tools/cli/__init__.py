"""``scripts/hic``: the user's commands, one module each, registered here in one place.

A command module has ``register(subparsers)``; an import error in one is an error, not a
missing command.
"""

from __future__ import annotations

import argparse
import sys

from hic_tools.analysis import stability_cmd, sweep
from hic_tools.bags import check, plot, repair, replay
from hic_tools.cli import demo, docs, param
from hic_tools.supervisor import run
from hic_tools.view import command as view

COMMANDS = (run, param, docs, plot, demo, check, replay, repair, stability_cmd, sweep, view)
"""The command modules, in ``hic --help`` order."""


def build_parser() -> argparse.ArgumentParser:
    """The ``hic`` command's parser, every command registered."""
    parser = argparse.ArgumentParser(prog="hic", description="hic: Hierarchical Impedance Control on ROS 2")
    sub = parser.add_subparsers(dest="command", required=True)
    for module in COMMANDS:
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
