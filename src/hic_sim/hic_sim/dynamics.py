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

import math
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
    wrench = None if wrench is None else np.asarray(wrench, dtype=float)
    # (a sum is NaN or inf when any element is: one call instead of isfinite + all)
    if tau.shape != (robot.nv,) or not math.isfinite(tau.sum()):
        raise InputError(f"tau must be {robot.nv} finite values, got {tau}")
    for w in (wrench, *(w for _f, w in wrenches)) if wrenches else (wrench,):
        if w is not None and (np.shape(w) != (6,) or not math.isfinite(np.sum(w))):
            raise InputError(f"wrench must be 6 finite values [f; n], got {w}")
    if method not in INTEGRATORS:
        raise InputError(f"integrator '{method}' is not one of {INTEGRATORS}")
    if substeps < 1:
        raise InputError("substeps must be >= 1")
    h = dt / substeps
    q, v = state.q, state.v
    if wrench is not None and not wrench.any():
        wrench = None  # no Jacobian to compute at the four stages
    if wrenches:
        wrenches = [(f, np.asarray(w, dtype=float)) for f, w in wrenches if np.any(w)]
    acc = _accelerator(robot, tau, wrench, wrenches)
    h2, h6 = 0.5 * h, h / 6.0
    for _ in range(substeps):
        if method == "euler":
            v = v + h * acc(q, v)
            q = q + h * v
        else:  # classical RK4 on (θ, θ̇): k_q = θ̇ at each stage
            a1 = acc(q, v)
            v2 = v + h2 * a1
            a2 = acc(q + h2 * v, v2)
            v3 = v + h2 * a2
            a3 = acc(q + h2 * v2, v3)
            v4 = v + h * a3
            a4 = acc(q + h * v3, v4)
            q = q + h6 * (v + v4 + 2.0 * (v2 + v3))
            v = v + h6 * (a1 + a4 + 2.0 * (a2 + a3))
    return SimState(t=state.t + dt, q=q, v=v)


def _accelerator(robot: RobotModel, tau: np.ndarray, wrench: np.ndarray | None, wrenches: Wrenches):
    """θ̈(θ, θ̇) with τ and the wrenches held: :func:`forward_dynamics` with its lookups done once (the
    simulator's and the offline loop's hot path: four calls per RK4 step)."""
    model, data, conf, fid = robot.model, robot.data, robot.configuration, robot.frame_id
    aba, jac, lwa = pin.aba, pin.computeFrameJacobian, pin.LOCAL_WORLD_ALIGNED
    if wrench is None and not wrenches:
        return lambda q, v: aba(model, data, conf(q), v, tau).copy()

    if not wrenches:
        def acc_ee(q: np.ndarray, v: np.ndarray) -> np.ndarray:
            c = conf(q)
            return aba(model, data, c, v, tau + wrench @ jac(model, data, c, fid, lwa)).copy()  # Jᵀ F as F J
        return acc_ee

    def acc(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        c = conf(q)
        t = tau if wrench is None else tau + wrench @ jac(model, data, c, fid, lwa)
        for f, w in wrenches:
            t = t + w @ jac(model, data, c, f, lwa)
        return aba(model, data, c, v, t).copy()
    return acc
