"""A cycle as a ``hic_msgs/HicStatus``: what every loop that runs the controller publishes on ``~/status``.

One function fills the message from the law's result, the command, the cycle's rules
(:class:`~hic_controller.cycle.ControlCycle`: the stop latch, the running statistics), the controller's
protections and the fault log; the message object is reused (construction costs more than the data).
"""

from __future__ import annotations

import math

import numpy as np

from hic_common.msgutil import f64
from hic_msgs.msg import HicStatus

from .cycle import ControlCycle
from .fault_log import FaultLog
from .law import HicResult

__all__ = ["fill_status"]

_EMPTY = f64([])


def fill_status(s: HicStatus, stamp, r: HicResult | None, tau: np.ndarray | None, *, mode: str, revision: int,
                flags: tuple[bool, bool, bool], cycle: ControlCycle, faults: FaultLog, stale: bool, rejected: bool,
                q: np.ndarray | None) -> HicStatus:
    """``s`` filled for a cycle's result ``r`` (None: a status without a cycle: a refused input, a fault said at
    once), stamped ``stamp`` (builtin_interfaces/Time: the state it reports on). ``tau`` [N·m] the command sent
    (None: the law's); ``flags`` (effort rate limited, joint limit active, clamped); ``q`` [rad] the state's
    positions (viewers draw the arm from them)."""
    s.header.stamp = stamp
    s.mode = mode
    if r is not None:
        s.tau = f64(r.tau if tau is None else tau)
        s.tau_effector = f64(r.tau_effector)
        s.tau_comp = f64(r.tau_comp)
        s.tau_add_star = f64(r.tau_add_star)
        s.tau_add = f64(r.tau_add)
        s.ee_error = f64(r.dX)
        s.ee_error_rate = f64(r.dX_dot)
        s.f_ext = f64(r.f_ext)
        s.nullspace_leak = r.nullspace_leak
        s.lambda_condition = r.lambda_condition if math.isfinite(r.lambda_condition) else 1e300
        s.manipulability = r.manipulability
        s.compute_time_us = r.compute_time_us
        s.singular = r.singular
        s.torque_saturated = r.saturated
        pts = r.points
        if pts is not None:
            s.point_error = f64(pts.dX)
            s.point_error_rate = f64(pts.dX_dot)
            s.point_force = f64(pts.force)
            s.tau_points = f64(pts.tau)
            s.point_rank = list(pts.rank)
    else:
        s.tau = _EMPTY if tau is None else f64(tau)
        s.tau_effector = s.tau_comp = s.tau_add_star = s.tau_add = _EMPTY
        s.ee_error = s.ee_error_rate = s.f_ext = _EMPTY
        if s.point_names:
            s.point_error = s.point_error_rate = s.point_force = s.tau_points = _EMPTY
        s.nullspace_leak = s.lambda_condition = s.manipulability = s.compute_time_us = 0.0
        s.singular = s.torque_saturated = False
    ctrl = cycle.ctrl
    s.parameter_revision = revision
    s.effort_rate_limited, s.joint_limit_active, s.joint_limit_clamped = flags
    s.gain_ramp_active = ctrl.ramp_active
    sg = ctrl.guard
    s.stability_guard_active = sg is not None and sg.acting
    s.stability_guard_stage = 0.0 if sg is None else sg.stage
    s.growth_rate = math.nan if sg is None or not math.isfinite(sg.rate) else sg.rate
    tank = ctrl.tank
    s.tank_acting = bool(tank is not None and tank.acting)
    s.tank_energy = math.nan if tank is None else tank.energy
    s.tank_subtask_energy = math.nan if tank is None else tank.subtask_energy
    s.tank_scale = 1.0 if tank is None else tank.alpha_shape
    s.tank_subtask_scale = 1.0 if tank is None else tank.alpha_subtask
    s.target_moving = ctrl.target_moving
    s.input_stale = stale
    s.input_rejected = rejected
    s.runaway_stopped = cycle.stopped
    s.safe_stop = cycle.stop_phase
    s.safe_stop_since = math.nan if cycle.stop_time is None else cycle.stop_time
    s.safe_stop_max_speed = cycle.max_speed_after_stop
    s.safe_stop_time_constant = cycle.brake_time_constant
    s.state_age = cycle.age
    if r is None and cycle.stopped_error is not None:
        s.ee_error = f64(cycle.stopped_error)  # what the arm does after the stop, not the last good cycle's
    s.fault_message = faults.reason()
    s.cycles = cycle.cycles
    s.max_nullspace_leak = cycle.max_nullspace_leak
    s.max_ee_error = cycle.max_ee_error
    if cycle.max_joint_motion is not None:
        s.max_joint_motion = f64(cycle.max_joint_motion)
    if len(s.faults_seen) != len(faults.seen):  # only grows: refilled when it does
        s.faults_seen = list(faults.seen)
    s.position = _EMPTY if q is None else f64(q)
    return s
