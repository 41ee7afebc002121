"""The target impedance's own response: what the end-effector should do, in closed form.

Used to judge a run (tests, ``hic plot``, ``hic check``'s neighbours): each task axis of
Me dẌ + Be dẊ + Ke dX = F with diagonal gains is a damped oscillator.
"""

from __future__ import annotations

import numpy as np

__all__ = ["target_step_response"]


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
