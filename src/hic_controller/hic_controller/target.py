"""The target impedance's own response: what the end-effector should do, in closed form.

Used to judge a run (tests, ``hic plot``, ``hic check``'s neighbours): each task axis of
Me dẌ + Be dẊ + Ke dX = F with diagonal gains is a damped oscillator.
"""

from __future__ import annotations

import numpy as np

__all__ = ["target_step_response", "target_response"]


def target_step_response(t: np.ndarray, t0: float, force: np.ndarray, Me: float, Be: float,
                         Ke: float) -> np.ndarray:
    """Exact response dX(t) [m] of Me ẍ + Be ẋ + Ke x = F·1(t − t0) from rest, per axis.

    ``force`` [N] per axis (the columns of the result); Me [kg], Be [N·s/m], Ke [N/m] scalars
    or one per axis. Under-, critically and over-damped axes (ζ = Be / (2√(Ke Me))).
    """
    force = np.atleast_1d(np.asarray(force, dtype=float))
    Me, Be, Ke = (np.broadcast_to(np.asarray(x, dtype=float), force.shape) for x in (Me, Be, Ke))
    s = np.clip(np.asarray(t, dtype=float) - t0, 0.0, None)
    out = np.empty((s.size, force.size))
    for j in range(force.size):
        out[:, j] = _unit_step(s, Me[j], Be[j], Ke[j]) * force[j] / Ke[j]
    return out


def _unit_step(s: np.ndarray, Me: float, Be: float, Ke: float) -> np.ndarray:
    """x(s) Ke / F of one axis: 1 − (the homogeneous response from x = −1, ẋ = 0)."""
    wn = np.sqrt(Ke / Me)
    zeta = Be / (2.0 * np.sqrt(Ke * Me))
    if abs(zeta - 1.0) < 1e-9:
        return 1.0 - np.exp(-wn * s) * (1.0 + wn * s)
    if zeta < 1.0:
        wd = wn * np.sqrt(1.0 - zeta**2)
        return 1.0 - np.exp(-zeta * wn * s) * (np.cos(wd * s) + zeta * wn / wd * np.sin(wd * s))
    r1 = -wn * (zeta - np.sqrt(zeta**2 - 1.0))
    r2 = -wn * (zeta + np.sqrt(zeta**2 - 1.0))
    return 1.0 + (r2 * np.exp(r1 * s) - r1 * np.exp(r2 * s)) / (r1 - r2)


def target_response(force: np.ndarray, dt: float, Me: np.ndarray, Be: np.ndarray, Ke: np.ndarray) -> np.ndarray:
    """dX_k [m, rad] of Me dẌ + Be dẊ + Ke dX = F from rest, F held over each step (zero-order hold,
    as the loop applies it): exact for any F(t) sampled at t_k = k·dt and full (coupled) gains.

    ``force`` (N, l) [N, N·m]: F at t_0 … t_{N−1}; Me, Be, Ke (l, l). With z = [dX; dẊ],
    ż = A z + B F, one step is z_{k+1} = e^{A dt} z_k + (∫₀^dt e^{As} ds) B F_k (one matrix exponential
    of the augmented [[A, B], [0, 0]] dt, so a singular A, Ke = 0, needs no inverse)."""
    from scipy.linalg import expm

    F = np.atleast_2d(np.asarray(force, dtype=float))
    n, l = F.shape
    Mi = np.linalg.inv(np.asarray(Me, dtype=float))
    A = np.zeros((2 * l, 2 * l))
    A[:l, l:] = np.eye(l)
    A[l:, :l] = -Mi @ np.asarray(Ke, dtype=float)
    A[l:, l:] = -Mi @ np.asarray(Be, dtype=float)
    aug = np.zeros((3 * l, 3 * l))
    aug[:2 * l, :2 * l] = A
    aug[l:2 * l, 2 * l:] = Mi
    E = expm(aug * dt)
    Ad, Bd = E[:2 * l, :2 * l], E[:2 * l, 2 * l:]
    z = np.zeros(2 * l)
    out = np.empty((n, l))
    for k in range(n):
        out[k] = z[:l]
        z = Ad @ z + Bd @ F[k]
    return out
