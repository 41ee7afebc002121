"""The closed loop (law + simulator step, no ROS) against the analytic target impedance."""

from __future__ import annotations

import numpy as np
import pytest

from hic_common.model import load_robot
from hic_controller.law import HicGains, HicLaw, HicOptions, Reference
from hic_controller.target import target_step_response
from hic_sim.disturbance import Disturbance
from hic_sim.dynamics import SimState, forward_dynamics, step
from hic_sim.offline import run_closed_loop

PAPER_Q0 = np.array([np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4])
PAPER_F = np.array([-15.0, 15.0])
T0 = 0.1


@pytest.fixture(scope="module")
def paper_runs():
    d = Disturbance("step", force=(-15.0, 15.0, 0.0), start_time=T0)
    runs = {}
    for mode in ("hic", "impedance"):
        law = HicLaw(load_robot("planar4"), HicGains.paper(), HicOptions(mode=mode))
        runs[mode] = run_closed_loop(law, load_robot("planar4"), PAPER_Q0, 1.5, 1e-3, d)
    return runs


@pytest.mark.parametrize("mode", ["hic", "impedance"])
def test_paper_scenario_follows_target_impedance(paper_runs, mode):
    r = paper_runs[mode]
    assert not r.runaway
    target = target_step_response(r.t, T0, PAPER_F, 1.0, 20.0, 100.0)
    assert np.abs(r.dX - target).max() < 0.5e-3
    # and the response really moved: 15 N / 100 N/m = 0.15 m per axis at steady state
    assert np.abs(r.dX[-1]).min() > 0.14


def test_paper_scenario_hic_locks_joints_1_and_3(paper_runs):
    hic, imp = paper_runs["hic"], paper_runs["impedance"]
    assert np.abs(hic.x - imp.x).max() < 0.1e-3
    motion_hic = np.abs(hic.q - PAPER_Q0).max(axis=0)
    motion_imp = np.abs(imp.q - PAPER_Q0).max(axis=0)
    assert motion_hic[0] < 0.03 and motion_hic[2] < 0.03
    assert motion_hic[1] > 0.3 and motion_hic[3] > 0.3
    assert motion_imp[0] > 0.2 and motion_imp[2] > 0.2
    assert hic.leak.max() < 1e-9


@pytest.mark.parametrize("q0", [[np.pi / 6, np.pi / 3, -np.pi / 6, np.pi / 3], [np.pi / 4] * 4,
                                [np.pi / 2, -np.pi / 2, np.pi / 2, -np.pi / 2]])
def test_diverging_posture_reports_runaway_not_nan(q0):
    d = Disturbance("step", force=(-15.0, 15.0, 0.0), start_time=T0)
    law = HicLaw(load_robot("planar4"), HicGains.paper())
    r = run_closed_loop(law, load_robot("planar4"), np.array(q0), 1.0, 1e-3, d)
    assert r.runaway and r.runaway_time < 1.0 and r.runaway_reason
    assert np.isfinite(r.q).all() and np.isfinite(r.tau).all()
    # conventional control stays bounded there
    law_imp = HicLaw(load_robot("planar4"), HicGains.paper(), HicOptions(mode="impedance"))
    assert not run_closed_loop(law_imp, load_robot("planar4"), np.array(q0), 0.5, 1e-3, d).runaway


def panda_gains(dim: int) -> HicGains:
    me = [1.0] * dim
    ke = [400.0] * 3 + [50.0] * (dim - 3)
    be = [2.0 * np.sqrt(k * m) for k, m in zip(ke, me, strict=True)]
    return HicGains.from_values(dim, 7, Me=me, Be=be, Ke=ke, Mj=[0.05] * 7, Bj=[5.0] * 7, Kj=[50.0] * 7,
                                W=[1.0] * 7)


@pytest.mark.parametrize("task", ["pose", "position"])
def test_panda_under_gravity_follows_target_translation(task):
    force = np.array([6.0, -4.0, 8.0])
    d = Disturbance("step", force=tuple(force), start_time=0.05)
    robot = load_robot("panda", task=task)
    gains = panda_gains(robot.dim)
    law = HicLaw(robot, gains, HicOptions(compensation="full"))
    r = run_closed_loop(law, load_robot("panda", task=task), robot.default_q, 0.8, 1e-3, d)
    assert not r.runaway
    target = target_step_response(r.t, 0.05, force, 1.0, 40.0, 400.0)
    assert np.abs(r.dX[:, :3] - target).max() < 0.5e-3
    assert np.abs(r.dX[-1, :3]).max() > 0.015  # it did move: 8 N / 400 N/m = 2 cm
    if task == "pose":
        assert np.abs(r.dX[:, 3:]).max() < 1e-3  # a pure force leaves the orientation alone
    scale = max(1.0, np.abs(r.tau_add).max())
    assert r.leak.max() < 1e-9 * scale
    assert np.abs(r.tau_add).max() > 1e-3  # the sub-task was active (resisting the self-motion)


@pytest.mark.parametrize("task,shrink", [("pose", 0.95), ("position", 0.5)])
def test_panda_subtask_pulls_posture_toward_theta_d_without_moving_the_hand(task, shrink):
    robot = load_robot("panda", task=task)
    q0 = robot.default_q
    q_d = q0 + np.array([0.3, 0, -0.3, 0, 0.3, 0, 0])
    J0 = robot.compute(q0, np.zeros(7)).J
    N0 = np.eye(7) - np.linalg.pinv(J0) @ J0  # self-motion directions at q0
    dist = {}
    for mode in ("hic", "impedance"):
        law = HicLaw(robot, panda_gains(robot.dim), HicOptions(mode=mode, compensation="full"))
        ref = Reference.hold(robot, q0)
        ref.q_d = q_d
        r = run_closed_loop(law, load_robot("panda", task=task), q0, 1.5, 1e-3, lambda t: np.zeros(6), ref=ref)
        assert not r.runaway and np.abs(r.dX).max() < 0.5e-3  # the hand holds its pose
        assert r.leak.max() < 1e-9
        dist[mode] = np.linalg.norm(N0 @ (r.q[-1] - q_d)) / np.linalg.norm(N0 @ (q0 - q_d))
    assert dist["hic"] < shrink
    assert dist["impedance"] > 0.99  # without the sub-task nothing pulls the posture


def test_step_integrators_agree_and_apply_wrench_at_frame():
    robot = load_robot("panda")
    rng = np.random.default_rng(1)
    s = SimState(0.0, robot.default_q + rng.uniform(-0.3, 0.3, 7), rng.uniform(-0.5, 0.5, 7))
    tau = rng.normal(size=7)
    wrench = np.array([5.0, -3.0, 2.0, 0.3, 0.1, -0.2])
    a = step(robot, s, tau, wrench, 1e-3, "rk4")
    b = step(robot, s, tau, wrench, 1e-3, "euler", substeps=20)
    assert np.allclose(a.q, b.q, atol=1e-6) and np.allclose(a.v, b.v, atol=2e-4)
    # the wrench enters as J₆ᵀF: compare with the joint-torque equivalent
    kin = robot.compute(s.q, s.v)
    qdd = forward_dynamics(robot, s.q, s.v, tau, wrench)
    assert np.allclose(qdd, np.linalg.solve(kin.M, tau + kin.J6.T @ wrench - kin.h), atol=1e-8)


def test_measured_and_none_accel_sources_keep_zero_leak():
    d = Disturbance("step", force=(-15.0, 15.0, 0.0), start_time=T0)
    for source in ("measured", "none"):
        law = HicLaw(load_robot("planar4"), HicGains.paper(), HicOptions(accel_source=source))
        r = run_closed_loop(law, load_robot("planar4"), PAPER_Q0, 0.5, 1e-3, d)
        assert not r.runaway and r.leak.max() < 1e-9


@pytest.mark.parametrize("profile,kw", [("step", {}), ("pulse", {"duration": 0.2}), ("ramp", {"duration": 0.5}),
                                        ("sine", {"frequency": 2.0}), ("impulse", {"dt": 0.001})])
def test_disturbance_profiles(profile, kw):
    d = Disturbance(profile, force=(1.0, 2.0, 0.0), start_time=1.0, **kw)
    assert not d(0.5).any()
    if profile in ("step", "pulse", "impulse", "ramp"):
        assert d(1.0)[1] == pytest.approx(0.0 if profile == "ramp" else 2.0)
    if profile == "pulse":
        assert not d(1.25).any()
    if profile == "ramp":
        assert d(1.25)[0] == pytest.approx(0.5) and d(3.0)[0] == pytest.approx(1.0)
    if profile == "sine":
        assert d(1.125)[0] == pytest.approx(np.sin(2 * np.pi * 2.0 * 0.125))
