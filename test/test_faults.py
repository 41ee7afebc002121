"""Nothing silent: each fault a new user meets gives a named error (exit 2) or a handled, flagged fault.

One case per fault, each asserting the message a user reads and the exit code.
"""

from __future__ import annotations

import os
import pathlib
import subprocess
import textwrap

import numpy as np
import pytest
import yaml

from hic_common.testing import PYTHON, wait_for

ROOT = pathlib.Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "paper_4link.yaml"
HIC = [PYTHON, "-m", "hic_tools.cli"]


def hic(*args: str, timeout: float = 120, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([*HIC, *args], capture_output=True, text=True, timeout=timeout, env=env)


def paper_with(tmp: pathlib.Path, edit) -> pathlib.Path:
    cfg = yaml.safe_load(CONFIG.read_text())
    edit(cfg)
    path = tmp / "config.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


# ------------------------------------------------------------------ configs: refused before anything starts
@pytest.mark.parametrize("edit,message", [
    (lambda c: c["hic_controller"]["ros__parameters"].update(ee_stifness=[5000.0, 5000.0]),
     "[hic_controller] ee_stifness: node 'hic_controller' has no parameter 'ee_stifness' (did you mean "
     "'ee_stiffness'"),
    (lambda c: c.update(hic_controler=c.pop("hic_controller")),
     "section 'hic_controler' names no hic node (did you mean 'hic_controller'"),
    (lambda c: c["hic_sim"]["ros__parameters"].update(dt="fast"), "[hic_sim] dt: expected a number, got 'fast'"),
    (lambda c: c["hic_sim"]["ros__parameters"].update(integrator="rk45"),
     "[hic_sim] integrator: 'rk45' is not one of ['rk4', 'euler']"),
    (lambda c: c.update({"/**": {"ros__parameters": {"duration": 1.0}}}),
     "the '/**' section sets 'duration' for every node"),
])
def test_a_bad_config_is_refused_before_anything_starts(tmp_path, edit, message):
    r = hic("run", str(paper_with(tmp_path, edit)), "--logdir", str(tmp_path / "logs"))
    assert r.returncode == 2, r.stdout + r.stderr
    assert message in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "logs" / "hic_sim.log").exists()  # nothing was started


def test_a_typo_in_a_p_override_is_refused():
    r = hic("run", str(CONFIG), "-p", "hic_controller.ee_stifness:=[1.0, 1.0]")
    assert r.returncode == 2
    assert "-p hic_controller.ee_stifness:=[1.0, 1.0]: ee_stifness: node 'hic_controller' has no parameter" \
           " 'ee_stifness' (did you mean 'ee_stiffness'" in r.stderr, r.stderr


def test_a_yaml_syntax_error_names_file_line_and_column(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("hic_sim:\n  ros__parameters:\n    dt: [0.001\n")
    r = hic("run", str(bad))
    assert r.returncode == 2
    assert f"{bad}:4:1: YAML error" in r.stderr and "expected ',' or ']'" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_an_integer_in_a_double_array_is_the_double_it_means(tmp_path):
    path = tmp_path / "ints.yaml"
    path.write_text(CONFIG.read_text().replace("joint_inertia: [0.1, 0.01, 0.1, 0.01]",
                                               "joint_inertia: [0.1, 0.01, 0.1, 0.01]\n    input_timeout: 1")
                    .replace("duration: 2.0", "duration: 0.2\n    initial_positions_by_name: {joint3: 0}"))
    r = hic("run", str(path), "--quiet", "--logdir", str(tmp_path / "logs"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "result                ok" in r.stdout
    # as ros2 run would start it, the node itself says why rcl cannot read such a file (exit 2, no traceback)
    from ament_index_python.packages import get_package_prefix

    mixed = tmp_path / "mixed.yaml"
    mixed.write_text("hic_sim:\n  ros__parameters:\n    initial_positions: [1.57, -0.78, 0, -0.78]\n")
    exe = pathlib.Path(get_package_prefix("hic_sim")) / "lib" / "hic_sim" / "hic_sim"
    r = subprocess.run([str(exe), "--ros-args", "--params-file", str(mixed)], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2 and "write 0.0, not 0" in r.stdout and "Traceback" not in r.stdout + r.stderr


def test_a_node_refuses_an_undeclared_override_as_ros2_run_starts_it():
    from ament_index_python.packages import get_package_prefix

    exe = pathlib.Path(get_package_prefix("hic_controller")) / "lib" / "hic_controller" / "hic_controller"
    r = subprocess.run([str(exe), "--ros-args", "--params-file", str(CONFIG), "-p", "ee_stifness:=[1.0, 1.0]"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "hic_controller: ee_stifness: node 'hic_controller' has no parameter 'ee_stifness' (did you mean " \
           "'ee_stiffness'" in r.stdout, r.stdout


# ------------------------------------------------------------------ runs isolated from each other
def test_a_second_run_on_the_same_domain_refuses_and_one_on_its_own_domain_runs(tmp_path):
    first = subprocess.Popen([*HIC, "run", str(CONFIG), "--duration", "1000", "--quiet", "--logdir",
                              str(tmp_path / "first")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        log = tmp_path / "first" / "hic_sim.log"
        wait_for(lambda: log.exists() and "step 0" in log.read_text(), timeout=60, what="the first run to step")
        second = hic("run", str(CONFIG), "--duration", "0.2", "--logdir", str(tmp_path / "second"))
        assert second.returncode == 2, second.stdout + second.stderr
        domain = os.environ.get("ROS_DOMAIN_ID", "0")
        assert f"another hic system is running on ROS_DOMAIN_ID={domain}" in second.stderr, second.stderr
        assert any(what in second.stderr for what in ("publisher(s) on /clock", "node /hic_sim",
                                                      "node /hic_controller")), second.stderr
        assert "--domain auto" in second.stderr
        assert not (tmp_path / "second" / "hic_sim.log").exists()
        third = hic("run", str(CONFIG), "--duration", "0.2", "--quiet", "--domain", "auto", "--logdir",
                    str(tmp_path / "third"))
        assert third.returncode == 0, third.stdout + third.stderr
        assert "hic run: ROS_DOMAIN_ID=" in third.stdout and "result                ok" in third.stdout
        auto = int(third.stdout.split("ROS_DOMAIN_ID=", 1)[1].split()[0])
        assert auto != int(domain)
    finally:
        first.terminate()
        first.communicate(timeout=60)
    assert first.returncode == 130  # ended by the signal, every node with it


STRAY = textwrap.dedent("""
    import sys, time, rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    rclpy.init()
    n = Node("stray_publisher")
    js = n.create_publisher(JointState, "/joint_states", 10)
    cmd = n.create_publisher(Float64MultiArray, "/effort_controller/commands", 10)
    end = time.monotonic() + float(sys.argv[1])
    while time.monotonic() < end:
        m = JointState(name=["joint1", "joint2", "joint3", "joint4"], position=[0.0] * 4, velocity=[0.0] * 4)
        m.header.stamp.sec = 999
        js.publish(m)
        cmd.publish(Float64MultiArray(data=[50.0, 0.0, 0.0, 0.0]))
        rclpy.spin_once(n, timeout_sec=0.01)
""")


def test_an_intruder_is_named_and_its_commands_are_not_stepped_on(tmp_path, spawn):
    """A script publishing JointStates and efforts into a lockstep run: the controller flags 'intruder'
    (more than one publisher on /joint_states), the sim names the extra publisher on its commands and steps
    on none of the intruder's efforts: the run equals the offline loop all the same."""
    from hic_tools.bag import read_messages

    cfg = paper_with(tmp_path, lambda c: c["hic_sim"]["ros__parameters"].update(duration=1.0))
    run = subprocess.Popen([*HIC, "run", str(cfg), "--quiet", "--bag", str(tmp_path / "bag"), "--logdir",
                            str(tmp_path / "logs")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log = tmp_path / "logs" / "hic_sim.log"
    wait_for(lambda: log.exists() and "step 0" in log.read_text(), timeout=60, what="the run to step")
    spawn([PYTHON, "-c", STRAY, "30"])
    out, err = run.communicate(timeout=120)
    assert run.returncode in (0, 1), out + err
    sim_log = log.read_text()
    assert "publishers on /effort_controller/commands (expected 1, its controller)" in sim_log, sim_log
    assert "not stepped on" in sim_log
    assert "intruder" in out, out  # in the controller's faults seen
    # what the sim simulated is the paper's run, the intruder's 50 N·m never applied
    q = np.array([m.position for _t, _ty, _lt, m in read_messages(tmp_path / "bag", ["/joint_states"])
                  if m.header.stamp.sec != 999])
    from hic_common.model import load_robot
    from hic_controller.law import HicGains, HicLaw
    from hic_sim.disturbance import Disturbance
    from hic_sim.offline import run_closed_loop

    off = run_closed_loop(HicLaw(load_robot("planar4"), HicGains.paper()), load_robot("planar4"),
                          np.array([np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4]), 1.0, 1e-3,
                          Disturbance("step", force=(-15.0, 15.0, 0.0), start_time=0.1))
    assert len(q) >= len(off.q) - 1
    np.testing.assert_allclose(q[:len(off.q)], off.q[:len(q)], rtol=0, atol=1e-9)
