"""Small helpers for ROS messages: stamps, float arrays and wrenches, filled fast (no rclpy import)."""

from __future__ import annotations

import array

import numpy as np


def seconds(t) -> float:
    """A builtin_interfaces/Time (a header stamp, a /clock time) in seconds."""
    return t.sec + t.nanosec * 1e-9


def nanoseconds(t) -> int:
    """A builtin_interfaces/Time in integer nanoseconds (exact: a key to match stamps by)."""
    return t.sec * 1_000_000_000 + t.nanosec


def time_msg(ns: int):
    """A builtin_interfaces/Time from integer nanoseconds."""
    from builtin_interfaces.msg import Time

    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def f64(x) -> array.array:
    """A ``float64[]`` field value from any float vector, without per-element conversion.

    rosidl's Python setters take ``array.array('d')`` as is; a list is checked element by element,
    which at 1 kHz costs more than the control law.
    """
    return array.array("d", np.ascontiguousarray(x, dtype=float).tobytes())


def wrench_to_array(w) -> np.ndarray:
    """A geometry_msgs/Wrench as [fx, fy, fz, nx, ny, nz] [N, N·m]."""
    f, n = w.force, w.torque
    return np.array([f.x, f.y, f.z, n.x, n.y, n.z])


def fill_wrench(w, values) -> None:
    """Set a geometry_msgs/Wrench in place from six values [N, N·m] (a message refilled each cycle)."""
    (w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z) = (float(x) for x in values)
