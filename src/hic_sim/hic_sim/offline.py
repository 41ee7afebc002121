"""Offline closed loop: the law and the simulator step, no ROS, returning time series.

Cycle k at t_k = k·dt: the controller reads (θ_k, θ̇_k) and F(t_k) (an ideal force sensor),
computes τ_k; the plant integrates [t_k, t_{k+1}) with τ_k and F(t_k) held. The ROS nodes in
lockstep run exactly this sequence over DDS.

This module is hic_sim's one dependency on hic_controller (the law it closes the loop with);
the simulator and disturbance nodes depend on hic_common only.
"""

from __future__ import annotations

import collections
import inspect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from hic_common.errors import InputError
from hic_common.model import RobotModel
from hic_controller.controller import HicController
from hic_controller.cycle import ControlCycle
from hic_controller.law import HicLaw, Reference

from .dynamics import SimState, step

__all__ = ["ClosedLoopResult", "run_closed_loop", "point_inputs"]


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
                    v0: np.ndarray | None = None,
                    frame_wrenches: Callable[[float], Sequence[tuple[str, np.ndarray]]] | None = None,
                    point_source: str = "wrench", stale: Callable[[float], bool] | None = None,
                    stale_action: str = "zero", stop_on_runaway: bool = True, delay: int = 0) -> ClosedLoopResult:
    """Simulate ``duration`` [s] at control period ``dt`` [s]; stop early on a runaway.

    ``law``: the bare law, or a :class:`HicController` (the law with its protections, as the
    node runs it: rate limit, target limiters, gain ramps, joint limits, F/T conditioning).
    ``disturbance(t)`` [N, N·m], or ``disturbance(t, q, v)`` for an environment that depends on
    the state (a wall); ``on_cycle(t, controller)`` before each cycle (a live target, a gain change).
    ``plant`` must be its own :class:`RobotModel` (its Pinocchio data is used by the step). ``v0``:
    θ̇(0) [rad/s] (default at rest; the controller still holds the pose and posture at θ(0)).
    A runaway is reported (``runaway``, ``runaway_time``, ``runaway_reason``), never NaN.

    ``frame_wrenches(t)``: more wrenches, (frame name, world [f; n]) acting at robot frames (a push at the
    elbow; several disturbances). The controller's impedance points sense them as the simulator node's
    sensors do: ``point_source`` ``wrench`` (an F/T sensor at each point's frame reads what acts at that
    frame) or ``joint_torques`` (the exact external joint torque Σ J_fᵀ F_f, the hand's included). Rows of
    the points' displacement and force go to ``extra["point_dX"]``, ``extra["point_force"]`` (and each
    point level's rank to ``extra["point_rank"]``; empty in impedance mode, where the points are only watched).

    Each cycle follows the controller node's rules (:class:`~hic_controller.cycle.ControlCycle`: θ̈ measured by
    finite differences, the stop latch, the stale action, the rate limit, the guard's probe after the command).
    ``stale(t)``: whether an input is stale at t (the node measures it on its clock; here it is given), acted on
    by ``stale_action`` (zero | hold | brake). ``stop_on_runaway`` False: the run goes on after a runaway stop with
    the latched zero efforts, as the node does (rows without a law result carry NaN in dX, tau_add, leak).

    ``delay``: the command computed from the state at t_k acts on the plant from t_{k+delay} (a loop whose
    transport makes a command ``delay`` periods old; the first command acts from the start). The cycle is told
    the state's age, ``delay``·dt, as a loop that measures it would (the safe stop's brake is set for it).
    ``tau`` rows are the commands as computed, not as they act.
    """
    if delay < 0:
        raise ValueError(f"delay {delay} must be ≥ 0 periods")
    ctrl = law if isinstance(law, HicController) else HicController(law.robot, law)
    robot = ctrl.robot
    if plant is robot or plant.data is robot.data:
        raise ValueError("plant and controller need separate RobotModel instances")
    cycle = ControlCycle(ctrl, stale_action, statistics=False)  # the node's rules; no status to keep maxima for
    q0 = np.asarray(q0, dtype=float)
    if not ctrl.started:
        ctrl.start(q0, ref=ref)
    stateful = len(inspect.signature(disturbance).parameters) >= 3
    if point_source not in ("wrench", "joint_torques"):
        raise ValueError(f"point_source '{point_source}' is not one of ['wrench', 'joint_torques']")
    points = ctrl.law.points
    point_frames = ctrl.law.point_frame_names
    fids: dict[str, int] = {}
    n = int(round(duration / dt)) + 1
    rows: dict[str, list] = {k: [] for k in ("t", "q", "v", "tau", "tau_add", "x", "dX", "wrench", "leak", "singular")}
    state = SimState(0.0, q0.copy(), np.zeros_like(q0) if v0 is None else np.array(v0, dtype=float))
    result = ClosedLoopResult(*(np.empty(0) for _ in range(10)))
    extra_rows: dict[str, list] = {}
    nan_v, nan_d = np.full(robot.nv, math.nan), np.full(robot.dim, math.nan)
    in_flight: collections.deque[np.ndarray] = collections.deque()  # commands on their way (``delay``)
    for k in range(n):
        t = k * dt
        wrench = np.asarray(disturbance(t, state.q, state.v) if stateful else disturbance(t), dtype=float)
        if on_cycle is not None:
            on_cycle(t, ctrl)
        at = [] if frame_wrenches is None else [(_fid(plant, fids, name), np.asarray(w, float))
                                                 for name, w in frame_wrenches(t)]
        sensed: dict = {}
        if points or at:
            sensed = point_inputs(plant, state.q, wrench, at, point_frames, point_source)
        out = cycle.step(t, state.q, state.v, wrench, stale=stale is not None and stale(t), age=delay * dt,
                         **sensed)
        if out.tau is None:
            raise InputError(f"t = {t:.4f} s: {out.rejected}")
        r = out.result
        if r is not None and r.points is not None:
            extra_rows.setdefault("point_dX", []).append(r.points.dX)
            extra_rows.setdefault("point_force", []).append(r.points.force)
            extra_rows.setdefault("point_rank", []).append(r.points.rank)
        if cycle.stopped and not result.runaway:
            result.runaway, result.runaway_time, result.runaway_reason = True, t, cycle.stop_reason
            if stop_on_runaway:
                break
        tau = out.tau
        rows["t"].append(t)
        rows["q"].append(state.q)
        rows["v"].append(state.v)
        rows["tau"].append(tau)
        rows["tau_add"].append(nan_v if r is None else r.tau_add)
        rows["x"].append(plant.frame_pose(state.q)[0])
        rows["dX"].append(nan_d if r is None else r.dX)
        rows["wrench"].append(wrench)
        rows["leak"].append(math.nan if r is None else r.nullspace_leak)
        rows["singular"].append(False if r is None else r.singular)
        if k == n - 1:
            break
        if delay:
            if not in_flight:
                in_flight.extend([tau] * delay)
            in_flight.append(tau)
            tau = in_flight.popleft()
        nxt = step(plant, state, tau, wrench, dt, method=method, substeps=substeps, wrenches=at)
        if not math.isfinite(nxt.q.sum() + nxt.v.sum()):  # (NaN or inf in any element)
            result.runaway, result.runaway_time = True, nxt.t
            result.runaway_reason = "simulation state became non-finite"
            break
        state = nxt
    for key, values in rows.items():
        setattr(result, key, np.array(values))
    n_rows = len(rows["t"])
    result.extra.update({k: np.array(v[:n_rows]) for k, v in extra_rows.items()})
    return result


def _fid(plant: RobotModel, cache: dict[str, int], name: str) -> int:
    if name not in cache:
        if not plant.model.existFrame(name):
            raise ValueError(f"frame_wrenches: robot '{plant.name}' has no frame '{name}'")
        cache[name] = plant.model.getFrameId(name)
    return cache[name]


def point_inputs(plant: RobotModel, q: np.ndarray, wrench: np.ndarray, at: list[tuple[int, np.ndarray]],
                 point_frames: list[str], source: str) -> dict:
    """What the controller's point inputs read at state q as the simulator's sensors give them: the wrench at
    each point's frame (``point_wrenches``, source ``wrench``), or Σ J_fᵀ F_f (``tau_ext``, ``joint_torques``);
    ``wrench`` acts at the end-effector, ``at`` (frame id, world wrench) elsewhere."""
    import pinocchio as pin

    if source == "wrench":
        by_frame: dict[str, np.ndarray] = {}
        for fid, w in at:
            name = plant.model.frames[fid].name
            by_frame[name] = by_frame.get(name, np.zeros(6)) + w
        if plant.ee_frame in point_frames:
            by_frame[plant.ee_frame] = by_frame.get(plant.ee_frame, np.zeros(6)) + wrench
        return {"point_wrenches": [by_frame.get(name, np.zeros(6)) for name in point_frames]} if point_frames else {}
    c = plant.configuration(q)
    tau = pin.computeFrameJacobian(plant.model, plant.data, c, plant.frame_id, pin.LOCAL_WORLD_ALIGNED).T @ wrench
    for fid, w in at:
        tau = tau + pin.computeFrameJacobian(plant.model, plant.data, c, fid, pin.LOCAL_WORLD_ALIGNED).T @ w
    return {"tau_ext": tau}
