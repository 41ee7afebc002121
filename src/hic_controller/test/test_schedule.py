"""target_schedule (hic_controller.schedule): timed goals from the hand's start pose, through the target limiter —
parsed and refused by name, then the reference they move, against the limiter's analytic time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hic_common.errors import ConfigError
from hic_common.model import load_robot
from hic_controller.parameters import build_controller
from hic_controller.schedule import TargetSchedule, parse_schedule

PANDA = {"robot": "panda", "task": "pose", "compensation": "full", "max_target_velocity": [0.25, 1.0],
         "max_target_acceleration": [1.0, 4.0]}
Q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
DT = 1e-3


def test_waypoints_are_read_in_order_with_an_optional_turn():
    w = parse_schedule(["{t: 0.5, offset: [0.0, 0.0, -0.03]}", "{t: 2, offset: [0, 0.2, -0.03], rpy: [0, 0, 0.1]}"])
    assert [x.t for x in w] == [0.5, 2.0] and w[0].rpy is None
    np.testing.assert_array_equal(w[1].offset, [0.0, 0.2, -0.03])
    np.testing.assert_array_equal(w[1].rpy, [0.0, 0.0, 0.1])
    s = TargetSchedule(w)
    assert s.due(0.4) == [] and s.due(0.5) == [w[0]] and s.due(0.6) == [] and s.due(5.0) == [w[1]] and s.done


@pytest.mark.parametrize("entry, says", [
    ("{t: 1.0, offest: [0, 0, 0]}", "unknown key 'offest'"),
    ("{t: -1.0, offset: [0, 0, 0]}", "t must be a time >= 0"),
    ("{t: 1.0, offset: [0, 0]}", "offset must be a list of 3 numbers"),
    ("{t: 1.0, offset: [0, 0, .nan]}", "offset must be finite"),
    ("{t: 1.0}", "needs t [s] and offset [m]"),
    ("[1, 2]", "expected a map"),
    ("{t: 1.0, offset: [0, 0, 0], rpy: [0, x, 0]}", "rpy must hold numbers"),
])
def test_a_waypoint_that_makes_no_sense_is_refused_naming_it(entry, says):
    with pytest.raises(ValueError) as err:
        parse_schedule([entry])
    assert says in str(err.value) and entry in str(err.value)


def test_times_must_increase_and_a_controller_refuses_a_bad_schedule_by_its_parameter():
    with pytest.raises(ValueError, match="is not after the waypoint before"):
        parse_schedule(["{t: 1.0, offset: [0, 0, 0]}", "{t: 1.0, offset: [0, 0, 0.1]}"])
    with pytest.raises(ConfigError, match="target_schedule"):
        build_controller(load_robot("panda"), {**PANDA, "target_schedule": ["{t: 1.0, offset: [0, 0]}"]})


def test_the_goal_leaves_at_its_time_and_the_target_gets_there_in_the_limiters_time():
    """5 cm at 0.25 m/s, 1 m/s²: a triangular profile (the speed limit is never reached), 2·√(d/a) = 0.447 s;
    the arm is held still (the reference alone is under test)."""
    ctrl = build_controller(load_robot("panda"), {**PANDA, "target_schedule": [
        "{t: 0.1, offset: [0.05, 0.0, 0.0]}", "{t: 1.0, offset: [0.05, 0.0, 0.0], rpy: [0.0, 0.0, 0.2]}"]})
    v = np.zeros(7)
    xs, turns, speeds = [], [], []
    R0 = None
    for k in range(1600):
        ctrl.cycle(k * DT, Q, v, np.zeros(6))
        xs.append(ctrl.ref.x_d.copy())
        speeds.append(np.linalg.norm(ctrl.ref.xd_dot[:3]) if ctrl.ref.xd_dot is not None else 0.0)
        if R0 is None:
            R0 = ctrl.ref.R_d.copy()  # the start orientation (no goal is due yet)
        turns.append(math.acos(max(-1.0, min(1.0, (np.trace(R0.T @ ctrl.ref.R_d) - 1) / 2))))
    xs = np.array(xs)
    moved = np.linalg.norm(xs - xs[0], axis=1)
    assert moved[99] == 0.0 and moved[105] > 0.0  # nothing before t = 0.1 s, on its way right after
    arrived = int(np.argmax(moved >= 0.05 - 1e-6)) * DT
    assert abs(arrived - (0.1 + 2 * math.sqrt(0.05 / 1.0))) < 0.01, arrived
    assert max(speeds) <= 0.25 + 1e-9
    np.testing.assert_allclose(xs[-1] - xs[0], [0.05, 0.0, 0.0], atol=1e-9)  # the second waypoint: same place
    assert turns[999] == 0.0 and abs(turns[-1] - 0.2) < 1e-6  # and turned 0.2 rad about z by t = 1.6 s
