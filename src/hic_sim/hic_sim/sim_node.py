"""The ``hic_sim`` node: Pinocchio forward dynamics, owner of /clock.

Publishes ``/clock``, ``/joint_states`` and the measured end-effector wrench
``/ft_sensor/wrench``; applies ``/effort_controller/commands`` (joint order = the JointState's
names) and ``/external_wrench`` (world frame, at the end-effector).

Clock modes:
- ``lockstep``: step k → k+1 only once the command answering state k has arrived, so a run is
  the same whatever the CPU load. With a disturbance publisher present, the sim also waits for
  the wrench stamped t_k before it publishes state k, so F applied over [t_k, t_k+1) is F(t_k)
  whatever order messages arrive in. The disturbance answers each /clock tick t_k with the
  wrenches of the next steps too (its ``preview``), so F(t_k+1) is normally in before it is needed and the step's
  critical path is one round trip: command k in → /ft_sensor/wrench for t_k+1 out → integrate →
  /joint_states for t_k+1 out → /clock t_k+1 out.
- ``realtime``: wall-clock pacing at ``dt``; zero-order hold of the last command and of the
  newest wrench stamped at or before the step's time. It re-publishes state 0 until the first
  command arrives, then steps.

A runaway (joint speed above ``max_joint_velocity`` or a non-finite state) stops the
simulation with a clear message and exit code 3; reaching ``duration`` ends it with code 0.
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from hic_common.errors import HicError
from hic_common.model import load_robot
from hic_common.msgutil import f64 as _f64
from hic_common.msgutil import fill_wrench, nanoseconds, time_msg, wrench_to_array
from hic_common.node import run_node
from hic_common.qos import DEEP_RELIABLE
from hic_common.ros_params import NodeParameters, ParameterizedNode, early_value

from .dynamics import SimState, step
from .parameters import SIM_SCHEMA

SCHEMA = SIM_SCHEMA

RESEND_CHECK_PERIOD = 0.01  # [s] wall clock: lockstep start and re-send checks
WRENCH_BUFFER_MAX = 10_000  # received wrenches kept by stamp before the oldest are dropped
WRENCH_BUFFER_KEEP = 1_000  # ... down to this many (a publisher far ahead of or behind this clock)


class HicSimNode(ParameterizedNode, Node):
    """Simulator node (see module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("hic_sim", **kwargs)
        self.robot = load_robot(early_value(self, SCHEMA["robot"]), early_value(self, SCHEMA["ee_frame"]) or None)
        self.params = NodeParameters(self, SCHEMA, sizes={"nv": self.robot.nv})  # ConfigError: exit 2
        v = self.values
        q0 = np.array(v.initial_positions) if v.initial_positions else self.robot.default_q
        self.state = SimState(0.0, q0.astype(float), np.zeros(self.robot.nv))
        self.k = 0
        self.tau = np.zeros(self.robot.nv)
        self.tau_applied = np.zeros(self.robot.nv)
        self.wrench = np.zeros(6)  # F applied over the current step [N, N·m], world frame
        self.wrenches: dict[int, np.ndarray] = {}  # received /external_wrench by stamp [ns]
        self.rng = np.random.default_rng(v.noise_seed)
        self.lockstep = v.clock_mode == "lockstep"
        self.awaiting = False  # lockstep: a command for state k is awaited
        self.awaiting_wrench = False
        self.sent_wall = 0.0
        self.started = False
        self._ready_wall: float | None = None
        self._rt_published = False
        self.got_command = False
        self.missed = 0
        self.waited_wrench = 0  # lockstep: steps whose wrench was not in when the command came
        self.finished: int | None = None  # exit code once the run ended
        self.commands_rejected = False
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._logged: set[str] = set()

        self._js_msg = JointState(name=list(self.robot.joint_names))
        self._ft_msg = WrenchStamped()
        self._ft_msg.header.frame_id = "world"
        self._clock_msg = ClockMsg()
        self._clock_k = -1  # step of the newest /clock published
        qos = DEEP_RELIABLE
        self.clock_pub = self.create_publisher(ClockMsg, "/clock", qos)
        self.js_pub = self.create_publisher(JointState, "/joint_states", qos)
        self.ft_pub = self.create_publisher(WrenchStamped, "/ft_sensor/wrench", qos)
        self.cmd_sub = self.create_subscription(Float64MultiArray, "/effort_controller/commands", self._on_command, qos)
        self.wrench_sub = self.create_subscription(WrenchStamped, "/external_wrench", self._on_wrench, qos)
        if self.lockstep:
            self.create_timer(RESEND_CHECK_PERIOD, self._lockstep_tick, clock=self._wall)
        # realtime: paced by next_deadline()/on_deadline() from the spin loop (nodeutil.run_node),
        # not by an rclpy timer, whose executor round costs a large part of a 1 ms period here
        self._rt_next = time.monotonic()
        self._worst_late = 0.0  # [s]
        if not self.lockstep and v.realtime_priority > 0:
            try:  # every thread: this one steps and publishes, DDS's deliver (no priority inversion on their locks)
                prio = os.sched_param(v.realtime_priority)
                os.sched_setscheduler(0, os.SCHED_FIFO, prio)
                for tid in os.listdir("/proc/self/task"):
                    try:
                        os.sched_setscheduler(int(tid), os.SCHED_FIFO, prio)
                    except OSError:  # a thread that just ended
                        pass
                self.get_logger().info(f"realtime: SCHED_FIFO priority {v.realtime_priority}")
            except (PermissionError, OSError, AttributeError) as exc:
                self.get_logger().warning(f"realtime_priority {v.realtime_priority} refused ({exc}); "
                                          "normal scheduling")
        self.get_logger().info(f"robot {v.robot} ({self.robot.nv} joints), dt {v.dt} s, "
                               f"{v.clock_mode}, {v.integrator}")

    # ------------------------------------------------------------------ logging
    def _log_once(self, key: str, text: str, error: bool = False) -> None:
        if key not in self._logged:
            self._logged.add(key)
            (self.get_logger().error if error else self.get_logger().warning)(text)

    # ------------------------------------------------------------------ inputs
    def _on_command(self, msg: Float64MultiArray) -> None:
        tau = np.asarray(msg.data, dtype=float)
        if tau.shape != (self.robot.nv,) or not np.isfinite(tau).all():
            self._log_once("bad command", f"command rejected: expected {self.robot.nv} finite efforts "
                                          f"in /joint_states order, got {list(msg.data)}")
            return
        self.tau = tau
        self.got_command = True
        if self.lockstep and self.awaiting:
            self.awaiting = False
            self._advance()

    def _on_wrench(self, msg: WrenchStamped) -> None:
        w = wrench_to_array(msg.wrench)
        if not np.isfinite(w).all():
            self._log_once("bad wrench", "external wrench rejected: NaN or inf")
            return
        self.wrenches[nanoseconds(msg.header.stamp)] = w
        if len(self.wrenches) > WRENCH_BUFFER_MAX:  # a publisher far ahead of (or behind) this clock: keep the newest
            for key in sorted(self.wrenches)[:-WRENCH_BUFFER_KEEP]:
                del self.wrenches[key]
        if self.lockstep and self.awaiting_wrench and self._take_wrench(self.k):
            self.awaiting_wrench = False
            self._publish_state_and_clock()

    def _take_wrench(self, k: int, wait: bool = True) -> bool:
        """Make F(t_k) the wrench of step k; False when it is still to come (lockstep waits for it).

        F(t_k) is the wrench stamped t_k, or without one the newest stamped before t_k once a later
        one shows that t_k was skipped (logged once), or with ``wait`` off the newest before t_k.
        """
        ns = self._ns(k)
        w = self.wrenches.get(ns)
        if w is None:
            if not self.wrenches:
                return not wait
            newest = max(self.wrenches)
            if wait and newest < ns:
                return False
            earlier = [key for key in self.wrenches if key <= ns]
            if not earlier:
                return not wait or newest >= ns
            if wait:
                self._log_once("wrench grid", f"no /external_wrench stamped t = {ns * 1e-9:.6f} s; applying the "
                                              "newest earlier one (does the disturbance's preview equal dt?)")
            w = self.wrenches[max(earlier)]
        self.wrench = w
        for key in [key for key in self.wrenches if key < ns]:
            del self.wrenches[key]
        return True

    # ------------------------------------------------------------------ lockstep
    def _wants_wrench(self) -> bool:
        mode = self.values.wait_for_wrench
        if mode != "auto":
            return mode == "always"
        return self.wrench_sub.get_publisher_count() > 0  # matched publishers: a counter, not a graph query

    def _lockstep_tick(self) -> None:
        if self.finished is not None:
            return
        now = self._now_wall()
        if not self.started:
            if self._ready(now):
                self.started = True
                self.get_logger().info("lockstep: controller and listeners present, step 0")
                self._begin_step()
            return
        if (self.awaiting or self.awaiting_wrench) and now - self.sent_wall > self.values.resend_after:
            self._log_once("resend", f"lockstep: nothing received {self.values.resend_after} s after state "
                                     f"{self.k} (t = {self.state.t:.4f} s); re-sending it (logged once)")
            self._publish_clock()  # a disturbance answers a tick; a controller the state
            if not self.awaiting_wrench:
                self._publish_state()

    def _ready(self, now: float) -> bool:
        """A controller answers (sub on /joint_states, pub on commands), listeners are there, delay over."""
        # matched counts as this process's endpoints see them (not just graph discovery)
        if (self.js_pub.get_subscription_count() >= self.values.start_subscribers
                and self.cmd_sub.get_publisher_count() > 0
                and (self.values.wait_for_wrench != "always" or self.wrench_sub.get_publisher_count() > 0)
                and all(name in self.get_node_names() for name in self.values.start_nodes)):
            if self._ready_wall is None:
                self._ready_wall = now
            return now - self._ready_wall >= self.values.start_delay
        return False

    def _begin_step(self) -> None:
        """Step 0: /clock t_0 (a disturbance answers it with F(t_0)), then the state once F(t_0) is in."""
        self._publish_clock()
        if self._take_wrench(0, wait=self._wants_wrench()):
            self._publish_state()
        else:
            self.awaiting_wrench = True
            self.sent_wall = self._now_wall()

    def _advance(self) -> None:
        """Command k is in: step to k+1. The measured wrench for t_k+1 goes out before the
        integration (the controller takes it meanwhile), the state once integrated, /clock last."""
        wrench_k = self.wrench
        ready = self._take_wrench(self.k + 1, wait=self._wants_wrench())
        if ready:
            self._publish_ft(self.k + 1)
        self.wrench, next_wrench = wrench_k, self.wrench
        self._integrate()  # with F(t_k), held over the step
        if self.finished not in (None, 0):
            return  # runaway: stopped
        if ready:
            self.wrench = next_wrench
            self._publish_js()
            self._publish_clock()
        elif self.finished == 0:  # the last state: do not wait for a wrench any more
            self._take_wrench(self.k, wait=False)
            self._publish_state_and_clock()
        else:  # F(t_k+1) still to come: announce t_k+1 (a disturbance without preview answers
            # the tick); _on_wrench publishes the state when the wrench arrives
            self._publish_clock()
            self.awaiting_wrench = True
            self.waited_wrench += 1
            self.sent_wall = self._now_wall()

    def _publish_state_and_clock(self) -> None:
        """The state of step k, then /clock t_k unless it is already out (step 0 announces it first)."""
        self._publish_state()
        if self._clock_k != self.k:
            self._publish_clock()

    # ------------------------------------------------------------------ realtime
    def _miss_report(self) -> str:
        n = max(self.k, 1)
        return (f"; realtime: {self.missed} of {n} steps missed their deadline ({100.0 * self.missed / n:.2f} %), "
                f"latest start {self._worst_late * 1e3:.2f} ms after its deadline")

    def next_deadline(self) -> float | None:
        """realtime: when (time.monotonic() [s]) the next step is due; None in lockstep."""
        return None if self.lockstep or self.finished is not None else self._rt_next

    def on_deadline(self) -> None:
        """realtime: the step that was due at ``next_deadline()``.

        A step that starts more than one period after its deadline counts as missed, and the
        schedule restarts from now (sim time then lags wall time by the stall; no catch-up burst).
        """
        if self.finished is not None:
            return
        now = time.monotonic()
        dt = self.values.dt
        if not self.started:  # as in lockstep: start once the controller (and listeners) are there
            if not self._ready(self._now_wall()):
                self._rt_next = now + 0.01
                return
            self.started = True
            self.get_logger().info("realtime: controller and listeners present, step 0")
        if not self.got_command:  # hold state 0 (re-published) until the controller answers
            self._rt_next = now + dt
            self._publish_clock()
            self._publish_state()
            return
        late = now - self._rt_next
        self._worst_late = max(self._worst_late, late)
        if late > dt:
            self.missed += 1
            self._rt_next = now
        self._rt_next += dt
        self._realtime_step()

    def _realtime_step(self) -> None:
        if self._rt_published:  # state k is out: step to k+1 with the latest command (zero-order hold)
            self._integrate()
            if self.finished is not None:
                return
        self._rt_published = True
        self._take_wrench(self.k, wait=False)  # zero-order hold: the newest wrench stamped by t_k
        self._publish_clock()
        self._publish_state()

    # ------------------------------------------------------------------ the step
    def _integrate(self) -> None:
        v = self.values
        self.tau_applied = self.tau.copy()
        try:
            nxt = step(self.robot, self.state, self.tau_applied, self.wrench, v.dt, v.integrator, v.substeps)
        except HicError as exc:
            self._stop(3, f"step failed: {exc}")
            return
        vmax = float(np.abs(nxt.v).max()) if np.isfinite(nxt.v).all() else float("inf")
        if not (np.isfinite(nxt.q).all() and vmax <= v.max_joint_velocity):
            self._stop(3, f"runaway at t = {nxt.t:.4f} s: joint speed {vmax:.3g} rad/s exceeds "
                          f"max_joint_velocity {v.max_joint_velocity} (or the state is not finite); "
                          "simulation stopped")
            return
        self.state = nxt
        self.k += 1
        self.state = SimState(self.k * v.dt, nxt.q, nxt.v)  # no drift from summing dt
        if v.duration > 0 and self.state.t >= v.duration - 1e-9:
            if not self.lockstep:  # (lockstep: _advance publishes the last state)
                self._take_wrench(self.k, wait=False)
                self._publish_clock()
                self._publish_state()
            self._stop(0, f"reached duration {v.duration} s after {self.k} steps"
                          + (self._miss_report() if not self.lockstep else
                             f"; lockstep: {self.waited_wrench} steps waited for their /external_wrench"))

    def _stop(self, code: int, text: str) -> None:
        self.finished = code
        (self.get_logger().info if code == 0 else self.get_logger().error)(text)

    # ------------------------------------------------------------------ outputs
    def _ns(self, k: int) -> int:
        """t_k = k dt in integer nanoseconds (no drift from summing dt)."""
        return int(round(k * self.values.dt * 1e9))

    def _stamp_at(self, k: int) -> Time:
        return time_msg(self._ns(k))

    def _stamp(self) -> Time:
        return self._stamp_at(self.k)

    def _publish_clock(self) -> None:
        self._clock_msg.clock = self._stamp()
        self.clock_pub.publish(self._clock_msg)
        self._clock_k = self.k

    def _publish_state(self) -> None:
        """The measured wrench and the joint state for the current step."""
        self._publish_ft(self.k)
        self._publish_js()

    def _publish_ft(self, k: int) -> None:
        """/ft_sensor/wrench stamped t_k: the wrench of step k (self.wrench), plus noise."""
        w = self._ft_msg
        w.header.stamp = self._stamp_at(k)
        meas = self.wrench
        if self.values.wrench_noise > 0:
            meas = meas + self.rng.normal(0.0, self.values.wrench_noise, 6)
        fill_wrench(w.wrench, meas)
        self.ft_pub.publish(w)

    def _publish_js(self) -> None:
        js = self._js_msg  # one message object, refilled
        js.header.stamp = self._stamp()
        js.position = _f64(self.state.q)
        js.velocity = _f64(self.state.v)
        js.effort = _f64(self.tau_applied)
        self.js_pub.publish(js)
        if self.lockstep:
            self.awaiting = True
            self.sent_wall = self._now_wall()

    def _now_wall(self) -> float:
        return self._wall.now().nanoseconds * 1e-9


def main(args: list[str] | None = None) -> None:
    """Exit code: 0 at ``duration``, 3 on a runaway, 2 on a bad parameter."""
    raise SystemExit(run_node("hic_sim", HicSimNode, args, until=lambda node: node.finished))
