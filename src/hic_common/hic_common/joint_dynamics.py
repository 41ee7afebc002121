"""What a joint adds to the rigid bodies: rotor inertia (armature) and friction, per joint, by name.

A URDF describes links; the drive behind each joint adds a rotor inertia reflected through its gear (the
*armature* a [kg·m²], added to the diagonal of M(θ)) and friction

    τ_f(θ̇) = f_c · sign(θ̇) + f_v · θ̇          (Coulomb f_c [N·m], viscous f_v [N·m·s/rad])

which the law neither has in its model nor compensates unless told. Sources, each by joint name:

- a URDF's ``<dynamics friction="f_c" damping="f_v"/>`` (Pinocchio reads them; a URDF has no armature);
- an MJCF's ``<joint armature= damping= frictionloss=>`` (:func:`mjcf_joint_dynamics`), MuJoCo's defaults
  classes resolved as MuJoCo resolves them (a joint's ``class``, else the nearest ``childclass`` above it,
  each class inheriting from the one it is nested in) — a simulator's plant, the numbers it simulates;
- values given per joint (the node parameters ``joint_armature``, ``joint_friction_coulomb``,
  ``joint_friction_viscous``), e.g. identified on the arm itself.

Pure: no ROS, no MuJoCo (the MJCF is read as XML; meshes are not needed).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

from .errors import ModelError

__all__ = ["JointDynamics", "mjcf_joint_dynamics"]

_FIELDS = {"armature": "armature", "damping": "viscous", "frictionloss": "coulomb"}  # MJCF attribute -> field


@dataclass(frozen=True)
class JointDynamics:
    """One joint's drive: armature [kg·m²], Coulomb friction [N·m], viscous friction [N·m·s/rad]."""

    armature: float = 0.0
    coulomb: float = 0.0
    viscous: float = 0.0


def _defaults(root: ET.Element) -> dict[str, dict[str, float]]:
    """Every defaults class's joint attributes (those of _FIELDS), inherited down the nesting; 'main' is the
    top-level one."""
    classes: dict[str, dict[str, float]] = {"main": {}}

    def walk(node: ET.Element, inherited: dict[str, float], name: str) -> None:
        own = dict(inherited)
        joint = node.find("joint")
        if joint is not None:
            own.update({k: _number(joint, k) for k in _FIELDS if k in joint.attrib})
        classes[name] = own
        for child in node.findall("default"):
            walk(child, own, child.get("class", name))

    for top in root.findall("default"):
        walk(top, {}, top.get("class", "main"))
    return classes


def _number(el: ET.Element, attr: str) -> float:
    text = el.get(attr, "")
    try:
        return float(text)
    except ValueError:
        raise ModelError(f"MJCF joint '{el.get('name', '?')}': {attr}=\"{text}\" is not a number") from None


def mjcf_joint_dynamics(text: str, source: str = "MJCF") -> dict[str, JointDynamics]:
    """Every named joint of an MJCF (its XML text) with its armature, frictionloss (Coulomb) and damping
    (viscous), defaults classes resolved. ModelError when the text is not an MJCF."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(f"{source}: does not parse as XML ({exc})") from None
    if root.tag != "mujoco":
        raise ModelError(f"{source}: not an MJCF (its root is <{root.tag}>, not <mujoco>)")
    classes = _defaults(root)
    out: dict[str, JointDynamics] = {}

    def walk(node: ET.Element, childclass: str) -> None:
        for child in node:
            if child.tag == "joint" and child.get("name"):
                cls = child.get("class", childclass)
                if cls not in classes:
                    raise ModelError(f"{source}: joint '{child.get('name')}' names defaults class '{cls}', which "
                                     f"the file does not define (classes: {sorted(classes)})")
                values = dict(classes[cls])
                values.update({k: _number(child, k) for k in _FIELDS if k in child.attrib})
                out[child.get("name")] = JointDynamics(**{_FIELDS[k]: v for k, v in values.items()})
            elif child.tag == "body":
                walk(child, child.get("childclass", childclass))

    for world in root.findall("worldbody"):
        walk(world, "main")
    return out
