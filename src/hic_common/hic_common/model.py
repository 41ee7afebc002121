"""Robot models on Pinocchio: task coordinates X, Jacobian J, J̇θ̇, inertia M and bias h.

Models by name (:func:`load_robot`):

- ``planar4`` — the paper's four-link planar arm (Table 1): links 0.2 m, 1.57 kg, centre of
  mass 0.1 m from the joint, moment of inertia 0.8 kg·m² about the centre of mass, revolute
  joints about z; the arm moves in the horizontal x–y plane, so gravity (along −z) does no work.
- ``panda`` — Franka Panda from example-robot-data, 7 arm joints, fingers locked at 0.
- ``ur5`` — Universal Robots UR5 (6 joints), ``xarm7`` — UFactory xArm 7 (7 joints).

Spatial arms keep gravity (−9.81 m/s² along z). Tasks (:class:`Task`):
``planar`` X = [x, y] [m]; ``position`` X = [x, y, z] [m]; ``pose`` X = [x, y, z] plus the
orientation, with the error dX = [p − p_d, log₃(R R_dᵀ)] [m, rad] (world frame; its rate is
v − v_d, ω − ω_d to first order). All Jacobians are LOCAL_WORLD_ALIGNED at the frame origin.
"""

from __future__ import annotations

import enum
import functools
import importlib.metadata
import math
import pathlib
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .errors import InputError, ModelError

__all__ = ["Task", "Kinematics", "RobotModel", "load_robot", "ROBOTS", "planar4_model"]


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
        """F_ext in task coordinates from a world wrench [f; n] [N, N·m]: planar [fx, fy],
        position f, pose [f; n] (the dual of the task's rows of J₆)."""
        return wrench6[_ROWS[self]]


_DIM = {Task.PLANAR: 2, Task.POSITION: 3, Task.POSE: 6}
_ROWS = {Task.PLANAR: slice(0, 2), Task.POSITION: slice(0, 3), Task.POSE: slice(0, 6)}


@dataclass(frozen=True)
class Kinematics:
    """Everything the law needs at one state (θ, θ̇)."""

    position: np.ndarray  # frame origin in the world [m], (3,)
    rotation: np.ndarray  # frame orientation in the world, (3, 3)
    x: np.ndarray  # task coordinates X: position rows (planar: x, y) [m]
    J: np.ndarray  # task Jacobian (l, m)
    dJdq: np.ndarray  # J̇θ̇, classical acceleration bias (l,) [m/s², rad/s²]
    M_upper: np.ndarray  # joint-space inertia, upper triangle only (Pinocchio's CRBA) [kg·m²]
    Minv: np.ndarray  # M⁻¹, full and symmetric (sparse Cholesky of M) [1/(kg·m²)]
    h: np.ndarray  # Coriolis, centrifugal and gravity torque h(θ, θ̇) (m,) [N·m]
    J6: np.ndarray  # full 6-row frame Jacobian (6, m), world-aligned

    @functools.cached_property
    def M(self) -> np.ndarray:
        """The full symmetric joint-space inertia (m, m) [kg·m²]."""
        U = self.M_upper
        return np.triu(U) + np.triu(U, 1).T


class RobotModel:
    """A Pinocchio model with a named end-effector frame and a task selection.

    ``compute(q, v)`` is the only per-cycle call; it runs ``computeAllTerms`` once and reads the
    frame Jacobian and J̇θ̇ from the same pass (J̇θ̇ is the frame's classical acceleration at
    θ̈ = 0).
    """

    def __init__(self, model: pin.Model, ee_frame: str, task: Task | str, name: str = "robot",
                 default_q: np.ndarray | None = None) -> None:
        self.name = name
        self.model = model
        self.data = model.createData()
        self.task = Task(task)
        if not model.existFrame(ee_frame):
            frames = [f.name for f in model.frames]
            raise ModelError(f"robot '{name}' has no frame '{ee_frame}' (frames: {frames})")
        if model.nq != model.nv:
            raise ModelError(f"robot '{name}': only arms with nq == nv (revolute/prismatic joints) are supported")
        self.ee_frame = ee_frame
        self.frame_id = model.getFrameId(ee_frame)
        self.nv = model.nv
        self.dim = self.task.dim
        self._rows = _ROWS[self.task]
        self.joint_names: list[str] = [model.names[i] for i in range(1, model.njoints)]
        self.lower = np.asarray(model.lowerPositionLimit, dtype=float).copy()
        self.upper = np.asarray(model.upperPositionLimit, dtype=float).copy()
        self.default_q = np.zeros(self.nv) if default_q is None else np.asarray(default_q, float).copy()
        self._zero = np.zeros(self.nv)
        if self.dim >= self.nv:
            # Still usable (conventional impedance), but the sub-task has no room.
            self.redundancy = 0
        else:
            self.redundancy = self.nv - self.dim

    # ------------------------------------------------------------------ per-cycle
    def check_state(self, q: np.ndarray, v: np.ndarray) -> None:
        """Raise :class:`InputError` unless q, v are finite vectors of length nv."""
        if q.shape != (self.nv,) or v.shape != (self.nv,):
            raise InputError(f"state must have {self.nv} joints, got q{q.shape} v{v.shape}")
        if not math.isfinite(float(q @ q + v @ v)):  # one reduction: NaN or inf anywhere shows
            raise InputError("state contains NaN or inf")

    def compute(self, q: np.ndarray, v: np.ndarray) -> Kinematics:
        """Kinematics and dynamics at (q [rad], v [rad/s]).

        Pinocchio: second-order forward kinematics at θ̈ = 0 (placements, and the frame's
        classical acceleration J̇θ̇), joint Jacobians from those placements, RNEA at θ̈ = 0 for h,
        CRBA for M and its sparse Cholesky factorisation for M⁻¹.
        """
        model, data, fid = self.model, self.data, self.frame_id
        pin.forwardKinematics(model, data, q, v, self._zero)
        pin.computeJointJacobians(model, data)
        oMf = pin.updateFramePlacement(model, data, fid)
        J6 = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).vector
        h = pin.nonLinearEffects(model, data, q, v).copy()
        M_upper = pin.crba(model, data, q).copy()
        pin.cholesky.decompose(model, data)
        Minv = np.ascontiguousarray(pin.cholesky.computeMinv(model, data))
        position = oMf.translation.copy()
        rows = self._rows
        x = position[:2].copy() if self.task is Task.PLANAR else position
        return Kinematics(position, oMf.rotation, x, np.ascontiguousarray(J6[rows]), np.ascontiguousarray(acc[rows]),
                          M_upper, Minv, h, J6)

    def terms(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, ...]:
        """Pinocchio's raw per-cycle terms at (q [rad], v [rad/s]), the compiled law's inputs.

        ``(M, h, J6, a6, p, R)``: joint-space inertia M [kg·m²] (upper triangle valid), bias
        h = C(θ, θ̇)θ̇ + g [N·m], the frame's 6-row world-aligned Jacobian J₆, its classical
        acceleration at θ̈ = 0, J̇₆θ̇ [m/s², rad/s²], and the frame position p [m] and rotation R.
        One ``computeAllTerms`` pass plus second-order forward kinematics at θ̈ = 0. The arrays
        are views into this model's Pinocchio data: valid until the next call, never stored.
        """
        model, data, fid = self.model, self.data, self.frame_id
        pin.computeAllTerms(model, data, q, v)
        pin.forwardKinematics(model, data, q, v, self._zero)
        oMf = pin.updateFramePlacement(model, data, fid)
        J6 = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        # the Motion owns the memory its .vector views: keep it alive until the next call
        self._acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        return data.M, data.nle, J6, self._acc.vector, oMf.translation, oMf.rotation

    def task_error(self, kin: Kinematics, x_d: np.ndarray, R_d: np.ndarray | None) -> np.ndarray:
        """dX = X − X_d; for ``pose`` the orientation part is log₃(R R_dᵀ) [rad]."""
        if self.task is Task.POSE:
            rot = pin.log3(kin.rotation @ (np.eye(3) if R_d is None else R_d).T)
            return np.concatenate([kin.position - x_d[:3], rot])
        return kin.x - x_d

    # ------------------------------------------------------------------ helpers
    def frame_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(position [m], rotation) of the end-effector frame at q."""
        pin.framesForwardKinematics(self.model, self.data, q)
        oMf = self.data.oMf[self.frame_id]
        return oMf.translation.copy(), oMf.rotation.copy()

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """World positions of every joint origin and then the end-effector, (njoints, 3) [m]."""
        pin.framesForwardKinematics(self.model, self.data, q)
        pts = [self.data.oMi[i].translation.copy() for i in range(1, self.model.njoints)]
        pts.append(self.data.oMf[self.frame_id].translation.copy())
        return np.array(pts)


# ---------------------------------------------------------------------- models by name
PLANAR4_LINK = 0.2  # [m]
PLANAR4_MASS = 1.57  # [kg]
PLANAR4_COM = 0.1  # [m]
PLANAR4_INERTIA = 0.8  # [kg·m²] about the centre of mass (as Table 1 prints it)


def planar4_model() -> pin.Model:
    """The paper's four-link planar arm (Table 1) as a Pinocchio model with frame ``ee``."""
    model = pin.Model()
    model.name = "planar4"
    parent = 0
    inertia = pin.Inertia(PLANAR4_MASS, np.array([PLANAR4_COM, 0.0, 0.0]),
                          np.diag([1e-3, PLANAR4_INERTIA, PLANAR4_INERTIA]))
    for i in range(4):
        placement = pin.SE3(np.eye(3), np.array([PLANAR4_LINK if i > 0 else 0.0, 0.0, 0.0]))
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i + 1}",
                             np.array([200.0]), np.array([20.0]), np.array([-4 * np.pi]), np.array([4 * np.pi]))
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        parent = jid
    model.addFrame(pin.Frame("ee", parent, 0, pin.SE3(np.eye(3), np.array([PLANAR4_LINK, 0.0, 0.0])),
                             pin.FrameType.OP_FRAME))
    return model


@functools.lru_cache(maxsize=1)
def _erd_share() -> pathlib.Path:
    dist = importlib.metadata.distribution("example-robot-data")
    share = pathlib.Path(dist.locate_file("cmeel.prefix/share"))
    if not (share / "example-robot-data" / "robots").is_dir():
        raise ModelError(f"example-robot-data robots not found under {share}")
    return share


def _urdf_model(relpath: str, lock: dict[str, float]) -> pin.Model:
    share = _erd_share()
    urdf = share / "example-robot-data" / "robots" / relpath
    model = pin.buildModelFromUrdf(str(urdf))
    if lock:
        q_ref = pin.neutral(model)
        ids = []
        for jname, value in lock.items():
            jid = model.getJointId(jname)
            ids.append(jid)
            q_ref[model.joints[jid].idx_q] = value
        model = pin.buildReducedModel(model, ids, q_ref)
    return model


@dataclass(frozen=True)
class RobotSpec:
    """How to build a named robot and its defaults."""

    build: object  # () -> pin.Model
    ee_frame: str
    task: Task
    default_q: tuple[float, ...]
    planar: bool = False


ROBOTS: dict[str, RobotSpec] = {
    "planar4": RobotSpec(planar4_model, "ee", Task.PLANAR,
                         (np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4), planar=True),
    "panda": RobotSpec(lambda: _urdf_model("panda_description/urdf/panda.urdf",
                                           {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}),
                       "panda_hand", Task.POSE, (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)),
    "ur5": RobotSpec(lambda: _urdf_model("ur_description/urdf/ur5_robot.urdf", {}),
                     "tool0", Task.POSITION, (0.0, -1.57, 1.57, -1.57, -1.57, 0.0)),
    "xarm7": RobotSpec(lambda: _urdf_model("xarm_description/urdf/xarm7.urdf", {}),
                       "link7", Task.POSE, (0.0, -0.5, 0.0, 0.5, 0.0, 1.0, 0.0)),
}


def load_robot(name: str, ee_frame: str | None = None, task: Task | str | None = None) -> RobotModel:
    """A :class:`RobotModel` by name (see :data:`ROBOTS`); frame and task default per robot."""
    try:
        spec = ROBOTS[name]
    except KeyError:
        raise ModelError(f"unknown robot '{name}' (known: {sorted(ROBOTS)})") from None
    model = _cached_model(name)
    return RobotModel(model, ee_frame or spec.ee_frame, task or spec.task, name=name,
                      default_q=np.array(spec.default_q))


@functools.cache
def _cached_model(name: str) -> pin.Model:
    return ROBOTS[name].build()
