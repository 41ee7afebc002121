"""The sampling limit of a target impedance: the check against the closed form K dt/2 < B < 2 M/dt, against a
naive step-by-step run of the sampled loop, a coupled (rotated) set of gains, and the message it gives."""

from __future__ import annotations

import numpy as np
import pytest

from hic_common.errors import GainError
from hic_controller.sampling import Level, check_renderable, renders

DT = 1e-3  # [s]
EE = ("ee_inertia", "ee_damping", "ee_stiffness")


def naive_run_grows(M: float, B: float, K: float, dt: float = DT, steps: int = 20_000) -> bool:
    """A mass M [kg] under u = −K x − B v computed from the sample and held for dt (exact kinematics of a
    constant force): whether it ends farther than it started (20 s from x = 1 mm, at rest)."""
    x, v = 1e-3, 0.0
    for _ in range(steps):
        u = -K * x - B * v
        x, v = x + v * dt + 0.5 * u / M * dt * dt, v + u / M * dt
        if not np.isfinite(x) or abs(x) > 1.0:
            return True
    return abs(x) > 1e-3 or abs(v) * np.sqrt(M / max(K, 1e-12)) > 1e-3


@pytest.mark.parametrize("M, B, K", [
    (1.0, 20.0, 100.0), (1.0, 20.0, 0.97 * 40_000), (1.0, 20.0, 1.03 * 40_000), (1.0, 0.97 * 2_000, 100.0),
    (1.0, 1.03 * 2_000, 100.0), (0.01, 2.0, 100.0), (1.0, 0.0, 100.0), (2.0, 90.0, 1_000.0), (0.2, 16.0, 300.0)])
def test_the_loop_renders_an_axis_exactly_when_k_dt_over_2_lt_b_lt_2m_over_dt(M, B, K):
    closed_form = K * DT / 2.0 < B < 2.0 * M / DT
    assert renders(np.eye(1) * M, np.eye(1) * B, np.eye(1) * K, DT) == closed_form
    assert naive_run_grows(M, B, K) == (not closed_form)  # the sampled loop itself: it grows where refused


def test_coupled_gains_are_judged_as_their_decoupled_axes():
    th = 0.7
    R = np.array([[np.cos(th), -np.sin(th), 0.0], [np.sin(th), np.cos(th), 0.0], [0.0, 0.0, 1.0]])
    M, B = np.eye(3), np.eye(3) * 20.0
    for k_axis, ok in ((30_000.0, True), (45_000.0, False)):
        K = R @ np.diag([100.0, k_axis, 100.0]) @ R.T  # one stiff direction, not along an axis
        assert renders(M, B, K, DT) == ok


def test_a_stiffness_no_loop_renders_is_refused_with_the_largest_accepted():
    level = Level("end-effector", np.eye(2), np.eye(2) * 20.0, np.diag([1e308, 100.0]), EE)
    with pytest.raises(GainError) as e:
        check_renderable(level, DT)
    msg = str(e.value)
    assert e.value.name == "ee_stiffness" and "1 ms" in msg
    # the largest accepted with the others unchanged: the stiff axis at K < 2 B / dt = 40,000 N/m
    assert "ee_stiffness <= [4e+04, 100]" in msg, msg


def test_damping_beyond_one_period_is_refused_with_both_remedies():
    level = Level("end-effector", np.eye(1), np.eye(1) * 2_100.0, np.eye(1) * 100.0, EE)
    with pytest.raises(GainError) as e:
        check_renderable(level, DT)
    msg = str(e.value)
    assert e.value.name == "ee_damping"
    assert "ee_damping <= [2000]" in msg and "ee_inertia >= [1.05]" in msg, msg
