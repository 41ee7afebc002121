"""A timed script of targets (``target_schedule``): where the end-effector's target goes, and when.

Each waypoint moves X_d's goal, at ``t`` [s] after the controller's first cycle, to the hand's start pose
shifted by ``offset`` [m] (world frame) and turned by ``rpy`` [rad] (roll-pitch-yaw of a world-frame rotation
applied to the start orientation)::

    x_goal = x_0 + offset          R_goal = R(rpy) · R_0

The target then travels there through the target limiter (``max_target_velocity``,
``max_target_acceleration``), as a goal from ``~/target_pose`` would. A waypoint is given as a YAML flow map,
as the scene's objects are: ``"{t: 2.0, offset: [0.0, 0.2, -0.03]}"``. Pure: no ROS.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import yaml

__all__ = ["Waypoint", "TargetSchedule", "parse_schedule", "goal_of"]

_KEYS = ("t", "offset", "rpy")


@dataclass(frozen=True)
class Waypoint:
    """One goal of the schedule: at ``t`` [s] after the first cycle, the start pose moved by ``offset`` [m,
    world] and turned by ``rpy`` [rad, world] (None: the orientation goal is left as it is)."""

    t: float
    offset: np.ndarray
    rpy: np.ndarray | None = None


def _numbers(entry: str, key: str, value, sizes: tuple[int, ...]) -> np.ndarray:
    if not isinstance(value, list) or len(value) not in sizes:
        raise ValueError(f"target_schedule '{entry}': {key} must be a list of {' or '.join(map(str, sizes))} numbers")
    try:
        out = np.array([float(x) for x in value])
    except (TypeError, ValueError):
        raise ValueError(f"target_schedule '{entry}': {key} must hold numbers") from None
    if not np.all(np.isfinite(out)):
        raise ValueError(f"target_schedule '{entry}': {key} must be finite")
    return out


def parse_schedule(entries: Sequence[str], position_size: int = 3) -> tuple[Waypoint, ...]:
    """The waypoints of ``target_schedule`` (see the module), in time order. ``position_size``: the task's
    position (3; 2 for a planar arm, whose offsets may be [dx, dy]). ValueError names the entry and what is
    wrong with it (an unknown key, a time that is negative or not after the one before, a malformed list)."""
    out: list[Waypoint] = []
    for entry in entries:
        try:
            data = yaml.safe_load(entry)
        except yaml.YAMLError as exc:
            raise ValueError(f"target_schedule '{entry}': not a YAML map ({' '.join(str(exc).split())})") from None
        if not isinstance(data, dict):
            raise ValueError(f"target_schedule '{entry}': expected a map like '{{t: 2.0, offset: [0.0, 0.2, 0.0]}}'")
        unknown = sorted(set(map(str, data)) - set(_KEYS))
        if unknown:
            raise ValueError(f"target_schedule '{entry}': unknown key {unknown[0]!r} (keys: {', '.join(_KEYS)})")
        if "t" not in data or "offset" not in data:
            raise ValueError(f"target_schedule '{entry}': needs t [s] and offset [m]")
        t = data["t"]
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) or t < 0.0:
            raise ValueError(f"target_schedule '{entry}': t must be a time >= 0 [s]")
        if out and t <= out[-1].t:
            raise ValueError(f"target_schedule '{entry}': t {t} is not after the waypoint before ({out[-1].t})")
        sizes = (2, 3) if position_size == 2 else (3,)
        offset = _numbers(entry, "offset", data["offset"], sizes)
        rpy = _numbers(entry, "rpy", data["rpy"], (3,)) if "rpy" in data else None
        out.append(Waypoint(float(t), offset, rpy))
    return tuple(out)


def goal_of(waypoint: Waypoint, x0: np.ndarray, R0: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
    """The pose goal a waypoint names from the start pose (x0 [m], R0): x0 + offset, R(rpy) · R0 (R(rpy) =
    Rz(yaw) Ry(pitch) Rx(roll), the URDF's convention; no rpy or no orientation task: None)."""
    x = np.asarray(x0, dtype=float).copy()
    x[:waypoint.offset.size] += waypoint.offset[:x.size]
    if waypoint.rpy is None or R0 is None:
        return x, None
    import pinocchio as pin

    return x, pin.rpy.rpyToMatrix(waypoint.rpy) @ R0


class TargetSchedule:
    """The waypoints handed out as their time comes: :meth:`due` with the time since the first cycle [s]."""

    def __init__(self, waypoints: Sequence[Waypoint]) -> None:
        self.waypoints = tuple(waypoints)
        self._next = 0

    def due(self, elapsed: float) -> list[Waypoint]:
        """The waypoints whose time has come since the last call (in order; several if a cycle jumped past them)."""
        first = self._next
        while self._next < len(self.waypoints) and self.waypoints[self._next].t <= elapsed:
            self._next += 1
        return list(self.waypoints[first:self._next])

    @property
    def done(self) -> bool:
        return self._next == len(self.waypoints)
