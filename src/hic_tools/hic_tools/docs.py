"""``hic docs``: the README's parameter tables, generated from the nodes' schemas."""

from __future__ import annotations

import argparse
import pathlib

__all__ = ["parameter_tables", "schemas", "register"]


def schemas():
    """Every node's schema, in the README's order."""
    from hic_controller.parameters import SCHEMA as CONTROLLER
    from hic_sim.parameters import DISTURBANCE_SCHEMA, SIM_SCHEMA

    from .parameters import RECORDER_SCHEMA

    return (SIM_SCHEMA, CONTROLLER, DISTURBANCE_SCHEMA, RECORDER_SCHEMA)




def parameter_tables() -> str:
    """The README's parameter tables (between its ``parameters:begin`` and ``:end`` markers)."""
    return "\n".join(f"### `{schema.node}`\n\n{schema.markdown_table()}\n" for schema in schemas())


BEGIN, END = "<!-- parameters:begin -->\n", "<!-- parameters:end -->"


def with_tables(readme: str) -> str:
    """``readme`` with its parameter block replaced by the current tables."""
    if BEGIN not in readme or END not in readme:
        raise SystemExit(f"hic docs: no '{BEGIN.strip()}' ... '{END}' block to write into")
    head, rest = readme.split(BEGIN, 1)
    return head + BEGIN + parameter_tables() + END + rest.split(END, 1)[1]


def cmd_docs(args: argparse.Namespace) -> int:
    if args.write:
        path = pathlib.Path(args.write)
        path.write_text(with_tables(path.read_text()))
        print(f"wrote the parameter tables into {path}")
        return 0
    print(parameter_tables(), end="")
    return 0


def register(sub) -> None:
    p = sub.add_parser("docs", help="print the parameter tables (the README's, from the schemas)")
    p.add_argument("--write", metavar="README", help="replace the tables in this file instead of printing them")
    p.set_defaults(func=cmd_docs)
