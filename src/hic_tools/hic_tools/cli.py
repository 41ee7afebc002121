"""``scripts/hic``: the user's commands, one module each, registered here in one place.

A command module has ``register(subparsers)``; an import error in one is an error, not a
missing command.
"""

from __future__ import annotations

import argparse
import sys

from . import check, demo, docs, param, plot, replay, run, stability_cmd, sweep, view

COMMANDS = (run, param, docs, plot, demo, check, replay, stability_cmd, sweep, view)
"""The command modules, in ``hic --help`` order."""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="hic", description="hic: Hierarchical Impedance Control on ROS 2")
    sub = parser.add_subparsers(dest="command", required=True)
    for module in COMMANDS:
        module.register(sub)
    args = parser.parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
