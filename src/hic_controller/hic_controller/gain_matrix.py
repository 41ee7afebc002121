"""A gain given as a diagonal or a full matrix, validated (the law's and the impedance points' shared rule)."""

from __future__ import annotations

import numpy as np

from hic_common.errors import GainError

__all__ = ["as_gain_matrix"]


def as_gain_matrix(name: str, value: object, n: int, definite: bool = True) -> np.ndarray:
    """A gain as an n×n matrix from a diagonal (n values), a full matrix (n×n, or n² row-major).

    Raises :class:`GainError` naming the gain unless it is finite, symmetric and positive
    definite (``definite``) or positive semi-definite.
    """
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise GainError(name, f"not numeric ({exc})") from None
    if a.ndim == 0:
        raise GainError(name, f"expected {n} diagonal values or an {n}x{n} matrix, got a scalar")
    if a.ndim == 1 and a.size == n:
        a = np.diag(a)
    elif a.ndim == 1 and a.size == n * n:
        a = a.reshape(n, n)
    elif a.shape != (n, n):
        raise GainError(name, f"expected {n} diagonal values or {n * n} row-major entries, got {a.size}")
    if not np.isfinite(a).all():
        raise GainError(name, "contains NaN or inf")
    if not np.allclose(a, a.T, rtol=1e-9, atol=1e-12):
        raise GainError(name, "not symmetric")
    a = 0.5 * (a + a.T)
    w = np.linalg.eigvalsh(a)
    if definite and w.min() <= 0.0:
        raise GainError(name, f"not positive definite (smallest eigenvalue {w.min():.3g})")
    if not definite and w.min() < -1e-12 * max(1.0, abs(w.max())):
        raise GainError(name, f"not positive semi-definite (smallest eigenvalue {w.min():.3g})")
    return a
