"""A naive, literal transcription of the law (``inv`` and ``pinv`` every cycle).

Independent of :mod:`hic_controller.law`'s fast path: it uses the paper's pseudo-inverse form
of Γ (eq. 12) and explicit inverses. A test helper: the tests' cross-check and
``scripts/bench``'s naive baseline. No singularity handling: do not ship it.
"""

from __future__ import annotations

import numpy as np

from hic_common.model import RobotModel
from hic_controller.law import AccelSource, Compensation, HicGains, HicOptions, Mode, Reference

__all__ = ["naive_torque", "gamma_pinv"]


def gamma_pinv(Jbar: np.ndarray, W: np.ndarray) -> np.ndarray:
    """Γ = I − { J̄ (W⁻¹ J̄)⁺ W⁻¹ }ᵀ, eq. (12) as printed (W diagonal)."""
    Winv = np.linalg.inv(W)
    return np.eye(Jbar.shape[0]) - (Jbar @ np.linalg.pinv(Winv @ Jbar) @ Winv).T


def naive_torque(robot: RobotModel, gains: HicGains, options: HicOptions, q: np.ndarray, v: np.ndarray,
                 f: np.ndarray, ref: Reference) -> np.ndarray:
    """τ of one cycle, computed the naive way."""
    kin = robot.compute(q, v)
    J, M, h = kin.J, kin.M, kin.h
    Minv = np.linalg.inv(M)
    Lam = np.linalg.inv(J @ Minv @ J.T)
    Jbar = Minv @ J.T @ Lam
    Me_inv = np.linalg.inv(gains.Me)
    dX = robot.task_error(kin, ref.x_d, ref.R_d)
    dXd = J @ v
    I_l = np.eye(robot.dim)
    tau_e = J.T @ (Lam @ (-Me_inv @ (gains.Be @ dXd + gains.Ke @ dX) - kin.dJdq) - (I_l - Lam @ Me_inv) @ f)
    tau_c = J.T @ Jbar.T @ h if options.compensation is Compensation.TASK else h
    if options.mode is Mode.IMPEDANCE:
        return tau_e + tau_c
    G = gamma_pinv(Jbar, gains.W)
    dq = q - ref.q_d
    base = -gains.Bj @ v - gains.Kj @ dq
    if options.accel_source is AccelSource.MODEL:
        A = np.eye(robot.nv) + G @ gains.Mj @ Minv
        b = tau_e + tau_c + G @ (gains.Mj @ Minv @ (h - J.T @ f) + base)
        return np.linalg.inv(A) @ b
    return tau_e + tau_c + G @ base
