"""Offline closed loop: the law and the simulator step, no ROS, returning time series.

Cycle k at t_k = k·dt: the controller reads (θ_k, θ̇_k) and F(t_k) (an ideal force sensor),
computes τ_k; the plant integrates [t_k, t_{k+1}) with τ_k and F(t_k) held. The ROS nodes in
lockstep run exactly this sequence over DDS.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from hic_controller.law import HicLaw, Reference
from hic_controller.model import RobotModel, Task

from .dynamics import SimState, step

__all__ = ["ClosedLoopResult", "task_wrench", "run_closed_loop", "target_step_response"]


def task_wrench(robot: RobotModel, wrench: np.ndarray) -> np.ndarray:
    """The task-space part of a world wrench [f; n]: planar [fx, fy], position f, pose [f; n]."""
    if robot.task is Task.PLANAR:
        return wrench[:2]
    if robot.task is Task.POSITION:
        return wrench[:3]
    return wrench[:6]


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


def run_closed_loop(law: HicLaw, plant: RobotModel, q0: np.ndarray, duration: float, dt: float,
                    disturbance: Callable[[float], np.ndarray], ref: Reference | None = None,
                    method: str = "rk4", substeps: int = 1) -> ClosedLoopResult:
    """Simulate ``duration`` [s] at control period ``dt`` [s]; stop early on a runaway.

    ``plant`` must be its own :class:`RobotModel` (its Pinocchio data is used by the step).
    A runaway is reported (``runaway``, ``runaway_time``, ``runaway_reason``), never NaN.
    """
    robot = law.robot
    if plant is robot or plant.data is robot.data:
        raise ValueError("plant and controller need separate RobotModel instances")
    q0 = np.asarray(q0, dtype=float)
    ref = ref or Reference.hold(robot, q0)
    n = int(round(duration / dt)) + 1
    rows: dict[str, list] = {k: [] for k in ("t", "q", "v", "tau", "tau_add", "x", "dX", "wrench", "leak", "singular")}
    state = SimState(0.0, q0.copy(), np.zeros_like(q0))
    result = ClosedLoopResult(*(np.empty(0) for _ in range(10)))
    for k in range(n):
        t = k * dt
        wrench = np.asarray(disturbance(t), dtype=float)
        r = law.compute(state.q, state.v, task_wrench(robot, wrench), ref)
        if r.runaway:
            result.runaway, result.runaway_time, result.runaway_reason = True, t, r.runaway_reason
            break
        rows["t"].append(t)
        rows["q"].append(state.q)
        rows["v"].append(state.v)
        rows["tau"].append(r.tau)
        rows["tau_add"].append(r.tau_add)
        rows["x"].append(plant.frame_pose(state.q)[0])
        rows["dX"].append(r.dX)
        rows["wrench"].append(wrench)
        rows["leak"].append(r.nullspace_leak)
        rows["singular"].append(r.singular)
        if k == n - 1:
            break
        nxt = step(plant, state, r.tau, wrench, dt, method=method, substeps=substeps)
        if not (np.isfinite(nxt.q).all() and np.isfinite(nxt.v).all()):
            result.runaway, result.runaway_time = True, nxt.t
            result.runaway_reason = "simulation state became non-finite"
            break
        state = nxt
    for key, values in rows.items():
        setattr(result, key, np.array(values))
    return result


def target_step_response(t: np.ndarray, t0: float, force: np.ndarray, Me: float, Be: float,
                         Ke: float) -> np.ndarray:
    """Exact response of Me ẍ + Be ẋ + Ke x = F·1(t − t0) from rest, per axis [m].

    Handles under-, critically and over-damped axes (scalar Me, Be, Ke per call).
    """
    s = np.clip(np.asarray(t, dtype=float) - t0, 0.0, None)
    wn = np.sqrt(Ke / Me)
    zeta = Be / (2.0 * np.sqrt(Ke * Me))
    if abs(zeta - 1.0) < 1e-9:
        shape = 1.0 - np.exp(-wn * s) * (1.0 + wn * s)
    elif zeta < 1.0:
        wd = wn * np.sqrt(1.0 - zeta**2)
        shape = 1.0 - np.exp(-zeta * wn * s) * (np.cos(wd * s) + zeta * wn / wd * np.sin(wd * s))
    else:
        r1 = -wn * (zeta - np.sqrt(zeta**2 - 1.0))
        r2 = -wn * (zeta + np.sqrt(zeta**2 - 1.0))
        shape = 1.0 + (r2 * np.exp(r1 * s) - r1 * np.exp(r2 * s)) / (r1 - r2)
    return np.outer(shape, np.asarray(force, dtype=float) / Ke)
