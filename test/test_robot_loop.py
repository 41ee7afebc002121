"""One loop, one process (hic_robot, `hic run --one-process`): the same run as the DDS system in lockstep, its
bag every cycle (hic check 0 N·m, hic plot), live gains through `hic param` on the loop's node."""

from __future__ import annotations

import pathlib
import subprocess

import numpy as np
import pytest

from hic_common.testing import PYTHON, wait_for
from hic_tools.bags.check import check_bag

ROOT = pathlib.Path(__file__).resolve().parents[1]
HIC = [PYTHON, "-m", "hic_tools.cli"]


def hic(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([*HIC, *args], capture_output=True, text=True, timeout=timeout)


def bag_series(bag: pathlib.Path, effort_topic: str = "/effort_controller/commands"):
    from hic_common.bag import read_messages

    msgs = list(read_messages(bag, ["/joint_states", effort_topic]))
    q = np.array([m.position for t, _ty, _lt, m in msgs if t == "/joint_states"])
    tau = np.array([m.data for t, _ty, _lt, m in msgs if t == effort_topic])
    return q, tau


@pytest.mark.parametrize("config,duration", [("paper_4link.yaml", "0.6"), ("panda.yaml", "0.3"),
                                             ("paper_elbow.yaml", "0.4")])
def test_one_process_run_equals_the_dds_lockstep_run(tmp_path, config, duration):
    cfg = str(ROOT / "config" / config)
    dds = hic("run", cfg, "--duration", duration, "--quiet", "--bag", str(tmp_path / "dds"),
              "--logdir", str(tmp_path / "dds_logs"))
    assert dds.returncode == 0, dds.stdout + dds.stderr
    one = hic("run", cfg, "--duration", duration, "--quiet", "--one-process", "--bag", str(tmp_path / "one"),
              "--logdir", str(tmp_path / "one_logs"))
    assert one.returncode == 0 and "result                ok" in one.stdout, one.stdout + one.stderr
    q_dds, tau_dds = bag_series(tmp_path / "dds")
    q_one, tau_one = bag_series(tmp_path / "one")
    n = int(round(float(duration) / 1e-3)) + 1
    assert len(q_one) == len(tau_one) == n, (len(q_one), len(tau_one))  # every cycle, once
    assert len(q_dds) == n
    np.testing.assert_allclose(q_one, q_dds, rtol=0, atol=1e-9)
    np.testing.assert_allclose(tau_one, tau_dds, rtol=0, atol=1e-9)
    assert np.abs(q_one[-1] - q_one[0]).max() > 1e-3  # the push moved the arm: the comparison means something


def test_the_mujoco_engine_in_the_loop_presses_the_table_as_the_dds_lockstep_run(tmp_path):
    """config/panda_table.yaml (hic_sim.engine mujoco, a table under the hand, the target 2 cm into it) as one
    process: the loop steps MuJoCo and its hand sensor reads the table's contact of the state it gives, as the
    simulator node's F/T topic does; the run equals the DDS lockstep run command for command, through the touch."""
    from hic_common.bag import read_messages

    cfg = str(ROOT / "config" / "panda_table.yaml")
    runs = {}
    for name, extra in (("dds", []), ("one", ["--one-process"])):
        r = hic("run", cfg, "--duration", "0.5", "--quiet", *extra, "--bag", str(tmp_path / name),
                "--logdir", str(tmp_path / f"{name}_logs"))
        assert r.returncode == 0 and "result                ok" in r.stdout, r.stdout + r.stderr
        fz = np.array([m.wrench.force.z for _t, _ty, _lt, m in read_messages(tmp_path / name, ["/ft_sensor/wrench"])])
        runs[name] = (*bag_series(tmp_path / name), fz)
    assert "interface mujoco: MuJoCo" in (tmp_path / "one_logs" / "hic_robot.log").read_text()
    (q_dds, tau_dds, fz_dds), (q_one, tau_one, fz_one) = runs["dds"], runs["one"]
    assert len(q_one) == len(tau_one) == len(fz_one) == 501 and len(q_dds) == 501
    np.testing.assert_allclose(fz_one, fz_dds, rtol=0, atol=1e-6)
    np.testing.assert_allclose(q_one, q_dds, rtol=0, atol=1e-9)
    np.testing.assert_allclose(tau_one, tau_dds, rtol=0, atol=1e-9)
    touched = np.flatnonzero(fz_one > 1.0)
    assert touched.size > 100 and fz_one[:touched[0]].max() == 0.0  # free, then the table pushes the hand up
    assert 5.0 < fz_one[-1] < 40.0, fz_one[-1]  # pressing: Ke_z 400 N/m × (the 2 cm depth − the pad's give)


@pytest.mark.solo  # a realtime run of the loop
def test_the_loops_bag_holds_every_cycle_checks_to_zero_and_plots(tmp_path):
    bag = tmp_path / "bag"
    r = hic("run", str(ROOT / "config" / "paper_4link.yaml"), "--duration", "1.0", "--quiet", "--one-process",
            "--bag", str(bag), "--logdir", str(tmp_path / "logs"), "-p", "hic_sim.clock_mode:=realtime",
            "-p", "hic_robot.publish_every:=5")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "publish_every: 5" in (tmp_path / "logs" / "one_process.yaml").read_text()  # the loop's own -p
    log = (tmp_path / "logs" / "hic_robot.log").read_text()
    assert "every cycle written (1001)" in log, log  # the writer's count against the loop's own
    q, tau = bag_series(bag)
    assert len(q) == len(tau) == 1001
    chk = check_bag(bag, controller="hic_robot")  # what `hic check` computes, here (test_bags runs the command)
    assert chk.cycles == 1001 and chk.max_diff == 0.0, chk
    from hic_tools.bags.plot import load_run, plot_runs

    run = load_run(bag, "hic_robot")
    assert run.robot is not None and len(run.dX) == 1001 and np.abs(run.force).max() > 14.0  # the push, recorded
    plot_runs([run], tmp_path / "fig.png")
    assert (tmp_path / "fig.png").stat().st_size > 10_000


@pytest.mark.solo  # a realtime run of the loop
def test_hic_param_set_on_the_loops_node_is_taken_ramped_and_moves_the_compliance(tmp_path, spawn):
    """Realtime, 6 s: once the node is up, ee_stiffness 100 -> 200 N/m (ramped over 0.5 s): the hand settles at
    F/K = 75 mm per axis instead of 150, and the bag's statuses say the change was in force."""
    bag = tmp_path / "bag"
    run = spawn([*HIC, "run", str(ROOT / "config" / "paper_4link.yaml"), "--duration", "6", "--quiet",
                 "--one-process", "--bag", str(bag), "--logdir", str(tmp_path / "logs"),
                 "-p", "hic_sim.clock_mode:=realtime", "-p", "hic_controller.gain_ramp_time:=0.5"])
    log = tmp_path / "logs" / "hic_robot.log"
    wait_for(lambda: log.exists() and "recording" in log.read_text() or run.poll() is not None, timeout=60,
             what="the loop's node")
    r = hic("param", "set", "hic_robot", "ee_stiffness", "[200, 200]", timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    assert run.wait(timeout=120) == 0
    from hic_common.bag import read_messages

    status = [m for t, _ty, _lt, m in read_messages(bag, ["/hic_robot/status"])]
    assert status[0].parameter_revision == 0 and status[-1].parameter_revision == 1
    assert any(s.gain_ramp_active for s in status)
    assert np.abs(np.abs(status[-1].ee_error) - 0.075).max() < 2e-3, list(status[-1].ee_error)
    chk = check_bag(bag, controller="hic_robot")  # the change replayed where the loop applied it
    assert chk.cycles == 6001 and chk.max_diff <= 1e-9, chk


@pytest.mark.solo  # a realtime run of the loop
def test_targets_reach_the_loop_between_cycles_and_a_bad_one_is_refused(tmp_path, spawn, rclpy_context):
    """The controller's target topics on the loop's node: a pose 5 cm away moves X_d through the limiter (the
    hand follows), a NaN pose is refused (input_rejected in the bag's statuses) and changes nothing."""
    from geometry_msgs.msg import PoseStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from hic_common.bag import read_messages

    bag = tmp_path / "bag"
    run = spawn([*HIC, "run", str(ROOT / "config" / "paper_4link.yaml"), "--duration", "4", "--quiet",
                 "--one-process", "--bag", str(bag), "--logdir", str(tmp_path / "logs"),
                 "-p", "hic_sim.clock_mode:=realtime", "-p", "hic_disturbance.profile:=none"])
    node = Node("test_targets", context=rclpy_context)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    states: list = []
    node.create_subscription(JointState, "/joint_states", states.append, 10)
    pub = node.create_publisher(PoseStamped, "/hic_robot/target_pose", 10)
    try:
        wait_for(lambda: bool(states) and pub.get_subscription_count() > 0, timeout=60,
                 spin=lambda: ex.spin_once(timeout_sec=0.05), what="the loop's joint states and its target topic")
        bad = PoseStamped()
        bad.pose.position.x = float("nan")
        pub.publish(bad)
        from hic_common.model import load_robot

        robot = load_robot("planar4")
        hand = robot.frame_pose(robot.default_q)[0]  # the paper's posture's hand [m]
        good = PoseStamped()
        good.pose.position.x, good.pose.position.y = hand[0] - 0.05, hand[1] + 0.05
        good.pose.orientation.w = 1.0
        pub.publish(good)
        assert run.wait(timeout=120) == 0
    finally:
        ex.shutdown()
        node.destroy_node()
    status = [m for t, _ty, _lt, m in read_messages(bag, ["/hic_robot/status"])]
    assert any(s.input_rejected for s in status) and "input rejected" in status[-1].faults_seen
    assert any(s.target_moving for s in status) and not status[-1].target_moving
    assert np.abs(np.array(status[-1].ee_error)).max() < 2e-3  # the hand on the moved target (held there)
    q = np.array([m.position for t, _ty, _lt, m in read_messages(bag, ["/joint_states"])])
    assert np.abs(q[-1] - q[0]).max() > 0.02  # the arm went to it


def test_hic_view_plays_the_loops_bag_as_it_plays_a_dds_runs(tmp_path):
    """The elbow demo in one process: the view's bag source finds the loop's controller (/hic_robot) and, at
    t = 1 s, shows the elbow 25 mm per axis from its target (F/Kp of the 10 N push), the push on it, rank 2 — the
    same frame as the DDS run's bag gives (src/hic_tools/test/test_view.py)."""
    from hic_tools.view.bags import BagSource

    bag = tmp_path / "bag"
    r = hic("run", str(ROOT / "config" / "paper_elbow.yaml"), "--duration", "1.2", "--quiet", "--one-process",
            "--bag", str(bag), "--logdir", str(tmp_path / "logs"))
    assert r.returncode == 0, r.stdout + r.stderr
    src = BagSource(bag)
    assert src.key == "hic_robot"
    (m,) = src.frame(1.0).points
    assert m.name == "elbow" and m.rank == 2
    np.testing.assert_allclose(m.position[:2] - m.target[:2], [0.025, -0.025], atol=5e-4)
    np.testing.assert_allclose(m.force, [10.0, -10.0, 0.0], atol=1e-9)


@pytest.mark.solo  # a realtime run of the loop
def test_a_wrench_topic_that_stops_is_a_stale_input_on_the_loop(tmp_path, spawn, rclpy_context):
    """wrench_source topic: one /external_wrench, then none: after input_timeout (0.2 s) the loop's cycles are
    stale (input_stale in the bag's statuses, said once) and their efforts zero (stale_action zero; the default
    brake is test_brake's)."""
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from hic_common.bag import read_messages

    bag = tmp_path / "bag"
    run = spawn([*HIC, "run", str(ROOT / "config" / "paper_4link.yaml"), "--duration", "3", "--quiet",
                 "--one-process", "--bag", str(bag), "--logdir", str(tmp_path / "logs"),
                 "-p", "hic_sim.clock_mode:=realtime", "-p", "hic_robot.wrench_source:=topic",
                 "-p", "hic_controller.input_timeout:=0.2", "-p", "hic_controller.stale_action:=zero"])
    node = Node("test_wrench", context=rclpy_context)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    states: list = []
    node.create_subscription(JointState, "/joint_states", states.append, 10)
    pub = node.create_publisher(WrenchStamped, "/external_wrench", 10)
    try:
        wait_for(lambda: bool(states) and pub.get_subscription_count() > 0, timeout=60,
                 spin=lambda: ex.spin_once(timeout_sec=0.05), what="the loop's joint states and its wrench topic")
        w = WrenchStamped()
        w.wrench.force.x = 5.0
        pub.publish(w)
        assert run.wait(timeout=120) == 0
    finally:
        ex.shutdown()
        node.destroy_node()
    status = [m for t, _ty, _lt, m in read_messages(bag, ["/hic_robot/status"])]
    got = [i for i, s in enumerate(status) if abs(s.f_ext[0] - 5.0) < 1e-9] if status[0].f_ext else []
    assert got, "the one wrench never reached the loop"
    stale = [i for i, s in enumerate(status) if s.input_stale]
    assert stale and stale[0] > got[0] and status[-1].input_stale and "input stale" in status[-1].faults_seen
    assert not any(status[-1].tau)  # zero efforts while stale
    log = (tmp_path / "logs" / "hic_robot.log").read_text()
    assert log.count("input stale: wrench older than input_timeout 0.2 s") == 1, log  # named, said once


def test_two_arms_run_one_loop_each_equal_to_the_dds_lockstep_run(tmp_path):
    """config/baxter_dual.yaml: one loop per arm, each stepping its own 7 joints (the other arm held where the
    simulator starts it): Baxter's arms hang on a fixed torso, their dynamics do not couple, so each arm's run
    equals the 14-joint DDS lockstep run of both, command for command."""
    import yaml

    cfg = ROOT / "config" / "baxter_dual.yaml"
    dds = hic("run", str(cfg), "--duration", "0.3", "--quiet", "--bag", str(tmp_path / "dds"),
              "--logdir", str(tmp_path / "dds_logs"))
    assert dds.returncode == 0, dds.stdout + dds.stderr
    one = hic("run", str(cfg), "--duration", "0.3", "--quiet", "--one-process", "--bag", str(tmp_path / "one"),
              "--logdir", str(tmp_path / "one_logs"))
    assert one.returncode == 0 and "result                ok" in one.stdout, one.stdout + one.stderr
    derived = yaml.safe_load((tmp_path / "one_logs" / "one_process.yaml").read_text())
    assert sorted(derived) == ["left_arm/hic_robot", "right_arm/hic_robot"]
    from hic_common.bag import read_messages

    full = [(m.name, m.position) for t, _ty, _lt, m in read_messages(tmp_path / "dds", ["/joint_states"])]
    spec = yaml.safe_load(cfg.read_text())
    for ns in ("left_arm", "right_arm"):
        joints = spec[f"{ns}/hic_controller"]["ros__parameters"]["joints"]
        idx = [list(full[0][0]).index(j) for j in joints]
        q_dds = np.array([np.asarray(p)[idx] for _n, p in full])
        tau_dds = bag_series(tmp_path / "dds", f"/{ns}/effort_controller/commands")[1]
        q_one, tau_one = bag_series(tmp_path / "one" / ns, f"/{ns}/effort_controller/commands")
        assert len(q_one) == len(tau_one) == 301 and len(q_dds) == 301, (ns, len(q_one), len(q_dds))
        np.testing.assert_allclose(q_one, q_dds, rtol=0, atol=1e-9)
        np.testing.assert_allclose(tau_one, tau_dds, rtol=0, atol=1e-9)
        assert np.abs(q_one[-1] - q_one[0]).max() > 1e-4, ns  # each arm's push moved it


@pytest.mark.solo  # a realtime run of the loop, and a wall-clock stall
def test_a_stall_on_the_ros_side_does_not_delay_the_loop(tmp_path, spawn, rclpy_context):
    """Realtime, 4 s: from another node, a flood on ~/target_twist (zero twists) and a parameter request every
    10 ms while the loop runs. The loop runs every one of its cycles to the end and counts its late starts in its
    summary, and the ROS side answered the requests meanwhile: stressed, not shut out. How many cycles start late
    is a timing, not asserted here (2 shared cores): ``scripts/bench loop`` measures it as loop-stall."""
    import re

    from geometry_msgs.msg import TwistStamped
    from rcl_interfaces.srv import GetParameters
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    logs = tmp_path / "logs"
    run = spawn([*HIC, "run", str(ROOT / "config" / "paper_4link.yaml"), "--duration", "4", "--quiet",
                 "--one-process", "--logdir", str(logs), "-p", "hic_sim.clock_mode:=realtime"])
    node = Node("test_flood", context=rclpy_context)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    pub = node.create_publisher(TwistStamped, "/hic_robot/target_twist", 10)
    client = node.create_client(GetParameters, "/hic_robot/get_parameters")
    answered, flooded, last = [0], 0, 0.0
    try:
        wait_for(lambda: client.service_is_ready() or run.poll() is not None, timeout=60,
                 spin=lambda: ex.spin_once(timeout_sec=0.05), what="the loop's node")
        import time

        while run.poll() is None:
            pub.publish(TwistStamped())
            flooded += 1
            now = time.monotonic()
            if now - last > 0.01:
                client.call_async(GetParameters.Request(names=["ee_stiffness"])).add_done_callback(
                    lambda _f: answered.__setitem__(0, answered[0] + 1))
                last = now
            ex.spin_once(timeout_sec=0.0)
    finally:
        ex.shutdown()
        node.destroy_node()
    assert run.wait(timeout=60) == 0
    log = (logs / "hic_robot.log").read_text()
    m = re.search(r"loop ended \(.*\): (\d+) cycles, (\d+) deadlines missed", log)
    cycles, missed = int(m.group(1)), int(m.group(2))
    assert cycles == 4001 and 0 <= missed <= cycles, (cycles, missed)  # every cycle ran; the late ones counted
    assert answered[0] >= 50 and flooded > 1000, (answered[0], flooded)  # the ROS side did its work meanwhile
    print(f"loop: {missed} of {cycles} cycles late; the ROS side answered {answered[0]} requests under "
          f"{flooded} flooded twists")
