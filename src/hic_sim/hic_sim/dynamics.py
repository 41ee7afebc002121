"""The pure simulator step: Pinocchio forward dynamics (ABA) with an end-effector wrench.

    M(θ) θ̈ + h(θ, θ̇) = τ + Σ J_f(θ)ᵀ F_f,   F_f = [f; n] world frame at the origin of frame f

(the end-effector's wrench, and any others at frames of the robot: a push at the elbow).
θ is one coordinate per joint (a continuous joint's angle; :meth:`RobotModel.configuration`
gives Pinocchio's configuration), integrated as such.

τ and F are held constant over the step (zero-order hold, as a digital controller applies them).
Integrators: ``rk4`` (classical Runge–Kutta on (θ, θ̇)) and ``euler`` (semi-implicit:
θ̇ ← θ̇ + θ̈ dt, then θ ← θ + θ̇ dt); ``substeps`` splits dt.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hic_common.errors import InputError
from hic_common.model import RobotModel

__all__ = ["SimState", "Wrenches", "forward_dynamics", "step", "INTEGRATORS"]

INTEGRATORS = ("rk4", "euler")


@dataclass(frozen=True)
class SimState:
    """Simulator state: time [s], positions θ [rad], velocities θ̇ [rad/s]."""

    t: float
    q: np.ndarray
    v: np.ndarray


Wrenches = Sequence[tuple[int, np.ndarray]]
"""External wrenches as (frame id, [f; n] world frame at that frame's origin [N, N·m])."""


def forward_dynamics(robot: RobotModel, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                     wrench: np.ndarray | None, wrenches: Wrenches = ()) -> np.ndarray:
    """θ̈ = ABA(θ, θ̇, τ + Σ J_fᵀ F_f) [rad/s²]: world-frame wrenches F = [f N, n N·m], ``wrench`` at the
    robot's end-effector frame and each of ``wrenches`` at its own frame."""
    model, data = robot.model, robot.data
    c = robot.configuration(q)
    if wrench is not None:
        J6 = pin.computeFrameJacobian(model, data, c, robot.frame_id, pin.LOCAL_WORLD_ALIGNED)
        tau = tau + J6.T @ wrench
    for fid, w in wrenches:
        J6 = pin.computeFrameJacobian(model, data, c, fid, pin.LOCAL_WORLD_ALIGNED)
        tau = tau + J6.T @ w
    return pin.aba(model, data, c, v, tau).copy()


def step(robot: RobotModel, state: SimState, tau: np.ndarray, wrench: np.ndarray | None, dt: float,
         method: str = "rk4", substeps: int = 1, wrenches: Wrenches = ()) -> SimState:
    """Advance ``state`` by ``dt`` [s] with τ [N·m] and the wrenches held (zero-order hold).

    ``wrench`` acts at the end-effector frame, each of ``wrenches`` (frame id, [f; n]) at its frame.
    """
    tau = np.asarray(tau, dtype=float)
    wrench = np.zeros(6) if wrench is None else np.asarray(wrench, dtype=float)
    if tau.shape != (robot.nv,) or not np.isfinite(tau).all():
        raise InputError(f"tau must be {robot.nv} finite values, got {tau}")
    for w in [wrench, *(w for _f, w in wrenches)]:
        if np.shape(w) != (6,) or not np.isfinite(w).all():
            raise InputError(f"wrench must be 6 finite values [f; n], got {w}")
    if method not in INTEGRATORS:
        raise InputError(f"integrator '{method}' is not one of {INTEGRATORS}")
    if substeps < 1:
        raise InputError("substeps must be >= 1")
    h = dt / substeps
    q, v = state.q, state.v
    if not wrench.any():
        wrench = None  # no Jacobian to compute at the four stages
    wrenches = [(f, np.asarray(w, dtype=float)) for f, w in wrenches if np.any(w)]
    for _ in range(substeps):
        if method == "euler":
            a = forward_dynamics(robot, q, v, tau, wrench, wrenches)
            v = v + h * a
            q = q + h * v
        else:
            k1q, k1v = v, forward_dynamics(robot, q, v, tau, wrench, wrenches)
            q2, v2 = q + 0.5 * h * k1q, v + 0.5 * h * k1v
            k2q, k2v = v2, forward_dynamics(robot, q2, v2, tau, wrench, wrenches)
            q3, v3 = q + 0.5 * h * k2q, v + 0.5 * h * k2v
            k3q, k3v = v3, forward_dynamics(robot, q3, v3, tau, wrench, wrenches)
            q4, v4 = q + h * k3q, v + h * k3v
            k4q, k4v = v4, forward_dynamics(robot, q4, v4, tau, wrench, wrenches)
            q = q + (h / 6.0) * (k1q + 2 * k2q + 2 * k3q + k4q)
            v = v + (h / 6.0) * (k1v + 2 * k2v + 2 * k3v + k4v)
    return SimState(t=state.t + dt, q=q, v=v)
