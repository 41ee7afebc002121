"""A :class:`~hic_common.schema.Schema` on an rclpy node: declared, validated at start and on every set.

:class:`NodeParameters` is the one helper every hic node uses (what generate_parameter_library's
generated ``ParamListener`` is to a C++ controller):

- declares every parameter with its ``ParameterDescriptor`` (type, description with unit and
  choices, ranges for scalars, read-only),
- refuses an override the schema does not have (rcl itself ignores them silently: a typo in a
  config would run with the default) with the closest names,
- validates the whole set at construction (raising :class:`~hic_common.errors.ConfigError`, which
  the node runner turns into exit code 2) and on every ``set_parameters``: each parameter by its
  own rules, then the set by the node's ``check`` (which may build what the values configure,
  e.g. the control law). A refused set keeps the old values and answers the reason.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Generic, TypeVar

from .errors import ConfigError, HicError
from .schema import Param, ParamValues, PType, Schema

__all__ = ["NodeParameters", "ParameterizedNode", "early_value", "early_values", "ROS_OWN_PARAMETERS"]

T = TypeVar("T")

ROS_OWN_PARAMETERS = ("use_sim_time", "start_type_description_service")
"""Parameters rclpy declares on every node: never refused as unknown."""


def _descriptor(p: Param):
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

    types = {PType.DOUBLE: ParameterType.PARAMETER_DOUBLE, PType.INT: ParameterType.PARAMETER_INTEGER,
             PType.BOOL: ParameterType.PARAMETER_BOOL, PType.STRING: ParameterType.PARAMETER_STRING,
             PType.DOUBLE_ARRAY: ParameterType.PARAMETER_DOUBLE_ARRAY,
             PType.STRING_ARRAY: ParameterType.PARAMETER_STRING_ARRAY}
    text = p.description + (f" [{p.unit}]" if p.unit else "")
    if p.choices:
        text += f" One of: {', '.join(c or repr(c) for c in p.choices)}."
    if p.size:
        text += f" Size: {p.size}."
    d = ParameterDescriptor(name=p.name, type=types[p.type], description=text, read_only=p.read_only)
    if p.type is PType.DOUBLE and p.min is not None and p.max is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(p.min), to_value=float(p.max), step=0.0)]
    if p.type is PType.INT and p.min is not None and p.max is not None:
        d.integer_range = [IntegerRange(from_value=int(p.min), to_value=int(p.max), step=1)]
    return d


def _ros_value(p: Param, value: Any) -> Any:
    """A value as rclpy declares it: a typed empty array, floats for doubles given as integers."""
    from rclpy.parameter import Parameter

    if p.type is PType.DOUBLE_ARRAY:
        return [float(x) for x in value] if len(value) else Parameter.Type.DOUBLE_ARRAY
    if p.type is PType.STRING_ARRAY:
        return list(value) if len(value) else Parameter.Type.STRING_ARRAY
    if p.type is PType.DOUBLE:
        return float(value)
    return value


def _fix_override_type(node, p: Param) -> bool:
    """An integer override of a double (``dt: 1``, ``[0, 1.5]``) as the double it means; YAML's ``[]``
    as the empty array of the parameter's type.

    rclpy refuses such an override at declaration with a bare InvalidParameterTypeException.
    """
    from rclpy.parameter import Parameter

    ov = node._parameter_overrides.get(p.name)
    if ov is None:
        return False
    if p.type.is_array and (ov.type_ is Parameter.Type.NOT_SET or (ov.value is not None and len(ov.value) == 0)):
        # YAML's [] (rcl cannot type an empty list: it arrives unset): declared with its default, then set
        # to [] directly (rclpy types an empty override as a byte array and refuses it)
        del node._parameter_overrides[p.name]
        return True
    elif p.type is PType.DOUBLE and ov.type_ is Parameter.Type.INTEGER:
        node._parameter_overrides[p.name] = Parameter(p.name, Parameter.Type.DOUBLE, float(ov.value))
    elif p.type is PType.DOUBLE_ARRAY and ov.type_ is Parameter.Type.INTEGER_ARRAY:
        node._parameter_overrides[p.name] = Parameter(p.name, Parameter.Type.DOUBLE_ARRAY,
                                                      [float(x) for x in ov.value])
    return False


def _map_overrides(node, p: Param) -> dict[str, Any]:
    """The overrides ``NAME.<key>`` of a map parameter, by key."""
    prefix = p.name + "."
    return {k[len(prefix):]: ov.value for k, ov in node._parameter_overrides.items() if k.startswith(prefix)}


def early_value(node, p: Param) -> Any:
    """A parameter's value from the node's overrides (or its default) before it is declared.

    For the read-only parameters that decide the rest (the robot decides the gains' defaults).
    """
    if p.type.is_map:
        return p.check({**p.default, **_map_overrides(node, p)})
    ov = node._parameter_overrides.get(p.name)
    return p.check(p.default if ov is None else ov.value)


def early_values(node, schema: Schema) -> ParamValues:
    """The validated values of a (sub-)schema from the node's overrides, before declaration."""
    return schema.validate({p.name: early_value(node, p) for p in schema})


class NodeParameters(Generic[T]):
    """Declares ``schema`` on ``node`` and keeps its validated values (see the module docstring).

    ``defaults`` replace schema defaults known only at run time (per-robot gains); ``sizes``
    the run-time sizes of ``size`` rules (``nv``, ``dim``); ``check(values)`` validates the set
    and returns what it builds (kept in :attr:`built`); ``on_change(old, new, built)`` runs
    after an accepted set.
    """

    def __init__(self, node, schema: Schema, *, defaults: Mapping[str, Any] | None = None,
                 sizes: Mapping[str, int] | None = None, check: Callable[[ParamValues], T] | None = None,
                 on_change: Callable[[ParamValues, ParamValues, T], None] | None = None) -> None:
        from rclpy.exceptions import ParameterUninitializedException
        from rclpy.parameter import Parameter

        self.node, self.schema = node, schema
        self.sizes = dict(sizes or {})
        self._check = check
        self.on_change = on_change
        self.revision = 0  # accepted sets since start (HicStatus.parameter_revision)
        self._maps: dict[str, tuple[str, ...]] = {}  # map parameter -> its keys (read-only sub-parameters)
        self._refuse_unknown_overrides()
        defaults = dict(defaults or {})
        for p in schema:
            if p.type.is_map:
                self._declare_map(p, defaults.get(p.name, p.default))
                continue
            emptied = _fix_override_type(node, p)
            default = defaults.get(p.name, p.default)
            try:
                node.declare_parameter(p.name, _ros_value(p, default), _descriptor(p))
            except Exception as exc:  # noqa: BLE001 - rclpy's type and range errors name neither key nor fix
                ov = node._parameter_overrides.get(p.name)
                if ov is not None:
                    p.check(ov.value, self.sizes)  # the schema's own reason, naming the parameter
                raise ConfigError(p.name, f"refused at declaration: {exc}") from None
            if p.type.is_array:
                try:
                    _ = node.get_parameter(p.name).value
                    if emptied:
                        raise ParameterUninitializedException(p.name)
                except ParameterUninitializedException:
                    # An empty array cannot be a declared default (rclpy infers bytes): declare it typed,
                    # then make it [] so that every parameter service (get, list, ros2 param) answers. Set
                    # directly: set_parameters refuses a read-only one, which would stay unset (and a
                    # get_parameters naming it would answer nothing at all).
                    empty = Parameter.Type.DOUBLE_ARRAY if p.type is PType.DOUBLE_ARRAY else Parameter.Type.STRING_ARRAY
                    node._parameters[p.name] = Parameter(p.name, empty, [])
        self.values: ParamValues = schema.validate(self._read(), self.sizes)
        self.built: T | None = check(self.values) if check is not None else None
        node.add_on_set_parameters_callback(self._on_set)

    def _declare_map(self, p: Param, default: Mapping[str, Any]) -> None:
        """A map parameter: one read-only sub-parameter ``NAME.<key>`` of the item type per key given."""
        values = p.check({**default, **_map_overrides(self.node, p)}, self.sizes)  # ConfigError naming the map
        for key, value in values.items():
            item = Param(f"{p.name}.{key}", p.type.item, value, p.unit, p.description, read_only=True)
            _fix_override_type(self.node, item)
            self.node.declare_parameter(item.name, _ros_value(item, value), _descriptor(item))
        self._maps[p.name] = tuple(values)

    def _read(self) -> dict[str, Any]:
        from rclpy.exceptions import ParameterUninitializedException

        out = {}
        for p in self.schema:
            if p.type.is_map:
                out[p.name] = {k: self.node.get_parameter(f"{p.name}.{k}").value for k in self._maps[p.name]}
                continue
            try:
                v = self.node.get_parameter(p.name).value
            except ParameterUninitializedException:
                v = None
            out[p.name] = (() if v is None else v) if p.type.is_array else v
        return out

    def _refuse_unknown_overrides(self) -> None:
        known = set(self.schema.names) | set(ROS_OWN_PARAMETERS)
        prefixes = ("qos_overrides.",) + tuple(p.name + "." for p in self.schema if p.type.is_map)
        for name in self.node._parameter_overrides:
            if name in known or name.startswith(prefixes):
                continue
            raise self.schema.unknown(name, self.node.get_name())

    def _on_set(self, params):
        from rcl_interfaces.msg import SetParametersResult

        changes = {prm.name: prm.value for prm in params if prm.name in self.schema.by_name}
        if not changes:
            return SetParametersResult(successful=True)  # use_sim_time and rclpy's own
        try:
            candidate = self.schema.validate({**self.values.as_dict(), **changes}, self.sizes)
            built = self._check(candidate) if self._check is not None else None
        except (HicError, ValueError) as exc:
            self.node.get_logger().warning(f"parameter change refused: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        old, self.values, self.built = self.values, candidate, built
        self.revision += 1
        if self.on_change is not None:
            self.on_change(old, candidate, built)
        return SetParametersResult(successful=True)


class ParameterizedNode:
    """Mixin of a node whose parameters are a :class:`NodeParameters` in ``self.params``."""

    params: NodeParameters

    @property
    def values(self) -> ParamValues:
        """The parameters in force (validated, frozen)."""
        return self.params.values
