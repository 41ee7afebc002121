"""The ``hic_controller`` node: /joint_states + /ft_sensor/wrench in, efforts + HicStatus out.

One control cycle per JointState (mapped by joint name, never by index). In sim time the
cycle waits (briefly) for the wrench stamped at the same time, so lockstep runs are exact.
Every gain is a parameter, validated as a whole before it is accepted; a refused value keeps
the old one and says why. Faults (stale or malformed input, singular posture, saturation,
runaway) are flagged in the status every cycle and logged once when they start and end.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from hic_common.errors import ConfigError
from hic_common.msgutil import JointIndex, nanoseconds, wrench_to_array
from hic_common.msgutil import f64 as _f64
from hic_common.msgutil import seconds as _stamp
from hic_common.node import run_node
from hic_common.profiling import loop_starts, timed
from hic_common.qos import DEEP_RELIABLE, INPUT, STATUS, VIEW
from hic_common.robot_source import ROBOT_SCHEMA, resolve_robot
from hic_common.ros_params import NodeParameters, ParameterizedNode, early_values
from hic_common.schema import ParamValues
from hic_msgs.msg import HicStatus

from .controller import HicController, SafetyOptions
from .cycle import ControlCycle, InputAges
from .fault_log import FaultLog, report_cycle
from .law import HicLaw, Reference
from .parameters import SCHEMA, build_safety, checked_law, default_gains, schedule_of, sizes_of, warm_up
from .status import fill_status
from .target_inputs import TargetInputs

SYNC_WATCHDOG_PERIOD = 0.005  # [s] wall clock: how often a cycle waiting for its wrench is checked
MAX_PENDING = 8  # states waiting for their wrench at most (more only with stray publishers: the oldest runs)
STALE_WATCHDOG_PERIOD = 0.02  # [s] node clock (sim time under use_sim_time): how often inputs are aged
RAMP_DOWN_PERIOD = 0.001  # [s] wall clock: a fault's ramp of the efforts to zero, one step per period


class HicControllerNode(ParameterizedNode, Node):
    """Hierarchical Impedance Controller as a ROS 2 node (see module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("hic_controller", **kwargs)
        self.robot, self.urdf = resolve_robot(self, early_values(self, ROBOT_SCHEMA))
        robot_name = self.robot.name
        # declared and validated at start (HicError: exit 2) and on every set (refused: the old values stay)
        self.params: NodeParameters[tuple[HicLaw, SafetyOptions]] = NodeParameters(
            self, SCHEMA, defaults=default_gains(robot_name, self.robot.dim, self.robot.nv),
            sizes=sizes_of(self.robot),
            check=lambda values: (checked_law(self.robot, values, values.control_period),
                                  build_safety(self.robot, values)),
            on_change=self._on_parameters)
        self.ctrl = HicController(self.robot, *self.params.built, schedule_of(self.robot, self.values))
        if self.values.joint_targets:
            self.ctrl.set_joint_targets(np.array(self.values.joint_targets))
        self._warm_up()

        self.cycle = ControlCycle(self.ctrl, self.values.stale_action)  # the cycle's rules (hic_controller.cycle)
        self.faults = FaultLog(self.get_logger())
        self.wrench = np.zeros(6)
        self.wrench_stamp: float | None = None
        self._wrench_ns: int | None = None
        self.ages = InputAges()  # arrivals on the node clock (sim time under use_sim_time)
        self._last_stamp = None  # header stamp of the last state cycled
        self._status_faults = 0  # FaultLog.changes when the last status went out (status_every)
        # states awaiting the wrench stamped like them: stamp [ns] -> (state, mapped q and v, wall time of
        # arrival [s]). More than one only when a second publisher (a stray script, a replay) mixes its
        # states in: each waits for its own wrench, none displaces another (the awaited one is never lost).
        self.pending: dict[int, tuple[JointState, tuple[np.ndarray, np.ndarray], float]] = {}
        self.rejected = False
        self.stale = False
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._joints = JointIndex(self.robot.joint_names)  # /joint_states by name
        self._cycle_flags = (False, False, False)  # effort rate limited, joint limit active, clamped
        self._guard_acting = False

        self._effort_msg = Float64MultiArray()
        self._effort_msg.layout.dim = [MultiArrayDimension(label="joints", size=self.robot.nv, stride=self.robot.nv)]
        self._status_msg = HicStatus(task=self.robot.task.value, joint_names=list(self.robot.joint_names))
        # relative names: in a namespace (one controller per arm) /<ns>/effort_controller/commands, as two
        # JointGroupEffortControllers; /joint_states is the robot's, shared (a joint_state_broadcaster's)
        self.effort_pub = self.create_publisher(Float64MultiArray, "effort_controller/commands", DEEP_RELIABLE)
        self.status_pub = self.create_publisher(HicStatus, "~/status", STATUS)
        # the same status, every view_every cycles, best effort: what a viewer reads instead of the 1 kHz topics
        # (a reader of those makes every state and status go to one more reader on the loop's critical path)
        self.view_pub = self.create_publisher(HicStatus, "~/status_view", VIEW)
        self._q_last: np.ndarray | None = None
        self.joint_state_sub = self.create_subscription(JointState, "/joint_states", self._on_joint_state,
                                                        INPUT)
        self.create_subscription(WrenchStamped, "ft_sensor/wrench", self._on_wrench, INPUT)
        self.targets = TargetInputs(self, lambda: self.ctrl, lambda: self.values.joint_targets, self._reject_input)
        self._setup_point_inputs()
        self._ramp_timer = self.create_timer(RAMP_DOWN_PERIOD, self._ramp_down_tick, clock=self._wall)
        self._ramp_timer.cancel()  # runs only while a fault ramps the efforts to zero
        self.create_timer(SYNC_WATCHDOG_PERIOD, self._sync_watchdog, clock=self._wall)
        self.create_timer(STALE_WATCHDOG_PERIOD, self._stale_watchdog)  # node clock
        self.get_logger().info(
            f"robot {robot_name} ({self.robot.nv} joints), frame {self.robot.ee_frame}, task "
            f"{self.robot.task.value}, mode {self.values.mode}")

    def _setup_point_inputs(self) -> None:
        """The impedance points' external force: a wrench topic per point, or the external joint torques; each
        synchronised with the joint state like ft_sensor/wrench (a lockstep cycle waits for its stamp)."""
        law, v = self.law, self.values
        n = len(law.points)
        self.point_wrenches: list[np.ndarray] | None = None
        self.tau_ext: np.ndarray | None = None
        self._point_stamps: list[int | None] = []  # newest stamp [ns] of each synchronised point input
        self._point_topics: list[str] = []  # their resolved names
        if not n:
            return
        self._status_msg.point_names = [p.name for p in law.points]
        self._status_msg.point_dims = [p.dim for p in law.points]
        if v.point_force_source == "wrench":
            topics = list(v.point_wrench_topics) or [f"ft_sensor/{p.frame}/wrench" for p in law.points]
            if len(topics) != n:
                raise ConfigError("point_wrench_topics", f"expected {n} topics (one per point), got {len(topics)}")
            self.point_wrenches = [np.zeros(6) for _ in range(n)]
            self._point_stamps = [None] * n
            self._point_topics = [self.create_subscription(WrenchStamped, topic, lambda m, i=i: self._on_point_wrench(
                i, m), INPUT).topic_name for i, topic in enumerate(topics)]
        else:
            self._point_stamps = [None]
            self._point_topics = [self.create_subscription(JointState, "external_joint_torques",
                                                           self._on_external_torques, INPUT).topic_name]
        self.ages = InputAges(self._point_topics, v.point_force_source)

    def _on_point_wrench(self, i: int, msg: WrenchStamped) -> None:
        w = wrench_to_array(msg.wrench)
        bad = self.ctrl.options.wrench.implausible(w)
        if bad:
            self._reject_input(f"point {self.law.points[i].name} wrench: {bad}")
            return
        self.point_wrenches[i] = w
        self._point_input_arrived(i, msg.header.stamp)

    def _on_external_torques(self, msg: JointState) -> None:
        names = self.robot.joint_names
        if len(msg.name) != len(msg.effort):
            self._reject_input(f"external_joint_torques: {len(msg.name)} names for {len(msg.effort)} efforts")
            return
        index = {name: i for i, name in enumerate(msg.name)}
        missing = [j for j in names if j not in index]
        if missing:
            self._reject_input(f"external_joint_torques: joints {missing} missing (by name, as /joint_states)")
            return
        tau = np.array([msg.effort[index[j]] for j in names], dtype=float)
        if not np.isfinite(tau).all():
            self._reject_input("external_joint_torques: NaN or inf")
            return
        self.tau_ext = tau
        self._point_input_arrived(0, msg.header.stamp)

    def _point_input_arrived(self, i: int, stamp) -> None:
        self._point_stamps[i] = nanoseconds(stamp)
        self.ages.point_arrived(i, self._now_node())
        if self.pending:
            ready = self._inputs_ns()
            self._run_pending(lambda k, _wall: ready is not None and k <= ready)

    def _inputs_ns(self) -> int | None:
        """The stamp [ns] up to which every synchronised input (the wrench, the points') is in; None: none yet."""
        stamps = [s for s in (self._wrench_ns, *self._point_stamps) if s is not None]
        return min(stamps) if stamps else None

    def _warm_up(self) -> None:
        """Run the law once before subscribing (:func:`~hic_controller.parameters.warm_up`), not while a lockstep
        simulator waits for the first command (it re-sends state 0 after ``resend_after``: the bag would hold
        copies of it)."""
        warm_up(self.robot, self.values)

    # ------------------------------------------------------------------ parameters
    @property
    def parameter_revision(self) -> int:
        """Accepted parameter changes since start (HicStatus.parameter_revision: ``hic check`` replays them)."""
        return self.params.revision

    @property
    def law(self) -> HicLaw:
        return self.ctrl.law

    @property
    def ref(self) -> Reference | None:
        return self.ctrl.ref

    def _on_parameters(self, old: ParamValues, new: ParamValues, built: tuple[HicLaw, SafetyOptions]) -> None:
        self.ctrl.reconfigure(*built)
        self.cycle.stale_action = new.stale_action
        if new.joint_targets != old.joint_targets and new.joint_targets:
            self.ctrl.set_joint_targets(np.array(new.joint_targets))

    # ------------------------------------------------------------------ inputs
    def _on_wrench(self, msg: WrenchStamped) -> None:
        w = wrench_to_array(msg.wrench)
        bad = self.ctrl.options.wrench.implausible(w)
        if bad:
            self.faults.set("input rejected", True, bad)
            self.rejected = True
            return
        self.wrench = w
        self.wrench_stamp = _stamp(msg.header.stamp)
        self._wrench_ns = nanoseconds(msg.header.stamp)
        self.ages.wrench_arrived(self._now_node())
        if self.pending:
            arrived = self._inputs_ns() if self._point_stamps else self._wrench_ns
            self._run_pending(lambda stamp, _wall: arrived is not None and stamp <= arrived)

    @timed("map joints")
    def _map_joints(self, msg: JointState) -> tuple[np.ndarray, np.ndarray] | str:
        return self._joints.positions_velocities(msg)

    def _on_joint_state(self, msg: JointState) -> None:
        now = self._now_node()
        self.ages.state_arrived(now)
        mapped = self._map_joints(msg)
        if isinstance(mapped, str):  # rejected at once: a malformed state waits for nothing
            self._reject_input(mapped)
            return
        stamp = _stamp(msg.header.stamp)
        sim_time = self.use_sim_time_active()
        if sim_time and 0.0 < now < stamp - self.values.input_timeout:
            # on sim time the clock is the simulator's: a state stamped ahead of it by more than
            # input_timeout is not the simulator's (a stray script, a replay of another run)
            self._reject_input(f"joint state stamped {stamp:.3f} s, more than input_timeout "
                               f"{self.values.input_timeout} s ahead of the clock")
            return
        sync = self.values.wrench_sync_timeout
        ready = self._inputs_ns() if self._point_stamps else self._wrench_ns
        if sim_time and sync > 0 and ready is not None and ready < nanoseconds(msg.header.stamp):
            if len(self.pending) >= MAX_PENDING:  # never a growing backlog: the oldest runs now
                oldest = min(self.pending)
                self._run_pending(lambda k, _wall: k == oldest)
            key = nanoseconds(msg.header.stamp)
            wall = self.pending[key][2] if key in self.pending else self._now_wall()  # a re-send waits no longer
            self.pending[key] = (msg, mapped, wall)
            return  # the wrench for this stamp is on its way: _on_wrench or the watchdog runs it
        self._cycle(msg, mapped)

    def _reject_input(self, reason: str) -> None:
        """A message not used (a state, a target, a feed-forward): flagged, and said at once in a status
        without a cycle (a rejected state's stamp is not trusted either); the next good cycle clears the flag."""
        self.rejected = True
        self.faults.set("input rejected", True, reason)
        self._publish_status_now()

    def _run_pending(self, due) -> None:
        """Cycle the pending states for which ``due(stamp_ns, arrival_wall)`` holds, oldest stamp first."""
        for stamp in sorted(k for k, (_m, _q, wall) in self.pending.items() if due(k, wall)):
            msg, mapped, _wall = self.pending.pop(stamp)
            self._cycle(msg, mapped)

    def use_sim_time_active(self) -> bool:
        return bool(self.get_parameter("use_sim_time").value)

    # ------------------------------------------------------------------ the cycle
    def _cycle(self, msg: JointState, mapped: tuple[np.ndarray, np.ndarray]) -> None:
        """One cycle of the rules (:class:`~hic_controller.cycle.ControlCycle`): the command out first, then the
        guard's probe, the faults and the status."""
        cycle = self.cycle
        if cycle.cycles == 0:
            loop_starts()
        self._last_stamp = msg.header.stamp
        self.rejected = False
        self.faults.set("input rejected", False)
        q, v = mapped
        if not self._ramp_timer.is_canceled():
            self._ramp_timer.cancel()  # a cycle again: the ramp to zero ends, the rate limit goes on
        t = _stamp(msg.header.stamp)
        out = cycle.run(t, q, v, self.wrench, self.point_wrenches, self.tau_ext, stale=self._input_stale(),
                        age=self._age(t))
        if out.tau is None or out.failure:  # the input refused (nothing sent), or the law failed: said
            self._guard_acting = report_cycle(self.faults, out, self.ctrl.guard, self._guard_acting, self.ctrl.tank)
        if out.tau is None:
            self._publish_status(msg.header.stamp, None)
            return
        if out.failure:
            self._publish_effort(out.tau)
            self._publish_status(msg.header.stamp, None, out.tau)
            return
        self._publish_effort(out.tau, nanoseconds(msg.header.stamp))
        # the command is out: the bookkeeping after it (it is not the robot's latency)
        cycle.finish()  # the stability guard's probe, the statistics
        self._cycle_flags = (out.rate_limited, out.joint_limit_active, out.joint_limit_clamped)
        self._guard_acting = report_cycle(self.faults, out, self.ctrl.guard, self._guard_acting, self.ctrl.tank)
        result, tau = out.result, out.tau
        every = self.values.status_every
        faults = self.faults.changes
        self._q_last = q
        view = self.values.view_every
        if cycle.cycles % every == 0 or faults != self._status_faults:
            self._status_faults = faults
            self._publish_status(msg.header.stamp, result, tau)
            if view and cycle.cycles % view == 0:
                self.view_pub.publish(self._status_msg)
        elif view and cycle.cycles % view == 0:
            self._publish_status(msg.header.stamp, result, tau, self.view_pub)

    def _input_stale(self) -> bool:
        reason = self.ages.stale(self._now_node(), self.values.input_timeout)
        self.stale = bool(reason)
        self.faults.set("input stale", self.stale, reason)
        return self.stale

    @timed("sync watchdog")
    def _sync_watchdog(self) -> None:
        if self.pending:  # the wrench did not come: run with the latest one
            now, timeout = self._now_wall(), self.values.wrench_sync_timeout
            self._run_pending(lambda _stamp, wall: now - wall > timeout)

    @timed("stale watchdog")
    def _stale_watchdog(self) -> None:
        """Stale input, on the node's clock: a paused lockstep simulation is not a stale robot; and more
        than one publisher on /joint_states (a second simulator, a bag replay, a test script)."""
        pubs = self.joint_state_sub.get_publisher_count()  # matched writers: a counter, no graph query
        self.faults.set("intruder", pubs > 1, f"{pubs} publishers on /joint_states (expected 1, the robot's): "
                                              "another simulator or a replay on this domain mixes its states in")
        timeout = self.values.input_timeout
        if self.ages.states_stale(self._now_node(), timeout):
            if not self.stale:
                self.stale = True
                self.faults.set("input stale", True, f"no joint state for more than input_timeout {timeout} s")
                if self.values.stale_action != "hold" and not self.cycle.stopped:  # (brake: no state to brake with)
                    self._start_ramp_down()
                self._publish_status_now()
        elif self.ages.state is not None and self.stale:  # states flow again: stale only if another input is
            self._input_stale()

    def _start_ramp_down(self) -> None:
        """Zero efforts without a cycle to carry them: at once without a rate limit, else a ramp on the
        wall clock (RAMP_DOWN_PERIOD steps of max_effort_rate·period) until zero or the next cycle."""
        self._ramp_down_tick()
        if self.ctrl.tau_prev.any():
            self._ramp_timer.reset()

    def _ramp_down_tick(self) -> None:
        tau = self.cycle.ramp_down(RAMP_DOWN_PERIOD)  # one rate-limited step towards zero
        self._publish_effort(tau)
        if not tau.any():
            self._ramp_timer.cancel()

    def _now_wall(self) -> float:
        return self._wall.now().nanoseconds * 1e-9

    def _age(self, stamp: float) -> float:
        """How old a state stamped ``stamp`` [s] is now on the node's clock [s] (the brake is set for the loop's
        lag): 0 where the two clocks cannot be compared (an age beyond input_timeout: a state stamped on another
        clock than this node's, say the simulator's time with use_sim_time off)."""
        age = self._now_node() - stamp
        return age if 0.0 < age <= self.values.input_timeout else 0.0

    def _now_node(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # ------------------------------------------------------------------ outputs
    @timed("publish effort")
    def _publish_effort(self, tau: np.ndarray, answers: int | None = None) -> None:
        """Efforts in ``joints`` order. ``answers``: the stamp [ns] of the JointState they answer, in the
        dimension's label (``joints@<ns>``; a JointGroupEffortController ignores the layout): a lockstep
        simulator steps only on the command for the state it awaits, and knows a stray one for what it is."""
        msg = self._effort_msg  # one message object, refilled: construction costs more than the data
        msg.data = _f64(tau)
        msg.layout.dim[0].label = "joints" if answers is None else f"joints@{answers}"
        self.effort_pub.publish(msg)

    def _publish_status_now(self) -> None:
        """A status without a cycle (a rejected or missing input): stamped like the last state cycled (the
        time of the newest data it reports on; a rejected state's stamp is not to be trusted), or with the
        node's clock before the first."""
        self._publish_status(self._last_stamp if self._last_stamp is not None else self.get_clock().now().to_msg(),
                             None)

    @timed("publish status")
    def _publish_status(self, stamp, r, tau: np.ndarray | None = None, pub=None) -> None:
        """The HicStatus of a cycle's result ``r`` (None: a status without a cycle), stamped ``stamp``
        (builtin_interfaces/Time: the state it reports on)."""
        s = fill_status(self._status_msg, stamp, r, tau, mode=self.values.mode, revision=self.parameter_revision,
                        flags=self._cycle_flags, cycle=self.cycle, faults=self.faults, stale=self.stale,
                        rejected=self.rejected, q=self._q_last)
        (pub or self.status_pub).publish(s)


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node("hic_controller", HicControllerNode, args))
