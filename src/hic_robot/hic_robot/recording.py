"""Recording every cycle of the loop into a rosbag2/MCAP bag, from a writer thread of the node.

The node hands each cycle's messages, serialised by the loop's process (:mod:`hic_robot.loop_process`), to a
deque; this thread writes them with :class:`hic_common.bag.BagWriter` as ``hic_recorder`` would have recorded
them over DDS (``/joint_states``, the efforts, the measured and the applied wrench, ``/clock``, the status),
stamped with the robot's clock. Nothing is lost: the deque is unbounded, the writer drains it until the loop
has ended, and :attr:`written` counts what it wrote against the loop's own count. The controller's
parameters go into the bag's metadata (``ros_parameters/<node>``) before the first cycle and each accepted
change as a ``/parameter_events`` message, so ``hic check`` replays it.
"""

from __future__ import annotations

import collections
import json
import pathlib
import threading
from collections.abc import Callable

from hic_common.bag import DEFAULT_QOS, BagWriter

__all__ = ["CycleBag"]

IDLE = 0.005  # [s] the longest the writer waits for the next cycle's arrival (then it looks again)


class CycleBag:
    """Writes ``records`` (a deque, one item per cycle: its (topic, serialised message, stamp [ns]) tuples) into
    ``path`` until :meth:`close`. ``topics``: name → type (``pkg/msg/Type``). ``wait(n, timeout)`` blocks until
    more than n items have arrived since start (or ``timeout`` [s]) and returns how many have."""

    def __init__(self, path: pathlib.Path, records: collections.deque, topics: dict[str, str],
                 wait: Callable[[int, float], int], compression: str = "zstd") -> None:
        from rclpy.serialization import serialize_message

        self._serialize = serialize_message
        self.path = pathlib.Path(path)
        self.records = records
        self.wait = wait
        self.extra: collections.deque = collections.deque()  # (topic, message, stamp ns): parameter events
        self.writer = BagWriter(self.path, compression=compression)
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
        """One message (or its serialised bytes, as the loop's process sends them: every cycle's are)."""
        self.writer.write(topic, msg if isinstance(msg, bytes) else self._serialize(msg), stamp_ns)

    def _run(self) -> None:
        records, extra = self.records, self.extra
        window = 0
        try:
            while True:
                while extra:
                    self._write(*extra.popleft())
                if records:
                    for item in records.popleft():
                        self._write(*item)
                    self.written += 1
                    continue
                if self._closing.is_set():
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
