"""The protections (hic_controller.safety, .controller), each with the number it promises.

Closed loops run the controller exactly as the node does (``build_controller`` from parameter
values, the offline loop with the real Pinocchio plant); the limiters by properties at seeded
random goals.
"""

from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest
import yaml

from hic_common.model import load_robot
from hic_controller.cycle import ControlCycle
from hic_controller.parameters import SCHEMA, build_controller, build_law, build_safety, sizes_of
from hic_controller.safety import MotionLimiter, OrientationLimiter, WrenchConditioner, limit_rate
from hic_sim.disturbance import Disturbance
from hic_sim.offline import run_closed_loop

ROOT = pathlib.Path(__file__).resolve().parents[3]
PAPER = yaml.safe_load((ROOT / "config" / "paper_4link.yaml").read_text())["hic_controller"]["ros__parameters"]
PAPER.pop("use_sim_time")
Q0 = np.array([np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4])
STEP = Disturbance("step", force=(-15.0, 15.0, 0.0), start_time=0.1)
DT = 1e-3


def paper_run(duration: float = 1.5, disturbance=STEP, on_cycle=None, **params):
    ctrl = build_controller(load_robot("planar4"), {**PAPER, **params})
    return run_closed_loop(ctrl, load_robot("planar4"), Q0, duration, DT, disturbance, on_cycle=on_cycle), ctrl


def steps(tau: np.ndarray) -> np.ndarray:
    return np.abs(np.diff(tau, axis=0)).max(axis=1)


# ---------------------------------------------------------------------- torque rate
def test_paper_config_keeps_the_jump_the_rate_limit_removes():
    free, _ = paper_run(max_effort_rate=[])
    assert steps(free.tau).max() > 100.0  # the paper's 0 -> 120 N·m between two cycles
    limited, _ = paper_run(mode="impedance", max_effort_rate=[200.0])
    assert not limited.runaway
    assert steps(limited.tau).max() <= 0.2 + 1e-9  # 200 N·m/s * 1 ms
    # at F / Ke within 5 mm at 1.5 s (measured 4.5 mm: still ringing). Conventional impedance has no null-space
    # control: rate-limited, the posture drifts and by 2.2 s it has folded the arm (see the README)
    assert np.abs(limited.dX[-1] - [-0.15, 0.15]).max() < 5e-3


def test_rate_limit_below_the_slew_the_paper_hic_gains_need_is_a_reported_runaway():
    """Measured: the paper's HIC gains need >= 1.5 kN·m/s for the 15 N step (stable at 1500, runs away
    at 1000 and 200): the rate limit lags the exact loop. Stopped safely, at once, never NaN. With the
    stability guard on (the default) it is bounded instead (the guard fades the sub-task from 0.41 s),
    but the end-effector is not where the impedance would put it: the rate limit, not the sub-task, is
    what is wrong there (measured dX at 1.5 s: [-0.49, -0.19] m for F/Ke = [-0.15, 0.15])."""
    slow, _ = paper_run(max_effort_rate=[200.0], stability_guard=False)
    assert slow.runaway and "speed" in slow.runaway_reason
    assert np.isfinite(slow.tau).all() and steps(slow.tau).max() <= 0.2 + 1e-9
    guarded, ctrl = paper_run(max_effort_rate=[200.0])
    assert not guarded.runaway and ctrl.guard.stage > 0.0 and steps(guarded.tau).max() <= 0.2 + 1e-9
    assert np.abs(guarded.dX[-1] - [-0.15, 0.15]).max() > 0.05
    fast, _ = paper_run(max_effort_rate=[2000.0])
    assert not fast.runaway and steps(fast.tau).max() <= 2.0 + 1e-9
    assert np.abs(fast.dX[-1] - [-0.15, 0.15]).max() < 1e-3


def test_runaway_stop_is_immediate_despite_the_rate_limit():
    ctrl = build_controller(load_robot("planar4"), {**PAPER, "max_effort_rate": [1.0], "max_joint_velocity": 1.0,
                                                    "safe_stop": "zero"})
    cycle = ControlCycle(ctrl)
    cycle.step(0.0, Q0, np.zeros(4), np.zeros(6))
    out = cycle.step(0.001, Q0, np.full(4, 2.0), np.zeros(6), tau_prev=np.full(4, 50.0))  # 2 rad/s > 1: runaway
    assert out.result.runaway and out.runaway.startswith("joint speed") and not out.tau.any()


def test_the_brake_after_a_runaway_goes_through_the_rate_limit_and_opposes_the_motion():
    ctrl = build_controller(load_robot("planar4"), {**PAPER, "max_effort_rate": [1000.0], "max_joint_velocity": 1.0})
    cycle = ControlCycle(ctrl)
    cycle.step(0.0, Q0, np.zeros(4), np.zeros(6))
    out = cycle.step(0.001, Q0, np.full(4, 2.0), np.zeros(6), tau_prev=np.zeros(4))  # 2 rad/s > 1: runaway
    assert out.runaway and cycle.stop_phase == "braking" and cycle.stop_time == 0.001
    assert np.all(out.tau < 0.0) and np.abs(out.tau).max() <= 1000.0 * 0.001 + 1e-12  # one step of the rate


def test_limit_rate_clips_each_joint_and_says_so():
    out, active = limit_rate(np.array([5.0, -5.0, 0.1]), np.zeros(3), np.array([1.0, 2.0, 1.0]))
    assert active and out.tolist() == [1.0, -2.0, 0.1]
    assert limit_rate(np.array([0.5]), np.zeros(1), np.ones(1)) == (np.array([0.5]), False)


# ---------------------------------------------------------------------- gain ramps
def _stiffen_at(t_change: float, params: dict):
    """A live ee_stiffness change 100 -> 1000 N/m at t_change, as the node applies an accepted set."""
    def on_cycle(t, ctrl):
        if abs(t - t_change) < 0.5 * DT:
            values = SCHEMA.validate({**PAPER, **params, "ee_stiffness": [1000.0, 1000.0]}, sizes_of(ctrl.robot))
            ctrl.reconfigure(build_law(ctrl.robot, values), build_safety(ctrl.robot, values))
    return on_cycle


@pytest.mark.parametrize("mode", ["impedance", "hic"])
def test_gain_ramp_spreads_a_stiffness_change(mode):
    t_c = 0.6  # the force is on, dX ~ 0.15 m: a 100 -> 1000 N/m change pulls ~135 N harder
    runs = {}
    for ramp in (0.0, 0.5):
        params = {"mode": mode, "gain_ramp_time": ramp}
        ctrl = build_controller(load_robot("planar4"), {**PAPER, **params})
        runs[ramp] = run_closed_loop(ctrl, load_robot("planar4"), Q0, 1.4, DT, STEP, on_cycle=_stiffen_at(t_c, params))
        assert not runs[ramp].runaway
    k = int(round(t_c / DT))
    jump = steps(runs[0.0].tau)[k - 1:k + 1].max()
    before = steps(runs[0.0].tau)[k - 50:k - 1].max()  # the motion's own steps
    during = steps(runs[0.5].tau)[k - 1:k + 500].max()
    assert jump > 20.0  # without a ramp the change is one step of tens of N·m
    slope = jump * DT / 0.5  # the same change spread over 0.5 s
    assert during <= 2.0 * slope + before, (jump, before, during, slope)
    # both end at the new stiffness's equilibrium: 15 N / 1000 N/m
    for r in runs.values():
        assert np.abs(np.abs(r.dX[-1]) - 0.015).max() < 2e-3


def test_gain_ramp_is_positive_definite_all_the_way():
    from hic_controller.law import HicGains
    from hic_controller.safety import GainRamp

    a = HicGains.from_values(2, 4, Me=[1.0, 1.0], Be=[20.0, 20.0], Ke=[100.0, 100.0], Mj=[0.1] * 4, Bj=[2.0] * 4,
                             Kj=[10.0] * 4, W=[50.0, 1.0, 50.0, 1.0])
    b = HicGains.from_values(2, 4, Me=[0.1, 0.1, 0.1, 5.0], Be=[0.0] * 2, Ke=[1000.0, 0.0], Mj=[0.0] * 4,
                             Bj=[0.0] * 4, Kj=[0.0] * 4, W=[1.0, 50.0, 1.0, 50.0])
    ramp = GainRamp()
    ramp.start(a, b, 0.1)
    for t in np.linspace(0.0, 0.1, 11):
        g = ramp.at(float(t))
        HicGains.from_values(2, 4, Me=g.Me, Be=g.Be, Ke=g.Ke, Mj=g.Mj, Bj=g.Bj, Kj=g.Kj, W=g.W)  # validates
    assert not ramp.active and np.array_equal(g.Ke, b.Ke)


# ---------------------------------------------------------------------- target limiter
def test_far_target_is_approached_at_the_limited_speed_and_reached():
    """Panda, HIC, default gains (critically damped, Ke 400 N/m, Me 1 kg) and default limiter: a target
    0.2 m away. Fed X_d's rate and acceleration, the impedance tracks the limited reference: the
    end-effector's speed stays within 2 % of max_target_velocity (measured 0.3 %) and it arrives.
    (The paper's planar arm in HIC leaves its stable region ~8 cm along that path: issue #12's subject.)"""
    vmax = 0.25
    robot = load_robot("panda")
    x0, R0 = robot.frame_pose(robot.default_q)
    goal = x0 + np.array([0.2, 0.0, 0.0])

    def on_cycle(t, ctrl):
        if abs(t - 0.05) < 0.5 * DT:
            ctrl.set_target_pose(goal, R0)

    runs = {}
    for limit in ((vmax, 1.0), ()):
        ctrl = build_controller(load_robot("panda"), {"max_target_velocity": list(limit)})
        runs[limit] = run_closed_loop(ctrl, load_robot("panda"), robot.default_q, 1.6, DT, lambda t: np.zeros(6),
                                      on_cycle=on_cycle)
    assert not runs[(vmax, 1.0)].runaway
    speed = np.linalg.norm(np.diff(runs[(vmax, 1.0)].x, axis=0), axis=1) / DT
    assert 0.95 * vmax <= speed.max() <= 1.02 * vmax, speed.max()
    assert np.linalg.norm(runs[(vmax, 1.0)].x[-1] - goal) < 1e-3
    jumped = np.linalg.norm(np.diff(runs[()].x, axis=0), axis=1) / DT
    # without the limiter the target is jumped to: measured, a joint's speed limit trips the safe stop at 63 ms
    assert runs[()].runaway or jumped.max() > 2 * vmax


def test_target_twist_stream_moves_the_target_capped_and_stops_when_the_stream_does():
    """Panda, teleoperation: a twist [0.4 m/s along x, 0.5 rad/s about z] every 10 ms from 0.05 s to 0.55 s.
    The goal moves at the capped 0.25 m/s (max_target_velocity) and 0.5 rad/s, for as long as the stream
    lasts plus target_twist_timeout (0.1 s) after its last twist; X_d never exceeds the bound and the
    end-effector ends on the goal (within 1 mm, 1 mrad)."""
    import pinocchio as pin

    robot = load_robot("panda")
    x0, R0 = robot.frame_pose(robot.default_q)
    sent = []

    def on_cycle(t, ctrl):
        k = round(t / DT)
        if 50 <= k < 550 and k % 10 == 0:
            ctrl.set_target_twist(np.array([0.4, 0.0, 0.0]), np.array([0.0, 0.0, 0.5]))
            sent.append(t)
        on_cycle.xd.append(ctrl.ref.x_d.copy() if ctrl.ref is not None else x0.copy())

    on_cycle.xd = []
    ctrl = build_controller(load_robot("panda"), {})
    r = run_closed_loop(ctrl, load_robot("panda"), robot.default_q, 1.5, DT, lambda t: np.zeros(6), on_cycle=on_cycle)
    assert not r.runaway
    moved_for = sent[-1] + 0.1 - sent[0]  # the stream's span plus the last twist's hold [s]
    np.testing.assert_allclose(ctrl.pos.goal - x0, [0.25 * moved_for, 0.0, 0.0], atol=0.25 * 2 * DT)
    angle = pin.log3(ctrl.rot.goal @ R0.T)
    np.testing.assert_allclose(angle, [0.0, 0.0, 0.5 * moved_for], atol=0.5 * 2 * DT)
    xd = np.array(on_cycle.xd)
    assert (np.linalg.norm(np.diff(xd, axis=0), axis=1) / DT).max() <= 0.25 * (1 + 1e-9)
    assert np.linalg.norm(r.x[-1] - ctrl.pos.goal) < 1e-3
    p_end, R_end = robot.frame_pose(r.q[-1])
    assert np.linalg.norm(pin.log3(ctrl.rot.goal @ R_end.T)) < 1e-3
    assert not ctrl.target_moving


@pytest.mark.parametrize("seed", range(6))
def test_motion_limiter_bounds_speed_acceleration_and_never_overshoots(seed):
    rng = np.random.default_rng(seed)
    vmax, amax, dt = 0.3, 2.0, 1e-3
    lim = MotionLimiter(rng.normal(size=3), vmax, amax)
    for _ in range(3):  # goals changed while moving
        lim.set_goal(rng.normal(size=3))
        dist = []
        for _k in range(int(rng.uniform(0.2, 3.0) / dt)):
            v_before = lim.vel.copy()
            lim.step(dt)
            assert np.linalg.norm(lim.vel) <= vmax * (1 + 1e-9)
            landed = np.linalg.norm(lim.goal - lim.x) <= 1e-12  # the last cycle lands and stops (not passes)
            assert np.linalg.norm(lim.vel - v_before) <= (3 if landed else 1) * amax * dt * (1 + 1e-9)
            dist.append(np.linalg.norm(lim.goal - lim.x))
    for _k in range(int(10.0 / dt)):  # the last goal: reached, at rest, no overshoot while braking
        lim.step(dt)
        dist.append(np.linalg.norm(lim.goal - lim.x))
    assert np.array_equal(lim.x, lim.goal) and not lim.moving
    tail = np.array(dist[-int(2.0 / dt):])
    assert (np.diff(tail) <= 1e-12).all()


@pytest.mark.parametrize("per_axis", [False, True])
def test_motion_limiter_never_passes_its_goal_when_the_cycle_time_jitters(per_axis):
    """Wall-clock cycles (0.2 to 8 ms, seeded): the braking is planned with this cycle's dt, a longer next
    one leaves too little room; the limiter then lands on the goal instead of passing it (seen through a
    real node: 0.14 mm past a 0.1 m goal before)."""
    rng = np.random.default_rng(7)
    start, goal = np.zeros(2), np.array([0.06, 0.08])
    lim = MotionLimiter(start, 0.25, 1.0, per_axis=per_axis)
    lim.set_goal(goal)
    u = goal / np.linalg.norm(goal)
    along = []
    while lim.moving:
        lim.step(float(rng.uniform(2e-4, 8e-3)))
        along.append((lim.x - start) @ u if not per_axis else (lim.x - start) / goal)
        assert len(along) < 10000
    along = np.array(along)
    assert along.max() <= (np.linalg.norm(goal) if not per_axis else 1.0) + 1e-12, along.max()
    assert np.array_equal(lim.x, goal)


def test_orientation_limiter_follows_the_geodesic_within_its_bounds():
    import pinocchio as pin

    lim = OrientationLimiter(np.eye(3), 1.0, 4.0)
    goal = pin.exp3(np.array([0.0, 0.0, 2.5]))  # 2.5 rad about z
    lim.set_goal(goal)
    angles, dt = [], 1e-3
    for _ in range(5000):
        w_before = lim.vel.copy()
        lim.step(dt)
        assert np.linalg.norm(lim.vel) <= 1.0 + 1e-9
        landed = np.linalg.norm(pin.log3(goal @ lim.R.T)) <= 1e-12  # the last cycle lands and stops
        assert np.linalg.norm(lim.vel - w_before) <= (3 if landed else 1) * 4.0 * dt + 1e-9
        angles.append(np.linalg.norm(pin.log3(goal @ lim.R.T)))
    assert angles[-1] < 1e-9 and (np.diff(angles) <= 1e-12).all()
    assert abs(lim.vel[:2]).max() < 1e-12  # about z only: the geodesic


SOFT = dict(nullspace_weights=[1.0] * 4, joint_stiffness=[100.0] * 4, joint_damping=[20.0] * 4)
"""W = I and a uniform joint impedance: the null space free to move every joint (the paper's W = 50 on
joints 1 and 3 leaves Γ almost no torque on joints 2 and 4: there a joint-2 target or repulsion hardly acts)."""


def null_space_goal(size: float) -> np.ndarray:
    """Q0 moved along J's null space so that joint 2 moves by ``size`` [rad] (the end-effector stays)."""
    robot = load_robot("planar4")
    J = robot.compute(Q0, np.zeros(4)).J
    n = np.linalg.svd(J)[2][-2:]  # the null space's basis
    d = n[np.argmax(np.abs(n[:, 1]))]
    return Q0 + size * d / d[1]


def test_joint_targets_move_through_their_limiter():
    vmax = 0.5
    q_goal = null_space_goal(0.3)

    def on_cycle(t, ctrl):
        if abs(t - 0.05) < 0.5 * DT:
            ctrl.set_joint_targets(q_goal)

    r, ctrl = paper_run(2.5, lambda t: np.zeros(6), on_cycle, max_joint_target_velocity=vmax, **SOFT)
    assert np.abs(ctrl.ref.q_d - q_goal).max() == 0.0
    assert r.q[-1, 1] - Q0[1] > 0.8 * 0.3  # the posture went (most of) the way: a null-space target
    assert np.abs(np.diff(r.q, axis=0)).max() / DT < 1.1 * vmax
    assert np.abs(r.x - r.x[0]).max() < 1e-4  # a null-space motion: the end-effector stays
    jump, _ = paper_run(2.5, lambda t: np.zeros(6), on_cycle, max_joint_target_velocity=0.0, **SOFT)
    assert np.abs(np.diff(jump.q, axis=0)).max() / DT > 2 * vmax  # without the limiter: much faster


# ---------------------------------------------------------------------- joint limits
def test_joint_limit_keeps_its_margin_without_moving_the_end_effector():
    """Joint 2 driven towards its upper limit by a null-space target 0.4 rad away (the limit at 0.2):
    the repulsion, in the sub-task, stops it outside margin/2 and the end-effector does not notice."""
    q_goal = null_space_goal(0.4)
    margin = 0.1
    upper = [20.0] * 4
    upper[1] = float(Q0[1] + 0.2)

    def on_cycle(t, ctrl):
        if abs(t - 0.05) < 0.5 * DT:
            ctrl.set_joint_targets(q_goal)

    push = Disturbance("step", force=(-2.0, 2.0, 0.0), start_time=0.5)  # and an end-effector response to compare
    free, _ = paper_run(3.0, push, on_cycle, **SOFT)
    limited, _ = paper_run(3.0, push, on_cycle, position_limits_lower=[-20.0] * 4, position_limits_upper=upper,
                           joint_limit_margin=margin, joint_limit_stiffness=10000.0, joint_limit_damping=200.0, **SOFT)
    assert not free.runaway and not limited.runaway
    assert free.q[:, 1].max() > upper[1]  # without the repulsion it crosses
    closest = upper[1] - limited.q[:, 1].max()
    assert closest >= 0.5 * margin, closest
    assert np.abs(limited.x - free.x).max() < 0.5e-3
    assert limited.leak.max() < 1e-9


# ---------------------------------------------------------------------- wrench feed-forward
def test_wrench_feedforward_presses_with_its_force_against_a_wall():
    robot = load_robot("planar4")
    x_wall = robot.frame_pose(Q0)[0][0]  # a wall at the target, normal -x: pressed into along +x
    k_wall = 2e4  # [N/m]
    plant = load_robot("planar4")

    def wall(t, q, v):
        pen = plant.frame_pose(q)[0][0] - x_wall
        return np.array([-k_wall * pen if pen > 0 else 0.0, 0, 0, 0, 0, 0])

    def on_cycle(t, ctrl):
        if abs(t - 0.1) < 0.5 * DT:
            ctrl.set_wrench_feedforward(np.array([5.0, 0, 0, 0, 0, 0]))

    ctrl = build_controller(robot, PAPER)
    r = run_closed_loop(ctrl, plant, Q0, 1.5, DT, wall, on_cycle=on_cycle)
    assert not r.runaway
    f = -r.wrench[-200:, 0]  # the force the wall takes
    assert np.abs(f - 5.0 * k_wall / (k_wall + 100.0)).max() < 0.02  # Ke dX = F_ext + F_ff
    assert abs(f.mean() - 5.0) < 0.05


# ---------------------------------------------------------------------- F/T conditioning
def test_ft_filter_cuts_command_noise_by_the_predicted_factor():
    robot = load_robot("planar4")
    rng = np.random.default_rng(3)
    noise = np.zeros((20000, 6))
    noise[:, :2] = rng.normal(0.0, 1.0, size=(20000, 2))  # [N]
    out = {}
    for fc in (0.0, 20.0):
        ctrl = build_controller(robot, {**PAPER, "ft_filter_cutoff": fc})
        cycle = ControlCycle(ctrl)
        out[fc] = np.array([cycle.step(k * DT, Q0, np.zeros(4), noise[k]).tau for k in range(noise.shape[0])])
    alpha = 1.0 - math.exp(-2.0 * math.pi * 20.0 * DT)
    predicted = math.sqrt(alpha / (2.0 - alpha))  # 0.250
    measured = out[20.0][1000:].std(axis=0) / out[0.0][1000:].std(axis=0)
    assert np.abs(measured / predicted - 1.0).max() < 0.1, (measured, predicted)


def test_payload_dead_band_and_absurd_wrench():
    import pinocchio as pin

    R = pin.exp3(np.array([0.3, -0.2, 0.5]))
    com = np.array([0.0, 0.0, 0.1])
    c = WrenchConditioner(payload_mass=2.0, payload_com=tuple(com), max_force=100.0, max_torque=10.0)
    fg = np.array([0.0, 0.0, -2.0 * 9.80665])
    measured = np.concatenate([fg, np.cross(R @ com, fg)])  # a tool hanging still: its weight alone
    assert np.abs(c.condition(measured, DT, R)).max() < 1e-12
    band = WrenchConditioner(dead_band=(1.0, 0.1))
    assert band.condition(np.array([0.5, -3.0, 0, 0.05, 0.3, 0]), DT).tolist() == pytest.approx(
        [0.0, -2.0, 0.0, 0.0, 0.2, 0.0])
    assert "exceeds max_wrench 100 N" in c.implausible(np.array([500.0, 0, 0, 0, 0, 0]))
    assert "NaN" in c.implausible(np.array([np.nan, 0, 0, 0, 0, 0]))
    assert c.implausible(measured) == ""


def test_task_error_clip_caps_the_pull_of_a_far_target():
    robot = load_robot("planar4")
    law = build_law(robot, {**PAPER, "mode": "impedance", "max_task_error_step": [0.05]})
    from hic_controller.law import Reference

    ref = Reference.hold(robot, Q0)
    far, near = Reference.hold(robot, Q0), Reference.hold(robot, Q0)
    far.x_d = ref.x_d + [0.3, 0.0]
    near.x_d = ref.x_d + [0.05, 0.0]
    a = law.compute(Q0, np.zeros(4), np.zeros(2), far)
    b = law.compute(Q0, np.zeros(4), np.zeros(2), near)
    assert np.allclose(a.tau, b.tau) and a.dX[0] == pytest.approx(-0.3)  # same pull; dX reported unclipped


# ---------------------------------------------------------------------- defaults on a URDF robot
def test_defaults_do_not_distort_an_ordinary_contact_on_panda():
    """Panda with every default protection on (rate limit 1 kN·m/s, target limiter, joint limits) against
    none: a contact rising to 11 N in 0.1 s responds the same within 1 mm. (A 10 N *step* differs by 3.2 mm:
    its 36 N·m feed-forward jump is spread over 36 ms.)"""
    robot = load_robot("panda")
    push = Disturbance("ramp", force=(10.0, 0.0, -5.0), start_time=0.5, duration=0.1)  # a contact, 0.1 s rise
    off = dict(max_effort_rate=[], max_target_velocity=[], joint_limit_margin=0.0)
    runs = [run_closed_loop(build_controller(load_robot("panda"), values), load_robot("panda"), robot.default_q, 1.2,
                            DT, push) for values in ({}, off)]
    assert not runs[0].runaway and not runs[1].runaway
    # the start: the rate limit starts from the first cycle's compensation (gravity), so nothing sags (a start
    # from zero torque let the gravity-loaded Kinova reach its 0.84 rad/s velocity limit in ms); then the contact
    assert np.abs(runs[0].x - runs[1].x)[runs[0].t < 0.5].max() == 0.0
    assert np.abs(runs[0].x - runs[1].x).max() < 1e-4
