"""A stop that stops: the torque after a latched stop (a runaway, a law failure), ``safe_stop: brake``.

Zero torque (``safe_stop: zero``) leaves an arm under gravity to fall and a moving arm to coast. The brake
instead brings every joint to rest and holds it there::

    τ = g(θ) + s · M(θ) [ ω² (θ_a − θ) − 2ζω θ̇ ]                  (M the full joint-space inertia [kg·m²])
    braking: ζ = 2, ω = 1 / ((2 + √3) T),  θ_a = θ_stop + T θ̇_stop (within the joint limits)
    settled: ζ = 1, ω = 1 / T,   θ_a = θ + T θ̇ where every |θ̇_i| first fell below 10 · rest_velocity
    T = max(time_constant, LAG_FACTOR · lag, RATE_FACTOR · √(max_i |M θ̇_stop|_i / rate_i))       [s]
    s = the largest in [0, 1] that keeps every |τ_i| within its limit   (the brake's direction kept)

    phase: 'braking' until every |θ̇_i| < rest_velocity [rad/s], then 'holding'

With M the plant's inertia the braking loop is θ̈ = −2ζω θ̇ − ω² (θ − θ_a) in every direction of joint space
at once. Its poles are −1/T and −(2 − √3)²/T; the anchor one T ahead leaves the slow one unexcited, so
θ̇(t) = θ̇_stop e^(−t/T) exactly: every joint slows monotonically, none is ever faster than at the stop, none
swings back. Overdamped (ζ = 2) because the plant is not the model: a heavier one (a rotor inertia the URDF
leaves out, a payload) lowers the damping ratio by √(M/M_plant) and stays damped up to 4 × the model's
inertia, coming to rest without swinging back, only with a slow creep onto θ_a. Near rest the critically
damped hold takes over, anchored one T ahead of where the arm is then (the same e^(−t/T) on the model; the
overdamped loop's slow creep, which a push, a limit or a heavier plant excite, left behind).
The spring acts from the stop on: a pure damper would let a sustained push drive the arm at F/D forever.

Why the full M: gains from M's diagonal alone (``D_i = M_ii / T``) give rates of the eigenvalues of
M⁻¹ diag(M) / T, which grow without bound where two joint axes line up (the Panda's joints 1 and 3 near
θ₂ = 0: their difference moves one link, yet each diagonal entry carries the whole arm). M is taken at every
cycle's θ: near such a posture the small mode's inertia changes fast with θ.

Why T grows with the loop: a rate r in a loop whose command acts τ_L late is damped only while r·τ_L < 1/e
(ẋ = −r x(t − τ_L)); past π/2 it grows. The brake's fastest rate is the hold's 2/T, so T ≥ ``LAG_FACTOR`` (8)
· lag keeps r·τ_L ≤ 1/4, with the lag measured by the loop (:class:`LoopLag`: the state's age when its cycle
ran plus half the interval between commands, a zero-order hold's delay; over DDS in realtime a command can be
several periods old). The torque-rate limit (``max_effort_rate`` [N·m/s]; a Franka's own limiter clips at
1000 N·m/s too) is a lag of its own: a brake that asks for more than it lets through gets its torque late,
and a late damper pumps. At the stop the brake asks for a jump of |M θ̇|/T, then a rate of |M θ̇|/T² (decaying
as e^(−t/T)): with T ≥ ``RATE_FACTOR`` (1) · √(|M θ̇|_i/rate_i) for every joint the rate it asks for is within
the limit, so the limit only delays its first jump (by at most T), never the feedback that follows. The loop limits the
brake's steps along their direction (:func:`~hic_controller.safety.limit_rate_along`), not joint by joint. A
push that speeds the arm up while it brakes raises |M θ̇|: past ``RESTART_GROWTH`` times T's need the brake
starts afresh from where the arm is, with the longer T.

g(θ) is the model's gravity torque (the command leaves it out with ``gravity_by_robot``: the robot adds it;
the limits still act on the total). Scaling the whole brake term rather than clipping joint by joint keeps
its direction, so the limited brake still only takes energy out. Pure: no ROS; state: the phase, the stop's
time, the anchor and T.
"""

from __future__ import annotations

import math

import numpy as np

from hic_common.model import RobotModel

__all__ = ["LAG_FACTOR", "RATE_FACTOR", "SAFE_STOPS", "LoopLag", "SafeStopBrake", "limit_scale"]

SAFE_STOPS = ("brake", "zero")
LAG_FACTOR = 8.0  # T ≥ LAG_FACTOR · lag: the brake's fastest rate 2/T times the loop's lag stays ≤ 1/4 (< 1/e)
RATE_FACTOR = 1.0  # T ≥ RATE_FACTOR · √(|M θ̇|/rate): the brake's torque changes at most at the rate limit
BRAKING_ZETA = 2.0  # the braking loop's damping ratio on the model (overdamped: a heavier plant stays damped)
SETTLE_FACTOR = 10.0  # below this many rest velocities the critically damped hold (at 1/T) takes over
RESTART_GROWTH = 1.25  # a push that needs a T this much longer than the brake's starts it afresh with that T


class LoopLag:
    """How old a loop's command is when it acts, measured over its recent cycles [s]: each sample is half the
    interval since the last command (a zero-order hold's delay) plus the state's age when its cycle ran (what the
    loop measured: transport and waiting; 0 where it does not know). :meth:`estimate` is the ``quantile`` of the
    last ``keep`` samples: a rare long pause (a collector, a missed period) does not soften the brake for good,
    a loop that is often late does."""

    def __init__(self, keep: int = 1000, quantile: float = 0.95) -> None:
        self._samples = np.zeros(keep)
        self._n = 0
        self.quantile = quantile

    def observe(self, interval: float, age: float = 0.0) -> None:
        """One command's ``interval`` since the last [s] and its state's ``age`` [s] (negative ages count as 0)."""
        if not (interval > 0.0 and math.isfinite(interval)):
            return
        self._samples[self._n % len(self._samples)] = 0.5 * interval + (age if age > 0.0 and math.isfinite(age)
                                                                         else 0.0)
        self._n += 1

    @property
    def count(self) -> int:
        """Samples kept (at most ``keep``)."""
        return min(self._n, len(self._samples))

    def estimate(self) -> float:
        """The lag [s] (0 before any sample)."""
        n = self.count
        return float(np.quantile(self._samples[:n], self.quantile)) if n else 0.0


def limit_scale(base: np.ndarray, term: np.ndarray, limits: np.ndarray | None) -> float:
    """The largest s in [0, 1] with |base_i + s·term_i| ≤ limits_i for every joint whose base is within its limit
    (a joint whose base alone exceeds its limit does not constrain s: the final clip takes it)."""
    if limits is None:
        return 1.0
    s = 1.0
    for b, d, lim in zip(base, term, limits, strict=True):
        if d == 0.0 or abs(b) > lim:
            continue
        bound = (lim - b) / d if d > 0.0 else (-lim - b) / d
        s = min(s, max(bound, 0.0))
    return s


class SafeStopBrake:
    """The brake of one controller (see the module). :meth:`start` at the stop, then :meth:`torque` each cycle;
    :attr:`phase` is ``'braking'`` then ``'holding'``; :attr:`since` [s] the stop's time; :attr:`T` [s] the time
    constant in force (``time_constant`` or longer, for the loop's lag and rate limit). ``torque_limits`` [N·m]
    and ``torque_rate`` [N·m/s] per joint, None: none."""

    def __init__(self, robot: RobotModel, time_constant: float = 0.02, rest_velocity: float = 0.01,
                 gravity_by_robot: bool = False, torque_limits: np.ndarray | None = None,
                 torque_rate: np.ndarray | None = None) -> None:
        if time_constant <= 0.0 or rest_velocity <= 0.0:
            raise ValueError("the brake's time constant and rest velocity must be > 0")
        self.robot = robot
        self.time_constant = time_constant
        self.rest_velocity = rest_velocity
        self.gravity_by_robot = gravity_by_robot
        self.torque_limits = None if torque_limits is None else np.asarray(torque_limits, dtype=float)
        self.torque_rate = None if torque_rate is None else np.broadcast_to(
            np.asarray(torque_rate, dtype=float), (robot.nv,))
        self.phase = ""
        self.since: float | None = None
        self.q_stop = np.zeros(robot.nv)  # θ at the stop [rad]
        self.anchor = np.zeros(robot.nv)  # θ_a [rad]: the spring's anchor, where the arm comes to rest
        self.T = time_constant
        self.settled = False  # the arm slowed below SETTLE_FACTOR · rest_velocity: the hold acts
        self._data = robot.model.createData()  # its own: the law's data may hold a failed cycle's partial terms
        lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
        bounded = robot.nq == robot.nv  # (continuous joints have no position limit to keep the anchor within)
        self._lower = np.where(np.isfinite(lo), lo, -np.inf) if bounded else np.full(robot.nv, -np.inf)
        self._upper = np.where(np.isfinite(hi), hi, np.inf) if bounded else np.full(robot.nv, np.inf)

    def start(self, t: float, q: np.ndarray, lag: float = 0.0, v: np.ndarray | None = None) -> None:
        """The stop at t [s], posture θ [rad], speed θ̇ [rad/s] (None: at rest), in a loop whose commands act
        ``lag`` [s] late: T and the anchor for them (see the module)."""
        q = np.array(q, dtype=float)
        v = np.zeros(self.robot.nv) if v is None or not np.all(np.isfinite(v)) else np.asarray(v, dtype=float)
        lag = max(float(lag), 0.0) if math.isfinite(lag) else 0.0
        self.phase, self.since = "braking", t
        self.settled = False
        self.q_stop = q
        self.T = max(self.time_constant, LAG_FACTOR * lag, self._rate_time(self.inertia(q), v))
        self.anchor = self._ahead(q, v)

    def _rate_time(self, M: np.ndarray, v: np.ndarray) -> float:
        """RATE_FACTOR · √(max_i |M θ̇|_i / rate_i) [s]: the shortest T the rate limit renders from θ̇ (0: no limit)."""
        if self.torque_rate is None:
            return 0.0
        return RATE_FACTOR * math.sqrt(float(np.max(np.abs(M @ v) / self.torque_rate)))

    def _ahead(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The anchor one T ahead of θ [rad] at θ̇ [rad/s], within the joint limits (a joint past one: where it is)."""
        inside = (q >= self._lower) & (q <= self._upper)
        return np.where(inside, np.clip(q + self.T * v, self._lower, self._upper), q)

    def inertia(self, q: np.ndarray) -> np.ndarray:
        """M(θ) [kg·m²], symmetric, from this brake's own Pinocchio data."""
        import pinocchio as pin

        M = pin.crba(self.robot.model, self._data, self.robot.configuration(np.asarray(q, dtype=float)))
        return np.triu(M) + np.triu(M, 1).T

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """τ [N·m] for this cycle (after :meth:`start`). A push that speeds the arm up past what T renders through
        the rate limit (its momentum |M θ̇| up by RESTART_GROWTH²) starts the brake afresh from here with the
        longer T: a brake only ever softens, never stiffens, while it acts."""
        if self.since is None:
            self.start(t, q)
        v = np.asarray(v, dtype=float)
        speed = float(np.max(np.abs(v)))
        if not self.settled and speed < SETTLE_FACTOR * self.rest_velocity:
            self.settled = True  # the fast mode's work is done: the critically damped hold takes over from here,
            self.anchor = self._ahead(q, v)  # anchored one T ahead (θ̇ goes on as e^(−t/T))
        if self.phase == "braking" and speed < self.rest_velocity:
            self.phase = "holding"
        M = self.inertia(q)
        if not self.settled:
            need = self._rate_time(M, v)
            if need > RESTART_GROWTH * self.T:
                self.T = need
                self.anchor = self._ahead(q, v)
        zeta = 1.0 if self.settled else BRAKING_ZETA
        omega = 1.0 / ((zeta + math.sqrt(zeta * zeta - 1.0)) * self.T)  # the fast pole at 1/T
        brake = M @ (omega * omega * (self.anchor - q) - 2.0 * zeta * omega * v)
        g = self.robot.gravity_torque(q)
        tau = g + limit_scale(g, brake, self.torque_limits) * brake
        if self.torque_limits is not None:
            tau = np.clip(tau, -self.torque_limits, self.torque_limits)
        return tau - g if self.gravity_by_robot else tau
