"""Test helpers shared by every hic package's tests: ``wait_for``, the ``spawn`` and
``rclpy_context`` fixtures. Each package's ``test/conftest.py`` imports the fixtures from here,
so that its tests run on their own (``colcon test``, ``pytest src/<pkg>/test``)."""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from typing import TypeVar

import pytest

__all__ = ["wait_for", "spawn", "rclpy_context", "own_domain", "pick_domain", "domain_env", "worker_domains", "PYTHON",
           "share", "small_arm_urdf"]

T = TypeVar("T")
PYTHON = sys.executable
"""The interpreter the tests run with (the project's .venv): child processes use it too."""


def wait_for(predicate: Callable[[], T], timeout: float = 10.0, spin: Callable[[], None] | None = None,
             what: str = "condition") -> T:
    """Poll ``predicate`` (spinning ``spin`` between polls) until it is truthy; fail after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:.1f} s waiting for {what}")
        if spin is not None:
            spin()
        else:
            time.sleep(0.01)


@pytest.fixture
def spawn() -> Iterator[Callable[..., subprocess.Popen]]:
    """Start processes for a test; every one is ended (SIGINT, then SIGKILL) at teardown."""
    procs: list[subprocess.Popen] = []

    def _spawn(args: list[str], **kwargs) -> subprocess.Popen:
        kwargs.setdefault("stdout", subprocess.PIPE)
        kwargs.setdefault("stderr", subprocess.STDOUT)
        kwargs.setdefault("text", True)
        kwargs.setdefault("env", os.environ.copy())
        p = subprocess.Popen(args, **kwargs)
        procs.append(p)
        return p

    yield _spawn
    for p in procs:
        if p.poll() is None:
            p.send_signal(2)
    for p in procs:
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


TEST_DOMAINS = (102, 232)
"""The ROS_DOMAIN_IDs tests take theirs from (``hic run --domain auto`` picks in 1..101)."""


def worker_domains(worker: str | None = None, count: int | None = None) -> tuple[int, int]:
    """The part of :data:`TEST_DOMAINS` one pytest-xdist worker takes its domains from (``gw0``, ``gw1``, ...: one
    slice each, so that two workers never pick the same domain at once); the whole range outside xdist. ``worker``
    and ``count`` default to xdist's PYTEST_XDIST_WORKER and PYTEST_XDIST_WORKER_COUNT."""
    first, last = TEST_DOMAINS
    worker = worker or os.environ.get("PYTEST_XDIST_WORKER")
    if not worker or not worker.startswith("gw"):
        return first, last
    n = count or int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    i = int(worker[2:])
    size = (last - first + 1) // max(n, 1)
    return first + i * size, first + (i + 1) * size - 1


def pick_domain() -> int:
    """A ROS_DOMAIN_ID for one test or shared run: ``HIC_TEST_DOMAIN_ID`` when set, else one no process on this
    machine uses, from this xdist worker's part of :data:`TEST_DOMAINS`."""
    from hic_common.domain import free_domain

    pinned = os.environ.get("HIC_TEST_DOMAIN_ID")
    return int(pinned) if pinned else free_domain(*worker_domains())


def domain_env() -> dict[str, str]:
    """This process's environment with a ROS_DOMAIN_ID of its own (:func:`pick_domain`), for the processes a
    module- or session-scoped fixture starts: such a fixture is set up before the test's :func:`own_domain`, so
    without it a shared run would take the whole pytest run's domain, the one another worker's shared run takes
    too (``hic run`` then refuses: another hic system is running there)."""
    return dict(os.environ, ROS_DOMAIN_ID=str(pick_domain()))


@pytest.fixture(autouse=True)
def own_domain(monkeypatch) -> int:
    """Every test on a ROS_DOMAIN_ID of its own, one no process on this machine uses when it starts
    (autouse: set before any node or rclpy context of the test): nodes another test killed, whose
    participants other DDS caches keep for their lease, and other runs on the machine cannot talk
    into it. ``HIC_TEST_DOMAIN_ID`` pins one domain for every test instead."""
    domain = pick_domain()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    return domain


@pytest.fixture
def rclpy_context():
    """A fresh rclpy context for one test, shut down afterwards."""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    ctx.try_shutdown()


def share(pkg: str) -> pathlib.Path:
    """The installed ``share/<pkg>`` folder (the configs: ``share('hic_tools') / 'config'``)."""
    from ament_index_python.packages import get_package_share_directory

    return pathlib.Path(get_package_share_directory(pkg))


def small_arm_urdf(continuous: bool = True) -> str:
    """A small serial arm no built-in knows, for tests of "your own URDF": a base yaw joint (continuous
    when ``continuous``), three pitch joints, links 0.1/0.3/0.3/0.1 m with masses and inertias, and
    a fixed ``tool`` frame at the tip. 4 joints: a 3-D position task leaves a 1-D null space."""
    links = [("link1", 0.1, 2.0), ("link2", 0.3, 1.5), ("link3", 0.3, 1.0), ("link4", 0.1, 0.5)]
    axes = ["0 0 1", "0 1 0", "0 1 0", "0 1 0"]
    out = ['<?xml version="1.0"?>', '<robot name="small_arm">', '  <link name="base_link"/>']
    parent, offset = "base_link", 0.05
    for i, ((name, length, mass), axis) in enumerate(zip(links, axes, strict=True)):
        kind = "continuous" if (i == 0 and continuous) else "revolute"
        limit = '<limit effort="500" velocity="20"/>' if kind == "continuous" else \
            '<limit lower="-3.0" upper="3.0" effort="500" velocity="20"/>'
        c = length / 2
        ixx = mass * length**2 / 12 + 1e-3
        out += [f'  <joint name="joint{i + 1}" type="{kind}">', f'    <parent link="{parent}"/>',
                f'    <child link="{name}"/>', f'    <origin xyz="0 0 {offset}" rpy="0 0 0"/>',
                f'    <axis xyz="{axis}"/>', f'    {limit}', '  </joint>',
                f'  <link name="{name}">', '    <inertial>', f'      <origin xyz="0 0 {c}" rpy="0 0 0"/>',
                f'      <mass value="{mass}"/>',
                f'      <inertia ixx="{ixx:.6g}" ixy="0" ixz="0" iyy="{ixx:.6g}" iyz="0" izz="2e-3"/>',
                '    </inertial>', '  </link>']
        parent, offset = name, length
    out += ['  <joint name="tool_joint" type="fixed">', f'    <parent link="{parent}"/>', '    <child link="tool"/>',
            f'    <origin xyz="0 0 {offset}" rpy="0 0 0"/>', '  </joint>', '  <link name="tool"/>', '</robot>', '']
    return "\n".join(out)
