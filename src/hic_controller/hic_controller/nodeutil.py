"""The thin ``main()`` every hic node shares: init, build, spin, shut down, exit code."""

from __future__ import annotations

from typing import Callable

from .errors import HicError


def run_node(prog: str, factory: Callable[[], object], args: list[str] | None = None,
             until: Callable[[object], int | None] | None = None) -> int:
    """Run a node until shutdown (or until ``until(node)`` returns an exit code); return the code.

    A construction error (a bad parameter) prints ``prog: reason`` and returns 2.
    """
    import rclpy
    import rclpy.executors

    rclpy.init(args=args)
    try:
        node = factory()
    except HicError as exc:
        print(f"{prog}: {exc}", flush=True)
        rclpy.try_shutdown()
        return 2
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node)
    code = 0
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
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


def flush_publishers(node, timeout_s: float = 3.0) -> None:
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
