"""The rules of one control cycle, in one place: every loop that runs the controller calls them.

The controller node, the offline loop (:mod:`hic_sim.offline`), ``hic check`` and a robot's own loop hand
each cycle its inputs and send what comes back; what happens in between is decided here, once::

    θ̈_meas = (θ̇_k − θ̇_{k−1}) / (t_k − t_{k−1})          [rad/s²]  (None on the first cycle)
    stopped → τ = 0, or the brake (``safe_stop``)          (a runaway or a law failure latches until restart)
    c       = HicController.cycle(...)                    (limiters, ramps, conditioning, the law, joint limits)
              HicError (an input the law refuses)         → no command this cycle (``CycleOutcome.rejected``)
              any other exception                         → stopped (a law failure)
    runaway → stopped: safe_stop zero: τ = 0 at once (never ramped); brake: damped to rest, then held
              (:mod:`hic_controller.brake`: its time constant at least 8× the loop's measured lag), through
              the rate limit
    stale   → τ = 0 (``stale_action`` zero), τ_{k−1} (hold), or the brake (brake: the joints brought to rest
              and held where they came to rest while the input is stale; the law again once it is fresh)
    τ       = HicController.command(τ, t_k − t_{k−1 commanded})   (max_effort_rate, after every other term)
    ── the loop sends τ ──
    finish  : the stability guard's probe (its fade acts from the next cycle); the running statistics

Whether an input is stale is the loop's to measure on its own clock (:class:`InputAges` does it for a loop
that timestamps arrivals); the cycle takes the answer. So is the state's ``age`` when its cycle runs [s] (a
loop over DDS measures it; 0 where the state is fresh): with the interval between commands it is the loop's
lag (:class:`~hic_controller.brake.LoopLag`), which the brake is set for. Everything here is rclpy-free.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hic_common.errors import HicError
from hic_common.model import Task

from .brake import LoopLag, SafeStopBrake
from .controller import HicController
from .law import AccelSource, HicResult

__all__ = ["STALE_ACTIONS", "ControlCycle", "CycleOutcome", "InputAges"]

STALE_ACTIONS = ("zero", "hold", "brake")


@dataclass(slots=True)
class CycleOutcome:
    """What one cycle decided. ``tau`` is None when nothing is to be sent (an input the law refused)."""

    tau: np.ndarray | None  # [N·m] the command, after the rate limit
    result: HicResult | None  # the law's result; None when stopped, refused or failed
    stale: bool = False  # the stale action replaced the law's torque
    rejected: str = ""  # why the law refused this cycle's input ('' = it did not)
    failure: str = ""  # the law failed this cycle: the exception, named ('' = it did not)
    runaway: str = ""  # a runaway stopped the controller this cycle: its reason ('' = it did not)
    rate_limited: bool = False  # max_effort_rate cut the step
    joint_limit_active: bool = False  # a joint inside its margin: repulsion in the sub-task
    joint_limit_clamped: bool = False  # the hard clamp acted


class ControlCycle:
    """The cycle's rules around a :class:`HicController` (see the module). One instance per loop; state kept:
    the stop latch, the last velocity (θ̈ by finite differences), the last command's time, the statistics
    (``statistics`` False: not kept, for a loop that publishes no status: the commands are the same)."""

    def __init__(self, ctrl: HicController, stale_action: str = "zero", statistics: bool = True) -> None:
        if stale_action not in STALE_ACTIONS:
            raise ValueError(f"stale_action '{stale_action}' is not one of {list(STALE_ACTIONS)}")
        self.ctrl = ctrl
        self.stale_action = stale_action
        self.statistics = statistics  # keep the running maxima (a status reports them; commands never read them)
        self.stopped = False  # a runaway or a law failure: zero efforts (or the brake) until restart
        self.stop_reason = ""
        self.stop_time: float | None = None  # [s] when it stopped
        self.brake: SafeStopBrake | None = None  # safe_stop brake: acting since the stop
        self.stale_brake: SafeStopBrake | None = None  # stale_action brake: acting while an input is stale
        self.lag = LoopLag()  # how late this loop's commands act [s]: the brake's time constant is set for it
        self.age = 0.0  # [s] the last cycle's state age (the loop's measure)
        self.stopped_error: np.ndarray | None = None  # after the stop: the arm's dX from the model [m, rad]
        self.max_speed_after_stop = 0.0  # [rad/s] the largest |θ̇_i| since the stop
        self.cycles = 0  # cycles commanded (finish() counts them)
        self.max_nullspace_leak = 0.0  # ‖J̄ᵀ τ_add‖ [N, N·m], largest since the first cycle
        self.max_ee_error = 0.0  # ‖dX‖ [m, rad], largest
        self.max_joint_motion: np.ndarray | None = None  # |θ − θ_first| per joint [rad], largest
        self._q_first: np.ndarray | None = None
        self._prev_v: tuple[float, np.ndarray] | None = None
        self._t_command: float | None = None  # t of the last command [s]
        self._pending: tuple[np.ndarray, HicResult | None] | None = None  # (q, result) for finish()

    def run(self, t: float, q: np.ndarray, v: np.ndarray, wrench6: np.ndarray,
            point_wrenches: list[np.ndarray] | None = None, tau_ext: np.ndarray | None = None,
            stale: bool = False, tau_prev: np.ndarray | None = None, age: float = 0.0) -> CycleOutcome:
        """One cycle at t [s] with θ [rad], θ̇ [rad/s], the measured wrench [N, N·m] (world), the impedance
        points' inputs (see :meth:`HicController.cycle`) and whether an input is stale; ``tau_prev`` [N·m]
        replaces the last command the rate limit starts from (``hic check``: what was recorded); ``age`` [s]
        how old the state is as this cycle runs (the loop's measure; see the module). The loop sends ``tau``
        (when not None), then calls :meth:`finish`."""
        ctrl = self.ctrl
        qdd = None  # only the measured-acceleration law reads it (the others would pay for packing it)
        if ctrl.law.options.accel_source is AccelSource.MEASURED:
            if self._prev_v is not None and t > self._prev_v[0]:
                qdd = (v - self._prev_v[1]) / (t - self._prev_v[0])
            self._prev_v = (t, v)
        else:
            self._prev_v = None
        out = CycleOutcome(None, None)
        tau = None  # the law's torque; zero when stopped (or stale, stale_action zero)
        if not self.stopped:
            try:
                c = ctrl.cycle(t, q, v, wrench6, qdd, point_wrenches, tau_ext)
            except HicError as exc:
                out.rejected = str(exc)
                return out
            except Exception as exc:  # noqa: BLE001 - never die in the loop: stop safely instead
                self._stop(f"control law failed ({type(exc).__name__}: {exc})", t, q, v)
                out.failure = self.stop_reason
                out.tau = self._stopped_command(t, q, v)
                self._t_command = t
                return out
            out.result, out.joint_limit_active, out.joint_limit_clamped = (c.result, c.joint_limit_active,
                                                                           c.joint_limit_clamped)
            if c.result.runaway:
                self._stop(c.result.runaway_reason, t, q, v)
                out.runaway = c.result.runaway_reason
            else:
                tau = c.tau
        if tau_prev is not None:
            ctrl.tau_prev = np.asarray(tau_prev, dtype=float)
        if stale:
            out.stale = True
            if not self.stopped:
                tau = self._stale_command(t, q, v)
        else:
            self.stale_brake = None
        dt = None if self._t_command is None else t - self._t_command
        self._t_command = t
        self.age = age
        if dt is not None:
            self.lag.observe(dt, age)
        if self.stopped:
            out.tau = self._stopped_command(t, q, v, dt)
        else:
            out.tau = ctrl.command(np.zeros(ctrl.robot.nv) if tau is None else tau, dt,
                                   along=self.stale_brake is not None)  # the brake's step keeps its direction
        out.rate_limited = ctrl.rate_limited
        self._pending = (q, out.result)
        if self.stopped:
            self.max_speed_after_stop = max(self.max_speed_after_stop, float(np.max(np.abs(v))))
        return out

    def finish(self) -> None:
        """The cycle's work once its command is out (not the robot's latency): the stability guard's probe,
        the running statistics, the count. Before the next :meth:`run`."""
        if self._pending is None:
            return
        q, r = self._pending
        self._pending = None
        self.ctrl.watch()
        if r is None and self.stopped and self.statistics:  # no law result: what the arm did, from the model
            self.stopped_error = self._arm_error(q)
            self.max_ee_error = max(self.max_ee_error, float(np.linalg.norm(self.stopped_error)))
            if self._q_first is not None:
                np.maximum(self.max_joint_motion, np.abs(q - self._q_first), out=self.max_joint_motion)
        if r is not None and self.statistics:
            if self._q_first is None:
                self._q_first = np.array(q, dtype=float)
                self.max_joint_motion = np.zeros_like(self._q_first)
                self._dq = np.empty_like(self._q_first)
            dq = self._dq
            np.subtract(q, self._q_first, out=dq)
            np.abs(dq, out=dq)
            np.maximum(self.max_joint_motion, dq, out=self.max_joint_motion)
            self.max_nullspace_leak = max(self.max_nullspace_leak, r.nullspace_leak)
            self.max_ee_error = max(self.max_ee_error, math.sqrt(float(r.dX @ r.dX)))
        self.cycles += 1

    def step(self, t: float, q: np.ndarray, v: np.ndarray, wrench6: np.ndarray,
             point_wrenches: list[np.ndarray] | None = None, tau_ext: np.ndarray | None = None,
             stale: bool = False, tau_prev: np.ndarray | None = None, age: float = 0.0) -> CycleOutcome:
        """:meth:`run` then :meth:`finish`: a loop that sends nothing in between (the offline loop, hic check)."""
        out = self.run(t, q, v, wrench6, point_wrenches, tau_ext, stale, tau_prev, age)
        self.finish()
        return out

    def ramp_down(self, period: float) -> np.ndarray:
        """The effort between cycles when no state comes (a stale robot, stale_action zero or brake): one step of
        max_effort_rate·period [N·m] towards zero; at once without a rate limit or after a stop."""
        zero = np.zeros(self.ctrl.robot.nv)
        if self.stopped or self.ctrl.options.max_effort_rate is None:
            return self.ctrl.command(zero, immediate=True)
        return self.ctrl.command(zero, period)

    def _arm_error(self, q: np.ndarray) -> np.ndarray:
        """dX = X(θ) − X_d [m, rad] by the model's kinematics (a stopped cycle computes no law)."""
        import pinocchio as pin

        robot, ref = self.ctrl.robot, self.ctrl.ref
        if ref is None:  # stopped before any reference (a law failing on the first cycle)
            return np.zeros(robot.dim)
        p, R = robot.frame_pose(q)
        if robot.task is Task.POSE:
            return np.concatenate([p - ref.x_d[:3], pin.log3(R @ ref.R_d.T)])
        return p[:robot.dim] - ref.x_d[:robot.dim]

    def _stop(self, reason: str, t: float, q: np.ndarray, v: np.ndarray) -> None:
        self.stopped = True
        self.stop_reason = reason
        self.stop_time = t
        if self.ctrl.options.safe_stop == "brake":
            self.brake = self._brake(t, q, v)

    def _brake(self, t: float, q: np.ndarray, v: np.ndarray) -> SafeStopBrake:
        """A brake started at t [s] from θ [rad], θ̇ [rad/s]: set for this loop's lag and rate limit."""
        o = self.ctrl.options
        brake = SafeStopBrake(self.ctrl.robot, o.safe_stop_time, o.safe_stop_rest_velocity, o.gravity_by_robot,
                              self.ctrl.law.torque_limits, o.max_effort_rate)
        brake.start(t, q, self.lag.estimate(), v)
        return brake

    def _stopped_command(self, t: float, q: np.ndarray, v: np.ndarray, dt: float | None = None) -> np.ndarray:
        """After a stop: zero at once (safe_stop zero), or the brake's torque through the rate limit."""
        if self.brake is None:
            return self.ctrl.command(np.zeros(self.ctrl.robot.nv), immediate=True)
        return self.ctrl.command(self.brake.torque(t, q, v), dt, along=True)

    def _stale_command(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray | None:
        """The torque [N·m] while an input is stale, before the rate limit (None: zero)."""
        if self.stale_action == "zero":
            return None
        if self.stale_action == "hold":
            return self.ctrl.tau_prev
        if self.stale_brake is None:  # from the posture where the input went stale
            self.stale_brake = self._brake(t, q, v)
        return self.stale_brake.torque(t, q, v)

    @property
    def brake_time_constant(self) -> float:
        """T [s] of the brake acting (the safe stop's, else the stale input's); NaN when none acts."""
        brake = self.brake if self.brake is not None else self.stale_brake
        return math.nan if brake is None else brake.T

    @property
    def stop_phase(self) -> str:
        """'' (running), 'zero', or the brake's 'braking' / 'holding'."""
        if not self.stopped:
            return ""
        return "zero" if self.brake is None else self.brake.phase


class InputAges:
    """Which input is stale at ``now`` [s] on a loop's clock: the wrench, each impedance point's input, the
    joint states. An input is stale when its last arrival is older than ``timeout`` [s]; a point input that
    never arrived is stale once ``timeout`` has passed since the first joint state (its force would silently
    be zero). ``point_topics`` name the point inputs in the reasons."""

    def __init__(self, point_topics: list[str] | None = None, point_source: str = "wrench") -> None:
        self.point_topics = list(point_topics or [])
        self.point_source = point_source
        self.state: float | None = None  # arrival of the last joint state [s]
        self.first_state: float | None = None
        self.wrench: float | None = None
        self.points: list[float | None] = [None] * len(self.point_topics)

    def state_arrived(self, now: float) -> None:
        self.state = now
        if self.first_state is None:
            self.first_state = now

    def wrench_arrived(self, now: float) -> None:
        self.wrench = now

    def point_arrived(self, i: int, now: float) -> None:
        self.points[i] = now

    def states_stale(self, now: float, timeout: float) -> bool:
        """No joint state for more than ``timeout`` [s] (False before the first)."""
        return self.state is not None and now - self.state > timeout

    def stale(self, now: float, timeout: float) -> str:
        """Why a cycle's other inputs are stale at ``now`` ('' = they are not): the reason names the input."""
        if self.wrench is not None and now - self.wrench > timeout:
            return f"wrench older than input_timeout {timeout} s"
        ages = [now - r for r in self.points if r is not None]
        if ages and max(ages) > timeout:
            return f"a point's force input (point_force_source) older than input_timeout {timeout} s"
        if None in self.points and self.first_state is not None and now - self.first_state > timeout:
            never = self.point_topics[self.points.index(None)]
            return (f"nothing on {never} (a point's force input, point_force_source {self.point_source}) within "
                    f"input_timeout {timeout} s of the first joint state: is it published under this name? (the "
                    "simulator's ft_frames or publish_external_torques; else name it in point_wrench_topics)")
        return ""
