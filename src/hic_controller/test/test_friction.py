"""friction_compensation: the command gains f_c tanh(θ̇/v_s) + f_v θ̇ per joint, the model's joint friction, and
nothing at rest; within the effort limits; off by default."""

from __future__ import annotations

import numpy as np
import pytest

from hic_common.model import build_robot
from hic_common.robot_source import ROBOT_PARAMS, ROBOT_SCHEMA, description_of
from hic_controller.cycle import ControlCycle
from hic_controller.friction import FrictionCompensation
from hic_controller.parameters import SCHEMA, build_controller, default_gains, sizes_of

FR3 = {"robot_description_file": "package://franky_sim/assets/fr3.urdf",
       "joints": [f"fr3_joint{i}" for i in range(1, 8)], "ee_frame": "fr3_hand_tcp", "task": "pose",
       "joint_dynamics_file": "package://franky_sim/assets/fr3.xml", "gravity_by_robot": True,
       "max_effort_rate": [], "effort_limits": [87.0] * 4 + [12.0] * 3}
Q = np.array([0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785])


def fr3(**params):
    names = {p.name for p in ROBOT_PARAMS}
    values = {k: v for k, v in {**FR3, **params}.items() if k in names}
    return build_robot(description_of(ROBOT_SCHEMA.validate(values, {}, {})))


def command(v: np.ndarray, **params) -> np.ndarray:
    robot = fr3(**params)  # the robot as the node builds it: from the same parameters
    values = {**FR3, **params}
    ctrl = build_controller(robot, SCHEMA.validate(values, sizes_of(robot), default_gains(robot.name, 6, 7)))
    out = ControlCycle(ctrl).step(0.0, Q, v, np.zeros(6))
    return out.tau


def test_the_torque_is_coulomb_through_tanh_plus_viscous():
    fc = FrictionCompensation(np.array([1.0, 2.0]), np.array([0.5, 0.0]), 0.01)
    np.testing.assert_allclose(fc.torque(np.array([0.01, -0.03])), [np.tanh(1.0) + 0.005, -2.0 * np.tanh(3.0)])
    np.testing.assert_array_equal(fc.torque(np.zeros(2)), [0.0, 0.0])  # at rest: nothing
    with pytest.raises(ValueError, match="v_s must be > 0"):
        FrictionCompensation(np.ones(2), np.ones(2), 0.0)


def test_the_command_gains_the_models_friction_at_the_measured_velocity_and_nothing_at_rest():
    v = np.array([0.05, -0.02, 0.0, 0.01, -0.1, 0.003, 0.2])
    robot = fr3()
    expected = robot.friction_coulomb * np.tanh(v / 0.01) + robot.friction_viscous * v
    assert np.abs(expected).max() > 1.0  # the FR3's shoulder friction: a comparison that means something
    np.testing.assert_allclose(command(v, friction_compensation=True) - command(v), expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(command(v, friction_compensation=True, friction_velocity=0.05) - command(v),
                               robot.friction_coulomb * np.tanh(v / 0.05) + robot.friction_viscous * v, atol=1e-9)
    np.testing.assert_allclose(command(np.zeros(7), friction_compensation=True), command(np.zeros(7)), atol=1e-12)


def test_the_sum_stays_within_the_effort_limits():
    v = np.full(7, 1.0)
    limits = np.array([87.0] * 4 + [12.0] * 3)
    tau = command(v, friction_compensation=True, joint_friction_coulomb=[200.0] * 7)
    total = tau + fr3().gravity_torque(Q)  # the robot adds g(θ): the limits bound what the joints get
    np.testing.assert_allclose(np.abs(total), limits)  # each joint at its limit, none beyond


def test_with_the_tank_on_the_compensation_is_added_after_it():
    """passivity tank and friction compensation together (the tank's account is the law's torque; the friction
    term comes after it): the command differs by exactly τ_f while the tank pays the law in full."""
    v = np.array([0.05, -0.02, 0.0, 0.01, -0.1, 0.003, 0.2])
    robot = fr3()
    expected = robot.friction_coulomb * np.tanh(v / 0.01) + robot.friction_viscous * v
    tank = {"passivity": "tank", "tank_initial_energy": 10.0}
    np.testing.assert_allclose(command(v, friction_compensation=True, **tank) - command(v, **tank), expected,
                               rtol=0, atol=1e-9)
