"""The ``hic_controller`` node's parameters (rclpy-free): the schema, per-robot defaults, the law they build.

Gains are a diagonal (n values) or a full row-major matrix (n² values) each, n = l (task
dimension, ``dim``) for the end-effector and m (joints, ``nv``) for the sub-task; the set is
validated as a whole by :func:`build_law` (Me, W positive definite; the others semi-definite).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from hic_common.model import RobotModel
from hic_common.robot_source import ROBOT_PARAMS
from hic_common.schema import Param, ParamValues, PType, Schema

from .law import PAPER_GAINS, HicGains, HicLaw, HicOptions

__all__ = ["SCHEMA", "GAIN_PARAMS", "default_gains", "sizes_of", "build_law"]

GAIN_PARAMS = {"ee_inertia": "Me", "ee_damping": "Be", "ee_stiffness": "Ke", "joint_inertia": "Mj",
               "joint_damping": "Bj", "joint_stiffness": "Kj", "nullspace_weights": "W"}
"""Parameter name → :class:`~hic_controller.law.HicGains` field."""

_ROBOT_GAINS = "per robot: the paper's for planar4"
_GAINS = (  # name, unit, description, size symbol: l = dim task coordinates, m = nv joints
    ("ee_inertia", "kg", "Me: diagonal (l values) or full row-major (l*l); positive definite", "dim"),
    ("ee_damping", "N·s/m", "Be: diagonal or full row-major; positive semi-definite", "dim"),
    ("ee_stiffness", "N/m", "Ke: diagonal or full row-major; positive semi-definite", "dim"),
    ("joint_inertia", "kg·m²", "Mj: diagonal (m values) or full row-major (m*m); positive semi-definite", "nv"),
    ("joint_damping", "N·m·s/rad", "Bj: diagonal or full row-major; positive semi-definite", "nv"),
    ("joint_stiffness", "N·m/rad", "Kj: diagonal or full row-major; positive semi-definite", "nv"),
    ("nullspace_weights", "", "W of the least-squares projection (eq. 11); positive definite (identity for "
     "robots other than planar4)", "nv"),
)

SCHEMA = Schema("hic_controller", (
    *ROBOT_PARAMS,
    Param("mode", PType.STRING, "hic", "", "hic: HIC (eq. 6); impedance: conventional (eq. 3)",
          choices=("hic", "impedance")),
    *(Param(name, PType.DOUBLE_ARRAY, (), unit, text, size=f"{n}|{n}^2", default_doc=_ROBOT_GAINS)
      for name, unit, text, n in _GAINS),
    Param("compensation", PType.STRING, "task", "", "task: tau_comp = J^T Jbar^T h (paper); full: h",
          choices=("task", "full")),
    Param("accel_source", PType.STRING, "model", "", "theta_ddot in the Mj term: model (exact loop), measured, none",
          choices=("model", "measured", "none")),
    Param("singular_threshold", PType.DOUBLE, 1e-6, "", "Eigenvalue ratio of Lambda^-1 below which J is singular",
          min=1e-12, max=0.5),
    Param("effort_limits", PType.DOUBLE_ARRAY, (), "N·m", "Per-joint |tau| limit (clip, flagged)", min=0.0,
          size="0|nv", validator=lambda v: "every limit must be > 0" if any(x <= 0.0 for x in v) else None,
          default_doc="[] = the URDF's &lt;limit effort&gt; (0 or none: no limit)"),
    Param("max_joint_velocity", PType.DOUBLE, 50.0, "rad/s", "Runaway: safe stop above this joint speed",
          min=0.01, max=1e4),
    Param("velocity_limits", PType.DOUBLE_ARRAY, (), "rad/s", "Runaway: safe stop above this speed per joint "
          "(lowers max_joint_velocity)", min=0.0, size="0|nv",
          validator=lambda v: "every limit must be > 0" if any(x <= 0.0 for x in v) else None,
          default_doc="[] = the URDF's &lt;limit velocity&gt; (0 or none: no limit)"),
    Param("max_task_error", PType.DOUBLE, 2.0, "m", "Runaway: safe stop above this end-effector error",
          min=1e-4, max=100.0),
    Param("joint_targets", PType.DOUBLE_ARRAY, (), "rad", "theta_d of the joint impedance", size="0|nv",
          default_doc="[] = hold the first received posture"),
    Param("input_timeout", PType.DOUBLE, 0.5, "s", "Inputs older than this are stale (node clock: sim time under "
          "use_sim_time, so a paused lockstep sim is not stale)", min=0.001, max=60.0),
    Param("stale_action", PType.STRING, "zero", "", "On stale input: zero the efforts or hold the last",
          choices=("zero", "hold")),
    Param("wrench_sync_timeout", PType.DOUBLE, 0.05, "s",
          "How long a cycle waits for the wrench stamped like its JointState (sim time)", min=0.0, max=5.0),
    Param("status_every", PType.INT, 1, "cycles", "Publish the full HicStatus every N cycles (and at once when a "
          "fault starts or clears); its running statistics and faults stay exact every cycle. 1: every cycle, "
          "what hic check replays; N > 1 saves the status's cost in a fast loop", min=1, max=10000),
))


def default_gains(robot_name: str, dim: int, nv: int) -> dict[str, tuple[float, ...]]:
    """Per-robot gain defaults as parameter values: the paper's (:data:`~hic_controller.law.PAPER_GAINS`)
    for planar4 with its planar task; otherwise a critically damped hand at 20 rad/s (Ke 400 N/m
    with Me 1 kg on translation, 50 N·m/rad with 0.1 kg·m² on rotation) and a soft joint impedance."""
    if robot_name == "planar4" and dim == 2 and nv == 4:
        g = PAPER_GAINS
    else:
        ke = [400.0] * min(dim, 3) + [50.0] * max(dim - 3, 0)
        me = [1.0] * min(dim, 3) + [0.1] * max(dim - 3, 0)
        be = [2.0 * float(np.sqrt(k * m)) for k, m in zip(ke, me, strict=True)]
        g = dict(Me=me, Be=be, Ke=ke, Mj=[0.05] * nv, Bj=[5.0] * nv, Kj=[50.0] * nv, W=[1.0] * nv)
    return {param: tuple(g[field]) for param, field in GAIN_PARAMS.items()}


def sizes_of(robot: RobotModel) -> dict[str, int]:
    """The run-time sizes of the schema's ``size`` rules."""
    return {"nv": robot.nv, "dim": robot.dim}


def build_law(robot: RobotModel, values: ParamValues | Mapping[str, Any]) -> HicLaw:
    """The law a parameter set configures: the node's and ``hic check``'s single recipe.

    ``values`` from :data:`SCHEMA` (a mapping is validated first, per-robot defaults filling in
    what it lacks); raises ConfigError/GainError naming the parameter.
    """
    if not isinstance(values, ParamValues):
        values = SCHEMA.validate(values, sizes_of(robot), default_gains(robot.name, robot.dim, robot.nv))
    gains = HicGains.from_values(robot.dim, robot.nv, **{field: values[p] for p, field in GAIN_PARAMS.items()})
    opts = HicOptions(mode=values.mode, compensation=values.compensation, accel_source=values.accel_source,
                      singular_threshold=values.singular_threshold,
                      effort_limits=_limits(values.effort_limits, robot.effort_limits),
                      max_joint_velocity=values.max_joint_velocity, max_task_error=values.max_task_error,
                      velocity_limits=_limits(values.velocity_limits, robot.velocity_limits))
    return HicLaw(robot, gains, opts)


def _limits(given: tuple[float, ...], urdf: np.ndarray) -> np.ndarray | None:
    """Per-joint limits: the parameter's, or the URDF's where it has one (> 0; else none: inf)."""
    if given:
        return np.array(given, dtype=float)
    lim = np.where(urdf > 0.0, urdf, np.inf)
    return None if np.isinf(lim).all() else lim
