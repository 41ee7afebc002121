"""The ``hic_recorder`` node: records topics into a rosbag2-compatible MCAP bag folder.

Subscriptions are raw (serialized CDR): no decode/encode per message. Log time (``log_time``):
``header`` (default) is the message's header stamp, read from the CDR bytes, so sim time whatever
the recorder's clock; every other type (unstamped, or stamped otherwise: a ParameterEvent, which a
node stamps on the wall clock before its sim clock runs) takes the latest ``/clock`` seen, or where
none is recorded the latest header stamp: one time base in the bag. ``receipt`` is the node clock
on arrival. The publish time is always the receipt time. SIGINT/SIGTERM finalise the file
(summary, footer, metadata.yaml); after a SIGKILL every completed chunk is readable (see
:mod:`hic_common.bag`).
"""

from __future__ import annotations

import json
import signal
import struct
import time
from typing import Any

import rclpy
import rclpy.signals
from rclpy.node import Node

from hic_common.bag import BagFull, BagWriter, get_message, stamp_kind
from hic_common.errors import ConfigError, HicError
from hic_common.executor import LeanExecutor
from hic_common.node import Supervisor
from hic_common.qos import RECORDER, RECORDER_LATCHED
from hic_common.ros_params import NodeParameters
from hic_tools.topics import HIC_TOPICS, RECORDER_LOST_EXIT, RECORDER_SCHEMA, optional, topic_type

# A lockstep hic_sim starts once /joint_states has its subscribers; the recorder subscribes to it
# last, when every other recorded topic has a matched publisher, so step 0 of every topic is kept.
GATE_TOPIC = "/joint_states"
MANY_PUBLISHERS = ("/parameter_events", "/rosout")  # every node publishes these: no one sequence to count gaps in
DISCOVERY_PERIOD = 0.1  # [s] how often topics typed by discovery and snapshots are looked for
SNAPSHOT_RETRY = 1.0  # [s] a parameter request unanswered this long is sent again (a lost response)
GATE_TIMEOUT = 10.0  # [s] open the gate anyway after this long (at least snapshot_timeout)
SPIN_TIMEOUT = 0.05  # [s]
NAP = 0.002  # [s] between wake-ups: the samples of a few 1 kHz cycles are then taken in one (each wake-up costs
#              about as much CPU as two messages; the readers keep every sample meanwhile: KEEP_ALL)
DRAIN_QUIET = 0.2  # [s] at the end: drain until nothing new came for this long (the writers wait for this reader's
#                   acknowledgement of their last samples before they exit) ...
DRAIN_MAX = 3.0  # [s] ... but at most this long (a topic that keeps flowing must not hold the bag open
#                   past hic run's SIGKILL, 5 s after its SIGINT: the last chunk would be lost)

DUPLICATE_WINDOW = 64  # samples per stamped topic in which an exact copy counts as a re-send, not a new sample
SCHEMA = RECORDER_SCHEMA
LATCHED_TOPICS = ("/robot_description",)  # published once, transient local: read with a durable reader


class HicRecorderNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("hic_recorder", **kwargs)
        v = NodeParameters(self, SCHEMA).values  # all read-only: no live changes
        if not v.output:
            raise ConfigError("output", "a bag folder is required (-p output:=DIR)")
        self.bag = BagWriter(v.output, chunk_size=v.chunk_size, compression=v.compression)
        self.full = ""  # the disk stopped the recording (BagFull's words): the node ends with exit 1
        self.sequences: dict[str, list[int]] = {}  # topic -> [first, last publication sequence number, received]
        self.mixed: set[str] = set()  # topics whose samples come from several publishers: gaps not counted
        self.wanted = list(v.topics or HIC_TOPICS)
        self.from_first = set(v.from_first_topics)  # their publisher's sample 1 must be in the bag
        self.qos = RECORDER
        self.subscribed: set[str] = set()
        self.subs: dict[str, Any] = {}
        self.stamped: dict[str, str] = {}  # topic -> its type's stamp_kind
        self.by_header = v.log_time == "header"
        self.latest_stamp = 0  # [ns] the log time of messages without a header: the latest /clock (or header)
        self.clocked = False  # a /clock message came: only clocks advance latest_stamp from here
        self._recent: dict[str, dict[bytes, None]] = {}  # newest samples of each stamped topic: exact re-sends
        self.duplicates = 0
        self.started = time.monotonic()
        self.snapshot_timeout = v.snapshot_timeout
        self.snapshots: dict[str, object] = {n: None for n in v.snapshot_nodes}  # None: not taken yet
        self._late: set[str] = set()  # snapshot nodes not answering within snapshot_timeout (still asked)
        self._subscribe_known()
        self.create_timer(DISCOVERY_PERIOD, self._subscribe_known)  # topics typed by discovery come later
        self.get_logger().info(f"recording {len(self.wanted)} topics into {v.output}")

    def _subscribe_known(self) -> None:
        for topic, sub in self.subs.items():  # several publishers: their sequence numbers interleave, not counted
            if topic not in self.mixed and sub.get_publisher_count() > 1:
                self.mixed.add(topic)
        discovered = dict((n, t[0]) for n, t in self.get_topic_names_and_types() if t)
        self._snapshot()
        others_matched = all(sub.get_publisher_count() > 0 for t, sub in self.subs.items()
                             if t != GATE_TOPIC and not optional(t))
        snapshots_done = all(s is True or n in self._late for n, s in self.snapshots.items())
        waited = time.monotonic() - self.started
        gate_open = (others_matched and snapshots_done) or waited > max(GATE_TIMEOUT, self.snapshot_timeout)
        for topic in self.wanted:
            if topic in self.subscribed:
                continue
            if topic == GATE_TOPIC and len(self.wanted) > 1 and not gate_open:
                continue  # a lockstep sim starts when this subscriber appears: match the rest first
            type_name = topic_type(topic) or discovered.get(topic)
            if type_name is None:
                continue
            self.bag.add_topic(topic, type_name)
            self.stamped[topic] = stamp_kind(type_name)
            if topic in MANY_PUBLISHERS:
                self.mixed.add(topic)
            self.subs[topic] = self.create_subscription(
                get_message(type_name), topic, lambda data, info, t=topic: self._on_message(t, data, info),
                RECORDER_LATCHED if topic in LATCHED_TOPICS else self.qos, raw=True)
            self.subscribed.add(topic)

    def _snapshot(self) -> None:
        """Store each snapshot node's parameters (once) as MCAP metadata, asynchronously."""
        from rcl_interfaces.srv import GetParameters, ListParameters

        for name, state in list(self.snapshots.items()):
            if state is True:
                continue
            now = time.monotonic()
            if now - self.started > self.snapshot_timeout and name not in self._late:
                # (a node's first start on a machine compiles the law's kernel, ~10 s): the recording starts
                # without it, the snapshot is still taken when the node answers (MCAP metadata may come late)
                self._late.add(name)
                self.get_logger().warning(f"no parameter snapshot of /{name} yet after {self.snapshot_timeout} s: "
                                          "recording without waiting for it; it is stored when the node answers")
            if state is None:
                self.snapshots[name] = ("wait", None, self.create_client(ListParameters, f"/{name}/list_parameters"),
                                        self.create_client(GetParameters, f"/{name}/get_parameters"), now, [])
                continue
            phase, future, lister, getter, sent, names = state
            if phase == "wait" and lister.service_is_ready() and getter.service_is_ready():
                self.snapshots[name] = ("list", lister.call_async(ListParameters.Request()), lister, getter, now, [])
            elif phase in ("list", "get") and not future.done() and now - sent > SNAPSHOT_RETRY:
                # the answer was lost (Fast DDS drops a response whose reply path has not matched yet: "failed
                # to send response (timeout)" in the node's log): ask again
                client = lister if phase == "list" else getter
                client.remove_pending_request(future)
                request = ListParameters.Request() if phase == "list" else GetParameters.Request(names=names)
                self.snapshots[name] = (phase, client.call_async(request), lister, getter, now, names)
            elif phase == "list" and future.done():
                names = list(future.result().result.names)
                self.snapshots[name] = ("get", getter.call_async(GetParameters.Request(names=names)), lister, getter,
                                        now, names)
            elif phase == "get" and future.done():
                import json

                from rclpy.parameter import parameter_value_to_python

                answers = future.result().values
                if len(answers) != len(names):  # rclpy answers nothing if one name cannot be read
                    self.get_logger().warning(f"/{name} answered {len(answers)} of {len(names)} parameters; "
                                              "the bag's snapshot is incomplete (hic check may refuse it)")
                values = {n: parameter_value_to_python(v) for n, v in zip(names, answers, strict=False)}
                self.bag.add_metadata(f"ros_parameters/{name}",
                                      {n: json.dumps(list(v) if isinstance(v, (list, tuple)) or hasattr(v, "tolist")
                                                     else v) for n, v in values.items()})
                self.snapshots[name] = True
                self.get_logger().info(f"stored the parameters of /{name} ({len(values)})")

    def _on_message(self, topic: str, data: bytes, info: dict | None = None) -> None:
        seq = info.get("publication_sequence_number") if info else None
        if seq:  # the publisher's own count: a gap is a sample this recorder never got
            st = self.sequences.get(topic)
            if st is None:
                self.sequences[topic] = [seq, seq, 1]
            elif seq > st[1]:
                st[1], st[2] = seq, st[2] + 1
            else:  # not increasing: more than one publisher (or one restarted): its gaps are not this one's count
                self.mixed.add(topic)
        if self.stamped[topic]:
            recent = self._recent.setdefault(topic, {})
            if data in recent:
                # the same stamped sample again (a lockstep simulator re-sends a state nobody answered):
                # one copy in the bag, as one state was simulated
                self.duplicates += 1
                return
            recent[data] = None
            if len(recent) > DUPLICATE_WINDOW:
                del recent[next(iter(recent))]
        now = self.get_clock().now().nanoseconds
        log_time = now
        if self.by_header:
            kind = self.stamped[topic]
            if kind in ("clock", "header") and len(data) >= 12 and data[1] == 1:  # CDR little-endian
                sec, nsec = struct.unpack_from("<iI", data, 4)
                log_time = sec * 1_000_000_000 + nsec
                self.clocked |= kind == "clock"
                if kind == "clock" or not self.clocked:
                    self.latest_stamp = max(self.latest_stamp, log_time)
            else:
                log_time = self.latest_stamp
        if self.full:
            return
        try:
            self.bag.write(topic, data, log_time, publish_time_ns=now)
        except BagFull as exc:  # sealed at its last complete chunk: say so once, and stop recording
            self.full = str(exc)
            self.get_logger().error(self.full)

    def lost(self) -> dict[str, tuple[int, int]]:
        """Per topic with a gap: (samples never received, samples the publisher sent from the first received
        to the last), by the publisher's sequence numbers (one publisher per topic). On a ``from_first_topics``
        topic the count starts at the publisher's first sample (sequence number 1): samples it sent before its
        writer had matched this recorder are lost too."""
        out = {}
        for topic, (first, last, received) in self.sequences.items():
            start = 1 if topic in self.from_first else first
            sent = last - start + 1
            if topic not in self.mixed and received < sent:
                out[topic] = (sent - received, sent)
        return out

    def message_count(self) -> int:
        return sum(t.count for t in self.bag.topics.values())

    def close(self) -> None:
        for name, state in self.snapshots.items():
            if state is not True:
                self.get_logger().warning(f"the bag holds no parameter snapshot of /{name}: it never answered "
                                          "(hic plot and hic check need one; is the node running, on this domain?)")
        lost = self.lost()
        if not self.full:
            self.bag.add_metadata("hic_recording", {
                "lost": json.dumps({t: n for t, (n, _sent) in lost.items()}),
                "counted": json.dumps(sorted(set(self.sequences) - self.mixed))})
        if lost:
            self.get_logger().error("DATA LOST: " + ", ".join(f"{t} {n} of {sent} samples" for t, (n, sent)
                                                               in sorted(lost.items()))
                                    + " never reached the recorder (the publishers' own sequence numbers); the "
                                    "bag lacks them")
        self.bag.close()
        counts = {t.name: t.count for t in self.bag.topics.values()}
        self.get_logger().info(f"bag closed: {counts}" + (f"; {self.duplicates} exact re-sends of a stamped sample "
                                                          "dropped" if self.duplicates else ""))


def main(args: list[str] | None = None) -> None:
    supervisor = Supervisor()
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
    # one long-lived wait set: at 1 kHz a stock executor's rebuild per message cost as much CPU as the controller
    executor = LeanExecutor(node, take_all=True)
    try:
        while not stop["now"] and rclpy.ok() and not node.full and not supervisor.gone("hic_recorder"):
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
            time.sleep(NAP)
        # drain what is already queued: until nothing new came for DRAIN_QUIET (at most DRAIN_MAX)
        quiet_since, deadline = time.monotonic(), time.monotonic() + DRAIN_MAX
        count = node.message_count()
        while time.monotonic() - quiet_since < DRAIN_QUIET and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
            if node.message_count() != count:
                count, quiet_since = node.message_count(), time.monotonic()
    finally:
        node.close()
        node.destroy_node()
        rclpy.try_shutdown()
    if node.full:
        raise SystemExit(1)
    if node.lost():
        raise SystemExit(RECORDER_LOST_EXIT)
