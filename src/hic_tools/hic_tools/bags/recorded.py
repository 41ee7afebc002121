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

from hic_common.bag import read_metadata
from hic_common.errors import HicError
from hic_common.model import RobotModel, build_robot
from hic_tools.topics import prefix, split_key, status_topic

__all__ = ["RecordedController", "recorded_controller", "recorded_scene", "recorded_simulator", "parameter_change",
           "controller_keys", "CONTROLLER_NODE", "CONTROLLER_NODES"]

CONTROLLER_NODE = "hic_controller"
CONTROLLER_NODES = (CONTROLLER_NODE, "hic_robot")  # the nodes that run the controller: its own, the robot loop's


@dataclass
class RecordedController:
    """A controller's parameters at start and the accepted changes after, in order.

    ``key`` is its node (``hic_controller``, ``left_arm/hic_controller``); ``urdf`` the bag's
    /robot_description, for a controller that took its robot from the topic.
    """

    values: dict[str, Any]
    changes: list[dict[str, Any]] = field(default_factory=list)
    key: str = CONTROLLER_NODE
    urdf: str | None = None

    @property
    def namespace(self) -> str:
        """'' or '/left_arm': the prefix of the controller's relative topics."""
        return prefix(self.key)

    @property
    def status_topic(self) -> str:
        return status_topic(self.key)

    def values_at(self, revision: int, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
        """The parameters in force at ``revision`` (changes applied in order), ``overrides`` on top."""
        v = dict(self.values)
        for ch in self.changes[:revision]:
            v.update(ch)
        v.update(overrides or {})
        return {k: (list(x) if isinstance(x, (list, tuple)) or hasattr(x, "tolist") else x) for k, x in v.items()}

    def description(self):
        """The controller's :class:`~hic_common.model.RobotDescription` (URDF text, joints, frames), as recorded."""
        from hic_common.robot_source import ROBOT_SCHEMA, description_of

        v = self.values_at(0)
        given: dict[str, Any] = {}
        for p in ROBOT_SCHEMA:
            if p.type.is_map:  # recorded as its sub-parameters NAME.<key>
                given[p.name] = {k.split(".", 1)[1]: x for k, x in v.items() if k.startswith(p.name + ".")}
            elif p.name in v:
                given[p.name] = v[p.name]
        return description_of(ROBOT_SCHEMA.validate(given), self.urdf)

    def robot(self) -> RobotModel:
        """The controller's robot model, frame and task, as recorded (its own recipe: robot_source)."""
        return build_robot(self.description())

    def package_dirs(self) -> list[str]:
        """Where the URDF's package:// meshes are looked for: example-robot-data's share, a file's folders."""
        import pathlib

        from hic_common.model import example_robot_data_share

        dirs = [str(example_robot_data_share()), str(example_robot_data_share().parent)]
        f = self.values_at(0).get("robot_description_file")
        if f:
            here = pathlib.Path(f).resolve().parent
            dirs += [str(here), str(here.parent)]
        return dirs

    def controller_values(self, revision: int = 0, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
        """The controller's schema parameters in force at ``revision`` (an unknown override: ConfigError)."""
        from hic_controller.parameters import SCHEMA

        for name in overrides or {}:
            if name not in SCHEMA.by_name:
                raise SCHEMA.unknown(name)
        v = self.values_at(revision, overrides)
        return {k: v[k] for k in SCHEMA.names if k in v}

    def law(self, robot: RobotModel, revision: int = 0, overrides: dict[str, Any] | None = None):
        """The law in force at ``revision`` (the node's own recipe, :func:`hic_controller.parameters.build_law`)."""
        from hic_controller.parameters import build_law

        return build_law(robot, self.controller_values(revision, overrides))

    def target_impedance(self, robot: RobotModel,
                         revision: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(Me, Be, Ke) diagonals [kg, N·s/m, N/m] in force at ``revision``; None if any is not diagonal
        (then the axes couple and the per-axis closed form does not apply)."""
        g = self.law(robot, revision).gains
        mats = (g.Me, g.Be, g.Ke)
        if any(np.count_nonzero(m - np.diag(np.diag(m))) for m in mats):
            return None
        return tuple(np.diag(m).copy() for m in mats)  # type: ignore[return-value]


def recorded_simulator(bag: pathlib.Path) -> dict[str, Any]:
    """The simulator's parameters in a bag (snapshot by the recorder when the engine is MuJoCo, or the one-process
    loop's own, which step the engine; {}: no snapshot)."""
    meta = read_metadata(bag)
    sim = meta.get("ros_parameters/hic_sim") or next(
        (v for k, v in sorted(meta.items()) if k.startswith("ros_parameters/") and split_key(k)[1] == "hic_robot"), {})
    return {k: json.loads(v) for k, v in sim.items()}


def recorded_scene(bag: pathlib.Path) -> tuple[list, list[str]]:
    """The simulator's scene in a bag, its objects and the lines on what of it cannot be drawn
    (:func:`hic_sim.mujoco_engine.scene_of` of :func:`recorded_simulator`; ([], []): the Pinocchio engine, or no
    snapshot)."""
    from hic_sim.mujoco_engine import scene_of

    return scene_of(recorded_simulator(bag))


def controller_keys(bag: pathlib.Path) -> list[str]:
    """The controllers whose parameters the bag holds (``hic_controller``, ``left_arm/hic_controller``,
    ``hic_robot``: the one-process loop's)."""
    return sorted(k.split("/", 1)[1] for k in read_metadata(bag) if k.startswith("ros_parameters/")
                  and split_key(k)[1] in CONTROLLER_NODES)


def recorded_controller(bag: pathlib.Path, changes: list[dict[str, Any]] | None = None,
                        key: str = CONTROLLER_NODE, urdf: str | None = None) -> RecordedController:
    """A controller's recorded parameters (HicError if the bag has none: not made by hic_recorder)."""
    meta = read_metadata(bag).get(f"ros_parameters/{key}")
    if meta is None:
        found = controller_keys(bag)
        raise HicError(f"bag {bag} holds no parameters of /{key} " + (f"(it has {found})" if found else
                       "(bags recorded by hic_recorder while the controller ran have them)"))
    return RecordedController({k: json.loads(v) for k, v in meta.items()}, list(changes or []), key, urdf)


def parameter_change(msg, key: str = CONTROLLER_NODE) -> dict[str, Any] | None:
    """A controller's accepted change in a ``rcl_interfaces/ParameterEvent`` (None for other nodes)."""
    from rclpy.parameter import parameter_value_to_python

    if msg.node.strip("/") != key.strip("/") or not msg.changed_parameters:
        return None
    return {p.name: parameter_value_to_python(p.value) for p in msg.changed_parameters}

