"""LeanExecutor: one long-lived wait set for a node in a 1 kHz loop (see the class)."""

from __future__ import annotations

from .profiling import PROFILE, cpu, name_process, now

__all__ = ["LeanExecutor"]

REFRESH_EVERY = 1000  # spins between checks for entities created in a message callback


class LeanExecutor:
    """Spins one node with little Python per message, for nodes in a 1 kHz loop.

    rclpy's SingleThreadedExecutor rebuilds its wait set, a timeout timer and a task per
    callback at every wake-up, several times what taking the message from one long-lived wait set
    costs (``scripts/bench dds`` prints both; docs/benchmarks.md). This
    waits on the node's subscriptions, timers, services, clients and guard conditions at once,
    takes ready messages itself and calls the subscription's callback, and runs due timers;
    anything else that is ready (a parameter service request, a client's response, a guard
    condition) goes to a SingleThreadedExecutor on the same node, so rclpy keeps handling it
    (QoS event callbacks run then too). Plain-function callbacks only (no coroutines).
    """

    def __init__(self, node, take_all: bool = False) -> None:
        """``take_all``: at each wake-up take every message waiting on the ready subscriptions, not one each, and
        hand them on in the order they were published (their source timestamps): a node that need not answer
        each message at once (the recorder) wakes less often and keeps their order across topics."""
        import rclpy.executors
        from rclpy.impl.implementation_singleton import rclpy_implementation
        from rclpy.signals import SignalHandlerGuardCondition

        self._rclpy = rclpy_implementation
        self.node = node
        self.context = node.context
        self.take_all = take_all
        self.fallback = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.fallback.add_node(node)
        self._sigint = SignalHandlerGuardCondition(self.context)
        self._shutdown_exc = rclpy.executors.ExternalShutdownException
        self._refresh()
        if PROFILE is not None:
            name_process(node.get_fully_qualified_name())

    def _refresh(self) -> None:
        """Read the node's entities (again: it may have created some since)."""
        n = self.node
        self._subs = list(n.subscriptions)
        self._timers = list(n.timers)
        self._services = list(n.services)
        self._clients = list(n.clients)
        self._guards = list(n.guards) + [self._sigint]
        self._by_ptr = {sub.handle.pointer: sub for sub in self._subs}
        self._timer_by_ptr = {tmr.handle.pointer: tmr for tmr in self._timers}
        self._message_only = {sub.handle.pointer: getattr(sub, "_callback_type", None) is None
                              or sub._callback_type.name == "MessageOnly" for sub in self._subs}
        self._ws = self._rclpy.WaitSet(len(self._subs), len(self._guards), len(self._timers), len(self._clients),
                                       len(self._services), 0, self.context.handle)
        self._since_refresh = 0
        self._counted = self._counts()

    def _counts(self) -> tuple[int, ...]:
        n = self.node
        return (sum(1 for _ in n.subscriptions), sum(1 for _ in n.timers), sum(1 for _ in n.services),
                sum(1 for _ in n.clients), sum(1 for _ in n.guards))

    def _refresh_if_changed(self) -> None:
        """Re-read the node's entities if it created or destroyed some (e.g. a recorder subscribing)."""
        if self._counts() != self._counted:
            self._refresh()
        self._since_refresh = 0

    def _filled_wait_set(self):
        """The long-lived wait set, holding every entity of the node."""
        ws = self._ws
        ws.clear_entities()
        for sub in self._subs:
            ws.add_subscription(sub.handle)
        for tmr in self._timers:
            ws.add_timer(tmr.handle)
        for srv in self._services:
            ws.add_service(srv.handle)
        for cli in self._clients:
            ws.add_client(cli.handle)
        for guard in self._guards:
            ws.add_guard_condition(guard.handle)
        return ws

    def _take_all(self, ws, prof) -> None:
        """Every waiting message of the ready subscriptions, to their callbacks in publication order."""
        batch = []
        for ptr in ws.get_ready_entities("subscription"):
            sub = self._by_ptr.get(ptr)
            if sub is None:
                continue
            while True:
                if prof is not None:
                    ta, ca = now(), cpu()
                info = sub.handle.take_message(sub.msg_type, sub.raw)
                if prof is not None:
                    prof.add(f"take {sub.topic_name}", now() - ta, cpu() - ca)
                if info is None:
                    break
                batch.append((info[1].get("source_timestamp", 0), len(batch), sub, ptr, info))
        batch.sort(key=lambda b: b[:2])
        for _ts, _i, sub, ptr, info in batch:
            self._deliver(sub, ptr, info, prof)

    def _take_each(self, ws, prof) -> None:
        """One message of each ready subscription, to its callback."""
        for ptr in ws.get_ready_entities("subscription"):
            sub = self._by_ptr.get(ptr)
            if sub is None:
                continue
            if prof is not None:
                ta, ca = now(), cpu()
            info = sub.handle.take_message(sub.msg_type, sub.raw)
            if prof is not None:
                prof.add(f"take {sub.topic_name}", now() - ta, cpu() - ca)
            if info is not None:
                self._deliver(sub, ptr, info, prof)

    def _deliver(self, sub, ptr, info, prof) -> None:
        """A taken message (with its info) to its subscription's callback."""
        if prof is not None:
            tb, cb = now(), cpu()
        if self._message_only[ptr]:
            sub.callback(info[0])
        else:
            sub.callback(*info)
        if prof is not None:
            prof.add(f"callback {sub.topic_name}", now() - tb, cpu() - cb)

    def spin_once(self, timeout_sec: float) -> None:
        """Wait up to ``timeout_sec`` [s] for work and do all of it that is ready. Under ``HIC_PROFILE`` the time
        of each part goes to the process's profile: ``executor`` (the wait set's rebuild and the bookkeeping),
        ``wait``, ``take <topic>``, ``callback <topic>``, ``timer <callback>``, ``services`` (the fallback)."""
        prof = PROFILE
        if prof is not None:
            t0, c0 = now(), cpu()
        self._since_refresh += 1
        if self._since_refresh > REFRESH_EVERY:  # entities made in a message callback
            self._refresh_if_changed()
        ws = self._filled_wait_set()
        if prof is not None:
            t1, c1 = now(), cpu()
        ws.wait(int(timeout_sec * 1e9) if timeout_sec >= 0 else -1)
        if prof is not None:
            t2, c2 = now(), cpu()
            prof.add("wait", t2 - t1, c2 - c1)
        if not self.context.ok():
            raise self._shutdown_exc()
        if self.take_all:
            self._take_all(ws, prof)
        else:
            self._take_each(ws, prof)
        ran_timer = False
        for ptr in ws.get_ready_entities("timer"):
            tmr = self._timer_by_ptr.get(ptr)
            if tmr is not None and tmr.handle.is_timer_ready():  # (a cancelled timer shows ready)
                if prof is not None:
                    ta, ca = now(), cpu()
                tmr.handle.call_timer()
                tmr.callback()
                if prof is not None:
                    prof.add(f"timer {getattr(tmr.callback, '__qualname__', 'timer')}", now() - ta, cpu() - ca)
                ran_timer = True
        if prof is not None:
            t3, c3 = now(), cpu()
        if ran_timer:
            self._refresh_if_changed()
        if (ws.get_ready_entities("service") or ws.get_ready_entities("client")
                or ws.get_ready_entities("guard_condition")):
            self.fallback.spin_once(timeout_sec=0.0)
            self._refresh_if_changed()
            if prof is not None:
                prof.add("services", now() - t3, cpu() - c3)
        if prof is not None:
            prof.add("executor", t1 - t0, c1 - c0)
