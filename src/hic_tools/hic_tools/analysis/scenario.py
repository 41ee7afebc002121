"""A run config as an offline scenario: the controller, the plant, θ(0), dt, the integrator and F(t).

What ``hic run CONFIG`` would start over ROS, closed without ROS (``hic_sim.offline``, the same
library the nodes use, so a lockstep run equals it step for step): ``hic stability`` and ``hic
sweep`` analyse it. The config is checked like ``hic run`` checks it (the nodes' schemas; a
misspelt key is an error naming the closest one), and ``-p NODE.PARAM:=VALUE`` overrides apply.
"""

from __future__ import annotations

import dataclasses
import pathlib
from collections.abc import Mapping
from typing import Any

import numpy as np
import yaml

from hic_common.errors import ConfigError
from hic_common.model import RobotModel, build_robot
from hic_common.robot_source import ROBOT_SCHEMA, description_of, needs_topic
from hic_common.schema import ParamValues
from hic_controller.controller import HicController
from hic_controller.parameters import SCHEMA as CONTROLLER_SCHEMA
from hic_controller.parameters import build_controller
from hic_sim.disturbance import Disturbance
from hic_sim.offline import ClosedLoopResult, run_closed_loop
from hic_sim.parameters import DISTURBANCE_SCHEMA, SIM_SCHEMA
from hic_tools.supervisor.config_check import check_config, check_overrides, load_config
from hic_tools.supervisor.run import CONTROLLER_NODES
from hic_tools.topics import split_key

__all__ = ["Scenario", "parse_params"]


def parse_params(items: list[str] | None) -> dict[str, dict[str, Any]]:
    """``NODE.PARAM:=VALUE`` items -> {node key: {param: value}}, checked against the nodes' schemas (as
    ``hic run -p`` is; ConfigError naming the first problem); VALUE as YAML: ``[200, 200]``, ``true``."""
    raw: dict[str, list[str]] = {}
    for item in items or ():
        if ":=" not in item or "." not in item.split(":=", 1)[0]:
            raise ConfigError("-p", f"takes NODE.PARAM:=VALUE, got '{item}'")
        lhs, value = item.split(":=", 1)
        node, param = lhs.split(".", 1)
        raw.setdefault(node.strip("/"), []).append(f"{param}:={value}")
    check_overrides(raw)
    out: dict[str, dict[str, Any]] = {}
    for node, pairs in raw.items():
        for pair in pairs:
            param, value = pair.split(":=", 1)
            out.setdefault(node, {})[param] = yaml.safe_load(value) if value.strip() else ""
    return out


def _section(cfg: Mapping[str, Any], key: str) -> dict[str, Any]:
    sec = cfg.get(key) or cfg.get("/" + key) or {}
    return dict((sec or {}).get("ros__parameters") or {})


def _unflatten(values: Mapping[str, Any]) -> dict[str, Any]:
    """``a.b: 1`` (a -p override of a map parameter) into ``a: {b: 1}``, as the YAML nests it."""
    out: dict[str, Any] = {}
    for k, v in values.items():
        if "." in k:
            head, rest = k.split(".", 1)
            out.setdefault(head, {})[rest] = v
        else:
            out[k] = v
    return out


def _known(schema, values: Mapping[str, Any]) -> dict[str, Any]:
    """The schema's own parameters (rclpy's use_sim_time and the like are not the schema's)."""
    return {k: v for k, v in values.items() if k in schema.by_name}


def _disturbance(cfg: Mapping[str, Any], overrides: Mapping[str, Any], key: str) -> tuple[Disturbance, str] | None:
    """The disturbance node ``key``'s F(t) and its apply_frame ('' = the end-effector), None if not configured."""
    if not (key in cfg or "/" + key in cfg or key in overrides):
        return None
    values = {**_section(cfg, key), **_unflatten(overrides.get(key, {}))}
    d = DISTURBANCE_SCHEMA.validate(_known(DISTURBANCE_SCHEMA, values))
    frame = "" if d.apply_frame in ("", "world") else d.apply_frame
    return Disturbance(d.profile, d.force, d.torque, d.start_time, d.duration, d.frequency, d.impulse_width), frame


def _frame_disturbances(cfg: Mapping[str, Any], overrides: Mapping[str, Any], robot: RobotModel, sim: ParamValues,
                        main: Disturbance, main_frame: str) -> tuple[tuple[str, Disturbance], ...]:
    """Every push the simulator applies to this arm away from its hand: the arm's own disturbance with an
    apply_frame, and each disturbance of the config whose ``external_wrench`` is one of the simulator's
    ``wrench_topics`` (``elbow/hic_disturbance`` publishes ``/elbow/external_wrench``) at its apply_frame."""
    out: list[tuple[str, Disturbance]] = []
    several = bool(sim.effort_groups)  # several arms: a frame of another arm is that arm's push
    if main_frame and main_frame != robot.ee_frame:
        if not robot.model.existFrame(main_frame):
            raise ConfigError("apply_frame", f"robot '{robot.name}' has no frame '{main_frame}'")
        out.append((main_frame, main))
    for topic in sim.wrench_topics:
        ns, _, leaf = topic.strip("/").rpartition("/")
        if leaf != "external_wrench" or not ns:
            continue  # not a hic_disturbance's topic: what publishes it is not in this config
        found = _disturbance(cfg, overrides, f"{ns}/hic_disturbance")
        if found is None:
            continue
        dist, frame = found
        if not frame:
            raise ConfigError("apply_frame", f"{ns}/hic_disturbance publishes {topic}, one of hic_sim's wrench_topics,"
                                             " without an apply_frame: the simulator rejects its wrenches (name the "
                                             "robot frame it pushes at)")
        if not robot.model.existFrame(frame):
            if several:
                continue
            raise ConfigError("apply_frame", f"{ns}/hic_disturbance: robot '{robot.name}' has no frame '{frame}'")
        out.append((frame, dist))
    return tuple(out)


def _loop_sections(values: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any], tuple[Disturbance, str] | None]:
    """A hic_robot section as the controller's, the simulator's (its plant: initial posture, dt, integrator) and
    its in-process disturbance (``wrench_source: config``: ``disturbance_*``, the node's defaults filling in; None
    when the push comes from a disturbance node: ``topic``, or a Franka's own estimate). A robot that adds
    gravity itself (``gravity_by_robot``, a Franka) adds its model's g(θ), the URDF's: offline the law adds the
    same g(θ) to the same plant."""
    from hic_robot.parameters import DISTURBANCE_PARAMS, PLANT_PARAMS
    from hic_robot.parameters import SCHEMA as LOOP_SCHEMA

    ctrl = {k: v for k, v in values.items() if k in CONTROLLER_SCHEMA.by_name}
    ctrl["gravity_by_robot"] = False
    sim = {k: v for k, v in values.items() if k in PLANT_PARAMS and k in SIM_SCHEMA.by_name}
    default = {p: LOOP_SCHEMA.by_name[p].default for p in ("interface", "wrench_source")}
    if values.get("interface", default["interface"]) == "franka" or \
            values.get("wrench_source", default["wrench_source"]) != "config":
        return ctrl, sim, None
    d = DISTURBANCE_SCHEMA.validate({k: values[f"disturbance_{k}"] for k in DISTURBANCE_PARAMS
                                     if f"disturbance_{k}" in values})
    frame = "" if d.apply_frame in ("", "world") else d.apply_frame
    return ctrl, sim, (Disturbance(d.profile, d.force, d.torque, d.start_time, d.duration, d.frequency,
                                   d.impulse_width), frame)


@dataclasses.dataclass
class Scenario:
    """One configured arm's closed loop (see the module)."""

    config: pathlib.Path
    controller_key: str
    controller_values: dict[str, Any]  # the controller's parameters (schema names) as configured
    sim: ParamValues
    disturbance: Disturbance
    robot_values: ParamValues  # where the controller's model comes from
    q0: np.ndarray
    # pushes elsewhere than the hand: (robot frame, F(t) [N, N·m] world), as the simulator applies them (the
    # disturbance's apply_frame; more disturbances on the simulator's wrench_topics)
    frame_disturbances: tuple[tuple[str, Disturbance], ...] = ()
    notes: tuple[str, ...] = ()  # where the offline scenario differs from the configured run, and why

    @classmethod
    def from_config(cls, config: str | pathlib.Path, params: list[str] | None = None,
                    arm: str | None = None) -> Scenario:
        """The scenario of ``config`` with ``params`` (``NODE.PARAM:=VALUE``) applied; ``arm``: which
        controller (``NS/hic_controller``) of a config with several."""
        path = pathlib.Path(config)
        cfg = load_config(path)
        check_config(cfg, path)
        overrides = parse_params(params)
        ctrls = [k.strip("/") for k in cfg if isinstance(k, str) and split_key(k)[1] in CONTROLLER_NODES]
        ctrls += [k for k in overrides if split_key(k)[1] in CONTROLLER_NODES and k not in ctrls]
        if not ctrls:
            raise ConfigError("", f"{path} configures no controller (a hic_controller or a hic_robot section): "
                                  "nothing to analyse")
        if arm is not None:
            key = arm.strip("/")
            if split_key(key)[1] not in CONTROLLER_NODES:
                key = next((k for k in (f"{key}/hic_controller", f"{key}/hic_robot") if k in ctrls),
                           f"{key}/hic_controller")
            if key not in ctrls:
                raise ConfigError("--arm", f"no controller '{key}' in {path} (controllers: {ctrls})")
        elif len(ctrls) > 1:
            raise ConfigError("--arm", f"{path} configures {len(ctrls)} controllers {ctrls}: say which with --arm NS")
        else:
            key = ctrls[0]
        ns = split_key(key)[0]
        sim_key = "hic_sim"
        dist_key = f"{ns}/hic_disturbance" if ns else "hic_disturbance"
        ctrl_v = {**_section(cfg, key), **_unflatten(overrides.get(key, {}))}
        sim_v = {**_section(cfg, sim_key), **_unflatten(overrides.get(sim_key, {}))}
        found = _disturbance(cfg, overrides, dist_key)
        if split_key(key)[1] == "hic_robot":  # the one-process loop: its own plant, maybe its own disturbance
            ctrl_v, sim_v, own = _loop_sections(ctrl_v)
            found = found if found is not None else own
        sim = SIM_SCHEMA.validate(_known(SIM_SCHEMA, sim_v))
        dist, main_frame = found if found is not None else (Disturbance("none"), "")
        robot_v = ROBOT_SCHEMA.validate(_known(ROBOT_SCHEMA, ctrl_v))
        if needs_topic(robot_v):  # the controller takes the simulator's /robot_description
            robot_v = ROBOT_SCHEMA.validate(_known(ROBOT_SCHEMA, sim_v))
        scn = cls(path, key, _known(CONTROLLER_SCHEMA, ctrl_v), sim, dist, robot_v, np.zeros(0))
        robot = scn.robot()
        scn.frame_disturbances = _frame_disturbances(cfg, overrides, robot, sim, dist, main_frame)
        if main_frame and main_frame != robot.ee_frame:  # the arm's own disturbance pushes elsewhere
            scn.disturbance = Disturbance("none")
        q0 = np.array(sim.initial_positions, dtype=float) if sim.initial_positions else robot.default_q.copy()
        if q0.shape != (robot.nv,):
            raise ConfigError("initial_positions", f"{q0.size} values for {robot.nv} joints")
        for joint, value in sim.initial_positions_by_name.items():
            if joint not in robot.joint_names:
                raise ConfigError("initial_positions_by_name",
                                  f"'{joint}' is not a joint (joints: {robot.joint_names})")
            q0[robot.joint_names.index(joint)] = value
        scn.q0 = q0
        if scn.controller_values.get("friction_compensation"):  # it would drive a plant without friction
            scn.controller_values["friction_compensation"] = False
            scn.notes += ("friction_compensation off: the offline plant has no joint friction to compensate",)
        scn.controller()  # every controller parameter checked now (ConfigError naming it)
        return scn

    # ------------------------------------------------------------------ the parts
    def robot(self) -> RobotModel:
        """A fresh model of the controller's robot (each use needs its own Pinocchio data)."""
        return build_robot(description_of(self.robot_values))

    def plant(self) -> RobotModel:
        """The simulated arm: the same model (hic_sim simulates the robot the controller is given)."""
        return self.robot()

    def with_params(self, **controller: Any) -> Scenario:
        """A copy with some controller parameters replaced (``ee_stiffness=[...]``); q0 by ``q0=``."""
        q0 = controller.pop("q0", None)
        return dataclasses.replace(self, controller_values={**self.controller_values, **controller},
                                   q0=self.q0.copy() if q0 is None else np.asarray(q0, dtype=float))

    def controller(self, robot: RobotModel | None = None) -> HicController:
        """The controller the node would run (law and protections) from the configured parameters."""
        return build_controller(self.robot() if robot is None else robot, self.controller_values)

    @property
    def dt(self) -> float:
        return float(self.sim.dt)

    @property
    def duration(self) -> float:
        """The configured duration [s] (hic_sim.duration; 2 s when it runs for ever)."""
        return float(self.sim.duration) if self.sim.duration > 0 else 2.0

    def wrench(self, t: float) -> np.ndarray:
        """F(t) at the end-effector [N, N·m] (the pushes elsewhere: :meth:`frame_wrenches`)."""
        return self.disturbance(t)

    def frame_wrenches(self, t: float) -> list[tuple[str, np.ndarray]]:
        """The pushes elsewhere than the hand at t: (robot frame, world [f; n] [N, N·m])."""
        return [(frame, d(t)) for frame, d in self.frame_disturbances]

    @property
    def point_source(self) -> str:
        """Where the controller's impedance points read their forces (point_force_source)."""
        return str(self.controller_values.get("point_force_source", "wrench"))

    def run(self, duration: float | None = None, ctrl: HicController | None = None,
            kick: np.ndarray | None = None, on_cycle=None) -> ClosedLoopResult:
        """The configured scenario offline for ``duration`` [s] (default :attr:`duration`); ``kick``: θ̇(0)
        [rad/s] (a small push, to watch it grow or decay); ``on_cycle(t, ctrl)`` before each cycle."""
        ctrl = self.controller() if ctrl is None else ctrl
        return run_closed_loop(ctrl, self.plant(), self.q0, self.duration if duration is None else duration, self.dt,
                               self.wrench, method=self.sim.integrator, substeps=self.sim.substeps, v0=kick,
                               on_cycle=on_cycle, frame_wrenches=self.frame_wrenches if self.frame_disturbances
                               else None, point_source=self.point_source)
