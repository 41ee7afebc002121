"""A stop that stops: the torque after a latched stop (a runaway, a law failure), ``safe_stop: brake``.

Zero torque (``safe_stop: zero``) leaves an arm under gravity to fall and a moving arm to coast. The brake
instead brings every joint to rest, critically damped, at the posture of the stop, and holds it there::

    τ = g(θ) + K (θ_stop − θ) − D θ̇
    D_i = M_ii(θ_stop) / T,   K_i = D_i² / (4 M_ii(θ_stop))      (per joint, critically damped)

    phase: 'braking' until every |θ̇_i| < rest_velocity [rad/s], then 'holding'

The spring is there from the stop on: a pure damper would let a sustained push (or a wrong gravity model)
drive the arm at F/D forever, never at rest. T = ``time_constant`` [s] sets how fast (the joint settles in a
few T on its own inertia; under a push it rests deflected by the push over K), M_ii the
diagonal of the joint-space inertia at the stop, g(θ) the gravity torque of the model (left out with
``gravity_by_robot``: the robot adds it). The loop sends it through the torque-rate limit like any command,
and within the effort limits. Pure: no ROS, no state but the phase, the stop's time and posture and the gains.
"""

from __future__ import annotations

import numpy as np

from hic_common.model import RobotModel

__all__ = ["SAFE_STOPS", "SafeStopBrake"]

SAFE_STOPS = ("brake", "zero")


class SafeStopBrake:
    """The brake of one controller (see the module). :meth:`start` at the stop, then :meth:`torque` each cycle;
    :attr:`phase` is ``'braking'`` then ``'holding'``; :attr:`since` [s] the stop's time."""

    def __init__(self, robot: RobotModel, time_constant: float = 0.02, rest_velocity: float = 0.01,
                 gravity_by_robot: bool = False, torque_limits: np.ndarray | None = None) -> None:
        if time_constant <= 0.0 or rest_velocity <= 0.0:
            raise ValueError("the brake's time constant and rest velocity must be > 0")
        self.robot = robot
        self.time_constant = time_constant
        self.rest_velocity = rest_velocity
        self.gravity_by_robot = gravity_by_robot
        self.torque_limits = torque_limits
        self.phase = ""
        self.since: float | None = None
        self.q_stop = np.zeros(robot.nv)  # θ at the stop [rad]: the spring's anchor
        self.D = self.K = np.zeros(robot.nv)

    def start(self, t: float, q: np.ndarray) -> None:
        """The stop at t [s], posture θ [rad]: the gains from the inertia there."""
        import pinocchio as pin

        robot = self.robot
        data = robot.model.createData()  # its own: the law's data may hold a failed cycle's partial terms
        m = np.diag(pin.crba(robot.model, data, robot.configuration(np.asarray(q, dtype=float)))).copy()
        m = np.maximum(m, 1e-6)  # [kg·m²] (a massless joint still gets a finite gain)
        self.D = m / self.time_constant
        self.K = self.D**2 / (4.0 * m)
        self.phase, self.since = "braking", t
        self.q_stop = np.array(q, dtype=float)

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """τ [N·m] for this cycle (after :meth:`start`)."""
        if self.since is None:
            self.start(t, q)
        if self.phase == "braking" and float(np.max(np.abs(v))) < self.rest_velocity:
            self.phase = "holding"
        tau = self.K * (self.q_stop - q) - self.D * v
        if not self.gravity_by_robot:
            tau = tau + self.robot.gravity_torque(q)
        if self.torque_limits is not None:
            tau = np.clip(tau, -self.torque_limits, self.torque_limits)
        return tau

