"""A bag on a full disk (here: a file-size limit, ``ulimit -f``, which needs no privileges): the writer stops with
one message, the file is sealed at its last complete chunk, and rosbags, mcap and hic's own reader read every
message up to there; metadata.yaml agrees and no .tmp is left."""

from __future__ import annotations

import pathlib
import subprocess
import sys
import textwrap

import yaml

from hic_common.bag import read_messages

WRITER = textwrap.dedent("""
    import os, pathlib, resource, signal, sys
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # past the limit: EFBIG from write(), as ENOSPC on a full disk
    resource.setrlimit(resource.RLIMIT_FSIZE, (int(sys.argv[2]),) * 2)
    from hic_common.bag import BagFull, BagWriter
    w = BagWriter(pathlib.Path(sys.argv[1]), chunk_size=64 * 1024)
    w.add_topic("/x", "std_msgs/msg/String")
    text = b"\\x00\\x01\\x00\\x00" + (200).to_bytes(4, "little")
    for i in range(100_000):
        try:
            w.write("/x", text + os.urandom(100).hex()[:199].encode() + b"\\0", i * 1_000_000)
        except BagFull as exc:
            print("FULL", i, exc)
            break
    w.close()
""")


def test_a_bag_cut_by_a_full_disk_is_sealed_and_reads_in_rosbags_mcap_and_hic(tmp_path):
    bag = tmp_path / "bag"
    r = subprocess.run([sys.executable, "-c", WRITER, str(bag), str(400_000)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0 and r.stdout.startswith("FULL"), r.stdout + r.stderr
    tried = int(r.stdout.split()[1])
    assert "recording stopped" in r.stdout and "File too large" in r.stdout and "messages written" in r.stdout
    assert sorted(p.name for p in bag.iterdir()) == ["bag_0.mcap", "metadata.yaml"]  # no metadata.yaml.tmp
    assert (bag / "bag_0.mcap").stat().st_size <= 400_000

    ours = [m.data for _t, _ty, _lt, m in read_messages(bag)]
    from mcap.reader import make_reader

    with open(bag / "bag_0.mcap", "rb") as f:
        by_mcap = sum(1 for _ in make_reader(f).iter_messages())
    from rosbags.highlevel import AnyReader

    with AnyReader([pathlib.Path(bag)]) as reader:
        by_rosbags = sum(1 for _ in reader.messages())
    said = int(r.stdout.split(": ")[3].split()[0])  # "... (N MB free there): M messages written, ..."
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert 0 < len(ours) < tried  # the chunk that did not fit is gone, every complete one is there
    assert len(ours) == by_mcap == by_rosbags == said == meta["message_count"], (len(ours), by_mcap, by_rosbags)
