"""Impedance points in the offline closed loop (the paper's arm, a push at the elbow): the hand holds, the
elbow follows its own target impedance, both sensing routes give the same run."""

from __future__ import annotations

import numpy as np
import pytest

from hic_common.model import load_robot
from hic_controller.law import HicGains, HicLaw, HicOptions
from hic_controller.points import ImpedancePoint
from hic_controller.target import target_response
from hic_sim.offline import run_closed_loop

Q0 = np.array([np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4])
F_ELBOW = np.array([10.0, -10.0, 0.0, 0.0, 0.0, 0.0])
F_HAND = np.array([-15.0, 15.0, 0.0, 0.0, 0.0, 0.0])  # the paper's
MP, BP, KP = 1.0, 40.0, 400.0  # the elbow's target: critically damped at 20 rad/s


def run(dt=1e-3, hand=False, source="wrench", duration=1.0, mode="hic"):
    robot, plant = load_robot("planar4"), load_robot("planar4")
    elbow = ImpedancePoint.build(robot, "elbow", "link2_tip", "position", [MP] * 2, [BP] * 2, [KP] * 2)
    law = HicLaw(robot, HicGains.paper(), HicOptions(mode=mode), points=[elbow])
    return run_closed_loop(law, plant, Q0, duration, dt, lambda t: F_HAND if hand else np.zeros(6),
                           frame_wrenches=lambda t: [("link2_tip", F_ELBOW)], point_source=source)


def elbow_error(res, dt):
    """The elbow's largest distance [m] from the exact response of its target impedance to the step."""
    n = len(res.t)
    exact = target_response(np.tile(F_ELBOW[:2], (n, 1)), dt, MP * np.eye(2), BP * np.eye(2), KP * np.eye(2))
    return float(np.abs(res.extra["point_dX"] - exact).max())


def test_push_at_the_elbow_only_the_hand_holds_and_the_elbow_follows_its_impedance():
    """4 joints − 2 hand rows leave the elbow's plane: the law gives the elbow its target acceleration at each
    cycle exactly (test_points), so what remains is the zero-order hold's sampling error, first order in dt:
    measured 0.098 mm at 1 ms, 0.049 mm at 0.5 ms (the elbow moves 14 mm). The test asks ≤ 0.15 mm at 1 ms
    and that halving dt at least nearly halves it (≤ 0.6×): the error is sampling, not a model error."""
    res = run()
    assert not res.runaway
    assert np.abs(res.dX).max() <= 1e-4  # the hand: at most 0.1 mm (measured 0.018 mm)
    assert np.abs(res.extra["point_dX"][-1] - F_ELBOW[:2] / KP).max() < 1e-4  # the elbow ends at F/Kp
    e1 = elbow_error(res, 1e-3)
    assert e1 <= 1.5e-4
    e2 = elbow_error(run(dt=5e-4), 5e-4)
    assert e2 <= 0.6 * e1
    assert res.leak.max() <= 1e-9


def test_push_at_the_hand_and_the_elbow_at_once():
    """The hand follows the paper's impedance as without the elbow point (the exact response of Me, Be, Ke to
    [−15, 15] N, within the 0.5 mm the paper scenario's tests allow), the elbow its own."""
    res = run(hand=True)
    n = len(res.t)
    exact = target_response(np.tile(F_HAND[:2], (n, 1)), 1e-3, np.eye(2), 20 * np.eye(2), 100 * np.eye(2))
    assert np.abs(res.dX - exact).max() <= 5e-4
    assert elbow_error(res, 1e-3) <= 1.5e-4


def test_external_joint_torques_give_the_run_the_wrench_sensor_gives():
    a, b = run(duration=0.3), run(duration=0.3, source="joint_torques")
    assert np.allclose(a.q, b.q, atol=1e-9)
    assert np.allclose(a.extra["point_force"], b.extra["point_force"], atol=1e-6)


def test_conventional_impedance_lets_the_elbow_push_move_the_hand():
    """The contrast: impedance mode watches the elbow but does not control it; the push then moves the hand
    (the end-effector law cancels the push's effect on the hand only where it is told of it: it is, so the
    hand still holds) while the elbow, uncontrolled in the null space, drifts away from any impedance."""
    res = run(mode="impedance", duration=0.5)
    assert np.abs(res.dX).max() <= 1e-4
    assert elbow_error(res, 1e-3) > 1e-3


@pytest.mark.parametrize("source", ["sideways"])
def test_bad_source_is_refused(source):
    with pytest.raises(ValueError, match="point_source"):
        run(source=source)


@pytest.mark.parametrize("ramp", [0.0, 0.5])
def test_a_live_point_stiffness_change_ramps_like_the_other_gains(ramp):
    """point_stiffness 400 -> 1600 N/m while the elbow is pushed (at F/Kp = 25 mm per axis): with gain_ramp_time
    0 the change is one torque step (measured 123 N·m); with 0.5 s it is spread over the ramp (measured
    0.246 N·m per cycle = 123/500: evenly; asked ≤ 0.5 above the motion's own steps), the blend is in force
    half way, and both end at the new stiffness's F/Kp with the hand still holding."""
    import pathlib

    import yaml

    from hic_controller.parameters import SCHEMA, build_controller, build_law, build_safety, sizes_of

    cfg = yaml.safe_load((pathlib.Path(__file__).resolve().parents[3] / "config" / "paper_elbow.yaml").read_text())
    params = {**cfg["hic_controller"]["ros__parameters"], "gain_ramp_time": ramp, "stability_guard": False}
    params.pop("use_sim_time")
    robot, plant = load_robot("planar4"), load_robot("planar4")
    ctrl = build_controller(robot, params)
    t_c, dt = 0.6, 1e-3
    seen = {}

    def on_cycle(t, c):
        if abs(t - t_c) < 0.5 * dt:
            values = SCHEMA.validate({**params, "point_stiffness": [1600.0, 1600.0]}, sizes_of(c.robot))
            c.reconfigure(build_law(c.robot, values), build_safety(c.robot, values))
            seen["active"] = c.ramp_active
        if abs(t - (t_c + 0.25)) < 0.5 * dt:
            seen["half"] = c.law.points[0].Kp.copy()

    res = run_closed_loop(ctrl, plant, Q0, 1.6, dt, lambda t: np.zeros(6),
                          frame_wrenches=lambda t: [("link2_tip", F_ELBOW)] if t >= 0.1 else [], on_cycle=on_cycle)
    assert not res.runaway
    k = int(round(t_c / dt))
    step = np.abs(np.diff(res.tau, axis=0)).max(axis=1)
    before = step[k - 50:k - 1].max()
    if ramp == 0.0:
        assert not seen["active"]
        assert step[k - 1:k + 1].max() > 50.0  # one step of ~120 N·m
        assert np.allclose(seen["half"], 1600.0 * np.eye(2))
    else:
        assert seen["active"]
        # the blend half way (the ramp's clock starts at the change's cycle; read before the cycle at t_c + 0.25)
        assert np.allclose(seen["half"], (400.0 + 1200.0 * (0.25 - dt) / ramp) * np.eye(2), atol=1e-6)
        assert step[k - 1:k + int(ramp / dt)].max() <= before + 0.5  # never the jump
        assert not ctrl.ramp_active and np.allclose(ctrl.law.points[0].Kp, 1600.0 * np.eye(2))
    assert np.abs(res.dX).max() <= 2e-4  # the hand holds through the change
    assert np.abs(res.extra["point_dX"][-1] - F_ELBOW[:2] / 1600.0).max() < 2e-4
