"""What a bag says about the controller that ran: its parameters, live changes, robot and law.

``hic_recorder`` stores the controller's parameters at start as MCAP metadata
(``ros_parameters/hic_controller``) and records ``/parameter_events``; each ``HicStatus``
carries the ``parameter_revision`` in force. Everything here works on any robot's bag, a
hardware run's included: nothing assumes the paper's arm.
"""

from __future__ import annotations

import json
import pathlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hic_common.errors import HicError
from hic_common.model import RobotModel, load_robot

from .bag import read_metadata

__all__ = ["RecordedController", "recorded_controller", "parameter_change", "CONTROLLER_NODE"]

CONTROLLER_NODE = "hic_controller"


@dataclass
class RecordedController:
    """The controller's parameters at start and the accepted changes after, in order."""

    values: dict[str, Any]
    changes: list[dict[str, Any]] = field(default_factory=list)

    def values_at(self, revision: int, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
        """The parameters in force at ``revision`` (changes applied in order), ``overrides`` on top."""
        v = dict(self.values)
        for ch in self.changes[:revision]:
            v.update(ch)
        v.update(overrides or {})
        return {k: (list(x) if isinstance(x, (list, tuple)) or hasattr(x, "tolist") else x) for k, x in v.items()}

    def robot(self) -> RobotModel:
        """The controller's robot model, frame and task, as recorded."""
        v = self.values
        return load_robot(v.get("robot") or "planar4", v.get("ee_frame") or None, v.get("task") or None)

    def law(self, robot: RobotModel, revision: int = 0, overrides: dict[str, Any] | None = None):
        """The law in force at ``revision`` (the node's own recipe, :func:`hic_controller.parameters.build_law`)."""
        from hic_controller.parameters import SCHEMA, build_law

        for name in overrides or {}:
            if name not in SCHEMA.by_name:
                raise SCHEMA.unknown(name)
        v = self.values_at(revision, overrides)
        return build_law(robot, {k: v[k] for k in SCHEMA.names if k in v})

    def target_impedance(self, robot: RobotModel,
                         revision: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(Me, Be, Ke) diagonals [kg, N·s/m, N/m] in force at ``revision``; None if any is not diagonal
        (then the axes couple and the per-axis closed form does not apply)."""
        g = self.law(robot, revision).gains
        mats = (g.Me, g.Be, g.Ke)
        if any(np.count_nonzero(m - np.diag(np.diag(m))) for m in mats):
            return None
        return tuple(np.diag(m).copy() for m in mats)  # type: ignore[return-value]


def recorded_controller(bag: pathlib.Path, changes: list[dict[str, Any]] | None = None) -> RecordedController:
    """The controller's recorded parameters (HicError if the bag has none: not made by hic_recorder)."""
    meta = read_metadata(bag).get(f"ros_parameters/{CONTROLLER_NODE}")
    if meta is None:
        raise HicError(f"bag {bag} holds no parameters of /{CONTROLLER_NODE} (bags recorded by hic_recorder "
                       "while the controller ran have them)")
    return RecordedController({k: json.loads(v) for k, v in meta.items()}, list(changes or []))


def parameter_change(msg) -> dict[str, Any] | None:
    """The controller's accepted change in a ``rcl_interfaces/ParameterEvent`` (None for other nodes)."""
    from rclpy.parameter import parameter_value_to_python

    if msg.node.lstrip("/") != CONTROLLER_NODE or not msg.changed_parameters:
        return None
    return {p.name: parameter_value_to_python(p.value) for p in msg.changed_parameters}
