"""The ``hic_robot`` node's parameters (rclpy-free): the controller's, under the same names and rules, and the
loop's own (the robot interface, the pacing, the plant of the ``pinocchio`` interface, its disturbance,
in-process recording).

A config for today's nodes becomes one for this node by merging sections (:func:`from_sections`): the
controller's parameters as they are, the simulator's plant and duration, the disturbance's profile under
``disturbance_*``. Everything the controller validates is validated the same way (its schema's parameters
are this schema's); ``hic param`` works on this node as on the controller.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from hic_common.errors import ConfigError
from hic_common.schema import Param, PType, Schema
from hic_controller.parameters import SCHEMA as CONTROLLER_SCHEMA
from hic_sim.parameters import DISTURBANCE_SCHEMA, SIM_SCHEMA
from hic_sim.scene import SCENE_PARAMS

from .loop import PACINGS

__all__ = ["SCHEMA", "LOOP_PARAMS", "PLANT_PARAMS", "DISTURBANCE_PARAMS", "from_sections", "NODE"]

NODE = "hic_robot"
INTERFACES = ("pinocchio", "mujoco", "franka")
PLANT_PARAMS = ("initial_positions", "dt", "integrator", "substeps", "duration", "realtime_priority",
                "mujoco_integrator", "scene_objects", "scene_file", "self_collision",
                "contacts_every")  # the simulator's, by name
DISTURBANCE_PARAMS = ("profile", "force", "torque", "start_time", "duration", "frequency", "impulse_width",
                      "apply_frame")  # the disturbance's, as disturbance_<name>

LOOP_PARAMS = (
    Param("interface", PType.STRING, "pinocchio", "", "The robot behind the loop: pinocchio = hic_sim's plant "
          "stepped inside the loop (the disturbance in-process or from /external_wrench); mujoco = the same with "
          "hic_sim's MuJoCo engine, the arm touching scene_objects and the hand's sensor reading the contact; "
          "franka = a Franka through libfranka (pylibfranka), torque control, the robot pacing the loop "
          "(robot_ip)", choices=INTERFACES, read_only=True),
    Param("robot_ip", PType.STRING, "sim", "", "franka: the robot's address (its FCI); sim = start the simulated "
          "FR3 (hic_franka_sim: franky-sim, a MuJoCo FR3 speaking libfranka's protocol) in a process of its own on "
          "a free loopback address, pushed by the disturbance's external_wrench", read_only=True),
    Param("sim_wrench_publishers", PType.INT, 0, "", "robot_ip sim: the loop starts once the simulated robot has "
          "matched this many external_wrench publishers (hic run sets it from the config's disturbances)", min=0,
          max=100, read_only=True),
    Param("sim_joint_friction", PType.BOOL, True, "", "robot_ip sim: the simulated FR3's joint friction (MuJoCo "
          "frictionloss, up to 1.1 N·m per joint, as a real arm has); false = none (then friction_compensation "
          "false too: compensating a friction the arm lacks drives it)", read_only=True),
    Param("realtime_config", PType.STRING, "auto", "", "franka: libfranka's RealtimeConfig. enforce = refuse to "
          "run without a realtime kernel (what a real arm wants); ignore = run anyway; auto = enforce for an arm, "
          "ignore for robot_ip sim", choices=("auto", "enforce", "ignore"), read_only=True),
    Param("error_recovery", PType.BOOL, False, "", "franka: a robot found in Reflex (an earlier error) at start is "
          "recovered by libfranka's automatic error recovery (said on the console); false = refuse to start, "
          "naming the errors. An error during the run always stops it", read_only=True),
    Param("collision_torque_thresholds", PType.DOUBLE_ARRAY, (), "N·m", "franka: per joint, above this external "
          "torque the robot stops with a reflex (libfranka's lower and upper collision thresholds alike)",
          size="0|7", min=0.0, read_only=True, default_doc="[] = the robot's own"),
    Param("collision_force_thresholds", PType.DOUBLE_ARRAY, (), "N, N·m", "franka: [fx, fy, fz, nx, ny, nz] at the "
          "end-effector, above which the robot stops with a reflex (with collision_torque_thresholds)",
          size="0|6", min=0.0, read_only=True, default_doc="[] = the robot's own"),
    Param("pacing", PType.STRING, "realtime", "", "realtime: one cycle per dt on the wall clock (a start more than "
          "one period late is a miss); fast: cycles back to back (a simulation as fast as it goes); robot: the "
          "interface paces (a real arm)", choices=PACINGS, read_only=True),
    Param("wrench_source", PType.STRING, "config", "", "config: the disturbance_* profile, in-process (exact; "
          "pinocchio); topic: the newest /external_wrench (the disturbance node), its age checked against "
          "input_timeout; robot: the robot's own measurement (franka: -O_F_ext_hat_K, libfranka's estimate)",
          choices=("config", "topic", "robot"), read_only=True),
    Param("bag", PType.STRING, "", "", "Record every cycle into this bag folder from inside the process (a writer "
          "thread; the same rosbag2/MCAP format as hic_recorder); '' = off", read_only=True),
    Param("publish_clock", PType.BOOL, True, "", "Publish /clock (the loop's time) with the joint states; one loop "
          "per arm: only the first arm's does", read_only=True),
    Param("publish_every", PType.INT, 10, "cycles", "Publish /joint_states, the efforts, /clock and ~/status over "
          "DDS every N cycles (for tools and views; every publish costs the loop's process time the loop shares "
          "with it); the bag records every cycle regardless", min=1, max=10000),
)

_SIM = {p.name: p for p in SIM_SCHEMA}
_DIST = {p.name: p for p in DISTURBANCE_SCHEMA}


def _renamed(p: Param, name: str) -> Param:
    from dataclasses import replace

    return replace(p, name=name, read_only=True)


SCHEMA = Schema(NODE, (
    *CONTROLLER_SCHEMA,
    *LOOP_PARAMS,
    *(_renamed(_SIM[n], n) for n in PLANT_PARAMS),
    *(_renamed(_DIST[n], f"disturbance_{n}") for n in DISTURBANCE_PARAMS),
))


def from_sections(controller: Mapping[str, Any], sim: Mapping[str, Any] | None = None,
                  disturbance: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """This node's parameters from a config's sections (``ros__parameters`` of each): the controller's as given
    (``use_sim_time`` dropped: the loop's clock is the robot's), the simulator's plant and duration (its
    ``engine`` as the ``interface``: pinocchio or mujoco, with the scene), the disturbance as ``disturbance_*``
    (none: profile none)."""
    out = {k: v for k, v in controller.items() if k in CONTROLLER_SCHEMA.by_name}
    if sim:
        engine = sim.get("engine", "pinocchio")
        if engine not in ("pinocchio", "mujoco"):
            raise ConfigError("engine", f"hic_sim.engine '{engine}' is not one of ['pinocchio', 'mujoco']")
        for key in SCENE_PARAMS:
            if sim.get(key) and engine != "mujoco":
                raise ConfigError(key, "the scene needs engine: mujoco (the pinocchio engine has no contact)")
        out["interface"] = engine
    for k in PLANT_PARAMS:
        if sim and k in sim:
            out[k] = sim[k]
    if sim and "robot" in sim and "robot" not in out:
        out["robot"] = sim["robot"]
    if disturbance:
        for k in DISTURBANCE_PARAMS:
            if k in disturbance:
                out[f"disturbance_{k}"] = disturbance[k]
    else:
        out["disturbance_profile"] = "none"
    return out
