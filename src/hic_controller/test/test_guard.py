"""The stability guard's frozen linearisation, spread over cycles, against the one computed at once."""

from __future__ import annotations

import numpy as np
import pytest

from hic_common.model import load_robot
from hic_controller.law import HicGains, HicLaw, Reference
from hic_controller.stability import StabilityGuard, closed_loop_jacobian, growth


@pytest.mark.parametrize("q0,force,grows", [
    ([np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4], [0.0, 0.0], False),  # the paper's posture, at rest
    ([np.pi / 2, -np.pi / 2, np.pi / 2, -np.pi / 2], [-15.0, 15.0], True),  # posture C under the paper's step
])
def test_guard_assembles_the_closed_loop_jacobian_one_column_per_cycle(q0, force, grows):
    """2n + 1 cycles at one state: the guard's fastest mode equals that of closed_loop_jacobian's A (a law of
    its own), and says grow or decay as the paper's posture (-9.8 1/s) and posture C under the 15 N (+47 1/s) do."""
    robot = load_robot("planar4")
    q = np.array(q0)
    v = np.zeros(4)
    f = np.array(force)
    ref = Reference.hold(robot, q)
    guard = StabilityGuard(HicLaw(robot, HicGains.paper()), rate_limit=1.0)
    for k in range(2 * 4 + 1):
        guard.observe(k * 1e-3, 1e-3, q, v, f, ref)
    assert guard.linearisations == 1
    once = growth(closed_loop_jacobian(HicLaw(load_robot("planar4"), HicGains.paper()), q, v, f, ref))
    assert guard.rate == pytest.approx(once.rate, rel=1e-9, abs=1e-9)
    np.testing.assert_allclose(np.abs(guard.last.shape), np.abs(once.shape), atol=1e-9)
    assert (guard.rate > 1.0) is grows


def test_guard_linearises_the_law_with_its_impedance_points_and_their_forces():
    """With an elbow point the law in use is another closed loop (the point's level takes the room the joint
    impedance had): the guard's probe has the points, their forces held like F, and a gain ramp's blend of
    their gains. Its fastest mode equals closed_loop_jacobian's of the law with the points, not of the law
    without them."""
    from hic_controller.points import ImpedancePoint

    def law(points: bool, Kp: float = 400.0) -> HicLaw:
        robot = load_robot("planar4")
        pts = [ImpedancePoint.build(robot, "elbow", "link2_tip", "position", [1.0] * 2, [40.0] * 2, [Kp] * 2)]
        return HicLaw(robot, HicGains.paper(), points=pts if points else ())

    q = np.array([np.pi / 2, -np.pi / 2, np.pi / 2, -np.pi / 2])  # posture C: the paper's law grows here
    v, f, fp = np.zeros(4), np.array([-15.0, 15.0]), np.array([10.0, -10.0])
    main = law(True)
    main.compute(q, v, f, ref := Reference.hold(main.robot, q, main.points), point_forces=fp)
    guard = StabilityGuard(main, rate_limit=1.0)
    guard.set_gains(main.gains, law(True, Kp=900.0).point_gains)  # as a point-gain ramp hands them on
    for k in range(2 * 4 + 1):
        guard.observe(k * 1e-3, 1e-3, q, v, f, ref, fp)
    assert guard.linearisations == 1
    with_points = law(True, Kp=900.0)
    once = growth(closed_loop_jacobian(with_points, q, v, f, Reference.hold(with_points.robot, q, with_points.points),
                                       fp))
    assert guard.rate == pytest.approx(once.rate, rel=1e-9, abs=1e-9)
    without = growth(closed_loop_jacobian(law(False), q, v, f, Reference.hold(load_robot("planar4"), q)))
    assert abs(once.rate - without.rate) > 1.0, (once.rate, without.rate)
