"""The ``hic_controller`` node: /joint_states + /ft_sensor/wrench in, efforts + HicStatus out.

One control cycle per JointState (mapped by joint name, never by index). In sim time the
cycle waits (briefly) for the wrench stamped at the same time, so lockstep runs are exact.
Every gain is a parameter, validated as a whole before it is accepted; a refused value keeps
the old one and says why. Faults (stale or malformed input, singular posture, saturation,
runaway) are flagged in the status every cycle and logged once when they start and end.
"""

from __future__ import annotations

import array
import math
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from hic_msgs.msg import HicStatus

from .errors import HicError
from .law import HicGains, HicLaw, HicOptions, Reference
from .model import ROBOTS, Task, load_robot
from .msgutil import f64 as _f64
from .msgutil import seconds as _stamp
from .nodeutil import run_node
from .params import Param, check_value, declare

GAIN_PARAMS = {"ee_inertia": "Me", "ee_damping": "Be", "ee_stiffness": "Ke", "joint_inertia": "Mj",
               "joint_damping": "Bj", "joint_stiffness": "Kj", "nullspace_weights": "W"}

SCHEMA: tuple[Param, ...] = (
    Param("robot", "string", "planar4", "", "Robot model by name", choices=tuple(ROBOTS), read_only=True),
    Param("ee_frame", "string", "", "", "End-effector frame ('' = the robot's default)", read_only=True),
    Param("task", "string", "", "", "Task space ('' = the robot's default)", choices=("", "planar", "position", "pose"),
          read_only=True),
    Param("mode", "string", "hic", "", "hic: HIC (eq. 6); impedance: conventional (eq. 3)", choices=("hic", "impedance")),
    Param("ee_inertia", "double[]", [], "kg", "Me: diagonal (l values) or full row-major (l*l)"),
    Param("ee_damping", "double[]", [], "N·s/m", "Be: diagonal or full row-major"),
    Param("ee_stiffness", "double[]", [], "N/m", "Ke: diagonal or full row-major"),
    Param("joint_inertia", "double[]", [], "kg·m²", "Mj: diagonal (m values) or full row-major (m*m)"),
    Param("joint_damping", "double[]", [], "N·m·s/rad", "Bj: diagonal or full row-major"),
    Param("joint_stiffness", "double[]", [], "N·m/rad", "Kj: diagonal or full row-major"),
    Param("nullspace_weights", "double[]", [], "", "W of the least-squares projection (eq. 11), SPD"),
    Param("compensation", "string", "task", "", "task: tau_comp = J^T Jbar^T h (paper); full: h",
          choices=("task", "full")),
    Param("accel_source", "string", "model", "", "theta_ddot in the Mj term: model (exact loop), measured, none",
          choices=("model", "measured", "none")),
    Param("singular_threshold", "double", 1e-6, "", "Eigenvalue ratio of Lambda^-1 below which J is singular",
          min=1e-12, max=0.5),
    Param("effort_limits", "double[]", [], "N·m", "Per-joint |tau| limit ([] = none)", min=0.0),
    Param("max_joint_velocity", "double", 50.0, "rad/s", "Runaway: safe stop above this joint speed",
          min=0.01, max=1e4),
    Param("max_task_error", "double", 2.0, "m", "Runaway: safe stop above this end-effector error",
          min=1e-4, max=100.0),
    Param("joint_targets", "double[]", [], "rad", "theta_d ([] = hold the first received posture)"),
    Param("input_timeout", "double", 0.5, "s", "Inputs older than this are stale (node clock: sim time under "
          "use_sim_time, so a paused lockstep sim is not stale)", min=0.001, max=60.0),
    Param("stale_action", "string", "zero", "", "On stale input: zero the efforts or hold the last",
          choices=("zero", "hold")),
    Param("wrench_sync_timeout", "double", 0.05, "s",
          "How long a cycle waits for the wrench stamped like its JointState (sim time)", min=0.0, max=5.0),
)

DEFAULT_GAINS = {
    "planar4": dict(Me=[1.0, 1.0], Be=[20.0, 20.0], Ke=[100.0, 100.0], Mj=[0.1, 0.01, 0.1, 0.01],
                    Bj=[20.0, 2.0, 20.0, 2.0], Kj=[1000.0, 100.0, 1000.0, 100.0], W=[50.0, 1.0, 50.0, 1.0]),
}


def default_gains(robot_name: str, dim: int, nv: int) -> dict[str, list[float]]:
    """Per-robot defaults: the paper's for planar4; a critically damped 20 rad/s hand otherwise."""
    if robot_name in DEFAULT_GAINS and dim == 2:
        return DEFAULT_GAINS[robot_name]
    ke = [400.0] * min(dim, 3) + [50.0] * max(dim - 3, 0)
    me = [1.0] * min(dim, 3) + [0.1] * max(dim - 3, 0)
    be = [2.0 * float(np.sqrt(k * m)) for k, m in zip(ke, me)]
    return dict(Me=me, Be=be, Ke=ke, Mj=[0.05] * nv, Bj=[5.0] * nv, Kj=[50.0] * nv, W=[1.0] * nv)


def build_law(robot, values: dict[str, Any]) -> HicLaw:
    """The law for a parameter set (the node's and ``scripts/hic check``'s single recipe)."""
    for p in SCHEMA:
        if p.name in values:
            reason = check_value(p, values[p.name])
            if reason:
                raise HicError(reason)
    gains = HicGains.from_values(robot.dim, robot.nv, **{k: values[p] for p, k in GAIN_PARAMS.items()})
    lim = values["effort_limits"]
    if lim and len(lim) != robot.nv:
        raise HicError(f"effort_limits: expected {robot.nv} values, got {len(lim)}")
    if values["joint_targets"] and len(values["joint_targets"]) != robot.nv:
        raise HicError(f"joint_targets: expected {robot.nv} values, got {len(values['joint_targets'])}")
    opts = HicOptions(mode=values["mode"], compensation=values["compensation"],
                      accel_source=values["accel_source"], singular_threshold=values["singular_threshold"],
                      effort_limits=np.array(lim) if lim else None,
                      max_joint_velocity=values["max_joint_velocity"], max_task_error=values["max_task_error"])
    return HicLaw(robot, gains, opts)


class FaultLog:
    """Logs a fault once when it starts (with its reason) and once when it clears."""

    def __init__(self, logger) -> None:
        self._logger = logger
        self._active: dict[str, str] = {}
        self.seen: list[str] = []  # every fault raised so far, in order

    def set(self, name: str, active: bool, reason: str = "") -> None:
        if active and self._active.get(name) != reason:  # new, or a different reason
            self._active.pop(name, None)
            self._active[name] = reason
            self._logger.warning(f"{name}: {reason}")
            if name not in self.seen:
                self.seen.append(name)
        elif not active and name in self._active:
            del self._active[name]
            self._logger.info(f"{name}: cleared")

    def reason(self) -> str:
        """The reason of the most recent active fault ('' when none)."""
        return next(reversed(self._active.values()), "")


class HicControllerNode(Node):
    """Hierarchical Impedance Controller as a ROS 2 node (see module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("hic_controller", **kwargs)
        robot_name = self._declare_robot()
        self.robot = load_robot(robot_name, self._early("ee_frame") or None, self._early("task") or None)
        g = default_gains(robot_name, self.robot.dim, self.robot.nv)
        defaults = {p: g[k] for p, k in GAIN_PARAMS.items()}
        self.values = declare(self, [p for p in SCHEMA if p.name != "robot"], defaults)
        self.values["robot"] = robot_name
        self.law = self._build_law(self.values)  # raises HicError on bad initial values
        self.parameter_revision = 0
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.faults = FaultLog(self.get_logger())
        self.ref: Reference | None = None
        self.wrench = np.zeros(6)
        self.wrench_stamp: float | None = None
        self.wrench_recv: float | None = None
        self.state_recv: float | None = None
        self.pending: JointState | None = None
        self.pending_wall = 0.0
        self.last_tau = np.zeros(self.robot.nv)
        self.runaway_stopped = False
        self.rejected = False
        self.stale = False
        self.cycles = 0
        self._q_first: np.ndarray | None = None
        self._max_motion: np.ndarray | None = None
        self._max_leak = 0.0
        self._max_error = 0.0
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._index: tuple[tuple[str, ...], np.ndarray] | None = None
        self._prev_v: tuple[float, np.ndarray] | None = None

        self._effort_msg = Float64MultiArray()
        self._effort_msg.layout.dim = [MultiArrayDimension(label="joints", size=self.robot.nv, stride=self.robot.nv)]
        self._status_msg = HicStatus(task=self.robot.task.value, joint_names=list(self.robot.joint_names))
        self._empty = array.array("d")
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)  # deep: slow readers (recorders) lose nothing
        self.effort_pub = self.create_publisher(Float64MultiArray, "/effort_controller/commands", qos)
        # transient local: a tool that joins late (scripts/hic run's monitor) still gets the newest status
        self.status_pub = self.create_publisher(HicStatus, "~/status", QoSProfile(
            depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        # inputs: only the newest sample matters to a controller (a deep queue would add latency)
        latest = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(JointState, "/joint_states", self._on_joint_state, latest)
        self.create_subscription(WrenchStamped, "/ft_sensor/wrench", self._on_wrench, latest)
        self.create_subscription(PoseStamped, "~/target_pose", self._on_target_pose, qos)
        self.create_timer(0.005, self._sync_watchdog, clock=self._wall)
        self.create_timer(0.02, self._stale_watchdog)  # node clock: sim time under use_sim_time
        self.get_logger().info(
            f"robot {robot_name} ({self.robot.nv} joints), frame {self.robot.ee_frame}, task "
            f"{self.robot.task.value}, mode {self.values['mode']}")

    # ------------------------------------------------------------------ parameters
    def _declare_robot(self) -> str:
        robot_param = SCHEMA[0]
        declare(self, [robot_param])
        return self.get_parameter("robot").value

    def _early(self, name: str) -> str:
        """Value of a read-only string parameter before the whole schema is declared."""
        overrides = self._parameter_overrides
        return overrides[name].value if name in overrides else ""

    def _build_law(self, values: dict[str, Any]) -> HicLaw:
        return build_law(self.robot, values)

    def _on_set_parameters(self, params) -> SetParametersResult:
        candidate = dict(self.values)
        for prm in params:
            if prm.name not in candidate:
                continue  # use_sim_time and other rclpy parameters
            value = prm.value
            if isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
                value = [float(x) for x in value]
            candidate[prm.name] = value
        try:
            law = self._build_law(candidate)
        except (HicError, ValueError) as exc:
            self.get_logger().warning(f"parameter change refused: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        self.law = law
        self.parameter_revision += 1
        targets_changed = candidate["joint_targets"] != self.values["joint_targets"]
        self.values = candidate
        if targets_changed and self.ref is not None and candidate["joint_targets"]:
            self.ref.q_d = np.array(candidate["joint_targets"])
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ inputs
    def _on_wrench(self, msg: WrenchStamped) -> None:
        f, t = msg.wrench.force, msg.wrench.torque
        w = np.array([f.x, f.y, f.z, t.x, t.y, t.z])
        if not np.isfinite(w).all():
            self.faults.set("input rejected", True, "wrench contains NaN or inf")
            self.rejected = True
            return
        self.wrench = w
        self.wrench_stamp = _stamp(msg.header.stamp)
        self.wrench_recv = self._now_node()
        if self.pending is not None and self.wrench_stamp >= _stamp(self.pending.header.stamp):
            pending, self.pending = self.pending, None
            self._cycle(pending)

    def _on_target_pose(self, msg: PoseStamped) -> None:
        if self.ref is None:
            self.get_logger().warning("target pose ignored: no joint state received yet")
            return
        p, o = msg.pose.position, msg.pose.orientation
        pos = np.array([p.x, p.y, p.z])
        quat = np.array([o.x, o.y, o.z, o.w])
        if not (np.isfinite(pos).all() and np.isfinite(quat).all()) or np.linalg.norm(quat) < 1e-6:
            self.faults.set("input rejected", True, "target pose contains NaN or a zero quaternion")
            return
        import pinocchio as pin

        self.ref.x_d = pos[:2] if self.robot.task is Task.PLANAR else pos
        self.ref.R_d = pin.Quaternion(quat / np.linalg.norm(quat)).toRotationMatrix()

    def _map_joints(self, msg: JointState) -> tuple[np.ndarray, np.ndarray] | str:
        names = tuple(msg.name)
        if self._index is None or self._index[0] != names:
            where = {n: i for i, n in enumerate(names)}
            missing = [n for n in self.robot.joint_names if n not in where]
            if missing:
                return f"joint state lacks joints {missing}"
            self._index = (names, np.array([where[n] for n in self.robot.joint_names]))
        idx = self._index[1]
        if len(msg.position) != len(names) or len(msg.velocity) != len(names):
            return (f"joint state has {len(names)} names but {len(msg.position)} positions and "
                    f"{len(msg.velocity)} velocities")
        q = np.asarray(msg.position, dtype=float)[idx]
        v = np.asarray(msg.velocity, dtype=float)[idx]
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            return "joint state contains NaN or inf"
        return q, v

    def _on_joint_state(self, msg: JointState) -> None:
        self.state_recv = self._now_node()
        stamp = _stamp(msg.header.stamp)
        sync = self.values["wrench_sync_timeout"]
        if (self.use_sim_time_active() and sync > 0 and self.wrench_stamp is not None
                and self.wrench_stamp < stamp):
            self.pending, self.pending_wall = msg, self._now_wall()
            return  # the wrench for this stamp is on its way: _on_wrench or the watchdog runs it
        self._cycle(msg)

    def use_sim_time_active(self) -> bool:
        return bool(self.get_parameter("use_sim_time").value)

    # ------------------------------------------------------------------ the cycle
    def _cycle(self, msg: JointState) -> None:
        mapped = self._map_joints(msg)
        if isinstance(mapped, str):
            self.rejected = True
            self.faults.set("input rejected", True, mapped)
            self._publish_status(msg, None)
            return
        self.rejected = False
        self.faults.set("input rejected", False)
        q, v = mapped
        if self.ref is None:
            self.ref = Reference.hold(self.robot, q)
            if self.values["joint_targets"]:
                self.ref.q_d = np.array(self.values["joint_targets"])
        qdd_meas = None
        t = _stamp(msg.header.stamp)
        if self._prev_v is not None and t > self._prev_v[0]:
            qdd_meas = (v - self._prev_v[1]) / (t - self._prev_v[0])
        self._prev_v = (t, v)
        f_task = _task_wrench(self.robot.task, self.wrench)
        if self.runaway_stopped:
            tau, result = np.zeros(self.robot.nv), None
        else:
            try:
                result = self.law.compute(q, v, f_task, self.ref, qdd_meas)
            except HicError as exc:
                self.faults.set("input rejected", True, str(exc))
                self._publish_status(msg, None)
                return
            except Exception as exc:  # noqa: BLE001 - never die in the loop: stop safely instead
                self.runaway_stopped = True
                self.get_logger().error(f"control law failed ({type(exc).__name__}: {exc}); safe stop (zero efforts)")
                self._publish_effort(np.zeros(self.robot.nv))
                self._publish_status(msg, None, np.zeros(self.robot.nv))
                return
            tau = result.tau
            self._update_stats(q, result)
            if result.runaway:
                self.faults.set("runaway stopped", True, result.runaway_reason)
                self.runaway_stopped = True
                self.get_logger().error(f"runaway: {result.runaway_reason}; safe stop (zero efforts) until restart")
            self.faults.set("singular posture", result.singular, "J near singular: damped inverse in use")
            self.faults.set("torque saturated", result.saturated, "efforts clipped to effort_limits")
        stale_now = self._input_stale()
        if stale_now:
            tau = np.zeros(self.robot.nv) if self.values["stale_action"] == "zero" else self.last_tau
        self._publish_effort(tau)
        self.cycles += 1
        self._publish_status(msg, result, tau)

    def _update_stats(self, q: np.ndarray, r) -> None:
        """Running maxima since the first cycle (HicStatus' 'since the controller started' block)."""
        if self._q_first is None:
            self._q_first = q.copy()
            self._max_motion = np.zeros_like(q)
        np.maximum(self._max_motion, np.abs(q - self._q_first), out=self._max_motion)
        self._max_leak = max(self._max_leak, r.nullspace_leak)
        err = math.sqrt(float(r.dX @ r.dX))
        self._max_error = max(self._max_error, err)

    def _input_stale(self) -> bool:
        now = self._now_node()
        timeout = self.values["input_timeout"]
        wrench_age = None if self.wrench_recv is None else now - self.wrench_recv
        stale = wrench_age is not None and wrench_age > timeout
        self.stale = stale
        self.faults.set("input stale", stale, f"wrench older than input_timeout {timeout} s")
        return stale

    def _sync_watchdog(self) -> None:
        if self.pending is not None and self._now_wall() - self.pending_wall > self.values["wrench_sync_timeout"]:
            pending, self.pending = self.pending, None
            self._cycle(pending)  # the wrench did not come: run with the latest one

    def _stale_watchdog(self) -> None:
        """Stale input, on the node's clock: a paused lockstep simulation is not a stale robot."""
        now = self._now_node()
        if self.state_recv is None:
            return
        timeout = self.values["input_timeout"]
        if now - self.state_recv > timeout:
            if not self.stale:
                self.stale = True
                self.faults.set("input stale", True, f"no joint state for more than input_timeout {timeout} s")
                if self.values["stale_action"] == "zero":
                    self._publish_effort(np.zeros(self.robot.nv))
                stale_msg = JointState()
                stale_msg.header.stamp = self.get_clock().now().to_msg()
                self._publish_status(stale_msg, None)
        elif self.stale and (self.wrench_recv is None or now - self.wrench_recv <= timeout):
            self.stale = False
            self.faults.set("input stale", False)

    def _now_wall(self) -> float:
        return self._wall.now().nanoseconds * 1e-9

    def _now_node(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # ------------------------------------------------------------------ outputs
    def _publish_effort(self, tau: np.ndarray) -> None:
        msg = self._effort_msg  # one message object, refilled: construction costs more than the data
        msg.data = _f64(tau)
        self.effort_pub.publish(msg)
        self.last_tau = np.array(tau, dtype=float)

    def _publish_status(self, state: JointState, r, tau: np.ndarray | None = None) -> None:
        s = self._status_msg
        s.header.stamp = state.header.stamp
        s.mode = self.values["mode"]
        empty = self._empty
        if r is not None:
            s.tau = _f64(r.tau if tau is None else tau)
            s.tau_effector = _f64(r.tau_effector)
            s.tau_comp = _f64(r.tau_comp)
            s.tau_add_star = _f64(r.tau_add_star)
            s.tau_add = _f64(r.tau_add)
            s.ee_error = _f64(r.dX)
            s.ee_error_rate = _f64(r.dX_dot)
            s.f_ext = _f64(r.f_ext)
            s.nullspace_leak = r.nullspace_leak
            s.lambda_condition = r.lambda_condition if math.isfinite(r.lambda_condition) else 1e300
            s.manipulability = r.manipulability
            s.compute_time_us = r.compute_time_us
            s.singular = r.singular
            s.torque_saturated = r.saturated
        else:
            s.tau = empty if tau is None else _f64(tau)
            s.tau_effector = s.tau_comp = s.tau_add_star = s.tau_add = empty
            s.ee_error = s.ee_error_rate = s.f_ext = empty
            s.nullspace_leak = s.lambda_condition = s.manipulability = s.compute_time_us = 0.0
            s.singular = s.torque_saturated = False
        s.parameter_revision = self.parameter_revision
        s.input_stale = self.stale
        s.input_rejected = self.rejected
        s.runaway_stopped = self.runaway_stopped
        s.fault_message = self.faults.reason()
        s.cycles = self.cycles
        s.max_nullspace_leak = self._max_leak
        s.max_ee_error = self._max_error
        if self._max_motion is not None:
            s.max_joint_motion = _f64(self._max_motion)
        if len(s.faults_seen) != len(self.faults.seen):  # only grows: refilled when it does
            s.faults_seen = list(self.faults.seen)
        self.status_pub.publish(s)


def _task_wrench(task: Task, w: np.ndarray) -> np.ndarray:
    return w[:2] if task is Task.PLANAR else (w[:3] if task is Task.POSITION else w)


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node("hic_controller", HicControllerNode, args))
