"""The safe stop's brake in closed loop (the offline loop, the Pinocchio plant): after a runaway the joints come to
rest within a second and are held there; an arm under gravity does not sag; safe_stop zero is as before; a stale
input brakes the same way until it is fresh again (stale_action brake)."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest
import yaml

from hic_common.model import load_robot
from hic_controller.parameters import build_controller
from hic_sim.offline import run_closed_loop

ROOT = pathlib.Path(__file__).resolve().parents[3]
DT = 1e-3  # [s]
REST = 0.01  # [rad/s] the brake's default rest velocity


def params(config: str, node: str = "hic_controller") -> dict:
    p = yaml.safe_load((ROOT / "config" / config).read_text())[node]["ros__parameters"]
    p.pop("use_sim_time", None)
    return p


def stopped_run(config: str, robot: str, q0, push, extra: dict, duration: float = 3.0):
    ctrl = build_controller(load_robot(robot), {**params(config), **extra})
    r = run_closed_loop(ctrl, load_robot(robot), np.array(q0, dtype=float), duration, DT, push, stop_on_runaway=False)
    assert r.runaway, "the push did not provoke the runaway the test needs"
    return r, ctrl


def test_after_the_paper_arms_runaway_every_joint_is_at_rest_within_1_s_and_held():
    q0 = [np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4]
    push = lambda t: np.array([15.0, -15.0, 0, 0, 0, 0]) if t >= 0.1 else np.zeros(6)  # noqa: E731 - stays on
    r, _ = stopped_run("paper_4link.yaml", "planar4", q0, push, {"max_joint_velocity": 0.3})
    after = r.t >= r.runaway_time + 1.0
    speed = np.abs(r.v[after]).max()
    assert speed < REST, f"a joint still at {speed:.4f} rad/s 1 s after the stop (t = {r.runaway_time:.3f} s)"
    drift = np.abs(r.q[after] - r.q[after][0]).max()
    assert drift < 1e-3, f"held? the joints moved {drift:.2e} rad after coming to rest, the push still on"


def test_the_panda_under_gravity_does_not_sag_after_the_stop():
    q0 = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
    push = lambda t: np.array([0.0, 0.0, -80.0, 0, 0, 0]) if 0.1 <= t < 0.15 else np.zeros(6)  # noqa: E731
    r, _ = stopped_run("panda.yaml", "panda", q0, push, {"max_joint_velocity": 0.2})
    after = r.t >= r.runaway_time + 1.0
    assert np.abs(r.v[after]).max() < REST
    z = r.x[r.t >= r.runaway_time][:, 2]
    sag = z[np.argmax(np.abs(r.v[r.t >= r.runaway_time]).max(axis=1) < REST)] - z[-1]
    assert sag < 1e-3, f"the hand sank {sag * 1e3:.2f} mm after the arm came to rest"


def test_safe_stop_zero_sends_zero_efforts_from_the_stop_on():
    q0 = [np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4]
    push = lambda t: np.array([15.0, -15.0, 0, 0, 0, 0]) if t >= 0.1 else np.zeros(6)  # noqa: E731
    r, _ = stopped_run("paper_4link.yaml", "planar4", q0, push, {"max_joint_velocity": 0.3, "safe_stop": "zero"},
                       duration=1.0)
    assert not r.tau[r.t > r.runaway_time].any()


def stale_run(action: str):
    """The Panda under gravity set moving by a 50 ms push, its force input stale from 0.2 s to 1.5 s, for 3 s."""
    """The Panda under gravity, moving (a 50 ms push), its force input stale from 0.2 s to 1.5 s; 3 s."""
    q0 = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
    push = lambda t: np.array([0.0, 0.0, -20.0, 0, 0, 0]) if 0.1 <= t < 0.15 else np.zeros(6)  # noqa: E731
    ctrl = build_controller(load_robot("panda"), {**params("panda.yaml"), "stale_action": action})
    return run_closed_loop(ctrl, load_robot("panda"), np.array(q0, dtype=float), 3.0, DT, push,
                           stale=lambda t: 0.2 <= t < 1.5, stale_action=action, stop_on_runaway=False)


def test_a_stale_input_brakes_the_panda_to_rest_without_sag_and_the_law_takes_it_back():
    r = stale_run("brake")
    held = (r.t >= 0.7) & (r.t < 1.5)  # 0.5 s into the stale input: at rest, held where it came to rest
    assert np.abs(r.v[held]).max() < REST, np.abs(r.v[held]).max()
    z = r.x[held][:, 2]
    assert z[0] - z.min() < 1e-3, f"the hand sank {(z[0] - z.min()) * 1e3:.2f} mm while braked"
    before = np.linalg.norm(r.dX[np.searchsorted(r.t, 0.1)])
    end = np.linalg.norm(r.dX[-1])
    assert end < before + 1e-3, (before, end)  # the law again once the input is fresh: back on its target
    zero = stale_run("zero")
    fell = zero.x[(zero.t >= 0.2) & (zero.t < 1.5)][:, 2]
    assert fell[0] - fell.min() > 0.01, "zero torque under gravity lets the hand fall (the test's contrast)"


def test_the_1e308_stiffness_reached_past_the_sampling_check_ends_braked_to_rest():
    """#26's case: ee_stiffness [1e308, 100], which the live check refuses, put in by an unchecked reconfigure
    mid-run (as a law failure or a bypassed check would): whatever the law then does, the stop it provokes
    brakes every joint to rest within 1 s and holds it, the push still on."""
    from hic_controller.parameters import SCHEMA, build_law, build_safety, default_gains, sizes_of

    robot = load_robot("planar4")
    p = params("paper_4link.yaml")
    ctrl = build_controller(robot, p)
    bad = SCHEMA.validate({**p, "ee_stiffness": [1e308, 100.0]}, sizes_of(robot),
                          default_gains(robot.name, robot.dim, robot.nv))

    def on_cycle(t, c):
        if abs(t - 0.3) < 1e-9:
            c.reconfigure(build_law(robot, bad), build_safety(robot, bad))

    push = lambda t: np.array([-15.0, 15.0, 0, 0, 0, 0]) if t >= 0.1 else np.zeros(6)  # noqa: E731
    q0 = np.array([np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4])
    r = run_closed_loop(ctrl, load_robot("planar4"), q0, 2.0, DT, push, on_cycle=on_cycle, stop_on_runaway=False)
    assert r.runaway and r.runaway_time >= 0.3, (r.runaway, r.runaway_time)
    after = r.t >= r.runaway_time + 1.0
    assert np.abs(r.v[after]).max() < REST, np.abs(r.v[after]).max()
    assert np.abs(r.q[after] - r.q[after][0]).max() < 1e-3  # held there


# ---------------------------------------------------------------- the brake a sampled, delayed loop renders
PANDA_FAILED = (np.array([0.137, 0.209, -0.171, -1.075, 0.037, 1.281, 0.764]),  # #36: θ₂ near 0, axes 1, 3 aligned
                np.array([-0.47, 1.32, 0.28, 2.16, 0.18, -0.84, -0.06]))  # where the diagonal brake spun up


def fr3():
    from hic_common.model import RobotDescription, build_robot
    from hic_common.robot_source import resolve_uri

    joints = tuple(f"fr3_joint{i}" for i in range(1, 8))
    return build_robot(RobotDescription(urdf=pathlib.Path(resolve_uri("package://franky_sim/assets/fr3.urdf"))
                                        .read_text(), name="fr3", joints=joints, ee_frame="fr3_hand_tcp",
                                        task="pose"))


def fr3_params() -> dict:
    """config/fr3.yaml's controller gains, the law's own gravity compensation (the offline plant adds none)."""
    from hic_controller.parameters import SCHEMA

    p = params("fr3.yaml", "hic_robot")
    return {k: v for k, v in p.items() if k in SCHEMA.names and k not in ("gravity_by_robot", "initial_positions")}


ARMS = {"panda": (lambda: load_robot("panda"), lambda: params("panda.yaml")),
        "fr3": (fr3, fr3_params),
        "planar4": (lambda: load_robot("planar4"), lambda: params("paper_4link.yaml"))}


def braked_from(arm: str, q0: np.ndarray, v0: np.ndarray, delay: int, duration: float = 1.2):
    """The arm set moving at θ̇(0) = v0 from θ(0) = q0 (the torque that kept it coasting, g + C θ̇, as the last
    command), its runaway stop at once (velocity limits just below |v0|), commands ``delay`` periods late."""
    import pinocchio as pin

    make, config = ARMS[arm]
    ctrl = build_controller(make(), {**config(), "velocity_limits": list(np.maximum(0.99 * np.abs(v0), 1e-3))})
    probe = make()
    coasting = pin.nonLinearEffects(probe.model, probe.data, probe.configuration(q0), v0)

    def last_command(t, c):
        if t == 0.0:
            c.tau_prev = np.clip(coasting, -c.law.torque_limits, c.law.torque_limits)

    r = run_closed_loop(ctrl, make(), q0, duration, DT, lambda t: np.zeros(6), v0=v0, stop_on_runaway=False,
                        delay=delay, on_cycle=last_command)
    assert r.runaway and r.runaway_time == 0.0, r.runaway_reason
    return r


def grid(arm: str, n: int, seed: int):
    """n postures within the joint limits (10–90 % of each range) and speeds (0.3–2.5 rad/s on the fastest joint)."""
    robot = ARMS[arm][0]()
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = lo + (hi - lo) * rng.uniform(0.1, 0.9, robot.nv)
        v = rng.normal(size=robot.nv)
        yield q, v * rng.uniform(0.3, 2.5) / np.abs(v).max()


CASES = ([("panda", *PANDA_FAILED)] + [("panda", q, v) for q, v in grid("panda", 5, 0)]
         + [("fr3", q, v) for q, v in grid("fr3", 4, 1)] + [("planar4", q, v) for q, v in grid("planar4", 2, 2)])


@pytest.mark.parametrize("delay", [1, 2, 5])
def test_every_joint_slows_from_the_stop_to_rest_within_1_s_at_1_2_and_5_periods_of_delay(delay):
    """θ̇(t) = θ̇_stop e^(−t/T) is the brake's target: no joint ever faster than at the stop (0.2 % for the rate
    limit's first steps), every joint at rest (|θ̇| < REST) 1 s after it, on the Panda (the posture where the
    diagonal brake spun up to 95 rad/s, and a grid), the FR3 and the paper's arm."""
    for arm, q0, v0 in CASES:
        r = braked_from(arm, q0, v0, delay)
        speed = np.abs(r.v).max(axis=1)
        where = f"{arm} θ={np.round(q0, 2)} θ̇={np.round(v0, 2)}"
        assert speed.max() <= 1.002 * speed[0], f"{where}: {speed.max():.3f} rad/s, {speed[0]:.3f} at the stop"
        assert speed[r.t >= 1.0].max() < REST, f"{where}: {speed[r.t >= 1.0].max():.4f} rad/s 1 s after the stop"


def test_the_diagonal_brake_of_before_spins_the_aligned_panda_up_and_the_full_inertia_does_not():
    """The contrast that makes the test above mean something: at #36's posture the diagonal's rates,
    eig(M⁻¹ diag M)/T, reach ~64/T, far past what a 1 ms loop renders; the full M's are 1/T in every direction."""
    from hic_controller.brake import SafeStopBrake

    q, _ = PANDA_FAILED
    robot = load_robot("panda")
    M = SafeStopBrake(robot).inertia(q)
    rates = np.linalg.eigvals(np.linalg.solve(M, np.diag(np.diag(M)))).real
    assert rates.max() > 50.0, rates  # the diagonal brake: 50 × faster than designed in one direction
    np.testing.assert_allclose(np.linalg.solve(M, M), np.eye(7), atol=1e-9)


def test_a_loop_whose_commands_act_late_gets_a_slower_brake():
    """T ≥ 8 × the measured lag (the state's age + half the interval): 5 periods of delay at 1 ms make T ≥ 44 ms."""
    r = braked_from("panda", *PANDA_FAILED, delay=5, duration=0.05)
    assert r.runaway
    from hic_controller.brake import LAG_FACTOR, SafeStopBrake

    b = SafeStopBrake(load_robot("panda"))
    b.start(0.0, PANDA_FAILED[0], lag=6e-3)
    assert b.T == pytest.approx(LAG_FACTOR * 6e-3)
    b.start(0.0, PANDA_FAILED[0], lag=1e-3)
    assert b.T == pytest.approx(0.02)  # the configured time constant where the loop is fast enough


def test_the_brakes_velocity_decays_as_its_exponential_target_without_a_rate_limit():
    """Analytic response: with the model's own plant and no limits, θ̇(t) = θ̇_stop e^(−t/T) within 2 % of θ̇_stop
    at every sample of the first 5 T (T = 20 ms: the loop's lag is 1 ms)."""
    q0, v0 = PANDA_FAILED
    ctrl = build_controller(load_robot("panda"), {**params("panda.yaml"), "max_effort_rate": [],
                                                   "effort_limits": [1e4] * 7, "max_joint_velocity": 0.5})
    r = run_closed_loop(ctrl, load_robot("panda"), q0, 0.1, DT, lambda t: np.zeros(6), v0=v0, stop_on_runaway=False)
    assert r.runaway_time == 0.0
    T = 0.02
    target = v0[None, :] * np.exp(-r.t / T)[:, None]
    err = np.abs(r.v - target).max(axis=0) / np.abs(v0).max()
    assert err.max() < 0.02, err


def test_the_step_limit_along_the_direction_keeps_the_direction():
    from hic_controller.safety import limit_rate, limit_rate_along

    prev, want, step = np.zeros(3), np.array([10.0, 1.0, -2.0]), np.full(3, 1.0)
    along, cut = limit_rate_along(want, prev, step)
    assert cut and np.abs(along).max() == pytest.approx(1.0)
    np.testing.assert_allclose(along / np.linalg.norm(along), want / np.linalg.norm(want))
    apart, _ = limit_rate(want, prev, step)  # joint by joint: [1, 1, -1], another direction
    assert abs(apart @ want / np.linalg.norm(apart) / np.linalg.norm(want)) < 0.99


def test_the_loops_lag_is_a_high_quantile_of_age_plus_half_the_interval_not_its_rare_pause():
    from hic_controller.brake import LoopLag

    lag = LoopLag(keep=100)
    assert lag.estimate() == 0.0
    for k in range(100):
        lag.observe(1e-3, 2e-3 if k % 2 else 0.0)
    lag.observe(0.5)  # one long pause among the last 100
    assert lag.estimate() == pytest.approx(2.5e-3)  # age 2 ms + half of 1 ms
    lag.observe(float("nan"))
    lag.observe(-1.0)  # not an interval: not counted
    assert lag.count == 100
