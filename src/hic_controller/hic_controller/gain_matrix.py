"""A gain given as a diagonal or a full matrix, validated (the law's and the impedance points' shared rule)."""

from __future__ import annotations

from dataclasses import fields
from typing import NamedTuple

import numpy as np

from hic_common.errors import GainError

__all__ = ["GAINS", "GainSpec", "as_gain_matrix", "block_diagonal", "BlendableGains"]


class GainSpec(NamedTuple):
    """One gain of the law: its parameter name, its :class:`~hic_controller.law.HicGains` field, its space
    (``task``: l×l, ``joint``: m×m) and whether it must be positive definite (else semi-definite)."""

    param: str
    field: str
    space: str
    definite: bool


# The one table of the law's gains: parameter name <-> field (the schema, the law's checks, the tools read it)
GAINS: tuple[GainSpec, ...] = (
    GainSpec("ee_inertia", "Me", "task", True),
    GainSpec("ee_damping", "Be", "task", False),
    GainSpec("ee_stiffness", "Ke", "task", False),
    GainSpec("joint_inertia", "Mj", "joint", False),
    GainSpec("joint_damping", "Bj", "joint", False),
    GainSpec("joint_stiffness", "Kj", "joint", False),
    GainSpec("nullspace_weights", "W", "joint", True),
)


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
    diagonal = a.ndim == 1 and a.size == n
    if a.ndim == 1 and a.size == n * n and not diagonal:
        a = a.reshape(n, n)
    elif not diagonal and a.shape != (n, n):
        raise GainError(name, f"expected {n} diagonal values or {n * n} row-major entries, got {a.size}")
    if not np.isfinite(a).all():
        raise GainError(name, "contains NaN or inf")
    if diagonal:  # a diagonal's eigenvalues are its entries
        w = a
        a = np.diag(a)
    else:
        if not np.allclose(a, a.T, rtol=1e-9, atol=1e-12):
            raise GainError(name, "not symmetric")
        a = 0.5 * a + 0.5 * a.T  # (not 0.5 (a + aᵀ): a finite 1e308 would overflow to inf there)
        w = np.linalg.eigvalsh(a)
    low, high = float(w.min()), float(w.max())
    if definite and low <= 0.0:
        raise GainError(name, f"not positive definite (smallest eigenvalue {low:.3g})")
    if not definite and low < -1e-12 * max(1.0, abs(high)):
        raise GainError(name, f"not positive semi-definite (smallest eigenvalue {low:.3g})")
    return a


def block_diagonal(mats: list[np.ndarray]) -> np.ndarray:
    """Block-diagonal of square matrices (stacked points' gains)."""
    if len(mats) == 1:
        return mats[0]
    n = sum(m.shape[0] for m in mats)
    out = np.zeros((n, n))
    i = 0
    for m in mats:
        k = m.shape[0]
        out[i:i + k, i:i + k] = m
        i += k
    return out


class BlendableGains:
    """A dataclass of gain matrices that a gain ramp blends (the law's HicGains, the points' PointGains)."""

    def blend(self, other, s: float):
        """(1 − s)·self + s·other, matrix by matrix, for s in [0, 1]: a convex combination of symmetric positive
        (semi-)definite matrices is one too, so the blend is valid without a check (a gain ramp's step)."""
        # a matrix both share (the same object: GainRamp shares those a change leaves alone) stays that object,
        # so what the law derived from it is kept
        return type(self)(*(a if a is b else (1.0 - s) * a + s * b
                            for a, b in ((getattr(self, f.name), getattr(other, f.name)) for f in fields(self))))

    def same_as(self, other) -> bool:
        """Every matrix equal (dataclass ``==`` cannot compare arrays)."""
        return all(np.array_equal(getattr(self, f.name), getattr(other, f.name)) for f in fields(self))
