"""Gains the sampled loop can render: the sampling limit of a target impedance, at any posture.

The law makes each impedance level behave as its target, M ẍ + B ẋ + K x = F, but it computes the command
from the state sampled every ``dt`` and holds it over the period (zero-order hold). Per level the loop is then
the double integrator M ẍ = u under the sampled feedback u_k = −K x_k − B ẋ_k, exactly::

    z_{k+1} = Φ z_k,   z = [x; ẋ],   Φ = [[I − dt²/2 M⁻¹K,  dt I − dt²/2 M⁻¹B],
                                          [−dt M⁻¹K,         I − dt M⁻¹B       ]]

which renders the impedance only while every eigenvalue of Φ lies inside the unit circle. For one axis
(a = K dt²/M, b = B dt/M) Jury's conditions on z² − (2 − a/2 − b) z + (1 − b + a/2) give::

    K dt / 2  <  B  <  2 M / dt          (and K ≥ 0)

the stiffness needs damping to be sampled (an undamped sampled spring gains energy every period), and the
damping must not overshoot within one period. K = 0 with B > 0 (a pure damper) is marginal and accepted.

This is apart from :mod:`~hic_controller.stability`: that one linearises the whole closed loop *at a posture*
(continuous time, the arm's own inertia); this one is the sampling limit of each target, whatever the posture.
Checked for the end-effector (Me, Be, Ke), the joint impedance (Mj, Bj, Kj, when Mj is positive definite:
with Mj = 0 the joint task's mass is the arm's own, posture-dependent) and each impedance point (Mp, Bp, Kp).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from hic_common.errors import GainError

__all__ = ["Level", "levels_of", "spectral_radius", "check_renderable", "check_law"]

MARGIN = 1e-9  # |eig Φ| within this of 1 counts as on the circle: accepted only for an axis without stiffness
SCALE_STEPS = 60  # bisection steps for the largest (smallest) scale of one gain that is accepted
FINE_STEPS, COARSE_FACTOR = 40, 100.0  # scales searched for one accepted: 2^±i (i ≤ 40), then 100^±j


@dataclass(frozen=True)
class Level:
    """One target impedance (l×l matrices) and the parameters that set it: (inertia, damping, stiffness)."""

    label: str
    M: np.ndarray
    B: np.ndarray
    K: np.ndarray
    params: tuple[str, str, str]


def transition(M: np.ndarray, B: np.ndarray, K: np.ndarray, dt: float) -> np.ndarray:
    """Φ (2l×2l) of the sampled target over one period ``dt`` [s] (see the module)."""
    Mi = np.linalg.inv(M)
    l = M.shape[0]
    MK, MB, eye = Mi @ K, Mi @ B, np.eye(l)
    return np.block([[eye - 0.5 * dt * dt * MK, dt * eye - 0.5 * dt * dt * MB], [-dt * MK, eye - dt * MB]])


def spectral_radius(M: np.ndarray, B: np.ndarray, K: np.ndarray, dt: float) -> float:
    """max |eig Φ|: < 1 renders the impedance, ≥ 1 does not (inf when the gains overflow the arithmetic)."""
    with np.errstate(all="ignore"):
        phi = transition(np.asarray(M, float), np.asarray(B, float), np.asarray(K, float), dt)
        if not np.isfinite(phi).all():
            return float("inf")
        return float(np.max(np.abs(np.linalg.eigvals(phi))))


def renders(M: np.ndarray, B: np.ndarray, K: np.ndarray, dt: float) -> bool:
    """Every eigenvalue of Φ inside the unit circle, but for those at 1 that an axis without stiffness brings
    (one for a damper, two for a free mass: the target holds no position there)."""
    with np.errstate(all="ignore"):
        phi = transition(np.asarray(M, float), np.asarray(B, float), np.asarray(K, float), dt)
        if not np.isfinite(phi).all():
            return False
        mod = np.abs(np.linalg.eigvals(phi))
    if np.any(mod > 1.0 + MARGIN):
        return False
    free = K.shape[0] - np.linalg.matrix_rank(K)
    return int(np.count_nonzero(mod >= 1.0 - MARGIN)) <= 2 * free


def _boundary(ok, good: float, bad: float) -> float:
    """The scale next to the boundary between an accepted ``good`` and a refused ``bad`` (both > 0), on the
    accepted side: bisection on the logarithm (the two may be hundreds of decades apart)."""
    for _ in range(SCALE_STEPS):
        mid = float(np.sqrt(good) * np.sqrt(bad))
        good, bad = (mid, bad) if ok(mid) else (good, mid)
    return good


def _accepted_scale(ok, up: bool) -> float | None:
    """The first scale 2^i, then 2^40·100^j (``up``; else their inverses) that ok accepts, None if none down to
    the smallest double (up to the largest)."""
    s = 1.0
    for i in range(10_000):
        s = s * (2.0 if i < FINE_STEPS else COARSE_FACTOR) if up else s / (2.0 if i < FINE_STEPS else COARSE_FACTOR)
        if s == 0.0 or not np.isfinite(s):
            return None
        if ok(s):
            return s
    return None


def _values(X: np.ndarray) -> str:
    d = np.diag(X) if np.count_nonzero(X - np.diag(np.diag(X))) == 0 else X.ravel()
    return "[" + ", ".join(f"{x:.4g}" for x in d) + "]"


def check_renderable(level: Level, dt: float) -> None:
    """GainError naming the level's first parameter unless the loop at ``dt`` [s] renders it: the message gives,
    for each of its three gains, the largest (for the inertia and a too-small damping: the smallest) value the
    check accepts with the other two unchanged, as a scale of the given matrix and its values."""
    with np.errstate(all="ignore"):  # the scales searched may overflow: such a scale is simply refused
        _check(level, dt)


def _remedies(M: np.ndarray, B: np.ndarray, K: np.ndarray, dt: float) -> dict[str, tuple[str, float]]:
    """For one set of gains the loop refuses: per gain ('K', 'B', 'M') the sign and the scale of that matrix, the
    other two unchanged, nearest to the given one that is accepted (a gain no scale helps is left out)."""
    out: dict[str, tuple[str, float]] = {}
    ok_k = lambda x: renders(M, B, x * K, dt)  # noqa: E731
    if (good := _accepted_scale(ok_k, up=False)) is not None:
        out["K"] = ("<=", _boundary(ok_k, good, 1.0))
    ok_b = lambda x: renders(M, x * B, K, dt)  # noqa: E731
    for up, sign in ((True, ">="), (False, "<=")):
        if (good := _accepted_scale(ok_b, up)) is not None:
            out["B"] = (sign, _boundary(ok_b, good, 1.0))
            break
    ok_m = lambda x: renders(x * M, B, K, dt)  # noqa: E731
    if (good := _accepted_scale(ok_m, up=True)) is not None:
        out["M"] = (">=", _boundary(ok_m, good, 1.0))
    return out


def _diagonal(*X: np.ndarray) -> bool:
    return all(np.count_nonzero(x - np.diag(np.diag(x))) == 0 for x in X)


def _check(level: Level, dt: float) -> None:
    M, B, K = level.M, level.B, level.K
    if renders(M, B, K, dt):
        return
    rho = spectral_radius(M, B, K, dt)
    names = dict(zip("MBK", level.params, strict=True))
    given = {"M": M, "B": B, "K": K}
    fixes = []
    if _diagonal(M, B, K):  # axis by axis: only the refused axes change, the others keep their values
        bad = [i for i in range(M.shape[0]) if not renders(M[i:i + 1, i:i + 1], B[i:i + 1, i:i + 1],
                                                            K[i:i + 1, i:i + 1], dt)]
        per = [_remedies(M[i:i + 1, i:i + 1], B[i:i + 1, i:i + 1], K[i:i + 1, i:i + 1], dt) for i in bad]
        for g in "KBM":
            if all(g in r for r in per) and len({r[g][0] for r in per}) == 1:
                values = np.diag(given[g]).copy()
                for i, r in zip(bad, per, strict=True):
                    values[i] *= r[g][1]
                fixes.append(f"{names[g]} {per[0][g][0]} " + "[" + ", ".join(f"{x:.4g}" for x in values) + "]")
    else:
        for g, (sign, scale) in _remedies(M, B, K, dt).items():
            fixes.append(f"{names[g]} {sign} {scale:.4g} x the given = {_values(scale * given[g])}")
    radius = "overflows" if not np.isfinite(rho) else f"has an eigenvalue of modulus {rho:.9g}, not < 1"
    first = fixes[0].split(" ")[0] if fixes else names["B"]
    raise GainError(first, f"{level.label}: the loop sampled every {dt * 1e3:.4g} ms cannot render this impedance "
                           f"(its sampled target {radius}; per axis it needs {names['K']}*dt/2 < {names['B']} < "
                           f"2*{names['M']}/dt). Accepted with the others unchanged: "
                           + ("; or ".join(fixes) if fixes else "none of the three alone") + " (docs/sampling.md)")


def levels_of(law) -> Iterator[Level]:
    """The impedance levels of a :class:`~hic_controller.law.HicLaw`: the end-effector, the joint impedance (Mj
    positive definite only) and each impedance point."""
    g = law.gains
    yield Level("end-effector", g.Me, g.Be, g.Ke, ("ee_inertia", "ee_damping", "ee_stiffness"))
    if np.all(np.linalg.eigvalsh(0.5 * (g.Mj + g.Mj.T)) > 0.0):
        yield Level("joint impedance", g.Mj, g.Bj, g.Kj, ("joint_inertia", "joint_damping", "joint_stiffness"))
    for p in law.points:
        yield Level(f"point '{p.name}'", p.Mp, p.Bp, p.Kp, ("point_inertia", "point_damping", "point_stiffness"))


def check_law(law, dt: float) -> None:
    """Every level of ``law`` renderable at ``dt`` [s] (``dt`` ≤ 0: no check); else GainError (the first)."""
    if dt > 0.0:
        for level in levels_of(law):
            check_renderable(level, dt)
