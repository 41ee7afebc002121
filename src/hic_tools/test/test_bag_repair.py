"""``hic bag repair``: a recorder killed with SIGKILL mid-run leaves a bag without its end; the repair cuts it to
its last complete record and seals it, and rosbags (which needs the end) then reads every complete chunk."""

from __future__ import annotations

import pathlib
import signal
import subprocess
import sys
import textwrap

import pytest

from hic_common.bag import read_messages
from hic_common.testing import PYTHON, wait_for

WRITER = textwrap.dedent("""
    import os, pathlib, sys, time
    from hic_common.bag import BagWriter
    w = BagWriter(pathlib.Path(sys.argv[1]), chunk_size=16 * 1024)
    w.add_topic("/x", "std_msgs/msg/String")
    text = b"\\x00\\x01\\x00\\x00" + (200).to_bytes(4, "little")
    i = 0
    while True:
        w.write("/x", text + os.urandom(100).hex()[:199].encode() + b"\\0", i * 1_000_000)
        i += 1
        if i == 2_000:
            pathlib.Path(sys.argv[2]).write_text("ready")
            time.sleep(60)  # killed here, a chunk half built
""")


def test_a_bag_of_a_killed_recorder_is_repaired_and_reads_in_rosbags(tmp_path):
    from rosbags.highlevel import AnyReader

    bag, ready = tmp_path / "bag", tmp_path / "ready"
    p = subprocess.Popen([sys.executable, "-c", WRITER, str(bag), str(ready)])
    try:
        wait_for(lambda: ready.exists() or p.poll() is not None, timeout=60, what="the writer's 2,000 messages")
        p.send_signal(signal.SIGKILL)
        p.wait(10)
    finally:
        if p.poll() is None:
            p.kill()
    with open(bag / "bag_0.mcap", "ab") as f:  # and a record the crash cut short (a chunk of 1 MB, 91 bytes of it)
        f.write(bytes([0x06]) + (1_000_000).to_bytes(8, "little") + bytes(82))
    with pytest.raises(Exception, match="magic"):  # as the kill left it: no end, rosbags refuses it
        with AnyReader([bag]):
            pass
    before = sum(1 for _ in read_messages(bag, decode=False))  # hic's reader: every complete chunk
    r = subprocess.run([PYTHON, "-m", "hic_tools.cli", "bag", "repair", str(bag)], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0 and "cut 91 bytes" in r.stdout and "sealed" in r.stdout, r.stdout + r.stderr
    with AnyReader([bag]) as reader:
        by_rosbags = sum(1 for _ in reader.messages())
    assert 0 < before == by_rosbags <= 2_000, (before, by_rosbags)
    again = subprocess.run([PYTHON, "-m", "hic_tools.cli", "bag", "repair", str(bag)], capture_output=True, text=True,
                           timeout=60)
    assert again.returncode == 0 and "left as it is" in again.stdout, again.stdout
    assert pathlib.Path(bag, "bag_0.mcap").stat().st_size > 0
