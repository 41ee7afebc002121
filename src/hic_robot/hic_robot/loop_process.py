"""The loop's own process: the robot, the controller's cycle and :class:`~hic_robot.loop.RobotLoop`, with no DDS.

``hic_robot`` (:mod:`hic_robot.robot_node`, the ROS side) starts this process and talks to it over two pipes
(:mod:`hic_robot.channel`). Why a process: in one process the loop shares Python's GIL and two cores with the
ROS executor, DDS's threads and the bag's writer; a publish that the scheduler or another thread holds up for
0.4-0.8 ms inside the loop's window costs a robot period. Here the loop's process has nothing but the loop:
its quiet window only serialises the cycle's messages and writes them to a pipe that never blocks it.

::

    ROS side  --(start, go, params, targets, stop)-->  command thread --submit--> RobotLoop (the loop's thread)
    ROS side  <--(log, ready, rec, end)--------------  the loop's quiet window (Sender.flush, non-blocking)
    ROS side  --/external_wrench (SharedWrench)----->  the cycle's read, no wake-up

Every record goes out as the serialised messages the ROS side publishes (every ``publish_every``-th cycle's)
and records (every cycle's, with ``bag``); the statuses and the faults are made here, where the cycle is. The
last frame is ``("end", summary)``: what the loop did, the robot's count, the final status after a robot error.
"""

from __future__ import annotations

import collections
import copy
import os
import signal
import sys
import threading
import time
from collections.abc import Mapping
from typing import Any

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

from hic_common.errors import ConfigError, HicError
from hic_common.model import build_robot
from hic_common.msgutil import contacts_msg, f64, fill_wrench, time_msg
from hic_common.robot_source import ROBOT_SCHEMA, description_of
from hic_controller.controller import HicController
from hic_controller.cycle import ControlCycle, InputAges
from hic_controller.fault_log import FaultLog, report_cycle
from hic_controller.parameters import build_safety, checked_law, schedule_of, sizes_of, warm_up
from hic_controller.status import fill_status
from hic_controller.target_inputs import TargetInputs
from hic_msgs.msg import Contacts, HicStatus
from hic_sim.disturbance import Disturbance

from .channel import ChannelClosed, Receiver, Sender, SharedWrench
from .franka import ARM_MISSED_LIMIT, FrankaInterface, RobotUnavailable, collision_of
from .franka import PERIOD as FRANKA_PERIOD
from .interface import MujocoInterface, PinocchioInterface
from .loop import CycleRecord, RobotLoop, WorkCost
from .parameters import SCHEMA

__all__ = ["LoopSide", "loop_period", "plain", "status_keep", "main"]

Item = tuple[str, bytes, tuple[str, ...], bool]  # (key, serialised message, the keys it is published on, recorded)
COLLECT_EVERY = 50  # quiet windows between two young-generation collections (the collector is off in the loop)
MAX_PENDING = 64 << 20  # [bytes] queued for a ROS side that does not read: beyond it records wait in the loop's
#                        deque, whose bound drops the oldest, counted (RobotLoop.dropped)


def plain(values) -> dict:
    """A parameter set as plain data (what crosses to the loop's process): its maps as dicts."""
    return {k: dict(x) if isinstance(x, Mapping) else x for k, x in values.as_dict().items()}


def status_keep(values) -> int:
    """How many of the newest records the loop's side keeps: enough to hold one with a status."""
    return max(2, values.status_every + 1)


def loop_period(values) -> float:
    """The period [s] the loop samples at: the robot's 1 ms (franka), else ``dt`` (the impedances are checked
    renderable at it; the controller's own control_period is for a controller on its own)."""
    return FRANKA_PERIOD if values.interface == "franka" else values.dt


class ChannelLog:
    """A logger whose lines go to the ROS side (logged there by the node's own logger, in order with the records)."""

    def __init__(self, out: Sender) -> None:
        self._out = out

    def _put(self, level: str, text: str) -> None:
        self._out.put(("log", level, text))

    def debug(self, text: str) -> None:
        self._put("debug", text)

    def info(self, text: str) -> None:
        self._put("info", text)

    def warning(self, text: str) -> None:
        self._put("warning", text)

    warn = warning

    def error(self, text: str) -> None:
        self._put("error", text)


class _Handlers:
    """Where :class:`TargetInputs` subscribes in this process: the handlers by topic, fed by the ROS side's
    forwarded (serialised) messages."""

    def __init__(self) -> None:
        self.by_topic: dict[str, tuple[type, Any]] = {}

    def create_subscription(self, msg_type, topic: str, callback, _qos) -> None:
        self.by_topic[topic] = (msg_type, callback)


class LoopSide:
    """Everything of one run in the loop's process (see the module), built from the ROS side's start frame:
    ``values`` (the node's parameters), ``robot_values``, ``urdf``, ``sizes``, ``address`` (franka), ``wrench_fd``
    (wrench_source topic: the :class:`SharedWrench`'s memfd), ``bag`` (record every cycle's messages)."""

    def __init__(self, start: dict, out: Sender) -> None:
        self.out = out
        self.log = ChannelLog(out)
        self.values = v = SCHEMA.validate(start["values"], start["sizes"])
        self.description = description_of(ROBOT_SCHEMA.validate(start["robot_values"]), start["urdf"])
        self.robot = robot = build_robot(self.description)
        self.ctrl = HicController(robot, checked_law(robot, v, loop_period(v)), build_safety(robot, v),
                                  schedule_of(robot, v))
        if v.joint_targets:
            self.ctrl.set_joint_targets(np.array(v.joint_targets))
        warm_up(robot, v)  # the kernel compiled (or loaded) now, not in the loop's first cycle
        self.cycle = ControlCycle(self.ctrl, v.stale_action)
        self.faults = FaultLog(self.log)
        self.ages = InputAges()
        self._guard_acting = False
        self.shared = SharedWrench(start["wrench_fd"]) if start.get("wrench_fd") is not None else None
        self._wrench_seen: float | None = None
        self.interface = self._interface(v, start)
        self._robot_clock = self.interface if isinstance(self.interface, FrankaInterface) else None
        pacing = "robot" if v.interface == "franka" else v.pacing
        self.loop = RobotLoop(self.interface, self.cycle, pacing, on_cycle=self._in_loop,
                              stale=self._wrench_stale if v.wrench_source == "topic" else None,
                              priority=v.realtime_priority if pacing != "fast" else 0,
                              idle=self._send_some if pacing != "fast" else None)
        self.bag = bool(start.get("bag"))
        self._status_every = v.status_every
        self._revision = 0
        self._names = list(robot.joint_names)
        self._layout = MultiArrayLayout(dim=[MultiArrayDimension(label="joints", size=robot.nv, stride=robot.nv)])
        self.handlers = _Handlers()
        self.targets = TargetInputs(self.handlers, lambda: self.ctrl, lambda: self.values.joint_targets,
                                    self._reject, apply=self.loop.submit)  # applied between two cycles
        self._recent: collections.deque[CycleRecord] = collections.deque(maxlen=status_keep(v))
        self._cost = WorkCost()  # one record's messages serialised and queued [s]
        self._windows = 0
        self._told_priority = False
        self._serialize = serialize_message
        for msg in (JointState(), WrenchStamped(), ClockMsg(), Float64MultiArray(), HicStatus(), Contacts()):
            serialize_message(msg)  # each type's support loaded now, not in the loop's first window

    # ------------------------------------------------------------------ set-up
    def _interface(self, v, start: dict):
        robot = self.robot
        if v.interface in ("pinocchio", "mujoco"):
            desc = self.description
            plant = build_robot(desc)  # the plant: its own model and data
            q0 = np.array(v.initial_positions, dtype=float) if v.initial_positions else robot.default_q.copy()
            common = dict(frame_wrench=v.disturbance_apply_frame, point_frames=self.ctrl.law.point_frame_names,
                          point_source=v.point_force_source)
            if v.interface == "pinocchio":
                return PinocchioInterface(plant, q0, v.dt, self._wrench_source(v), v.integrator, v.substeps,
                                          v.duration, **common)
            from hic_sim.mujoco_engine import scene_plant

            mj = scene_plant(desc, plant, v, q0)
            self.log.info(f"interface mujoco: MuJoCo {v.mujoco_integrator}, {len(v.scene_objects)} scene objects")
            return MujocoInterface(mj, plant, q0, v.dt, self._wrench_source(v), v.substeps, v.duration,
                                   contacts_every=v.contacts_every, **common)
        return self._franka(v, start["address"])

    def _franka(self, v, address: str) -> FrankaInterface:
        if self.description.has_load:  # the law would carry a load the robot does not know of
            raise ConfigError("load_mass", "a load on a Franka needs libfranka's set_load as well as the model, "
                              "not wired in yet: with gravity_by_robot the arm would sag under it (docs/franka.md)")
        collision = collision_of(v.collision_torque_thresholds, v.collision_force_thresholds)  # (checked there)
        realtime = v.realtime_config == "enforce" or (v.realtime_config == "auto" and v.robot_ip != "sim")
        franka = FrankaInterface(address, realtime, collision, v.error_recovery,
                                 self._wrench_source(v) if v.wrench_source == "topic" else None, v.duration,
                                 max_missed=ARM_MISSED_LIMIT if v.robot_ip == "sim" else 0)  # an arm checks itself
        franka.connect()
        if franka.recovered:
            self.log.warning(f"error_recovery: the robot was in Reflex with {franka.recovered}; libfranka's "
                             "automatic error recovery cleared it")
        self.log.info(f"franka: connected to {address} (realtime {'enforced' if realtime else 'ignored'}), torque "
                      "control at 1 kHz paced by the robot")
        return franka

    def _wrench_source(self, v):
        if v.wrench_source == "topic":
            shared = self.shared

            def newest(_t: float) -> np.ndarray:
                w, arrived = shared.read()
                if arrived is not None and arrived != self._wrench_seen:
                    self._wrench_seen = arrived
                    self.ages.wrench_arrived(arrived)
                return w

            return newest
        return Disturbance(v.disturbance_profile, tuple(v.disturbance_force), tuple(v.disturbance_torque),
                           v.disturbance_start_time, v.disturbance_duration, v.disturbance_frequency,
                           v.disturbance_impulse_width)

    def _wrench_stale(self, _t: float) -> bool:
        """wrench_source topic: the newest /external_wrench older than input_timeout on the wall clock (none yet:
        not stale, as on the controller node); the fault said once when it starts and ends."""
        reason = self.ages.stale(time.monotonic(), self.values.input_timeout)
        self.faults.set("input stale", bool(reason), reason)
        return bool(reason)

    # ------------------------------------------------------------------ in the loop (keep it short)
    def _in_loop(self, rec: CycleRecord):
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

    def _messages(self, rec: CycleRecord, ns: int, final: bool = False) -> list[Item]:
        """One record, stamped ``ns`` [ns], as (key, serialised message, the keys it is published on, whether the
        bag records it): every ``publish_every``-th cycle's messages (``final``: the loop's very last, whole) over
        DDS; with ``bag``, every cycle's. Keys: the node's publishers' (:class:`hic_robot.robot_node.HicRobotNode`
        ``pubs``), and ``applied`` (recorded only)."""
        v, ser, bag = self.values, self._serialize, self.bag
        items: list[Item] = []
        publish = rec.k % v.publish_every == 0 or final
        stamp = time_msg(ns)

        def add(key: str, msg, published: bool, recorded: bool = bag, also: tuple[str, ...] = ()) -> None:
            keys = ((key,) if published else ()) + also
            if keys or recorded:
                items.append((key, ser(msg), keys, recorded))

        if publish or bag:
            js = JointState(name=self._names)
            js.header.stamp = stamp
            js.position, js.velocity = f64(rec.state.q), f64(rec.state.v)
            tau = rec.out.tau if rec.out.tau is not None else np.zeros(self.robot.nv)
            js.effort = f64(tau)
            ft = WrenchStamped()
            ft.header.stamp, ft.header.frame_id = stamp, "world"
            fill_wrench(ft.wrench, rec.state.wrench)
            add("clock", ClockMsg(clock=stamp), publish and v.publish_clock)
            add("ft", ft, publish)
            add("joint_states", js, publish)
            add("effort", Float64MultiArray(layout=self._layout, data=f64(tau)), publish)
            if bag and v.interface != "franka":  # what the disturbance applied, where (a robot's is known to nobody)
                applied = WrenchStamped()
                applied.header.stamp, applied.header.frame_id = stamp, v.disturbance_apply_frame or "world"
                fill_wrench(applied.wrench, rec.state.applied if rec.state.applied is not None else np.zeros(6))
                add("applied", applied, False)
        if rec.state.contacts is not None:  # (every contacts_every cycles)
            add("contacts", contacts_msg(stamp, rec.state.contacts), True)
        if rec.extra is not None:
            view = ("view",) if v.view_every and rec.k % v.view_every == 0 else ()
            add("status", rec.extra, publish, also=view)
        return items

    def _send_some(self, until: float) -> None:
        """In the loop's quiet window: its records serialised and queued while one still fits before ``until``
        [s, monotonic], then written to the pipe (never blocking); a young-generation collection now and then."""
        loop, cost, out = self.loop, self._cost, self.out
        self._windows += 1
        if loop.priority_note and not self._told_priority:  # the loop's thread could not take SCHED_FIFO
            self._told_priority = True
            self.log.warning(f"realtime_priority {loop.priority} refused ({loop.priority_note}); the loop runs at "
                             "normal scheduling")
        if self._windows % COLLECT_EVERY == 0 and time.monotonic() + 2.0 * cost.margin < until:
            loop.collect()
        records = loop.records
        while records and time.monotonic() + cost.margin < until and out.pending < MAX_PENDING:
            begin = time.perf_counter()
            self._queue(records.popleft())
            cost.took(time.perf_counter() - begin)
        out.flush(until)

    def _queue(self, rec: CycleRecord) -> None:
        self._recent.append(rec)
        final = self.loop.done.is_set() and not self.loop.records
        ns = int(round(rec.state.t * 1e9))
        self.out.put(("rec", ns, self._messages(rec, ns, final)))

    def _send_fast(self) -> None:
        """pacing fast (no quiet windows): this thread sends what the loop did, blocking on the pipe, until the
        loop has ended and every record is out."""
        loop = self.loop
        window = 0
        try:
            while True:
                window = loop.wait_window(window, 0.005)
                while loop.records:
                    self._queue(loop.records.popleft())
                    if self.out.pending > (1 << 16):
                        self.out.flush_all()
                self.out.flush_all()
                if loop.done.is_set() and not loop.records:
                    return
        except ChannelClosed:  # the ROS side has gone: nobody to run for
            loop.stop(timeout=0.0)

    # ------------------------------------------------------------------ the ROS side's commands
    def command(self, msg: tuple) -> None:
        """One command frame (in the command thread): ``("params", values, revision)``, ``("target", topic,
        serialised message)``, ``("stop",)``."""
        what = msg[0]
        if what == "params":
            self._params(msg[1], msg[2])
        elif what == "target":
            msg_type, callback = self.handlers.by_topic[msg[1]]
            callback(deserialize_message(msg[2], msg_type))
        elif what == "stop":
            self.loop.stop(timeout=0.0)

    def _params(self, values: dict, revision: int) -> None:
        """An accepted parameter change (the ROS side checked it): the law rebuilt here, applied between cycles."""
        robot, old = self.robot, self.values
        new = SCHEMA.validate(values, sizes_of(robot))
        built = (checked_law(robot, new, loop_period(new)), build_safety(robot, new))

        def apply() -> None:
            self._revision = revision
            self.ctrl.reconfigure(*built)
            self.cycle.stale_action = new.stale_action
            if new.joint_targets != old.joint_targets and new.joint_targets:
                self.ctrl.set_joint_targets(np.array(new.joint_targets))
            self._status_every = new.status_every

        self.values = new
        self.loop.submit(apply)

    # ------------------------------------------------------------------ the run
    def run(self) -> None:
        """The loop to its end (robot, stop or error), every record sent, then the summary."""
        loop = self.loop
        loop.start()
        sender = None
        if loop.pacing == "fast":
            sender = threading.Thread(target=self._send_fast, name="hic_robot_send", daemon=True)
            sender.start()
        loop.done.wait()
        loop.join()
        if sender is not None:
            sender.join()
        while loop.records:
            self._queue(loop.records.popleft())
        self.out.put(("end", self._summary()))
        self.out.flush_all()

    def _summary(self) -> dict:
        loop, st = self.loop, self.loop.stats
        last = None
        if loop.error:
            last = self._robot_error(loop.error)
        robot = self.interface
        franka = None
        if isinstance(robot, FrankaInterface):
            franka = dict(address=robot.address, elapsed=robot.elapsed, missed=robot.missed, answered=robot.answered,
                          worst_gap=robot.worst_gap, late=list(robot.late))
        return dict(error=loop.error, stop_reason=self.interface.stop_reason, cycles=st.cycles, missed=st.missed,
                    p50=st.latency_percentile(50), p99=st.latency_percentile(99), wall=st.wall, dropped=loop.dropped,
                    franka=franka, last_status=last,
                    t_ns=int(round(loop.t * 1e9)))

    def _robot_error(self, text: str) -> bytes:
        """The loop stopped on the robot's error (a reflex, the connection lost; the robot has stopped itself and
        no torque went out since): the robot's own words on the console and in one last status (serialised),
        ``robot error`` among its faults."""
        v = self.values
        where = v.robot_ip if v.interface == "franka" else v.interface
        self.faults.error(f"robot error ({where}): {text}; the loop stopped, no torque sent since")
        last = next((r.extra for r in reversed(self._recent) if r.extra is not None), None)
        st = copy.copy(last) if last is not None else self._status_template()
        st.fault_message = f"robot error: {text}"
        st.faults_seen = [*st.faults_seen, "robot error"] if "robot error" not in st.faults_seen else st.faults_seen
        st.header.stamp = time_msg(int(round(self.loop.t * 1e9)))
        return self._serialize(st)


def _commands(side: LoopSide, rx: Receiver) -> None:
    """The command thread: the ROS side's frames until it stops the loop or goes (then the loop stops too)."""
    try:
        while True:
            msg = rx.get()
            _command(side, msg)
            if msg[0] == "stop":
                return
    except ChannelClosed:
        side.loop.stop(timeout=0.0)  # the ROS side has gone: nobody to report to, the robot stops


def _command(side: LoopSide, msg: tuple) -> None:
    try:
        side.command(msg)
    except Exception as exc:  # noqa: BLE001 - checked by the ROS side already: said, the loop goes on
        side.log.error(f"command '{msg[0]}' refused in the loop's process ({type(exc).__name__}: {exc}); "
                       "the loop goes on as it was")


def main(argv: list[str] | None = None) -> int:
    """``python -m hic_robot.loop_process CMD_FD OUT_FD``: the start frame, then ``("ready", topics)`` or
    ``("refused", kind, name, text)``, then the run after ``("go",)``."""
    argv = sys.argv[1:] if argv is None else argv
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole group: the ROS side stops the loop
    rx, out = Receiver(int(argv[0])), Sender(int(argv[1]))
    try:
        first = rx.get()
        if first[0] == "stop":  # the ROS side gave up before the start (its simulated robot did not come up)
            return _closed(out, 0)
        start = first[1]
        try:
            side = LoopSide(start, out)
        except RobotUnavailable as exc:
            out.put(("refused", "unavailable", "", str(exc)))
            return _closed(out, 2)
        except ConfigError as exc:
            out.put(("refused", "config", exc.name, exc.reason))
            return _closed(out, 2)
        except HicError as exc:
            out.put(("refused", "error", "", str(exc)))
            return _closed(out, 2)
        out.put(("ready", [(topic, msg_type) for topic, (msg_type, _cb) in side.handlers.by_topic.items()]))
        out.flush_all()
        while (msg := rx.get())[0] != "go":  # the ROS side subscribed its targets when it read "ready"
            if msg[0] == "stop":
                return _closed(out, 0)
            _command(side, msg)  # a target or a parameter change before the start: applied before the first cycle
        threading.Thread(target=_commands, args=(side, rx), name="hic_robot_commands", daemon=True).start()
        side.run()
        return _closed(out, 0)
    except ChannelClosed:
        return 1


def _closed(out: Sender, code: int) -> int:
    try:
        out.flush_all(5.0)
    except ChannelClosed:
        pass
    out.close()
    return code


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    raise SystemExit(main())
