"""Is this configuration stable? The closed loop analysed three ways, from the config as given.

1. **Well-posedness** along the run: the conditioning of the linear system the exact θ̈ loop
   solves, I + Γ Mj M⁻¹ (HIC, accel_source model), of Λ, and the distance to a singularity
   (the smallest singular value of J).
2. **Local stability** of the *sampled* closed loop at the starting equilibrium (θ(0), θ̇ = 0, F(0)):
   the law's torque held over dt (zero-order hold) and the simulator's integrator, linearised:
   x_{k+1} ≈ Φ x_k, x = [θ, θ̇]. Φ is built from Pinocchio's analytic ABA derivatives through the
   integrator's stages (chain rule) and the law's torque Jacobian K = ∂τ/∂x (central
   differences): Φ = Φ_x + Φ_u K. Its spectral radius ρ < 1: a small push decays as ρ^k; ρ > 1: it
   grows. Modes come as joint-space shapes with their rate ln|μ|/dt [1/s].
3. **The nonlinear verdict**: the configured scenario run offline (``hic_sim.offline``: what the
   nodes do, step for step) for the duration: a runaway (the law's guard or a non-finite state),
   or the end-effector leaving the target impedance's own response (exact for the disturbance
   F(t), :func:`hic_controller.target.target_response`) by more than ``tolerance`` (a saturated,
   thrashing arm can stay bounded and still not be what was asked for); else stable, with the
   settling time and max |dX − target|.

The two verdicts answer different questions and can differ: ρ is about the start, with the force
of t = 0 (the paper's three bad postures are locally stable at rest: the 15 N step carries them into
a region where the law's frozen closed loop grows), the nonlinear run about the whole scenario.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from hic_common.model import RobotModel
from hic_controller.law import HicLaw, Mode, Reference, projector
from hic_controller.parameters import GAIN_PARAMS
from hic_controller.points import point_forces_from_wrenches
from hic_controller.target import target_response
from hic_sim.offline import ClosedLoopResult, point_inputs
from hic_tools.analysis.scenario import Scenario

__all__ = ["Verdict", "LoopMode", "Local", "Nonlinear", "analyse", "modes", "torque_jacobian", "nonlinear",
           "one_step_map", "fd_one_step_map", "local", "law_conditioning",
           "largest_stable_scale", "w_choices", "matrix_power"]

EPS = 1e-6  # central-difference step of the law's torque Jacobian [rad, rad/s]


# ---------------------------------------------------------------------- the sampled one-step map
def _accel_derivatives(plant: RobotModel, q: np.ndarray, v: np.ndarray, u: np.ndarray,
                       wrenches: list[tuple[int, np.ndarray]]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """θ̈ = ABA(θ, θ̇, u + Σ J_fᵀF_f) and ∂θ̈/∂θ, ∂θ̈/∂θ̇, ∂θ̈/∂u = M⁻¹ (Pinocchio's analytic derivatives; each
    wrench's J_f(θ)ᵀF_f, (frame id, world [f; n]), by central differences of J_f)."""
    model, data = plant.model, plant.data
    c = plant.configuration(q)
    tau = u.copy()
    dext = np.zeros((plant.nv, plant.nv))
    for fid, wrench in wrenches:
        if wrench is None or not np.any(wrench):
            continue
        J6 = pin.computeFrameJacobian(model, data, c, fid, pin.LOCAL_WORLD_ALIGNED)
        tau = tau + J6.T @ wrench
        for i in range(plant.nv):
            d = np.zeros(plant.nv)
            d[i] = EPS
            Jp = pin.computeFrameJacobian(model, data, plant.configuration(q + d), fid, pin.LOCAL_WORLD_ALIGNED)
            Jm = pin.computeFrameJacobian(model, data, plant.configuration(q - d), fid, pin.LOCAL_WORLD_ALIGNED)
            dext[:, i] += (Jp.T @ wrench - Jm.T @ wrench) / (2 * EPS)
    pin.computeABADerivatives(model, data, c, v, tau)
    Minv = np.triu(data.Minv) + np.triu(data.Minv, 1).T
    a = pin.aba(model, data, c, v, tau).copy()
    return a, data.ddq_dq.copy() + Minv @ dext, data.ddq_dv.copy(), Minv


def _plant_step_jacobians(plant: RobotModel, q: np.ndarray, v: np.ndarray, u: np.ndarray, wrench: np.ndarray | None,
                          dt: float, method: str, substeps: int,
                          at: list[tuple[int, np.ndarray]] = ()) -> tuple[np.ndarray, np.ndarray]:
    """(∂x'/∂x, ∂x'/∂u) of one simulator step with u and F held (``hic_sim.dynamics.step``'s maths); ``at``: the
    wrenches acting elsewhere, (frame id, world [f; n]), held too."""
    n = plant.nv
    wrenches = [(plant.frame_id, wrench), *at]
    h = dt / substeps
    Px, Pu = np.eye(2 * n), np.zeros((2 * n, n))  # d(state)/d(x0), d(state)/du, composed over substeps
    for _ in range(substeps):
        if method == "euler":
            a, aq, av, Mi = _accel_derivatives(plant, q, v, u, wrenches)
            # v' = v + h a(q, v); q' = q + h v'
            Sv_x = np.hstack([h * aq, np.eye(n) + h * av])
            Sq_x = np.hstack([np.eye(n), np.zeros((n, n))]) + h * Sv_x
            S_x = np.vstack([Sq_x, Sv_x])
            S_u = np.vstack([h * h * Mi, h * Mi])
            v = v + h * a
            q = q + h * v
        else:
            stages, G = [], []
            z = np.concatenate([q, v])
            k_prev = None
            for frac in (0.0, 0.5, 0.5, 1.0):  # the classical RK4 stages at z + frac·h·k_{i−1}
                zs = z if k_prev is None else z + frac * h * k_prev
                a, aq, av, Mi = _accel_derivatives(plant, zs[:n], zs[n:], u, wrenches)
                k_prev = np.concatenate([zs[n:], a])
                stages.append(k_prev)
                G.append((frac, np.block([[np.zeros((n, n)), np.eye(n)], [aq, av]]),
                          np.vstack([np.zeros((n, n)), Mi])))
            # dk_i = Gx_i (dz + frac_i h dk_{i-1}) + Gu_i du
            dk_x, dk_u = [], []
            for i, (frac, Gx, Gu) in enumerate(G):
                if i == 0:
                    dx_x, dx_u = np.eye(2 * n), np.zeros((2 * n, n))
                else:
                    dx_x, dx_u = np.eye(2 * n) + frac * h * dk_x[-1], frac * h * dk_u[-1]
                dk_x.append(Gx @ dx_x)
                dk_u.append(Gx @ dx_u + Gu)
            S_x = np.eye(2 * n) + (h / 6) * (dk_x[0] + 2 * dk_x[1] + 2 * dk_x[2] + dk_x[3])
            S_u = (h / 6) * (dk_u[0] + 2 * dk_u[1] + 2 * dk_u[2] + dk_u[3])
            z = z + (h / 6) * (stages[0] + 2 * stages[1] + 2 * stages[2] + stages[3])
            q, v = z[:n], z[n:]
        Px, Pu = S_x @ Px, S_x @ Pu + S_u
    return Px, Pu


def torque_jacobian(law: HicLaw, q: np.ndarray, v: np.ndarray, f_task: np.ndarray, ref: Reference,
                    inputs: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
    """K = ∂τ/∂x [n × 2n] of the law at (θ, θ̇), F, the reference and the points' ``inputs`` (the law's
    point_forces or tau_ext) held: central differences."""
    n = q.size
    inputs = inputs or {}
    K = np.zeros((n, 2 * n))
    for i in range(2 * n):
        d = np.zeros(2 * n)
        d[i] = EPS
        tp = law.compute(q + d[:n], v + d[n:], f_task, ref, **inputs).tau
        tm = law.compute(q - d[:n], v - d[n:], f_task, ref, **inputs).tau
        K[:, i] = (tp - tm) / (2 * EPS)
    return K


class _Start(NamedTuple):
    """What both one-step maps linearise (see :func:`_at`)."""

    law: HicLaw
    plant: RobotModel
    q: np.ndarray
    v: np.ndarray
    ref: Reference
    w: np.ndarray  # the hand's F(t) [N, N·m] world
    f_task: np.ndarray  # its task rows
    at: list[tuple[int, np.ndarray]]  # the pushes elsewhere (plant frame id, world wrench)
    inputs: dict[str, np.ndarray]  # the law's point inputs as its sensors read them at θ (point_forces | tau_ext)


def _at(scn: Scenario, q: np.ndarray | None, v: np.ndarray | None, t: float) -> _Start:
    """What both one-step maps linearise: the bare law (the stateful protections, rate limit and limiters,
    are not in it), a plant, (θ, θ̇) (default θ(0), at rest), the reference holding θ(0) (its impedance points'
    poses too), F(t) and its task part, the pushes elsewhere at t and what the points' sensors read of them."""
    law = scn.controller().law
    plant = scn.plant()
    q = scn.q0.copy() if q is None else np.asarray(q, dtype=float)
    v = np.zeros_like(q) if v is None else np.asarray(v, dtype=float)
    w = scn.wrench(t)
    at = [(plant.model.getFrameId(name), np.asarray(f, dtype=float)) for name, f in scn.frame_wrenches(t)]
    inputs: dict[str, np.ndarray] = {}
    if law.points or at:
        frames = law.point_frame_names
        sensed = point_inputs(plant, q, w, at, frames, scn.point_source)
        if "point_wrenches" in sensed:
            inputs["point_forces"] = point_forces_from_wrenches(law.robot, law.points, sensed["point_wrenches"])
        elif "tau_ext" in sensed:
            inputs["tau_ext"] = sensed["tau_ext"]
    return _Start(law, plant, q, v, Reference.hold(law.robot, scn.q0, law.points), w, law.robot.task_wrench(w), at,
                  inputs)


def one_step_map(scn: Scenario, q: np.ndarray | None = None, v: np.ndarray | None = None,
                 t: float = 0.0) -> np.ndarray:
    """Φ = ∂x_{k+1}/∂x_k of the sampled closed loop at (θ, θ̇) (default θ(0), at rest) with F(t) (and the pushes
    elsewhere) held and the reference holding θ(0): the law's own torque held over dt through the configured
    integrator."""
    s = _at(scn, q, v, t)
    K = torque_jacobian(s.law, s.q, s.v, s.f_task, s.ref, s.inputs)
    u = s.law.compute(s.q, s.v, s.f_task, s.ref, **s.inputs).tau
    Px, Pu = _plant_step_jacobians(s.plant, s.q, s.v, u, s.w, scn.dt, scn.sim.integrator, scn.sim.substeps, s.at)
    return Px + Pu @ K


def fd_one_step_map(scn: Scenario, q: np.ndarray | None = None, v: np.ndarray | None = None, t: float = 0.0,
                    eps: float = 1e-6) -> np.ndarray:
    """The same map by central differences of the whole offline step (law, then ``hic_sim.dynamics.step``):
    the independent check of :func:`one_step_map`."""
    from hic_sim.dynamics import SimState, step

    s = _at(scn, q, v, t)
    n = s.q.size

    def f(x: np.ndarray) -> np.ndarray:
        tau = s.law.compute(x[:n], x[n:], s.f_task, s.ref, **s.inputs).tau
        nxt = step(s.plant, SimState(0.0, x[:n], x[n:]), tau, s.w, scn.dt, method=scn.sim.integrator,
                   substeps=scn.sim.substeps, wrenches=s.at)
        return np.concatenate([nxt.q, nxt.v])

    x0 = np.concatenate([s.q, s.v])
    Phi = np.zeros((2 * n, 2 * n))
    for i in range(2 * n):
        d = np.zeros(2 * n)
        d[i] = eps
        Phi[:, i] = (f(x0 + d) - f(x0 - d)) / (2 * eps)
    return Phi


@dataclasses.dataclass(frozen=True)
class LoopMode:
    """A mode of Φ: |μ|, its rate ln|μ|/dt [1/s] (> 0 grows), frequency [rad/s], shape over the joints."""

    magnitude: float
    rate: float
    frequency: float
    shape: tuple[float, ...]


def modes(Phi: np.ndarray, dt: float) -> list[LoopMode]:
    """Φ's eigen-modes, the largest |μ| first (joint shapes: the θ part, unit norm, largest entry > 0)."""
    mu, vec = np.linalg.eig(Phi)
    n = Phi.shape[0] // 2
    out = []
    for k in np.argsort(-np.abs(mu)):
        s = vec[:n, k]
        s = np.real(s * np.exp(-1j * np.angle(s[np.argmax(np.abs(s))]))) if np.any(s) else np.zeros(n)
        nrm = float(np.linalg.norm(s))
        m = float(abs(mu[k]))
        out.append(LoopMode(m, math.log(m) / dt if m > 0 else -math.inf, abs(float(np.angle(mu[k]))) / dt,
                         tuple(float(x) for x in (s / nrm if nrm > 0 else s))))
    return out


@dataclasses.dataclass
class Local:
    spectral_radius: float
    locally_stable: bool  # ρ < 1 − tol
    marginal: bool  # ρ within tol of 1: a mode that neither grows nor decays (an uncontrolled null space)
    slowest: LoopMode
    unstable: list[LoopMode]


MARGINAL = 1e-7  # |ρ − 1| below this: marginal (finite differences resolve ~1e-9)


def local(scn: Scenario) -> Local:
    """Spectral radius and modes of the sampled loop at the start (see the module)."""
    m = modes(one_step_map(scn), scn.dt)
    rho = m[0].magnitude
    return Local(rho, rho < 1.0 - MARGINAL, abs(rho - 1.0) <= MARGINAL, m[0],
                 [x for x in m if x.magnitude > 1.0 + MARGINAL])


# ---------------------------------------------------------------------- well-posedness
def law_conditioning(law: HicLaw, robot: RobotModel, q: np.ndarray) -> tuple[float, float, float]:
    """(cond(I + Γ Mj M⁻¹), cond(Λ), σ_min(J)) at θ: the θ̈ loop's system (1 when the law solves none: impedance
    mode, or accel_source not model), the task inertia, the distance to a singularity."""
    kin = robot.compute(q, np.zeros(robot.nv))
    J, Minv = kin.J, kin.Minv
    sv = np.linalg.svd(J, compute_uv=False)
    B = J @ Minv
    lam_inv = B @ J.T
    w = np.linalg.eigvalsh(lam_inv)
    cond_lam = float(w[-1] / w[0]) if w[0] > 0 else math.inf
    loop = 1.0
    if law.options.mode is Mode.HIC and law.options.accel_source.value == "model":
        Jbar = B.T @ np.linalg.pinv(lam_inv)  # M⁻¹ Jᵀ Λ
        Gamma = projector(Jbar, law.projection_weights(kin.M, Minv))
        loop = float(np.linalg.cond(np.eye(robot.nv) + Gamma @ law.gains.Mj @ Minv))
    return loop, cond_lam, float(sv[-1])


# ---------------------------------------------------------------------- the nonlinear verdict
@dataclasses.dataclass
class Nonlinear:
    stable: bool
    runaway_time: float | None
    runaway_reason: str
    max_tracking_error: float  # max |dX − target response| [m, rad]
    settling_time: float | None  # [s] after which dX stays within the band of the target's final value
    max_law_condition: float
    max_lambda_condition: float
    min_singular_value: float
    guard_acted_at: float | None
    guard_stage_max: float
    result: ClosedLoopResult
    # each impedance point's max |dx_p − its own target's response to the F_p it sensed| [m, rad], and the
    # directions the null space left it (min over the run): informative, not part of the verdict (a point gets
    # only what the end-effector and the points above it leave)
    point_errors: dict[str, float] = dataclasses.field(default_factory=dict)
    point_ranks: dict[str, int] = dataclasses.field(default_factory=dict)
    tank_acted_at: float | None = None  # [s] passivity tank: the first cycle it scaled the command (None: never)
    tank_min_scale: float = 1.0  # the smallest scale it applied (1: it never acted, or passivity none)


def _target(scn: Scenario, law: HicLaw, r: ClosedLoopResult) -> np.ndarray:
    """The target impedance's exact response to the run's F(t)."""
    g = law.gains
    F = np.array([law.robot.task_wrench(scn.wrench(t)) for t in r.t])
    return target_response(F, scn.dt, g.Me, g.Be, g.Ke)


def nonlinear(scn: Scenario, duration: float | None = None, tolerance: float = 0.01, every: int = 10,
              kick: np.ndarray | None = None) -> Nonlinear:
    """The scenario run offline (see the module); ``every``: the conditioning sampled every so many cycles."""
    ctrl = scn.controller()
    stages: list[tuple[float, float]] = []
    tank: list[tuple[float, float]] = []  # (t, the scale the cycle before t applied) while the tank acts

    def watch(t, c):
        if c.guard is not None:
            stages.append((t, c.guard.stage))
        if c.tank is not None and c.tank.acting:
            tank.append((t - scn.dt, c.tank.alpha))
    r = scn.run(duration, ctrl=ctrl, kick=kick, on_cycle=watch)
    if ctrl.tank is not None and ctrl.tank.acting:  # the last cycle's
        tank.append((float(r.t[-1]) if len(r.t) else 0.0, ctrl.tank.alpha))
    configured = scn.controller().law  # as configured (the guard may have faded the law that ran)
    target = _target(scn, configured, r)
    err = np.abs(r.dX - target).max(axis=1) if r.dX.size else np.zeros(0)
    runaway_time, reason = r.runaway_time, r.runaway_reason
    if not r.runaway and err.size and err.max() > tolerance:
        k = int(np.argmax(err > tolerance))
        runaway_time = float(r.t[k])
        reason = (f"the end-effector left the target impedance's response by more than {tolerance:g} (max "
                  f"{err.max():.3g}" + (", torque saturated" if _saturated(ctrl, r) else "") + ")")
    settle = None
    if r.dX.size and runaway_time is None:
        final = target[-1]
        band = np.maximum(0.02 * np.abs(final), 1e-3)
        out = np.any(np.abs(r.dX - final) > band, axis=1)
        settle = float(r.t[np.nonzero(out)[0][-1] + 1]) if out.any() and out[-1] == 0 else (0.0 if not out.any()
                                                                                             else None)
    conds = [law_conditioning(configured, configured.robot, q) for q in r.q[::every]] or [(1.0, 1.0, math.inf)]
    acted = next((t for t, s in stages if s > 0), None)
    errors, ranks = _point_tracking(scn, configured, r)
    return Nonlinear(runaway_time is None, runaway_time, reason, float(err.max()) if err.size else 0.0, settle,
                     max(c[0] for c in conds), max(c[1] for c in conds), min(c[2] for c in conds), acted,
                     max((s for _t, s in stages), default=0.0), r, errors, ranks,
                     tank[0][0] if tank else None, min((a for _t, a in tank), default=1.0))


def _point_tracking(scn: Scenario, law: HicLaw, r: ClosedLoopResult) -> tuple[dict[str, float], dict[str, int]]:
    """Each point's max distance from the exact response of its own Mp, Bp, Kp to the force it sensed."""
    if not law.points or "point_dX" not in r.extra or not len(r.extra["point_dX"]):
        return {}, {}
    dX, F = r.extra["point_dX"], r.extra["point_force"]
    errors, k = {}, 0
    for p in law.points:
        rows = slice(k, k + p.dim)
        k += p.dim
        errors[p.name] = float(np.abs(dX[:, rows] - target_response(F[:, rows], scn.dt, p.Mp, p.Bp, p.Kp)).max())
    ranks = {}
    if "point_rank" in r.extra and len(r.extra["point_rank"]):
        low = r.extra["point_rank"].min(axis=0)
        for level, rank in zip(law.point_levels, low, strict=False):
            for i in level:
                ranks[law.points[i].name] = int(rank)
    return errors, ranks


def _saturated(ctrl, r: ClosedLoopResult) -> bool:
    lim = ctrl.law.torque_limits
    return bool(np.isfinite(lim).any() and (np.abs(r.tau) >= lim * (1 - 1e-9)).any())


# ---------------------------------------------------------------------- what would be stable
def matrix_power(W: np.ndarray, s: float) -> np.ndarray:
    """W^s of a symmetric positive definite W (s = 0: I; 1: W): the family between no weighting and W."""
    w, V = np.linalg.eigh(W)
    return (V * w**s) @ V.T


def _as_param(M: np.ndarray) -> list[float]:
    return [float(x) for x in (np.diag(M) if np.allclose(M, np.diag(np.diag(M))) else M.ravel())]


SCALED = ("ee_stiffness", "ee_damping", "joint_stiffness", "joint_damping", "nullspace_weights")
POINT_SCALED = ("point_stiffness", "point_damping")  # with impedance points (HIC mode)


def largest_stable_scale(scn: Scenario, name: str, duration: float | None = None, tolerance: float = 0.01,
                         hi: float = 64.0, steps: int = 6,
                         is_stable: Callable[[Scenario], bool] | None = None) -> float:
    """The largest c with the scenario stable (nonlinear, guard off) for the parameter ``name`` scaled by c
    (``nullspace_weights``: W^c, so 0 is no weighting and 1 the given W; searched in [0, 2]). Doubling up
    from 1 (to ``hi``) or halving down (to 1/``hi``), then ``steps`` bisections; 0 when none is stable."""
    law = scn.controller().law
    base = law.gains
    if name in POINT_SCALED:  # the points' diagonals, one point after the other (as the parameter takes them)
        g = "Kp" if name == "point_stiffness" else "Bp"
        mat = np.concatenate([np.diag(getattr(p, g)) for p in law.points])
    else:
        mat = getattr(base, GAIN_PARAMS[name])
    guard_off = scn.with_params(stability_guard=False)

    def at(c: float) -> bool:
        m = matrix_power(mat, c) if name == "nullspace_weights" else mat * c
        s = guard_off.with_params(**{name: _as_param(m) if m.ndim == 2 else [float(x) for x in m]})
        return is_stable(s) if is_stable is not None else nonlinear(s, duration, tolerance, every=10**9).stable

    if name == "nullspace_weights":
        lo, up = (1.0, 2.0) if at(1.0) else (0.0, 1.0)
        if lo == 1.0 and at(2.0):
            return 2.0
        if lo == 0.0 and not at(0.0):
            return 0.0
    elif at(1.0):
        lo = 1.0
        up = 2.0
        while up <= hi and at(up):
            lo, up = up, up * 2
        if up > hi:
            return lo
    else:
        up = 1.0
        lo = 0.5
        while lo >= 1.0 / hi and not at(lo):
            up, lo = lo, lo / 2
        if lo < 1.0 / hi:
            return 0.0
    for _ in range(steps):
        mid = 0.5 * (lo + up) if name == "nullspace_weights" else math.sqrt(lo * up)
        lo, up = (mid, up) if at(mid) else (lo, mid)
    return lo


def w_choices(scn: Scenario) -> dict[str, dict[str, Any]]:
    """A few principled weightings of the sub-task's projection, as controller parameters, by label: ``given``
    (the config's W), ``identity`` (no weighting), inertia-based ones fixed at θ(0): ``inertia_fixed``
    W = M(θ0)^{1/2} (‖Wx‖² = xᵀMx) and ``inverse_inertia_fixed`` W = M(θ0)^{-1/2} (W⁻² = M: Γ is then the
    dynamically consistent projector I − JᵀJ̄ᵀ at θ(0)), and ``inverse_inertia``, that one recomputed at every
    cycle (``nullspace_weights_mode: inverse_inertia``)."""
    robot = scn.robot()
    M = robot.compute(scn.q0, np.zeros(robot.nv)).M
    fixed = {"nullspace_weights_mode": "fixed"}
    return {"given": {**fixed, "nullspace_weights": _as_param(scn.controller().law.gains.W)},
            "identity": {**fixed, "nullspace_weights": [1.0] * robot.nv},
            "inertia_fixed": {**fixed, "nullspace_weights": _as_param(matrix_power(M, 0.5))},
            "inverse_inertia_fixed": {**fixed, "nullspace_weights": _as_param(matrix_power(M, -0.5))},
            "inverse_inertia": {"nullspace_weights_mode": "inverse_inertia"}}


@dataclasses.dataclass
class Verdict:
    """Everything ``hic stability`` reports (``to_json`` is its ``--json`` line)."""

    nonlinear: Nonlinear
    local: Local
    initial_law_condition: tuple[float, float, float]
    scales: dict[str, float]
    w: dict[str, bool]
    mode: str

    def to_json(self) -> dict:
        n, lo = self.nonlinear, self.local
        return {
            "stable": n.stable, "locally_stable": lo.locally_stable, "marginal": lo.marginal,
            "spectral_radius": lo.spectral_radius, "runaway_time": n.runaway_time,
            "runaway_reason": n.runaway_reason or None, "max_law_condition": n.max_law_condition,
            "max_lambda_condition": n.max_lambda_condition, "min_singular_value": n.min_singular_value,
            "max_tracking_error": n.max_tracking_error, "settling_time": n.settling_time,
            "guard_acted_at": n.guard_acted_at, "guard_stage_max": n.guard_stage_max,
            "tank_acted_at": n.tank_acted_at, "tank_min_scale": n.tank_min_scale,
            "point_tracking_error": n.point_errors, "point_rank_min": n.point_ranks,
            "slowest_mode": dataclasses.asdict(lo.slowest),
            "unstable_modes": [dataclasses.asdict(m) for m in lo.unstable],
            "largest_stable_scale": self.scales, "w_choices_stable": self.w, "mode": self.mode,
        }


def analyse(scn: Scenario, duration: float | None = None, tolerance: float = 0.01, scales: bool = True,
            progress: Callable[[str], None] | None = None) -> Verdict:
    """The whole analysis of ``hic stability`` (see the module)."""
    say = progress or (lambda _m: None)
    ctrl = scn.controller()
    say("local stability at the start (the sampled loop's one-step map)")
    lo = local(scn)
    cond0 = law_conditioning(ctrl.law, ctrl.robot, scn.q0)
    say(f"the scenario offline for {scn.duration if duration is None else duration:g} s")
    n = nonlinear(scn, duration, tolerance)
    found: dict[str, float] = {}
    w: dict[str, bool] = {}
    if scales:
        hic = ctrl.law.options.mode is Mode.HIC
        names = [x for x in SCALED if hic or not x.startswith(("joint", "null"))]
        names += list(POINT_SCALED) if hic and ctrl.law.points else []
        for name in names:
            say(f"largest stable scale of {name} (bisection, guard off)")
            found[name] = largest_stable_scale(scn, name, duration, tolerance)
        if ctrl.law.options.mode is Mode.HIC:
            for label, params in w_choices(scn).items():
                say(f"W = {label} (guard off)")
                w[label] = nonlinear(scn.with_params(**params, stability_guard=False), duration,
                                     tolerance, every=10**9).stable
    return Verdict(n, lo, cond0, found, w, ctrl.law.options.mode.value)
