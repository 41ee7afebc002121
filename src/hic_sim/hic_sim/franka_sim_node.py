"""The ``hic_franka_sim`` node: a simulated FR3 that speaks libfranka's protocol (:mod:`hic_sim.franka_sim`).

It is the robot, not a part of the controller: a process of its own, as a real arm is a machine of its own. A
libfranka client connects to ``address``; ``external_wrench`` (the disturbance node's, relative: the arm's
namespace) pushes the arm at ``apply_offset`` of its hand. ``hic_robot`` starts it for ``robot_ip: sim``. It
prints one line ``hic_franka_sim: ready at ADDRESS`` once a client can connect.
"""

from __future__ import annotations

import os
import time
from typing import Any

from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node

from hic_common.errors import ConfigError
from hic_common.msgutil import wrench_to_array
from hic_common.node import run_node
from hic_common.qos import DEEP_RELIABLE
from hic_common.ros_params import NodeParameters, ParameterizedNode

from .franka_sim import FrankaSim
from .parameters import FRANKA_SIM_SCHEMA

NODE = "hic_franka_sim"
READY_TIMEOUT = 30.0  # [s] the longest the simulated robot waits for its disturbance's publishers
READY = "hic_franka_sim: ready at "  # what the node prints once a client can connect (hic_robot waits for it)


class HicFrankaSimNode(ParameterizedNode, Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE, **kwargs)
        self.params = NodeParameters(self, FRANKA_SIM_SCHEMA)
        v = self.values
        self.sim = FrankaSim(v.address, v.initial_positions, v.apply_offset, v.realtime, v.joint_friction)
        try:
            self.sim.start()
        except OSError as exc:
            raise ConfigError("address", f"{v.address}: cannot serve libfranka's protocol there ({exc}): another "
                                         "robot or simulator has it; choose another loopback address") from None
        except RuntimeError as exc:
            raise ConfigError("address", str(exc)) from None
        self.sub = self.create_subscription(WrenchStamped, "external_wrench", self._on_wrench, DEEP_RELIABLE)
        self.rejected = 0
        self.received = 0
        self.exit_code: int | None = None
        self._parent = os.getppid()  # the process that started this robot: it ends with it (never orphaned)
        self.create_timer(0.5, self._check_parent)
        self._ready_by = time.monotonic() + READY_TIMEOUT
        self._ready = False
        self._ready_timer = self.create_timer(0.02, self._say_ready)
        self._say_ready()

    def _say_ready(self) -> None:
        """READY once start_wrench_publishers are matched (or after READY_TIMEOUT, said)."""
        if self._ready:
            return
        want, have = self.values.start_wrench_publishers, self.sub.get_publisher_count()
        if have < want and time.monotonic() < self._ready_by:
            return
        if have < want:
            self.get_logger().warning(f"{have} of {want} external_wrench publishers matched after {READY_TIMEOUT:g} s: "
                                      "ready anyway (a push published before they match is lost)")
        self._ready = True
        self._ready_timer.cancel()
        print(READY + self.values.address, flush=True)

    def _check_parent(self) -> None:
        if os.getppid() != self._parent:
            self.get_logger().info(f"the process that started it ({self._parent}) is gone: stopping")
            self.exit_code = 0

    def _on_wrench(self, msg: WrenchStamped) -> None:
        self.received += 1
        if self.received == 1:
            self.get_logger().info(f"external_wrench: the first wrench arrived; it pushes the hand at "
                                   f"{list(self.values.apply_offset)} m of fr3_hand from now on")
        try:
            self.sim.set_wrench(wrench_to_array(msg.wrench))
        except ValueError as exc:
            self.rejected += 1
            if self.rejected == 1:
                self.get_logger().error(f"external_wrench refused ({exc}); the last good wrench acts (counted: "
                                        "every refusal after this one is counted, not logged)")

    def destroy_node(self) -> None:
        self.sim.stop()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(NODE, HicFrankaSimNode, args, until=lambda node: node.exit_code))


if __name__ == "__main__":
    main()
