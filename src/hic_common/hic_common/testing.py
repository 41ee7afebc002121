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

__all__ = ["wait_for", "spawn", "rclpy_context", "PYTHON", "share"]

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
