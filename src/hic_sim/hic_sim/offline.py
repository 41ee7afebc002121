"""Offline closed loop: the law and the simulator step, no ROS, returning time series.

Cycle k at t_k = k·dt: the controller reads (θ_k, θ̇_k) and F(t_k) (an ideal force sensor),
computes τ_k; the plant integrates [t_k, t_{k+1}) with τ_k and F(t_k) held. The ROS nodes in
lockstep run exactly this sequence over DDS.

This module is hic_sim's one dependency on hic_controller (the law it closes the loop with);
the simulator and disturbance nodes depend on hic_common only.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hic_common.model import RobotModel
from hic_controller.controller import HicController
from hic_controller.law import HicLaw, Reference

from .dynamics import SimState, step

__all__ = ["ClosedLoopResult", "run_closed_loop"]


@dataclass
class ClosedLoopResult:
    """Time series of one run, sampled at every control cycle (row k: t_k, before step k)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    tau_add: np.ndarray
    x: np.ndarray  # end-effector position [m] (3 columns)
    dX: np.ndarray
    wrench: np.ndarray
    leak: np.ndarray
    singular: np.ndarray
    runaway: bool = False
    runaway_time: float | None = None
    runaway_reason: str = ""
    extra: dict = field(default_factory=dict)


def run_closed_loop(law: HicLaw | HicController, plant: RobotModel, q0: np.ndarray, duration: float, dt: float,
                    disturbance: Callable[..., np.ndarray], ref: Reference | None = None,
                    method: str = "rk4", substeps: int = 1,
                    on_cycle: Callable[[float, HicController], None] | None = None,
                    v0: np.ndarray | None = None) -> ClosedLoopResult:
    """Simulate ``duration`` [s] at control period ``dt`` [s]; stop early on a runaway.

    ``law``: the bare law, or a :class:`HicController` (the law with its protections, as the
    node runs it: rate limit, target limiters, gain ramps, joint limits, F/T conditioning).
    ``disturbance(t)`` [N, N·m], or ``disturbance(t, q, v)`` for an environment that depends on
    the state (a wall); ``on_cycle(t, controller)`` before each cycle (a live target, a gain change).
    ``plant`` must be its own :class:`RobotModel` (its Pinocchio data is used by the step). ``v0``:
    θ̇(0) [rad/s] (default at rest; the controller still holds the pose and posture at θ(0)).
    A runaway is reported (``runaway``, ``runaway_time``, ``runaway_reason``), never NaN.
    """
    ctrl = law if isinstance(law, HicController) else HicController(law.robot, law)
    robot = ctrl.robot
    if plant is robot or plant.data is robot.data:
        raise ValueError("plant and controller need separate RobotModel instances")
    q0 = np.asarray(q0, dtype=float)
    if not ctrl.started:
        ctrl.start(q0, ref=ref)
    stateful = len(inspect.signature(disturbance).parameters) >= 3
    n = int(round(duration / dt)) + 1
    rows: dict[str, list] = {k: [] for k in ("t", "q", "v", "tau", "tau_add", "x", "dX", "wrench", "leak", "singular")}
    state = SimState(0.0, q0.copy(), np.zeros_like(q0) if v0 is None else np.array(v0, dtype=float))
    result = ClosedLoopResult(*(np.empty(0) for _ in range(10)))
    for k in range(n):
        t = k * dt
        wrench = np.asarray(disturbance(t, state.q, state.v) if stateful else disturbance(t), dtype=float)
        if on_cycle is not None:
            on_cycle(t, ctrl)
        c, tau = ctrl.step(t, state.q, state.v, wrench)
        r = c.result
        if r.runaway:
            result.runaway, result.runaway_time, result.runaway_reason = True, t, r.runaway_reason
            break
        rows["t"].append(t)
        rows["q"].append(state.q)
        rows["v"].append(state.v)
        rows["tau"].append(tau)
        rows["tau_add"].append(r.tau_add)
        rows["x"].append(plant.frame_pose(state.q)[0])
        rows["dX"].append(r.dX)
        rows["wrench"].append(wrench)
        rows["leak"].append(r.nullspace_leak)
        rows["singular"].append(r.singular)
        if k == n - 1:
            break
        nxt = step(plant, state, tau, wrench, dt, method=method, substeps=substeps)
        if not math.isfinite(nxt.q.sum() + nxt.v.sum()):  # (NaN or inf in any element)
            result.runaway, result.runaway_time = True, nxt.t
            result.runaway_reason = "simulation state became non-finite"
            break
        state = nxt
    for key, values in rows.items():
        setattr(result, key, np.array(values))
    return result
