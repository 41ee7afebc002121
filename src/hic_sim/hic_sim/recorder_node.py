"""The ``hic_recorder`` node: records topics into a rosbag2-compatible MCAP bag folder.

Subscriptions are raw (serialized CDR): no decode/encode per message. Log time is the node's
clock at receipt (sim time with ``use_sim_time``). SIGINT/SIGTERM finalise the file (summary,
footer, metadata.yaml); after a SIGKILL every completed chunk is readable (see hic_sim.bag).
"""

from __future__ import annotations

import signal
import time
from typing import Any

import rclpy
import rclpy.executors
import rclpy.signals
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from hic_controller.errors import HicError
from hic_controller.params import Param, declare

from .bag import BagWriter

HIC_TOPICS = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/effort_controller/commands": "std_msgs/msg/Float64MultiArray",
    "/ft_sensor/wrench": "geometry_msgs/msg/WrenchStamped",
    "/external_wrench": "geometry_msgs/msg/WrenchStamped",
    "/hic_controller/status": "hic_msgs/msg/HicStatus",
}

def get_message(type_name: str):
    """The Python class of ``pkg/msg/Type``."""
    import importlib

    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


# A lockstep hic_sim starts once /joint_states has its subscribers; the recorder subscribes to it
# last, when every other recorded topic has a matched publisher, so step 0 of every topic is kept.
GATE_TOPIC = "/joint_states"

SCHEMA: tuple[Param, ...] = (
    Param("output", "string", "", "", "Bag folder to create (must not exist or be empty)", read_only=True),
    Param("topics", "string[]", list(HIC_TOPICS), "", "Topics to record ([] = the hic topics); others are "
          "typed by discovery", read_only=True),
    Param("chunk_size", "int", 256 * 1024, "B", "MCAP chunk size", min=1024, max=1 << 30, read_only=True),
    Param("compression", "string", "zstd", "", "Chunk compression", choices=("zstd", "lz4", "none"), read_only=True),
)


class HicRecorderNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("hic_recorder", **kwargs)
        v = declare(self, SCHEMA)
        if not v["output"]:
            raise HicError("output: a bag folder is required (-p output:=DIR)")
        self.bag = BagWriter(v["output"], chunk_size=v["chunk_size"], compression=v["compression"])
        self.wanted = list(v["topics"] or HIC_TOPICS)
        # KEEP_ALL + reliable: samples wait in the reader's history however far Python lags
        self.qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
        self.subscribed: set[str] = set()
        self.subs: dict[str, Any] = {}
        self.started = time.monotonic()
        self._subscribe_known()
        self.create_timer(0.1, self._subscribe_known)  # topics typed by discovery come later
        self.get_logger().info(f"recording {len(self.wanted)} topics into {v['output']}")

    def _subscribe_known(self) -> None:
        discovered = dict((n, t[0]) for n, t in self.get_topic_names_and_types() if t)
        others_matched = all(sub.get_publisher_count() > 0 for t, sub in self.subs.items() if t != GATE_TOPIC)
        gate_open = others_matched or time.monotonic() - self.started > 10.0
        for topic in self.wanted:
            if topic in self.subscribed:
                continue
            if topic == GATE_TOPIC and len(self.wanted) > 1 and not gate_open:
                continue  # a lockstep sim starts when this subscriber appears: match the rest first
            type_name = HIC_TOPICS.get(topic) or discovered.get(topic)
            if type_name is None:
                continue
            self.bag.add_topic(topic, type_name)
            self.subs[topic] = self.create_subscription(
                get_message(type_name), topic, lambda data, t=topic: self._on_message(t, data), self.qos, raw=True)
            self.subscribed.add(topic)

    def _on_message(self, topic: str, data: bytes) -> None:
        self.bag.write(topic, data, self.get_clock().now().nanoseconds)

    def message_count(self) -> int:
        return sum(t.count for t in self.bag.topics.values())

    def close(self) -> None:
        self.bag.close()
        counts = {t.name: t.count for t in self.bag.topics.values()}
        self.get_logger().info(f"bag closed: {counts}")


def main(args: list[str] | None = None) -> None:
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = {"now": False}

    def on_signal(signum, frame):  # SIGINT and SIGTERM: finish the bag
        stop["now"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        node = HicRecorderNode()
    except (HicError, FileExistsError) as exc:
        print(f"hic_recorder: {exc}", flush=True)
        rclpy.try_shutdown()
        raise SystemExit(2) from None
    try:
        while not stop["now"] and rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.05)
        # drain what is already queued: until nothing new came for 0.5 s (at most 60 s)
        quiet_since, deadline = time.monotonic(), time.monotonic() + 60.0
        count = node.message_count()
        while time.monotonic() - quiet_since < 0.5 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
            if node.message_count() != count:
                count, quiet_since = node.message_count(), time.monotonic()
    finally:
        node.close()
        node.destroy_node()
        rclpy.try_shutdown()
