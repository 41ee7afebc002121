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
