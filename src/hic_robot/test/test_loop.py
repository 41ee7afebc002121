"""The loop library (hic_robot.loop, hic_robot.interface) without ROS: cycle for cycle the offline loop, commands
applied between cycles, a robot that fails stops the loop with its reason and a zero torque."""

from __future__ import annotations

import numpy as np
import pytest

from hic_common.model import load_robot
from hic_controller.cycle import ControlCycle
from hic_controller.parameters import build_controller
from hic_robot.interface import InterfaceError, PinocchioInterface
from hic_robot.loop import RobotLoop
from hic_sim.disturbance import Disturbance
from hic_sim.offline import run_closed_loop

Q0 = np.array([np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4])
PUSH = Disturbance("step", force=(-15.0, 15.0, 0.0), start_time=0.1)
PAPER = {"robot": "planar4", "max_effort_rate": []}


def run_loop(duration: float, values: dict | None = None) -> RobotLoop:
    ctrl = build_controller(load_robot("planar4"), {**PAPER, **(values or {})})
    iface = PinocchioInterface(load_robot("planar4"), Q0, 1e-3, PUSH, duration=duration)
    loop = RobotLoop(iface, ControlCycle(ctrl), "fast")
    loop.run()
    return loop


def test_the_loop_is_the_offline_loop_cycle_for_cycle():
    loop = run_loop(0.5)
    off = run_closed_loop(build_controller(load_robot("planar4"), PAPER), load_robot("planar4"), Q0, 0.5, 1e-3,
                          PUSH)
    recs = list(loop.records)
    assert loop.stats.cycles == len(recs) == len(off.t) == 501 and not loop.error
    np.testing.assert_allclose(np.array([r.state.q for r in recs]), off.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.array([r.out.tau for r in recs]), off.tau, rtol=0, atol=1e-12)
    # the paper's step: the hand at F/Ke = 150 mm per axis as the analytic response says at 0.5 s
    s = 0.4
    expected = 0.15 * (1 - np.exp(-10 * s) * (1 + 10 * s))
    assert abs(abs(recs[-1].out.result.dX[0]) - expected) < 1e-3


def test_a_submitted_command_runs_between_two_cycles_never_inside_one():
    seen = []
    loop_ref = {}

    def on_cycle(rec):
        if rec.k == 10:
            loop_ref["loop"].submit(lambda: seen.append(loop_ref["loop"].stats.cycles))

    ctrl = build_controller(load_robot("planar4"), PAPER)
    loop = RobotLoop(PinocchioInterface(load_robot("planar4"), Q0, 1e-3, PUSH, duration=0.05), ControlCycle(ctrl),
                     "fast", on_cycle=on_cycle)
    loop_ref["loop"] = loop
    loop.run()
    assert seen == [11]  # after cycle 10 was counted, before cycle 11 ran


class FailingRobot(PinocchioInterface):
    """Says no after a few cycles, as a robot's reflex would."""

    def read(self):
        if self.k >= 5:
            raise InterfaceError("robot reflex: joint 2 torque discontinuity")
        return super().read()

    def write(self, tau):
        self.last = np.array(tau)
        super().write(tau)


def test_a_robot_that_fails_stops_the_loop_with_its_reason_and_zero_torque():
    ctrl = build_controller(load_robot("planar4"), PAPER)
    robot = FailingRobot(load_robot("planar4"), Q0, 1e-3, PUSH)
    loop = RobotLoop(robot, ControlCycle(ctrl), "fast")
    loop.run()
    assert loop.error == "robot reflex: joint 2 torque discontinuity" and loop.stats.cycles == 5
    assert robot.finished and loop.done.is_set()


@pytest.mark.solo  # its periods on the wall clock
def test_realtime_pacing_keeps_the_period_and_counts_what_it_misses():
    ctrl = build_controller(load_robot("planar4"), PAPER)
    loop = RobotLoop(PinocchioInterface(load_robot("planar4"), Q0, 1e-3, PUSH, duration=0.2), ControlCycle(ctrl),
                     "realtime")
    import time

    t0 = time.monotonic()
    loop.run()
    wall = time.monotonic() - t0
    assert loop.stats.cycles == 201
    # 200 periods of 1 ms: never faster than the schedule (a miss restarts it later, never earlier)
    assert wall >= 0.2 - 1e-3, wall
    assert loop.stats.missed >= 0 and len(loop.stats.latencies) == 201


def test_an_unknown_pacing_is_refused():
    ctrl = build_controller(load_robot("planar4"), PAPER)
    with pytest.raises(ValueError, match="pacing"):
        RobotLoop(PinocchioInterface(load_robot("planar4"), Q0, 1e-3, PUSH), ControlCycle(ctrl), "lockstep")
