"""MuJoCo as the simulator's second engine: the same robot, the same step contract as :func:`hic_sim.dynamics.step`.

The robot comes from the same :class:`~hic_common.model.RobotDescription` the Pinocchio plant is built from; MuJoCo
compiles the URDF itself after :func:`mujoco_urdf` has prepared it:

- every ``filename`` resolved (``package://``, ``file://``, relative to the description's folder);
- ``<visual>`` elements dropped (MuJoCo reads no COLLADA, and contact uses ``<collision>``);
- the joints the description does not move (``joints``, ``locked_positions``) made fixed at their locked
  position, as Pinocchio's reduced model does;
- static bodies kept (``fusestatic`` off), so a frame on a fixed joint (the hand, a sensor) is a body;
- the URDF's ``<dynamics>`` damping and friction and its joint limits left out of the dynamics, as the Pinocchio
  plant does (θ one coordinate per joint, integrated as such).

The dynamics are then the same equation (a test compares the mass matrices)::

    M(θ) θ̈ + h(θ, θ̇) = τ + Σ J_f(θ)ᵀ F_f          [N·m]

with τ and the wrenches held over the step (zero-order hold). A wrench F_f = [f; n] [N, N·m], world frame at the
origin of frame f, goes to MuJoCo as ``xfrc_applied`` on the frame's body: the force at the body's centre of
mass and the moment n + (p_f − p_com) × f, both taken at the start of the step. Integrators: ``rk4`` (MuJoCo's
classical Runge–Kutta), ``euler`` (MuJoCo's semi-implicit Euler), ``implicitfast`` (for stiff contact).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hic_common.errors import ConfigError, InputError, ModelError
from hic_common.model import RobotDescription, RobotModel

from .dynamics import SimState
from .scene import SceneObject, parse_scene, rpy_matrix

__all__ = ["MUJOCO_INTEGRATORS", "SCENE_PREFIX", "Contact", "MujocoPlant", "mujoco_urdf", "scene_plant",
           "scene_file_spec", "scene_file_objects", "scene_of"]

MUJOCO_INTEGRATORS = ("rk4", "euler", "implicitfast")
SCENE_PREFIX = "scene/"  # the names a scene_file's bodies and geoms take in the robot's model


@dataclass(frozen=True)
class Contact:
    """One point where the arm touches the scene (or, with self_collision, itself): the arm's link (its MuJoCo
    body), the object's name (a scene geom's; a link's name for a self-contact), the point [m] and the force
    the object exerts on the link there [N] (normal + friction), world frame, and the overlap of the two
    surfaces [m] (positive: penetration)."""

    link: str
    object: str
    position: np.ndarray
    force: np.ndarray
    depth: float


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b of two 3-vectors (np.cross's axis handling would dominate the sensing's hot path)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _floats(text: str | None, default: tuple[float, float, float]) -> np.ndarray:
    return np.array([float(x) for x in text.split()]) if text else np.array(default, dtype=float)


def mujoco_urdf(desc: RobotDescription, moving: Sequence[str]) -> str:
    """The description's URDF as MuJoCo compiles it into the same robot (see the module). ``moving``: the joints
    that stay movable (the model's, in order); every other movable joint becomes fixed at its locked position
    (``desc.locked``, else 0)."""
    from hic_common.robot_source import resolve_uri

    try:
        root = ET.fromstring(desc.urdf)
    except ET.ParseError as exc:
        raise ModelError(f"robot '{desc.name}': the robot description does not parse as XML ({exc})") from None
    for link in root.iter("link"):
        for visual in list(link.findall("visual")):
            link.remove(visual)
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if name:
            mesh.set("filename", resolve_uri(name))
    for joint in root.iter("joint"):
        kind = joint.get("type", "")
        name = joint.get("name", "")
        for tag in ("dynamics", "limit", "safety_controller", "mimic"):
            for el in list(joint.findall(tag)):
                joint.remove(el)
        if kind in ("fixed", "floating", "planar") or name in moving:
            continue
        value = float(desc.locked.get(name, 0.0))
        origin = joint.find("origin")
        if origin is None:
            origin = ET.SubElement(joint, "origin")
        xyz = _floats(origin.get("xyz"), (0.0, 0.0, 0.0))
        R = rpy_matrix(_floats(origin.get("rpy"), (0.0, 0.0, 0.0)))
        ax = joint.find("axis")
        axis = _floats(None if ax is None else ax.get("xyz"), (1.0, 0.0, 0.0))
        if kind == "prismatic":
            xyz = xyz + R @ (axis / np.linalg.norm(axis)) * value
        else:  # revolute, continuous: the child turned by the locked angle about the joint's axis
            R = R @ pin.exp3(axis / np.linalg.norm(axis) * value)
        origin.set("xyz", " ".join(repr(float(x)) for x in xyz))
        origin.set("rpy", " ".join(repr(float(x)) for x in pin.rpy.matrixToRpy(R)))
        joint.set("type", "fixed")
        if ax is not None:
            joint.remove(ax)
    for old in list(root.findall("mujoco")):
        root.remove(old)
    extra = ET.SubElement(root, "mujoco")
    ET.SubElement(extra, "compiler", fusestatic="false", discardvisual="false", strippath="false",
                  balanceinertia="false", inertiafromgeom="false")  # the URDF's inertias only, never the geoms'
    return ET.tostring(root, encoding="unicode")


class MujocoPlant:
    """The robot in MuJoCo, stepped like :func:`hic_sim.dynamics.step` (see the module). ``robot`` is the Pinocchio
    model of the same description (the joint order, the frames); its data is never touched."""

    def __init__(self, desc: RobotDescription, robot: RobotModel, integrator: str = "rk4",
                 scene: Sequence[SceneObject] = (), self_collision: bool = False, scene_file: str = "") -> None:
        import mujoco

        if integrator not in MUJOCO_INTEGRATORS:
            raise InputError(f"integrator '{integrator}' is not one of {MUJOCO_INTEGRATORS} (the MuJoCo engine)")
        self.robot = robot
        self.scene = list(scene)
        try:
            spec = mujoco.MjSpec.from_string(mujoco_urdf(desc, robot.joint_names))
        except ValueError as exc:
            raise ModelError(f"robot '{desc.name}': MuJoCo refuses its URDF: {str(exc).strip()}") from None
        # the arm's geoms touch the scene's (contype 2 / conaffinity 1 against 1 / 2); each other only with
        # self_collision (MuJoCo never collides a body with its parent)
        for g in spec.geoms:
            g.contype, g.conaffinity = (3, 3) if self_collision else (2, 1)
        for obj in self.scene:
            _add_object(mujoco, spec, obj)
        if scene_file:  # its bodies and geoms fixed to the world, named scene/<name>
            spec.attach(scene_file_spec(scene_file), prefix=SCENE_PREFIX, frame=spec.worldbody.add_frame())
        try:
            self.model = spec.compile()
        except ValueError as exc:
            raise ModelError(f"robot '{desc.name}': MuJoCo refuses the model: {str(exc).strip()}") from None
        m = self.model
        m.opt.gravity[:] = np.asarray(desc.gravity, dtype=float)
        m.opt.integrator = {"rk4": mujoco.mjtIntegrator.mjINT_RK4, "euler": mujoco.mjtIntegrator.mjINT_EULER,
                            "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}[integrator]
        m.dof_damping[:] = 0.0
        m.dof_frictionloss[:] = 0.0
        m.dof_armature[:] = 0.0
        names = [m.joint(i).name for i in range(m.njnt)]
        if names != list(robot.joint_names):
            raise ModelError(f"robot '{desc.name}': MuJoCo's joints {names} are not the model's "
                             f"{list(robot.joint_names)}")
        if m.nq != m.nv or m.nv != robot.nv:
            raise ModelError(f"robot '{desc.name}': MuJoCo has nq {m.nq}, nv {m.nv} for the model's {robot.nv} "
                             "joints (only revolute and prismatic joints are simulated in MuJoCo)")
        self.data = mujoco.MjData(m)
        self._mj = mujoco
        self._robot_body = np.zeros(m.nbody, dtype=bool)  # bodies of the arm (not the world, not the scene)
        self._robot_body[1:] = [not m.body(b).name.startswith(SCENE_PREFIX) for b in range(1, m.nbody)]
        self._sensed: dict[int, np.ndarray] = {}  # frame id -> bodies its sensor carries (mask)
        self._forward_q: tuple | None = None  # (θ, θ̇, τ, wrenches) MuJoCo's contacts were last computed at
        self._bodies: dict[int, tuple[int, int]] = {}  # Pinocchio frame -> (MuJoCo body, its link's frame)

    def body_of(self, frame_id: int) -> tuple[int, int]:
        """(MuJoCo body, Pinocchio frame of that body's link) carrying the Pinocchio frame ``frame_id``: the frame's
        own link, or the nearest link up its chain of fixed frames (they share the link's rigid body)."""
        if frame_id in self._bodies:
            return self._bodies[frame_id]
        model, mj = self.robot.model, self._mj
        fid = frame_id
        while True:
            bid = mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_BODY, model.frames[fid].name)
            if bid >= 0 or fid == 0:
                break
            fid = model.frames[fid].parentFrame
        if bid < 0:
            raise ModelError(f"frame '{model.frames[frame_id].name}' has no body in the MuJoCo model")
        self._bodies[frame_id] = (bid, fid)
        return bid, fid

    def step(self, state: SimState, tau: np.ndarray, wrench: np.ndarray | None, dt: float,
             wrenches: Sequence[tuple[int, np.ndarray]] = ()) -> SimState:
        """Advance ``state`` by ``dt`` [s] with τ [N·m] and the wrenches [N, N·m] held: ``wrench`` at the robot's
        end-effector frame, each of ``wrenches`` (Pinocchio frame id, world [f; n] at its origin) at its frame."""
        acting = [(self.robot.frame_id, wrench)] if wrench is not None else []
        self._load(state, tau, [*acting, *wrenches])
        self.model.opt.timestep = dt
        self._mj.mj_step(self.model, self.data)
        self._forward_q = None
        return SimState(t=state.t + dt, q=self.data.qpos.copy(), v=self.data.qvel.copy())

    def _load(self, state: SimState, tau: np.ndarray, wrenches: Sequence[tuple[int, np.ndarray]]) -> None:
        """MuJoCo's data at ``state`` with τ and the wrenches (frame id, world [f; n] at its origin) applied."""
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (self.robot.nv,) or not math.isfinite(tau.sum()):
            raise InputError(f"tau must be {self.robot.nv} finite values, got {tau}")
        m, d, mj = self.model, self.data, self._mj
        d.qpos[:] = state.q
        d.qvel[:] = state.v
        d.qfrc_applied[:] = tau
        d.xfrc_applied[:] = 0.0
        acting = [(f, np.asarray(w, dtype=float)) for f, w in wrenches if np.any(w)]
        if acting:
            mj.mj_kinematics(m, d)
            mj.mj_comPos(m, d)
            for fid, w in acting:
                if w.shape != (6,) or not math.isfinite(w.sum()):
                    raise InputError(f"wrench must be 6 finite values [f; n], got {w}")
                bid, _link = self.body_of(fid)
                p_f = self.frame_position(fid)
                d.xfrc_applied[bid, :3] += w[:3]
                d.xfrc_applied[bid, 3:] += w[3:] + _cross(p_f - d.xipos[bid], w[:3])

    def frame_position(self, frame_id: int) -> np.ndarray:
        """The world position [m] of Pinocchio frame ``frame_id`` in MuJoCo's current kinematics (``data.xpos``):
        its link's body pose and the frame's fixed offset on it."""
        bid, link = self.body_of(frame_id)
        d = self.data
        if link == frame_id:
            return d.xpos[bid].copy()
        frames = self.robot.model.frames  # both placed in the same joint's frame (one rigid body)
        offset = frames[link].placement.inverse() * frames[frame_id].placement
        return d.xpos[bid] + d.xmat[bid].reshape(3, 3) @ offset.translation

    def carried_bodies(self, frame_id: int) -> np.ndarray:
        """Mask of the bodies an F/T sensor at ``frame_id`` carries: the frame's link and every body welded
        beyond it (no joint in between: a hand's fingers locked, a tool)."""
        if frame_id in self._sensed:
            return self._sensed[frame_id]
        m = self.model
        bid, _link = self.body_of(frame_id)
        mask = np.zeros(m.nbody, dtype=bool)
        mask[bid] = True
        for b in range(bid + 1, m.nbody):  # bodies come after their parents
            if mask[m.body_parentid[b]] and m.body_dofnum[b] == 0:
                mask[b] = True
        self._sensed[frame_id] = mask
        return mask

    def contact_wrench(self, state: SimState, tau: np.ndarray, frame_id: int,
                       wrenches: Sequence[tuple[int, np.ndarray]] = ()) -> np.ndarray:
        """The scene's contact wrench on the bodies an F/T sensor at ``frame_id`` carries [f N; n N·m], world frame
        at the frame's origin (the convention of the wrenches in :meth:`step`), at ``state`` under τ [N·m] and
        the other wrenches (frame id, world [f; n]) held: the contact answers everything that pushes the arm."""
        m, d, mj = self.model, self.data, self._mj
        self._forward(state, tau, wrenches)
        mask = self.carried_bodies(frame_id)
        p = self.frame_position(frame_id)
        out = np.zeros(6)
        f6 = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
            on1, on2 = mask[b1], mask[b2]
            if on1 == on2:  # not this sensor's, or both sides on it
                continue
            mj.mj_contactForce(m, d, i, f6)
            frame = c.frame.reshape(3, 3)  # rows: the normal (from geom1 to geom2), two tangents
            force = frame.T @ f6[:3]  # on geom2, by geom1
            torque = frame.T @ f6[3:]
            if on1:
                force, torque = -force, -torque
            out[:3] += force
            out[3:] += torque + _cross(c.pos - p, force)
        return out

    def contacts(self, state: SimState, tau: np.ndarray,
                 wrenches: Sequence[tuple[int, np.ndarray]] = ()) -> list[Contact]:
        """Every contact of the arm at ``state`` under τ [N·m] and the wrenches held (as :meth:`contact_wrench`),
        one :class:`Contact` each, the force on the arm's side. Summed over the contacts of the bodies an F/T
        sensor carries, the forces are :meth:`contact_wrench`'s force. A contact of the arm with itself is
        listed once, the force on geom2's link."""
        m, d, mj = self.model, self.data, self._mj
        self._forward(state, tau, wrenches)
        out = []
        f6 = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
            if not (self._robot_body[b1] or self._robot_body[b2]):
                continue
            mj.mj_contactForce(m, d, i, f6)
            force = c.frame.reshape(3, 3).T @ f6[:3]  # on geom2, by geom1
            if self._robot_body[b2]:
                link, other = b2, (m.geom(c.geom1).name or m.body(b1).name)
            else:
                link, other, force = b1, (m.geom(c.geom2).name or m.body(b2).name), -force
            if self._robot_body[b1] and self._robot_body[b2]:
                other = m.body(b1).name  # (self-contact: the other link)
            out.append(Contact(m.body(link).name, other, c.pos.copy(), force, float(-c.dist)))
        return out

    def contact_joint_torques(self, state: SimState, tau: np.ndarray,
                              wrenches: Sequence[tuple[int, np.ndarray]] = ()) -> np.ndarray:
        """The scene's contact forces on the arm as joint torques [N·m] (Σ J_cᵀ f_c: MuJoCo's constraint force; the
        engine keeps no other constraint) at ``state`` under τ and the wrenches held."""
        self._forward(state, tau, wrenches)
        return self.data.qfrc_constraint.copy()

    def _forward(self, state: SimState, tau: np.ndarray, wrenches: Sequence[tuple[int, np.ndarray]]) -> None:
        """MuJoCo's forward pass at ``state`` with τ and the wrenches applied (its contacts and their forces), once
        per state and inputs."""
        key = (state.q, state.v, np.asarray(tau, dtype=float), [(f, np.asarray(w, dtype=float)) for f, w in wrenches])
        f = self._forward_q
        if f is not None and all(np.array_equal(a, b) for a, b in zip(f[:3], key[:3], strict=True)) and \
                len(f[3]) == len(key[3]) and all(fa == fb and np.array_equal(wa, wb)
                                                 for (fa, wa), (fb, wb) in zip(f[3], key[3], strict=True)):
            return
        self._load(state, tau, wrenches)
        self._mj.mj_forward(self.model, self.data)
        self._forward_q = (state.q.copy(), state.v.copy(), key[2].copy(), [(fi, w.copy()) for fi, w in key[3]])

    def overlaps(self, q: np.ndarray, tolerance: float = 1e-4) -> list[str]:
        """What of the scene the arm at posture θ [rad] is inside, deeper than ``tolerance`` [m]: one line each,
        the object, the link and by how much (a start inside an object would fling the arm out)."""
        m, d, mj = self.model, self.data, self._mj
        d.qpos[:] = q
        d.qvel[:] = 0.0
        mj.mj_forward(m, d)
        self._forward_q = None
        deepest: dict[tuple[str, str], float] = {}
        for i in range(d.ncon):
            c = d.contact[i]
            if c.dist >= -tolerance:
                continue
            b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
            if self._robot_body[b1] == self._robot_body[b2]:
                continue  # (the arm with itself: self_collision's business)
            geom, body = (c.geom1, b2) if not self._robot_body[b1] else (c.geom2, b1)
            key = (m.geom(geom).name, m.body(body).name)
            deepest[key] = max(deepest.get(key, 0.0), -c.dist)
        return [f"'{obj}' overlaps {link} by {depth * 1e3:.1f} mm" for (obj, link), depth in sorted(deepest.items())]

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(θ) [kg·m², kg] as MuJoCo has it (dense)."""
        m, d, mj = self.model, self.data, self._mj
        d.qpos[:] = q
        mj.mj_forward(m, d)
        self._forward_q = None  # (the data no longer holds the sensing's state)
        M = np.zeros((m.nv, m.nv))
        mj.mj_fullM(m, d, M)
        return M


def scene_file_spec(path: str):
    """The MJCF scene file at ``path`` as a MuJoCo spec to attach to the robot's: its geoms made to touch the arm
    (contype 1 / conaffinity 2, as scene_objects; their own friction, solref and solimp, taking precedence over
    the arm's: priority 1). ConfigError (``scene_file``) when MuJoCo cannot read it, or a body has a joint (a
    moving object would need a state of its own: only a static scene is simulated)."""
    import mujoco

    try:
        child = mujoco.MjSpec.from_file(str(path))
    except (ValueError, OSError) as exc:
        raise ConfigError("scene_file", f"MuJoCo cannot read {path}: {str(exc).strip()}") from None
    moving = [j.name or f"joint {i} of body '{j.parent.name}'" for i, j in enumerate(child.joints)]
    if moving:
        raise ConfigError("scene_file", f"{path}: the scene's bodies must be fixed to the world, {moving} is a "
                                        "joint (only a static scene is simulated: remove the joints or freejoints)")
    for g in child.geoms:
        g.contype, g.conaffinity, g.priority = 1, 2, 1
    return child


SCENE_FILE_SIZES = {"plane": 2, "box": 3, "sphere": 1, "cylinder": 2}  # the shapes the view draws: their size values


def scene_file_objects(path: str) -> tuple[list[SceneObject], list[str]]:
    """What of an MJCF scene file the view can draw as :class:`SceneObject` (world pose, size, friction): its
    planes, boxes, spheres and cylinders, named ``scene/<geom>``; and the names of the geoms it cannot (meshes,
    capsules, ...). ConfigError as :func:`scene_file_spec`."""
    import mujoco

    m = scene_file_spec(path).compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    out, skipped = [], []
    for i in range(m.ngeom):
        kind = mujoco.mjtGeom(m.geom_type[i]).name.removeprefix("mjGEOM_").lower()
        name = SCENE_PREFIX + (m.geom(i).name or f"geom{i}")
        if kind not in SCENE_FILE_SIZES:
            skipped.append(f"{name} ({kind})")
            continue
        dims = tuple(float(x) for x in m.geom_size[i][:SCENE_FILE_SIZES[kind]])
        if kind == "plane" and not all(dims):
            dims = ()  # infinite
        rpy = tuple(float(x) for x in pin.rpy.matrixToRpy(d.geom_xmat[i].reshape(3, 3)))
        out.append(SceneObject(name, kind, tuple(float(x) for x in d.geom_xpos[i]), rpy, dims,
                               float(m.geom_friction[i][0])))
    return out, skipped


def scene_plant(desc: RobotDescription, robot: RobotModel, values, q0: np.ndarray) -> MujocoPlant:
    """The MuJoCo engine for ``desc`` with the scene its parameters describe (``values``: the simulator's or the
    one-process loop's, their ``mujoco_integrator``, ``scene_objects`` checked against ``dt``, ``self_collision``,
    ``scene_file`` as a path or package:// URI). ConfigError when the arm at ``q0`` [rad] starts inside the scene,
    naming the objects and by how much."""
    from hic_common.robot_source import resolve_uri

    if desc.has_load:
        raise ConfigError("load_mass", "a load is in the Pinocchio model only: the MuJoCo engine builds its "
                          "arm from the URDF without it (engine: pinocchio)")
    plant = MujocoPlant(desc, robot, values.mujoco_integrator, parse_scene(values.scene_objects, values.dt),
                        values.self_collision, resolve_uri(values.scene_file) if values.scene_file else "")
    inside = plant.overlaps(q0)
    if inside:
        raise ConfigError("scene_objects", "the arm starts inside the scene: " + "; ".join(inside)
                          + " (move the object or the initial_positions)")
    return plant


def scene_of(sim_values: dict) -> tuple[list[SceneObject], list[str]]:
    """The scene a simulator's parameters describe (its ``engine``, ``scene_objects`` and ``scene_file``; or the
    one-process loop's, whose ``interface`` names the engine it steps), for drawing it (the view): the objects, and
    a line each on what is left out — a ``scene_file`` that cannot be read here (a bag viewed on another machine),
    its geoms that are not planes, boxes, spheres or cylinders (meshes). ([], []) unless the engine is MuJoCo. The
    simulator checked the entries against its dt when it ran."""
    if sim_values.get("engine", sim_values.get("interface")) != "mujoco":
        return [], []
    objects = parse_scene(sim_values.get("scene_objects") or [], dt=0.0)
    path = sim_values.get("scene_file") or ""
    if not path:
        return objects, []
    from hic_common.errors import HicError
    from hic_common.robot_source import resolve_uri

    try:
        drawn, skipped = scene_file_objects(resolve_uri(path))
    except HicError as exc:
        return objects, [f"scene_file {path}: not drawn ({exc})"]
    return objects + drawn, [f"scene_file {path}: {len(skipped)} geoms not drawn (not a plane, box, sphere or "
                             "cylinder): " + ", ".join(skipped[:5])] if skipped else []


def _add_object(mujoco, spec, obj: SceneObject) -> None:
    """One scene object as a static geom of the world body (see :mod:`hic_sim.scene`)."""
    kinds = {"plane": mujoco.mjtGeom.mjGEOM_PLANE, "box": mujoco.mjtGeom.mjGEOM_BOX,
             "sphere": mujoco.mjtGeom.mjGEOM_SPHERE, "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER}
    g = spec.worldbody.add_geom()
    g.name = obj.name
    g.type = kinds[obj.shape]
    size = list(obj.size) + [0.0] * (3 - len(obj.size))
    if obj.shape == "plane":
        size[2] = 1.0  # (the grid spacing MuJoCo draws; no dynamics)
    g.size = size
    g.pos = list(obj.position)
    R = rpy_matrix(obj.rpy)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, R.reshape(-1))
    g.quat = quat.tolist()
    g.friction = [obj.friction, 0.005, 0.0001]
    g.solref = [obj.contact_time, obj.contact_damping]
    g.solimp = [*obj.contact_impedance, 0.5, 2.0]  # (MuJoCo's midpoint and power of the d(penetration) curve)
    g.condim = 3 if obj.friction > 0.0 else 1  # (1: a frictionless contact, the normal force only)
    g.priority = 1  # its contacts take its friction, softness and condim, not a mix with the arm's geoms
    g.contype, g.conaffinity = 1, 2
