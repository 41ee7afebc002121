"""ROS domains on this machine: which ROS_DOMAIN_ID no DDS participant uses.

A DDS participant of domain d binds UDP ports in 7400 + 250 d ... 7400 + 250 d + 249 (the RTPS
port mapping, PB = 7400, DG = 250: :func:`rtps_ports`): a domain none of whose ports is bound has nobody on it here.
"""

from __future__ import annotations

import pathlib
import random

from .errors import HicError

__all__ = ["bound_udp_ports", "rtps_ports", "domain_in_use", "local_participants", "free_domain", "NoFreeDomain"]


class NoFreeDomain(HicError):
    """Every ROS_DOMAIN_ID of the range asked for has DDS participants on this machine."""


def bound_udp_ports() -> set[int]:
    """Local UDP ports bound by any process of this machine (from /proc/net/udp and udp6)."""
    bound: set[int] = set()
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            lines = pathlib.Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            bound.add(int(line.split()[1].rsplit(":", 1)[1], 16))
    return bound


def rtps_ports(domain: int) -> range:
    """``domain``'s UDP ports by the RTPS port mapping: PB + DG d ... PB + DG (d + 1) - 1 (PB = 7400, DG = 250)."""
    return range(7400 + 250 * domain, 7400 + 250 * (domain + 1))


def domain_in_use(domain: int, bound: set[int] | None = None) -> bool:
    """Whether any process binds a port of ``domain``'s RTPS range."""
    bound = bound_udp_ports() if bound is None else bound
    ports = rtps_ports(domain)
    return any(port in ports for port in bound)


def local_participants(domain: int, bound: set[int] | None = None) -> int:
    """How many DDS participants of this machine are on ``domain``: each binds its metatraffic unicast port
    PB + DG d + 10 + 2 i (participant index i, the RTPS port mapping's d1 = 10, PG = 2)."""
    bound = bound_udp_ports() if bound is None else bound
    metatraffic = rtps_ports(domain)[10::2]
    return sum(1 for port in bound if port in metatraffic)


def free_domain(first: int = 1, last: int = 101) -> int:
    """A ROS_DOMAIN_ID in ``first..last`` no DDS participant on this machine uses, taken in random
    order so that two callers asking at once rarely take the same one."""
    bound = bound_udp_ports()
    candidates = list(range(first, last + 1))
    random.shuffle(candidates)
    for d in candidates:
        if not domain_in_use(d, bound):
            return d
    raise NoFreeDomain(f"no free ROS_DOMAIN_ID in {first}..{last} (every one has DDS participants)")
