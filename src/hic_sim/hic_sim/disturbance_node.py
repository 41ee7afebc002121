"""The ``hic_disturbance`` node: publishes ``/external_wrench`` (world frame) on sim time.

With ``time_source: clock`` (the default) it answers every ``/clock`` tick t with F(t) if that one
is new and with the wrenches F(t + j·preview), j = 1 … ``preview_steps``, it has not published
yet, each stamped with its time. It reads /clock on a reliable subscription of its own (no tick
lost in lockstep), so ``use_sim_time`` is not needed (it would only add rclpy's best-effort one).
With ``preview`` = the simulator's dt, a lockstep simulator applies F(t_k) over step k and finds
it already in when it needs it: the disturbance works ahead while the controller computes. With
``time_source: wall`` it publishes F(now) at ``rate`` on the node clock. Profiles: see
:class:`hic_sim.disturbance.Disturbance`.
"""

from __future__ import annotations

from typing import Any

from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg

from hic_controller.errors import HicError
from hic_controller.msgutil import nanoseconds, seconds, time_msg
from hic_controller.nodeutil import run_node
from hic_controller.params import Param, check_value, declare

from .disturbance import PROFILES, Disturbance

SCHEMA: tuple[Param, ...] = (
    Param("profile", "string", "step", "", "Shape of F(t)", choices=PROFILES),
    Param("force", "double[]", [0.0, 0.0, 0.0], "N", "Force amplitude, world frame [fx, fy, fz]"),
    Param("torque", "double[]", [0.0, 0.0, 0.0], "N·m", "Torque amplitude, world frame [nx, ny, nz]"),
    Param("start_time", "double", 0.0, "s", "When the profile starts (sim time)", min=0.0, max=1e9),
    Param("duration", "double", 0.0, "s", "Length of a pulse or ramp (sine: 0 = for ever)", min=0.0, max=1e9),
    Param("frequency", "double", 1.0, "Hz", "Sine frequency", min=0.0, max=1e4),
    Param("impulse_width", "double", 0.001, "s", "Width of an impulse (one sim step)", min=1e-6, max=10.0),
    Param("frame_id", "string", "world", "", "header.frame_id of the published wrench"),
    Param("time_source", "string", "clock", "", "clock: answer every /clock tick (its own reliable subscription: "
          "use_sim_time is not needed); wall: publish F(now) at rate on the node clock", choices=("clock", "wall"),
          read_only=True),
    Param("rate", "double", 1000.0, "Hz", "Publishing rate with time_source wall", min=0.1, max=1e5),
    Param("preview", "double", 0.001, "s", "The simulator's dt: on each /clock tick t also publish F(t + j preview), "
          "j = 1 .. preview_steps, so a lockstep step does not wait for its wrench (0 = only F(t))", min=0.0,
          max=10.0),
    Param("preview_steps", "int", 2, "", "How many steps ahead the preview reaches (0 = only F(t))", min=0, max=1000),
)


def _disturbance(values: dict[str, Any]) -> Disturbance:
    for p in SCHEMA:
        reason = check_value(p, values[p.name])
        if reason:
            raise HicError(reason)
    return Disturbance(values["profile"], tuple(values["force"]), tuple(values["torque"]), values["start_time"],
                       values["duration"], values["frequency"], values["impulse_width"])


class HicDisturbanceNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("hic_disturbance", **kwargs)
        self.values = declare(self, SCHEMA)
        self.profile = _disturbance(self.values)  # HicError on a bad initial value
        self.add_on_set_parameters_callback(self._on_set_parameters)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)  # deep: slow readers (recorders) lose nothing
        self.pub = self.create_publisher(WrenchStamped, "/external_wrench", qos)
        self.count = 0
        self._last_ns = -1  # stamp of the newest wrench published [ns]
        self._msg = WrenchStamped()  # one message object, refilled
        if self.values["time_source"] == "clock":
            self.create_subscription(ClockMsg, "/clock", self._on_clock, qos)
        else:
            self.create_timer(1.0 / self.values["rate"], lambda: self.publish_at(self.get_clock().now().to_msg()))

    def _on_set_parameters(self, params) -> SetParametersResult:
        candidate = dict(self.values)
        for prm in params:
            if prm.name in candidate:
                candidate[prm.name] = list(prm.value) if isinstance(prm.value, (list, tuple)) else prm.value
        try:
            profile = _disturbance(candidate)
        except (HicError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.values, self.profile = candidate, profile
        return SetParametersResult(successful=True)

    def _on_clock(self, msg: ClockMsg) -> None:
        ns = nanoseconds(msg.clock)
        if ns > self._last_ns:
            self.publish_at(msg.clock)
        preview = int(round(self.values["preview"] * 1e9))
        if preview > 0:
            for j in range(1, self.values["preview_steps"] + 1):
                t = ns + j * preview
                if t > self._last_ns:
                    self.publish_at(time_msg(t))

    def publish_at(self, stamp: Time) -> None:
        """Publish F(t) stamped t."""
        w = self.profile(seconds(stamp))
        m = self._msg
        m.header.stamp = stamp
        m.header.frame_id = self.values["frame_id"]
        (m.wrench.force.x, m.wrench.force.y, m.wrench.force.z,
         m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z) = (float(x) for x in w)
        self.pub.publish(m)
        self._last_ns = max(self._last_ns, nanoseconds(stamp))
        self.count += 1


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node("hic_disturbance", HicDisturbanceNode, args))
