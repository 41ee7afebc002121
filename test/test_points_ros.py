"""Impedance points over ROS (config/paper_elbow.yaml): the elbow pushed by a second disturbance, sensed by an F/T
sensor at the link or through the external joint torques; lockstep equals the offline loop step for step."""

from __future__ import annotations

import pathlib
import subprocess

import numpy as np
import pytest
import yaml

from hic_common.testing import PYTHON
from hic_tools.bags.check import check_bag

ROOT = pathlib.Path(__file__).resolve().parents[1]
HIC = [PYTHON, "-m", "hic_tools.cli"]
CONFIG = ROOT / "config" / "paper_elbow.yaml"


def config_with(tmp: pathlib.Path, source: str, hand: bool) -> pathlib.Path:
    cfg = yaml.safe_load(CONFIG.read_text())
    cfg["hic_controller"]["ros__parameters"]["point_force_source"] = source
    if hand:  # the paper's push at the hand as well: two disturbance nodes at once
        cfg["hic_disturbance"] = {"ros__parameters": {"profile": "step", "force": [-15.0, 15.0, 0.0],
                                                      "start_time": 0.1}}
    cfg["hic_sim"]["ros__parameters"]["duration"] = 0.8
    path = tmp / "elbow.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


@pytest.mark.parametrize("source,hand", [("wrench", False), ("joint_torques", True)])
def test_elbow_point_over_ros_equals_the_offline_loop(tmp_path, source, hand):
    from hic_common.bag import read_messages
    from hic_common.model import load_robot
    from hic_controller.parameters import SCHEMA, build_controller
    from hic_sim.offline import run_closed_loop

    config = config_with(tmp_path, source, hand)
    bag = tmp_path / "bag"
    r = subprocess.run([*HIC, "run", str(config), "--quiet", "--bag", str(bag), "--logdir", str(tmp_path / "logs")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "result                ok" in r.stdout, r.stdout + r.stderr
    cfg = yaml.safe_load(config.read_text())
    params = {k: v for k, v in cfg["hic_controller"]["ros__parameters"].items() if k in SCHEMA.by_name}
    ctrl = build_controller(load_robot("planar4"), params)
    f_el = np.array([10.0, -10.0, 0, 0, 0, 0])
    f_hand = np.array([-15.0, 15.0, 0, 0, 0, 0]) if hand else np.zeros(6)
    q0 = np.array(cfg["hic_sim"]["ros__parameters"]["initial_positions"])
    off = run_closed_loop(ctrl, load_robot("planar4"), q0, 0.8, 1e-3, lambda t: f_hand * (t >= 0.1 - 1e-9),
                          frame_wrenches=lambda t: [("link2_tip", f_el * (t >= 0.1 - 1e-9))], point_source=source)
    msgs = list(read_messages(bag, ["/joint_states", "/hic_controller/status"]))
    q = np.array([m.position for t, _ty, _lt, m in msgs if t == "/joint_states"])
    np.testing.assert_allclose(q, off.q, rtol=0, atol=1e-12)
    status = [m for t, _ty, _lt, m in msgs if t == "/hic_controller/status"]
    assert list(status[-1].point_names) == ["elbow"] and list(status[-1].point_dims) == [2]
    pdx = np.array([s.point_error for s in status])
    np.testing.assert_allclose(pdx, off.extra["point_dX"], rtol=0, atol=1e-12)
    assert np.abs(pdx[-1] - f_el[:2] / 400.0).max() < 2e-4  # the elbow near F/Kp (its step response at 0.7 s)
    force = np.array([s.point_force for s in status])
    assert np.abs(force[-1] - f_el[:2]).max() < 1e-6  # sensed (or estimated from the joint torques) exactly
    if not hand:
        assert max(np.abs(s.ee_error).max() for s in status) <= 1e-4  # the hand holds: within 0.1 mm
    assert max(s.nullspace_leak for s in status) <= 1e-9
    chk = check_bag(bag)  # what `hic check` computes, in this process (test_bags runs the command)
    assert chk.cycles > 0 and chk.max_diff == 0.0, chk
    # hic plot: the point against its own target impedance (the closed form from the bag's parameters)
    from hic_tools.bags.plot import load_run, plot_runs, point_analytic

    run = load_run(bag)
    target = point_analytic(run)
    assert target is not None and np.abs(run.point_dX - target).max() <= 1.5e-4
    titles = plot_runs([run], tmp_path / "fig.png")
    assert any("(d) impedance points, controlled (HIC)" in t and "elbow: 2 of 2" in t for t in titles), titles
    assert (tmp_path / "fig.png").stat().st_size > 10_000


def test_bad_point_parameters_refused_at_start_with_the_reason(tmp_path):
    cfg = yaml.safe_load(CONFIG.read_text())
    cfg["hic_controller"]["ros__parameters"]["point_stiffness"] = [400.0]
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(cfg))
    r = subprocess.run([*HIC, "run", str(path), "--quiet", "--logdir", str(tmp_path / "logs")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode != 0
    assert "point_stiffness: expected 2 values" in r.stdout + r.stderr


def test_demo_multipoint_writes_both_bags_and_the_figure(tmp_path):
    r = subprocess.run([*HIC, "demo", "--multipoint", "--duration", "0.6", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    for name in ("elbow_impedance", "elbow_hic"):
        assert (tmp_path / name / "metadata.yaml").exists()
    assert (tmp_path / "elbow_figures.png").stat().st_size > 10_000
    rows = {line.split()[0]: line.split() for line in r.stdout.splitlines() if line.startswith(("hic ", "impedance "))}
    # the last column: the points' largest distance from their own target impedance [mm]
    assert float(rows["hic"][-1]) < 0.15 and float(rows["impedance"][-1]) > 10.0, r.stdout


@pytest.mark.parametrize("source", ["wrench", "joint_torques"])
def test_two_arms_a_point_on_one_reads_its_own_namespaced_sensor(tmp_path, source):
    """Baxter's two arms (config/baxter_dual.yaml), an elbow point on the left one and a third disturbance
    pushing that elbow: the simulator publishes the link's sensor (or the left arm's external joint torques) in
    the left arm's namespace, where the controller's default topics are; the controller senses the push exactly,
    the left hand holds, and hic check replays the namespaced sensor."""
    from hic_common.bag import read_messages

    cfg = yaml.safe_load((ROOT / "config" / "baxter_dual.yaml").read_text())
    sim = cfg["hic_sim"]["ros__parameters"]
    sim.update(duration=0.6, wrench_topics=["/left_elbow/external_wrench"], ft_frames=["left_lower_elbow"],
               publish_external_torques=True)
    cfg["left_arm/hic_controller"]["ros__parameters"].update(
        points=["elbow"], point_frames=["left_lower_elbow"], point_tasks=["position"], point_inertia=[1.0] * 3,
        point_stiffness=[200.0] * 3, point_force_source=source)
    cfg.pop("left_arm/hic_disturbance")  # the left hand unpushed: it should not move at all
    cfg["left_elbow/hic_disturbance"] = {"ros__parameters": {"profile": "step", "force": [0.0, 5.0, 0.0],
                                                             "start_time": 0.1, "apply_frame": "left_lower_elbow"}}
    path = tmp_path / "dual.yaml"
    path.write_text(yaml.safe_dump(cfg))
    bag = tmp_path / "bag"
    r = subprocess.run([*HIC, "run", str(path), "--quiet", "--bag", str(bag), "--logdir", str(tmp_path / "logs")],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and "input stale" not in r.stdout, r.stdout + r.stderr
    status = [m for _t, _ty, _lt, m in read_messages(bag, ["/left_arm/hic_controller/status"])]
    assert list(status[-1].point_names) == ["elbow"]
    np.testing.assert_allclose(status[-1].point_force, [0.0, 5.0, 0.0], atol=1e-6)
    assert max(np.abs(s.ee_error).max() for s in status if len(s.ee_error)) <= 1e-4  # the left hand holds
    chk = check_bag(bag, controller="left_arm/hic_controller")
    assert chk.cycles > 0 and chk.max_diff == 0.0, chk
