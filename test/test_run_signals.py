"""`hic run` ends every node together when it is told to stop (SIGTERM, SIGHUP, SIGINT)."""

from __future__ import annotations

import shutil
import signal
import subprocess

import pytest

from hic_common.testing import PYTHON, wait_for

from ros_rig import CONFIG


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_hic_run_ends_every_node_when_it_is_told_to_stop(tmp_path, sig):
    """kill, a closed terminal or Ctrl-C on `hic run` (even started with SIGINT ignored, as a
    background job of a script is): it stops every node it started and exits non-zero."""
    cfg = tmp_path / f"run_{sig.name}.yaml"
    shutil.copy(CONFIG, cfg)
    run = subprocess.Popen([PYTHON, "-m", "hic_tools.cli", "run", str(cfg), "--duration", "1000", "--quiet",
                            "--logdir", str(tmp_path / "logs")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))  # noqa: PLW1509

    def children():
        out = subprocess.run(["pgrep", "-f", str(cfg)], capture_output=True, text=True).stdout.split()
        return [int(p) for p in out if int(p) != run.pid]

    try:
        log = tmp_path / "logs" / "hic_sim.log"
        wait_for(lambda: log.exists() and "step 0" in log.read_text(), timeout=60, what="the sim to start")
        assert len(children()) == 3  # sim, controller, disturbance
        run.send_signal(sig)
        run.communicate(timeout=60)
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode != 0
    wait_for(lambda: not children(), timeout=10, what="every child process to end")


def test_a_killed_hic_run_leaves_no_node_behind_and_its_bag_reads(tmp_path):
    """SIGKILL (or a crash) gives hic run no chance to stop its nodes, which run in sessions of their own: each
    sees its supervisor gone within a second, says so in its log and ends as on Ctrl-C; the recorder seals the
    bag (an outside reader opens it, every topic's last state there)."""
    from rosbags.highlevel import AnyReader

    cfg = tmp_path / "run_killed.yaml"
    shutil.copy(CONFIG, cfg)
    bag, logs = tmp_path / "bag", tmp_path / "logs"
    run = subprocess.Popen([PYTHON, "-m", "hic_tools.cli", "run", str(cfg), "--duration", "1000", "--quiet",
                            "--bag", str(bag), "--logdir", str(logs)], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)

    def children():
        out = subprocess.run(["pgrep", "-f", str(cfg)], capture_output=True, text=True).stdout.split()
        return [int(p) for p in out if int(p) != run.pid]

    try:
        log = logs / "hic_sim.log"
        wait_for(lambda: log.exists() and "step 0" in log.read_text(), timeout=60, what="the sim to start")
        assert len(children()) == 4  # sim, controller, disturbance, recorder
        run.kill()
        run.communicate(timeout=60)
    finally:
        if run.poll() is None:
            run.kill()
    wait_for(lambda: not children(), timeout=30, what="every node to end without its supervisor")
    for node in ("hic_sim", "hic_controller", "hic_disturbance", "hic_recorder"):
        text = (logs / f"{node}.log").read_text()
        assert f"hic run (pid {run.pid}) that started this node is gone" in text, (node, text)
    assert (bag / "metadata.yaml").exists()
    with AnyReader([bag]) as reader:  # sealed: the summary written, readable from outside
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts["/joint_states"] > 0 and counts["/effort_controller/commands"] > 0, counts
