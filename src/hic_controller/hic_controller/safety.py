"""The protections around the law (rclpy-free), each a small rule apart from the law itself.

What the controllers users trust have (franka_ros2, crisp_controllers, Mayr's Cartesian
impedance controller, ros2_controllers' admittance controller), as pure functions and small
state machines that :class:`hic_controller.controller.HicController` chains around
:meth:`HicLaw.compute <hic_controller.law.HicLaw.compute>`:

- :func:`limit_rate`: |τ_k − τ_k−1| ≤ rate·dt per joint (a drive's torque-rate reflex);
- :class:`MotionLimiter`: a goal followed with bounded speed and acceleration, no overshoot
  (target poses, orientations on SO(3), joint targets);
- :class:`GainRamp`: a gain change blended over time (convex combinations of positive
  definite matrices stay positive definite, so every intermediate law is valid);
- :class:`JointLimitGuard`: a repulsive potential near each position limit (fed into the
  sub-task, so it never moves the end-effector) and a hard clamp for when the null space cannot;
- :class:`WrenchConditioner`: F/T plausibility, payload compensation, low-pass, dead band.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

__all__ = ["limit_rate", "approach_step", "MotionLimiter", "OrientationLimiter", "GainRamp", "JointLimitGuard",
           "WrenchConditioner", "STANDARD_GRAVITY"]

STANDARD_GRAVITY = 9.80665  # [m/s²]


def limit_rate(tau: np.ndarray, prev: np.ndarray, max_step: np.ndarray) -> tuple[np.ndarray, bool]:
    """τ clipped to prev ± max_step per joint [N·m]; and whether any joint was clipped.

    ``max_step`` = rate [N·m/s] × the cycle's dt [s]: the bound a drive's torque-rate reflex
    enforces (Franka refuses a torque discontinuity); one cycle's jump becomes a ramp."""
    out = np.minimum(np.maximum(tau, prev - max_step), prev + max_step)
    return out, bool((out != tau).any())


def limit_rate_along(tau: np.ndarray, prev: np.ndarray, max_step: np.ndarray) -> tuple[np.ndarray, bool]:
    """τ moved from prev by at most max_step per joint [N·m], every joint by the same fraction α of its step
    (τ_out = prev + α (τ − prev), α ≤ 1 the largest within every bound); and whether α < 1.

    :func:`limit_rate` clips each joint on its own, which turns the step's direction: harmless for a law
    whose step is small, destabilising for a coupled feedback (a brake ``M(θ) θ̇ / T``) whose wanted step is
    many times the bound — the joints it cuts lag behind the others it does not. Here the step keeps the
    wanted direction, so the command moves along what the feedback asks for."""
    d = np.asarray(tau, dtype=float) - prev
    need = np.abs(d)
    over = need > max_step
    if not over.any():
        return np.array(tau, dtype=float), False
    alpha = float(np.min(np.asarray(max_step, dtype=float)[over] / need[over]))
    return prev + alpha * d, True


def _braking_speed(dist: np.ndarray | float, amax: np.ndarray | float, dt: float) -> np.ndarray | float:
    """The fastest speed [unit/s] from which decelerating by amax·dt per cycle (position advanced
    with the new speed, x += v·dt) stops within ``dist``: s²/(2a) + s·dt/2 = dist."""
    return amax * (np.sqrt(0.25 * dt * dt + 2.0 * dist / amax) - 0.5 * dt)


def approach_step(err: np.ndarray, vel: np.ndarray, vmax: float | np.ndarray, amax: float | np.ndarray, dt: float,
                  per_axis: bool) -> np.ndarray:
    """The next velocity of a point ``err`` short of its goal, moving at ``vel``: towards the goal
    at most ``vmax`` and braking in time (no overshoot), its change at most ``amax``·dt.

    ``per_axis``: each component on its own (joint targets); else the vector's norm is bounded
    (a Cartesian speed, the same in every direction; a rotation vector's angle)."""
    if per_axis:
        dist = np.abs(err)
        speed = np.minimum(np.minimum(vmax, _braking_speed(dist, amax, dt)), dist / dt)
        want = np.sign(err) * speed
        return vel + np.clip(want - vel, -amax * dt, amax * dt)
    dist = math.sqrt(float(err @ err))
    if dist > 0.0:
        want = err * (min(float(vmax), float(_braking_speed(dist, amax, dt)), dist / dt) / dist)
    else:
        want = np.zeros_like(err)
    dv = want - vel
    n = math.sqrt(float(dv @ dv))
    cap = float(amax) * dt
    return vel + (dv if n <= cap else dv * (cap / n))


class MotionLimiter:
    """A reference that follows its goal with |ẋ| ≤ vmax and |ẍ| ≤ amax, second order, no overshoot.

    The state is the reference x with its rate ẋ and acceleration ẍ (what the law is fed as
    X_d, Ẋ_d, Ẍ_d); a new goal (anywhere, any time, also while moving) is approached from the
    current state, braking ahead of it. ``vmax`` None: no limiter, a goal is taken at once.
    The goal is never passed, also when dt varies (wall-clock cycles): the cycle that reaches it
    lands there at rest, its velocity change the one exception to amax (at a steady dt ≤ 3·amax·dt).

    Units are the coordinate's: [m, m/s, m/s²], [rad, rad/s, rad/s²]. The space is a vector
    space here; :class:`OrientationLimiter` changes its error and update (``_error``, ``_advance``,
    ``_close``) for SO(3)."""

    def __init__(self, x: np.ndarray, vmax: float | np.ndarray | None, amax: float | np.ndarray | None,
                 per_axis: bool = False) -> None:
        self.x = np.array(x, dtype=float)
        self.goal = self.x.copy()
        self.vel = np.zeros(self._rate_size())
        self.acc = np.zeros_like(self.vel)
        self.per_axis = per_axis
        self._rest = True  # known to rest at its goal (then `moving` costs nothing: it is asked every cycle)
        self.set_limits(vmax, amax)

    def _rate_size(self) -> int:
        return self.x.size

    def _error(self) -> np.ndarray:
        """The goal seen from the state, in rate coordinates."""
        return self.goal - self.x

    def _advance(self, delta: np.ndarray) -> np.ndarray:
        """The state moved by ``delta`` (rate × dt)."""
        return self.x + delta

    def _close(self) -> bool:
        """The state equals the goal up to rounding (then it is snapped to it)."""
        return bool((np.abs(self.goal - self.x) <= 1e-12 * (1.0 + np.abs(self.goal))).all())

    def set_limits(self, vmax: float | np.ndarray | None, amax: float | np.ndarray | None) -> None:
        self.vmax = vmax
        self.amax = np.inf if amax is None else amax
        self._amax_finite = bool(np.all(np.isfinite(self.amax)))
        self._rest = False  # (asked again below)

    @property
    def moving(self) -> bool:
        """True until the reference rests at its goal."""
        if self._rest:
            return False
        self._rest = not (self.vel.any() or self.acc.any() or not np.array_equal(self.goal, self.x))
        return not self._rest

    def set_goal(self, goal: np.ndarray) -> None:
        self.goal = np.array(goal, dtype=float)
        self._rest = False
        if self.vmax is None:
            self.x, self.vel[:], self.acc[:] = self.goal.copy(), 0.0, 0.0

    def step(self, dt: float) -> None:
        """Advance by ``dt`` [s] (a cycle's)."""
        if self.vmax is None or dt <= 0.0:
            return
        if not self.vel.any() and np.array_equal(self.goal, self.x):
            self.acc[:] = 0.0
            self._rest = True
            return
        err = self._error()
        vel = approach_step(err, self.vel, self.vmax, self.amax_finite(dt), dt, self.per_axis)
        delta = vel * dt
        # a step that reaches the goal lands on it and stops there (at rest, at once): the braking is
        # planned with this cycle's dt, and a longer next one (jitter on the wall clock) would leave too
        # little room to brake within amax; the goal is the hard bound, amax yields on that one cycle
        # (by the speed left: at a steady dt a few amax·dt)
        if self.per_axis:
            over = (delta * err > 0.0) & (np.abs(delta) >= np.abs(err))
            if over.any():
                delta[over], vel[over] = err[over], 0.0
        elif float(delta @ err) >= float(err @ err) > 0.0:
            delta, vel = err.copy(), np.zeros_like(vel)
        self.acc = (vel - self.vel) / dt
        self.vel = vel
        self.x = self._advance(delta)
        if not vel.any() and self._close():
            self.x = self.goal.copy()

    def amax_finite(self, dt: float) -> float | np.ndarray:
        """amax, or for "no acceleration limit" one that stops from vmax within a cycle."""
        if self._amax_finite:
            return self.amax
        return np.asarray(self.vmax, dtype=float) / dt + 1.0


class OrientationLimiter(MotionLimiter):
    """:class:`MotionLimiter` on SO(3): R_d follows R_goal with |ω| ≤ vmax [rad/s], |ω̇| ≤ amax
    [rad/s²], along the geodesic, no overshoot. The error is the rotation vector log(R_goal R_dᵀ)
    (world frame, the law's convention); R_d advances as exp(ω dt) R_d."""

    def __init__(self, R: np.ndarray, vmax: float | None, amax: float | None) -> None:
        super().__init__(R, vmax, amax)

    @property
    def R(self) -> np.ndarray:
        """R_d, the limited orientation (the state)."""
        return self.x

    def _rate_size(self) -> int:
        return 3

    def _error(self) -> np.ndarray:
        import pinocchio as pin

        return pin.log3(self.goal @ self.x.T)

    def _advance(self, delta: np.ndarray) -> np.ndarray:
        import pinocchio as pin

        return pin.exp3(delta) @ self.x

    def _close(self) -> bool:
        return bool(np.linalg.norm(self._error()) < 1e-12)


class GainRamp:
    """Blends the gains from the ones in force to new ones over ``duration`` [s], linearly.

    Each intermediate set (1 − s)·G_old + s·G_new of symmetric positive (semi-)definite
    matrices is itself positive (semi-)definite, so every cycle of the ramp runs a valid law.
    A change during a ramp starts a new one from where the blend stands."""

    def __init__(self) -> None:
        self.old = None
        self.new = None
        self.duration = 0.0
        self.t0: float | None = None

    @property
    def active(self) -> bool:
        return self.new is not None

    def start(self, old, new, duration: float) -> None:
        """``old``, ``new``: :class:`~hic_controller.law.HicGains`; the ramp's clock starts at the next cycle.
        The matrices the change leaves alone are shared (``new`` gets ``old``'s): the blend and the law
        recompute only the ones that move."""
        same = {f.name: getattr(old, f.name) for f in fields(old)
                if np.array_equal(getattr(old, f.name), getattr(new, f.name))}
        new = replace(new, **same) if same else new
        self.old, self.new, self.duration, self.t0 = old, new, duration, None

    def stop(self) -> None:
        self.old = self.new = None

    def at(self, t: float):
        """The gains at time ``t`` [s] (None: no ramp); the ramp ends when it reaches the new ones."""
        if self.new is None:
            return None
        if self.t0 is None:
            self.t0 = t
        s = (t - self.t0) / self.duration if self.duration > 0.0 else 1.0
        if s >= 1.0:
            new, self.old, self.new = self.new, None, None
            return new
        s = max(s, 0.0)
        return self.old.blend(self.new, s)


@dataclass
class JointLimitGuard:
    """Position limits [rad] kept: a repulsion in the sub-task, a hard clamp as the last resort.

    Repulsion inside ``margin`` [rad] of a limit, d the distance to it::

        τ_rep = ± (k (margin − d) + b max(θ̇ towards the limit, 0))     [N·m]

    handed to the law as an extra τ*_add (``tau_extra``): projected by Γ, it never moves the
    end-effector (the leak stays ~0), and it acts only as far as the null space allows.
    Clamp: inside margin/2 of a limit, while the commanded torque's predicted acceleration θ̈_i
    (the law's model) would still carry the joint past margin/4 (braking from its speed), τ_i is
    lowered by M_ii (θ̈_i − θ̈_allowed): a hard stop that may move the end-effector, flagged."""

    lower: np.ndarray
    upper: np.ndarray
    margin: float
    stiffness: float
    damping: float

    def __post_init__(self) -> None:
        self.lower = np.asarray(self.lower, dtype=float)
        self.upper = np.asarray(self.upper, dtype=float)
        self.enabled = self.margin > 0.0 and bool(np.isfinite(self.lower).any() or np.isfinite(self.upper).any())
        self._inner = (self.lower + self.margin, self.upper - self.margin)  # outside these: inside a margin

    def repulsion(self, q: np.ndarray, v: np.ndarray) -> np.ndarray | None:
        """τ_rep [N·m] (None: no joint inside its margin)."""
        if not self.enabled or not ((q < self._inner[0]).any() or (q > self._inner[1]).any()):
            return None
        d_lo = q - self.lower
        d_up = self.upper - q
        near_lo, near_up = d_lo < self.margin, d_up < self.margin
        if not (near_lo.any() or near_up.any()):
            return None
        tau = np.zeros_like(q)
        tau += np.where(near_lo, self.stiffness * (self.margin - d_lo) + self.damping * np.maximum(-v, 0.0), 0.0)
        tau -= np.where(near_up, self.stiffness * (self.margin - d_up) + self.damping * np.maximum(v, 0.0), 0.0)
        return tau

    def clamp(self, tau: np.ndarray, q: np.ndarray, v: np.ndarray, qdd: np.ndarray, M_diag: np.ndarray,
              dt: float) -> tuple[np.ndarray, bool]:
        """τ with the hard clamp applied (see the class); and whether it acted."""
        if not self.enabled:
            return tau, False
        out, acted = tau, False
        for i in range(q.size):
            for sign, d in ((-1.0, q[i] - self.lower[i]), (1.0, self.upper[i] - q[i])):
                if not d < 0.5 * self.margin:
                    continue
                toward_v = sign * v[i]  # > 0: moving towards this limit
                room = d - 0.25 * self.margin
                if room > 0.0:
                    allowed = -max(toward_v, 0.0) ** 2 / (2.0 * room)  # brake to rest before margin/4
                else:
                    allowed = -max(toward_v, 0.0) / dt  # past it: stop now
                toward_a = sign * qdd[i]
                if toward_a > allowed:
                    if not acted:
                        out, acted = tau.copy(), True
                    out[i] -= sign * M_diag[i] * (toward_a - allowed)
        return out, acted


@dataclass
class WrenchConditioner:
    """The F/T sensor's wrench [N, N·m] (task frame, at the end-effector) made fit for the law.

    In order: plausibility (|F| ≤ max_force, |τ| ≤ max_torque, else refused), payload
    compensation (the tool's weight m g at its centre of mass c, given in the end-effector
    frame, subtracted: F −= m g, τ −= (R c) × m g), a first-order low-pass at ``cutoff`` [Hz]
    (y += α (x − y), α = 1 − exp(−2π f_c dt): white noise's standard deviation drops by
    √(α / (2 − α))), and a dead band (|w_i| ≤ band → 0, else shrunk by band: continuous)."""

    cutoff: float = 0.0  # [Hz]; 0: no filter
    dead_band: tuple[float, float] = (0.0, 0.0)  # [N, N·m]
    payload_mass: float = 0.0  # [kg]
    payload_com: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m] in the end-effector frame
    max_force: float = math.inf  # [N]
    max_torque: float = math.inf  # [N·m]
    gravity: tuple[float, float, float] = (0.0, 0.0, -STANDARD_GRAVITY)  # [m/s²] in the task frame

    def __post_init__(self) -> None:
        self._y: np.ndarray | None = None
        self._band = np.repeat(np.asarray(self.dead_band, dtype=float), 3)
        self.needs_pose = self.payload_mass > 0.0
        self.active = self.cutoff > 0.0 or self.needs_pose or bool(self._band.any())  # else condition() is identity
        fg = self.payload_mass * np.asarray(self.gravity, dtype=float)  # the payload's weight [N]
        self._fg = fg
        # (R c) × f_g = −[f_g]× (R c): the moment as one product with the pose's R, no np.cross per cycle
        self._moment = -np.array([[0.0, -fg[2], fg[1]], [fg[2], 0.0, -fg[0]], [-fg[1], fg[0], 0.0]])
        self._com = np.asarray(self.payload_com, dtype=float)

    def implausible(self, w: np.ndarray) -> str:
        """Why ``w`` is not a measurement to use ('' when it is)."""
        f, t = math.sqrt(float(w[:3] @ w[:3])), math.sqrt(float(w[3:] @ w[3:]))
        if not (math.isfinite(f) and math.isfinite(t)):
            return "wrench contains NaN or inf"
        if f > self.max_force:
            return f"wrench force {f:.4g} N exceeds max_wrench {self.max_force:.4g} N (a sensor fault or a unit error)"
        if t > self.max_torque:
            return (f"wrench torque {t:.4g} N·m exceeds max_wrench {self.max_torque:.4g} N·m (a sensor fault or a "
                    "unit error)")
        return ""

    def reset(self) -> None:
        self._y = None

    def condition(self, w: np.ndarray, dt: float, R_ee: np.ndarray | None = None) -> np.ndarray:
        """The wrench the law should use, one cycle of ``dt`` [s] after the last."""
        if self.payload_mass > 0.0 and R_ee is not None:
            w = w.copy()
            w[:3] -= self._fg
            w[3:] -= self._moment @ (R_ee @ self._com)
        if self.cutoff > 0.0:
            if self._y is None or dt <= 0.0:
                self._y = np.array(w, dtype=float)
            else:
                alpha = 1.0 - math.exp(-2.0 * math.pi * self.cutoff * dt)
                self._y = self._y + alpha * (w - self._y)
            w = self._y
        if self._band.any():
            w = np.sign(w) * np.maximum(np.abs(w) - self._band, 0.0)
        return w
