"""Bags that outside readers open, a crash-safe recorder, and the paper's figures."""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import time

import numpy as np
import pytest
from builtin_interfaces.msg import Time

from hic_common.msgutil import seconds
from hic_common.testing import PYTHON, domain_env, share, wait_for

CONFIG = share("hic_tools") / "config" / "paper_4link.yaml"  # installed with the package
PAPER_Q0 = np.array([np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4])
DURATION = 0.5


HIC = [PYTHON, "-m", "hic_tools.cli"]  # what scripts/hic runs


def executable(pkg: str, name: str) -> str:
    """Where ``ros2 run PKG NAME`` finds a node."""
    from ament_index_python.packages import get_package_prefix

    return str(pathlib.Path(get_package_prefix(pkg)) / "lib" / pkg / name)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> pathlib.Path:
    bag = tmp_path_factory.mktemp("bags") / "paper_hic"
    r = subprocess.run([*HIC, "run", str(CONFIG), "--duration", str(DURATION), "--quiet",
                        "--bag", str(bag), "--logdir", str(bag.parent / "logs")], capture_output=True, text=True,
                       timeout=300, env=domain_env())
    assert r.returncode == 0, r.stdout + r.stderr
    return bag


def test_bag_opens_with_rosbags_and_decodes_the_published_values(recorded):
    from rosbags.highlevel import AnyReader

    from hic_common.model import load_robot
    from hic_controller.law import HicGains, HicLaw
    from hic_sim.disturbance import Disturbance
    from hic_sim.offline import run_closed_loop

    n = int(round(DURATION / 1e-3)) + 1
    with AnyReader([recorded]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        # no message lost: the sim published n states, clocks, wrenches; the controller answered each;
        # the disturbance answered each of the n ticks t_k with F(t_k+2), the first also with F(t_0), F(t_1)
        for topic in ("/joint_states", "/clock", "/ft_sensor/wrench"):
            assert counts[topic] == n, (topic, counts)
        assert counts["/external_wrench"] == n + 2, counts
        assert counts["/effort_controller/commands"] >= n and counts["/hic_controller/status"] >= n
        js = [reader.deserialize(raw, c.msgtype) for c, _, raw in
              reader.messages(connections=[c for c in reader.connections if c.topic == "/joint_states"])]
    off = run_closed_loop(HicLaw(load_robot("planar4"), HicGains.paper()), load_robot("planar4"), PAPER_Q0,
                          DURATION, 1e-3, Disturbance("step", force=(-15.0, 15.0, 0.0), start_time=0.1))
    q = np.array([m.position for m in js])
    np.testing.assert_allclose(q, off.q, rtol=0, atol=1e-12)
    assert list(js[0].name) == ["joint1", "joint2", "joint3", "joint4"]


def test_bag_opens_with_mcap_reader_validating_crcs(recorded):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path = next(recorded.glob("*.mcap"))
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert len(summary.chunk_indexes) > 1 and {c.compression for c in summary.chunk_indexes} == {"zstd"}
        schemas = {s.name: s for s in summary.schemas.values()}
        assert schemas["sensor_msgs/msg/JointState"].encoding == "ros2msg"
        text = schemas["hic_msgs/msg/HicStatus"].data.decode()
        assert "=" * 80 + "\nMSG: std_msgs/Header" in text and "MSG: builtin_interfaces/Time" in text
        for ch in summary.channels.values():
            assert ch.message_encoding == "cdr"
            assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
            assert "reliability" in ch.metadata["offered_qos_profiles"]
        n = 0
        for _schema, _channel, _msg, decoded in reader.iter_decoded_messages(topics=["/hic_controller/status"]):
            if decoded.ee_error:
                assert decoded.nullspace_leak < 1e-9
                n += 1
        assert n > 0


def test_sigkilled_recorder_leaves_a_readable_prefix(spawn, tmp_path, rclpy_context):
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from hic_common.bag import read_messages

    bag = tmp_path / "killed"
    rec = spawn([executable("hic_tools", "hic_recorder"), "--ros-args", "-p", f"output:={bag}",
                 "-p", "chunk_size:=4096", "-p", "topics:=['/joint_states']"])
    node = Node("kill_test_pub", context=rclpy_context)
    pub = node.create_publisher(JointState, "/joint_states", 1000)
    wait_for(lambda: pub.get_subscription_count() > 0, timeout=30, what="the recorder")
    mcap = bag / "killed_0.mcap"

    def recorded() -> list[float]:
        return [m.position[0] for topic, _t, _lt, m in read_messages(bag)] if mcap.exists() else []

    # The writer seeing the recorder's reader does not mean the reader has matched the writer (discovery
    # is not symmetric: samples published meanwhile are not the reader's). Markers (negative) until the
    # recorder has written some of them to disk: from then on, it receives.
    marker = 0

    def publish_markers_until_recorded():
        nonlocal marker
        for _ in range(50):
            marker -= 1
            pub.publish(JointState(name=["a"], position=[float(marker)]))
        return recorded()

    wait_for(publish_markers_until_recorded, timeout=60, what="the recorder to write what it receives")
    i = 0

    def publish_until_chunks():
        nonlocal i
        for _ in range(50):
            pub.publish(JointState(name=["a"], position=[float(i)]))
            i += 1
        return mcap.stat().st_size > 20000 and sum(x >= 0 for x in recorded()) > 50

    wait_for(publish_until_chunks, timeout=60, what="more than 50 of the numbered samples on disk")
    os.kill(rec.pid, signal.SIGKILL)
    rec.wait()
    got = [x for x in recorded() if x >= 0]
    # every sample published once the recorder received, from the first, unbroken, up to the last complete chunk
    assert len(got) > 50 and got == [float(k) for k in range(len(got))], got[:10]
    assert (bag / "metadata.yaml").is_file()
    node.destroy_node()


def test_plot_writes_the_paper_panels(recorded, tmp_path):
    from hic_tools.bags.plot import load_run, plot_runs

    out = tmp_path / "fig.png"
    run = load_run(recorded)
    titles = plot_runs([run], out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20000
    assert any("posture" in t for t in titles) and any("displacement" in t for t in titles)
    assert any("joint angles" in t for t in titles)
    r = subprocess.run([*HIC, "plot", str(recorded), "--out", str(tmp_path / "cli.png")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and (tmp_path / "cli.png").is_file(), r.stderr


def test_check_is_zero_on_an_untouched_bag_and_flags_a_changed_stiffness(recorded):
    r = subprocess.run([*HIC, "check", str(recorded)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "= 0 N·m" in r.stdout and f"checked {int(round(DURATION / 1e-3)) + 1} cycles" in r.stdout, r.stdout
    r = subprocess.run([*HIC, "check", str(recorded), "-p", "ee_stiffness:=[150, 150]"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and "at t = " in r.stdout and "joint" in r.stdout, r.stdout


@pytest.fixture(scope="module")
def ten_seconds_live(tmp_path_factory) -> pathlib.Path:
    """The paper's scenario for 10 s of sim time with its bag, ``ee_stiffness`` set live to [250, 250] once 3000
    messages are in (mid-run however fast the loop runs here): the bag both tests below read."""
    import yaml

    tmp = tmp_path_factory.mktemp("ten_live")
    bag = tmp / "ten"
    env = domain_env()
    run = subprocess.Popen([*HIC, "run", str(CONFIG), "--duration", "10", "--quiet", "--bag",
                            str(bag), "--logdir", str(tmp / "logs")], stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True, env=env)
    try:
        def recorded_steps():
            meta = bag / "metadata.yaml"
            if not meta.exists():
                return 0
            info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
            return info["message_count"]

        wait_for(lambda: recorded_steps() > 3000, timeout=120, what="the run to be under way")
        r = subprocess.run([*HIC, "param", "set", "hic_controller", "ee_stiffness",
                            "[250, 250]"], capture_output=True, text=True, timeout=60, env=env)
        assert r.returncode == 0, r.stderr
        out, _ = run.communicate(timeout=900)
        assert run.returncode == 0, out
    finally:
        if run.poll() is None:
            run.kill()
    return bag


def test_check_follows_a_live_parameter_change(ten_seconds_live):
    from hic_common.bag import read_messages

    bag = ten_seconds_live
    revisions = {m.parameter_revision for _t, _ty, _lt, m in read_messages(bag, ["/hic_controller/status"])}
    assert revisions == {0, 1}  # the change happened mid-run
    r = subprocess.run([*HIC, "check", str(bag)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "= 0 N·m" in r.stdout, r.stdout + r.stderr


def test_every_message_of_a_sim_time_bag_is_logged_on_the_sims_clock(ten_seconds_live):
    """One time base in a bag: every message's log time lies within the run's 10 s of sim time (the
    disturbance's wrenches 2 ms ahead: its preview), and each effort command, which has no header, is logged at
    the latest ``/clock`` the recorder had: the state's it answers, or a few periods off where the command and
    the clocks passed each other on their way to the recorder (one period ahead at most in lockstep, where the
    sim publishes the next clock only once it has the command; behind by however late the recorder took the
    clocks: 2 ms seen in a full suite run), never the seconds or decades a foreign time base would put there."""
    from hic_common.bag import read_messages

    times: dict[str, list[int]] = {}
    for topic, _ty, log_time, _m in read_messages(ten_seconds_live):
        times.setdefault(topic, []).append(log_time)
    assert times.get("/parameter_events"), sorted(times)  # the live change is in it
    for topic, ts in times.items():
        assert 0 <= min(ts) and max(ts) <= 10_002_000_000, (topic, min(ts) * 1e-9, max(ts) * 1e-9)
    commands = np.array(times["/effort_controller/commands"][:10001])
    behind = np.arange(len(commands)) * 1_000_000 - commands  # [ns] the state's time minus the log time
    assert behind.min() >= -1_000_000 and behind.max() <= 10_000_000, (behind.min(), behind.max())
    assert np.median(behind) == 0, np.median(behind)  # mostly the state's own clock


def test_a_wall_stamped_event_does_not_move_the_log_time_of_unstamped_messages(tmp_path, spawn, rclpy_context):
    """A node stamps its parameter events on the wall clock before its sim clock runs (ROS 2 does at start):
    in a bag on sim time the recorder logs such a message, and every unstamped one after it, at the latest
    ``/clock`` (k ms here), not at the wall time of the event (56 years later on the bag's time axis)."""
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.duration import Duration
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray

    from hic_common.bag import read_messages

    bag = tmp_path / "bases"
    rec = spawn([executable("hic_tools", "hic_recorder"), "--ros-args", "-p", f"output:={bag}",
                 "-p", "chunk_size:=1024", "-p", "topics:=['/clock', '/events', '/commands']"])
    node = Node("two_clocks", context=rclpy_context)
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    clock, events, commands = (node.create_publisher(ty, name, qos) for ty, name in
                               ((Clock, "/clock"), (ParameterEvent, "/events"), (Float64MultiArray, "/commands")))
    wait_for(lambda: all(p.get_subscription_count() > 0 for p in (clock, events, commands)), timeout=30,
             what="the recorder's three subscriptions")
    wall = time.time_ns()
    for k in range(1, 21):
        clock.publish(Clock(clock=Time(nanosec=k * 1_000_000)))
        if k == 5:
            events.publish(ParameterEvent(stamp=Time(sec=wall // 1_000_000_000, nanosec=wall % 1_000_000_000),
                                          node="/starting"))
        commands.publish(Float64MultiArray(data=[float(k)]))
        time.sleep(0.01)  # one clock period at a time: each reaches the recorder before the next
    for p in (clock, events, commands):
        assert p.wait_for_all_acked(Duration(seconds=30))
    rec.send_signal(signal.SIGINT)
    out, _ = rec.communicate(timeout=60)
    assert rec.returncode == 0, out
    logged = {(topic, log_time) for topic, _ty, log_time, _m in read_messages(bag)}
    got = {(t, k * 1_000_000) for t in ("/clock", "/commands") for k in range(1, 21)} | {("/events", 5_000_000)}
    assert logged == got, sorted(logged ^ got)
    node.destroy_node()


def test_a_bag_holding_fewer_states_than_the_controller_cycled_on_is_data_lost(recorded):
    """A recorder that stops receiving leaves no gap in the sequence numbers it saw: hic run compares the bag's
    /joint_states with the cycles its controller reported. The paper's 0.5 s bag holds its 501 states: nothing
    said for 501 cycles; for 5000 it says what is missing, at least 4499."""
    from hic_tools.supervisor.run import RunSummary, unrecorded_tail

    summary = RunSummary()
    summary.controllers = {"hic_controller": summary}
    summary.cycles = 501
    assert unrecorded_tail(recorded, summary) == ""
    summary.cycles = 5000
    said = unrecorded_tail(recorded, summary)
    assert "/joint_states holds 501 samples, the controller cycled on 5000" in said and "at least 4499" in said, said


def test_replay_republishes_every_message_on_time(recorded, rclpy_context, spawn):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from hic_common.bag import read_messages

    node = Node("replay_listener", context=rclpy_context)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    got: list[tuple[float, float]] = []
    qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(JointState, "/joint_states",
                             lambda m: got.append((time.monotonic(), seconds(m.header.stamp))),
                             qos)
    rate = 0.5
    expected = [m for _t, _ty, _lt, m in read_messages(recorded, ["/joint_states"])]  # first: then spin throughout
    rep = spawn([*HIC, "replay", str(recorded), "--topics", "/joint_states", "--rate", str(rate)])
    wait_for(lambda: len(got) >= len(expected) or rep.poll() is not None, timeout=120,
             spin=lambda: ex.spin_once(timeout_sec=0.01), what="the replayed messages")
    wait_for(lambda: len(got) >= len(expected), timeout=10, spin=lambda: ex.spin_once(timeout_sec=0.01),
             what=f"all {len(expected)} messages")
    assert [s for _, s in got] == [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in expected]
    # pacing: the replay takes the bag's span / rate: never faster (the pacer waits for each message's offset /
    # rate), and not stalled (a generous bound: 2 shared cores; how closely it keeps time is not asserted)
    w0, s0 = got[0]
    lateness = np.array([(w - w0) - (s - s0) / rate for w, s in got])
    span = (got[-1][1] - s0) / rate
    assert span > 0.5 and span - 0.01 <= got[-1][0] - w0 <= 2.0 * span + 1.0, (span, got[-1][0] - w0)
    print(f"replay at {rate}x: median lateness {1e3 * np.median(np.abs(lateness)):.1f} ms, "
          f"largest {1e3 * np.abs(lateness).max():.1f} ms")
    ex.shutdown()
    node.destroy_node()


def test_ten_seconds_at_1khz_lose_nothing(ten_seconds_live):
    """10 s at 1 kHz (with a live gain change at ~1 s: the parameter service beside the loop costs no sample)."""
    from rosbags.highlevel import AnyReader

    bag = ten_seconds_live
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    n = 10001  # states 0 .. 10 s at 1 kHz
    for topic in ("/clock", "/joint_states", "/ft_sensor/wrench"):
        assert counts[topic] == n, (topic, counts)
    assert counts["/external_wrench"] == n + 2, counts  # F(t_0) .. F(t_n + 2 dt): two steps of preview
    # the controller answers every state; after the sim's end its watchdog may add a zero command
    assert n <= counts["/effort_controller/commands"] <= n + 1, counts
    assert n <= counts["/hic_controller/status"] <= n + 1, counts


def test_max_effort_rate_bounds_every_recorded_command_step(tmp_path):
    """The paper scenario, conventional impedance, max_effort_rate 200 N·m/s at 1 kHz: in the bag every
    command differs from the one before by at most 0.2 N·m per joint (the 15 N step asks for 120 N·m at
    once without it), the limit is flagged in the status, and the run ends ok (no runaway, at F/K)."""
    from hic_common.bag import read_messages

    bag = tmp_path / "rate"
    r = subprocess.run([*HIC, "run", str(CONFIG), "--duration", "1.5", "--quiet", "--bag", str(bag),
                        "--logdir", str(tmp_path / "logs"), "-p", "hic_controller.mode:=impedance",
                        "-p", "hic_controller.max_effort_rate:=[200.0]"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    commands, status = [], []
    for topic, _type, _t, msg in read_messages(bag, ["/effort_controller/commands", "/hic_controller/status"]):
        (commands if topic == "/effort_controller/commands" else status).append(msg)
    tau = np.array([m.data for m in commands if len(m.data)])
    assert len(tau) >= 1501
    steps = np.abs(np.diff(tau, axis=0))
    assert steps.max() <= 0.2 + 1e-9, steps.max()
    assert steps.max() >= 0.2 - 1e-9  # the limit acted (the step asks for far more)
    assert any(s.effort_rate_limited for s in status)
    assert not any(s.runaway_stopped for s in status)
    np.testing.assert_allclose(status[-1].ee_error, [-0.15, 0.15], atol=5e-3)  # F / K, 1.4 s after the step


def test_samples_that_never_reach_the_recorder_are_counted_named_and_fail_its_exit(tmp_path, spawn, rclpy_context):
    """A publisher whose history (10 deep) is overwritten before the recorder takes it: the gaps in its own
    sequence numbers are what the bag lacks, said in one line, stored in the bag, and the exit code is 4."""
    import json

    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from hic_common.bag import read_messages
    from hic_tools.topics import RECORDER_LOST_EXIT

    bag = tmp_path / "lossy"
    rec = spawn([executable("hic_tools", "hic_recorder"), "--ros-args", "-p", f"output:={bag}",
                 "-p", "chunk_size:=4096", "-p", "topics:=['/joint_states']"])
    node = Node("lossy_pub", context=rclpy_context)
    pub = node.create_publisher(JointState, "/joint_states",
                                QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    wait_for(lambda: pub.get_subscription_count() > 0, timeout=30, what="the recorder")
    mcap = bag / "lossy_0.mcap"
    k = 0

    def publish(n: int) -> None:
        nonlocal k
        for _ in range(n):
            msg = JointState(name=["a"], position=[float(k)])
            msg.header.stamp.nanosec = k  # distinct stamps: no sample is a lockstep re-send
            pub.publish(msg)
            k += 1

    def recording() -> bool:  # the reader has matched this writer (discovery is not symmetric)
        publish(20)
        time.sleep(0.05)  # slowly: the recorder takes every one of these
        return rec.poll() is not None or (mcap.exists() and any(True for _ in read_messages(bag, decode=False)))

    wait_for(recording, timeout=60, what="the recorder to write what it receives")
    publish(20_000)  # a burst far faster than the recorder takes it: the 10-deep history is overwritten
    time.sleep(1.0)
    publish(1)
    rec.send_signal(signal.SIGINT)
    out, _ = rec.communicate(timeout=60)
    assert rec.returncode == RECORDER_LOST_EXIT, out
    line = [ln for ln in out.splitlines() if "DATA LOST" in ln]
    assert len(line) == 1 and "/joint_states" in line[0], out
    lost, sent = (int(x) for x in line[0].split("/joint_states ")[1].split(" samples")[0].split(" of "))
    got = [m.position[0] for _t, _ty, _lt, m in read_messages(bag)]
    assert lost > 0 and sent - lost == len(got), (lost, sent, len(got))
    assert got[-1] == float(k - 1) and sent == k - got[0]  # from the first received to the last, as published
    from hic_common.bag import read_metadata

    assert json.loads(read_metadata(bag)["hic_recording"]["lost"]) == {"/joint_states": lost}
    node.destroy_node()


@pytest.mark.parametrize("from_first", [True, False], ids=["from_first", "joined_late"])
def test_samples_published_before_the_recorder_matched_are_lost_on_a_from_first_topic(tmp_path, spawn, rclpy_context,
                                                                                      from_first):
    """A publisher that starts before the recorder: on a ``from_first_topics`` topic its samples 1..n-1 (before
    the first the recorder got, sample n) are what the bag lacks, said and exit 4; on any other topic the
    recorder joined late and counts from its first sample: nothing lost, exit 0."""
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from hic_common.bag import read_messages
    from hic_tools.topics import RECORDER_LOST_EXIT

    node = Node("early_pub", context=rclpy_context)
    pub = node.create_publisher(JointState, "/joint_states",
                                QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    k = 0

    def publish() -> None:
        nonlocal k
        msg = JointState(name=["a"], position=[float(k)])
        msg.header.stamp.nanosec = k  # distinct stamps: no sample is a lockstep re-send
        pub.publish(msg)
        k += 1

    for _ in range(5):  # nobody listens yet
        publish()
    bag = tmp_path / "late"
    rec = spawn([executable("hic_tools", "hic_recorder"), "--ros-args", "-p", f"output:={bag}",
                 "-p", "chunk_size:=1024", "-p", "topics:=['/joint_states']"]
                + (["-p", "from_first_topics:=['/joint_states']"] if from_first else []))

    def recording() -> bool:
        publish()
        time.sleep(0.05)
        return rec.poll() is not None or (bag.is_dir() and any(bag.glob("*.mcap")) and any(
            True for _ in read_messages(bag, decode=False)))

    wait_for(recording, timeout=60, what="the recorder to write what it receives")
    for _ in range(20):
        publish()
    from rclpy.duration import Duration

    assert pub.wait_for_all_acked(Duration(seconds=30))
    rec.send_signal(signal.SIGINT)
    out, _ = rec.communicate(timeout=60)
    got = [m.position[0] for _t, _ty, _lt, m in read_messages(bag)]
    assert got == [float(i) for i in range(int(got[0]), k)], got  # every sample from the first it got
    assert got[0] >= 5  # the first five went out before the recorder existed
    if from_first:
        assert rec.returncode == RECORDER_LOST_EXIT, out
        line = [ln for ln in out.splitlines() if "DATA LOST" in ln]
        assert len(line) == 1 and f"/joint_states {int(got[0])} of {k} samples" in line[0], out
    else:
        assert rec.returncode == 0 and "DATA LOST" not in out, out
    node.destroy_node()
