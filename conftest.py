"""Shared pytest helpers for all of hic's tests (repo root, so every test dir sees them)."""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys
import time
from typing import Callable, Iterator, TypeVar

import pytest

ROOT = pathlib.Path(__file__).resolve().parent
T = TypeVar("T")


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


PYTHON = sys.executable
