"""The target impedance's analytic step response, and a measured step's distance from it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hic_tools.analysis.step_response import hand_step, impedance_step, step_deviation


@pytest.mark.parametrize("M, B, K", [(2.0, 90.0, 1000.0), (2.0, 2.0 * np.sqrt(2000.0), 1000.0), (1.0, 10.0, 1000.0),
                                     (4.0, 200.0, 300.0)], ids=["over", "critical", "under", "heavy"])
def test_the_closed_form_equals_the_integrated_ode(M, B, K):
    t = np.linspace(0.0, 1.0, 1001)
    x = impedance_step([M], [B], [K], [20.0], t)[:, 0]
    ode = solve_ivp(lambda _t, y: [y[1], (20.0 - B * y[1] - K * y[0]) / M], (0.0, 1.0), [0.0, 0.0], t_eval=t,
                    rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(x, ode.y[0], rtol=0, atol=1e-9)
    assert impedance_step([M], [B], [K], [20.0], np.array([-0.1]))[0, 0] == 0.0  # before the step: nothing


def test_the_deviation_of_the_target_itself_is_zero_and_of_a_lag_is_what_the_lag_leaves():
    Me, Be, Ke, F = [2.0] * 3, [90.0] * 3, [1000.0] * 3, [20.0, 0.0, -25.0]
    t = np.arange(0.0, 5.0, 1e-3)
    x = impedance_step(Me, Be, Ke, F, t - 1.0)
    exact = step_deviation(t, x, 1.0, Me, Be, Ke, F)
    assert exact.error == 0.0 and exact.drift < 1e-9  # the response's own tail: e^(-22 t) 2 s on
    np.testing.assert_allclose(exact.final, [0.02, 0.0, -0.025], atol=1e-9)
    late = step_deviation(t, impedance_step(Me, Be, Ke, F, t - 1.1), 1.0, Me, Be, Ke, F)  # 0.1 s late
    lag = np.abs(impedance_step(Me, Be, Ke, F, t - 1.1) - x)[t >= 1.3].max() / 0.025
    assert late.error == pytest.approx(lag) and late.error > 0.01


def test_hand_step_measures_from_the_pose_before_the_step_and_the_turn_after_it():
    Me, Be, Ke, F = [2.0] * 3, [90.0] * 3, [1000.0] * 3, [20.0, 0.0, -25.0]
    t = np.arange(0.0, 3.0, 1e-3)
    err = np.zeros((t.size, 6))
    err[:, :3] = impedance_step(Me, Be, Ke, F, t - 1.0) + [0.003, -0.001, 0.002]  # an offset held before the step
    err[:, 5] = 0.004 * (t > 2.0)  # the hand turns 4 mrad a second after the step
    dev, turn = hand_step(t, err, 1.0, Me, Be, Ke, F)
    assert dev.error < 1e-12 and turn == pytest.approx(0.004)
