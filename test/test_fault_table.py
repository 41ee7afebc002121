"""The fault table (hic_tools.supervisor.faults, the README's): every fault provoked in a real `hic run`.

For each row: the exact message appears where the row says, the command exits with the row's
code, no NaN effort was published (the bag's commands, or nothing started at all) and the bag
reads (up to the last complete chunk when its recorder was killed).
"""

from __future__ import annotations

import os
import pathlib
import re
import signal
import subprocess
import textwrap
import time
from dataclasses import dataclass, field

import numpy as np
import pytest
import yaml

from hic_common.testing import PYTHON, wait_for
from hic_tools.supervisor.faults import FAULTS, Fault

ROOT = pathlib.Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "paper_4link.yaml"
HIC = [PYTHON, "-m", "hic_tools.cli"]

# A publisher of bad messages, started into a running system: it waits for a subscriber, then sends
# its message every 10 ms until it is ended. argv: what to send, the file it creates once matched.
STRAY = textwrap.dedent("""
    import math, sys, time, rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    rclpy.init()
    n = Node("stray_publisher")
    kind = sys.argv[1]
    names = ["joint1", "joint2", "joint3", "joint4"]
    q0 = [math.pi / 2, -math.pi / 4, -math.pi / 4, -math.pi / 4]
    pubs = []
    if kind == "wrench":
        w = n.create_publisher(WrenchStamped, "/ft_sensor/wrench", 10)
        m = WrenchStamped()
        m.wrench.force.x = float("nan")
        pubs.append((w, m))
    else:
        js = n.create_publisher(JointState, "/joint_states", 10)
        m = JointState(name=names, position=list(q0), velocity=[0.0] * 4)
        m.header.stamp.sec = 999
        if kind == "nan":
            m.position[1] = float("nan")
        elif kind == "short":
            m.position = q0[:3]
        elif kind == "names":
            m.name = ["a", "b", "c", "d"]
        pubs.append((js, m))
        if kind == "intruder":
            pubs.append((n.create_publisher(Float64MultiArray, "/effort_controller/commands", 10),
                         Float64MultiArray(data=[50.0, 0.0, 0.0, 0.0])))
    while pubs[0][0].get_subscription_count() == 0:
        rclpy.spin_once(n, timeout_sec=0.01)
    open(sys.argv[2], "w").close()
    while True:
        for pub, msg in pubs:
            pub.publish(msg)
        rclpy.spin_once(n, timeout_sec=0.01)
""")


@dataclass
class Outcome:
    """What a provoked fault left: the exit code, the texts a user reads (by where), the bag."""

    code: int
    texts: dict[str, str] = field(default_factory=dict)
    bag: pathlib.Path | None = None
    robot_ip: str = ""  # the address a franka run was given


class Rig:
    """One `hic run` of the paper's scenario with a bag, and what a test does to it while it runs."""

    def __init__(self, tmp: pathlib.Path, spawn, edit=None, cfg_text: str | None = None) -> None:
        self.tmp, self.spawn = tmp, spawn
        self.cfg = tmp / "config.yaml"
        if cfg_text is not None:
            self.cfg.write_text(cfg_text)
        else:
            cfg = yaml.safe_load(CONFIG.read_text())
            if edit:
                edit(cfg)
            self.cfg.write_text(yaml.safe_dump(cfg, sort_keys=False))
        self.logs = tmp / "logs"
        self.bag = tmp / "bag"
        self.run: subprocess.Popen | None = None

    def start(self, *args: str, **popen) -> Rig:
        self.run = self.spawn([*HIC, "run", str(self.cfg), "--quiet", "--bag", str(self.bag), "--logdir",
                               str(self.logs), *args], stderr=subprocess.PIPE, **popen)  # (ended at teardown)
        return self

    def stepping(self) -> Rig:
        log = self.logs / "hic_sim.log"
        wait_for(lambda: (log.exists() and "step 0" in log.read_text()) or self.run.poll() is not None,
                 timeout=90, what="the simulator to step")
        assert self.run.poll() is None, self.finish().texts
        return self

    def nodes_started(self) -> Rig:
        log = self.logs / "hic_sim.log"
        wait_for(lambda: log.exists() or self.run.poll() is not None, timeout=90, what="hic run to start its nodes")
        assert self.run.poll() is None, self.finish().texts
        return self

    def pid(self, node: str) -> int:
        """The process of ``node`` this run started (its executable's path ends in /<node>)."""
        def find():
            for entry in pathlib.Path("/proc").iterdir():
                try:
                    argv = (entry / "cmdline").read_bytes().split(b"\0")
                except OSError:
                    continue
                exe = [a.decode(errors="replace") for a in argv[:2]]  # the interpreter, then the node's script
                if any(a.endswith("/" + node) for a in exe) and str(self.cfg).encode() in argv:
                    return int(entry.name)
            return None
        return wait_for(find, timeout=30, what=f"the {node} process")

    def log_has(self, node: str, text: str) -> bool:
        log = self.logs / f"{node}.log"
        return log.exists() and text in log.read_text()

    def stray(self, kind: str) -> subprocess.Popen:
        ready = self.tmp / f"stray_{kind}.ready"
        p = self.spawn([PYTHON, "-c", STRAY, kind, str(ready)])
        wait_for(lambda: p.poll() is not None or ready.exists(), timeout=60, what="the stray publisher to be matched")
        assert p.poll() is None, p.stdout.read()
        return p

    def finish(self, timeout: float = 180) -> Outcome:
        out, err = self.run.communicate(timeout=timeout)
        texts = {"hic run": out + err}
        for node in ("hic_sim", "hic_controller", "hic_robot"):
            log = self.logs / f"{node}.log"
            texts[node] = log.read_text() if log.exists() else ""
        return Outcome(self.run.returncode, texts, self.bag if self.bag.exists() else None)


def refused(tmp, spawn, edit=None, cfg_text=None) -> Outcome:
    return Rig(tmp, spawn, edit, cfg_text).start().finish()


def bad_messages(kind: str, duration: float = 2.0):
    """A 2 s run with the stray publisher of ``kind`` started as soon as hic run has started its nodes (its look
    for another system on the domain is over: a stray publisher on /joint_states then would be one), so that
    it publishes from the run's first steps; the intruder (on the commands too) only once the sim steps, 4 s:
    its commands would otherwise count as the controller's for the sim's start."""
    def provoke(tmp, spawn) -> Outcome:
        rig = Rig(tmp, spawn, lambda c: c["hic_sim"]["ros__parameters"].update(duration=duration)).start()
        rig.stepping() if kind == "intruder" else rig.nodes_started()
        stray = rig.stray(kind)
        out = rig.finish()
        stray.terminate()
        return out
    return provoke


def stale_input(tmp, spawn) -> Outcome:
    rig = Rig(tmp, spawn).start("--duration", "3", "-p", "hic_controller.use_sim_time:=false",
                                "-p", "hic_controller.input_timeout:=0.2").stepping()
    # The simulator paused (its live parameter): no state while the controller's wall clock runs on. (Not a
    # SIGSTOPped process: a stopped participant can hold a lock of Fast DDS's shared-memory transport and silence
    # the others - seen in full suite runs with the stopped simulator and once with the stopped disturbance.)
    def param(value: str) -> None:
        r = subprocess.run([*HIC, "param", "set", "hic_sim", "paused", value], capture_output=True, text=True,
                           timeout=60)
        assert r.returncode == 0, r.stdout + r.stderr

    param("true")
    wait_for(lambda: rig.log_has("hic_controller", "input stale") or rig.run.poll() is not None, timeout=30,
             what="the stale fault")
    assert rig.run.poll() is None, rig.finish().texts
    param("false")
    wait_for(lambda: rig.log_has("hic_controller", "input stale: cleared"), timeout=30, what="states again")
    return rig.finish()


def refused_live_gain(value: str, *checks):
    """A live ee_stiffness set on a running system that the controller must refuse, keeping [100, 100]; each of
    ``checks(answer, run)`` asserts more of what the refusal and the run said."""
    def provoke(tmp, spawn) -> Outcome:
        rig = Rig(tmp, spawn).start("--duration", "1000").stepping()
        r = subprocess.run([*HIC, "param", "set", "hic_controller", "ee_stiffness", value],
                           capture_output=True, text=True, timeout=60)
        kept = subprocess.run([*HIC, "param", "get", "hic_controller", "ee_stiffness"], capture_output=True,
                              text=True, timeout=60)
        rig.run.send_signal(signal.SIGTERM)
        run = rig.finish()
        assert run.code == 130, run.texts  # ended by the test, every node with it
        assert kept.stdout.strip() == "[100.0, 100.0]", kept.stdout + kept.stderr  # the old gains stayed
        for check in checks:
            check(r.stdout + r.stderr, run)
        return Outcome(r.returncode, {"hic param": r.stdout + r.stderr}, run.bag)
    return provoke


def _says_the_nearest_accepted(answer: str, _run: Outcome) -> None:
    assert "ee_stiffness <= [4e+04, 100]" in answer, answer


def _no_cycle_saw_it(_answer: str, run: Outcome) -> None:
    assert "faults seen           none" in run.texts["hic run"], run.texts["hic run"]


def kill(node: str):
    def provoke(tmp, spawn) -> Outcome:
        rig = Rig(tmp, spawn).start("--duration", "1000", "-p", "hic_recorder.chunk_size:=4096").stepping()
        pid = rig.pid(node)
        mcap = rig.bag / "bag_0.mcap"
        wait_for(lambda: mcap.exists() and mcap.stat().st_size > 20000, timeout=60, what="chunks in the bag")
        os.kill(pid, signal.SIGKILL)
        out = rig.finish()
        left = subprocess.run(["pgrep", "-f", str(rig.cfg)], capture_output=True, text=True).stdout.split()
        assert not left, f"processes left running: {left}; hic run ({out.code}) said: {out.texts['hic run']}"
        return out
    return provoke


def second_system(tmp, spawn) -> Outcome:
    (tmp / "first").mkdir()
    first = Rig(tmp / "first", spawn)
    first.start("--duration", "1000").stepping()
    try:
        (tmp / "second").mkdir()
        out = Rig(tmp / "second", spawn).start("--duration", "0.2").finish()
        (tmp / "third").mkdir()  # the way out the message names: a domain of its own
        third = Rig(tmp / "third", spawn).start("--duration", "0.2", "--domain", "auto").finish()
        assert third.code == 0 and "hic run: ROS_DOMAIN_ID=" in third.texts["hic run"], third.texts
        auto = int(third.texts["hic run"].split("ROS_DOMAIN_ID=", 1)[1].split()[0])
        assert auto != int(os.environ["ROS_DOMAIN_ID"])
    finally:
        first.run.send_signal(signal.SIGTERM)
        ended = first.finish()
    assert ended.code == 130, ended.texts["hic run"]  # ended by the signal, every node with it
    assert "publisher(s) on /clock" in out.texts["hic run"] or "node /hic_" in out.texts["hic run"], out.texts
    assert "--domain auto" in out.texts["hic run"]
    return out


def intruder(tmp, spawn) -> Outcome:
    """Beyond the row: the sim stepped on none of the intruder's efforts, the run is the offline loop's."""
    out = bad_messages("intruder", 4.0)(tmp, spawn)
    assert "not stepped on" in out.texts["hic_sim"] and "intruder" in out.texts["hic run"]
    from hic_common.bag import read_messages
    from hic_common.model import load_robot
    from hic_controller.law import HicGains, HicLaw
    from hic_sim.disturbance import Disturbance
    from hic_sim.offline import run_closed_loop

    q = np.array([m.position for _t, _ty, _lt, m in read_messages(out.bag, ["/joint_states"])
                  if m.header.stamp.sec != 999])
    off = run_closed_loop(HicLaw(load_robot("planar4"), HicGains.paper()), load_robot("planar4"),
                          np.array([np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4]), 4.0, 1e-3,
                          Disturbance("step", force=(-15.0, 15.0, 0.0), start_time=0.1))
    assert len(q) >= len(off.q) - 1
    np.testing.assert_allclose(q[:len(off.q)], off.q[:len(q)], rtol=0, atol=1e-9)
    return out


def point_input_missing(tmp, spawn) -> Outcome:
    cfg = yaml.safe_load((ROOT / "config" / "paper_elbow.yaml").read_text())
    cfg["hic_controller"]["ros__parameters"]["point_wrench_topics"] = ["/nobody/wrench"]
    out = Rig(tmp, spawn, cfg_text=yaml.safe_dump(cfg, sort_keys=False)).start(
        "--duration", "1.2", "-p", "hic_controller.input_timeout:=0.2").finish()
    assert "input stale" in out.texts["hic run"], out.texts["hic run"]  # the run's summary says it too
    from hic_common.bag import read_messages

    def stamp(m) -> float:
        return m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec

    stale_at = next(stamp(m) for *_, m in read_messages(out.bag, ["/hic_controller/status"]) if m.input_stale)
    after = np.array([m.velocity for *_, m in read_messages(out.bag, ["/joint_states"])
                      if stamp(m) >= stale_at + 0.5])  # [s] 25 time constants of the brake
    assert len(after) and np.abs(after).max() < 0.01, np.abs(after).max()  # at rest under the elbow's push, held
    return out


def runaway(tmp, spawn) -> Outcome:
    out = Rig(tmp, spawn).start("--duration", "1.0", "-p", "hic_controller.max_joint_velocity:=0.05").finish()
    assert "runaway stopped: joint speed" in out.texts["hic_controller"], out.texts["hic_controller"]
    return out


def tank_empty(tmp, spawn) -> Outcome:
    from hic_common.bag import read_messages

    posture_c = "[1.5707963267948966, -1.5707963267948966, 1.5707963267948966, -1.5707963267948966]"
    out = Rig(tmp, spawn).start("--duration", "1.0", "-p", "hic_controller.passivity:=tank", "-p",
                                "hic_controller.stability_guard:=false", "-p",
                                f"hic_sim.initial_positions:={posture_c}").finish()
    status = [m for _t, _ty, _lt, m in read_messages(out.bag, ["/hic_controller/status"])]
    acting = [s for s in status if s.tank_acting]
    assert acting and min(s.tank_subtask_scale for s in acting) < 0.01, len(acting)
    assert not any(s.runaway_stopped for s in status)  # bounded: the runaway stop never trips
    assert all(np.isfinite(s.tank_energy) for s in status)
    return out


FR3 = (ROOT / "config" / "fr3.yaml").read_text()
PANDA = (ROOT / "config" / "panda.yaml").read_text()
FAR_GOAL = "['{t: 0.01, offset: [0.7, 0.0, 0.3]}']"  # 76 cm from the hand: out of the Panda's and the FR3's reach
REST = 0.01  # [rad/s] the brake's rest velocity


def braked_to_rest(out: Outcome, status_topic: str) -> None:
    """After the run's safe stop, against the brake's target (θ̇ decaying as e^(−t/T) from the stop): the fastest
    joint peaks within 50 ms of the stop and at most 10 % above its speed there (what the law's last command adds
    while the torque-rate limit unwinds it: the law was accelerating the arm), then slows without rising again
    by more than 5 REST (a plant's dry friction letting go near rest), every joint at rest (|θ̇| < REST) from 1 s
    after the stop to the end; the stop named in the summary, nothing lost on the way."""
    from hic_common.bag import read_messages

    def stamp(m) -> float:
        return m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec

    run = out.texts["hic run"]
    assert "faults seen           runaway stopped" in run and "holding at the end" in run, run
    assert "could not be handed on" not in "".join(out.texts.values()), out.texts
    stop = next(m.safe_stop_since for *_, m in read_messages(out.bag, [status_topic]) if m.runaway_stopped)
    js = [(stamp(m), np.abs(m.velocity).max()) for *_, m in read_messages(out.bag, ["/joint_states"])]
    t, speed = np.array([a for a, _ in js]), np.array([b for _, b in js])
    assert t[-1] >= stop + 1.5, f"the run ended {t[-1] - stop:.2f} s after the stop: too soon to see the hold"
    after = t >= stop
    t, speed = t[after], speed[after]
    k = int(np.argmax(speed))
    assert speed[k] <= 1.10 * speed[0] and t[k] - stop <= 0.05, (speed[k], speed[0], t[k] - stop)
    rise = speed[k:] - np.minimum.accumulate(speed[k:])
    assert rise.max() <= 5 * REST, f"sped up again by {rise.max():.4f} rad/s at t = {t[k + int(np.argmax(rise))]:.3f} s"
    late = t >= stop + 1.0
    assert speed[late].max() < REST, f"{speed[late].max():.4f} rad/s 1 s after the stop at t = {stop:.3f} s"


def runaway_realtime(tmp, spawn) -> Outcome:
    out = Rig(tmp, spawn, cfg_text=PANDA).start(
        "--duration", "3", "-p", "hic_sim.clock_mode:=realtime", "-p", "hic_disturbance.profile:=none",
        "-p", f"hic_controller.target_schedule:={FAR_GOAL}").finish()
    braked_to_rest(out, "/hic_controller/status")
    return out


def runaway_robot_loop(tmp, spawn) -> Outcome:
    out = Rig(tmp, spawn, cfg_text=PANDA).start(
        "--one-process", "--duration", "3", "-p", "hic_disturbance.profile:=none",
        "-p", f"hic_controller.target_schedule:={FAR_GOAL}").finish()
    braked_to_rest(out, "/hic_robot/status")
    assert "every cycle written" in out.texts["hic_robot"], out.texts["hic_robot"]
    return out


def runaway_fr3(tmp, spawn) -> Outcome:
    out = Rig(tmp, spawn, cfg_text=FR3).start(
        "--duration", "2.5", "-p", "hic_disturbance.profile:=none",
        "-p", f"hic_robot.target_schedule:={FAR_GOAL}").finish()
    braked_to_rest(out, "/hic_robot/status")
    assert "every cycle written" in out.texts["hic_robot"], out.texts["hic_robot"]
    return out


def disk_full(tmp, spawn) -> Outcome:
    def small_files() -> None:  # every process of the run: files of at most 1.5 MB; past it write() fails (EFBIG)
        import resource

        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (1_500_000, 1_500_000))

    out = Rig(tmp, spawn).start("--duration", "20", preexec_fn=small_files).finish()
    assert sorted(p.name for p in out.bag.iterdir()) == ["bag_0.mcap", "metadata.yaml"], list(out.bag.iterdir())
    from rosbags.highlevel import AnyReader

    with AnyReader([out.bag]) as reader:  # an outside reader opens the cut bag
        assert reader.message_count > 0
    return out


def data_lost(tmp, spawn) -> Outcome:
    import json

    from hic_common.bag import read_messages, read_metadata

    # a recorder that stalls (descheduled, a disk that blocks its writes) for 2 s while the realtime loop runs at
    # 1 kHz: the writers keep DEEP_DEPTH (1000) samples for it, the other ~1000 of each topic are gone
    rig = Rig(tmp, spawn).start("--duration", "4", "-p", "hic_sim.clock_mode:=realtime").stepping()
    recorder = rig.pid("hic_recorder")
    os.kill(recorder, signal.SIGSTOP)
    time.sleep(2.0)  # the stall itself (not a wait for anything)
    os.kill(recorder, signal.SIGCONT)
    out = rig.finish()
    lost = json.loads(read_metadata(out.bag)["hic_recording"]["lost"])
    got = sum(1 for _ in read_messages(out.bag, ["/joint_states"], decode=False))
    if not lost.get("/joint_states"):  # the recorder never received again after the stall: a tail, no gap
        tail = re.search(r"/joint_states holds (\d+) samples, the controller cycled on (\d+)", out.texts["hic run"])
        assert tail and int(tail.group(1)) == got < int(tail.group(2)), (got, lost, out.texts)
        assert "recording             DATA LOST" in out.texts["hic run"], out.texts
        return out
    said = f"/joint_states {lost['/joint_states']} of "
    assert said in out.texts["hic run"] and "recording             DATA LOST" in out.texts["hic run"], out.texts
    sent = int(out.texts["hic run"].split(said)[1].split(" ")[0])
    log = (tmp / "logs" / "hic_recorder.log").read_text()
    resent = int(log.split(" exact re-sends")[0].rsplit("; ", 1)[1]) if " exact re-sends" in log else 0
    # every sample the simulator sent: in the bag, counted lost, or an exact re-send the recorder dropped (counted,
    # over all topics: the overloaded realtime simulator publishes some states twice)
    assert got + lost["/joint_states"] <= sent <= got + lost["/joint_states"] + resent, (got, lost, sent, resent)
    return out


def robot_unreachable(tmp, spawn) -> Outcome:
    from hic_robot.franka import free_loopback

    address = free_loopback()  # nothing answers there
    out = Rig(tmp, spawn, cfg_text=FR3).start("-p", f"hic_robot.robot_ip:={address}").finish()
    out.robot_ip = address
    return out


def fr3_recording(tmp, spawn, duration: float = 1000.0) -> Rig:
    """config FR3 running against the simulated robot, its loop connected and its bag past 100 kB."""
    rig = Rig(tmp, spawn, cfg_text=FR3).start("--duration", str(duration))
    wait_for(lambda: rig.log_has("hic_robot", "torque control at 1 kHz") or rig.run.poll() is not None,
             timeout=90, what="the loop connected to the simulated robot")
    mcap = rig.bag / "bag_0.mcap"
    wait_for(lambda: mcap.exists() and mcap.stat().st_size > 100_000, timeout=60, what="the bag filling")
    return rig


def robot_lost(tmp, spawn) -> Outcome:
    """Beyond the row: the last status in the bag carries the robot's words."""
    rig = fr3_recording(tmp, spawn)
    os.kill(logged_pid(rig, r"\(franky-sim\) at \S+, pid (\d+)", "the simulated robot"), signal.SIGKILL)
    out = rig.finish()
    from hic_common.bag import read_messages

    last = [m for _t, _ty, _lt, m in read_messages(out.bag, ["/hic_robot/status"])][-1]
    assert last.fault_message == "robot error: libfranka: UDP receive: Timeout" and "robot error" in last.faults_seen
    return out


def robot_late(tmp, spawn) -> Outcome:
    """Beyond the row: the count of periods is the robot clock's, and the last status carries it."""
    rig = fr3_recording(tmp, spawn)
    pid = loop_pid(rig)
    os.kill(pid, signal.SIGSTOP)  # the robot's clock goes on in its own process
    time.sleep(0.5)  # the fault itself: half a second without a command (not a wait for anything)
    os.kill(pid, signal.SIGCONT)
    out = rig.finish()
    import re

    from hic_common.bag import read_messages

    said = re.search(r"communication_constraints_violation, as a real arm would stop: (\d+) periods",
                     out.texts["hic_robot"])
    assert said and int(said.group(1)) > 20, out.texts["hic_robot"]  # a Franka's limit, on the robot's clock
    last = [m for _t, _ty, _lt, m in read_messages(out.bag, ["/hic_robot/status"])][-1]
    assert "communication_constraints_violation" in last.fault_message and "robot error" in last.faults_seen
    return out


def logged_pid(rig: Rig, pattern: str, what: str) -> int:
    """The pid of a process hic_robot started, as its log names it (``pattern``'s group)."""
    import re

    found = wait_for(lambda: re.search(pattern, (rig.logs / "hic_robot.log").read_text()), timeout=30,
                     what=f"{what} named in hic_robot's log")
    return int(found.group(1))


def loop_pid(rig: Rig) -> int:
    """The pid of hic_robot's loop process."""
    return logged_pid(rig, r"the loop's process: pid (\d+)", "the loop's process")


def ros_side_stalled(tmp, spawn) -> Outcome:
    """Beyond the row: the node's process stopped half a second mid-run costs the robot no period and the bag
    no cycle."""
    rig = fr3_recording(tmp, spawn, duration=3.0)
    pid = rig.pid("hic_robot")
    os.kill(pid, signal.SIGSTOP)  # the node: the loop's process goes on
    time.sleep(0.5)  # the fault itself: half a second of a ROS side that does nothing (not a wait for anything)
    os.kill(pid, signal.SIGCONT)
    out = rig.finish()
    assert "robot error" not in out.texts["hic_robot"], out.texts["hic_robot"]
    return out


def loop_lost(tmp, spawn) -> Outcome:
    """Beyond the row: what reached the node before the kill is in the bag, readable."""
    rig = fr3_recording(tmp, spawn)
    os.kill(loop_pid(rig), signal.SIGKILL)
    return rig.finish()


def _sim(key: str, value):
    return lambda c: c["hic_sim"]["ros__parameters"].update({key: value})


PROVOKE = {
    "config_key": lambda t, s: refused(t, s, lambda c: c["hic_controller"]["ros__parameters"].update(
        ee_stifness=[5000.0, 5000.0])),
    "config_section": lambda t, s: refused(t, s, lambda c: c.update(hic_controler=c.pop("hic_controller"))),
    "yaml_error": lambda t, s: refused(t, s, cfg_text="hic_sim:\n  ros__parameters:\n    dt: [0.001\n"),
    "wrong_type": lambda t, s: refused(t, s, _sim("dt", "fast")),
    "nan_joint_state": bad_messages("nan"),
    "wrong_length": bad_messages("short"),
    "unknown_joint": bad_messages("names"),
    "nan_wrench": bad_messages("wrench"),
    "stale_input": stale_input,
    "point_input_missing": point_input_missing,
    "non_spd_gain": refused_live_gain("[-100.0, 100.0]"),
    "unrenderable_gain": refused_live_gain("[1e308, 100.0]", _says_the_nearest_accepted, _no_cycle_saw_it),
    "kill_sim": kill("hic_sim"),
    "kill_controller": kill("hic_controller"),
    "kill_disturbance": kill("hic_disturbance"),
    "kill_recorder": kill("hic_recorder"),
    "second_system": second_system,
    "intruder": intruder,
    "robot_unreachable": robot_unreachable,
    "robot_lost": robot_lost,
    "robot_late": robot_late,
    "ros_side_stalled": ros_side_stalled,
    "loop_lost": loop_lost,
    "runaway": runaway,
    "runaway_realtime": runaway_realtime,
    "runaway_robot_loop": runaway_robot_loop,
    "runaway_fr3": runaway_fr3,
    "tank_empty": tank_empty,
    "disk_full": disk_full,
    "data_lost": data_lost,
}


def assert_reported_once(text: str, message: str, quiet: float = 5.0) -> None:
    """Once, or (a node's log, a fault that recurs) at most once per ``quiet`` seconds, the later
    reports counting the recurrences: never at the rate of the loop."""
    lines = [line for line in text.splitlines() if message in line]
    if len(lines) > 1 and all(line.startswith("[") for line in lines):
        stamps = [float(line.split("] [", 1)[1].split("]", 1)[0]) for line in lines]
        assert all(b - a >= quiet - 0.1 for a, b in zip(stamps, stamps[1:], strict=False)), lines
        return
    assert len(lines) == 1, f"reported {len(lines)} times, not once:\n{text}"


def test_every_row_is_provoked():
    assert sorted(PROVOKE) == sorted(f.key for f in FAULTS)


# rows that need the machine to themselves: realtime clocks, the FR3 against franky-sim, wall-clock timeouts
SOLO = {"stale_input", "data_lost", "runaway_realtime", "runaway_robot_loop", "runaway_fr3", "robot_lost",
        "robot_late", "ros_side_stalled", "loop_lost"}  # (robot_unreachable: nothing runs, nothing to time)


def test_every_solo_row_is_a_row():
    assert SOLO <= {f.key for f in FAULTS}


@pytest.mark.parametrize("fault", [pytest.param(f, id=f.key, marks=[pytest.mark.solo] if f.key in SOLO else [])
                                   for f in FAULTS])
def test_fault(fault: Fault, tmp_path, spawn, own_domain):
    from hic_common.bag import read_messages

    out = PROVOKE[fault.key](tmp_path, spawn)
    message = fault.message.format(config=tmp_path / "config.yaml", domain=own_domain, robot_ip=out.robot_ip)
    text = out.texts.get(fault.where, "")
    assert message in text, f"expected in {fault.where}: {message!r}\n--- got:\n" + "\n".join(
        f"[{k}]\n{v}" for k, v in out.texts.items())
    assert_reported_once(text, message)
    assert out.code == fault.exit_code, out.texts
    assert "Traceback" not in out.texts.get("hic run", ""), out.texts["hic run"]
    if fault.exit_code == 2:  # refused: nothing started, nothing recorded
        assert out.bag is None and not (tmp_path / "logs" / "hic_sim.log").exists()
        return
    assert out.bag is not None, "the run recorded no bag"
    commands = [m.data for _t, _ty, _lt, m in read_messages(out.bag, ["/effort_controller/commands"])]
    states = list(read_messages(out.bag, ["/joint_states"], decode=False))
    assert commands and states, f"the bag holds {len(commands)} commands and {len(states)} states"
    assert all(np.isfinite(c).all() for c in commands), "a NaN effort was published"
