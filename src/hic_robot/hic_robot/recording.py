"""In-process recording: every cycle of the loop into a rosbag2/MCAP bag, from a writer thread.

The loop hands each cycle's record to a deque (:meth:`RobotLoop.tap <hic_robot.loop.RobotLoop.tap>`); this
thread turns them into the messages ``hic_recorder`` would have recorded over DDS (``/joint_states``, the
efforts, the measured and the applied wrench, ``/clock``, the status) and writes them with
:class:`hic_common.bag.BagWriter`, stamped with the robot's clock. Nothing is lost: the deque is
unbounded, the writer drains it until the loop has ended, and :attr:`written` counts what it wrote against the
loop's own count. The controller's parameters go into the bag's metadata (``ros_parameters/<node>``) before
the first cycle and each accepted change as a ``/parameter_events`` message, so ``hic check`` replays it.
"""

from __future__ import annotations

import collections
import json
import pathlib
import threading
import time

from hic_common.bag import DEFAULT_QOS, BagWriter

from .loop import WorkCost

__all__ = ["CycleBag"]

POLL = 1e-4  # [s] the writer's sleep when there is nothing to do and no loop to wait for
IDLE = 0.005  # [s] the longest the writer waits for the loop's next quiet window (then it looks again)


class CycleBag:
    """Writes ``records`` (a loop's tap) into ``path`` until :meth:`close`; ``messages(record)`` turns a record
    into (topic, message, stamp [ns]) tuples. ``topics``: name → type (``pkg/msg/Type``)."""

    def __init__(self, path: pathlib.Path, records: collections.deque, topics: dict[str, str], messages,
                 compression: str = "zstd", may_work=None, wait=None, priority: int = 0) -> None:
        from rclpy.serialization import serialize_message

        self._serialize = serialize_message
        self.path = pathlib.Path(path)
        self.records = records
        self.messages = messages
        self.may_work = may_work or (lambda _margin=0.0: True)  # the loop's quiet window (with this long left)
        # wait(n, timeout): block until the loop's quiet window after the n-th opens (RobotLoop.wait_window)
        self.wait = wait or (lambda _n, timeout: time.sleep(min(timeout, POLL)) or 0)
        self.extra: collections.deque = collections.deque()  # (topic, message, stamp ns): parameter events
        self.writer = BagWriter(self.path, compression=compression)
        # SCHED_FIFO of the writer's thread (0: normal): just below the loop's, so that a loaded machine does not
        # starve it; it works only in the loop's quiet windows, so it never delays a cycle
        self.priority = priority
        for name, type_name in topics.items():
            self.writer.add_topic(name, type_name, DEFAULT_QOS)
        self.written = 0  # cycles written
        self.error = ""
        self._closing = threading.Event()
        self._thread = threading.Thread(target=self._run, name="hic_robot_bag", daemon=True)

    def add_parameters(self, node: str, values: dict) -> None:
        """The node's parameters at start (MCAP metadata, as hic_recorder stores them)."""
        self.writer.add_metadata(f"ros_parameters/{node}", {
            n: json.dumps(list(v) if isinstance(v, (list, tuple)) or hasattr(v, "tolist") else v)
            for n, v in values.items()})

    def start(self) -> None:
        self._thread.start()

    def _write(self, topic: str, msg, stamp_ns: int) -> None:
        self.writer.write(topic, self._serialize(msg), stamp_ns)

    def _run(self) -> None:
        if self.priority > 0:
            from .loop import thread_fifo

            thread_fifo(self.priority)  # refused without CAP_SYS_NICE: the writer then runs as it is
        records, extra = self.records, self.extra
        window = 0
        cost = WorkCost()  # one piece of the writer's work [s]: begun only while the window has that long left
        pending: collections.deque = collections.deque()  # the messages of the record being written
        try:
            while True:
                while extra:
                    self._write(*extra.popleft())
                if (pending or records) and (self.may_work(cost.margin) or self._closing.is_set()):
                    begin = time.perf_counter()
                    if not pending:  # one message at a time: the window is looked at between any two
                        pending.extend(self.messages(records.popleft()))
                    else:
                        self._write(*pending.popleft())
                        if not pending:
                            self.written += 1
                    cost.took(time.perf_counter() - begin)
                    continue
                if self._closing.is_set() and not records and not pending:
                    break
                window = self.wait(window, IDLE)
        except Exception as exc:  # noqa: BLE001 - said by close(): the recording stopped, the loop goes on
            self.error = f"{type(exc).__name__}: {exc}"

    def close(self, timeout: float = 60.0, last: tuple = ()) -> None:
        """Write what is left, then ``last`` ((topic, message, stamp ns): after every cycle), then finish the bag
        (its summary and metadata.yaml)."""
        self._closing.set()
        if self._thread.is_alive():
            self._thread.join(timeout)
        try:
            for item in last if not self.error else ():
                self._write(*item)
        except OSError as exc:  # BagFull: the disk stopped it at the very end (sealed at its last chunk)
            self.error = f"{type(exc).__name__}: {exc}"
        self.writer.close()
