"""gravity_by_robot: a robot that adds g(θ) to every command itself (a Franka) gets the law's torque minus g(θ);
zero efforts then leave the robot holding the arm, and the rate limit starts from zero."""

from __future__ import annotations

import numpy as np

from hic_common.model import load_robot
from hic_controller.cycle import ControlCycle
from hic_controller.parameters import build_controller

PANDA = {"robot": "panda", "task": "pose", "compensation": "full", "max_effort_rate": [1000.0]}
Q = np.array([0.1, -0.7, 0.05, -2.3, 0.02, 1.6, 0.8])


def _command(gravity_by_robot: bool, cycles: int = 3, **cycle_args) -> tuple[np.ndarray, object]:
    ctrl = build_controller(load_robot("panda"), {**PANDA, "gravity_by_robot": gravity_by_robot})
    cycle = ControlCycle(ctrl)
    v = np.zeros(7)
    for k in range(cycles):
        out = cycle.step(k * 1e-3, Q, v, np.array([5.0, -3.0, 8.0, 0.0, 0.0, 0.0]), **cycle_args)
    return out.tau, ctrl


def test_the_command_is_the_laws_torque_without_the_gravity_the_robot_adds():
    total, ctrl = _command(False, cycles=50)  # the rate limit has long let the full torque through
    cmd, _ = _command(True, cycles=50)
    g = ctrl.robot.gravity_torque(Q)
    assert np.abs(g).max() > 10.0  # the Panda's shoulder holds tens of N·m: the comparison means something
    np.testing.assert_allclose(cmd, total - g, rtol=0, atol=1e-9)


def test_the_first_command_ramps_from_zero_not_from_the_gravity_torque():
    cmd, ctrl = _command(True, cycles=1)  # the rate limit's first step: 1000 N·m/s · 1 ms
    assert np.abs(cmd).max() <= 1.0 + 1e-12
    total, _ = _command(False, cycles=1)  # without it the first command starts from g(θ): far from zero
    assert np.abs(total).max() > 10.0


def test_stale_zero_sends_zero_so_the_robot_keeps_holding_the_arm():
    cmd, _ = _command(True, cycles=1, stale=True)
    np.testing.assert_array_equal(cmd, np.zeros(7))
