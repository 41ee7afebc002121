"""The safe stop's brake in closed loop (the offline loop, the Pinocchio plant): after a runaway the joints come to
rest within a second and are held there; an arm under gravity does not sag; safe_stop zero is as before; a stale
input brakes the same way until it is fresh again (stale_action brake)."""

from __future__ import annotations

import pathlib

import numpy as np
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
