"""The ``hic_robot`` node: the controller inside its robot's loop (see :mod:`hic_robot.loop`), the ROS side.

The loop runs in a process of its own with no DDS participant (:mod:`hic_robot.loop_process`): it reads the
robot, runs the controller's cycle and writes the torque; this node is its ROS side and never blocks it: the
controller's parameters under the same names and rules (live, with the same gain ramps: ``hic param`` works
on it), checked here and handed to the loop between cycles; the target topics forwarded as they arrive;
``/external_wrench`` into shared memory; ``/joint_states``, the efforts on ``effort_controller/commands``,
``/clock``, the measured wrench and ``~/status`` published from the loop's records; ``bag`` recording every
cycle.
"""

from __future__ import annotations

import collections
import functools
import os
import pathlib
import subprocess
import sys
import threading
import time
from typing import Any

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from hic_common.errors import ConfigError, HicError
from hic_common.msgutil import wrench_to_array
from hic_common.node import run_node
from hic_common.qos import DEEP_RELIABLE, LATCHED, STATUS, VIEW
from hic_common.robot_source import ROBOT_DESCRIPTION_TOPIC, ROBOT_SCHEMA, resolve_robot
from hic_common.ros_params import NodeParameters, ParameterizedNode, early_values
from hic_controller.controller import SafetyOptions
from hic_controller.law import HicLaw
from hic_controller.parameters import build_safety, checked_law, default_gains, sizes_of
from hic_msgs.msg import HicStatus
from hic_sim.parameters import FR3_HOME
from hic_sim.scene import SCENE_PARAMS

from .channel import ChannelClosed, Receiver, SharedWrench, send_blocking
from .franka import RobotUnavailable, SimulatedRobot, collision_of, free_loopback
from .loop_process import loop_period, plain
from .parameters import NODE, SCHEMA
from .recording import CycleBag
from .transport import choose_transport

DRAIN_PERIOD = 0.005  # [s] wall clock: how often the node looks whether the loop has ended
READY_TIMEOUT = 120.0  # [s] the loop's process built (the model, the kernel loaded) and its robot connected
END_TIMEOUT = 10.0  # [s] at shutdown: the loop's process sends what is left and its summary within this
SIM_HAND_FRAME = "fr3_hand"  # the simulated FR3's hand frame (franky-sim's hand body)


# The loop's log lines by level, each level its own call site: rclpy refuses one site logging at two levels
# ("Logger severity cannot be changed between calls"), and it tells sites apart by function name, file, line
# and bytecode offset only — two lambdas on one line are one site to it. One function per level, one line each.
def _log_debug(log, text: str) -> None:
    log.debug(text)


def _log_info(log, text: str) -> None:
    log.info(text)


def _log_warning(log, text: str) -> None:
    log.warning(text)


def _log_error(log, text: str) -> None:
    log.error(text)


LOG_AT = {"debug": _log_debug, "info": _log_info, "warning": _log_warning, "error": _log_error}


def type_name(msg_type: type) -> str:
    """A message class's ROS type name, ``pkg/msg/Type`` (a bag's topic type)."""
    return f"{msg_type.__module__.split('.')[0]}/msg/{msg_type.__name__}"


class _Arrivals:
    """Counts the loop's records as they arrive; the bag's writer waits on it (no polling)."""

    def __init__(self) -> None:
        self.count = 0
        self._cv = threading.Condition()

    def arrived(self) -> None:
        with self._cv:
            self.count += 1
            self._cv.notify_all()

    def wait(self, after: int, timeout: float) -> int:
        with self._cv:
            self._cv.wait_for(lambda: self.count > after, timeout)
            return self.count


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
        self._started = False  # the loop starts at the first drain, once run_node has frozen what exists (gc)
        self.simulator = None  # robot_ip sim: the simulated robot's process
        self.shared = None  # wrench_source topic: the newest /external_wrench, for the loop's process
        self.loop_proc: subprocess.Popen | None = None
        self._cmd = -1  # the command pipe's write end
        self.exit_code: int | None = None
        self._summary: dict | None = None
        self._t_ns = 0  # the robot's time of the newest record [ns]
        self._bag_topics: dict[str, str] = {}  # a record's key -> the bag's topic for it
        address = self._check_interface(v)
        self.status_pub = self.create_publisher(HicStatus, "~/status", STATUS)
        self.status_topic = self.status_pub.topic_name
        self.pubs = {"joint_states": self.create_publisher(JointState, "/joint_states", DEEP_RELIABLE),
                     "effort": self.create_publisher(Float64MultiArray, "effort_controller/commands", DEEP_RELIABLE),
                     "ft": self.create_publisher(WrenchStamped, "ft_sensor/wrench", DEEP_RELIABLE),
                     "clock": self.create_publisher(ClockMsg, "/clock", DEEP_RELIABLE),
                     "status": self.status_pub,
                     "view": self.create_publisher(HicStatus, "~/status_view", VIEW)}  # hic view's (view_every)
        if v.interface == "mujoco" and v.contacts_every > 0:  # the contact points, as hic_sim's
            from hic_msgs.msg import Contacts

            self.pubs["contacts"] = self.create_publisher(Contacts, "contacts", DEEP_RELIABLE)
        self.description_pub = self.create_publisher(String, ROBOT_DESCRIPTION_TOPIC, LATCHED)
        self.description_pub.publish(String(data=urdf))
        if v.wrench_source == "topic":
            self.shared = SharedWrench()
            self.create_subscription(WrenchStamped, "external_wrench", self._on_wrench, DEEP_RELIABLE)
        self.arrivals = _Arrivals()
        self.handoff_failures = 0  # the loop's frames this side could not hand on (said once per cause)
        self._handoff_causes: set[str] = set()
        self.bag: CycleBag | None = None
        self._bag_queue: collections.deque = collections.deque()  # each cycle's (topic, bytes, stamp) for the bag
        try:
            self._start_loop_process(v, robot_values, urdf, address)
        except BaseException:
            self._stop_children()
            raise
        if v.bag:
            self.bag = self._open_bag(pathlib.Path(v.bag), urdf)
        self._reader = threading.Thread(target=self._read_records, name="hic_robot_records", daemon=True)
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(DRAIN_PERIOD, self._drain, clock=self._wall)
        self.get_logger().info(f"robot {robot.name} ({robot.nv} joints), interface {v.interface}, pacing {v.pacing}, "
                               f"dt {v.dt} s, mode {v.mode}" + (f", recording {v.bag}" if v.bag else ""))

    # ------------------------------------------------------------------ set-up
    def _check_interface(self, v) -> str:
        """What the interface needs, checked before anything starts; the robot's address (franka: the simulated
        robot started now for robot_ip sim), else ''."""
        robot = self.robot
        if v.interface in ("pinocchio", "mujoco"):
            if v.wrench_source == "robot":
                raise ConfigError("wrench_source", f"{v.interface}: the simulated arm's own sensor is the "
                                                   "disturbance itself: use config (in-process) or topic")
            for key in SCENE_PARAMS:
                if getattr(v, key) and v.interface != "mujoco":
                    raise ConfigError(key, "the scene needs interface mujoco (the pinocchio plant has no contact)")
            if v.initial_positions and len(v.initial_positions) != robot.nv:
                raise ConfigError("initial_positions", f"expected {robot.nv} values, got {len(v.initial_positions)}")
            return ""
        if robot.nv != 7:
            raise ConfigError("joints", f"interface franka: a Franka moves 7 joints, the controller has {robot.nv}")
        if not v.gravity_by_robot:
            raise ConfigError("gravity_by_robot", "interface franka: the robot adds the gravity torque itself; set "
                                                  "gravity_by_robot: true (else the arm gets it twice)")
        if v.wrench_source == "config":
            raise ConfigError("wrench_source", "interface franka: a disturbance acts on the robot, not in this "
                                               "process: use robot (libfranka's estimate) or topic")
        if self.params.built[0].points:
            raise ConfigError("points", "interface franka: impedance points are not supported yet (their inputs "
                                        "would come from the robot's joint torque estimate)")
        try:
            collision_of(v.collision_torque_thresholds, v.collision_force_thresholds)
        except ValueError as exc:
            raise ConfigError("collision_torque_thresholds", str(exc)) from None
        if v.robot_ip != "sim":
            return v.robot_ip
        if not v.sim_joint_friction and v.friction_compensation:
            self.get_logger().warning("sim_joint_friction false with friction_compensation true: the compensation "
                                      "gives back a friction the simulated arm does not have, and that drives the "
                                      "arm (set friction_compensation:=false)")
        address = free_loopback()
        q0 = v.initial_positions or FR3_HOME
        offset = self._hand_offset(v.disturbance_apply_frame or robot.ee_frame, np.array(q0, dtype=float))
        logfile = pathlib.Path(os.environ.get("ROS_LOG_DIR") or pathlib.Path.home() / ".ros" / "log") / (
            f"hic_franka_sim_{os.getpid()}.log")
        self.simulator = SimulatedRobot(address, q0, offset, self.get_namespace(), logfile, v.sim_joint_friction,
                                        v.sim_wrench_publishers)
        self.get_logger().info(f"robot_ip sim: the simulated FR3 (franky-sim) at {address}, pid "
                               f"{self.simulator.pid}, log {logfile}")
        return address  # ready when the loop's process is told to connect (_start_loop_process)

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

    def _start_loop_process(self, v, robot_values, urdf: str, address: str) -> None:
        """The loop's process started and built (its robot connected); its target topics subscribed here.
        A refusal there (a robot not answering, a scene the simulator refuses) is raised here as it was said."""
        cmd_r, self._cmd = os.pipe()
        out_r, out_w = os.pipe()
        fds = [cmd_r, out_w] + ([self.shared.fd] if self.shared is not None else [])
        self.loop_proc = subprocess.Popen([sys.executable, "-m", "hic_robot.loop_process", str(cmd_r), str(out_w)],
                                          pass_fds=fds)
        os.close(cmd_r)
        os.close(out_w)
        self.get_logger().info(f"the loop's process: pid {self.loop_proc.pid} (no DDS participant: "
                               "docs/robot_loop.md)")
        self.rx = Receiver(out_r)
        if self.simulator is not None:  # the simulated robot starting meanwhile, beside the loop's imports
            self.simulator.wait_ready()
        send_blocking(self._cmd, ("start", dict(
            values=plain(v), robot_values=plain(robot_values), urdf=urdf, sizes=sizes_of(self.robot),
            address=address, wrench_fd=self.shared.fd if self.shared is not None else None, bag=bool(v.bag))))
        end = time.monotonic() + READY_TIMEOUT
        log = self.get_logger()
        while True:
            try:
                msg = self.rx.get(timeout=end - time.monotonic())
            except TimeoutError:
                self.loop_proc.kill()
                raise HicError(f"the loop's process was not ready within {READY_TIMEOUT:g} s (killed): building the "
                               "model or connecting the robot hung; its output is above") from None
            except ChannelClosed:
                raise HicError(f"the loop's process ended ({self.loop_proc.wait()}) before it was ready (its "
                               "output is above)") from None
            if msg[0] == "log":
                LOG_AT[msg[1]](log, msg[2])
            elif msg[0] == "refused":
                _what, kind, name, text = msg
                if kind == "unavailable":
                    raise RobotUnavailable(text)
                raise ConfigError(name, text) if kind == "config" else HicError(text)
            elif msg[0] == "ready":
                for topic, msg_type in msg[1]:
                    self.create_subscription(msg_type, topic, functools.partial(self._forward, topic),
                                             DEEP_RELIABLE, raw=True)
                return

    def _open_bag(self, path: pathlib.Path, urdf: str) -> CycleBag:
        """The bag: each published message at its publisher's topic (the view's status excepted), and what the
        disturbance applied at ``external_wrench`` (a simulated arm's: a robot's is known to nobody)."""
        self._bag_topics = {k: pub.topic_name for k, pub in self.pubs.items() if k != "view"}
        types = {k: type_name(self.pubs[k].msg_type) for k in self._bag_topics}
        if self.values.interface != "franka":
            ns = self.get_namespace().rstrip("/")
            self._bag_topics["applied"], types["applied"] = f"{ns}/external_wrench", type_name(WrenchStamped)
        topics = {self._bag_topics[k]: t for k, t in types.items()}
        topics.update({"/parameter_events": "rcl_interfaces/msg/ParameterEvent",
                       ROBOT_DESCRIPTION_TOPIC: "std_msgs/msg/String"})
        bag = CycleBag(path, self._bag_queue, topics, self.arrivals.wait)
        names = [n for n in self.list_parameters([], 0).names]
        bag.add_parameters(self.get_fully_qualified_name().strip("/"),
                           {p.name: p.value for p in self.get_parameters(names)})
        bag.extra.append((ROBOT_DESCRIPTION_TOPIC, String(data=urdf), 0))
        return bag

    # ------------------------------------------------------------------ the ROS side
    def _forward(self, topic: str, data: bytes) -> None:
        """A target message, as it came (serialised), to the loop's process: checked and applied there."""
        self._send(("target", topic, data))

    def _on_wrench(self, msg: WrenchStamped) -> None:
        self.shared.write(wrench_to_array(msg.wrench), time.monotonic())

    def _send(self, command: tuple) -> None:
        if self._cmd < 0:
            return
        try:
            send_blocking(self._cmd, command)
        except OSError:  # the loop's process has gone: its end is said by the records' reader
            pass

    def _on_parameters(self, old, new, built) -> None:
        self._send(("params", plain(new), self.params.revision))  # rebuilt there, applied between two cycles
        if self.bag is not None:
            from rcl_interfaces.msg import ParameterEvent

            changed = [p.to_parameter_msg() for p in self._changed(old, new)]
            self.bag.extra.append(("/parameter_events", ParameterEvent(node=self.get_fully_qualified_name(),
                                                                       changed_parameters=changed), self._t_ns))

    def _changed(self, old, new):
        from rclpy.parameter import Parameter

        return [Parameter(n, value=list(getattr(new, n)) if isinstance(getattr(new, n), tuple) else getattr(new, n))
                for n in SCHEMA.names if getattr(old, n) != getattr(new, n)]

    def _read_records(self) -> None:
        """The records' reader (a thread): each record's messages published and handed to the bag, the loop's
        log lines logged, until its summary (or its process's end, said). A record or line that cannot be handed
        on is said (once per cause), counted and passed over: the loop never waits for this side, and a failure
        here is never a reason for it to stop braking or commanding."""
        log, rx = self.get_logger(), self.rx
        try:
            while True:
                msg = rx.get()
                if msg[0] == "end":
                    self._summary = msg[1]
                    return
                try:
                    self._hand_on(msg, log)
                except Exception as exc:  # noqa: BLE001 - said and counted; the loop goes on regardless
                    self._handoff_failed(msg[0], exc, log)
        except ChannelClosed:
            try:
                code = self.loop_proc.wait(END_TIMEOUT)
            except subprocess.TimeoutExpired:  # it closed its end and lives on: stopped for good
                self.loop_proc.kill()
                code = self.loop_proc.wait()
            log.error(f"the loop's process ended (exit {code}) without its summary: the loop stopped, the robot has "
                      "no command since")
        except Exception as exc:  # noqa: BLE001 - the pipe itself unreadable: nothing more can come through it
            log.error(f"the loop's pipe could not be read ({type(exc).__name__}: {exc}): the loop is stopped")
            self._send(("stop",))
        finally:
            self.arrivals.arrived()  # the bag's writer looks once more

    def _hand_on(self, msg: tuple, log) -> None:
        """One frame of the loop's: a record (its messages published, the recorded ones queued for the bag; the
        bag first, so that a publisher's failure loses the topic's copy only) or a log line."""
        if msg[0] == "rec":
            ns = msg[1]
            self._t_ns = ns
            if self.bag is not None:
                topics = self._bag_topics
                self._bag_queue.append([(topics[key], data, ns) for key, data, _keys, recorded in msg[2] if recorded])
                self.arrivals.arrived()
            pubs = self.pubs
            for _key, data, keys, _recorded in msg[2]:
                for k in keys:
                    pub = pubs.get(k)
                    if pub is not None:
                        pub.publish(data)
        elif msg[0] == "log":
            LOG_AT[msg[1]](log, msg[2])

    def _handoff_failed(self, what: str, exc: Exception, log) -> None:
        """A frame not handed on: counted; said the first time for each cause (the count goes into the end's line)."""
        self.handoff_failures += 1
        cause = f"{type(exc).__name__}: {exc}"
        if cause in self._handoff_causes:
            return
        self._handoff_causes.add(cause)
        kind = "a record" if what == "rec" else f"a '{what}' frame"
        log.error(f"{kind} of the loop could not be handed on ({cause}); passed over and counted, the loop goes on")

    def _drain(self) -> None:
        """Start the loop (first call); end the node once the loop has ended and every record is handed on."""
        if not self._started:
            self._started = True
            if self.bag is not None:
                self.bag.start()
            self._reader.start()
            self._send(("go",))
            return
        if not self._reader.is_alive() and self.exit_code is None:
            self._finish()

    def _finish(self) -> None:
        log, s = self.get_logger(), self._summary
        if s is not None and s["last_status"] is not None:  # a robot error: the final status, the robot's words
            self.status_pub.publish(s["last_status"])
        last = ((self.status_topic, s["last_status"], s["t_ns"]),) if s and s["last_status"] is not None else ()
        cycles = s["cycles"] if s is not None else None
        if self.bag is not None:
            self.bag.close(last=last)
            lost = (cycles or 0) - self.bag.written
            if self.bag.error or lost or s is None:
                log.error(f"bag {self.bag.path}: {self.bag.written} of {cycles if s else '?'} cycles written"
                          + (f" ({self.bag.error})" if self.bag.error else ""))
            else:
                log.info(f"bag {self.bag.path}: every cycle written ({self.bag.written})")
        if s is None:
            self.exit_code = 1
            return
        log.info(f"loop ended ({s['error'] or s['stop_reason']}): {s['cycles']} cycles, {s['missed']} deadlines "
                 f"missed, read->write p50 {s['p50']:.0f} us, p99 {s['p99']:.0f} us, {s['wall']:.3f} s of wall time")
        robot = s["franka"]
        if robot is not None:
            log.info(f"robot {robot['address']}: {robot['elapsed']} periods of 1 ms on its clock, {robot['missed']} "
                     f"without a command in time ({100.0 * robot['answered']:.2f} % answered), longest gap "
                     f"{robot['worst_gap'] * 1e3:.0f} ms")
            for t, gap, waited, since in robot["late"]:
                log.warning(f"robot {robot['address']}: late read at t = {t:.3f} s: {gap * 1e3:.0f} ms on its clock "
                            f"since the last; the read waited {waited * 1e3:.1f} ms, called {since * 1e3:.1f} ms "
                            "after the last write")
        if s["dropped"]:
            log.error(f"{s['dropped']} cycles' records were dropped in the loop's process: this node did not read "
                      "them for too long (held up), so neither the topics nor the bag have them")
        if self.handoff_failures:
            log.error(f"{self.handoff_failures} of the loop's frames could not be handed on by this node (said above "
                      "by cause): their topics' messages or log lines are missing")
        self.exit_code = 1 if s["error"] or s["dropped"] or self.handoff_failures or (
            self.bag is not None and (self.bag.error or self.bag.written != s["cycles"])) else 0

    def _stop_children(self) -> None:
        """The loop's process told to stop, waited for (its last records and summary read), then the simulated
        robot's."""
        proc = self.loop_proc
        if proc is not None and proc.poll() is None:
            self._send(("stop",))
            if self._started:
                self._reader.join(END_TIMEOUT)
            try:
                proc.wait(END_TIMEOUT)
            except subprocess.TimeoutExpired:
                self.get_logger().error(f"the loop's process (pid {proc.pid}) did not stop within {END_TIMEOUT:g} s: "
                                        "killed")
                proc.kill()
                proc.wait()
        if self._cmd >= 0:
            os.close(self._cmd)
            self._cmd = -1
        if self.simulator is not None:
            self.simulator.stop()

    def destroy_node(self) -> None:
        self._stop_children()
        if self.exit_code is None and self._started:
            self._finish()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    note = choose_transport()  # before rclpy.init: the participant is made with it
    raise SystemExit(run_node(NODE, functools.partial(HicRobotNode, transport_note=note), args,
                              until=lambda node: node.exit_code))
