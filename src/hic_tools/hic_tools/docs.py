"""``hic docs``: the README's parameter tables, generated from the nodes' schemas."""

from __future__ import annotations

import argparse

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


def cmd_docs(args: argparse.Namespace) -> int:
    print(parameter_tables(), end="")
    return 0


def register(sub) -> None:
    p = sub.add_parser("docs", help="print the parameter tables (the README's, from the schemas)")
    p.set_defaults(func=cmd_docs)
