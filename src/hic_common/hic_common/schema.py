"""Parameter schemas in the manner of generate_parameter_library, in pure Python (no rclpy).

A node's schema (its package's ``parameters.py``) is a :class:`Schema` of :class:`Param`: name,
:class:`PType`, default, unit, bounds or choices, ``size`` and a per-parameter ``validator``,
read-only flag and description. It is the single source for

- declaration on the node (:mod:`hic_common.ros_params` turns each into a ``ParameterDescriptor``),
- validation, at start and on every set (:meth:`Schema.validate`),
- the documentation's tables (docs/parameters.md, :meth:`Schema.markdown_table`, ``scripts/hic docs``),
- a frozen, typed values object (:meth:`Schema.values`): ``values.ee_stiffness`` instead of a
  string-keyed dict; ``values.replace(ee_stiffness=(200.0, 200.0))`` for a candidate set.

``size`` is a small expression over run-time sizes (``nv`` joints, ``dim`` task dimension)
checked once they are known: ``"3"``, ``"nv"``, ``"0|nv"`` (empty or one per joint),
``"dim|dim^2"`` (a diagonal or a full row-major matrix). Integers given for a double (or a
double array) are accepted as the double they mean. A ``map<double>`` parameter NAME is the
set of sub-parameters ``NAME.<key>`` (YAML: a mapping under NAME), e.g. a position per joint name.
"""

from __future__ import annotations

import dataclasses
import difflib
import enum
import math
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from .errors import ConfigError

__all__ = ["PType", "Param", "Schema", "ParamValues", "closest"]


class PType(str, enum.Enum):
    """A parameter's ROS type (the ``rcl_interfaces/ParameterType`` it is declared with)."""

    DOUBLE = "double"
    INT = "int"
    BOOL = "bool"
    STRING = "string"
    DOUBLE_ARRAY = "double[]"
    STRING_ARRAY = "string[]"
    # maps: sub-parameters NAME.<key>, one value of the item type each (YAML: a mapping under NAME)
    DOUBLE_MAP = "map<double>"
    STRING_MAP = "map<string>"
    STRING_ARRAY_MAP = "map<string[]>"

    @property
    def is_array(self) -> bool:
        return self in (PType.DOUBLE_ARRAY, PType.STRING_ARRAY)

    @property
    def is_map(self) -> bool:
        return self in _MAP_ITEM

    @property
    def item(self) -> PType:
        """The type of a map's values."""
        return _MAP_ITEM[self]


_MAP_ITEM = {PType.DOUBLE_MAP: PType.DOUBLE, PType.STRING_MAP: PType.STRING,
             PType.STRING_ARRAY_MAP: PType.STRING_ARRAY}

Validator = Callable[[Any], "str | None"]
"""A per-parameter rule: the reason a (type-checked) value is refused, or None."""


@dataclass(frozen=True)
class Param:
    """One parameter. ``unit`` in brackets style (``N/m``); ``default_doc`` says what an empty
    or run-time default means in the docs (``[] = hold the first posture``)."""

    name: str
    type: PType
    default: Any
    unit: str = ""
    description: str = ""
    min: float | None = None
    max: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False
    size: str | None = None
    validator: Validator | None = None
    default_doc: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "type", PType(self.type))
        if self.type.is_array:
            object.__setattr__(self, "default", tuple(self.default))
        if self.type.is_map:
            object.__setattr__(self, "default", MappingProxyType(dict(self.default)))

    # ---------------------------------------------------------------- one value
    def coerce(self, value: Any) -> Any:
        """``value`` as this parameter's Python type (tuples for arrays); ConfigError if it is not one.

        An integer is accepted for a double, and integers inside a double array, as the doubles
        they mean (YAML's ``0`` in ``[4.71, 0, 1.8]``).
        """
        t = self.type
        if t is PType.DOUBLE:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(self.name, f"expected a number, got {value!r}")
            return float(value)
        if t is PType.INT:
            if isinstance(value, bool) or not isinstance(value, int):
                if isinstance(value, float) and value.is_integer():
                    return int(value)
                raise ConfigError(self.name, f"expected an integer, got {value!r}")
            return int(value)
        if t is PType.BOOL:
            if not isinstance(value, bool):
                raise ConfigError(self.name, f"expected true or false, got {value!r}")
            return value
        if t is PType.STRING:
            if not isinstance(value, str):
                hint = (" (YAML and ROS read an unquoted on/off/yes/no/true/false as a boolean: quote the word)"
                        if isinstance(value, bool) else "")
                raise ConfigError(self.name, f"expected a string, got {value!r}{hint}")
            return value
        if t.is_map:
            if not isinstance(value, Mapping):
                raise ConfigError(self.name, f"expected a mapping ({self.name}.<name>: value), got {value!r}")
            empty = () if t.item.is_array else None
            return MappingProxyType({str(k): Param(f"{self.name}.{k}", t.item, empty).coerce(x)
                                     for k, x in value.items()})
        if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            raise ConfigError(self.name, f"expected a list, got {value!r}")
        items = list(value)
        if t is PType.DOUBLE_ARRAY:
            if any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in items):
                raise ConfigError(self.name, f"expected a list of numbers, got {items!r}")
            return tuple(float(x) for x in items)
        if any(not isinstance(x, str) for x in items):
            raise ConfigError(self.name, f"expected a list of strings, got {items!r}")
        return tuple(items)

    def check(self, value: Any, sizes: Mapping[str, int] | None = None) -> Any:
        """The coerced value once bounds, choices, size and validator accept it; else ConfigError."""
        value = self.coerce(value)
        unit = f" {self.unit}" if self.unit else ""
        numbers: Iterable[float] = ()
        if self.type in (PType.DOUBLE, PType.INT):
            numbers = (value,)
        elif self.type is PType.DOUBLE_ARRAY:
            numbers = value
        elif self.type is PType.DOUBLE_MAP:
            numbers = tuple(value.values())
        for x in numbers:
            if not math.isfinite(x):
                raise ConfigError(self.name, "contains NaN or inf" if self.type.is_array else "must be finite")
            if self.min is not None and x < self.min:
                raise ConfigError(self.name, f"{x:g} is below the minimum {self.min:g}{unit}")
            if self.max is not None and x > self.max:
                raise ConfigError(self.name, f"{x:g} is above the maximum {self.max:g}{unit}")
        if self.choices:
            for x in (value if self.type.is_array else (value,)):
                if x not in self.choices:
                    raise ConfigError(self.name, f"'{x}' is not one of {list(self.choices)}")
        if self.size is not None:
            allowed = self.allowed_sizes(sizes or {})
            if allowed is not None and len(value) not in allowed:
                raise ConfigError(self.name, f"expected {' or '.join(str(n) for n in sorted(allowed))} values "
                                             f"({self.size}), got {len(value)}")
        if self.validator is not None:
            reason = self.validator(value)
            if reason:
                raise ConfigError(self.name, reason)
        return value

    def allowed_sizes(self, sizes: Mapping[str, int]) -> set[int] | None:
        """The lengths ``size`` allows with these run-time sizes; None while a symbol is unknown."""
        out: set[int] = set()
        for raw in (self.size or "").split("|"):
            alt = raw.strip()
            power = 1
            if alt.endswith("^2"):
                alt, power = alt[:-2], 2
            if alt.isdigit():
                n = int(alt)
            elif alt in sizes:
                n = sizes[alt]
            else:
                return None
            out.add(n ** power)
        return out

    # ---------------------------------------------------------------- docs
    def doc_default(self) -> str:
        if self.default_doc:
            return self.default_doc
        if self.type.is_array:
            return "[" + ", ".join(_fmt(x) for x in self.default) + "]"
        if self.type.is_map:
            return "{" + ", ".join(f"{k}: {_fmt(x)}" for k, x in self.default.items()) + "}"
        return f"{_fmt(self.default)}"

    def doc_range(self) -> str:
        if self.choices:
            return " \\| ".join(c if c else "''" for c in self.choices)
        if self.min is not None or self.max is not None:
            return f"[{'' if self.min is None else _fmt(self.min)}, {'' if self.max is None else _fmt(self.max)}]"
        return ""


def _fmt(x: Any) -> str:
    if isinstance(x, str):
        return f"'{x}'" if x == "" else x
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, float):
        return f"{x:g}"
    return str(x)


class ParamValues:
    """Base of a schema's frozen values class (made by :class:`Schema`): attribute access,
    ``replace`` for a candidate set, ``as_dict`` for messages and bags."""

    __slots__ = ()

    def replace(self, **changes: Any) -> ParamValues:
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]

    def as_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}  # type: ignore[arg-type]

    def __getitem__(self, name: str) -> Any:  # values["name"] for code that iterates names
        return getattr(self, name)


_PY_TYPES = {PType.DOUBLE: float, PType.INT: int, PType.BOOL: bool, PType.STRING: str,
             PType.DOUBLE_ARRAY: "tuple[float, ...]", PType.STRING_ARRAY: "tuple[str, ...]",
             PType.DOUBLE_MAP: "Mapping[str, float]", PType.STRING_MAP: "Mapping[str, str]",
             PType.STRING_ARRAY_MAP: "Mapping[str, tuple[str, ...]]"}


class Schema:
    """A node's parameters (see the module docstring).

    ``check`` validates the set as a whole once every parameter passed its own rules (gains
    that must be SPD together, lengths that depend on the robot): it raises ConfigError (or
    another :class:`~hic_common.errors.HicError`) and may return an object built from the
    values (the controller's law), which :mod:`hic_common.ros_params` hands to the node.
    """

    def __init__(self, node: str, params: Sequence[Param]) -> None:
        self.node = node
        self.params: tuple[Param, ...] = tuple(params)
        self.by_name: dict[str, Param] = {p.name: p for p in self.params}
        if len(self.by_name) != len(self.params):
            raise ValueError(f"schema of {node}: duplicate parameter names")
        cls_name = "".join(part.title() for part in node.split("_")) + "Values"
        self.values_class: type[ParamValues] = dataclasses.make_dataclass(
            cls_name, [(p.name, _PY_TYPES[p.type]) for p in self.params], bases=(ParamValues,), frozen=True,
            slots=True)

    def __iter__(self) -> Iterator[Param]:
        return iter(self.params)

    def __len__(self) -> int:
        return len(self.params)

    def __getitem__(self, name: str) -> Param:
        return self.by_name[name]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.by_name)

    def unknown(self, name: str, node: str | None = None) -> ConfigError:
        """The error for a parameter this node (``node``: its running name, default the schema's) does not
        have, with the closest names."""
        hint = closest(name, self.names)
        return ConfigError(name, f"node '{node or self.node}' has no parameter '{name}'"
                                 + (f" (did you mean {hint}?)" if hint else
                                    f" (its parameters: {', '.join(self.names)})"))

    def validate(self, values: Mapping[str, Any], sizes: Mapping[str, int] | None = None,
                 defaults: Mapping[str, Any] | None = None) -> ParamValues:
        """The frozen values of ``values`` (missing names take ``defaults``, then the schema's),
        every parameter checked; ConfigError naming the first refused (or unknown) one."""
        for name in values:
            if name not in self.by_name:
                raise self.unknown(name)
        out = {}
        for p in self.params:
            if p.name in values:
                raw = values[p.name]
            elif defaults is not None and p.name in defaults:
                raw = defaults[p.name]
            else:
                raw = p.default
            out[p.name] = p.check(raw, sizes)
        return self.values_class(**out)

    def defaults(self, defaults: Mapping[str, Any] | None = None) -> ParamValues:
        return self.validate({}, None, defaults)

    def markdown_table(self) -> str:
        rows = ["| parameter | type | default | unit | range | size | description |",
                "| --- | --- | --- | --- | --- | --- | --- |"]
        for p in self.params:
            desc = p.description + (" (read-only)" if p.read_only else "")
            default = p.default_doc or f"`{p.doc_default()}`"  # prose says what a run-time default means
            size = (p.size or "").replace("|", " \\| ")
            rows.append(f"| `{p.name}` | {p.type.value} | {default} | {p.unit} | {p.doc_range()} | {size} | {desc} |")
        return "\n".join(rows)


def closest(name: str, candidates: Iterable[str], n: int = 3) -> str:
    """'a', 'a or b' ...: the candidates closest to a misspelt ``name`` ('' when none is close)."""
    near = difflib.get_close_matches(name, list(candidates), n=n, cutoff=0.6)
    quoted = [f"'{c}'" for c in near]
    return " or ".join(quoted)
