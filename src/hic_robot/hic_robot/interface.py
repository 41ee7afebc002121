"""The robot behind the loop, as one small protocol: start, read the state, write the torque, stop.

A hardware interface is one class with these four methods (libfranka's is :mod:`hic_robot.franka`); the loop
(:mod:`hic_robot.loop`) calls ``read`` and ``write`` once per cycle and never anything else inside the cycle.
:class:`PinocchioInterface` is the simulator of :mod:`hic_sim` stepped inside the loop: ``write`` integrates
[t_k, t_k+1) with the torque and the wrench held (the same zero-order hold, integrator and sensors as the
simulator node in lockstep, so a run equals the offline loop and the DDS lockstep run cycle for cycle).
:class:`MujocoInterface` is the same with the simulator's MuJoCo engine: the arm touches the scene, and the
hand's sensor reads the contact wrench on top of the disturbance's, as the simulator node's F/T topic does.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from hic_common.model import RobotModel
from hic_sim.dynamics import SimState, step
from hic_sim.offline import point_inputs

__all__ = ["RobotState", "RobotInterface", "PinocchioInterface", "MujocoInterface", "InterfaceError"]


class InterfaceError(RuntimeError):
    """The robot stopped or refused (its own reason in the text): the loop stops with zero torque."""


@dataclass
class RobotState:
    """One cycle's reading: t [s] on the robot's clock, θ [rad], θ̇ [rad/s], the measured end-effector wrench
    [f; n] [N, N·m] (world frame), and the impedance points' inputs (``point_wrenches`` or ``tau_ext``)."""

    t: float
    q: np.ndarray
    v: np.ndarray
    wrench: np.ndarray
    inputs: dict = field(default_factory=dict)
    applied: np.ndarray | None = None  # the wrench that acts on the arm (a simulator's disturbance), if known
    contacts: list | None = None  # a simulator's contact points this cycle (hic_sim.mujoco_engine.Contact), if looked


class RobotInterface(Protocol):
    """What the loop needs of a robot. ``dt`` [s] is its period; ``read`` blocks until the next state when the
    robot paces the loop (a real arm), else returns at once; ``write`` sends the torque [N·m] for that state."""

    dt: float

    def start(self) -> RobotState: ...

    def read(self) -> RobotState: ...

    def write(self, tau: np.ndarray) -> None: ...

    def stop(self) -> None: ...


class PinocchioInterface:
    """hic_sim's plant stepped inside the loop. ``wrench(t)`` [N, N·m] acts at the end-effector (world frame;
    the disturbance in-process) and ``frame_wrench`` names another frame it acts at instead ('' = the
    end-effector); the controller reads it as an ideal F/T sensor, and the impedance points' inputs as the
    simulator node's sensors give them (``point_frames``, ``point_source``). The state stops being stepped past
    ``duration`` [s] (0 = never): :attr:`finished`."""

    def __init__(self, plant: RobotModel, q0: np.ndarray, dt: float, wrench: Callable[[float], np.ndarray],
                 integrator: str = "rk4", substeps: int = 1, duration: float = 0.0, frame_wrench: str = "",
                 point_frames: list[str] | None = None, point_source: str = "wrench",
                 max_joint_velocity: float = math.inf) -> None:
        self.plant = plant
        self.dt = float(dt)
        self.wrench = wrench
        self.integrator, self.substeps = integrator, int(substeps)
        self.steps = 0 if duration <= 0.0 else int(round(duration / dt))
        self.point_frames = list(point_frames or [])
        self.point_source = point_source
        self.max_joint_velocity = max_joint_velocity
        self._fid = plant.model.getFrameId(frame_wrench) if frame_wrench else None
        self._q0 = np.asarray(q0, dtype=float)
        self.state = SimState(0.0, self._q0.copy(), np.zeros_like(self._q0))
        self.k = 0
        self._w = np.zeros(6)
        self.finished = False
        self.stop_reason = ""

    def start(self) -> RobotState:
        self.state = SimState(0.0, self._q0.copy(), np.zeros_like(self._q0))
        self.k = 0
        return self.read()

    def read(self) -> RobotState:
        """The state at t_k = k·dt, the wrench F(t_k) and what the sensors read of it."""
        s = self.state
        t = self.k * self.dt
        w = np.asarray(self.wrench(t), dtype=float)
        self._w = w
        at = [] if self._fid is None else [(self._fid, w)]
        hand = w if self._fid is None else np.zeros(6)
        return self._sensed(t, s, hand, at, w)

    def _sensed(self, t: float, s: SimState, hand: np.ndarray, at: list, applied: np.ndarray) -> RobotState:
        """What the sensors read at state ``s``: the hand's wrench, the impedance points' inputs."""
        inputs = {}
        if self.point_frames or at:
            inputs = point_inputs(self.plant, s.q, hand, at, self.point_frames, self.point_source)
        return RobotState(t, s.q, s.v, hand, inputs, applied)

    def _step(self, tau: np.ndarray, hand: np.ndarray | None, at: list) -> SimState:
        """The plant's state one dt on from :attr:`state` with τ and the wrenches held."""
        return step(self.plant, self.state, tau, hand, self.dt, method=self.integrator, substeps=self.substeps,
                    wrenches=at)

    def write(self, tau: np.ndarray) -> None:
        """Integrate [t_k, t_k+1) with τ and F(t_k) held; past ``duration`` (or a non-finite or runaway state)
        the plant stops: :attr:`finished`, :attr:`stop_reason`."""
        if self.finished:
            return
        if self.steps and self.k >= self.steps:
            self.finished = True
            self.stop_reason = "duration reached"
            return
        hand = self._w if self._fid is None else None
        at = [] if self._fid is None else [(self._fid, self._w)]
        nxt = self._step(np.asarray(tau, dtype=float), hand, at)
        if not math.isfinite(float(nxt.q.sum() + nxt.v.sum())):
            self.finished, self.stop_reason = True, "simulation state became non-finite"
            return
        vmax = float(np.abs(nxt.v).max()) if nxt.v.size else 0.0
        if vmax > self.max_joint_velocity:
            self.finished = True
            self.stop_reason = f"runaway: joint speed {vmax:.3g} rad/s above {self.max_joint_velocity:g}"
        self.state = nxt
        self.k += 1

    def stop(self) -> None:
        self.finished = True
        self.stop_reason = self.stop_reason or "stopped"


class MujocoInterface(PinocchioInterface):
    """The simulator's MuJoCo engine stepped inside the loop (``mujoco``: a :class:`hic_sim.mujoco_engine.
    MujocoPlant` with its scene; ``plant``: the Pinocchio model of the same description, for the frames and the
    impedance points' Jacobians). As the simulator node: ``write`` steps [t_k, t_k+1) ``substeps`` times with τ
    and F(t_k) held; ``read`` gives the hand's wrench as its F/T sensor reads it — the scene's contact wrench on
    the bodies it carries (at state k, under the τ last applied and F(t_k)) plus the disturbance acting there —
    and the points' inputs with the contact at each point's frame (``wrench``) or MuJoCo's constraint torques
    (``joint_torques``) added; every ``contacts_every`` cycles (0: never) the contact points too, as the simulator
    node's ``contacts``."""

    def __init__(self, mujoco, plant: RobotModel, q0: np.ndarray, dt: float, wrench: Callable[[float], np.ndarray],
                 substeps: int = 1, duration: float = 0.0, frame_wrench: str = "",
                 point_frames: list[str] | None = None, point_source: str = "wrench",
                 max_joint_velocity: float = math.inf, contacts_every: int = 0) -> None:
        super().__init__(plant, q0, dt, wrench, "rk4", substeps, duration, frame_wrench, point_frames, point_source,
                         max_joint_velocity)
        self.mujoco = mujoco
        self.contacts_every = int(contacts_every)  # cycles between two listings of the contact points (0: never)
        self._tau = np.zeros(plant.nv)  # the torque last applied (the contact answers it, as the node's)
        self._point_ids = [plant.model.getFrameId(f) for f in self.point_frames]

    def start(self) -> RobotState:
        self._tau = np.zeros(self.plant.nv)
        return super().start()

    def _sensed(self, t: float, s: SimState, hand: np.ndarray, at: list, applied: np.ndarray) -> RobotState:
        mj, tau, ee = self.mujoco, self._tau, self.plant.frame_id
        acting = [(ee, hand), *at] if np.any(hand) else list(at)
        hand = hand + mj.contact_wrench(s, tau, ee, acting)
        inputs = {}
        if self.point_frames or at:
            if self.point_source == "wrench":
                touched = [(fid, mj.contact_wrench(s, tau, fid, acting)) for fid in self._point_ids if fid != ee]
                inputs = point_inputs(self.plant, s.q, hand, [*at, *touched], self.point_frames, "wrench")
            else:
                inputs = point_inputs(self.plant, s.q, hand - mj.contact_wrench(s, tau, ee, acting), at,
                                      self.point_frames, self.point_source)
                inputs["tau_ext"] = inputs["tau_ext"] + mj.contact_joint_torques(s, tau, acting)
        every = self.contacts_every
        contacts = mj.contacts(s, tau, acting) if every > 0 and self.k % every == 0 else None
        return RobotState(t, s.q, s.v, hand, inputs, applied, contacts)

    def _step(self, tau: np.ndarray, hand: np.ndarray | None, at: list) -> SimState:
        self._tau = tau.copy()
        nxt, h = self.state, self.dt / self.substeps
        for _ in range(self.substeps):
            nxt = self.mujoco.step(nxt, tau, hand, h, at)
        return SimState(self.state.t + self.dt, nxt.q, nxt.v)
