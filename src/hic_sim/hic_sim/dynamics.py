"""The pure simulator step: Pinocchio forward dynamics (ABA) with an end-effector wrench.

    M(θ) θ̈ + h(θ, θ̇) = τ + J₆(θ)ᵀ F,   F = [f; n] world frame at the end-effector origin

τ and F are held constant over the step (zero-order hold, as a digital controller applies them).
Integrators: ``rk4`` (classical Runge–Kutta on (θ, θ̇)) and ``euler`` (semi-implicit:
θ̇ ← θ̇ + θ̈ dt, then θ ← θ + θ̇ dt); ``substeps`` splits dt.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hic_common.errors import InputError
from hic_common.model import RobotModel

__all__ = ["SimState", "forward_dynamics", "step", "INTEGRATORS"]

INTEGRATORS = ("rk4", "euler")


@dataclass(frozen=True)
class SimState:
    """Simulator state: time [s], positions θ [rad], velocities θ̇ [rad/s]."""

    t: float
    q: np.ndarray
    v: np.ndarray


def forward_dynamics(robot: RobotModel, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                     wrench: np.ndarray) -> np.ndarray:
    """θ̈ = ABA(θ, θ̇, τ + J₆ᵀ F) [rad/s²] for a world-frame wrench F = [f N, n N·m] at the frame."""
    model, data = robot.model, robot.data
    if wrench is not None and np.any(wrench):
        J6 = pin.computeFrameJacobian(model, data, q, robot.frame_id, pin.LOCAL_WORLD_ALIGNED)
        tau = tau + J6.T @ wrench
    return pin.aba(model, data, q, v, tau).copy()


def step(robot: RobotModel, state: SimState, tau: np.ndarray, wrench: np.ndarray, dt: float,
         method: str = "rk4", substeps: int = 1) -> SimState:
    """Advance ``state`` by ``dt`` [s] with τ [N·m] and F held (zero-order hold)."""
    tau = np.asarray(tau, dtype=float)
    wrench = np.zeros(6) if wrench is None else np.asarray(wrench, dtype=float)
    if tau.shape != (robot.nv,) or not np.isfinite(tau).all():
        raise InputError(f"tau must be {robot.nv} finite values, got {tau}")
    if wrench.shape != (6,) or not np.isfinite(wrench).all():
        raise InputError(f"wrench must be 6 finite values [f; n], got {wrench}")
    if method not in INTEGRATORS:
        raise InputError(f"integrator '{method}' is not one of {INTEGRATORS}")
    if substeps < 1:
        raise InputError("substeps must be >= 1")
    h = dt / substeps
    q, v = state.q, state.v
    if not wrench.any():
        wrench = None  # no Jacobian to compute at the four stages
    for _ in range(substeps):
        if method == "euler":
            a = forward_dynamics(robot, q, v, tau, wrench)
            v = v + h * a
            q = q + h * v
        else:
            k1q, k1v = v, forward_dynamics(robot, q, v, tau, wrench)
            q2, v2 = q + 0.5 * h * k1q, v + 0.5 * h * k1v
            k2q, k2v = v2, forward_dynamics(robot, q2, v2, tau, wrench)
            q3, v3 = q + 0.5 * h * k2q, v + 0.5 * h * k2v
            k3q, k3v = v3, forward_dynamics(robot, q3, v3, tau, wrench)
            q4, v4 = q + h * k3q, v + h * k3v
            k4q, k4v = v4, forward_dynamics(robot, q4, v4, tau, wrench)
            q = q + (h / 6.0) * (k1q + 2 * k2q + 2 * k3q + k4q)
            v = v + (h / 6.0) * (k1v + 2 * k2v + 2 * k3v + k4v)
    return SimState(t=state.t + dt, q=q, v=v)
