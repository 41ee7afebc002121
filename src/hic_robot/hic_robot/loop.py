"""The loop: every cycle reads the robot, runs the controller's cycle, writes the torque (in a process of its
own: :mod:`hic_robot.loop_process`).

::

    every dt:  commands from the ROS side (parameter changes, targets) applied, in order
               state = robot.read()
               out   = ControlCycle.run(state)          (every protection, the guard, impedance points)
               robot.write(out.tau)                      ── read → write is the cycle's latency ──
               ControlCycle.finish()                     (the guard's probe, statistics)
               a record of the cycle to the outputs     (a deque: sent to the ROS side in the quiet window)

Nothing in a cycle waits for ROS: commands come in through a deque and records go out through another (both
thread-safe under the GIL without a lock). The loop runs in its own thread; Python's switch interval is set to
``SWITCH_INTERVAL`` so that another thread holding the GIL (the loop's process's command thread) gives it back
within that long (the default 5 ms would cost five cycles). Pacing: ``realtime`` sleeps to
each deadline t0 + k·dt (a cycle that starts more than one period late is a miss and the schedule restarts
from then), ``fast`` runs the cycles back to back (a simulator's as-fast-as-it-goes run), ``robot`` lets the
interface's ``read`` block until its next state (a real arm paces the loop; the quiet window is then the wait
for that state, until shortly before it is due: one period after the last, the period measured on the wall
clock, as a simulated robot may run slower than its own clock says).
"""

from __future__ import annotations

import collections
import gc
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hic_controller.cycle import ControlCycle, CycleOutcome

from .interface import InterfaceError, RobotInterface, RobotState

__all__ = ["RobotLoop", "CycleRecord", "LoopStats", "WorkCost", "PACINGS", "SWITCH_INTERVAL"]

PACINGS = ("realtime", "fast", "robot")
SWITCH_INTERVAL = 1e-4  # [s] the GIL changes hands at least this often while another thread wants it
SLEEP_MARGIN = 2e-4  # [s] realtime: sleep until this long before a deadline, then spin to it
QUIET_GUARD = 3e-4  # [s] the quiet window ends this long before the loop wakes (a helper's last piece of work)
IDLE_GUARD = 1e-4  # [s] realtime: the owner's idle work ends this long before the deadline
ROBOT_GUARD = 1.5e-4  # [s] the same before a robot's next state is due (the helpers write one message at a time)
PERIOD_SMOOTHING = 0.01  # the weight of each new read-to-read interval in the robot's measured period


@dataclass
class CycleRecord:
    """One cycle as the ROS side and the bag see it: the state read, the outcome, the cycle's own latency."""

    k: int
    state: RobotState
    out: CycleOutcome
    latency: float  # [s] the state in hand → its torque handed to the robot (a simulator's step not included)
    extra: object = None  # what ``on_cycle`` made of it (the loop's owner: a status message)


@dataclass
class LoopStats:
    """What the loop did: ``cycles`` run, ``missed`` deadlines (realtime), the read → write latencies [s]."""

    cycles: int = 0
    missed: int = 0
    worst_late: float = 0.0  # [s] the latest a cycle started after its deadline
    wall: float = 0.0  # [s] wall time from the first state to the loop's end (its start-up not included)
    latencies: list[float] = field(default_factory=list)

    def latency_percentile(self, p: float) -> float:
        """The p-th percentile [µs] of read → write (NaN before the first cycle)."""
        return float(np.percentile(np.array(self.latencies) * 1e6, p)) if self.latencies else float("nan")


class RobotLoop:
    """The loop around a robot interface and a :class:`~hic_controller.cycle.ControlCycle` (see the module).

    ``on_cycle(record)`` runs in the loop after the torque is written (keep it short: it is the next cycle's
    time); its result is kept in the record (``extra``). ``idle(until)`` runs in the loop's thread at the start
    of each quiet window and must return by ``until`` [s, monotonic]: the owner's own work (publishing) done
    in the loop's spare time, where no thread has to wake and no GIL has to change hands. ``keep`` bounds the
    records waiting for the ROS side (the oldest dropped first, counted in :attr:`dropped`); the bag gets them
    from the ROS side too."""

    def __init__(self, robot: RobotInterface, cycle: ControlCycle, pacing: str = "realtime",
                 on_cycle: Callable[[CycleRecord], object] | None = None, keep: int = 100_000,
                 stale: Callable[[float], bool] | None = None, priority: int = 0,
                 idle: Callable[[float], None] | None = None) -> None:
        if pacing not in PACINGS:
            raise ValueError(f"pacing '{pacing}' is not one of {list(PACINGS)}")
        self.robot, self.cycle, self.pacing = robot, cycle, pacing
        self.on_cycle = on_cycle
        self.idle = idle  # idle(until): the owner's work in the loop's own quiet window, done by `until` [monotonic]
        self.stale = stale  # stale(t): whether an input the robot does not give (a topic's) is stale at t
        self.priority = priority  # SCHED_FIFO of the loop's thread (0: normal scheduling)
        self.priority_note = ""  # why it was refused, if it was
        self.commands: collections.deque[Callable[[], None]] = collections.deque()
        self.records: collections.deque[CycleRecord] = collections.deque(maxlen=keep)
        self.stats = LoopStats()
        self.dropped = 0
        self.quiet_until = 0.0  # [s, monotonic] realtime: the loop needs no GIL before this (helpers work then)
        self.windows = 0  # quiet windows opened so far (a helper waits for the next one: wait_window)
        self._window_cv = threading.Condition()
        self.t = 0.0  # [s] the robot's time of the newest state
        self.error = ""  # why the loop ended, if not by stop() or the robot's own end
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.done = threading.Event()

    # ------------------------------------------------------------------ the ROS side's
    def submit(self, command: Callable[[], None]) -> None:
        """Run ``command`` in the loop before its next cycle (a parameter change, a target): never mid-cycle."""
        self.commands.append(command)

    def start(self) -> None:
        sys.setswitchinterval(SWITCH_INTERVAL)
        # what exists now lives until exit: out of the collector's sight; the loop's garbage is freed by reference
        # counting, and a collection (a full one takes milliseconds, holding the GIL) runs only when the owner
        # calls collect() in a quiet window
        gc.collect()
        gc.freeze()
        gc.disable()
        self._thread = threading.Thread(target=self.run, name="hic_robot_loop", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        self.join(timeout)

    def join(self, timeout: float | None = None) -> None:
        """Wait (at most ``timeout`` [s]; None: for ever) for the loop's thread to end (not from inside it)."""
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout)

    # ------------------------------------------------------------------ the loop
    def run(self) -> None:
        """The loop itself (in the calling thread); returns when the robot ends, on stop() or on an error."""
        robot, cycle, stats = self.robot, self.cycle, self.stats
        commands, records = self.commands, self.records
        dt = robot.dt
        perf = time.perf_counter
        if self.priority > 0:
            self.priority_note = thread_fifo(self.priority)
        began = None
        try:
            state = robot.start()
            t0 = t_read = began = time.monotonic()
            period = dt  # [s] the robot's period as the wall clock sees it (a simulator may run slower)
            k, j = 0, 0  # the cycle; the schedule's index since t0 (it restarts after a miss)
            while not self._stop.is_set():
                while commands:
                    commands.popleft()()
                self.t = state.t
                begin = perf()
                out = cycle.run(state.t, state.q, state.v, state.wrench,
                                stale=self.stale is not None and self.stale(state.t), **state.inputs)
                tau = out.tau if out.tau is not None else cycle.ctrl.tau_prev
                latency = perf() - begin  # the state in hand → the torque handed to the robot
                robot.write(tau)
                cycle.finish()
                rec = CycleRecord(k, state, out, latency)
                if self.on_cycle is not None:
                    rec.extra = self.on_cycle(rec)
                if len(records) == records.maxlen:
                    self.dropped += 1
                records.append(rec)
                stats.cycles += 1
                stats.latencies.append(latency)
                if getattr(robot, "finished", False):
                    break
                k += 1
                j += 1
                if self.pacing == "realtime":
                    t0, j = self._wait(t0, j, dt)
                elif self.pacing == "robot":  # read blocks (the GIL released) until the robot's next state, due
                    self._open_window(t_read + min(period, 2.0 * dt) - ROBOT_GUARD)  # helpers stop before it
                state = robot.read()
                self.quiet_until = 0.0
                now = time.monotonic()
                if self.pacing == "robot":
                    period += PERIOD_SMOOTHING * (min(now - t_read, 2.0 * dt) - period)
                t_read = now
        except InterfaceError as exc:
            self.error = str(exc)
        except Exception as exc:  # noqa: BLE001 - the loop never dies silently: zero torque, the reason kept
            self.error = f"{type(exc).__name__}: {exc}"
            try:
                robot.write(np.zeros_like(cycle.ctrl.tau_prev))
            except Exception:  # noqa: BLE001 - the robot itself failed: nothing more to send
                pass
        finally:
            if began is not None:
                stats.wall = time.monotonic() - began
            try:
                robot.stop()
            finally:
                self.done.set()
                with self._window_cv:  # a helper waiting for a window: there will be none
                    self._window_cv.notify_all()

    def _wait(self, t0: float, k: int, dt: float) -> tuple[float, int]:
        """Sleep to the deadline t0 + k·dt; a start more than one period late is a miss and the schedule restarts
        from now (no burst of catch-up cycles)."""
        deadline = t0 + k * dt
        now = time.monotonic()
        if now - deadline > dt:
            self.stats.missed += 1
            self.stats.worst_late = max(self.stats.worst_late, now - deadline)
            return now, 0
        if deadline - now > SLEEP_MARGIN:
            # the owner's own work (idle) may run nearly to the deadline: it is this thread's, no GIL to hand over
            self._open_window(deadline - SLEEP_MARGIN - QUIET_GUARD, deadline - IDLE_GUARD)
            rest = deadline - time.monotonic() - SLEEP_MARGIN  # (after the owner's idle work)
            if rest > 0.0:
                time.sleep(rest)
            self.quiet_until = 0.0
        while time.monotonic() < deadline:
            pass
        return t0, k

    def _open_window(self, until: float, idle_until: float | None = None) -> None:
        self.quiet_until = until
        with self._window_cv:
            self.windows += 1
            self._window_cv.notify_all()
        if self.idle is not None:  # in this thread: no other thread's wake-up to wait for, no GIL to share
            self.idle(until if idle_until is None else idle_until)

    def wait_window(self, after: int, timeout: float) -> int:
        """Block (without asking for the GIL meanwhile: no polling thread makes the loop hand it over) until a
        quiet window after the ``after``-th opens, or ``timeout`` [s]; returns the windows opened so far. A loop
        running as fast as it goes has no windows: a short sleep."""
        if self.pacing == "fast":
            time.sleep(min(timeout, 1e-4))
            return self.windows
        with self._window_cv:
            self._window_cv.wait_for(lambda: self.windows > after or self.done.is_set(), timeout)
            return self.windows

    def collect(self) -> None:
        """A young-generation collection, in the loop's quiet window (a started loop keeps the collector off:
        its garbage is freed by reference counting; this catches the rare cycles of references)."""
        if self.quiet():
            gc.collect(0)

    def quiet(self, margin: float = 0.0) -> bool:
        """Whether other work (a young collection) may use the GIL now without delaying the loop: always when the
        loop runs as fast as it goes, else only inside its quiet window before the next deadline (realtime) or
        the robot's next state (robot), with ``margin`` [s] still left in it (a piece of work that long, a
        serialisation, cannot be interrupted once begun)."""
        return self.pacing == "fast" or time.monotonic() + margin < self.quiet_until


class WorkCost:
    """A helper's running estimate [s] of one piece of its work (a publish, a message written): it starts a piece
    only while the loop's quiet window has :attr:`margin` left (``loop.quiet(cost.margin)``): three times the
    mean, at most ``cap`` (a rare slow piece must not shut the helper out of every window)."""

    def __init__(self, initial: float = 5e-5, weight: float = 0.05, cap: float = 2.5e-4) -> None:
        self.mean = initial
        self.weight = weight
        self.cap = cap

    @property
    def margin(self) -> float:
        return min(3.0 * self.mean, self.cap)

    def took(self, seconds: float) -> None:
        self.mean += self.weight * (seconds - self.mean)


def thread_fifo(priority: int) -> str:
    """The calling thread (only) on SCHED_FIFO at ``priority``: '' or why it was refused (CAP_SYS_NICE)."""
    import os

    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))  # 0: this thread, on Linux
    except (PermissionError, OSError, AttributeError) as exc:
        return str(exc)
    return ""
