"""Parameter schemas: coercion, bounds, sizes, validators, unknown names; and their binding on a real node."""

from __future__ import annotations

import dataclasses

import pytest

from hic_common.errors import ConfigError
from hic_common.schema import Param, PType, Schema

SCHEMA = Schema("demo_node", (
    Param("gain", PType.DOUBLE, 1.0, "N/m", "a stiffness", min=0.0, max=10.0),
    Param("count", PType.INT, 3, "", "a count", min=1, max=5),
    Param("mode", PType.STRING, "a", "", "a choice", choices=("a", "b")),
    Param("weights", PType.DOUBLE_ARRAY, (), "", "one per joint or a full matrix", size="nv|nv^2",
          default_doc="[] = identity"),
    Param("limits", PType.DOUBLE_ARRAY, (), "N·m", "positive", size="0|nv",
          validator=lambda v: "every limit must be > 0" if any(x <= 0 for x in v) else None),
    Param("names", PType.STRING_ARRAY, ("x",), "", "names"),
    Param("flag", PType.BOOL, False, "", "a flag"),
    Param("tags", PType.STRING_ARRAY, (), "", "read-only and empty", read_only=True),
    Param("offsets", PType.DOUBLE_MAP, {}, "rad", "by name", read_only=True),
))


def test_integers_are_the_doubles_they_mean():
    v = SCHEMA.validate({"gain": 2, "weights": [1, 2.5, 0]}, {"nv": 3})
    assert v.gain == 2.0 and isinstance(v.gain, float)
    assert v.weights == (1.0, 2.5, 0.0) and all(isinstance(x, float) for x in v.weights)


@pytest.mark.parametrize("values,message", [
    ({"gain": 11.0}, "gain: 11 is above the maximum 10 N/m"),
    ({"gain": -1}, "gain: -1 is below the minimum 0 N/m"),
    ({"gain": float("nan")}, "gain: must be finite"),
    ({"gain": "stiff"}, "gain: expected a number, got 'stiff'"),
    ({"gain": True}, "gain: expected a number, got True"),
    ({"count": 2.5}, "count: expected an integer, got 2.5"),
    ({"mode": "c"}, "mode: 'c' is not one of ['a', 'b']"),
    ({"weights": [1.0, 2.0]}, "weights: expected 3 or 9 values (nv|nv^2), got 2"),
    ({"weights": [1.0, "x", 2.0]}, "weights: expected a list of numbers"),
    ({"limits": [1.0, 0.0, 2.0]}, "limits: every limit must be > 0"),
    ({"limits": [1.0]}, "limits: expected 0 or 3 values (0|nv), got 1"),
    ({"names": "x"}, "names: expected a list, got 'x'"),
    ({"flag": 1}, "flag: expected true or false, got 1"),
    ({"gian": 1.0}, "node 'demo_node' has no parameter 'gian' (did you mean 'gain'?)"),
])
def test_refused_values_name_the_parameter_and_the_reason(values, message):
    with pytest.raises(ConfigError) as info:
        SCHEMA.validate({"weights": [1.0] * 3, **values}, {"nv": 3})
    assert message in str(info.value)


def test_sizes_wait_for_the_run_time_sizes():
    assert SCHEMA.validate({"weights": [1.0, 2.0]}).weights == (1.0, 2.0)  # nv not known yet: not checked
    with pytest.raises(ConfigError, match="expected 2 or 4 values"):
        SCHEMA.validate({"weights": [1.0, 2.0, 3.0]}, {"nv": 2})


def test_values_are_frozen_and_typed():
    v = SCHEMA.defaults()
    with pytest.raises(dataclasses.FrozenInstanceError):
        v.gain = 3.0
    w = v.replace(gain=3.0)
    assert (v.gain, w.gain) == (1.0, 3.0)
    assert v["mode"] == "a" and v.as_dict()["names"] == ("x",)
    assert {f.name for f in dataclasses.fields(v)} == set(SCHEMA.names)


def test_markdown_table_says_what_an_empty_default_means():
    table = SCHEMA.markdown_table()
    assert "| `weights` | double[] | [] = identity |  |  | nv \\| nv^2 |" in table
    assert "`[x]`" in table and "(robot default)" not in table
    assert "| `gain` | double | `1` | N/m | [0, 10] |" in table


def test_duplicate_names_are_refused():
    with pytest.raises(ValueError, match="duplicate"):
        Schema("n", (Param("a", PType.INT, 1), Param("a", PType.INT, 2)))


# ------------------------------------------------------------------ on a real rclpy node
def _node(context, overrides):
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    return Node("schema_test_node", context=context,
                parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])


def test_node_declares_validates_and_refuses_a_bad_set(rclpy_context):
    from rclpy.parameter import Parameter

    from hic_common.ros_params import NodeParameters

    changes = []
    node = _node(rclpy_context, {"gain": 2, "weights": [1, 2, 3]})  # integers for doubles: accepted
    try:
        params = NodeParameters(node, SCHEMA, sizes={"nv": 3}, check=lambda v: v.gain * 2,
                                on_change=lambda old, new, built: changes.append((old.gain, new.gain, built)))
        assert params.values.gain == 2.0 and params.values.weights == (1.0, 2.0, 3.0) and params.built == 4.0
        assert node.get_parameter("limits").value == []  # an empty array answers get_parameter
        assert node.get_parameter("tags").value == []  # a read-only one too (get_parameters would fail whole)
        bad = node.set_parameters([Parameter("gain", value=20.0)])[0]
        assert not bad.successful and "out of range" in bad.reason  # rclpy's own check of the descriptor's range
        assert params.values.gain == 2.0 and params.revision == 0
        short = node.set_parameters([Parameter("weights", value=[1.0, 2.0])])[0]
        assert not short.successful and "expected 3 or 9 values" in short.reason
        ok = node.set_parameters([Parameter("gain", value=5.0)])[0]
        assert ok.successful and params.values.gain == 5.0 and params.built == 10.0 and params.revision == 1
        assert changes == [(2.0, 5.0, 10.0)]
    finally:
        node.destroy_node()


def test_node_refuses_an_unknown_override_with_the_closest_name(rclpy_context):
    from hic_common.ros_params import NodeParameters

    node = _node(rclpy_context, {"gian": 2.0, "weights": [1.0]})
    try:
        expected = r"node 'schema_test_node' has no parameter 'gian' \(did you mean 'gain'\?\)"
        with pytest.raises(ConfigError, match=expected):
            NodeParameters(node, SCHEMA, sizes={"nv": 1})
    finally:
        node.destroy_node()


@pytest.mark.parametrize("overrides,message", [
    ({"mode": "z"}, r"mode: 'z' is not one of \['a', 'b'\]"),
    ({"gain": 20.0}, r"gain: 20 is above the maximum 10 N/m"),
    ({"gain": "high"}, r"gain: expected a number, got 'high'"),
])
def test_node_refuses_a_wrong_initial_value(rclpy_context, overrides, message):
    from hic_common.ros_params import NodeParameters

    node = _node(rclpy_context, overrides)
    try:
        with pytest.raises(ConfigError, match=message):
            NodeParameters(node, SCHEMA)
    finally:
        node.destroy_node()


def test_map_parameters_are_sub_parameters_by_name(rclpy_context):
    from hic_common.ros_params import NodeParameters

    node = _node(rclpy_context, {"offsets.joint1": 0.5, "offsets.joint2": 1})  # an integer: the double it means
    try:
        params = NodeParameters(node, SCHEMA)
        assert dict(params.values.offsets) == {"joint1": 0.5, "joint2": 1.0}
        assert node.get_parameter("offsets.joint2").value == 1.0
    finally:
        node.destroy_node()
    with pytest.raises(ConfigError, match="expected a mapping"):
        SCHEMA.validate({"offsets": [1.0]})
    with pytest.raises(ConfigError, match="offsets.joint1: expected a number"):
        SCHEMA.validate({"offsets": {"joint1": "far"}})
