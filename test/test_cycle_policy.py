"""One cycle policy (hic_controller.cycle): the controller node, the offline loop and ``hic check`` agree cycle by
cycle on a run that goes wrong twice — an input goes stale (efforts zeroed), then the free arm runs away (the
stop latches the brake until the end); the run's summary tells what the arm did and when it stopped."""

from __future__ import annotations

import pathlib
import re
import subprocess

import numpy as np
import pytest
import yaml

from hic_common.testing import PYTHON

ROOT = pathlib.Path(__file__).resolve().parents[1]
HIC = [PYTHON, "-m", "hic_tools.cli"]
PUSH = np.array([-4.0, 4.0, 0.0, 0.0, 0.0, 0.0])  # [N] at the hand from 0.1 s


def config(tmp: pathlib.Path) -> pathlib.Path:
    """The elbow-point arm pushed at the hand; the point's sensor topic has no publisher, so its input is stale
    input_timeout (0.2 s) after the first state; under zero efforts (stale_action zero: the default brake would
    hold the arm) the push spins the arm past 2.5 rad/s."""
    cfg = yaml.safe_load((ROOT / "config" / "paper_elbow.yaml").read_text())
    del cfg["elbow/hic_disturbance"]
    cfg["hic_disturbance"] = {"ros__parameters": {"profile": "step", "force": PUSH[:3].tolist(), "start_time": 0.1}}
    cfg["hic_sim"]["ros__parameters"]["duration"] = 0.8
    cfg["hic_controller"]["ros__parameters"].update(point_wrench_topics=["/nobody/wrench"], input_timeout=0.2,
                                                   max_joint_velocity=2.5, stale_action="zero")
    path = tmp / "stale_then_runaway.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def test_node_offline_loop_and_check_agree_through_a_stale_input_and_a_runaway(tmp_path):
    from hic_common.bag import read_messages
    from hic_common.model import load_robot
    from hic_controller.parameters import SCHEMA, build_controller
    from hic_sim.offline import run_closed_loop
    from hic_tools.bags.check import check_bag

    cfg_path = config(tmp_path)
    bag = tmp_path / "bag"
    r = subprocess.run([*HIC, "run", str(cfg_path), "--quiet", "--bag", str(bag), "--logdir", str(tmp_path / "logs")],
                       capture_output=True, text=True, timeout=300)
    assert "input stale" in r.stdout and "runaway stopped" in r.stdout, r.stdout + r.stderr
    msgs = list(read_messages(bag, ["/joint_states", "/effort_controller/commands", "/hic_controller/status"]))
    q_node = np.array([m.position for t, _ty, _lt, m in msgs if t == "/joint_states"])
    tau_node = np.array([m.data for t, _ty, _lt, m in msgs if t == "/effort_controller/commands"])
    status = [m for t, _ty, _lt, m in msgs if t == "/hic_controller/status"]
    stale_at = [s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in status if s.input_stale]
    stop_at = [s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in status if s.runaway_stopped]
    # the node's story: stale from input_timeout after the first state, then the runaway, latched to the end
    # (when: the node's clock, sim time from /clock, decides; on a loaded machine /clock lags the states a little)
    assert stale_at and 0.2 - 0.0015 <= stale_at[0] <= 0.3, stale_at[:3]
    assert stop_at and stale_at[0] < stop_at[0] < 0.8 and status[-1].runaway_stopped
    assert len(q_node) == len(tau_node) == 801

    cfg = yaml.safe_load(cfg_path.read_text())
    params = {k: v for k, v in cfg["hic_controller"]["ros__parameters"].items() if k in SCHEMA.by_name}
    q0 = np.array(cfg["hic_sim"]["ros__parameters"]["initial_positions"])
    stale = {round(t * 1000) for t in stale_at}  # the node measures staleness on its clock; the loop is told
    off = run_closed_loop(build_controller(load_robot("planar4"), params), load_robot("planar4"), q0, 0.8, 1e-3,
                          lambda t: PUSH * (t >= 0.1 - 1e-9), stale=lambda t: round(t * 1000) in stale,
                          stop_on_runaway=False)
    assert off.runaway and abs(off.runaway_time - stop_at[0]) < 1e-9, (off.runaway_time, stop_at[0])
    np.testing.assert_allclose(off.tau, tau_node, rtol=0, atol=1e-9)  # every command, the zeros included
    np.testing.assert_allclose(off.q, q_node, rtol=0, atol=1e-9)
    stop = int(round(stop_at[0] * 1000))
    assert not off.tau[int(round(stale_at[0] * 1000)):stop].any()  # stale: zero (no rate limit here) until the stop
    assert off.tau[stop + 1:].any()  # then the brake (safe_stop brake), in the node and the offline loop alike
    assert np.abs(off.v[-1]).max() < np.abs(off.v[stop]).max() / 10.0  # it brakes the arm the push spun up
    # the run's summary tells what the arm did, to the end (not the last good cycle's numbers), and the stop
    motion = np.abs(q_node - q_node[0]).max(axis=0)  # the joint states it saw (the status's first cycle's θ)
    said = re.search(r"largest joint motion +\[([^\]]*)\] rad", r.stdout)
    assert said and np.allclose([float(x) for x in said.group(1).split(",")], motion, atol=1e-4), r.stdout
    assert re.search(rf"safe stop +at t = {stop_at[0]:.3f} s \(joint speed", r.stdout), r.stdout
    assert status[-1].safe_stop == "holding" or status[-1].safe_stop == "braking"
    assert status[-1].safe_stop_max_speed == pytest.approx(np.abs(off.v[stop:]).max(), abs=1e-9)

    res = check_bag(bag)
    assert res.cycles == 801 and res.skipped == 0, res  # the stale and the stopped cycles replayed too
    assert res.max_diff <= 1e-9, res.where
