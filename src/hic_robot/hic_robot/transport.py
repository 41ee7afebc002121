"""hic_robot's DDS transport: UDP, never Fast DDS's shared memory, chosen before ``rclpy.init``.

Why: Fast DDS 2.14 (the version ROS 2 Jazzy ships) opens a shared-memory port the first time one of a process's
writers meets a reader in another process, and runs a health check on it that can wait ~1/3 s, inside the
participant's send lock (eProsima/Fast-DDS issue 6535). Every other send of that process waits behind it —
including the loop's own publish, which holds Python's GIL meanwhile (rclpy's publish keeps it), so the whole
loop stops: ~300 periods of a 1 kHz robot without a torque, where a real arm stops after 20. It happens when any
new reader appears: a launch's other nodes in the first second, ``hic view``, ``hic param``, a ``ros2 topic
echo`` started mid-run. Over UDP the first contact costs no wait; the loop's process then never opens a
shared-memory port (the other nodes keep theirs among themselves).

What is chosen, from the environment (the first that applies):

- another RMW than Fast DDS, or ``HIC_ROBOT_FASTDDS_SHM=1``: nothing changes;
- the user's own Fast DDS profile (``FASTRTPS_DEFAULT_PROFILES_FILE``/``FASTDDS_DEFAULT_PROFILES_FILE``) or
  ``FASTDDS_BUILTIN_TRANSPORTS``: kept as it is (the note says to leave shared memory out of it);
- discovery on this host only (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, hic's default): a profile with UDP on
  127.0.0.1 only and the host's participants as initial peers, written next to the node's log; the range is then
  given to Fast DDS as SUBNET, as rmw_fastrtps would otherwise put its own transports (shared memory among
  them) in place of the profile's — the profile keeps discovery on the loopback;
- otherwise (a robot's network): ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``.
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import MutableMapping

__all__ = ["KEEP_SHM", "PEERS", "choose_transport", "loopback_profile", "metatraffic_port"]

KEEP_SHM = "HIC_ROBOT_FASTDDS_SHM"  # "1": leave Fast DDS's transports as they are (shared memory included)
PEERS = 48  # participants per host probed on the loopback (Fast DDS's own default probes 4)
PROFILE_FILES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def metatraffic_port(domain: int, participant: int) -> int:
    """The UDP port a participant takes discovery traffic on (RTPS's well-known ports: 7400 + 250·domain + 10 +
    2·participant, Fast DDS's defaults)."""
    return 7400 + 250 * domain + 10 + 2 * participant


def loopback_profile(domain: int, peers: int = PEERS) -> str:
    """A Fast DDS XML profile: one UDPv4 transport on 127.0.0.1 only, no built-in transports (no shared memory),
    and every participant slot 0..peers-1 of ``domain`` on this host as an initial peer."""
    locators = "".join(f"<locator><udpv4><address>127.0.0.1</address><port>{metatraffic_port(domain, p)}</port>"
                       "</udpv4></locator>" for p in range(peers))
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<!-- written by hic_robot (hic_robot/transport.py): UDP on the loopback, no shared memory -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>hic_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="hic_robot_udp_loopback" is_default_profile="true">
    <rtps>
      <builtin><initialPeersList>{locators}</initialPeersList></builtin>
      <userTransports><transport_id>hic_udp_loopback</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
"""


def choose_transport(environ: MutableMapping[str, str] = os.environ, where: pathlib.Path | None = None) -> str:
    """Set hic_robot's DDS transport in ``environ`` (call it before ``rclpy.init``; see the module for the rules).
    ``where``: the folder for the loopback profile (default: the ROS log folder). Returns one line saying what
    was chosen, for the node's log."""
    if not environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp").startswith("rmw_fastrtps"):
        return ""
    if environ.get(KEEP_SHM) == "1":
        return (f"DDS transport: Fast DDS's own, shared memory included ({KEEP_SHM}=1): a new reader of this node's "
                "topics can stall the loop ~0.3 s (docs/robot_loop.md)")
    own = [name for name in (*PROFILE_FILES, "FASTDDS_BUILTIN_TRANSPORTS") if environ.get(name)]
    if own:
        return (f"DDS transport: yours ({', '.join(own)}); leave Fast DDS's shared memory out of it, or a new reader "
                "can stall the loop ~0.3 s (docs/robot_loop.md)")
    localhost = (environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST"
                 or (not environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") and environ.get("ROS_LOCALHOST_ONLY") == "1"))
    if not localhost:
        environ["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
        return "DDS transport: UDPv4 only (no shared memory: docs/robot_loop.md)"
    try:
        domain = int(environ.get("ROS_DOMAIN_ID") or 0)
    except ValueError:
        domain = 0  # rcl rejects it with its own message
    folder = where or pathlib.Path(environ.get("ROS_LOG_DIR") or pathlib.Path.home() / ".ros" / "log")
    path = folder / f"hic_robot_fastdds_{os.getpid()}.xml"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        path.write_text(loopback_profile(domain))
    except OSError as exc:
        return (f"DDS transport: Fast DDS's own, shared memory included: cannot write {path} ({exc}); a new reader "
                "can stall the loop ~0.3 s (docs/robot_loop.md)")
    environ[PROFILE_FILES[0]] = str(path)
    environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"  # else rmw_fastrtps sets its own transports (see the module)
    environ.pop("ROS_LOCALHOST_ONLY", None)
    return f"DDS transport: UDP on the loopback only, no shared memory (profile {path}; docs/robot_loop.md)"
