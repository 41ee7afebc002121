"""The safe stop's brake in closed loop (the offline loop, the Pinocchio plant): after a runaway the joints come to
rest within a second and are held there; an arm under gravity does not sag; safe_stop zero is as before."""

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
