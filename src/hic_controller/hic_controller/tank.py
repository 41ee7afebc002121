"""The energy tank: the law made passive by construction (``passivity: tank``).

The arm with its gravity cancelled stores its kinetic energy H = ½ θ̇ᵀ M θ̇ [J] and, with the torque τ held
over a cycle (what a sampled loop sends), gains exactly the work done on it::

    ΔH = W_c + W_ext,    W_c = τᵀ Δθ − ΔU_g       U_g: the model's gravity potential [J]; W_ext: the world's work

(when the robot adds gravity itself, ``gravity_by_robot``, its work cancels ΔU_g: W_c = τᵀΔθ). The command
is split into three parts::

    τ = τ_p + α_s τ_shape + α_a τ_sub
    τ_p     = g(θ) − Jᵀ (K_p dX + Be J θ̇) − Bj θ̇    the passive part: gravity cancelled, a spring of stiffness K_p
                                                   on the law's own error dX [m, rad], a damper on the hand's
                                                   velocity, the sub-task's damping as a plain joint damper
    τ_sub   = τ_add − (h − τ_comp) + Bj θ̇          the sub-task Γ τ*_add (the joint-limit repulsion, the points)
                                                   with the share of h the law leaves to it
    τ_shape = τ_law − τ_p − τ_sub                  the rest of the end-effector's law: the inertia shaping
                                                   Me ≠ Λ fed by the measured force, the compensation, the
                                                   target's rates

The spring's energy V = ½ dXᵀ K_p dX is stored; every other joule the controller puts into the arm is paid from
two tanks: the sub-task's T_a pays α_a τ_subᵀΔθ − (Bj θ̇)ᵀΔθ (it earns only what its own damper takes out), the
end-effector law's T pays the rest::

    T_k = min(T_(k−1) + P_fill·dt − (W_c − W_sub),(k−1) − (V_k − V_(k−1)),  T_max)
    T_a,k = min(T_a,(k−1) + P_fill·dt − W_sub,(k−1),  T_a(0))          (the ceilings throw energy away)

so H + V + T + T_a changes only by the world's work and by what the ceilings drop. While both stay at or above
the floor T_min, the energy the arm has handed back to the world is at most H(0) + V(0) + T(0) + T_a(0): the
controller never returns more than it was given. The passive part alone only dissipates (its power with V's
change is −(Jθ̇)ᵀ Be (Jθ̇) − θ̇ᵀ Bj θ̇ for a fixed target).

Each cycle each scale is the largest its tank can pay for this step and for the cut after it at
max_effort_rate, the sub-task given up first; after the effort limits the command beyond τ_p is checked once
more. A scale comes back at most dt / ``restore_time`` per cycle, and only once its tank is half refilled; the
shaping's also when T could pay it at full scale for a whole ``restore_time`` at its present power P
(P·restore_time ≤ T − T_min: an arm come to rest, where the shaping costs nothing and nothing refills T). A
stiffness increase is the spring's own: K_p follows the law's Ke at once when the tank can pay
½ dXᵀ (Ke − K_p) dX, else as far as it can (the rest of the law's pull is in τ_shape). A moving target changes
V without a torque to scale: its cost is paid too and can take T below its floor (``overdrawn`` [J] says by how
much). α_s = α_a = 1 returns the law's torque itself (bit-identical).

Units: energies [J], power [W], torques [N·m], θ [rad]. Pure numpy and Pinocchio, rclpy-free.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hic_common.errors import ConfigError
from hic_common.model import RobotModel

from . import _kernel

__all__ = ["PASSIVITY_MODES", "TankOptions", "EnergyTank", "step_numpy", "books_numpy", "split_numpy",
           "damper_share_numpy", "compile_split"]

PASSIVITY_MODES = ("none", "tank")


@dataclass(frozen=True)
class TankOptions:
    """The tank's settings: the energy it starts with, its ceiling and floor [J], the power that fills it
    besides what the law gives back [W] (0: strictly passive), and how fast the scale comes back [s]."""

    initial: float = 10.0  # [J] the end-effector law's tank
    ceiling: float = 20.0  # [J] the end-effector law's tank's ceiling
    floor: float = 0.05  # [J]
    fill_power: float = 0.0  # [W] into each tank
    restore_time: float = 0.1  # [s] a scale from 0 back to 1 at the fastest
    subtask: float = 10.0  # [J] the sub-task's own tank: its start and its ceiling

    def __post_init__(self) -> None:
        for name, param in (("initial", "tank_initial_energy"), ("ceiling", "tank_max_energy"),
                            ("floor", "tank_min_energy"), ("fill_power", "tank_fill_power"),
                            ("subtask", "tank_subtask_energy")):
            x = getattr(self, name)
            if not (math.isfinite(x) and x >= 0.0):
                raise ConfigError(param, "must be a finite number >= 0")
        if not self.floor < self.ceiling:
            raise ConfigError("tank_min_energy", f"{self.floor:g} J must be below tank_max_energy {self.ceiling:g} J")
        if not self.floor <= self.initial <= self.ceiling:
            raise ConfigError("tank_initial_energy", f"{self.initial:g} J must lie between tank_min_energy "
                                                     f"{self.floor:g} J and tank_max_energy {self.ceiling:g} J")
        if not self.floor <= self.subtask <= self.ceiling:
            raise ConfigError("tank_subtask_energy", f"{self.subtask:g} J must lie between tank_min_energy "
                                                     f"{self.floor:g} J and tank_max_energy {self.ceiling:g} J")
        if not (math.isfinite(self.restore_time) and self.restore_time > 0.0):
            raise ConfigError("tank_restore_time", "must be a positive number of seconds")


# the tank's state vector (EnergyTank._st) and its per-cycle settings (EnergyTank._par): one place for the indices
(ST_ENERGY, ST_SUBTASK, ST_ALPHA_S, ST_ALPHA_A, ST_SPRING, ST_DROPPED, ST_SHARE, ST_STARTED, ST_PREV_S, ST_PREV_A,
 ST_ACTING, ST_OVERDRAWN, ST_CYCLES_SCALED, ST_MIN_ALPHA) = range(14)
N_ST = 14
PAR_FLOOR, PAR_CEILING, PAR_SUB_CEILING, PAR_FILL, PAR_DT, PAR_RESTORE, PAR_REFILL, PAR_REFILL_SUB = range(8)
N_PAR = 8


class EnergyTank:
    """One loop's tanks (see the module): :meth:`scale` once per cycle, after the law. ``energy`` [J] is the
    end-effector law's tank, ``subtask_energy`` [J] the sub-task's; ``alpha_shape``, ``alpha_subtask`` the scales
    of this cycle. ``compiled``: the books, the split and the damper share in one call of the compiled kernel
    (``_kernel.tank_step``), else its numpy twin here (:func:`step_numpy`)."""

    def __init__(self, robot: RobotModel, options: TankOptions, gravity_by_robot: bool = False,
                 rate: np.ndarray | None = None, compiled: bool = True) -> None:
        self.robot = robot
        self.options = options
        self.gravity_by_robot = gravity_by_robot
        self._st = np.zeros(N_ST)
        self._st[[ST_ENERGY, ST_SUBTASK, ST_ALPHA_S, ST_ALPHA_A, ST_SHARE, ST_MIN_ALPHA]] = (
            options.initial, options.subtask, 1.0, 1.0, 1.0, 1.0)
        self._par = np.zeros(N_PAR)
        self._settings()
        self.Kp: np.ndarray | None = None  # the spring's stiffness, paid for [N/m, N·m/rad]
        self._q_last: np.ndarray | None = None
        self._U_last = 0.0
        self._sub = np.zeros(robot.nv)  # [N·m] the sub-task's share of the last command (α_a τ_sub − Bj θ̇)
        self._out = np.zeros(robot.nv)  # [N·m] the scaled command (the kernel writes it)
        self._Ke_taken = None  # the Ke matrix K_p equals (the law's object: a new one is a change)
        self._zero_m, self._zero_l, self._zero_v = np.zeros((robot.nv, robot.nv)), np.zeros(robot.dim), np.zeros(
            robot.nv)
        self._rate = np.full(robot.nv, np.inf) if rate is None else np.asarray(rate, dtype=float)
        self._step = _kernel.tank_step if compiled and _kernel.AVAILABLE else step_numpy
        self._V = np.eye(robot.nv)  # the damper share's last eigenvectors (its next Jacobi starts there)

    energy = property(lambda self: float(self._st[ST_ENERGY]), doc="[J] the end-effector law's tank T")
    subtask_energy = property(lambda self: float(self._st[ST_SUBTASK]), doc="[J] the sub-task's tank T_a")
    alpha_shape = property(lambda self: float(self._st[ST_ALPHA_S]), doc="α_s this cycle")
    alpha_subtask = property(lambda self: float(self._st[ST_ALPHA_A]), doc="α_a this cycle")
    spring = property(lambda self: float(self._st[ST_SPRING]), doc="[J] V = ½ dXᵀ K_p dX now")
    dropped = property(lambda self: float(self._st[ST_DROPPED]), doc="[J] thrown away at the ceilings so far")
    stiffness_share = property(lambda self: float(self._st[ST_SHARE]),
                               doc="how far K_p followed the law's Ke this cycle (1: all the way)")
    acting = property(lambda self: bool(self._st[ST_ACTING]), doc="a scale < 1 this cycle")
    min_alpha = property(lambda self: float(self._st[ST_MIN_ALPHA]), doc="the smallest scale so far")
    cycles_scaled = property(lambda self: int(self._st[ST_CYCLES_SCALED]), doc="cycles with a scale < 1")
    overdrawn = property(lambda self: float(self._st[ST_OVERDRAWN]),
                         doc="[J] the deepest a tank went below its floor (one cycle's growth beyond prediction)")

    @property
    def alpha(self) -> float:
        """The smaller of the two scales this cycle (1: the law as it is)."""
        return min(self.alpha_shape, self.alpha_subtask)

    @property
    def total(self) -> float:
        """[J] both tanks."""
        return self.energy + self.subtask_energy

    def configure(self, options: TankOptions, gravity_by_robot: bool, rate: np.ndarray | None = None) -> None:
        """New settings mid-run: the energies kept (within the new ceilings from the next cycle), the floor and
        fill from now on."""
        self.options = options
        self.gravity_by_robot = gravity_by_robot
        self._rate = np.full(self.robot.nv, np.inf) if rate is None else np.asarray(rate, dtype=float)
        self._settings()

    def _settings(self) -> None:
        """The options into the compiled parts' vectors (the per-cycle entries are filled each cycle)."""
        o = self.options
        self._par[:] = (o.floor, o.ceiling, o.subtask, o.fill_power, 0.0, o.restore_time, self._refilled(o.initial),
                        self._refilled(o.subtask))

    def _refilled(self, start: float) -> float:
        """[J] the level a tank must be back at before its part's scale may grow again."""
        return self.options.floor + 0.5 * max(start - self.options.floor, 0.0)

    def scale(self, q: np.ndarray, v: np.ndarray, tau_prev: np.ndarray, tau: np.ndarray, tau_add: np.ndarray,
              tau_comp: np.ndarray, dX: np.ndarray, xd_dot: np.ndarray | None, dt: float, Ke: np.ndarray,
              Be: np.ndarray, Bj: np.ndarray | None, limits: np.ndarray, qdd: np.ndarray | None = None) -> np.ndarray:
        """One cycle at θ [rad], θ̇ [rad/s], ``dt`` [s] after the last: first the books (the last command
        ``tau_prev`` [N·m], as sent, held while the arm moved here: its work beyond gravity paid, the sub-task's
        share from its own tank; the fill power in; V's change at this dX paid and K_p towards Ke as far as the
        tank can pay; the ceilings), then the torque to command for the law's ``tau`` [N·m] (the full command:
        with g(θ) unless the robot adds it), its sub-task ``tau_add`` and compensation ``tau_comp`` [N·m], the
        law's error ``dX`` [m, rad], the target's rate ``xd_dot`` [m/s, rad/s] (None: at rest), the gains Ke, Be
        (task) and Bj (None: no sub-task), and the θ̈ the law predicts ``qdd`` [rad/s²] (the powers are taken at
        the step's mean velocity θ̇ + ½ dt θ̈): ``tau`` itself while the tanks can pay for it, else
        τ_p + α_s τ_shape + α_a τ_sub clipped to ``limits`` [N·m] (the module's parts, in one call of the compiled
        ``_kernel.tank_step`` or of :func:`step_numpy`)."""
        robot = self.robot
        q = np.asarray(q, dtype=float)
        if self.gravity_by_robot:
            g, U = self._zero_v, 0.0
        else:
            g, U = robot.gravity_at_last(q)
        first = self._q_last is None
        if first:
            dq = self._zero_v
        else:  # θ − θ_last (continuous joints: wrapped)
            dq = robot.difference(self._q_last, q) if robot.has_continuous else q - self._q_last
        dU = 0.0 if first else U - self._U_last
        self._q_last, self._U_last = q.copy(), U
        if self.Kp is None:
            self.Kp = np.array(Ke, dtype=float)
            self._Ke_taken = Ke
        st = self._st
        self._par[PAR_DT] = dt
        c = np.ascontiguousarray  # (the compiled step is built for C arrays: a view would make it compile again)
        new_ke = Ke is not self._Ke_taken  # a new Ke (a live change, a ramp's blend), or one not yet paid in full
        out = self._out
        acting = self._step(dq, c(tau_prev), dU, c(dX), c(Ke), self.Kp, st, self._par, new_ke, c(v),
                            self._zero_v if qdd is None else c(qdd), c(tau), c(tau_add), robot.data.nle, c(tau_comp),
                            g, c(robot.task_jacobian()), c(Be), self._zero_m if Bj is None else c(Bj),
                            self._zero_l if xd_dot is None else c(xd_dot), self._rate, limits, c(robot.data.M.T),
                            self._V, out, self._sub)
        if new_ke and st[ST_SHARE] >= 1.0:
            self._Ke_taken = Ke
        return out.copy() if acting else tau


def damper_share_numpy(M: np.ndarray, J: np.ndarray, Be: np.ndarray, Bj: np.ndarray, h: float) -> float:
    """κ ≤ 1 such that the passive part's dampers D = κ (JᵀBeJ + Bj), held over a step of h [s], still only take
    energy out: h λ_max(M⁻¹D) ≤ 1 (a sampled damper injects energy beyond 2: a light joint, a stiff damper). M
    [kg·m²] by its upper triangle (Pinocchio's); ``_kernel.tank_damper_share`` is the same, compiled (it also
    takes the eigenvectors its Jacobi starts from)."""
    M = np.triu(M) + np.triu(M, 1).T
    lam = float(np.max(np.real(np.linalg.eigvals(np.linalg.solve(M, J.T @ Be @ J + Bj)))))
    return 1.0 if lam * h <= 1.0 else 1.0 / (lam * h)


def step_numpy(dq, tau_prev, dU, dX, Ke, Kp, st, par, new_ke, v, qdd, tau, tau_add, nle, tau_comp, g, J, Be, Bj,
               xd_dot, rate, limits, Mt, V0, out, sub) -> bool:
    """One cycle of the tank (numpy; ``_kernel.tank_step`` is the same, compiled): the books
    (:func:`books_numpy`, the last command ``tau_prev`` over ``dq`` with the sub-task's last share ``sub``), the
    split (:func:`split_numpy`, from the last cycle's scales) and, when it scales, the damper share
    (:func:`damper_share_numpy`, M given as ``Mt`` = Mᵀ, its lower triangle valid; ``V0``, the compiled Jacobi's
    warm start, is not used here) and the split again at it;
    the command into ``out``, the sub-task's new share into ``sub``, the scales and counts into ``st`` (in
    place). Returns whether it scaled."""
    st[ST_PREV_S], st[ST_PREV_A] = st[ST_ALPHA_S], st[ST_ALPHA_A]
    books_numpy(dq, tau_prev, sub, dU, dX, Ke, Kp, st, par, new_ke)
    h = max(par[PAR_DT], 1e-6)
    s_in = np.array([1.0, h, st[ST_ENERGY], st[ST_SUBTASK], par[PAR_FLOOR], st[ST_PREV_S], st[ST_PREV_A],
                     h / par[PAR_RESTORE], par[PAR_REFILL], par[PAR_REFILL_SUB]])
    args = (v, qdd, tau, tau_add, nle, tau_comp, g, J, Kp, dX, Be, Bj, xd_dot, rate, limits, s_in)
    o, sb, so = split_numpy(*args)
    if so[2] != 0.0:
        kappa = damper_share_numpy(Mt.T, J, Be, Bj, h)
        if kappa < 1.0:
            s_in[0] = kappa
            o, sb, so = split_numpy(*args)
    acting = bool(so[2] != 0.0)
    out[:], sub[:] = o, sb
    st[ST_ALPHA_S], st[ST_ALPHA_A], st[ST_ACTING] = so[0], so[1], float(acting)
    st[ST_OVERDRAWN] = max(st[ST_OVERDRAWN], par[PAR_FLOOR] - min(st[ST_ENERGY], st[ST_SUBTASK]))
    if acting:
        st[ST_CYCLES_SCALED] += 1.0
        st[ST_MIN_ALPHA] = min(st[ST_MIN_ALPHA], so[0], so[1])
    return acting


def books_numpy(dq, tau_prev, sub_last, dU, dX, Ke, Kp, st, par, new_ke) -> None:
    """One cycle's books (numpy; ``_kernel.tank_books`` is the same, compiled), ``st`` and ``Kp`` in place: the
    last command's work over ``dq`` [rad] beyond the gravity potential's change ``dU`` [J], the sub-task's share
    (``sub_last``·dq) from its tank; the fill; the spring's V at ``dX``; K_p towards ``Ke`` when ``new_ke``."""
    floor, ceiling, sub_ceiling, fill_power, dt = par[:5]
    V = 0.5 * float(dX @ Kp @ dX)
    if st[ST_STARTED]:
        work = float(tau_prev @ dq) - dU
        sub = float(sub_last @ dq)
        fill = fill_power * max(dt, 0.0)
        st[ST_SUBTASK] += fill - sub
        st[ST_ENERGY] += fill - (work - sub) - (V - st[ST_SPRING])
    share = 1.0
    if new_ke:
        dV = 0.5 * float(dX @ (Ke - Kp) @ dX)  # [J] what taking Ke now costs
        e = st[ST_ENERGY]
        share = 1.0 if dV <= 0.0 or e - dV >= floor else max(e - floor, 0.0) / dV
        if share >= 1.0:
            Kp[:] = Ke
        else:
            Kp += share * (Ke - Kp)
        st[ST_ENERGY] -= share * dV
        V = 0.5 * float(dX @ Kp @ dX)
    st[ST_SPRING] = V
    st[ST_SHARE] = share
    for i, top in ((ST_ENERGY, ceiling), (ST_SUBTASK, sub_ceiling)):
        if st[i] > top:
            st[ST_DROPPED] += st[i] - top
            st[i] = top
    st[ST_STARTED] = 1.0


def split_numpy(v, qdd, tau, tau_add, nle, tau_comp, g, J, Kp, dX, Be, Bj, xd_dot, rate, limits, s_in):
    """One cycle's split and scales (numpy; ``_kernel.tank_split`` is the same, compiled).

    θ̇ [rad/s], the θ̈ the law predicts [rad/s²] (zero: none), the law's τ, τ_add, τ_comp and h [N·m], g(θ)
    [N·m] (zero when the robot adds it), J, K_p, dX, Be, Bj (zero: none), Ẋ_d (zero: none), the rate limit
    [N·m/s] (inf: none), the effort limits [N·m]; ``s_in`` = [κ, h, T, T_a, T_min, α_s and α_a of the last
    cycle, the restore step, the two refill levels]. Returns (the command [N·m], the sub-task's share of it
    less its damper [N·m] (what its tank pays for), [α_s, α_a, acting])."""
    kappa, h, energy, sub_energy, floor, prev_s, prev_a, step, refill, refill_sub = s_in
    base = tau_add - (nle - tau_comp)  # τ_sub without its damper: the sub-task with the share of h left to it
    vm = v + (0.5 * h) * qdd  # [rad/s] the velocity the next step will have on average
    xdot = J @ v  # [m/s, rad/s] the hand's velocity
    damp = kappa * (Bj @ v)  # the sub-task's damping stays, as a plain joint damper in the passive part
    tau_p = g - J.T @ (Kp @ dX + kappa * (Be @ xdot)) - damp
    gain = kappa * float(xdot @ Be @ xdot) + float(dX @ Kp @ xd_dot)  # [W] the dampers' take, the target's
    earned = h * float(v @ damp)  # [J] the joint damper's take this step: the sub-task's
    tau_sub = base + damp
    tau_shape = tau - tau_p - tau_sub
    room_s = energy - floor + h * gain
    room_a = sub_energy - floor + earned
    p_s = float(vm @ tau_shape)  # [W] what the shaping would put in at full scale
    a_a = 0.0 if sub_energy < floor else _largest(float(vm @ tau_sub), _ramp(tau_sub, rate), h, room_a)
    a_s = 0.0 if energy < floor else _largest(p_s, _ramp(tau_shape, rate), h, room_s)
    # a scale comes back no faster than the restore step, and only from a tank refilled to half its start
    # (the shaping also from a tank that could pay it at full scale for a whole restore time: an arm come to rest;
    # the sub-task, refilled by its own damper, waits for its tank)
    a_a = min(a_a, prev_a + (step if sub_energy >= refill_sub else 0.0))
    a_s = min(a_s, prev_s + (step if energy >= refill or p_s * h <= room_s * step else 0.0))
    if a_a >= 1.0 and a_s >= 1.0:
        return tau, tau_sub - damp, np.array([1.0, 1.0, 0.0])
    sub = a_a * tau_sub
    pre = tau_p + a_s * tau_shape + sub
    out = np.clip(pre, -limits, limits)
    # the effort limits may have cut the command elsewhere than the scales did: what is sent beyond τ_p is
    # checked against each tank once more and shrunk towards τ_p until both can pay for it (the rest is the
    # scaled shaping plus the cut, exactly zero where nothing was cut: no rounding noise to pay for)
    rest = a_s * tau_shape + (out - pre)
    beta = min(_largest(float(vm @ rest), _ramp(rest, rate), h, room_s),
               _largest(float(vm @ sub), _ramp(sub, rate), h, room_a))
    if beta < 1.0:
        sub, rest = beta * sub, beta * rest
        out = np.clip(tau_p + rest + sub, -limits, limits)
        a_a, a_s = beta * a_a, beta * a_s
    return out, sub - damp, np.array([a_s, a_a, 1.0])


def compile_split(nv: int, dim: int) -> None:
    """The compiled tank step (books, split, damper share) called once on zeros, idle and scaling (numba
    compiles it, or loads it from its cache, now: not in a loop's first cycle)."""
    if not _kernel.AVAILABLE:
        return
    zm, zl, zll, zml, zmm = np.zeros(nv), np.zeros(dim), np.zeros((dim, dim)), np.zeros((dim, nv)), np.zeros((nv, nv))
    for energy in (1.0, 0.0):  # a tank that pays, one below its floor (the scaling path, the damper share)
        st = np.zeros(N_ST)
        st[[ST_ENERGY, ST_SUBTASK, ST_ALPHA_S, ST_ALPHA_A, ST_MIN_ALPHA]] = energy, energy, 1.0, 1.0, 1.0
        par = np.array([0.05, 20.0, 10.0, 0.0, 1e-3, 0.1, 0.5, 0.5])
        _kernel.tank_step(zm, zm, 0.0, zl, zll, zll.copy(), st, par, energy > 0.0, zm, zm, np.ones(nv), zm, zm, zm,
                          zm, zml, zll, zmm, zl, np.full(nv, np.inf), np.full(nv, np.inf), np.eye(nv), np.eye(nv),
                          np.zeros(nv), np.zeros(nv))


def _ramp(tau: np.ndarray, rate: np.ndarray) -> float:
    """[s] how long the rate limit takes to bring ``tau`` [N·m] to zero (0: none, rate inf)."""
    return float(np.max(np.abs(tau) / rate))


def _cost(alpha: float, power: float, ramp: float, dt: float) -> float:
    """[J] what a part putting in ``power`` [W] at scale ``alpha`` spends this cycle and, if cut from then on at
    the rate limit (``ramp`` [s] from full to zero), while it ramps down: α P dt + ½ α² P ramp (P > 0; a part
    that takes energy out earns α P dt)."""
    if power <= 0.0:
        return alpha * power * dt
    return alpha * power * dt + 0.5 * alpha * alpha * power * ramp


def _largest(power: float, ramp: float, dt: float, room: float) -> float:
    """The largest α in [0, 1] whose :func:`_cost` fits in ``room`` [J]."""
    if power <= 0.0 or _cost(1.0, power, ramp, dt) <= room:
        return 1.0
    if room <= 0.0:
        return 0.0
    a, b = 0.5 * power * ramp, power * dt
    if a <= 0.0:
        return min(room / b, 1.0)
    return min((-b + math.sqrt(b * b + 4.0 * a * room)) / (2.0 * a), 1.0)
