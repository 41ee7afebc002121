"""``scripts/hic``: the user's commands, one module each, registered here in one place.

A command module has ``register(subparsers)``; an import error in one is an error, not a
missing command. A command line that names a command imports only that command's module (a
``hic param`` or ``hic run`` does not load the analysis' and the bag tools' libraries); ``hic``
alone, ``hic --help`` or an unknown command registers them all, for the full list.
"""

from __future__ import annotations

import argparse
import importlib
import sys

COMMANDS = {"run": "hic_tools.supervisor.run", "param": "hic_tools.cli.param", "docs": "hic_tools.cli.docs",
            "plot": "hic_tools.bags.plot", "demo": "hic_tools.cli.demo", "check": "hic_tools.bags.check",
            "replay": "hic_tools.bags.replay", "bag": "hic_tools.bags.repair",
            "stability": "hic_tools.analysis.stability_cmd", "sweep": "hic_tools.analysis.sweep",
            "view": "hic_tools.view.command"}
"""Each command's name and the module that registers it, in ``hic --help`` order."""


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The ``hic`` command's parser: every command registered, or only the one named ``only``."""
    parser = argparse.ArgumentParser(prog="hic", description="hic: Hierarchical Impedance Control on ROS 2")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, module in COMMANDS.items():
        if only is None or name == only:
            importlib.import_module(module).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = build_parser(argv[0] if argv and argv[0] in COMMANDS else None).parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
