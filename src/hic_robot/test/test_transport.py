"""hic_robot's DDS transport (hic_robot.transport): UDP, no Fast DDS shared memory, chosen before rclpy.init —
the rules on plain environments, then two real processes on a domain of their own: a participant made with the
choice opens no shared-memory port and still meets a node of the default (LOCALHOST, shared memory) kind."""

from __future__ import annotations

import os
import pathlib
import re
import subprocess
import xml.etree.ElementTree as ET

from hic_common.testing import PYTHON, wait_for
from hic_robot.transport import KEEP_SHM, PEERS, choose_transport, loopback_profile, metatraffic_port

NS = {"p": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_localhost_discovery_gets_a_loopback_udp_profile_and_the_range_fast_dds_keeps_it_under(tmp_path):
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": "7"}
    note = choose_transport(env, where=tmp_path)
    path = pathlib.Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"])
    assert path.parent == tmp_path and "UDP on the loopback" in note and str(path) in note
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"  # rmw_fastrtps would replace the profile under LOCALHOST
    root = ET.fromstring(path.read_text())
    assert root.find(".//p:useBuiltinTransports", NS).text == "false"  # no shared memory
    assert [a.text for a in root.findall(".//p:interfaceWhiteList/p:address", NS)] == ["127.0.0.1"]
    ports = [int(p.text) for p in root.findall(".//p:initialPeersList//p:port", NS)]
    assert ports == [7400 + 250 * 7 + 10 + 2 * k for k in range(PEERS)]  # every participant slot of domain 7


def test_a_robot_network_gets_udp_only_and_a_users_own_choice_is_kept():
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    assert "UDPv4 only" in choose_transport(env) and env["FASTDDS_BUILTIN_TRANSPORTS"] == "UDPv4"
    for own in ({"FASTRTPS_DEFAULT_PROFILES_FILE": "/x.xml"}, {"FASTDDS_BUILTIN_TRANSPORTS": "DEFAULT"}):
        env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", **own}
        note = choose_transport(env)
        assert env == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", **own}  # untouched
        assert "yours" in note and "shared memory" in note
    env = {KEEP_SHM: "1", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    assert "can stall the loop" in choose_transport(env) and len(env) == 2
    env = {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
    assert choose_transport(env) == "" and len(env) == 1


def test_the_discovery_ports_are_rtps_well_known_ones():
    assert metatraffic_port(0, 0) == 7410 and metatraffic_port(232, PEERS - 1) < 65536
    assert loopback_profile(0, peers=2).count("<locator>") == 2


PUBLISHER = """
import os, sys, time
from hic_robot.transport import choose_transport
print(choose_transport(where=__import__("pathlib").Path(sys.argv[1])), flush=True)
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("udp_side")
pub = node.create_publisher(String, "/transport_probe", 10)
for k in range(600):
    pub.publish(String(data=str(k)))
    if k == 100:
        shm = [l.split()[-1] for l in open("/proc/self/maps") if "/dev/shm/fastrtps_port" in l]
        print("shm ports", len(shm), flush=True)
    time.sleep(0.02)
"""

SUBSCRIBER = """
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("shm_side")
node.create_subscription(String, "/transport_probe", lambda m: print("got", m.data, flush=True), 10)
while rclpy.ok():
    rclpy.spin_once(node, timeout_sec=0.1)
"""


def test_a_participant_made_so_opens_no_shared_memory_port_and_meets_a_default_localhost_node(tmp_path):
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "PYTHONUNBUFFERED": "1"}
    for name in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE", "FASTDDS_BUILTIN_TRANSPORTS",
                 KEEP_SHM):
        env.pop(name, None)
    sub_out, pub_out = tmp_path / "sub.txt", tmp_path / "pub.txt"
    with open(sub_out, "w") as so, open(pub_out, "w") as po:
        sub = subprocess.Popen([PYTHON, "-c", SUBSCRIBER], stdout=so, stderr=subprocess.STDOUT, env=env)
        pub = subprocess.Popen([PYTHON, "-c", PUBLISHER, str(tmp_path)], stdout=po, stderr=subprocess.STDOUT, env=env)
        try:
            wait_for(lambda: "got" in sub_out.read_text(), timeout=30, what="the LOCALHOST node got the data")
            # the whole line (unbuffered, print writes its parts one by one: "shm ports" can be read before its count)
            wait_for(lambda: re.search(r"shm ports \d+\n", pub_out.read_text()), timeout=30,
                     what="the UDP side's shared-memory count")
        finally:
            for p in (pub, sub):
                p.kill()
                p.wait()
    said = pub_out.read_text()
    assert "UDP on the loopback" in said
    assert "shm ports 0" in said, said  # the shared memory the stall comes from is never opened
    got = [int(line.split()[1]) for line in sub_out.read_text().splitlines() if line.startswith("got")]
    assert got == sorted(got) and len(got) >= 1
