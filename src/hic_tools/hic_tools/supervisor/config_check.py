"""A run config checked against the nodes' schemas before anything starts, and written out normalised.

rcl ignores a parameter a node does not declare and fails deep inside ``rclpy.init`` on a YAML
sequence that mixes integers and doubles; a YAML syntax error ends in a traceback. ``hic run``
instead reads the config itself: every section must name a hic node (``NAME`` or ``NS/NAME``),
every key one of that node's parameters (or rclpy's own), every value its type; the first
problem is one line naming file, section, key and the closest names, exit code 2. The config the
nodes get is then written again with each integer that stands for a double as that double
(``0`` in ``[4.71, 0, 1.8]`` is ``0.0``), so rcl parses it.
"""

from __future__ import annotations

import pathlib
from typing import Any

import yaml

from hic_common.errors import ConfigError
from hic_common.ros_params import ROS_OWN_PARAMETERS
from hic_common.schema import Param, PType, Schema, closest
from hic_tools.topics import split_key

__all__ = ["load_config", "check_config", "normalised", "node_schemas", "check_overrides", "config_file"]

WILDCARDS = ("/**", "**")


def config_file(path: str, prog: str) -> pathlib.Path | None:
    """A command's CONFIG argument resolved; None (said on stderr, ``prog: no such config file``) if it is none."""
    import sys

    config = pathlib.Path(path).resolve()
    if config.is_file():
        return config
    print(f"{prog}: no such config file: {config}", file=sys.stderr)
    return None


def schemas() -> tuple[Schema, ...]:
    """Every node's schema, in the docs' order (the simulator, the controller, the disturbance, the recorder, the
    one-process loop, the simulated Franka)."""
    from hic_controller.parameters import SCHEMA as CONTROLLER
    from hic_robot.parameters import SCHEMA as ROBOT_LOOP
    from hic_sim.parameters import DISTURBANCE_SCHEMA, FRANKA_SIM_SCHEMA, SIM_SCHEMA
    from hic_tools.topics import RECORDER_SCHEMA

    return (SIM_SCHEMA, CONTROLLER, DISTURBANCE_SCHEMA, RECORDER_SCHEMA, ROBOT_LOOP, FRANKA_SIM_SCHEMA)


def node_schemas() -> dict[str, Schema]:
    """Every hic node's schema by node name."""
    return {s.node: s for s in schemas()}


def load_config(path: pathlib.Path) -> dict[str, Any]:
    """The config's YAML; a syntax error as ``FILE:LINE:COLUMN: problem`` (ConfigError)."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError("", f"{path}: cannot read it ({exc.strerror})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark is not None else str(path)
        problem = " ".join(str(x) for x in (exc.context, exc.problem) if x)
        raise ConfigError("", f"{where}: YAML error: {problem}") from None
    except yaml.YAMLError as exc:
        raise ConfigError("", f"{path}: YAML error: {exc}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError("", f"{path}: a config is a mapping of node sections (hic_sim: ros__parameters: ...)")
    return data


def _flatten(prefix: str, value: Any) -> dict[str, Any]:
    """rcl's view of nested mappings: ``a: {b: 1}`` is the parameter ``a.b``."""
    if isinstance(value, dict):
        out: dict[str, Any] = {}
        for k, v in value.items():
            out.update(_flatten(f"{prefix}.{k}" if prefix else str(k), v))
        return out
    return {prefix: value}


def _param_for(schema: Schema, name: str) -> Param | None:
    """The schema parameter ``name`` sets (a map's ``NAME.<key>`` sets the map's item), None for rclpy's own."""
    if name in schema.by_name:
        return schema.by_name[name]
    for p in schema:
        if p.type.is_map and name.startswith(p.name + "."):
            return Param(name, p.type.item, () if p.type.item.is_array else None, p.unit, p.description)
    if name in ROS_OWN_PARAMETERS or name.startswith("qos_overrides."):
        return None
    raise schema.unknown(name)


def _node_name(key: str, known: dict[str, Schema], where: str) -> str:
    name = split_key(key)[1]
    if name not in known:
        hint = closest(name, known)
        raise ConfigError("", f"{where}: section '{key}' names no hic node"
                              + (f" (did you mean {hint}?)" if hint else f" (nodes: {', '.join(known)})"))
    return name


def check_config(cfg: dict[str, Any], path: pathlib.Path) -> None:
    """ConfigError on the first section, key or value the nodes would not take (see the module docstring)."""
    schemas = node_schemas()
    for key, section in cfg.items():
        if not isinstance(key, str):
            raise ConfigError("", f"{path}: section {key!r} is not a node name")
        if key in WILDCARDS:
            _check_wildcard(section, path)
            continue
        name = _node_name(key, schemas, str(path))
        if not isinstance(section, dict) or set(section) != {"ros__parameters"}:
            raise ConfigError("", f"{path}: section '{key}' must hold exactly 'ros__parameters:' (found "
                                  f"{sorted(section) if isinstance(section, dict) else type(section).__name__})")
        for pname, value in _flatten("", section["ros__parameters"] or {}).items():
            _check_value(schemas[name], pname, value, f"{path}: [{key}]")


def _check_wildcard(section: Any, path: pathlib.Path) -> None:
    params = _flatten("", (section or {}).get("ros__parameters") or {}) if isinstance(section, dict) else {}
    for pname in params:
        if pname not in ROS_OWN_PARAMETERS:
            raise ConfigError("", f"{path}: the '/**' section sets '{pname}' for every node, but only rclpy's own "
                                  f"parameters ({', '.join(ROS_OWN_PARAMETERS)}) belong to all of them: move it "
                                  "into the section of the node that has it")


def check_overrides(overrides: dict[str, list[str]]) -> None:
    """The ``-p NODE.PARAM:=VALUE`` overrides against the same schemas."""
    schemas = node_schemas()
    for key, items in overrides.items():
        name = _node_name(key, schemas, "-p")
        for item in items:
            pname, _, text = item.partition(":=")
            try:
                value = yaml.safe_load(text)
            except yaml.YAMLError:
                value = text
            _check_value(schemas[name], pname, value, f"-p {key}.{item}:")


def _check_value(schema: Schema, name: str, value: Any, where: str) -> None:
    """ConfigError ``where`` + the reason unless the node takes ``value`` for its parameter ``name``."""
    try:
        p = _param_for(schema, name)
        if p is not None:
            p.check(value)
    except ConfigError as exc:
        raise ConfigError("", f"{where} {exc}") from None


def normalised(cfg: dict[str, Any]) -> dict[str, Any]:
    """The config with every integer that a schema says is a double written as that double."""
    schemas = node_schemas()
    out: dict[str, Any] = {}
    for key, section in cfg.items():
        if key in WILDCARDS:
            out[key] = section
            continue
        schema = schemas[split_key(key)[1]]
        out[key] = {"ros__parameters": _normalise(schema, "", section["ros__parameters"] or {})}
    return out


def _normalise(schema: Schema, prefix: str, value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _normalise(schema, f"{prefix}.{k}" if prefix else str(k), v) for k, v in value.items()}
    p = _param_for(schema, prefix)
    if p is None:
        return value
    if p.type is PType.DOUBLE and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if p.type is PType.DOUBLE_ARRAY and isinstance(value, list):
        return [float(x) if isinstance(x, int) and not isinstance(x, bool) else x for x in value]
    return value
