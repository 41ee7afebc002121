"""The target impedance's answer to a force step, and how far a measured hand is from it.

Per task axis, decoupled (diagonal Me, Be, Ke), a force F applied from t₀ moves the hand's equilibrium by
x(t) with Me ẍ + Be ẋ + Ke x = F, x(t₀) = ẋ(t₀) = 0. With the roots r₁, r₂ of Me s² + Be s + Ke::

    x(t) = F/Ke · (1 + (r₂ e^{r₁τ} − r₁ e^{r₂τ}) / (r₁ − r₂))      τ = t − t₀ ≥ 0, r₁ ≠ r₂
    x(t) = F/Ke · (1 − (1 − r τ) e^{rτ})                           r₁ = r₂ = r (critical damping)

(complex roots give the same real x). :func:`step_deviation` compares a measured displacement with it.
Pure numpy; units as given ([kg], [N·s/m], [N/m], [N] → [m]; rotation rows alike).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["StepDeviation", "hand_step", "impedance_step", "step_deviation"]


def impedance_step(Me: np.ndarray, Be: np.ndarray, Ke: np.ndarray, F: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """x(τ) per axis (the module's formula): (len(tau), n) for n axes of diagonal gains and step F; τ < 0 gives 0."""
    Me, Be, Ke, F = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (Me, Be, Ke, F))
    tau = np.asarray(tau, dtype=float)[:, None]
    disc = Be * Be - 4.0 * Me * Ke
    sq = np.sqrt(disc.astype(complex))
    r1, r2 = (-Be + sq) / (2.0 * Me), (-Be - sq) / (2.0 * Me)
    near = np.abs(disc) <= 1e-9 * (Be * Be)  # critical: the distinct-root formula loses its digits
    tt = np.maximum(tau, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        distinct = (1.0 + (r2 * np.exp(r1 * tt) - r1 * np.exp(r2 * tt)) / np.where(near, 1.0, r1 - r2)).real
    r = -Be / (2.0 * Me)
    critical = 1.0 - (1.0 - r * tt) * np.exp(r * tt)
    x = np.where(near, critical, distinct) * (F / Ke)
    return np.where(tau >= 0.0, x, 0.0)


@dataclass(frozen=True)
class StepDeviation:
    """A measured step against its target: ``error`` the largest |x_meas − x_target| from ``settle`` after the
    step to the end, over the largest |F/Ke| [1]; ``axis`` where; ``drift`` the largest |slope| of a line fitted
    to each axis's measured x over the last ``drift_window`` [m/s]; ``final`` x_meas at the end, ``expected``
    F/Ke."""

    error: float
    axis: int
    drift: float
    final: np.ndarray
    expected: np.ndarray


def step_deviation(t: np.ndarray, x: np.ndarray, t0: float, Me, Be, Ke, F, settle: float = 0.3,
                   drift_window: float = 3.0) -> StepDeviation:
    """``x`` (len(t), n): the hand's displacement from where it was before the step at ``t0`` [s]."""
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    target = impedance_step(Me, Be, Ke, F, t - t0)
    scale = float(np.abs(np.asarray(F, dtype=float) / np.asarray(Ke, dtype=float)).max())
    after = t >= t0 + settle
    if not after.any():
        raise ValueError(f"no sample {settle} s after the step at {t0} s (the last at {t[-1]:.3f} s)")
    dev = np.abs(x[after] - target[after])
    worst = np.unravel_index(int(np.argmax(dev)), dev.shape)
    last = t >= t[-1] - drift_window
    slopes = [np.polyfit(t[last], x[last, i], 1)[0] for i in range(x.shape[1])] if last.sum() >= 2 else [0.0]
    return StepDeviation(float(dev.max()) / scale, int(worst[1]), float(np.abs(slopes).max()), x[-1].copy(),
                         np.asarray(F, dtype=float) / np.asarray(Ke, dtype=float))


def hand_step(t: np.ndarray, ee_error: np.ndarray, t0: float, Me, Be, Ke, F,
              settle: float = 0.3) -> tuple[StepDeviation, float]:
    """A pose task's step from its recorded error dX per cycle (``ee_error`` (len(t), 6) [m, rad], the target
    held): the hand's translation from where it was at the last sample before ``t0`` against the target's response
    (:func:`step_deviation`), and the largest |rotation| from ``settle`` after the step on [rad] (a force at the TCP
    has no moment there: its target is 0)."""
    t, err = np.asarray(t, dtype=float), np.asarray(ee_error, dtype=float)
    x = err - err[np.searchsorted(t, t0) - 1]
    dev = step_deviation(t, x[:, :3], t0, Me, Be, Ke, F, settle=settle)
    return dev, float(np.abs(x[t > t0 + settle, 3:]).max())
