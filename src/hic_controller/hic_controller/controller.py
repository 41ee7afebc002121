"""The law with its protections, one cycle per joint state: the controller node's and the offline loop's.

Per cycle at t [s] (dt = t − t_previous)::

    gains      ← GainRamp (a live change blended over gain_ramp_time; the impedance points' Mp, Bp, Kp too)
    X_d, Ẋ_d, Ẍ_d ← target limiter (target_pose, or target_twist moving the goal, through
                    max_target_velocity/acceleration)
    θ_d, θ̇_d, θ̈_d ← joint-target limiter (joint_targets through max_joint_target_velocity/acceleration)
    Ẍ_d       += Me⁻¹ F_ff     (wrench feed-forward: Me dẌ + Be dẊ + Ke dX = F_ext + F_ff)
    F_ext      ← WrenchConditioner (payload, low-pass, dead band) of the measured wrench
    τ          ← HicLaw.compute(..., tau_extra = joint-limit repulsion)   (effort limits inside)
    τ          ← joint-limit clamp
    τ          ← τ − g(θ)   (gravity_by_robot: the robot adds g(θ) to every command itself, a Franka)
    τ          ← τ_p + α_s τ_shape + α_a τ_sub   (passivity tank: the last command's work paid from the tank, the
                 sub-task then the shaping scaled so the tank stays above its floor; :mod:`hic_controller.tank`)
    τ          ← τ + f_c ⊙ tanh(θ̇/v_s) + f_v ⊙ θ̇, within the effort limits (friction_compensation: the model's joint
                 friction given back, :mod:`hic_controller.friction`; outside the tank's account)
    τ          ← |τ − τ_prev| ≤ max_effort_rate·dt   (:meth:`HicController.command`, after every other term)
    guard      ← after the command is out (:meth:`HicController.watch`): one probe of the law's frozen closed
                 loop (:class:`~hic_controller.stability.StabilityGuard`); the next cycles' sub-task gains
                 faded (W → I, Mj, Kj) while it grows (HIC mode)

What a loop does around these (the stop latch, the stale action, θ̈ measured, the order command → probe) is
:class:`hic_controller.cycle.ControlCycle`'s: every loop calls that, never this class's cycle alone.
Everything here is rclpy-free.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from hic_common.model import RobotModel, Task

from .friction import FrictionCompensation
from .law import HicLaw, HicResult, Mode, Reference
from .points import PointGains, point_forces_from_wrenches
from .safety import (
    GainRamp,
    JointLimitGuard,
    MotionLimiter,
    OrientationLimiter,
    WrenchConditioner,
    limit_rate,
    limit_rate_along,
)
from .schedule import TargetSchedule, goal_of
from .stability import StabilityGuard, subtask_scaled
from .tank import EnergyTank, TankOptions

__all__ = ["SafetyOptions", "HicController", "Cycle", "FIRST_CYCLE_DT"]

FIRST_CYCLE_DT = 0.001  # [s] the dt the rate limit grants the first command (from zero), 1 kHz


@dataclass
class SafetyOptions:
    """The protections' settings (see :mod:`hic_controller.safety`); None/0 switch one off."""

    max_effort_rate: np.ndarray | None = None  # per joint [N·m/s]
    max_target_velocity: tuple[float, float] | None = None  # [m/s, rad/s]
    max_target_acceleration: tuple[float, float] | None = None  # [m/s², rad/s²]
    max_joint_target_velocity: float | None = None  # [rad/s]
    max_joint_target_acceleration: float | None = None  # [rad/s²]
    gain_ramp_time: float = 0.0  # [s]
    stability_guard: bool = False  # fade the sub-task when the frozen closed loop grows (HIC mode)
    stability_guard_rate: float = 1.0  # [1/s] the growth rate above which it acts
    stability_guard_fade_time: float = 0.05  # [s]
    stability_guard_restore_time: float = 0.5  # [s]
    stability_guard_every: int = 1  # one probe evaluation per this many cycles
    target_twist_timeout: float = 0.1  # [s] a target twist holds this long
    joint_limits: JointLimitGuard | None = None
    gravity_by_robot: bool = False  # the robot adds g(θ) to every command itself: commands exclude it
    safe_stop: str = "zero"  # a latched stop's torque: zero, or brake (hic_controller.brake)
    safe_stop_time: float = 0.02  # [s] brake: each joint's velocity time constant
    safe_stop_rest_velocity: float = 0.01  # [rad/s] brake: at rest below this, then held
    passivity: str = "none"  # none, or tank: the energy tank makes the command passive (hic_controller.tank)
    tank: TankOptions = field(default_factory=TankOptions)
    wrench: WrenchConditioner = field(default_factory=WrenchConditioner)
    friction: FrictionCompensation | None = None  # the model's joint friction given back (hic_controller.friction)


def _capped(x: np.ndarray, bound: float) -> np.ndarray:
    """x scaled down to norm ``bound`` if it is longer."""
    n = float(np.linalg.norm(x))
    return x * (bound / n) if n > bound else x


class Cycle(NamedTuple):
    """One cycle's outcome before the rate limit: the law's result and the torque it asks for."""

    result: HicResult
    tau: np.ndarray  # [N·m] after the joint-limit clamp
    f_task: np.ndarray  # the conditioned task wrench the law used [N, N·m]
    joint_limit_active: bool  # a joint inside its margin: repulsion in the sub-task
    joint_limit_clamped: bool  # the hard clamp acted (may move the end-effector)


class HicController:
    """:class:`HicLaw` plus the protections, with the reference they shape (see the module)."""

    def __init__(self, robot: RobotModel, law: HicLaw, options: SafetyOptions | None = None,
                 schedule: TargetSchedule | None = None) -> None:
        self.robot = robot
        self.schedule = schedule  # target_schedule: goals by time (hic_controller.schedule)
        self._schedule_start: tuple | None = None  # (t [s], x_0, R_0) of the first cycle
        self.law = law
        self.options = options or SafetyOptions()
        self._gains = law.gains  # the gains in force before the stability guard (configured, or a ramp's blend)
        self.guard: StabilityGuard | None = None
        self._scaled: tuple | None = None  # (stage, gains, scaled gains): the guard's last fade
        self._watch: tuple | None = None  # the last cycle's inputs for the guard's probe (watch())
        self._set_guard()
        self.tank: EnergyTank | None = None
        self._set_tank()
        self.ramp = GainRamp()
        self.point_ramp = GainRamp()  # the impedance points' Mp, Bp, Kp
        self._point_gains = law.point_gains  # the points' gains in force (configured, or a ramp's blend)
        self.ref: Reference | None = None
        self.pos: MotionLimiter | None = None
        self.rot: OrientationLimiter | None = None
        self.joints: MotionLimiter | None = None
        self.wrench_ff = np.zeros(robot.dim)  # [N, N·m] task frame
        self._twist: tuple[np.ndarray, np.ndarray | None] | None = None  # the goal's rate [m/s], [rad/s]
        self._twist_left = 0.0  # [s] it holds this much longer
        self.tau_prev = np.zeros(robot.nv)  # the last command [N·m]
        self.t_prev: float | None = None
        self.rate_limited = False
        self._pending_q_d: np.ndarray | None = None

    # ------------------------------------------------------------------ configuration
    def reconfigure(self, law: HicLaw, options: SafetyOptions) -> None:
        """A new law and options (an accepted parameter change): gains ramp from where they stand, the impedance
        points' too (while the points themselves stay: a new frame or task starts at once)."""
        old_law, old_points = self.law, self._point_gains
        self.law, self.options = law, options
        self._gains = self._ramp_to(self.ramp, self._gains, law.gains, law.set_gains)
        if old_points is not None and law.point_gains is not None and PointGains.same_points(old_law.points,
                                                                                             law.points):
            self._point_gains = self._ramp_to(self.point_ramp, old_points, law.point_gains, law.set_point_gains)
        else:
            self.point_ramp.stop()
            self._point_gains = law.point_gains
        self._scaled = None
        self._set_guard()
        self._set_tank()
        self._limits_to_limiters()

    def _ramp_to(self, ramp: GainRamp, old, new, set_gains):
        """Start (or go on with) ``ramp`` from the gains in force ``old`` (during a ramp, the blend) to ``new``;
        the new law starts from ``old`` (``set_gains``) and the ramp moves them. Returns the gains in force."""
        if ramp.active and new.same_as(ramp.new):  # another parameter changed: the ramp goes on
            set_gains(old)
            return old
        if self.options.gain_ramp_time > 0.0 and not old.same_as(new):
            ramp.start(old, new, self.options.gain_ramp_time)
            set_gains(old)
            return old
        ramp.stop()
        return new

    def _set_guard(self) -> None:
        """The stability guard the options ask for (HIC mode only: impedance mode has no sub-task); a
        reconfiguration keeps its fade where it stands."""
        o = self.options
        if not o.stability_guard or self.law.options.mode is not Mode.HIC:
            self.guard = None
            return
        stage = self.guard.stage if self.guard is not None else 0.0
        self.guard = StabilityGuard(self.law, o.stability_guard_rate, o.stability_guard_fade_time,
                                    o.stability_guard_restore_time, o.stability_guard_every)
        self.guard.stage = stage

    def _set_tank(self) -> None:
        """The energy tank the options ask for: a new one when passivity turns on (at its initial energy), the
        same one with new settings while it stays on (its energy kept), none when off."""
        o = self.options
        if o.passivity != "tank":
            self.tank = None
        elif self.tank is None:
            self.tank = EnergyTank(self.robot, o.tank, o.gravity_by_robot, o.max_effort_rate,
                                   compiled=self.law.options.backend == "numba")
        else:
            self.tank.configure(o.tank, o.gravity_by_robot, o.max_effort_rate)

    def _limits_to_limiters(self) -> None:
        o = self.options
        lin, ang = o.max_target_velocity or (None, None)
        alin, aang = o.max_target_acceleration or (None, None)
        if self.pos is not None:
            self.pos.set_limits(lin, alin)
        if self.rot is not None:
            self.rot.set_limits(ang, aang)
        if self.joints is not None:
            self.joints.set_limits(o.max_joint_target_velocity, o.max_joint_target_acceleration)

    def start(self, q: np.ndarray, q_d: np.ndarray | None = None, ref: Reference | None = None) -> None:
        """Hold the pose and posture at q (θ_d = ``q_d`` if given), or start from ``ref``: the reference
        and its limiters (which then move it towards goals set later)."""
        self.ref = Reference.hold(self.robot, q, self.law.points) if ref is None else ref
        if q_d is not None:
            self.ref.q_d = np.array(q_d, dtype=float)
        self.pos = MotionLimiter(self.ref.x_d, None, None)
        self.rot = OrientationLimiter(self.ref.R_d, None, None) if self.robot.task is Task.POSE else None
        self.joints = MotionLimiter(self.ref.q_d, None, None)  # the norm bounded: a straight line in joint space
        self._limits_to_limiters()
        if self._pending_q_d is not None:
            self.set_joint_targets(self._pending_q_d)
            self._pending_q_d = None

    @property
    def started(self) -> bool:
        return self.ref is not None

    # ------------------------------------------------------------------ live targets
    def set_target_pose(self, position: np.ndarray, R: np.ndarray | None) -> None:
        """X_d's goal: ``position`` [m] (3 values; the planar task takes x, y), ``R`` the orientation."""
        x = np.asarray(position, dtype=float)
        self._twist = None  # a pose ends a twist in progress
        self.pos.set_goal(x[:2] if self.robot.task is Task.PLANAR else x[:3])
        if self.rot is not None and R is not None:
            self.rot.set_goal(R)

    def _scheduled_goals(self, t: float) -> None:
        """target_schedule: the goals whose time has come, from the start pose (the reference at the first
        cycle)."""
        if self._schedule_start is None:
            R0 = None if self.rot is None or self.ref.R_d is None else self.ref.R_d.copy()
            self._schedule_start = (t, self.ref.x_d.copy(), R0)
        t0, x0, R0 = self._schedule_start
        for waypoint in self.schedule.due(t - t0):
            self.set_target_pose(*goal_of(waypoint, x0, R0))

    def set_target_twist(self, linear: np.ndarray, angular: np.ndarray | None = None,
                         hold: float | None = None) -> None:
        """The target's goal moves at [v; ω] [m/s, rad/s] (task/world frame; the planar task takes v_x, v_y)
        for ``hold`` [s] (default ``target_twist_timeout``) from the next cycle: teleoperation, a stream of
        twists each refreshing it, so a stream that stops stops the goal. Each part is capped at
        max_target_velocity's, so the goal never runs ahead of what X_d can follow; X_d follows it
        through the target limiter (smooth starts and stops)."""
        lin = np.asarray(linear, dtype=float)[: 2 if self.robot.task is Task.PLANAR else 3]
        ang = None if angular is None or self.robot.task is not Task.POSE else np.asarray(angular, dtype=float)[:3]
        vmax = self.options.max_target_velocity
        if vmax is not None:
            lin = _capped(lin, vmax[0])
            ang = None if ang is None else _capped(ang, vmax[1])
        self._twist = (lin, ang)
        self._twist_left = self.options.target_twist_timeout if hold is None else float(hold)

    def _move_goal_by_twist(self, dt: float) -> None:
        """A cycle of the target twist: the goals advance by its rate for dt (or what is left of it)."""
        step = min(dt, self._twist_left)
        self._twist_left -= step
        lin, ang = self._twist
        if self._twist_left <= 0.0:
            self._twist = None
        if step <= 0.0:
            return
        self.pos.set_goal(self.pos.goal + lin * step)
        if ang is not None and self.rot is not None and ang.any():
            import pinocchio as pin

            self.rot.set_goal(pin.exp3(ang * step) @ self.rot.goal)

    def set_joint_targets(self, q_d: np.ndarray) -> None:
        """θ_d's goal [rad], every joint (a partial target is merged by the caller); before the first
        cycle it waits for it."""
        if self.joints is None:
            self._pending_q_d = np.array(q_d, dtype=float)
            return
        self.joints.set_goal(q_d)

    @property
    def joint_goal(self) -> np.ndarray | None:
        return None if self.joints is None else self.joints.goal

    def set_wrench_feedforward(self, wrench6: np.ndarray) -> None:
        """F_ff [N, N·m], task frame: the end-effector pushes with it on top of its impedance."""
        self.wrench_ff = self.robot.task_wrench(np.asarray(wrench6, dtype=float))

    @property
    def target_moving(self) -> bool:
        return any(lim is not None and lim.moving for lim in (self.pos, self.rot, self.joints))

    # ------------------------------------------------------------------ the cycle
    def cycle(self, t: float, q: np.ndarray, v: np.ndarray, wrench6: np.ndarray,
              qdd_measured: np.ndarray | None = None, point_wrenches: list[np.ndarray] | None = None,
              tau_ext: np.ndarray | None = None) -> Cycle:
        """The law's cycle at t [s] with the protections before it (see the module); raises what
        :meth:`HicLaw.compute` raises (InputError). The impedance points' external forces: ``point_wrenches``
        one measured world wrench [f; n] per point, or ``tau_ext`` the external joint torque [N·m] (see
        :meth:`HicLaw.compute`)."""
        if self.ref is None:
            self.start(q)
        if self.schedule is not None:
            self._scheduled_goals(t)
        first = self.t_prev is None
        dt = FIRST_CYCLE_DT if first else t - self.t_prev
        self.t_prev = t
        gains = self.ramp.at(t)
        if gains is not None:
            self._gains = gains
        if self.point_ramp.active:
            self._point_gains = self.point_ramp.at(t)
            self.law.set_point_gains(self._point_gains)
        sg = self.guard
        if sg is not None and sg.stage > 0.0:
            cached = self._scaled
            if cached is None or cached[0] != sg.stage or cached[1] is not self._gains:
                self._scaled = cached = (sg.stage, self._gains, subtask_scaled(self._gains, sg.stage))
            if self.law.gains is not cached[2]:
                self.law.set_gains(cached[2])
        elif self.law.gains is not self._gains:
            self.law.set_gains(self._gains)
        ref, o = self.ref, self.options
        twist = self._twist
        if twist is not None:
            self._move_goal_by_twist(dt)
        xd_ddot = None
        if self.pos.moving or (self.rot is not None and self.rot.moving):
            self.pos.step(dt)
            ref.x_d = self.pos.x
            if self.rot is not None:
                self.rot.step(dt)
                ref.R_d = self.rot.R
                ref.xd_dot = np.concatenate([self.pos.vel, self.rot.vel])
                xd_ddot = np.concatenate([self.pos.acc, self.rot.acc])
            else:
                ref.xd_dot, xd_ddot = self.pos.vel.copy(), self.pos.acc.copy()
        else:
            ref.x_d = self.pos.x
            if self.rot is not None:
                ref.R_d = self.rot.R
            ref.xd_dot = None
            if twist is not None and self.pos.vmax is None:  # no limiter: X_d moves with the twist itself
                lin, ang = twist
                ref.xd_dot = lin.copy() if self.rot is None else np.concatenate(
                    [lin, np.zeros(3) if ang is None else ang])
        if self.joints.moving:
            self.joints.step(dt)
            ref.q_d, ref.qd_dot, ref.qd_ddot = self.joints.x, self.joints.vel.copy(), self.joints.acc.copy()
        else:
            ref.q_d, ref.qd_dot, ref.qd_ddot = self.joints.x, None, None
        if self.wrench_ff.any():
            ff = self.law.Me_inv @ self.wrench_ff
            xd_ddot = ff if xd_ddot is None else xd_ddot + ff
        ref.xd_ddot = xd_ddot
        w = np.asarray(wrench6, dtype=float)
        cond = o.wrench
        if cond.active:
            R_ee = self.robot.frame_pose(q)[1] if cond.needs_pose else None
            w = cond.condition(w, dt, R_ee)
        f_task = self.robot.task_wrench(w)
        guard = o.joint_limits
        extra = guard.repulsion(q, v) if guard is not None else None
        pf = None if point_wrenches is None else point_forces_from_wrenches(self.robot, self.law.points,
                                                                               point_wrenches)
        r = self.law.compute(q, v, f_task, ref, qdd_measured, extra, pf, tau_ext)
        if first and not r.runaway:
            # the rate limit starts from what held the arm before the first command (brakes, the controller
            # before): its compensation torque (gravity), clipped to the effort limits; only the rest ramps in
            self.tau_prev = (np.zeros(self.robot.nv) if o.gravity_by_robot else
                             np.clip(r.tau_comp, -self.law.torque_limits, self.law.torque_limits))
        tau, clamped = r.tau, False
        if extra is not None and not r.runaway:  # a joint inside its margin; the clamp acts inside half of it
            near = (q - guard.lower < 0.5 * guard.margin) | (guard.upper - q < 0.5 * guard.margin)
            if near.any():
                tau, clamped = guard.clamp(tau, q, v, r.qdd, self.robot.inertia_diagonal(), max(dt, 1e-6))
        g_robot = 0.0  # what the robot adds to the command itself
        if o.gravity_by_robot and not r.runaway:  # the robot adds g(θ) itself (a Franka): the command is the rest
            g_robot = self.robot.gravity_torque(q)
            tau = tau - g_robot
        tank = self.tank
        if tank is not None and not r.runaway:  # the last command's work paid; what the tank cannot pay, scaled down
            g = self.law.gains
            tau = tank.scale(q, v, self.tau_prev, tau, r.tau_add, r.tau_comp, r.dX, ref.xd_dot, dt, g.Ke, g.Be,
                             g.Bj if self.law.options.mode is Mode.HIC else None, self.law.torque_limits, r.qdd)
        fc = o.friction
        if fc is not None and not r.runaway:  # what the joints' friction takes, given back; the limits on the total
            lim = self.law.torque_limits
            tau = np.clip(tau + g_robot + fc.torque(v), -lim, lim) - g_robot  # the joints get τ + g_robot
        # the guard's probe runs after the command is out (:meth:`watch`): not the robot's latency
        self._watch = ((t, dt, q, v, f_task, ref, None if r.points is None else r.points.force)
                       if sg is not None and not r.runaway else None)
        return Cycle(r, tau, f_task, extra is not None, clamped)

    def command(self, tau: np.ndarray, dt: float | None = None, immediate: bool = False,
                along: bool = False) -> np.ndarray:
        """The effort to send for a wanted ``tau`` [N·m]: within max_effort_rate·dt of the last one
        (``dt`` [s]: since the last command; None: the last cycle's). ``immediate``: no ramp (a
        runaway stop). ``along``: the step keeps its direction (:func:`~.safety.limit_rate_along`: the brake's
        coupled feedback), else each joint is clipped on its own."""
        rate = self.options.max_effort_rate
        tau = np.asarray(tau, dtype=float)
        self.rate_limited = False
        if rate is not None and not immediate:
            step = rate * (FIRST_CYCLE_DT if dt is None else max(dt, 0.0))
            tau, self.rate_limited = (limit_rate_along if along else limit_rate)(tau, self.tau_prev, step)
        self.tau_prev = np.array(tau, dtype=float)
        return tau

    def watch(self) -> None:
        """The stability guard's share of the last cycle (one probe-law evaluation; see
        :class:`~hic_controller.stability.StabilityGuard`), once its command is sent: a node calls it after
        publishing the effort (``ControlCycle.finish``). Before the next :meth:`cycle` (its probe
        shares the model's Pinocchio data with the law; the fade it sets acts from the next cycle)."""
        w, self._watch = self._watch, None
        if w is not None:
            self.guard.set_gains(self._gains, self._point_gains)
            self.guard.observe(*w)

    @property
    def ramp_active(self) -> bool:
        return self.ramp.active or self.point_ramp.active


