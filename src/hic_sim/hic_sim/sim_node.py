"""The ``hic_sim`` node: Pinocchio forward dynamics of any URDF robot, owner of /clock.

Publishes ``/clock``, ``/joint_states`` (every simulated joint, by name), the URDF on
``/robot_description`` (transient local, as robot_state_publisher does; not when it read the
robot from there), each group's measured end-effector wrench ``ft_sensor/wrench`` and, with the MuJoCo
engine, the arm's contact points on ``contacts`` (hic_msgs/Contacts, every ``contacts_every`` steps); applies
each group's ``effort_controller/commands`` (Float64MultiArray in the group's joint order, as a
JointGroupEffortController takes it) and every ``external_wrench`` (world frame, acting at the
frame its ``header.frame_id`` names; ``world`` or empty: the topic's end-effector).

Groups (``effort_groups``): none = one group of every joint on ``/effort_controller/commands``,
``/ft_sensor/wrench`` at ``ee_frame`` and ``/external_wrench``, today's single arm. With
``effort_groups: [left, right]`` each group ``<ns>`` has ``/<ns>/effort_controller/commands`` for
``group_joints.<ns>``, ``/<ns>/ft_sensor/wrench`` at ``group_ee_frames.<ns>`` and
``/<ns>/external_wrench``; ``/external_wrench`` still acts at its frame_id.

Clock modes:
- ``lockstep``: step k → k+1 only once the commands (one per group) answering state k have arrived, so a run is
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

import time
from dataclasses import replace
from typing import Any

import numpy as np
import pinocchio as pin
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from hic_common.errors import ConfigError, HicError, ModelError
from hic_common.model import ROOT_FRAME, build_robot, chain_tip, frame_names
from hic_common.msgutil import contacts_msg, fill_wrench, nanoseconds, time_msg, wrench_to_array
from hic_common.msgutil import f64 as _f64
from hic_common.node import run_node
from hic_common.profiling import loop_starts, timed
from hic_common.qos import DEEP_RELIABLE, LATCHED
from hic_common.realtime import hold_cpu_latency, set_fifo_priority
from hic_common.robot_source import (
    ROBOT_DESCRIPTION_TOPIC,
    ROBOT_SCHEMA,
    needs_topic,
    node_description,
)
from hic_common.ros_params import NodeParameters, ParameterizedNode, early_value, early_values

from .dynamics import SimState, step
from .mujoco_engine import MujocoPlant, scene_plant
from .parameters import SIM_SCHEMA
from .scene import SCENE_PARAMS

SCHEMA = SIM_SCHEMA

RESEND_CHECK_PERIOD = 0.01  # [s] wall clock: lockstep start and re-send checks
WRENCH_BUFFER_MAX = 10_000  # received wrenches kept by stamp before the oldest are dropped
WRENCH_BUFFER_KEEP = 1_000  # ... down to this many (a publisher far ahead of or behind this clock)


class WrenchChannel:
    """One external-wrench topic: received wrenches by stamp, and the one applied over the current step.

    ``header.frame_id`` names the robot frame a wrench acts at; ``world`` or empty means the
    channel's own frame (the simulator's end-effector for /external_wrench, an arm's for
    /<ns>/external_wrench).
    """

    def __init__(self, node: HicSimNode, topic: str, frame: str | None) -> None:
        self.node, self.topic = node, topic
        self.default_fid = None if frame is None else node.robot.model.getFrameId(frame)
        self.buffer: dict[int, tuple[int, np.ndarray]] = {}  # stamp [ns] -> (frame id, wrench)
        self.current: tuple[int, np.ndarray] | None = None  # applied over the current step
        self.expected = False  # "always": matched at start, so waited for at every step
        self.sub = node.create_subscription(WrenchStamped, topic, self._on_wrench, DEEP_RELIABLE)

    def _frame_of(self, frame_id: str) -> int | None:
        if frame_id in ("", "world"):
            if self.default_fid is None:
                self.node._log_once(f"no frame {self.topic}", f"{self.topic}: a wrench with frame_id '{frame_id}' "
                                    "has no end-effector to act at (the robot has several): name the frame it acts "
                                    "at in header.frame_id (the disturbance's apply_frame); rejected")
            return self.default_fid
        model = self.node.robot.model
        if not model.existFrame(frame_id):
            self.node._log_once(f"bad frame {self.topic} {frame_id}", f"{self.topic}: frame_id '{frame_id}' is not a "
                                f"frame of the robot (frames: {frame_names(model)}); rejected")
            return None
        return model.getFrameId(frame_id)

    def _on_wrench(self, msg: WrenchStamped) -> None:
        w = wrench_to_array(msg.wrench)
        if not np.isfinite(w).all():
            self.node._log_once(f"bad wrench {self.topic}", f"{self.topic}: wrench rejected: NaN or inf")
            return
        fid = self._frame_of(msg.header.frame_id)
        if fid is None:
            return
        self.buffer[nanoseconds(msg.header.stamp)] = (fid, w)
        if len(self.buffer) > WRENCH_BUFFER_MAX:  # a publisher far ahead of (or behind) this clock: keep the newest
            for key in sorted(self.buffer)[:-WRENCH_BUFFER_KEEP]:
                del self.buffer[key]
        self.node._on_wrench_arrived()

    def wanted(self) -> bool:
        """Lockstep waits for this channel's wrench stamped t_k."""
        if self.node.values.wait_for_wrench == "never":
            return False
        return self.expected or self.sub.get_publisher_count() > 0  # matched publishers: a counter, no graph query

    def take(self, ns: int, wait: bool) -> bool:
        """Make F(t_k) the wrench of step k; False when it is still to come (lockstep waits for it).

        F(t_k) is the wrench stamped t_k, or without one the newest stamped before t_k once a later
        one shows that t_k was skipped (logged once), or with ``wait`` off the newest before t_k.
        """
        buf = self.buffer
        item = buf.get(ns)
        if item is None:
            if not buf:
                return not wait
            newest = max(buf)
            if wait and newest < ns:
                return False
            earlier = [key for key in buf if key <= ns]
            if not earlier:
                return not wait or newest >= ns
            if wait:
                self.node._log_once(f"wrench grid {self.topic}", f"no {self.topic} stamped t = {ns * 1e-9:.6f} s; "
                                    "applying the newest earlier one (does the disturbance's preview equal dt?)")
            item = buf[max(earlier)]
        self.current = item
        for key in [key for key in buf if key < ns]:
            del buf[key]
        return True


class Group:
    """One effort command group (a JointGroupEffortController's worth): its joints, topics and F/T sensor."""

    def __init__(self, node: HicSimNode, ns: str, joints: list[str], ee_frame: str | None) -> None:
        names = node.robot.joint_names
        unknown = [j for j in joints if j not in names]
        if unknown:
            raise ConfigError(f"group_joints.{ns}", f"{unknown} are not simulated joints (joints: {names})")
        self.ns, self.joint_names = ns, joints
        self.index = np.array([names.index(j) for j in joints], dtype=int)
        prefix = f"/{ns}" if ns else ""
        self.tau = np.zeros(len(joints))
        self.answered = False  # lockstep: the command for the current state is in
        self.labelled = False  # its commands carry the stamp of the state they answer (hic_controller's do)
        self.ee_frame = ee_frame
        self.ee_fid = None if ee_frame is None else node.robot.model.getFrameId(ee_frame)
        self.topic = f"{prefix}/effort_controller/commands"
        self.cmd_sub = node.create_subscription(Float64MultiArray, self.topic, lambda m: node._on_command(self, m),
                                                DEEP_RELIABLE)
        self.ft_pub = None
        if ee_frame is not None:
            self.ft_pub = node.create_publisher(WrenchStamped, f"{prefix}/ft_sensor/wrench", DEEP_RELIABLE)
        self.ft_msg = WrenchStamped()
        self.ft_msg.header.frame_id = "world"


class HicSimNode(ParameterizedNode, Node):
    """Simulator node (see module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("hic_sim", **kwargs)
        robot_values = early_values(self, ROBOT_SCHEMA)
        groups = early_value(self, SCHEMA["effort_groups"])
        ee = self._resolve_robot(robot_values, bool(groups))
        self.params = NodeParameters(self, SCHEMA, sizes={"nv": self.robot.nv},  # ConfigError: exit 2
                                     on_change=self._on_parameters)
        v = self.values
        self.state = SimState(0.0, self._initial_positions(), np.zeros(self.robot.nv))
        self.k = 0
        self.tau = np.zeros(self.robot.nv)
        self.tau_applied = np.zeros(self.robot.nv)
        self.rng = np.random.default_rng(v.noise_seed)
        self.lockstep = v.clock_mode == "lockstep"
        self.awaiting = False  # lockstep: the commands for state k are awaited
        self.awaiting_wrench = False
        self.sent_wall = 0.0
        self.started = False
        self._ready_wall: float | None = None
        self._rt_published = False
        self.got_command = False
        self.missed = 0
        self.waited_wrench = 0  # lockstep: steps whose wrench was not in when the command came
        self.unattributed = 0  # lockstep: commands not stepped on (for another state, or not from the controller)
        self.finished: int | None = None  # exit code once the run ended
        self.commands_rejected = False
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._logged: set[str] = set()

        self.mj = self._setup_engine(v)
        self._setup_outputs(v, ee)
        if self.lockstep:
            self.create_timer(RESEND_CHECK_PERIOD, self._lockstep_tick, clock=self._wall)
        # realtime: paced by next_deadline()/on_deadline() from the spin loop (hic_common.node.run_node),
        # not by an rclpy timer, whose executor round costs a large part of a 1 ms period here
        self._rt_next = time.monotonic()
        self._worst_late = 0.0  # [s]
        self._held = False  # lockstep, paused: the command for the current state is in, the step waits
        self._cpu_latency_fd = None
        if not self.lockstep:
            self._setup_realtime(v)
        groups_text = ", ".join(f"/{g.ns}: {len(g.joint_names)} joints" for g in self.groups if g.ns)
        self.get_logger().info(f"robot {self.robot.name} ({self.robot.nv} joints), dt {v.dt} s, "
                               f"{v.clock_mode}, " + (f"{v.integrator}" if self.mj is None else
                                                      f"MuJoCo {v.mujoco_integrator}, {len(v.scene_objects)} scene "
                                                      "objects")
                               + (f"; groups {groups_text}" if groups_text else ""))

    # ------------------------------------------------------------------ set-up
    def _setup_outputs(self, v, ee: str | None) -> None:
        """The robot's topics (/clock, /joint_states, /robot_description), the effort groups, the wrench inputs,
        the F/T sensors at ft_frames and the external joint torques, each arm's in its namespace."""
        self._js_msg = JointState(name=list(self.robot.joint_names))
        self._clock_msg = ClockMsg()
        self._clock_k = -1  # step of the newest /clock published
        qos = DEEP_RELIABLE
        self.clock_pub = self.create_publisher(ClockMsg, "/clock", qos)
        self.js_pub = self.create_publisher(JointState, "/joint_states", qos)
        if self._urdf_to_publish is not None:  # as robot_state_publisher does: for controllers and views
            self.description_pub = self.create_publisher(String, ROBOT_DESCRIPTION_TOPIC, LATCHED)
            self.description_pub.publish(String(data=self._urdf_to_publish))
        self.groups = self._make_groups(v, ee)
        self.channels = [WrenchChannel(self, "/external_wrench", ee)]
        self.channels += [WrenchChannel(self, f"/{g.ns}/external_wrench", g.ee_frame) for g in self.groups if g.ns]
        self.channels += [WrenchChannel(self, topic, None) for topic in v.wrench_topics]
        self._frame_sensors = []  # (frame id, publisher, message): ideal F/T sensors at ft_frames
        for frame in v.ft_frames:
            if not self.robot.model.existFrame(frame):
                raise ConfigError("ft_frames", f"'{frame}' is not a frame of the robot (frames: "
                                               f"{frame_names(self.robot.model)})")
            msg = WrenchStamped()
            msg.header.frame_id = "world"
            fid = self.robot.model.getFrameId(frame)
            ns = self._owner(fid)  # several arms: in the namespace of the arm that carries the frame
            self._frame_sensors.append((fid, self.create_publisher(
                WrenchStamped, f"/{ns}/ft_sensor/{frame}/wrench" if ns else f"ft_sensor/{frame}/wrench",
                DEEP_RELIABLE), msg))
        self._contacts_pub = None  # the MuJoCo engine's contact points, every contacts_every steps
        if self.mj is not None and v.contacts_every > 0:
            from hic_msgs.msg import Contacts

            self._contacts_pub = self.create_publisher(Contacts, "contacts", DEEP_RELIABLE)
        self._ext_pub = None
        self._ext_groups: list = []  # several arms: (publisher, message, joint indices) per arm
        if v.publish_external_torques:
            self._ext_msg = JointState(name=list(self.robot.joint_names))
            self._ext_pub = self.create_publisher(JointState, "external_joint_torques", DEEP_RELIABLE)
            for g in self.groups:
                if g.ns:  # what each arm's controller reads in its namespace: its own joints, by name
                    self._ext_groups.append((self.create_publisher(JointState, f"/{g.ns}/external_joint_torques",
                                                                   DEEP_RELIABLE),
                                             JointState(name=list(g.joint_names)), g.index))

    def _setup_engine(self, v) -> MujocoPlant | None:
        """The MuJoCo plant (engine mujoco) with its scene, or None (the Pinocchio step); ConfigError for a scene
        without MuJoCo or an arm that starts inside an object."""
        if v.engine != "mujoco":
            for key in SCENE_PARAMS:
                if getattr(v, key):
                    raise ConfigError(key, "the scene needs engine: mujoco (the pinocchio engine has no contact)")
            return None
        return scene_plant(self._desc, self.robot, v, self.state.q)

    def _setup_realtime(self, v) -> None:
        """Realtime mode's machine knobs (hic_common.realtime): SCHED_FIFO, the CPU wake-up latency; each
        refused one said once."""
        if v.realtime_priority > 0:
            why = set_fifo_priority(v.realtime_priority)
            if why:
                self.get_logger().warning(f"realtime_priority {v.realtime_priority} refused ({why}); "
                                          "normal scheduling")
            else:
                self.get_logger().info(f"realtime: SCHED_FIFO priority {v.realtime_priority}")
        if v.realtime_cpu_latency >= 0:
            self._cpu_latency_fd, why = hold_cpu_latency(v.realtime_cpu_latency)
            if self._cpu_latency_fd is None:
                self.get_logger().warning(f"realtime_cpu_latency {v.realtime_cpu_latency} us not held: {why}")
            else:
                self.get_logger().info(f"realtime: CPU wake-up latency held at {v.realtime_cpu_latency} us "
                                       "(/dev/cpu_dma_latency, while this node runs)")

    def _resolve_robot(self, robot_values, has_groups: bool) -> str | None:
        """The simulated model; returns the end-effector of /external_wrench (None: the robot has several)."""
        desc = node_description(self, robot_values)
        self._desc = desc  # (the MuJoCo engine compiles the same description)
        self._urdf_to_publish = None if needs_topic(robot_values) else desc.urdf
        try:
            self.robot = build_robot(desc)
            return self.robot.ee_frame
        except ModelError as exc:
            if not has_groups or desc.ee_frame or "no single end-effector" not in str(exc):
                raise
        # several arms and no one end-effector: the model's own frame is unused (each group names its own)
        self.robot = build_robot(replace(desc, ee_frame=ROOT_FRAME))
        return None

    def _initial_positions(self) -> np.ndarray:
        v, names = self.values, self.robot.joint_names
        q0 = np.array(v.initial_positions) if v.initial_positions else self.robot.default_q.copy()
        for joint, value in v.initial_positions_by_name.items():
            if joint not in names:
                raise ConfigError("initial_positions_by_name", f"'{joint}' is not a simulated joint (joints: {names})")
            q0[names.index(joint)] = value
        return q0.astype(float)

    def _make_groups(self, v, ee: str | None) -> list[Group]:
        if not v.effort_groups:
            for key in ("group_joints", "group_ee_frames"):
                if getattr(v, key):
                    raise ConfigError(key, f"set, but effort_groups is empty: list the groups' namespaces in "
                                           f"effort_groups (given: {sorted(getattr(v, key))})")
            return [Group(self, "", list(self.robot.joint_names), ee)]
        for key in ("group_joints", "group_ee_frames"):
            extra = sorted(set(getattr(v, key)) - set(v.effort_groups))
            if extra:
                raise ConfigError(key, f"{extra} are not in effort_groups {list(v.effort_groups)}")
        groups = []
        seen: dict[str, str] = {}
        for ns in v.effort_groups:
            if ns not in v.group_joints:
                raise ConfigError("group_joints", f"no group_joints.{ns}: the joints of group '{ns}' in its "
                                                  "command's order")
            joints = list(v.group_joints[ns])
            for j in joints:
                if j in seen:
                    raise ConfigError("group_joints", f"joint '{j}' is in groups '{seen[j]}' and '{ns}'")
                seen[j] = ns
            frame = v.group_ee_frames.get(ns) or chain_tip(self.robot, joints, f"group_ee_frames.{ns}")
            if not self.robot.model.existFrame(frame):
                raise ConfigError(f"group_ee_frames.{ns}", f"'{frame}' is not a frame of the robot "
                                                           f"(frames: {frame_names(self.robot.model)})")
            groups.append(Group(self, ns, joints, frame))
        return groups

    # ------------------------------------------------------------------ logging
    def _log_once(self, key: str, text: str, error: bool = False) -> None:
        if key not in self._logged:
            self._logged.add(key)
            (self.get_logger().error if error else self.get_logger().warning)(text)

    # ------------------------------------------------------------------ inputs
    def _on_command(self, group: Group, msg: Float64MultiArray) -> None:
        if self.lockstep and not self._attributed(group, msg):
            return
        tau = np.asarray(msg.data, dtype=float)
        if tau.shape != group.tau.shape or not np.isfinite(tau).all():
            self._log_once(f"bad command {group.ns}", f"{group.topic}: command rejected: expected {group.tau.size} "
                                                      f"finite efforts in the order {group.joint_names}, got "
                                                      f"{list(msg.data)}")
            return
        group.tau = tau
        self.tau[group.index] = tau
        group.answered = True
        self.got_command = True
        if self.lockstep and self.awaiting and all(g.answered for g in self.groups):
            self.awaiting = False
            if self.values.paused:  # stepped on when resumed (_on_parameters)
                self._held = True
                return
            self._advance()

    def _on_parameters(self, old, new, _built) -> None:
        if old.paused != new.paused:
            self.get_logger().info("paused (paused: false resumes)" if new.paused else "resumed")
            if not new.paused and self._held:
                self._held = False
                self._advance()

    def _attributed(self, group: Group, msg: Float64MultiArray) -> bool:
        """Lockstep: a command counts only as the answer to the state awaited. A hic controller labels its
        commands with the stamp of the JointState they answer (``joints@<ns>``); once a group's commands
        carry that label, one for another state (a stray JointState answered, a re-sent one answered twice)
        or without it (another publisher) is not stepped on: counted, and logged once."""
        label = msg.layout.dim[0].label if msg.layout.dim else ""
        if label.startswith("joints@"):
            group.labelled = True
            try:
                stamp = int(label[len("joints@"):])
            except ValueError:
                stamp = -1
            if self.awaiting and stamp == self._ns(self.k):
                return True
            reason = f"answers t = {stamp * 1e-9:.6f} s while state t = {self.state.t:.6f} s is awaited"
        elif not group.labelled:
            return True  # a controller that does not label (any JointGroupEffortController's): as it comes
        else:
            reason = "carries no joints@<stamp> label, unlike this group's controller"
        self.unattributed += 1
        self._log_once(f"unattributed {group.ns}", f"{group.topic}: a command that {reason}: not stepped on "
                                                   f"({group.cmd_sub.get_publisher_count()} publishers on the "
                                                   "topic; logged once, counted in the final report)")
        return False

    @timed("check publishers")
    def _check_publishers(self) -> None:
        """More publishers than expected on a group's commands or a wrench topic: named once."""
        for g in self.groups:
            n = g.cmd_sub.get_publisher_count()
            if n > 1:
                self._log_once(f"intruder {g.topic}", f"{n} publishers on {g.topic} (expected 1, its controller): "
                                                      "another controller or script on this domain")

    def _on_wrench_arrived(self) -> None:
        if self.lockstep and self.awaiting_wrench and self._take_wrench(self.k):
            self.awaiting_wrench = False
            self._publish_state_and_clock()

    def _take_wrench(self, k: int, wait: bool = True) -> bool:
        """Every channel's F(t_k) for step k; False while one that lockstep waits for is still to come."""
        ns = self._ns(k)
        ready = True
        for ch in self.channels:
            ready = ch.take(ns, wait and ch.wanted()) and ready
        return ready

    def _applied(self) -> list[tuple[int, np.ndarray]]:
        """The wrenches acting over the current step: (frame id, world wrench)."""
        return [ch.current for ch in self.channels if ch.current is not None]

    # ------------------------------------------------------------------ lockstep
    def _lockstep_tick(self) -> None:
        if self.finished is not None:
            return
        self._check_publishers()
        now = self._now_wall()
        if not self.started:
            if self._ready(now):
                self.started = True
                self.get_logger().info("lockstep: controllers and listeners present, step 0")
                self._begin_step()
            return
        if (self.awaiting or self.awaiting_wrench) and now - self.sent_wall > self.values.resend_after:
            self._log_once("resend", f"lockstep: nothing received {self.values.resend_after} s after state "
                                     f"{self.k} (t = {self.state.t:.4f} s); re-sending it (logged once)")
            self._publish_clock()  # a disturbance answers a tick; a controller the state
            if not self.awaiting_wrench:
                self._publish_state()

    def _ready(self, now: float) -> bool:
        """Every group's controller answers (sub on /joint_states, pub on its commands), the disturbances
        and listeners are there, the delay is over. On the first True, the wrench topics matched then
        are the ones ``wait_for_wrench: always`` waits for at every step."""
        v = self.values
        # matched counts as this process's endpoints see them (not just graph discovery)
        wrench_pubs = sum(1 for ch in self.channels if ch.sub.get_publisher_count() > 0)
        need_wrench = max(v.start_wrench_publishers, 1 if v.wait_for_wrench == "always" else 0)
        if (self.js_pub.get_subscription_count() >= v.start_subscribers
                and all(g.cmd_sub.get_publisher_count() > 0 for g in self.groups)
                and wrench_pubs >= need_wrench
                and all(name in self.get_node_names() for name in v.start_nodes)):
            if self._ready_wall is None:
                self._ready_wall = now
            if now - self._ready_wall < v.start_delay:
                return False
            for ch in self.channels:
                ch.expected = v.wait_for_wrench == "always" and ch.sub.get_publisher_count() > 0
            return True
        return False

    def _begin_step(self) -> None:
        """Step 0: /clock t_0 (a disturbance answers it with F(t_0)), then the state once F(t_0) is in."""
        loop_starts()
        self._publish_clock()
        if self._take_wrench(0):
            self._publish_state()
        else:
            self.awaiting_wrench = True
            self.sent_wall = self._now_wall()

    def _advance(self) -> None:
        """Command k is in: step to k+1. The measured wrench for t_k+1 goes out before the
        integration when it is the disturbance's alone (the Pinocchio engine: the controller takes it
        meanwhile), after it when it holds the contact of state k+1 (MuJoCo); the state once integrated,
        /clock last."""
        wrenches_k = self._applied()
        ready = self._take_wrench(self.k + 1)
        early = ready and self.mj is None
        if early:
            self._publish_ft(self.k + 1)
        self._integrate(wrenches_k)  # with F(t_k), held over the step
        if self.finished not in (None, 0):
            return  # runaway: stopped
        if ready:
            if not early:
                self._publish_ft(self.k)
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
        if self.values.paused:  # hold: sim time stops, the schedule restarts when resumed
            self._rt_next = now + dt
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
            self._integrate(self._applied())
            if self.finished is not None:
                return
        self._rt_published = True
        self._take_wrench(self.k, wait=False)  # zero-order hold: the newest wrench stamped by t_k
        self._publish_clock()
        self._publish_state()

    # ------------------------------------------------------------------ the step
    @timed("integrate")
    def _integrate(self, wrenches: list[tuple[int, np.ndarray]]) -> None:
        """Step k → k+1 with the commands in and ``wrenches`` (frame id, world wrench) held."""
        v = self.values
        self.tau_applied = self.tau.copy()
        try:
            if self.mj is None:
                nxt = step(self.robot, self.state, self.tau_applied, None, v.dt, v.integrator, v.substeps,
                           wrenches=wrenches)
            else:
                nxt, h = self.state, v.dt / v.substeps
                for _ in range(v.substeps):
                    nxt = self.mj.step(nxt, self.tau_applied, None, h, wrenches)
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
                             f"; lockstep: {self.waited_wrench} steps waited for their /external_wrench, "
                             f"{self.unattributed} commands not stepped on"))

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

    @timed("publish clock")
    def _publish_clock(self) -> None:
        self._clock_msg.clock = self._stamp()
        self.clock_pub.publish(self._clock_msg)
        self._clock_k = self.k

    def _publish_state(self) -> None:
        """The measured wrenches (and external joint torques) and the joint state for the current step."""
        self._publish_ft(self.k)
        self._publish_js()

    @timed("publish link sensors")
    def _publish_frame_sensors(self, k: int, applied: list) -> None:
        """ft_sensor/<frame>/wrench for each of ft_frames: the wrench of step k acting at that frame."""
        stamp = self._stamp_at(k)
        noise = self.values.wrench_noise
        for fid, pub, msg in self._frame_sensors:
            meas = self._contact(fid, applied)
            for f, w in applied:
                if f == fid:
                    meas += w
            if noise > 0:
                meas = meas + self.rng.normal(0.0, noise, 6)
            msg.header.stamp = stamp
            fill_wrench(msg.wrench, meas)
            pub.publish(msg)

    @timed("publish external torques")
    def _publish_external_torques(self) -> None:
        """external_joint_torques stamped t_k: Σ J_fᵀ F_f at θ_k over the wrenches of step k (before the state)."""
        model, data = self.robot.model, self.robot.data
        c = self.robot.configuration(self.state.q)
        tau = np.zeros(self.robot.nv)
        for fid, w in self._applied():
            tau += pin.computeFrameJacobian(model, data, c, fid, pin.LOCAL_WORLD_ALIGNED).T @ w
        if self.mj is not None:
            tau += self.mj.contact_joint_torques(self.state, self.tau_applied, self._applied())
        self._ext_msg.header.stamp = self._stamp()
        self._ext_msg.effort = _f64(tau)
        self._ext_pub.publish(self._ext_msg)
        for pub, msg, index in self._ext_groups:
            msg.header.stamp = self._ext_msg.header.stamp
            msg.effort = _f64(tau[index])
            pub.publish(msg)

    def _owner(self, fid: int) -> str:
        """The namespace of the effort group whose joints carry frame ``fid`` (its nearest group joint up the
        tree); '' for one arm, or a frame on no group's chain (a shared torso)."""
        model = self.robot.model
        named = [g for g in self.groups if g.ns]
        j = model.frames[fid].parentJoint
        while named and j > 0:
            for g in named:
                if model.names[j] in g.joint_names:
                    return g.ns
            j = model.parents[j]
        return ""

    def _contact(self, fid: int, applied: list) -> np.ndarray:
        """The scene's contact wrench at frame ``fid`` at the current state under the torques and the ``applied``
        wrenches of the step (world [f; n]; zero without MuJoCo)."""
        if self.mj is None:
            return np.zeros(6)
        return self.mj.contact_wrench(self.state, self.tau_applied, fid, applied)

    @timed("publish ft wrench")
    def _publish_ft(self, k: int) -> None:
        """Each group's ft_sensor/wrench stamped t_k: the external wrench of step k acting at its end-effector
        (world frame, at the frame's origin), plus noise: an ideal F/T sensor at the hand."""
        applied = self._applied()
        if self._frame_sensors:
            self._publish_frame_sensors(k, applied)
        stamp = self._stamp_at(k)
        noise = self.values.wrench_noise
        for g in self.groups:
            if g.ft_pub is None:
                continue
            meas = self._contact(g.ee_fid, applied)
            for fid, w in applied:
                if fid == g.ee_fid:
                    meas += w
            if noise > 0:
                meas = meas + self.rng.normal(0.0, noise, 6)
            g.ft_msg.header.stamp = stamp
            fill_wrench(g.ft_msg.wrench, meas)
            g.ft_pub.publish(g.ft_msg)
        if self._contacts_pub is not None and k == self.k and k % self.values.contacts_every == 0:
            self._contacts_pub.publish(contacts_msg(stamp, self.mj.contacts(self.state, self.tau_applied, applied)))

    @timed("publish joint_states")
    def _publish_js(self) -> None:
        if self._ext_pub is not None:
            self._publish_external_torques()
        js = self._js_msg  # one message object, refilled
        js.header.stamp = self._stamp()
        js.position = _f64(self.state.q)
        js.velocity = _f64(self.state.v)
        js.effort = _f64(self.tau_applied)
        self.js_pub.publish(js)
        if self.lockstep:
            self.awaiting = True
            for g in self.groups:
                g.answered = False
            self.sent_wall = self._now_wall()

    def _now_wall(self) -> float:
        return self._wall.now().nanoseconds * 1e-9


def main(args: list[str] | None = None) -> None:
    """Exit code: 0 at ``duration``, 3 on a runaway, 2 on a bad parameter."""
    raise SystemExit(run_node("hic_sim", HicSimNode, args, until=lambda node: node.finished))
