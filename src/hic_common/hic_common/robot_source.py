"""Where a node's robot comes from: the parameters every node with a model shares, and their resolution.

The robot is, in this order of precedence (what ros2_control's controller manager and
robot_state_publisher users expect):

1. ``robot_description`` — the URDF XML as a string parameter (what the controller manager hands
   its controllers),
2. ``robot_description_file`` — a path to a ``.urdf``,
3. the ``/robot_description`` topic (``std_msgs/String``, transient local, as robot_state_publisher
   publishes it) when both are empty and ``robot`` is ``''``,
4. ``robot`` — a built-in name (``planar4``, ``panda``, ``ur5``, ``xarm7``), a shortcut for its URDF.

``joints``, ``locked_positions``, ``ee_frame``, ``base_frame``, ``task`` and ``gravity`` then cut
and use it (see :mod:`hic_common.model`); ``joint_dynamics_file``, ``joint_armature`` and
``joint_friction_*`` give its joints' drives (:mod:`hic_common.joint_dynamics`). Pure, except
:func:`resolve_robot` (rclpy, for the topic).
"""

from __future__ import annotations

import os
import re

from hic_common.model import (
    GRAVITY,
    ROBOTS,
    RobotDescription,
    RobotModel,
    build_robot,
    describe_builtin,
    urdf_robot_name,
)

from .errors import ModelError
from .joint_dynamics import JointDynamics, mjcf_joint_dynamics
from .schema import Param, ParamValues, PType, Schema

__all__ = ["ROBOT_PARAMS", "ROBOT_SCHEMA", "description_of", "needs_topic", "node_description", "resolve_robot",
           "resolve_uri",
           "ROBOT_DESCRIPTION_TOPIC"]

ROBOT_DESCRIPTION_TOPIC = "/robot_description"

ROBOT_PARAMS: tuple[Param, ...] = (
    Param("robot", PType.STRING, "planar4", "", "Built-in robot by name, used when robot_description and "
          "robot_description_file are empty ('' = wait for the /robot_description topic)",
          choices=(*ROBOTS, ""), read_only=True),
    Param("robot_description", PType.STRING, "", "", "The robot's URDF XML (what ros2_control hands its "
          "controllers); first in precedence", read_only=True, default_doc="'' = none"),
    Param("robot_description_file", PType.STRING, "", "", "The robot's .urdf: a path, or package://PKG/REL "
          "(resolved by the ament index); used when robot_description is empty", read_only=True,
          default_doc="'' = none"),
    Param("robot_description_timeout", PType.DOUBLE, 10.0, "s", "How long to wait for /robot_description when "
          "the robot comes from the topic", min=0.0, max=3600.0, read_only=True),
    Param("joints", PType.STRING_ARRAY, (), "", "The joints that move, in the URDF's tree order; every other joint "
          "is locked", read_only=True, default_doc="[] = every movable joint (built-ins: their arm)"),
    Param("locked_positions", PType.DOUBLE_MAP, {}, "rad", "Positions of the locked joints by name "
          "(locked_positions.<joint>: value)", read_only=True, default_doc="{} = the URDF's neutral"),
    Param("ee_frame", PType.STRING, "", "", "End-effector frame: any frame of the URDF", read_only=True,
          default_doc="'' = the chain's one tip (built-ins: their hand)"),
    Param("base_frame", PType.STRING, "", "", "Frame the task is expressed in, fixed to the world", read_only=True,
          default_doc="'' = the model root"),
    Param("task", PType.STRING, "", "", "Task space", choices=("", "planar", "position", "pose"), read_only=True,
          default_doc="'' = per robot: built-ins theirs, else pose for 7+ joints, position for 3-6"),
    Param("gravity", PType.DOUBLE_ARRAY, GRAVITY, "m/s²", "Gravity, world frame", size="3", read_only=True),
    Param("joint_dynamics_file", PType.STRING, "", "", "An MJCF (a path or package://) whose joints, by name, give "
          "each joint's armature, Coulomb friction (frictionloss) and viscous friction (damping): a simulator's "
          "plant", read_only=True, default_doc="'' = the URDF's <dynamics friction damping>, no armature"),
    Param("joint_armature", PType.DOUBLE_ARRAY, (), "kg·m²", "Each joint's rotor inertia, added to M's diagonal, "
          "in joints order", read_only=True, default_doc="[] = joint_dynamics_file's, else 0"),
    Param("joint_friction_coulomb", PType.DOUBLE_ARRAY, (), "N·m", "Each joint's Coulomb friction, in joints order",
          read_only=True, default_doc="[] = joint_dynamics_file's, else the URDF's friction"),
    Param("joint_friction_viscous", PType.DOUBLE_ARRAY, (), "N·m·s/rad", "Each joint's viscous friction, in joints "
          "order", read_only=True, default_doc="[] = joint_dynamics_file's, else the URDF's damping"),
    Param("load_mass", PType.DOUBLE, 0.0, "kg", "The load the arm carries at its end-effector (a tool, a grasped "
          "object; libfranka's set_load), in the model's dynamics: its weight in g(θ), its inertia in M(θ). "
          "(payload_mass, on the controller, is the part beyond an F/T sensor, taken off the measured wrench.)",
          min=0.0, max=1000.0, read_only=True),
    Param("load_com", PType.DOUBLE_ARRAY, (0.0, 0.0, 0.0), "m", "The load's centre of mass in the end-effector "
          "frame (ee_frame)", size="3", read_only=True),
    Param("load_inertia", PType.DOUBLE_ARRAY, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), "kg·m²", "The load's inertia "
          "about its centre of mass, on the end-effector frame's axes: Ixx, Iyy, Izz, Ixy, Ixz, Iyz (0: a point "
          "mass)", size="6", read_only=True),
)
"""The robot parameters of every node that holds a model (the simulator, the controller)."""

ROBOT_SCHEMA = Schema("robot", ROBOT_PARAMS)
"""The robot parameters alone: read before the rest of a node's schema (they decide its defaults)."""


def needs_topic(values: ParamValues) -> bool:
    """Whether the robot comes from the /robot_description topic (nothing else names it)."""
    return not values.robot_description and not values.robot_description_file and not values.robot


def description_of(values: ParamValues, urdf_from_topic: str | None = None) -> RobotDescription:
    """The robot description the parameters name (see the module docstring for the precedence)."""
    overrides = dict(locked=dict(values.locked_positions), base_frame=values.base_frame,
                     gravity=tuple(values.gravity), joint_dynamics=joint_dynamics_of(values),
                     armature=tuple(values.joint_armature), coulomb=tuple(values.joint_friction_coulomb),
                     viscous=tuple(values.joint_friction_viscous), load_mass=values.load_mass,
                     load_com=tuple(values.load_com), load_inertia=tuple(values.load_inertia))
    if values.joints:
        overrides["joints"] = tuple(values.joints)
    if values.robot_description or values.robot_description_file or needs_topic(values):
        if values.robot_description:
            urdf, name = values.robot_description, ""
        elif values.robot_description_file:
            path, urdf = read_uri("robot_description_file", values.robot_description_file)
            urdf = absolute_resources(urdf, os.path.dirname(os.path.abspath(path)))
            name = ""
        else:
            if urdf_from_topic is None:
                raise ModelError("robot is '' and robot_description, robot_description_file are empty: the robot "
                                 f"must come from {ROBOT_DESCRIPTION_TOPIC}")
            urdf, name = urdf_from_topic, ""
        return RobotDescription(urdf=urdf, name=name or urdf_robot_name(urdf), ee_frame=values.ee_frame,
                                task=values.task, **overrides)
    return describe_builtin(values.robot, values.ee_frame or None, values.task or None, **overrides)


def read_uri(param: str, uri: str) -> tuple[str, str]:
    """(the file's path, its text) of a parameter's path or package:// URI; ModelError naming the parameter."""
    path = resolve_uri(uri)
    try:
        with open(path) as f:
            return path, f.read()
    except OSError as exc:
        raise ModelError(f"{param} '{uri}': cannot read {path} ({exc.strerror})") from None


def joint_dynamics_of(values: ParamValues) -> dict[str, JointDynamics]:
    """The joints' drives ``joint_dynamics_file`` names, by joint ({} when it is empty)."""
    if not values.joint_dynamics_file:
        return {}
    _path, text = read_uri("joint_dynamics_file", values.joint_dynamics_file)
    found = mjcf_joint_dynamics(text, f"joint_dynamics_file '{values.joint_dynamics_file}'")
    moving = [j for j in values.joints if j not in found]
    if moving:
        raise ModelError(f"joint_dynamics_file '{values.joint_dynamics_file}' has no joint {moving} (its joints: "
                         f"{sorted(found)})")
    return found


def absolute_resources(urdf: str, folder: str) -> str:
    """``urdf`` with every relative ``filename`` (a mesh next to the file: ``meshes/link0.dae``) made a
    ``file://`` URI in ``folder``: the text then stands on its own when published on /robot_description (the
    view, rviz and Pinocchio find the meshes without knowing where the file was). package://, file:// and
    absolute paths are left as they are."""
    return re.sub(r'filename="(?![A-Za-z][A-Za-z0-9+.-]*://|/)([^"]+)"',
                  lambda m: f'filename="file://{folder}/{m.group(1)}"', urdf)


def resolve_uri(path: str) -> str:
    """A file path from ``package://PKG/REL`` (the package's share folder, by the ament index, as ROS
    resolves it; else an installed Python package's folder: ``package://franky_sim/assets/fr3.urdf``),
    ``file://PATH`` or a plain path."""
    if path.startswith("file://"):
        return path[len("file://"):]
    if not path.startswith("package://"):
        return path
    pkg, _, rel = path[len("package://"):].partition("/")
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:  # pragma: no cover - ament_index_python is in every ROS install
        raise ModelError(f"'{path}': package:// needs ament_index_python") from None
    try:
        return f"{get_package_share_directory(pkg)}/{rel}"
    except PackageNotFoundError:
        pass
    import importlib.util

    spec = importlib.util.find_spec(pkg) if pkg.isidentifier() else None
    if spec is not None and spec.submodule_search_locations:
        return f"{list(spec.submodule_search_locations)[0]}/{rel}"
    raise ModelError(f"'{path}': no package '{pkg}' in the ament index (AMENT_PREFIX_PATH) nor among the Python "
                     "packages") from None


def node_description(node, values: ParamValues) -> RobotDescription:
    """The robot description a node's parameters name, waiting for /robot_description if that is the source."""
    urdf = wait_for_robot_description(node, values.robot_description_timeout) if needs_topic(values) else None
    return description_of(values, urdf)


def resolve_robot(node, values: ParamValues) -> tuple[RobotModel, str]:
    """The node's robot model and its URDF text (see :func:`node_description`)."""
    desc = node_description(node, values)
    return build_robot(desc), desc.urdf


def wait_for_robot_description(node, timeout: float) -> str:
    """The newest ``std_msgs/String`` on /robot_description (transient local); ModelError after ``timeout``.

    Waits on that subscription alone: the node's parameter services are not answered meanwhile, so
    nobody (a recorder's snapshot) reads its parameters before they are declared.
    """
    from rclpy.wait_for_message import wait_for_message
    from std_msgs.msg import String

    from .qos import LATCHED

    ok, msg = wait_for_message(String, node, ROBOT_DESCRIPTION_TOPIC, qos_profile=LATCHED, time_to_wait=timeout)
    got = [msg.data] if ok else []
    if not got:
        raise ModelError(f"no robot: robot is '' and nothing came on {ROBOT_DESCRIPTION_TOPIC} within {timeout:g} s "
                         "(start robot_state_publisher or a hic_sim that publishes it, or set robot_description_file "
                         "or robot)")
    return got[-1]
