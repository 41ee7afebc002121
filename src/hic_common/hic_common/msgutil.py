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


def contacts_msg(stamp, contacts):
    """A hic_msgs/Contacts stamped ``stamp`` from contact points (each with ``link``, ``object``, ``position`` [m],
    ``force`` [N] on the link, ``depth`` [m]: :class:`hic_sim.mujoco_engine.Contact`), world frame."""
    from geometry_msgs.msg import Point, Vector3

    from hic_msgs.msg import Contacts

    msg = Contacts()
    msg.header.stamp, msg.header.frame_id = stamp, "world"
    msg.links = [c.link for c in contacts]
    msg.objects = [c.object for c in contacts]
    msg.positions = [Point(x=float(c.position[0]), y=float(c.position[1]), z=float(c.position[2])) for c in contacts]
    msg.forces = [Vector3(x=float(c.force[0]), y=float(c.force[1]), z=float(c.force[2])) for c in contacts]
    msg.depths = f64([c.depth for c in contacts])
    return msg


def contacts_arrays(msg) -> tuple[np.ndarray, np.ndarray]:
    """A hic_msgs/Contacts' points [m] and forces on the arm [N] as two (n, 3) arrays."""
    p = np.array([[q.x, q.y, q.z] for q in msg.positions], dtype=float).reshape(-1, 3)
    f = np.array([[v.x, v.y, v.z] for v in msg.forces], dtype=float).reshape(-1, 3)
    return p, f


class JointIndex:
    """A robot's joints picked out of a ``sensor_msgs/JointState`` by name (the message may list them in any order
    and carry other joints), the index cached while the message's names stay the same."""

    def __init__(self, joint_names) -> None:
        self.joint_names = tuple(joint_names)
        self._index: tuple[tuple[str, ...], np.ndarray] | None = None

    def positions_velocities(self, msg) -> tuple[np.ndarray, np.ndarray] | str:
        """(θ [rad], θ̇ [rad/s]) in the robot's joint order, or why the message cannot give them (missing joints,
        lengths that differ from the names, NaN or inf)."""
        names = tuple(msg.name)
        if self._index is None or self._index[0] != names:
            where = {n: i for i, n in enumerate(names)}
            missing = [n for n in self.joint_names if n not in where]
            if missing:
                return f"joint state lacks joints {missing}"
            self._index = (names, np.array([where[n] for n in self.joint_names]))
        idx = self._index[1]
        if len(msg.position) != len(names) or len(msg.velocity) != len(names):
            return (f"joint state has {len(names)} names but {len(msg.position)} positions and "
                    f"{len(msg.velocity)} velocities")
        q = np.asarray(msg.position, dtype=float)[idx]
        v = np.asarray(msg.velocity, dtype=float)[idx]
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            return "joint state contains NaN or inf"
        return q, v
