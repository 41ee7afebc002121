"""Robot models on Pinocchio from any URDF: task coordinates X, Jacobian J, J̇θ̇, inertia M and bias h.

A :class:`RobotModel` is built from a URDF (:func:`build_robot` with a :class:`RobotDescription`,
or :func:`load_urdf`): ``joints`` names the joints that move, in the URDF's tree order (parent
before child; ``()`` = every movable joint); every other joint is locked at ``locked``
(by name) or the URDF's neutral, as ros2_control controls one arm of a robot with a torso,
a head and grippers. The end-effector frame is any frame of the URDF (``ee_frame``; when
empty, the one tip of a serial chain, or an error listing the candidates), the task is expressed
in ``base_frame`` (a frame fixed to the world; default the model root).

A joint's drive (rotor inertia, friction: :mod:`hic_common.joint_dynamics`) comes from the URDF's
``<dynamics>``, an MJCF or per-joint values (``joint_dynamics``, ``armature``, ``coulomb``, ``viscous``):
the armature is in M(θ), the friction is the model's for a compensation to use, never in h. A load at the
hand (``load_mass`` [kg], ``load_com`` [m], ``load_inertia`` [kg·m²]) is a rigid body on the end-effector
frame's link: in g(θ), M(θ) and h like the links' own.

Joint coordinates are one number per joint everywhere in hic: θ [rad] for revolute and
continuous joints (a ``JointState`` position), [m] for prismatic ones. A continuous joint is
Pinocchio's (cos θ, sin θ) pair inside the model (nq ≠ nv): :meth:`RobotModel.configuration`
converts, and joint errors use :meth:`RobotModel.difference` (Pinocchio's ``difference``, i.e.
the wrapped angle).

Built-in robots (:data:`ROBOTS`, :func:`load_robot`) are shortcuts that resolve to URDF files:

- ``planar4`` — the paper's four-link planar arm (Table 1), ``robots/planar4.urdf`` beside this
  module: links 0.2 m, 1.57 kg, centre of mass 0.1 m from the joint, 0.8 kg·m² about it,
  revolute joints about z; the arm moves in the horizontal x–y plane, so gravity does no work.
- ``panda`` — Franka Panda from example-robot-data, 7 arm joints, fingers locked at 0.
- ``ur5`` — Universal Robots UR5 (6 joints), ``xarm7`` — UFactory xArm 7 (7 joints).

Tasks (:class:`Task`): ``planar`` X = [x, y] [m]; ``position`` X = [x, y, z] [m]; ``pose``
X = [x, y, z] plus the orientation, with the error dX = [p − p_d, log₃(R R_dᵀ)] [m, rad]
(base frame; its rate is v − v_d, ω − ω_d to first order). Jacobians are LOCAL_WORLD_ALIGNED
at the frame origin, then rotated into the base frame.
"""

from __future__ import annotations

import enum
import functools
import importlib.metadata
import math
import pathlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .errors import InputError, ModelError
from .joint_dynamics import JointDynamics

__all__ = ["Task", "Kinematics", "RobotModel", "RobotDescription", "build_robot", "load_urdf", "load_robot",
           "describe_builtin", "ROBOTS", "planar4_model", "GRAVITY", "ROOT_FRAME", "builtin_urdf_path",
           "frame_names", "obvious_tip", "chain_tip"]

ROOT_FRAME = "universe"
"""Pinocchio's world frame, in every model."""

GRAVITY = (0.0, 0.0, -9.81)
"""Default gravity of every robot [m/s²], world frame."""


class Task(str, enum.Enum):
    """End-effector task selection."""

    PLANAR = "planar"
    POSITION = "position"
    POSE = "pose"

    @property
    def dim(self) -> int:
        """l, the number of task coordinates."""
        return _DIM[self]

    @property
    def rows(self) -> slice:
        """The rows of a 6-vector [linear; angular] (a world wrench, a twist, J₆) the task uses."""
        return _ROWS[self]

    def wrench(self, wrench6: np.ndarray) -> np.ndarray:
        """F_ext in task coordinates from a wrench [f; n] [N, N·m]: planar [fx, fy],
        position f, pose [f; n] (the dual of the task's rows of J₆)."""
        return wrench6[_ROWS[self]]

    @classmethod
    def default_for(cls, nv: int) -> Task:
        """The task of a URDF robot when none is given: pose for 7+ joints (redundant for it),
        position for 3–6, planar below."""
        return cls.POSE if nv >= 7 else (cls.POSITION if nv >= 3 else cls.PLANAR)


_DIM = {Task.PLANAR: 2, Task.POSITION: 3, Task.POSE: 6}
_ROWS = {Task.PLANAR: slice(0, 2), Task.POSITION: slice(0, 3), Task.POSE: slice(0, 6)}


@dataclass(frozen=True)
class Kinematics:
    """Everything the law needs at one state (θ, θ̇)."""

    position: np.ndarray  # frame origin in the base frame [m], (3,)
    rotation: np.ndarray  # frame orientation in the base frame, (3, 3)
    x: np.ndarray  # task coordinates X: position rows (planar: x, y) [m]
    J: np.ndarray  # task Jacobian (l, m)
    dJdq: np.ndarray  # J̇θ̇, classical acceleration bias (l,) [m/s², rad/s²]
    M_upper: np.ndarray  # joint-space inertia, upper triangle only (Pinocchio's CRBA) [kg·m²]
    Minv: np.ndarray  # M⁻¹, full and symmetric (sparse Cholesky of M) [1/(kg·m²)]
    h: np.ndarray  # Coriolis, centrifugal and gravity torque h(θ, θ̇) (m,) [N·m]
    J6: np.ndarray  # full 6-row frame Jacobian (6, m), base-frame aligned

    @functools.cached_property
    def M(self) -> np.ndarray:
        """The full symmetric joint-space inertia (m, m) [kg·m²]."""
        U = self.M_upper
        return np.triu(U) + np.triu(U, 1).T


_ONE_DOF = ("JointModelR", "JointModelP", "JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned")


class RobotModel:
    """A Pinocchio model with a named end-effector frame, a base frame and a task selection.

    ``compute(θ, θ̇)`` / ``terms(θ, θ̇)`` are the per-cycle calls (one ``computeAllTerms``, the frame
    Jacobian and J̇θ̇ from the same pass: the frame's classical acceleration at θ̈ = 0).
    """

    def __init__(self, model: pin.Model, ee_frame: str | None, task: Task | str | None, name: str = "robot",
                 default_q: np.ndarray | None = None, base_frame: str = "") -> None:
        self.name = name
        self.model = model
        self.data = model.createData()
        self.joint_names: list[str] = [model.names[i] for i in range(1, model.njoints)]
        self._check_joints()
        self.nv = model.nv
        self.nq = model.nq
        self.task = Task(task) if task else Task.default_for(self.nv)
        self.ee_frame = ee_frame or obvious_tip(model, name)
        if not model.existFrame(self.ee_frame):
            raise ModelError(f"robot '{name}' has no frame '{self.ee_frame}' (frames: {frame_names(model)})")
        self.frame_id = model.getFrameId(self.ee_frame)
        self.dim = self.task.dim
        self._rows = _ROWS[self.task]
        self._setup_configuration()
        self._setup_base(base_frame)
        self.lower, self.upper = self._position_limits()
        self.velocity_limits = np.array(model.velocityLimit, dtype=float).copy()  # [rad/s, m/s]; 0: none
        self.effort_limits = np.array(model.effortLimit, dtype=float).copy()  # [N·m, N]; 0: none
        self.default_q = np.zeros(self.nv) if default_q is None else np.asarray(default_q, float).copy()
        if self.default_q.shape != (self.nv,):
            raise ModelError(f"robot '{name}': default posture has {self.default_q.size} values for {self.nv} joints")
        self._zero = np.zeros(self.nv)
        self.redundancy = max(self.nv - self.dim, 0)  # 0: still usable (conventional impedance), no sub-task room
        self._check_inertia()

    # ------------------------------------------------------------------ construction checks
    def _check_joints(self) -> None:
        for i in range(1, self.model.njoints):
            j = self.model.joints[i]
            if j.nv != 1 or (j.nq != 1 and not (j.nq == 2 and "RUB" in j.shortname())):
                raise ModelError(f"robot '{self.name}': joint '{self.model.names[i]}' is a {j.shortname()}; hic "
                                 "controls revolute, continuous and prismatic joints (lock it with 'joints')")

    def _check_inertia(self) -> None:
        """Every moving body must carry inertia, or M(θ) is singular and the dynamics undefined."""
        for i in range(1, self.model.njoints):
            inertia = self.model.inertias[i]
            if inertia.mass <= 0.0 and not np.any(inertia.inertia):
                body = next((f.name for f in self.model.frames if f.type == pin.FrameType.BODY and f.parentJoint == i),
                            self.model.names[i])
                raise ModelError(f"robot '{self.name}': link '{body}' moved by joint '{self.model.names[i]}' has no "
                                 "inertia (no <inertial> in the URDF, nor on a link fixed to it): give it mass and "
                                 "inertia, or lock the joint")

    def _setup_configuration(self) -> None:
        """Index maps between θ (one value per joint, nv) and Pinocchio's configuration (nq)."""
        simple_q, simple_v, cont_q, cont_v = [], [], [], []
        for i in range(1, self.model.njoints):
            j = self.model.joints[i]
            if j.nq == 2:
                cont_q.append(j.idx_q)
                cont_v.append(j.idx_v)
            else:
                simple_q.append(j.idx_q)
                simple_v.append(j.idx_v)
        self.continuous = np.array(cont_v, dtype=int)  # θ indices of continuous joints
        self._sq, self._sv = np.array(simple_q, dtype=int), np.array(simple_v, dtype=int)
        self._cq, self._cv = np.array(cont_q, dtype=int), np.array(cont_v, dtype=int)
        self.has_continuous = bool(cont_v)

    def _position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        lower, upper = np.full(self.nv, -np.inf), np.full(self.nv, np.inf)  # continuous: none
        lower[self._sv] = np.asarray(self.model.lowerPositionLimit)[self._sq]
        upper[self._sv] = np.asarray(self.model.upperPositionLimit)[self._sq]
        return lower, upper

    def _setup_base(self, base_frame: str) -> None:
        """The task's frame: a frame fixed to the world in this model (its root by default)."""
        self.base_frame = base_frame or self.model.frames[min(1, len(self.model.frames) - 1)].name
        self._base = None  # None: the base is the world frame (no rotation to apply)
        if not base_frame:
            return
        if not self.model.existFrame(base_frame):
            raise ModelError(f"robot '{self.name}': base_frame '{base_frame}' is not a frame of the model "
                             f"(frames: {frame_names(self.model)})")
        fid = self.model.getFrameId(base_frame)
        if self.model.frames[fid].parentJoint != 0:
            fixed = [f.name for f in self.model.frames if f.parentJoint == 0 and f.type == pin.FrameType.BODY]
            raise ModelError(f"robot '{self.name}': base_frame '{base_frame}' moves with joint "
                             f"'{self.model.names[self.model.frames[fid].parentJoint]}'; the task needs a frame fixed "
                             f"to the world (frames fixed here: {fixed})")
        pin.framesForwardKinematics(self.model, self.data, pin.neutral(self.model))
        oMb = self.data.oMf[fid]
        if np.allclose(oMb.rotation, np.eye(3)) and np.allclose(oMb.translation, 0.0):
            return
        RbT = oMb.rotation.T.copy()
        self._base = (RbT, oMb.translation.copy(), np.kron(np.eye(2), RbT))

    def gravity_in_base(self) -> np.ndarray:
        """The model's gravity [m/s²] in the task's (base) frame: a payload's weight is m times it."""
        g = np.array(self.model.gravity.linear, dtype=float)
        return g if self._base is None else self._base[0] @ g

    # ------------------------------------------------------------------ coordinates
    def configuration(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration (nq) from θ (nv): (cos θ, sin θ) for continuous joints."""
        if not self.has_continuous:
            return q
        c = np.empty(self.nq)
        c[self._sq] = q[self._sv]
        c[self._cq] = np.cos(q[self._cv])
        c[self._cq + 1] = np.sin(q[self._cv])
        return c

    def difference(self, q_d: np.ndarray, q: np.ndarray) -> np.ndarray:
        """dθ = θ ⊖ θ_d: θ − θ_d, wrapped to (−π, π] on continuous joints (Pinocchio's ``difference``)."""
        d = np.asarray(q, dtype=float) - np.asarray(q_d, dtype=float)
        if self.has_continuous:
            d[self._cv] = np.remainder(d[self._cv] + np.pi, 2.0 * np.pi) - np.pi
        return d

    def task_wrench(self, wrench6: np.ndarray) -> np.ndarray:
        """F_ext in task coordinates from a world-frame wrench [f; n] [N, N·m] at the end-effector."""
        if self._base is not None:
            wrench6 = self._base[2] @ wrench6
        return self.task.wrench(wrench6)

    # ------------------------------------------------------------------ per-cycle
    def check_state(self, q: np.ndarray, v: np.ndarray) -> None:
        """Raise :class:`InputError` unless q, v are finite vectors of length nv."""
        if q.shape != (self.nv,) or v.shape != (self.nv,):
            raise InputError(f"state must have {self.nv} joints, got q{q.shape} v{v.shape}")
        if not math.isfinite(float(q @ q + v @ v)):  # one reduction: NaN or inf anywhere shows
            raise InputError("state contains NaN or inf")

    def compute(self, q: np.ndarray, v: np.ndarray) -> Kinematics:
        """Kinematics and dynamics at (θ [rad], θ̇ [rad/s]).

        Pinocchio: second-order forward kinematics at θ̈ = 0 (placements, and the frame's
        classical acceleration J̇θ̇), joint Jacobians from those placements, RNEA at θ̈ = 0 for h,
        CRBA for M and its sparse Cholesky factorisation for M⁻¹.
        """
        model, data, fid = self.model, self.data, self.frame_id
        c = self.configuration(q)
        pin.forwardKinematics(model, data, c, v, self._zero)
        pin.computeJointJacobians(model, data)
        oMf = pin.updateFramePlacement(model, data, fid)
        J6 = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).vector
        h = pin.nonLinearEffects(model, data, c, v).copy()
        self._all_terms = False
        M_upper = pin.crba(model, data, c).copy()
        pin.cholesky.decompose(model, data)
        Minv = np.ascontiguousarray(pin.cholesky.computeMinv(model, data))
        position, rotation = oMf.translation.copy(), oMf.rotation.copy()
        if self._base is not None:
            J6, acc, position, rotation = self.to_base(J6, acc, position, rotation)
        rows = self._rows
        x = position[:2].copy() if self.task is Task.PLANAR else position
        return Kinematics(position, rotation, x, np.ascontiguousarray(J6[rows]), np.ascontiguousarray(acc[rows]),
                          M_upper, Minv, h, J6)

    def terms(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, ...]:
        """Pinocchio's raw per-cycle terms at (θ [rad], θ̇ [rad/s]), the compiled law's inputs.

        ``(M, h, J6, a6, p, R)``: joint-space inertia M [kg·m²] (upper triangle valid), bias
        h = C(θ, θ̇)θ̇ + g [N·m], the frame's 6-row Jacobian J₆, its classical acceleration at
        θ̈ = 0, J̇₆θ̇ [m/s², rad/s²], and the frame position p [m] and rotation R, base-frame
        aligned. One ``computeAllTerms`` pass plus second-order forward kinematics at θ̈ = 0. The
        arrays are views into this model's Pinocchio data: valid until the next call, never stored.
        """
        model, data, fid = self.model, self.data, self.frame_id
        c = self.configuration(q)
        pin.computeAllTerms(model, data, c, v)
        self._all_terms = True  # data.g and data.potential_energy hold θ's (gravity_at_last)
        pin.forwardKinematics(model, data, c, v, self._zero)
        oMf = pin.updateFramePlacement(model, data, fid)
        J6 = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        # the Motion owns the memory its .vector views: keep it alive until the next call
        self._acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        if self._base is not None:
            J6, a6, p, R = self.to_base(J6, self._acc.vector, oMf.translation, oMf.rotation)
            return data.M, data.nle, J6, a6, p, R
        return data.M, data.nle, J6, self._acc.vector, oMf.translation, oMf.rotation

    @property
    def armature(self) -> np.ndarray:
        """Each joint's rotor inertia [kg·m²] (in M's diagonal: Pinocchio's CRBA and ABA add it)."""
        return np.array(self.model.armature, dtype=float)

    @property
    def friction_coulomb(self) -> np.ndarray:
        """Each joint's Coulomb friction f_c [N·m] (:mod:`hic_common.joint_dynamics`; not in h)."""
        return np.array(self.model.friction, dtype=float)

    @property
    def friction_viscous(self) -> np.ndarray:
        """Each joint's viscous friction f_v [N·m·s/rad] (not in h)."""
        return np.array(self.model.damping, dtype=float)

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """g(θ) [N·m]: the joint torque that holds the arm against gravity at θ [rad] (its own Pinocchio data:
        the per-cycle terms in :attr:`data` are left as they are)."""
        return pin.computeGeneralizedGravity(self.model, self._own_data(), self.configuration(q)).copy()

    def _own_data(self) -> pin.Data:
        """Pinocchio data of the gravity terms' own (the per-cycle terms in :attr:`data` are left as they are)."""
        gdata = self.__dict__.get("_gravity_data")
        if gdata is None:
            gdata = self._gravity_data = self.model.createData()
        return gdata

    def task_jacobian(self) -> np.ndarray:
        """J [m/rad, rad/rad]: the task rows of the frame's Jacobian (world-aligned, in the task's base frame) at
        the θ of the last :meth:`compute` or :meth:`terms` call (both leave the joint Jacobians in :attr:`data`:
        no second kinematics pass)."""
        J6 = pin.getFrameJacobian(self.model, self.data, self.frame_id, pin.LOCAL_WORLD_ALIGNED)
        if self._base is not None:
            J6 = self._base[2] @ J6
        return J6[self._rows]

    def nullspace_motion(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """N dθ [rad]: the part of a joint motion dθ at θ [rad] that the task does not see, N = I − J̄J with
        J̄ = M⁻¹Jᵀ(JM⁻¹Jᵀ)⁻¹ the dynamically consistent inverse: the motion the task leaves to the sub-task (to
        nothing in impedance mode). Zero for an arm with no redundancy. Its own Pinocchio data (the per-cycle
        terms in :attr:`data` are left as they are)."""
        model, gdata, c = self.model, self._own_data(), self.configuration(q)
        M = pin.crba(model, gdata, c)
        M = np.triu(M) + np.triu(M, 1).T
        pin.computeJointJacobians(model, gdata, c)
        pin.updateFramePlacements(model, gdata)
        J6 = pin.getFrameJacobian(model, gdata, self.frame_id, pin.LOCAL_WORLD_ALIGNED)
        if self._base is not None:
            J6 = self._base[2] @ J6
        J = J6[self._rows]
        dq = np.asarray(dq, dtype=float)
        MiJt = np.linalg.solve(M, J.T)
        return dq - MiJt @ np.linalg.solve(J @ MiJt, J @ dq)

    def gravity_at_last(self, q: np.ndarray) -> tuple[np.ndarray, float]:
        """(g(θ) [N·m], U_g(θ) [J]) at ``q``, the θ of the last :meth:`compute` or :meth:`terms` call: read from
        :attr:`data` after :meth:`terms` (its computeAllTerms has them), else computed on data of their own."""
        if self.__dict__.get("_all_terms"):
            return self.data.g, float(self.data.potential_energy)
        gdata, c = self._own_data(), self.configuration(q)
        return pin.computeGeneralizedGravity(self.model, gdata, c), float(pin.computePotentialEnergy(self.model,
                                                                                                     gdata, c))

    def inertia(self) -> np.ndarray:
        """M(θ) [kg·m²], symmetric, at the θ of the last :meth:`compute` or :meth:`terms` call (a copy)."""
        M = self.data.M
        return np.triu(M) + np.triu(M, 1).T

    def inertia_diagonal(self) -> np.ndarray:
        """diag M [kg·m²] at the θ of the last :meth:`compute` or :meth:`terms` call (Pinocchio's CRBA
        result in this model's data): a cycle's law has just computed it, no second pass needed."""
        return np.diag(self.data.M).copy()

    def to_base(self, J6: np.ndarray, a6: np.ndarray, p: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, ...]:
        """A frame's world-aligned Jacobian J6 (6, nv), classical acceleration a6 [m/s², rad/s²], position p [m]
        and rotation R, expressed in the task's base frame (unchanged where the base is the world)."""
        if self._base is None:
            return J6, a6, p, R
        RbT, pb, R6 = self._base
        return R6 @ J6, R6 @ a6, RbT @ (p - pb), RbT @ R

    def wrench_in_base(self, wrench6: np.ndarray) -> np.ndarray:
        """A world wrench [f; n] [N, N·m] in the task's base frame (all 6 rows; :meth:`task_wrench` takes the
        task's)."""
        w = np.asarray(wrench6, dtype=float)
        return w if self._base is None else self._base[2] @ w

    def base_to_world(self, p: np.ndarray, vector: bool = False) -> np.ndarray:
        """A position [m] in the task's base frame in world coordinates (``vector``: a free vector, a force
        [N]: rotated only)."""
        p = np.asarray(p, dtype=float)
        if self._base is None:
            return p
        RbT, pb, _ = self._base
        return RbT.T @ p if vector else RbT.T @ p + pb

    def world_to_base(self, p: np.ndarray, vector: bool = False) -> np.ndarray:
        """A world position [m] in the task's base frame (``vector``: rotated only)."""
        p = np.asarray(p, dtype=float)
        if self._base is None:
            return p
        RbT, pb, _ = self._base
        return RbT @ p if vector else RbT @ (p - pb)

    def task_error(self, kin: Kinematics, x_d: np.ndarray, R_d: np.ndarray | None) -> np.ndarray:
        """dX = X − X_d; for ``pose`` the orientation part is log₃(R R_dᵀ) [rad]."""
        if self.task is Task.POSE:
            rot = pin.log3(kin.rotation @ (np.eye(3) if R_d is None else R_d).T)
            return np.concatenate([kin.position - x_d[:3], rot])
        return kin.x - x_d

    # ------------------------------------------------------------------ helpers
    def frame_pose(self, q: np.ndarray, frame: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(position [m], rotation) of the end-effector frame (or ``frame``) at θ, in the base frame."""
        pin.framesForwardKinematics(self.model, self.data, self.configuration(q))
        oMf = self.data.oMf[self.frame_id if frame is None else self.model.getFrameId(frame)]
        p, R = oMf.translation.copy(), oMf.rotation.copy()
        if self._base is not None:
            RbT, pb, _ = self._base
            return RbT @ (p - pb), RbT @ R
        return p, R

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """World positions of every joint origin and then the end-effector, (njoints, 3) [m]."""
        pin.framesForwardKinematics(self.model, self.data, self.configuration(q))
        pts = [self.data.oMi[i].translation.copy() for i in range(1, self.model.njoints)]
        pts.append(self.data.oMf[self.frame_id].translation.copy())
        return np.array(pts)


def frame_names(model: pin.Model) -> list[str]:
    """The model's frames that a user names: links (BODY) and operational frames."""
    return [f.name for f in model.frames if f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME)]


def _tips_of_joint(model: pin.Model, joint: int) -> list[str]:
    """The links at the end of the fixed links a joint moves (nothing hangs below them)."""
    fixed = {k for k, f in enumerate(model.frames) if f.parentJoint == joint and f.type == pin.FrameType.FIXED_JOINT}
    hangs_from = {model.frames[k].parentFrame for k in fixed}  # what a fixed link is attached to
    tips = []
    for k, f in enumerate(model.frames):
        if f.parentJoint != joint or f.type != pin.FrameType.BODY:
            continue
        # a link is its BODY frame and the FIXED_JOINT frame that carries it: a tip has nothing below either
        node = {k} | ({f.parentFrame} if f.parentFrame in fixed else set())
        if not node & hangs_from:
            tips.append(f.name)
    return tips


def obvious_tip(model: pin.Model, name: str = "robot") -> str:
    """The end-effector of a serial chain: the one leaf link of the last joint's fixed links.

    ModelError listing the candidate frames when there is no single one (a branching tree,
    several links fixed at the tip: grippers, fingers, sensors).
    """
    children = {i: [] for i in range(model.njoints)}
    for i in range(1, model.njoints):
        children[model.parents[i]].append(i)
    leaves = [i for i in range(1, model.njoints) if not children[i]]
    candidates = [tip for leaf in leaves for tip in _tips_of_joint(model, leaf)]
    if len(leaves) == 1 and len(candidates) == 1:
        return candidates[0]
    ends = f"{len(leaves)} chain ends" if len(leaves) > 1 else "several links at its tip"
    raise ModelError(f"robot '{name}' has no single end-effector ({ends}): set ee_frame to one of {candidates} "
                     f"(or any frame of {frame_names(model)})")


def chain_tip(robot: RobotModel, joints: Sequence[str], what: str = "ee_frame") -> str:
    """The end-effector of the chain that ``joints`` move (its last joint's one tip link); ModelError
    naming ``what`` to set, with the candidates, when there is no single one."""
    last = max(robot.joint_names.index(j) for j in joints) + 1  # tree order: the deepest joint
    tips = _tips_of_joint(robot.model, last)
    if len(tips) == 1:
        return tips[0]
    raise ModelError(f"robot '{robot.name}': the chain of {list(joints)} has no single end link: set {what} to one "
                     f"of {tips}")


# ---------------------------------------------------------------------- from a URDF
@dataclass(frozen=True)
class RobotDescription:
    """A robot as the nodes' parameters describe it: URDF text and how to cut and use it."""

    urdf: str  # the URDF XML
    name: str = "robot"
    joints: tuple[str, ...] = ()  # moving joints in tree order; () = every movable joint
    locked: Mapping[str, float] = field(default_factory=dict)  # positions of the other joints [rad, m]
    ee_frame: str = ""  # '' = the obvious tip
    base_frame: str = ""  # '' = the model root
    task: str = ""  # '' = Task.default_for(nv)
    gravity: tuple[float, float, float] = GRAVITY
    default_q: tuple[float, ...] | None = None  # default posture in `joints` order (None: zeros)
    joint_dynamics: Mapping[str, JointDynamics] = field(default_factory=dict)  # by joint name: replaces the URDF's
    armature: tuple[float, ...] = ()  # [kg·m²] per moving joint, in `joints` order; () = joint_dynamics' (else 0)
    coulomb: tuple[float, ...] = ()  # [N·m] ... Coulomb friction; () = joint_dynamics', else the URDF's friction
    viscous: tuple[float, ...] = ()  # [N·m·s/rad] ... viscous friction; () = joint_dynamics', else its damping
    load_mass: float = 0.0  # [kg] a load at the end-effector, on its frame's parent link (0: none)
    load_com: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m] its centre of mass in the ee frame
    load_inertia: tuple[float, ...] = (0.0,) * 6  # [kg·m²] Ixx Iyy Izz Ixy Ixz Iyz about the CoM, ee axes

    @property
    def has_load(self) -> bool:
        """Whether a load is given (a mass or an inertia: :func:`build_robot` refuses one without the other)."""
        return self.load_mass > 0.0 or any(self.load_inertia)


def build_robot(desc: RobotDescription) -> RobotModel:
    """The :class:`RobotModel` of a description; ModelError naming what is wrong and what exists."""
    try:
        full = pin.buildModelFromXML(desc.urdf)
    except (ValueError, RuntimeError) as exc:
        first = str(exc).strip().splitlines()
        raise ModelError(f"robot '{desc.name}': the robot description does not parse as URDF "
                         f"({' '.join(line.strip() for line in first[:3])})") from None
    movable = [full.names[i] for i in range(1, full.njoints)]
    fixed = [f.name for f in full.frames if f.type == pin.FrameType.FIXED_JOINT and f.name != "universe"]
    joints = list(desc.joints) or movable
    for j in joints:
        if j in fixed:
            raise ModelError(f"robot '{desc.name}': joint '{j}' is fixed in the URDF; 'joints' lists moving joints "
                             f"(movable: {movable})")
        if j not in movable:
            raise ModelError(f"robot '{desc.name}': no joint '{j}' in the URDF (movable joints: {movable})")
    if len(set(joints)) != len(joints):
        raise ModelError(f"robot '{desc.name}': 'joints' names a joint twice: {joints}")
    order = [j for j in movable if j in joints]
    if order != joints:
        raise ModelError(f"robot '{desc.name}': list 'joints' in the URDF's tree order (parent before child): "
                         f"{order}")
    for j in desc.locked:
        if j not in movable:
            raise ModelError(f"robot '{desc.name}': locked_positions names '{j}', not a movable joint of the URDF "
                             f"(movable joints: {movable})")
        if j in joints:
            raise ModelError(f"robot '{desc.name}': '{j}' is both in 'joints' and in locked_positions")
    model = full
    lock = [j for j in movable if j not in joints]
    if lock:
        q_ref = pin.neutral(full)
        ids = []
        for j in lock:
            jid = full.getJointId(j)
            ids.append(jid)
            if j in desc.locked:
                jm = full.joints[jid]
                value = float(desc.locked[j])
                if jm.nq == 2:
                    q_ref[jm.idx_q:jm.idx_q + 2] = (math.cos(value), math.sin(value))
                else:
                    q_ref[jm.idx_q] = value
        model = pin.buildReducedModel(full, ids, q_ref)
    for name, jd in desc.joint_dynamics.items():  # the drive of each joint the source names
        if name in joints:
            j = model.joints[model.getJointId(name)]
            model.armature[j.idx_v], model.friction[j.idx_v], model.damping[j.idx_v] = (
                jd.armature, jd.coulomb, jd.viscous)
    for values, what, target in ((desc.armature, "joint_armature", model.armature),
                                 (desc.coulomb, "joint_friction_coulomb", model.friction),
                                 (desc.viscous, "joint_friction_viscous", model.damping)):
        if values:
            v = np.asarray(values, dtype=float)
            if v.shape != (model.nv,) or not np.isfinite(v).all() or (v < 0).any():
                raise ModelError(f"robot '{desc.name}': {what} must be {model.nv} finite values >= 0, one per "
                                 f"joint {joints}, got {list(values)}")
            target[:] = v
    if desc.has_load:
        _add_load(model, desc)
    g = np.asarray(desc.gravity, dtype=float)
    if g.shape != (3,) or not np.isfinite(g).all():
        raise ModelError(f"robot '{desc.name}': gravity must be 3 finite values [m/s²], got {desc.gravity}")
    model.gravity = pin.Motion(g, np.zeros(3))
    if desc.ee_frame and not model.existFrame(desc.ee_frame):
        raise ModelError(f"robot '{desc.name}' has no frame '{desc.ee_frame}' (frames: {frame_names(model)})")
    return RobotModel(model, desc.ee_frame or None, desc.task or None, name=desc.name,
                      default_q=None if desc.default_q is None else np.asarray(desc.default_q, float),
                      base_frame=desc.base_frame)


def _add_load(model: pin.Model, desc: RobotDescription) -> None:
    """The load's rigid body (``load_*``) fixed to the end-effector frame's parent joint: Pinocchio's
    ``appendBodyToJoint`` adds its spatial inertia, placed at the frame, to that link's; g(θ), M(θ), h(θ, θ̇) and
    every cycle's dynamics then carry it. ModelError naming the value when it is not a body."""
    m = float(desc.load_mass)
    c, i6 = np.asarray(desc.load_com, dtype=float), np.asarray(desc.load_inertia, dtype=float)
    if not (math.isfinite(m) and m > 0.0) or c.shape != (3,) or i6.shape != (6,) or not (
            np.isfinite(c).all() and np.isfinite(i6).all()):
        raise ModelError(f"robot '{desc.name}': a load needs load_mass > 0 [kg], load_com 3 values [m] and "
                         f"load_inertia 6 [kg·m²], got {m}, {list(desc.load_com)}, {list(desc.load_inertia)}")
    ixx, iyy, izz, ixy, ixz, iyz = i6
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    if np.linalg.eigvalsh(inertia).min() < -1e-12:
        raise ModelError(f"robot '{desc.name}': load_inertia {list(i6)} is not a body's inertia (not positive "
                         "semi-definite)")
    ee = desc.ee_frame or obvious_tip(model, desc.name)
    if not model.existFrame(ee):
        raise ModelError(f"robot '{desc.name}' has no frame '{ee}' for the load (frames: {frame_names(model)})")
    frame = model.frames[model.getFrameId(ee)]
    model.appendBodyToJoint(frame.parentJoint, pin.Inertia(m, c, inertia), frame.placement)


def urdf_robot_name(urdf: str) -> str:
    """The ``<robot name="...">`` of URDF text ('robot' without one)."""
    import re

    m = re.search(r"<robot[^>]*\sname\s*=\s*[\"']([^\"']+)[\"']", urdf)
    return m.group(1) if m else "robot"


def load_urdf(urdf: str | pathlib.Path, **kwargs) -> RobotModel:
    """A :class:`RobotModel` from URDF text or a ``.urdf`` path; ``kwargs`` as :class:`RobotDescription`."""
    text = str(urdf)
    if not text.lstrip().startswith("<"):
        path = pathlib.Path(text)
        try:
            text = path.read_text()
        except OSError as exc:
            raise ModelError(f"robot_description_file '{path}': cannot read it ({exc.strerror})") from None
        kwargs.setdefault("name", path.stem)
    kwargs.setdefault("name", urdf_robot_name(text))
    return build_robot(RobotDescription(urdf=text, **kwargs))


# ---------------------------------------------------------------------- built-in robots
@functools.lru_cache(maxsize=1)
def example_robot_data_share() -> pathlib.Path:
    """The share folder of the installed example-robot-data (its robots/ and the package:// roots of their
    meshes); ModelError where it is not installed."""
    dist = importlib.metadata.distribution("example-robot-data")
    share = pathlib.Path(dist.locate_file("cmeel.prefix/share"))
    if not (share / "example-robot-data" / "robots").is_dir():
        raise ModelError(f"example-robot-data robots not found under {share}")
    return share


@dataclass(frozen=True)
class RobotSpec:
    """A built-in robot: where its URDF is and its defaults."""

    urdf: str  # "hic:<file>" (beside this module) or "erd:<path>" (example-robot-data)
    joints: tuple[str, ...]
    ee_frame: str
    task: Task
    default_q: tuple[float, ...]
    planar: bool = False


_PANDA_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))

ROBOTS: dict[str, RobotSpec] = {
    "planar4": RobotSpec("hic:planar4.urdf", (), "ee", Task.PLANAR,
                         (np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4), planar=True),
    "panda": RobotSpec("erd:panda_description/urdf/panda.urdf", _PANDA_JOINTS, "panda_hand", Task.POSE,
                       (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)),
    "ur5": RobotSpec("erd:ur_description/urdf/ur5_robot.urdf", (), "tool0", Task.POSITION,
                     (0.0, -1.57, 1.57, -1.57, -1.57, 0.0)),
    "xarm7": RobotSpec("erd:xarm_description/urdf/xarm7.urdf", (), "link7", Task.POSE,
                       (0.0, -0.5, 0.0, 0.5, 0.0, 1.0, 0.0)),
}


def builtin_urdf_path(name: str) -> pathlib.Path:
    """The URDF file a built-in robot name stands for."""
    spec = _spec(name)
    kind, rel = spec.urdf.split(":", 1)
    if kind == "hic":
        return pathlib.Path(__file__).resolve().parent / "robots" / rel
    return example_robot_data_share() / "example-robot-data" / "robots" / rel


def _spec(name: str) -> RobotSpec:
    try:
        return ROBOTS[name]
    except KeyError:
        raise ModelError(f"unknown robot '{name}' (built-in: {sorted(ROBOTS)}; any other arm: robot_description "
                         "or robot_description_file)") from None


@functools.cache
def _builtin_urdf(name: str) -> str:
    return builtin_urdf_path(name).read_text()


def describe_builtin(name: str, ee_frame: str | None = None, task: Task | str | None = None,
                     **overrides) -> RobotDescription:
    """The :class:`RobotDescription` a built-in name stands for (its URDF, joints, frame, task, posture)."""
    spec = _spec(name)
    fields = dict(urdf=_builtin_urdf(name), name=name, joints=spec.joints, ee_frame=ee_frame or spec.ee_frame,
                  task=Task(task).value if task else spec.task.value, default_q=spec.default_q)
    fields.update(overrides)
    return RobotDescription(**fields)


def load_robot(name: str, ee_frame: str | None = None, task: Task | str | None = None) -> RobotModel:
    """A built-in :class:`RobotModel` by name (see :data:`ROBOTS`); frame and task default per robot."""
    return build_robot(describe_builtin(name, ee_frame, task))


def planar4_model() -> pin.Model:
    """The paper's four-link planar arm (Table 1) as a Pinocchio model with frame ``ee``."""
    return load_robot("planar4").model
