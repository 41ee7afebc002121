"""The thin ``main()`` every hic node shares: init, build, spin, shut down, exit code.

``run_node`` builds the node (a :class:`~hic_common.errors.HicError` at construction, e.g. a
refused parameter, prints ``prog: reason`` and exits 2), spins it on :class:`LeanExecutor`,
paces a wall-clock node by its ``next_deadline()``/``on_deadline()``, and on the way out
waits for reliable readers to acknowledge what was published (bounded by ``FLUSH_TIMEOUT``).

A node that ``hic run`` started (``HIC_SUPERVISOR_PID`` in its environment) ends, as on Ctrl-C, when that
process is gone however it ended (SIGKILL, a crash): the nodes run in sessions of their own, so nothing else
would stop them, and a system left behind keeps stepping on its domain (the next run there is refused).
"""

from __future__ import annotations

import gc
import os
import sys
import time
from collections.abc import Callable

from .errors import HicError
from .executor import LeanExecutor

SPIN_TIMEOUT = 0.1  # [s] longest wait of one spin, so that shutdown and `until` are seen
FLUSH_TIMEOUT = 3.0  # [s] longest wait at exit for readers to acknowledge the last samples
SUPERVISOR_ENV = "HIC_SUPERVISOR_PID"  # set by hic run for the nodes it starts: the pid of their supervisor
SUPERVISOR_CHECK = 0.5  # [s] between two looks whether the supervisor still lives


class Supervisor:
    """Whether the ``hic run`` that started this process still lives (:data:`SUPERVISOR_ENV`; a process started
    otherwise has none and never sees it gone). Looked at most every :data:`SUPERVISOR_CHECK` s (a parent that
    dies re-parents its children: ``getppid()`` then differs)."""

    def __init__(self) -> None:
        text = os.environ.pop(SUPERVISOR_ENV, "")  # this process's alone: not for the processes it starts
        pid = int(text) if text.isdigit() else None
        self.pid = pid if pid == os.getppid() else None  # (inherited from further up: not this one's parent)
        self._next = 0.0

    def gone(self, prog: str) -> bool:
        if self.pid is None:
            return False
        now = time.monotonic()
        if now < self._next:
            return False
        self._next = now + SUPERVISOR_CHECK
        if os.getppid() == self.pid:
            return False
        print(f"{prog}: hic run (pid {self.pid}) that started this node is gone: ending as on Ctrl-C", flush=True,
              file=sys.stderr)
        self.pid = None
        return True


def run_node(prog: str, factory: Callable[[], object], args: list[str] | None = None,
             until: Callable[[object], int | None] | None = None) -> int:
    """Run a node until shutdown (or until ``until(node)`` returns an exit code); return the code.

    A construction error (a bad parameter) prints ``prog: reason`` and returns 2.
    """
    import rclpy
    import rclpy.executors

    supervisor = Supervisor()  # first: the processes the node starts do not inherit it
    try:
        rclpy.init(args=args)
    except Exception as exc:  # noqa: BLE001 - rcl's own parse errors of arguments and parameter files
        text = " ".join(str(exc).split())
        hint = (" (a YAML sequence of doubles must not hold an integer: write 0.0, not 0; hic run does this for "
                "you)" if "do not belong" in text else "")
        print(f"{prog}: cannot start: {text}{hint}", flush=True)
        return 2
    try:
        node = factory()
    except HicError as exc:
        print(f"{prog}: {exc}", flush=True)
        rclpy.try_shutdown()
        return 2
    executor = LeanExecutor(node)
    # Everything built so far (modules, the model, the node) lives until exit: take it out of the
    # garbage collector's sight, so that a full collection in the loop costs microseconds, not
    # the milliseconds that make a 1 kHz node miss its deadlines.
    gc.collect()
    gc.freeze()
    next_deadline = getattr(node, "next_deadline", None)  # a node paced on the wall clock (hic_sim realtime)
    code = 0
    try:
        while rclpy.ok() and not supervisor.gone(prog):
            timeout = SPIN_TIMEOUT
            due = next_deadline() if next_deadline is not None else None
            if due is not None:
                timeout = min(timeout, max(0.0, due - time.monotonic()))
            executor.spin_once(timeout)
            if due is not None and time.monotonic() >= due:
                node.on_deadline()
            if until is not None and (done := until(node)) is not None:
                code = done
                break
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        flush_publishers(node)
        node.destroy_node()
        rclpy.try_shutdown()
    return code


def flush_publishers(node, timeout_s: float = FLUSH_TIMEOUT) -> None:
    """Wait until every reliable subscriber acknowledged what ``node`` published (bounded).

    A writer destroyed with samples still unacknowledged loses them for slow readers (a
    recorder catching up): the simulator's last state would be missing from the bag.
    """
    from rclpy.duration import Duration

    for pub in list(getattr(node, "publishers", [])):
        try:
            pub.wait_for_all_acked(Duration(seconds=timeout_s))
        except Exception:  # noqa: BLE001 - best effort at shutdown (context already gone, ...)
            pass
