"""The ``hic_disturbance`` node: publishes ``external_wrench`` (world frame) on sim time.

The topic is relative: ``/external_wrench`` at the root, ``/<ns>/external_wrench`` in an arm's
namespace (one disturbance per arm). ``header.frame_id`` names the robot frame the wrench acts
at (``apply_frame``); ``world`` or empty means the simulator's end-effector of that topic.

With ``time_source: clock`` (the default) it answers every ``/clock`` tick t with F(t) if that one
is new and with the wrenches F(t + j·preview), j = 1 … ``preview_steps``, it has not published
yet, each stamped with its time. It reads /clock on a reliable subscription of its own (no tick
lost in lockstep), so ``use_sim_time`` is not needed (it would only add rclpy's best-effort one).
With ``preview`` = the simulator's dt, a lockstep simulator applies F(t_k) over step k and finds
it already in when it needs it: the disturbance works ahead while the controller computes. With
``time_source: wall`` it publishes F(now) at ``rate`` on the node clock. Profiles: see
:class:`hic_sim.disturbance.Disturbance`; parameters: :data:`hic_sim.parameters.DISTURBANCE_SCHEMA`.
"""

from __future__ import annotations

from typing import Any

from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg

from hic_common.msgutil import fill_wrench, nanoseconds, seconds, time_msg
from hic_common.node import run_node
from hic_common.profiling import loop_starts, timed
from hic_common.qos import DEEP_RELIABLE
from hic_common.ros_params import NodeParameters, ParameterizedNode
from hic_common.schema import ParamValues

from .disturbance import Disturbance
from .parameters import DISTURBANCE_SCHEMA

SCHEMA = DISTURBANCE_SCHEMA


def profile_of(values: ParamValues) -> Disturbance:
    """The disturbance profile a parameter set configures (ConfigError naming the parameter)."""
    return Disturbance(values.profile, values.force, values.torque, values.start_time, values.duration,
                       values.frequency, values.impulse_width)


class HicDisturbanceNode(ParameterizedNode, Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("hic_disturbance", **kwargs)
        # declared and validated at start (ConfigError: exit 2) and on every set
        self.params: NodeParameters[Disturbance] = NodeParameters(self, SCHEMA, check=profile_of)
        qos = DEEP_RELIABLE
        # relative: /external_wrench at the root, /<ns>/external_wrench in an arm's namespace
        self.pub = self.create_publisher(WrenchStamped, "external_wrench", qos)
        self.count = 0
        self._last_ns = -1  # stamp of the newest wrench published [ns]
        self._msg = WrenchStamped()  # one message object, refilled
        if self.values.time_source == "clock":
            self.create_subscription(ClockMsg, "/clock", self._on_clock, qos)
        else:
            self.create_timer(1.0 / self.values.rate, lambda: self.publish_at(self.get_clock().now().to_msg()))

    @property
    def profile(self) -> Disturbance:
        return self.params.built

    def _on_clock(self, msg: ClockMsg) -> None:
        if self.count == 0:
            loop_starts()
        ns = nanoseconds(msg.clock)
        if ns > self._last_ns:
            self.publish_at(msg.clock)
        preview = int(round(self.values.preview * 1e9))
        if preview > 0:
            for j in range(1, self.values.preview_steps + 1):
                t = ns + j * preview
                if t > self._last_ns:
                    self.publish_at(time_msg(t))

    @timed("profile and publish")
    def publish_at(self, stamp: Time) -> None:
        """Publish F(t) stamped t."""
        w = self.profile(seconds(stamp))
        m = self._msg
        m.header.stamp = stamp
        m.header.frame_id = self.values.apply_frame or self.values.frame_id
        fill_wrench(m.wrench, w)
        self.pub.publish(m)
        self._last_ns = max(self._last_ns, nanoseconds(stamp))
        self.count += 1


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node("hic_disturbance", HicDisturbanceNode, args))
