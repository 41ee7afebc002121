"""Parameter schemas: one per node, the single source for declaration, validation and docs.

A :class:`Param` says name, type, default, unit, bounds and description. ``declare(node, schema)``
declares them all with ``ParameterDescriptor`` (ranges for scalars, read-only where set);
``markdown_table(schema)`` renders the README's table. Importing this module does not import
rclpy: the schema stays usable by pure code and docs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

__all__ = ["Param", "declare", "check_value", "markdown_table", "values_of"]


@dataclass(frozen=True)
class Param:
    name: str
    type: str  # "double", "int", "bool", "string", "double[]", "string[]"
    default: Any
    unit: str
    description: str
    min: float | None = None
    max: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False


def check_value(p: Param, value: Any) -> str | None:
    """The reason ``value`` is invalid for ``p``, or None when it is valid."""
    if p.type in ("double", "int"):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"{p.name}: expected a number"
        if not math.isfinite(value):
            return f"{p.name}: must be finite"
        if p.min is not None and value < p.min:
            return f"{p.name}: {value} is below the minimum {p.min} {p.unit}".rstrip()
        if p.max is not None and value > p.max:
            return f"{p.name}: {value} is above the maximum {p.max} {p.unit}".rstrip()
    elif p.type == "double[]":
        try:
            vals = [float(x) for x in value]
        except (TypeError, ValueError):
            return f"{p.name}: expected a list of numbers"
        if not all(math.isfinite(x) for x in vals):
            return f"{p.name}: contains NaN or inf"
        if p.min is not None and any(x < p.min for x in vals):
            return f"{p.name}: values must be >= {p.min}"
    elif p.type == "string" and p.choices and value not in p.choices:
        return f"{p.name}: '{value}' is not one of {list(p.choices)}"
    return None


def _descriptor(p: Param):
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

    types = {"double": ParameterType.PARAMETER_DOUBLE, "int": ParameterType.PARAMETER_INTEGER,
             "bool": ParameterType.PARAMETER_BOOL, "string": ParameterType.PARAMETER_STRING,
             "double[]": ParameterType.PARAMETER_DOUBLE_ARRAY, "string[]": ParameterType.PARAMETER_STRING_ARRAY}
    text = p.description + (f" [{p.unit}]" if p.unit else "")
    if p.choices:
        text += f" One of: {', '.join(p.choices)}."
    d = ParameterDescriptor(name=p.name, type=types[p.type], description=text, read_only=p.read_only)
    if p.type == "double" and p.min is not None and p.max is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(p.min), to_value=float(p.max), step=0.0)]
    if p.type == "int" and p.min is not None and p.max is not None:
        d.integer_range = [IntegerRange(from_value=int(p.min), to_value=int(p.max), step=1)]
    return d


def declare(node, schema: Sequence[Param], defaults: dict[str, Any] | None = None) -> dict[str, Any]:
    """Declare every parameter of ``schema`` on ``node``; return their current values.

    ``defaults`` overrides schema defaults that depend on something known only at run time
    (the controller's gains depend on the robot). An empty double[] is declared typed.
    """
    from rclpy.exceptions import ParameterUninitializedException
    from rclpy.parameter import Parameter

    defaults = defaults or {}
    for p in schema:
        default = defaults.get(p.name, p.default)
        empty_type = None
        if p.type == "double[]":
            default = [float(x) for x in default] if len(default) else Parameter.Type.DOUBLE_ARRAY
            empty_type = Parameter.Type.DOUBLE_ARRAY
        elif p.type == "string[]":
            default = list(default) if len(default) else Parameter.Type.STRING_ARRAY
            empty_type = Parameter.Type.STRING_ARRAY
        node.declare_parameter(p.name, default, _descriptor(p))
        if empty_type is not None:
            try:
                node.get_parameter(p.name).value
            except ParameterUninitializedException:
                # An empty array cannot be a declared default (rclpy infers bytes): declare it typed,
                # then set it to [] so that every parameter service (get, list, ros2 param) answers.
                node.set_parameters([Parameter(p.name, empty_type, [])])
    return values_of(node, schema)


def values_of(node, schema: Sequence[Param]) -> dict[str, Any]:
    from rclpy.exceptions import ParameterUninitializedException

    out = {}
    for p in schema:
        try:
            v = node.get_parameter(p.name).value
        except ParameterUninitializedException:
            v = None
        if p.type == "double[]":
            v = [] if v is None else [float(x) for x in v]
        elif p.type == "string[]":
            v = [] if v is None else list(v)
        out[p.name] = v
    return out


def markdown_table(schema: Sequence[Param]) -> str:
    rows = ["| parameter | type | default | unit | range | description |", "| --- | --- | --- | --- | --- | --- |"]
    for p in schema:
        rng = ""
        if p.choices:
            rng = " \\| ".join(p.choices)
        elif p.min is not None or p.max is not None:
            rng = f"[{'' if p.min is None else p.min}, {'' if p.max is None else p.max}]"
        default = "(robot default)" if p.type == "double[]" and not p.default else p.default
        desc = p.description + (" (read-only)" if p.read_only else "")
        rows.append(f"| `{p.name}` | {p.type} | `{default}` | {p.unit} | {rng} | {desc} |")
    return "\n".join(rows)
