"""The ``hic_robot`` node: the controller inside its robot's loop, one process (see :mod:`hic_robot.loop`).

The loop thread reads the robot, runs the controller's cycle and writes the torque; this node is its ROS side
and never blocks it: the controller's parameters under the same names and rules (live, with the same gain
ramps: ``hic param`` works on it), handed to the loop between cycles; ``/joint_states``, the efforts on
``effort_controller/commands``, ``/clock``, the measured wrench and ``~/status`` (every ``status_every``
cycles) published from the loop's records; ``bag`` recording every cycle from inside the process.
"""

from __future__ import annotations

import collections
import copy
import functools
import math
import os
import pathlib
import threading
import time
from typing import Any

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout, String

from hic_common.errors import ConfigError
from hic_common.model import build_robot
from hic_common.msgutil import contacts_msg, f64, fill_wrench, time_msg, wrench_to_array
from hic_common.node import run_node
from hic_common.qos import DEEP_RELIABLE, LATCHED, STATUS, VIEW
from hic_common.robot_source import ROBOT_DESCRIPTION_TOPIC, ROBOT_SCHEMA, description_of, resolve_robot
from hic_common.ros_params import NodeParameters, ParameterizedNode, early_values
from hic_controller.controller import HicController, SafetyOptions
from hic_controller.cycle import ControlCycle, InputAges
from hic_controller.fault_log import FaultLog, report_cycle
from hic_controller.law import HicLaw
from hic_controller.parameters import build_safety, checked_law, default_gains, schedule_of, sizes_of, warm_up
from hic_controller.status import fill_status
from hic_controller.target_inputs import TargetInputs
from hic_msgs.msg import HicStatus
from hic_sim.disturbance import Disturbance
from hic_sim.parameters import FR3_HOME
from hic_sim.scene import SCENE_PARAMS

from .franka import ARM_MISSED_LIMIT, FrankaInterface, RobotUnavailable, SimulatedRobot, collision_of, free_loopback
from .franka import PERIOD as FRANKA_PERIOD
from .interface import MujocoInterface, PinocchioInterface
from .loop import CycleRecord, RobotLoop, WorkCost
from .parameters import NODE, SCHEMA
from .recording import CycleBag
from .transport import choose_transport

DRAIN_PERIOD = 0.005  # [s] wall clock: how often the ROS side takes the loop's records
GATE_WAIT = 0.002  # [s] the ROS side waits at most this long for the loop's quiet window
SIM_HAND_FRAME = "fr3_hand"  # the simulated FR3's hand frame (franky-sim's hand body)


def status_keep(values) -> int:
    """How many of the newest records the ROS side keeps: enough to hold one with a status."""
    return max(2, values.status_every + 1)


def loop_period(values) -> float:
    """The period [s] the loop samples at: the robot's 1 ms (franka), else ``dt`` (the impedances are checked
    renderable at it; the controller's own control_period is for a controller on its own)."""
    return FRANKA_PERIOD if values.interface == "franka" else values.dt


class HicRobotNode(ParameterizedNode, Node):
    """The one-process loop's ROS side (see the module)."""

    def __init__(self, transport_note: str = "", **kwargs: Any) -> None:
        super().__init__(NODE, **kwargs)
        if transport_note:  # what main() chose before rclpy.init (hic_robot.transport)
            self.get_logger().info(transport_note)
        robot_values = early_values(self, ROBOT_SCHEMA)
        self.robot, urdf = resolve_robot(self, robot_values)
        robot = self.robot
        self.params: NodeParameters[tuple[HicLaw, SafetyOptions]] = NodeParameters(
            self, SCHEMA, defaults=default_gains(robot.name, robot.dim, robot.nv), sizes=sizes_of(robot),
            check=lambda values: (checked_law(robot, values, loop_period(values)), build_safety(robot, values)),
            on_change=self._on_parameters)
        v = self.values
        self.ctrl = HicController(robot, *self.params.built, schedule_of(robot, v))
        if v.joint_targets:
            self.ctrl.set_joint_targets(np.array(v.joint_targets))
        warm_up(robot, v)  # the kernel compiled (or loaded) now, not in the loop's first cycle
        self.cycle = ControlCycle(self.ctrl, v.stale_action)
        self.faults = FaultLog(self.get_logger())
        self.ages = InputAges()  # wrench_source topic: the wrench's arrivals [s, monotonic]
        self._guard_acting = False
        self.simulator = None  # robot_ip sim: the simulated robot's process
        self.interface = self._interface(v, robot_values, urdf)
        # a robot that keeps its own clock (a Franka): its periods and the missed ones go into every status
        self._robot_clock = self.interface if isinstance(self.interface, FrankaInterface) else None
        pacing = "robot" if v.interface == "franka" else v.pacing  # a real arm paces the loop
        self.loop = RobotLoop(self.interface, self.cycle, pacing, on_cycle=self._in_loop,
                              stale=self._wrench_stale if v.wrench_source == "topic" else None,
                              priority=v.realtime_priority if pacing != "fast" else 0,
                              idle=self._publish_some if pacing != "fast" else None)
        self._status_every = v.status_every
        self._revision = 0  # the parameter changes the loop has applied

        self._names = list(robot.joint_names)
        self._layout = MultiArrayLayout(dim=[MultiArrayDimension(label="joints", size=robot.nv, stride=robot.nv)])
        self._told_priority = False
        self.js_pub = self.create_publisher(JointState, "/joint_states", DEEP_RELIABLE)
        self.effort_pub = self.create_publisher(Float64MultiArray, "effort_controller/commands", DEEP_RELIABLE)
        self.ft_pub = self.create_publisher(WrenchStamped, "ft_sensor/wrench", DEEP_RELIABLE)
        self.clock_pub = self.create_publisher(ClockMsg, "/clock", DEEP_RELIABLE)
        self.status_pub = self.create_publisher(HicStatus, "~/status", STATUS)
        self.view_pub = self.create_publisher(HicStatus, "~/status_view", VIEW)  # hic view's (view_every)
        self.contacts_pub = None  # the MuJoCo interface's contact points (contacts_every cycles), as hic_sim's
        if v.interface == "mujoco" and v.contacts_every > 0:
            from hic_msgs.msg import Contacts

            self.contacts_pub = self.create_publisher(Contacts, "contacts", DEEP_RELIABLE)
        self.description_pub = self.create_publisher(String, ROBOT_DESCRIPTION_TOPIC, LATCHED)
        self.description_pub.publish(String(data=urdf))
        self.status_topic = self.status_pub.topic_name
        self.targets = TargetInputs(self, lambda: self.ctrl, lambda: self.values.joint_targets, self._reject,
                                    apply=self.loop.submit)  # applied between two cycles
        self.bag: CycleBag | None = None
        if v.bag:
            self.bag = self._open_bag(pathlib.Path(v.bag), urdf)
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(DRAIN_PERIOD, self._drain, clock=self._wall)
        self.exit_code: int | None = None
        self.get_logger().info(f"robot {robot.name} ({robot.nv} joints), interface {v.interface}, pacing {v.pacing}, "
                               f"dt {v.dt} s, mode {v.mode}" + (f", recording {v.bag}" if v.bag else ""))
        self._recent: collections.deque[CycleRecord] = collections.deque(maxlen=status_keep(self.values))
        self._pending: collections.deque = collections.deque()  # (publisher, message) of the record going out
        self._publish_cost = WorkCost()  # one publish [s]: begun only while the window has that long left
        self._publisher = threading.Thread(target=self._publish_records, name="hic_robot_publish", daemon=True)
        self._started = False  # the loop starts at the first drain, once run_node has frozen what exists (gc)

    # ------------------------------------------------------------------ set-up
    def _interface(self, v, robot_values, urdf):
        """The robot behind the loop (``interface``): hic_sim's plant, or a Franka (connected now: a missing robot
        ends the node with exit 2 before any loop starts)."""
        robot = self.robot
        if v.interface in ("pinocchio", "mujoco"):
            if v.wrench_source == "robot":
                raise ConfigError("wrench_source", f"{v.interface}: the simulated arm's own sensor is the "
                                                   "disturbance itself: use config (in-process) or topic")
            for key in SCENE_PARAMS:
                if getattr(v, key) and v.interface != "mujoco":
                    raise ConfigError(key, "the scene needs interface mujoco (the pinocchio plant has no contact)")
            desc = description_of(robot_values, urdf)
            plant = build_robot(desc)  # the plant: its own model and data
            q0 = np.array(v.initial_positions, dtype=float) if v.initial_positions else robot.default_q.copy()
            if q0.shape != (robot.nv,):
                raise ConfigError("initial_positions", f"expected {robot.nv} values, got {q0.size}")
            common = dict(frame_wrench=v.disturbance_apply_frame, point_frames=self.ctrl.law.point_frame_names,
                          point_source=v.point_force_source)
            if v.interface == "pinocchio":
                return PinocchioInterface(plant, q0, v.dt, self._wrench_source(v), v.integrator, v.substeps,
                                          v.duration, **common)
            return MujocoInterface(self._mujoco(v, desc, plant, q0), plant, q0, v.dt, self._wrench_source(v),
                                   v.substeps, v.duration, contacts_every=v.contacts_every, **common)
        return self._franka(v)

    def _mujoco(self, v, desc, plant, q0: np.ndarray):
        """hic_sim's MuJoCo engine for the description, with the scene (ConfigError: an arm that starts inside an
        object, a scene entry the simulator would refuse)."""
        from hic_sim.mujoco_engine import scene_plant

        mj = scene_plant(desc, plant, v, q0)
        self.get_logger().info(f"interface mujoco: MuJoCo {v.mujoco_integrator}, {len(v.scene_objects)} scene "
                               "objects")
        return mj

    def _franka(self, v) -> FrankaInterface:
        robot, log = self.robot, self.get_logger()
        if robot.nv != 7:
            raise ConfigError("joints", f"interface franka: a Franka moves 7 joints, the controller has {robot.nv}")
        if not v.gravity_by_robot:
            raise ConfigError("gravity_by_robot", "interface franka: the robot adds the gravity torque itself; set "
                                                  "gravity_by_robot: true (else the arm gets it twice)")
        if v.wrench_source == "config":
            raise ConfigError("wrench_source", "interface franka: a disturbance acts on the robot, not in this "
                                               "process: use robot (libfranka's estimate) or topic")
        if self.ctrl.law.points:
            raise ConfigError("points", "interface franka: impedance points are not supported yet (their inputs "
                                        "would come from the robot's joint torque estimate)")
        try:
            collision = collision_of(v.collision_torque_thresholds, v.collision_force_thresholds)
        except ValueError as exc:
            raise ConfigError("collision_torque_thresholds", str(exc)) from None
        address = v.robot_ip
        if v.robot_ip == "sim":
            address = free_loopback()
            q0 = v.initial_positions or FR3_HOME
            offset = self._hand_offset(v.disturbance_apply_frame or robot.ee_frame, np.array(q0, dtype=float))
            logfile = pathlib.Path(os.environ.get("ROS_LOG_DIR") or pathlib.Path.home() / ".ros" / "log") / (
                f"hic_franka_sim_{os.getpid()}.log")
            self.simulator = SimulatedRobot(address, q0, offset, self.get_namespace(), logfile, v.sim_joint_friction,
                                            v.sim_wrench_publishers)
            log.info(f"robot_ip sim: the simulated FR3 (franky-sim) at {address}, pid {self.simulator.pid}, log "
                     f"{logfile}")
            self.simulator.wait_ready()
        realtime = v.realtime_config == "enforce" or (v.realtime_config == "auto" and v.robot_ip != "sim")
        franka = FrankaInterface(address, realtime, collision, v.error_recovery,
                                 self._wrench_source(v) if v.wrench_source == "topic" else None, v.duration,
                                 max_missed=ARM_MISSED_LIMIT if v.robot_ip == "sim" else 0)  # an arm checks itself
        try:
            franka.connect()
        except RobotUnavailable:
            if self.simulator is not None:
                self.simulator.stop()
            raise
        if franka.recovered:
            log.warning(f"error_recovery: the robot was in Reflex with {franka.recovered}; libfranka's automatic "
                        "error recovery cleared it")
        log.info(f"franka: connected to {address} (realtime {'enforced' if realtime else 'ignored'}), torque "
                 "control at 1 kHz paced by the robot")
        return franka

    def _hand_offset(self, frame: str, q: np.ndarray) -> np.ndarray:
        """Where the simulated robot is pushed: ``frame``'s origin in the hand's frame [m] (the FR3's fr3_hand)."""
        model = self.robot.model
        if not model.existFrame(SIM_HAND_FRAME) or not model.existFrame(frame):
            raise ConfigError("robot_ip", f"robot_ip sim simulates franky-sim's FR3: the robot must be its URDF "
                                          f"(package://franky_sim/assets/fr3.urdf), with frames {SIM_HAND_FRAME} and "
                                          f"{frame}")
        p_hand, R_hand = self.robot.frame_pose(q, SIM_HAND_FRAME)
        p, _ = self.robot.frame_pose(q, frame)
        return R_hand.T @ (p - p_hand)

    def _wrench_source(self, v):
        if v.wrench_source == "topic":
            latest = [np.zeros(6)]

            def on_wrench(msg: WrenchStamped) -> None:
                latest[0] = wrench_to_array(msg.wrench)
                self.ages.wrench_arrived(time.monotonic())

            self.create_subscription(WrenchStamped, "external_wrench", on_wrench, DEEP_RELIABLE)
            return lambda _t: latest[0]
        return Disturbance(v.disturbance_profile, tuple(v.disturbance_force), tuple(v.disturbance_torque),
                           v.disturbance_start_time, v.disturbance_duration, v.disturbance_frequency,
                           v.disturbance_impulse_width)

    def _wrench_stale(self, _t: float) -> bool:
        """wrench_source topic: the newest /external_wrench older than input_timeout on the wall clock (none yet:
        not stale, as on the controller node); the fault said once when it starts and ends."""
        reason = self.ages.stale(time.monotonic(), self.values.input_timeout)
        self.faults.set("input stale", bool(reason), reason)
        return bool(reason)

    def _open_bag(self, path: pathlib.Path, urdf: str) -> CycleBag:
        ns = self.get_namespace().rstrip("/")
        self._bag_topics = {"effort": f"{ns}/effort_controller/commands",
                            "ft": f"{ns}/ft_sensor/wrench", "status": self.status_topic, "clock": "/clock",
                            "applied": f"{ns}/external_wrench", "contacts": f"{ns}/contacts"}
        self._bag_applied = self.values.interface != "franka"  # a robot's applied wrench is known to nobody
        contacts = self.contacts_pub is not None
        topics = {"/joint_states": "sensor_msgs/msg/JointState",
                  self._bag_topics["effort"]: "std_msgs/msg/Float64MultiArray",
                  self._bag_topics["ft"]: "geometry_msgs/msg/WrenchStamped",
                  **({self._bag_topics["applied"]: "geometry_msgs/msg/WrenchStamped"} if self._bag_applied else {}),
                  **({self._bag_topics["contacts"]: "hic_msgs/msg/Contacts"} if contacts else {}),
                  self.status_topic: "hic_msgs/msg/HicStatus", "/clock": "rosgraph_msgs/msg/Clock",
                  "/parameter_events": "rcl_interfaces/msg/ParameterEvent",
                  ROBOT_DESCRIPTION_TOPIC: "std_msgs/msg/String"}
        bag = CycleBag(path, self.loop.tap(), topics, self._bag_messages, may_work=self.loop.quiet,
                       wait=self.loop.wait_window, priority=max(self.loop.priority - 1, 0))
        names = [n for n in self.list_parameters([], 0).names]
        bag.add_parameters(self.get_fully_qualified_name().strip("/"),
                           {p.name: p.value for p in self.get_parameters(names)})
        bag.extra.append((ROBOT_DESCRIPTION_TOPIC, String(data=urdf), 0))
        return bag

    # ------------------------------------------------------------------ in the loop (keep it short)
    def _in_loop(self, rec: CycleRecord) -> HicStatus | None:
        """After the torque is out: the faults the cycle starts or clears (as on the controller node), the status
        every status_every cycles (and at once when a fault changes). A refused input is said in this cycle's
        status; the next good cycle clears it, as on the controller node."""
        out = rec.out
        changes = self.faults.changes
        self._guard_acting = report_cycle(self.faults, out, self.ctrl.guard, self._guard_acting, self.ctrl.tank)
        rejected = "input rejected" in self.faults.active
        status = None
        if self.cycle.cycles % self._status_every == 0 or changes != self.faults.changes:
            status = fill_status(self._status_template(), time_msg(int(round(rec.state.t * 1e9))), out.result,
                                 out.tau, mode=self.values.mode, revision=self._revision,
                                 flags=(out.rate_limited, out.joint_limit_active, out.joint_limit_clamped),
                                 cycle=self.cycle, faults=self.faults, stale=out.stale, rejected=rejected,
                                 q=rec.state.q)
            if self._robot_clock is not None:
                status.robot_periods, status.robot_periods_missed = self._robot_clock.elapsed, self._robot_clock.missed
        if rejected and out.tau is not None:
            self.faults.set("input rejected", False)
        return status

    def _reject(self, reason: str) -> None:
        """A target message refused: flagged (input_rejected, logged once) by the loop's next cycle."""
        self.loop.submit(lambda: self.faults.set("input rejected", True, reason))

    def _status_template(self) -> HicStatus:
        law = self.ctrl.law
        st = HicStatus(task=self.robot.task.value, joint_names=list(self.robot.joint_names))
        if law.points:
            st.point_names = [p.name for p in law.points]
            st.point_dims = [p.dim for p in law.points]
        return st

    # ------------------------------------------------------------------ the ROS side
    def _on_parameters(self, old, new, built) -> None:
        revision = self.params.revision  # this change's (counted already): statuses say it once the loop applied it

        def apply() -> None:
            self._revision = revision
            self.ctrl.reconfigure(*built)
            self.cycle.stale_action = new.stale_action
            if new.joint_targets != old.joint_targets and new.joint_targets:
                self.ctrl.set_joint_targets(np.array(new.joint_targets))
            self._status_every = new.status_every

        self.loop.submit(apply)
        if self.bag is not None:
            from rcl_interfaces.msg import ParameterEvent

            changed = [p.to_parameter_msg() for p in self._changed(old, new)]
            t = int(round(self.loop.t * 1e9))
            self.bag.extra.append(("/parameter_events", ParameterEvent(node=self.get_fully_qualified_name(),
                                                                       changed_parameters=changed), t))

    def _changed(self, old, new):
        from rclpy.parameter import Parameter

        return [Parameter(n, value=list(getattr(new, n)) if isinstance(getattr(new, n), tuple) else getattr(new, n))
                for n in SCHEMA.names if getattr(old, n) != getattr(new, n)]

    def _messages(self, rec: CycleRecord):
        """The ROS messages of one cycle: its stamp, the joint state, the effort, the measured wrench."""
        stamp = time_msg(int(round(rec.state.t * 1e9)))
        js = JointState(name=self._names)
        js.header.stamp = stamp
        js.position, js.velocity = f64(rec.state.q), f64(rec.state.v)
        tau = rec.out.tau if rec.out.tau is not None else np.zeros(self.robot.nv)
        js.effort = f64(tau)
        eff = Float64MultiArray(layout=self._layout, data=f64(tau))
        ft = WrenchStamped()
        ft.header.stamp, ft.header.frame_id = stamp, "world"
        fill_wrench(ft.wrench, rec.state.wrench)
        return stamp, js, eff, ft

    def _bag_messages(self, rec: CycleRecord):
        stamp, js, eff, ft = self._messages(rec)
        ns = int(round(rec.state.t * 1e9))
        t = self._bag_topics
        out = [(t["clock"], ClockMsg(clock=stamp), ns), (t["ft"], ft, ns), ("/joint_states", js, ns),
               (t["effort"], eff, ns)]
        if self._bag_applied:
            applied = WrenchStamped()  # what the disturbance applied, where (as the disturbance node publishes it)
            applied.header.stamp, applied.header.frame_id = stamp, self.values.disturbance_apply_frame or "world"
            fill_wrench(applied.wrench, rec.state.applied if rec.state.applied is not None else np.zeros(6))
            out.append((t["applied"], applied, ns))
        if rec.state.contacts is not None:
            out.append((t["contacts"], contacts_msg(stamp, rec.state.contacts), ns))
        if rec.extra is not None:
            out.append((t["status"], rec.extra, ns))
        return out

    def _drain(self) -> None:
        """Start the loop (first call); say a refused priority; end the node once the loop has ended and every
        record is published. The records themselves go out from :meth:`_publish_records`' thread."""
        loop = self.loop
        if not self._started:
            self._started = True
            if self.bag is not None:
                self.bag.start()
            if loop.pacing == "fast":
                self._publisher.start()
            loop.start()
            return
        if loop.priority_note and not self._told_priority:  # the loop's thread could not take SCHED_FIFO
            self._told_priority = True
            self.get_logger().warning(f"realtime_priority {loop.priority} refused ({loop.priority_note}); the loop "
                                      "runs at normal scheduling")
        loop.collect()
        if loop.done.is_set() and not self._publisher.is_alive() and self.exit_code is None:
            self._publish_some(math.inf)  # what the loop's last windows left
            self._finish()

    def _publish_records(self) -> None:
        """pacing fast (no quiet windows): a thread of its own publishes what the loop did, until the loop has
        ended and every record is out."""
        loop = self.loop
        window = 0
        while True:
            window = loop.wait_window(window, DRAIN_PERIOD)
            self._publish_some(math.inf)
            if loop.done.is_set() and not loop.records and not self._pending:
                return

    def _publish_some(self, until: float) -> None:
        """Publish what the loop did (every ``publish_every``-th cycle's messages; the view's status every
        ``view_every``), one message at a time while a publish still fits before ``until`` [s, monotonic]. A
        realtime or robot-paced loop calls it in its own quiet window (``RobotLoop.idle``)."""
        records, pending, cost = self.loop.records, self._pending, self._publish_cost
        while pending or records:
            if time.monotonic() + cost.margin >= until:
                return
            begin = time.perf_counter()
            if pending:
                pub, msg = pending.popleft()
                pub.publish(msg)
            else:
                rec = records.popleft()  # the loop's very last record goes out whole: tools see where it ended
                pending.extend(self._to_publish(rec, final=self.loop.done.is_set() and not records))
            cost.took(time.perf_counter() - begin)

    def _to_publish(self, rec: CycleRecord, final: bool = False) -> list:
        """What of one record goes out over DDS: (publisher, message) pairs (``final``: all of it)."""
        self._recent.append(rec)
        out = []
        if rec.k % self.values.publish_every == 0 or final:
            stamp, js, eff, ft = self._messages(rec)
            if self.values.publish_clock:
                out.append((self.clock_pub, ClockMsg(clock=stamp)))
            out += [(self.ft_pub, ft), (self.js_pub, js), (self.effort_pub, eff)]
            if rec.extra is not None:
                out.append((self.status_pub, rec.extra))
        if rec.state.contacts is not None and self.contacts_pub is not None:  # (every contacts_every cycles)
            out.append((self.contacts_pub, contacts_msg(time_msg(int(round(rec.state.t * 1e9))),
                                                        rec.state.contacts)))
        view = self.values.view_every
        if view and rec.extra is not None and rec.k % view == 0:
            out.append((self.view_pub, rec.extra))
        return out

    def _finish(self) -> None:
        loop, log = self.loop, self.get_logger()
        last = self._say_robot_error(loop.error) if loop.error else ()
        if self.bag is not None:
            self.bag.close(last=last)
            lost = loop.stats.cycles - self.bag.written
            if self.bag.error or lost:
                log.error(f"bag {self.bag.path}: {self.bag.written} of {loop.stats.cycles} cycles written"
                          + (f" ({self.bag.error})" if self.bag.error else ""))
            else:
                log.info(f"bag {self.bag.path}: every cycle written ({self.bag.written})")
        st = loop.stats
        log.info(f"loop ended ({loop.error or self.interface.stop_reason}): {st.cycles} cycles, {st.missed} "
                 f"deadlines missed, read->write p50 {st.latency_percentile(50):.0f} us, "
                 f"p99 {st.latency_percentile(99):.0f} us, {st.wall:.3f} s of wall time")
        robot = self.interface
        if isinstance(robot, FrankaInterface):
            log.info(f"robot {robot.address}: {robot.elapsed} periods of 1 ms on its clock, {robot.missed} without a "
                     f"command in time ({100.0 * robot.answered:.2f} % answered), longest gap "
                     f"{robot.worst_gap * 1e3:.0f} ms")
            for t, gap, waited, since in robot.late:
                log.warning(f"robot {robot.address}: late read at t = {t:.3f} s: {gap * 1e3:.0f} ms on its clock "
                            f"since the last; the read waited {waited * 1e3:.1f} ms, called {since * 1e3:.1f} ms "
                            "after the last write")
        if loop.dropped:
            log.error(f"{loop.dropped} cycles' records were dropped before the ROS side published them (it fell "
                      "behind; the bag has every cycle)")
        self.exit_code = 1 if loop.error or (self.bag is not None and (self.bag.error or
                                                                         self.bag.written != st.cycles)) else 0

    def _say_robot_error(self, text: str) -> tuple:
        """The loop stopped on the robot's error (a reflex, the connection lost; the robot has stopped itself and
        no torque went out since): the robot's own words on the console and in one last ``~/status``, ``robot
        error`` among its faults. Returns that status as the bag's last message."""
        where = self.values.robot_ip if self.values.interface == "franka" else self.values.interface
        self.faults.error(f"robot error ({where}): {text}; the loop stopped, no torque sent since")
        last = next((r.extra for r in reversed(self._recent) if r.extra is not None), None)
        st = copy.copy(last) if last is not None else self._status_template()
        st.fault_message = f"robot error: {text}"
        st.faults_seen = [*st.faults_seen, "robot error"] if "robot error" not in st.faults_seen else st.faults_seen
        st.header.stamp = time_msg(int(round(self.loop.t * 1e9)))
        self.status_pub.publish(st)
        return ((self.status_topic, st, int(round(self.loop.t * 1e9))),)  # the bag's last message

    def executor_gate(self) -> None:
        """The ROS side's work (messages, parameter requests, the drain) waits for the loop's quiet window,
        at most GATE_WAIT."""
        loop = self.loop
        if not self._started or loop.done.is_set():
            return
        if not loop.quiet():
            loop.wait_window(loop.windows, GATE_WAIT)

    def destroy_node(self) -> None:
        self.loop.stop()
        if self.simulator is not None:
            self.simulator.stop()
        if self.exit_code is None and self.bag is not None:
            self.bag.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    note = choose_transport()  # before rclpy.init: the participant is made with it
    raise SystemExit(run_node(NODE, functools.partial(HicRobotNode, transport_note=note), args,
                              until=lambda node: node.exit_code))
