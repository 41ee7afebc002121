"""The ``franka`` interface of the loop: a Franka (FR3, Panda) through libfranka, torque control.

libfranka (Franka Robotics' client, here through its Python bindings ``pylibfranka``) exchanges one state and
one command with the robot every millisecond over UDP::

    read : state, duration = control.readOnce()     blocks until the robot's next state;
                                                    duration = the robot's time since the last read [s]:
                                                    1 ms on time, k ms = k − 1 cycles missed
    write: control.writeOnce(Torques(τ))            τ [N·m] on top of the gravity torque the robot adds itself

so the robot paces the loop (``pacing: robot``) and the controller must not add gravity a second time
(``gravity_by_robot: true``). The measured end-effector wrench is the robot's estimate:
hic's wrench (acting on the arm, base frame) = −``O_F_ext_hat_K`` (libfranka reports the wrench the robot
exerts on its surroundings, at its stiffness frame K: libfranka issue #26). A robot error or reflex raises in
libfranka; here it becomes :class:`~hic_robot.interface.InterfaceError` carrying libfranka's own text, and
the loop stops (the robot has stopped already). Error recovery runs only when asked (``error_recovery``).

``robot_ip: sim`` starts the simulated FR3 (:mod:`hic_sim.franka_sim_node`, franky-sim) in a process of its
own on a free loopback address and connects to it exactly as to an arm.

libfranka puts whichever thread constructs a ``Robot`` or starts its control on SCHED_FIFO 99 (whatever the
``RealtimeConfig``; checked with pylibfranka 0.21.3). Here ``connect`` runs in the loop process's main thread
and ``start`` in the loop's: both calls keep the calling thread's own scheduling (:func:`kept_scheduling`).
(When the loop shared a process with the ROS executor, an executor at FIFO 99 starved DDS's own threads and
stalled the loop ~0.3 s under load.) The loop's priority is the node's ``realtime_priority``, one setting.
"""

from __future__ import annotations

import math
import os
import pathlib
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from hic_common.errors import HicError

from .interface import InterfaceError, RobotState

__all__ = ["ARM_MISSED_LIMIT", "FrankaInterface", "RobotUnavailable", "CollisionThresholds", "SimulatedRobot",
           "collision_of", "free_loopback", "FRANKA_PORT", "PERIOD"]

PERIOD = 0.001  # [s] libfranka's control period
FRANKA_PORT = 1337  # libfranka's TCP port on the robot
SIM_START_TIMEOUT = 60.0  # [s] the simulated robot's start (MuJoCo's compile, the first import)
JOINTS = 7
LATE_KEPT = 10  # late reads kept for the end-of-run summary


class RobotUnavailable(HicError):
    """No robot to control at the address (nothing listening, FCI refused, the simulator did not start)."""


@dataclass(frozen=True)
class CollisionThresholds:
    """libfranka's collision behaviour: above these the robot stops with a reflex. ``torque`` per joint [N·m],
    ``force`` [fx, fy, fz, nx, ny, nz] [N, N·m] at the end-effector; one value for both libfranka's lower
    (contact) and upper (collision) thresholds."""

    torque: tuple[float, ...]
    force: tuple[float, ...]


@contextmanager
def kept_scheduling() -> Iterator[None]:
    """The calling thread's scheduling policy and priority as they were before the block (libfranka's Robot and
    its control start raise the calling thread to SCHED_FIFO 99: see the module)."""
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        yield
    finally:
        if (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) != (policy, param.sched_priority):
            try:
                os.sched_setscheduler(0, policy, param)
            except OSError:  # lowering one's own priority is always allowed; nothing else to do
                pass


def free_loopback(start: int = 2) -> str:
    """A loopback address 127.0.0.N whose libfranka port is free (where a simulated robot can answer)."""
    first = start + os.getpid() % 200  # different processes try different addresses first
    for i in range(250):
        n = 2 + (first + i - 2) % 250
        address = f"127.0.0.{n}"
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            try:
                s.bind((address, FRANKA_PORT))
            except OSError:
                continue
        return address
    raise RobotUnavailable("no free loopback address 127.0.0.2-251 for the simulated robot (port 1337 taken on "
                           "every one)")


ARM_MISSED_LIMIT = 20
"""Periods in a row without a command after which a Franka stops with communication_constraints_violation
(Franka's FCI documentation: 20 missed in a row); the simulated robot does not check it, hic does for it."""


class SimulatedRobot:
    """The simulated FR3 (``hic_franka_sim``) in a process of its own: started, waited for, stopped."""

    def __init__(self, address: str, initial_q: Sequence[float], apply_offset: Sequence[float],
                 namespace: str, log: pathlib.Path, joint_friction: bool = True, wrench_publishers: int = 0) -> None:
        self.address = address
        self.log = log
        log.parent.mkdir(parents=True, exist_ok=True)
        values = lambda xs: "[" + ",".join(repr(float(x)) for x in xs) + "]"  # noqa: E731
        cmd = [sys.executable, "-m", "hic_sim.franka_sim_node", "--ros-args", "-r", f"__ns:={namespace or '/'}",
               "-p", f"address:={address}", "-p", f"initial_positions:={values(initial_q)}",
               "-p", f"apply_offset:={values(apply_offset)}",
               "-p", f"joint_friction:={'true' if joint_friction else 'false'}",
               "-p", f"start_wrench_publishers:={int(wrench_publishers)}"]
        self.proc = subprocess.Popen(cmd, stdout=log.open("w"), stderr=subprocess.STDOUT)

    def wait_ready(self, timeout: float = SIM_START_TIMEOUT) -> None:
        from hic_sim.franka_sim_node import READY

        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if READY in self.log.read_text(errors="replace"):
                return
            if self.proc.poll() is not None:
                raise RobotUnavailable(f"the simulated robot exited ({self.proc.returncode}) before it was ready: "
                                       f"{self._tail()}")
            time.sleep(0.05)
        self.stop()
        raise RobotUnavailable(f"the simulated robot was not ready within {timeout:g} s (its log: {self.log})")

    def _tail(self) -> str:
        lines = self.log.read_text(errors="replace").strip().splitlines()
        return " | ".join(lines[-3:]) if lines else f"no output (log {self.log})"

    @property
    def pid(self) -> int:
        return self.proc.pid

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


class FrankaInterface:
    """A Franka through pylibfranka, torque control (see the module). :meth:`connect` before the loop (a missing
    robot is :class:`RobotUnavailable`); the loop then calls start, read, write, stop. ``wrench(t)`` replaces
    the robot's own estimate (None: −O_F_ext_hat_K). ``duration`` [s] of the robot's time ends the run
    (0 = never): :attr:`finished`. Counts what the robot's clock says: :attr:`elapsed` periods, :attr:`missed`.
    ``max_missed`` > 0: a read that finds more periods than that in a row without a command raises
    :class:`InterfaceError` naming ``communication_constraints_violation``, as a real arm stops then (for the
    simulated robot, which does not check it: :data:`ARM_MISSED_LIMIT`); 0 leaves it to the robot."""

    dt = PERIOD

    def __init__(self, address: str, realtime: bool = False, collision: CollisionThresholds | None = None,
                 error_recovery: bool = False, wrench: Callable[[float], np.ndarray] | None = None,
                 duration: float = 0.0, max_missed: int = 0) -> None:
        self.address = address
        self.max_missed = max_missed
        self.realtime = realtime
        self.collision = collision
        self.error_recovery = error_recovery
        self.wrench = wrench
        self.steps = 0 if duration <= 0.0 else int(round(duration / PERIOD))
        self.robot = None
        self._control = None
        self._t0: float | None = None
        self.elapsed = 0  # robot periods since the first state
        self.missed = 0  # periods the robot's clock passed with no command of ours (duration > 1 ms)
        self.worst_gap = 0.0  # [s] the longest duration between two reads
        # the first LATE_KEPT late reads: (robot t [s], robot gap [s], wall time the read waited [s],
        # wall time from the previous write to this read's call [s]) - where a burst of missed periods came from
        self.late: list[tuple[float, float, float, float]] = []
        self._wrote_at = 0.0
        self.finished = False
        self.stop_reason = ""
        self.recovered = ""  # what error_recovery cleared at start, if anything
        self.last_state = None  # libfranka's RobotState of the last read

    # ------------------------------------------------------------------ before the loop
    def connect(self) -> None:
        """Connect (libfranka's TCP handshake), refuse a robot in an error state unless ``error_recovery``,
        set the collision behaviour. RobotUnavailable names the address and libfranka's reason."""
        import pylibfranka as plf

        cfg = plf.RealtimeConfig.kEnforce if self.realtime else plf.RealtimeConfig.kIgnore
        try:
            with kept_scheduling():
                self.robot = plf.Robot(self.address, cfg)
        except Exception as exc:  # noqa: BLE001 - libfranka's Network/Realtime/Incompatible exceptions alike
            raise RobotUnavailable(f"no robot at {self.address}: {exc}") from None
        try:
            state = self.robot.read_once()
            if state.robot_mode == plf.RobotMode.Reflex or bool(state.current_errors):
                errors = str(state.current_errors)
                if not self.error_recovery:
                    raise RobotUnavailable(f"the robot at {self.address} is in {state.robot_mode.name} with errors "
                                           f"{errors}: clear them (Desk, or error_recovery:=true to let libfranka's "
                                           "automatic error recovery do it at start)")
                self.robot.automatic_error_recovery()
                self.recovered = errors
            if self.collision is not None:
                c = self.collision
                self.robot.set_collision_behavior(list(c.torque), list(c.torque), list(c.force), list(c.force))
        except RobotUnavailable:
            raise
        except Exception as exc:  # noqa: BLE001 - a command the robot refused: its own words
            raise RobotUnavailable(f"the robot at {self.address} refused the set-up: {exc}") from None

    # ------------------------------------------------------------------ the loop's
    def start(self) -> RobotState:
        if self.robot is None:
            self.connect()
        try:
            with kept_scheduling():
                self._control = self.robot.start_torque_control()
        except Exception as exc:  # noqa: BLE001
            raise InterfaceError(f"torque control refused: {exc}") from None
        return self.read()

    def read(self) -> RobotState:
        """Blocks until the robot's next state (libfranka's readOnce): t [s] on the robot's clock from the first."""
        called = time.perf_counter()
        try:
            s, duration = self._control.readOnce()
        except Exception as exc:  # noqa: BLE001 - a reflex, a lost connection: libfranka's words
            raise InterfaceError(str(exc)) from None
        returned = time.perf_counter()
        self.last_state = s
        t_robot = s.time.to_sec()
        if self._t0 is None:
            self._t0 = t_robot
        else:
            gap = duration.to_sec()
            periods = int(round(gap / PERIOD))
            self.elapsed += max(periods, 1)
            if periods > 1:
                self.missed += periods - 1
                if len(self.late) < LATE_KEPT:
                    self.late.append((t_robot - self._t0, gap, returned - called, called - self._wrote_at))
            self.worst_gap = max(self.worst_gap, gap)
            if self.max_missed and periods - 1 > self.max_missed:
                raise InterfaceError(
                    f"communication_constraints_violation, as a real arm would stop: {periods - 1} periods of 1 ms "
                    f"in a row without a command at t = {t_robot - self._t0:.3f} s (a Franka stops after "
                    f"{ARM_MISSED_LIMIT}; the simulated robot does not check, hic does)")
        t = t_robot - self._t0
        if self.wrench is not None:
            w = np.asarray(self.wrench(t), dtype=float)
        else:
            w = -np.asarray(s.O_F_ext_hat_K, dtype=float)
        return RobotState(t, np.asarray(s.q, dtype=float), np.asarray(s.dq, dtype=float), w, {}, None)

    def write(self, tau: np.ndarray) -> None:
        """τ [N·m] for the state just read (the robot adds gravity); past ``duration`` the last command is a
        zero torque with libfranka's motion_finished (the robot leaves torque control holding itself)."""
        import pylibfranka as plf

        if self.finished:
            return
        cmd = plf.Torques([float(x) for x in tau])
        done = self.steps and self.elapsed >= self.steps
        if done:
            cmd = plf.Torques([0.0] * JOINTS)
            cmd.motion_finished = True
        try:
            self._control.writeOnce(cmd)
        except Exception as exc:  # noqa: BLE001
            raise InterfaceError(str(exc)) from None
        self._wrote_at = time.perf_counter()
        if done:
            self.finished, self.stop_reason = True, "duration reached"

    def stop(self) -> None:
        self.finished = True
        self.stop_reason = self.stop_reason or "stopped"
        if self.robot is not None and self._control is not None:
            try:
                self.robot.stop()
            except Exception:  # noqa: BLE001 - already stopped by an error: nothing more to stop
                pass
            self._control = None

    @property
    def answered(self) -> float:
        """The share of the robot's periods that got a command in time (1.0 before the second read)."""
        return 1.0 - self.missed / self.elapsed if self.elapsed else 1.0


def collision_of(torque: Sequence[float], force: Sequence[float]) -> CollisionThresholds | None:
    """The thresholds the parameters give (both empty: the robot's own; one of them: ValueError)."""
    if not torque and not force:
        return None
    if len(torque) != JOINTS or len(force) != 6:
        raise ValueError("collision thresholds: give both, collision_torque_thresholds (7 values [N·m]) and "
                         "collision_force_thresholds (6 values [N, N·m]), or neither")
    if any(not math.isfinite(x) or x <= 0.0 for x in (*torque, *force)):
        raise ValueError("collision thresholds must be > 0")
    return CollisionThresholds(tuple(torque), tuple(force))
