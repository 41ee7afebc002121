"""The simulator node: bad commands refused, a runaway stops it, realtime pacing and deadline misses, pausing."""

from __future__ import annotations

import subprocess
import time

import pytest
import yaml

from hic_common.testing import PYTHON

from ros_rig import CONFIG, hic_cli, node_cmd, stamp


def test_sim_rejects_bad_command_and_stops_on_runaway(spawn, listener, tmp_path):
    from std_msgs.msg import Float64MultiArray

    cfg = tmp_path / "sim.yaml"
    cfg.write_text(yaml.safe_dump({"hic_sim": {"ros__parameters": {
        "robot": "planar4", "clock_mode": "lockstep", "max_joint_velocity": 5.0}}}))
    sim = spawn(node_cmd("hic_sim", "hic_sim", cfg))
    pub = listener.node.create_publisher(Float64MultiArray, "/effort_controller/commands", 10)
    listener.wait(lambda: listener.got["/joint_states"], timeout=30, what="state 0")
    pub.publish(Float64MultiArray(data=[1.0, float("nan"), 0.0, 0.0]))  # rejected, the sim keeps waiting
    pub.publish(Float64MultiArray(data=[1.0, 2.0]))
    t_end = time.monotonic() + 0.5
    listener.wait(lambda: time.monotonic() > t_end, what="a while")
    assert len(listener.got["/joint_states"]) == 1 and sim.poll() is None
    # a huge torque: the joints speed past max_joint_velocity and the sim stops with a message
    def push():
        pub.publish(Float64MultiArray(data=[500.0, 0.0, 0.0, 0.0]))
        return sim.poll() is not None
    listener.wait(push, timeout=60, what="the runaway stop")
    out = sim.stdout.read()
    assert sim.returncode == 3 and "runaway" in out and "max_joint_velocity" in out, out
    assert "command rejected" in out and out.count("command rejected") == 1


@pytest.mark.solo  # realtime on the wall clock
def test_realtime_mode_runs_on_the_wall_clock_and_reports_deadline_misses(tmp_path):
    r = subprocess.run([PYTHON, "-m", "hic_tools.cli", "run", str(CONFIG), "--duration", "1.0", "--quiet",
                        "-p", "hic_sim.clock_mode:=realtime", "-p", "hic_disturbance.profile:=none",
                        "-p", "hic_sim.realtime_priority:=10", "--logdir", str(tmp_path)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    log = (tmp_path / "hic_sim.log").read_text()
    assert "reached duration 1.0 s after 1000 steps" in log and "missed their deadline" in log, log
    assert "SCHED_FIFO priority 10" in log or "realtime_priority 10 refused" in log, log
    # realtime_cpu_latency (default 0 us): held, or a warning that names why not (not root)
    assert "CPU wake-up latency held at 0 us" in log or "realtime_cpu_latency 0 us not held" in log, log
    stamps = [float(x.split("[")[2].split("]")[0]) for x in log.splitlines() if x.startswith("[INFO]")]
    assert stamps[-1] - stamps[0] >= 0.95  # paced by the wall clock, not faster
    assert "end-effector error" in r.stdout  # the controller answered


@pytest.mark.solo  # realtime on the wall clock
def test_paused_realtime_simulation_stops_sim_time_and_resumes(spawn, latest, tmp_path):
    """hic_sim.paused, set live in a realtime run: the states' sim time stops (the clock holds) for as long
    as it is set, then runs on."""
    spawn([PYTHON, "-m", "hic_tools.cli", "run", str(CONFIG), "--duration", "60", "--quiet", "-p",
           "hic_sim.clock_mode:=realtime", "-p", "hic_disturbance.profile:=none", "--logdir", str(tmp_path)])
    js = latest.got["/joint_states"]
    latest.wait(lambda: js and stamp(js[-1]) > 0.2, timeout=120, what="the realtime run")

    def param(value: str) -> None:
        r = hic_cli("param", "set", "hic_sim", "paused", value)
        assert r.returncode == 0, r.stdout + r.stderr

    param("true")
    log = tmp_path / "hic_sim.log"
    latest.wait(lambda: "paused (paused: false resumes)" in log.read_text(), timeout=30, what="the pause")
    drain = time.monotonic() + 0.3  # the newest state (this listener spins only while it waits)
    latest.wait(lambda: time.monotonic() > drain, what="the newest state")
    t_paused = stamp(js[-1])
    until = time.monotonic() + 0.5
    latest.wait(lambda: time.monotonic() > until, what="half a second of wall time")
    assert stamp(js[-1]) - t_paused < 0.02, (t_paused, stamp(js[-1]))  # held (a step or two in flight at most)
    param("false")
    latest.wait(lambda: stamp(js[-1]) > t_paused + 0.2, timeout=30, what="sim time running again")
