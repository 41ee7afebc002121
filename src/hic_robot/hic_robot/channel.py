"""What crosses between the loop's process and its ROS side: framed messages over a pipe, one wrench in shared memory.

A frame is a 4-byte little-endian length and a pickle. The loop's side writes without ever blocking a cycle
(:class:`Sender`: the pipe non-blocking, what does not fit kept in order for the next window); the ROS side reads
in a thread of its own (:class:`Receiver`). The newest ``/external_wrench`` reaches the loop without any wake-up
of its process: :class:`SharedWrench`, a sequence-locked sample in a memfd both processes map.
"""

from __future__ import annotations

import errno
import fcntl
import mmap
import os
import pickle
import select
import struct
import time

import numpy as np

__all__ = ["Sender", "Receiver", "SharedWrench", "ChannelClosed", "PIPE_SIZE"]

PIPE_SIZE = 1 << 20  # [bytes] the pipe's buffer asked of the kernel (Linux's default is 64 KiB)
_LEN = struct.Struct("<I")
F_SETPIPE_SZ = 1031  # fcntl's F_SETPIPE_SZ on Linux (Python 3.11's fcntl lacks the name)


class ChannelClosed(EOFError):
    """The other process closed its end (it ended, or was killed)."""


def grow(fd: int, size: int = PIPE_SIZE) -> None:
    """Ask the kernel for a pipe buffer of ``size`` bytes (refused above /proc/sys/fs/pipe-max-size: kept)."""
    try:
        fcntl.fcntl(fd, F_SETPIPE_SZ, size)
    except OSError:
        pass


class Sender:
    """Frames objects into ``fd``. :meth:`put` only queues; :meth:`flush` writes what the pipe takes now and
    returns by ``until`` [s, monotonic]; :meth:`flush_all` blocks until everything is written."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        os.set_blocking(fd, False)
        grow(fd)
        self._buf = bytearray()
        self.closed = False
        self.sent = 0  # frames queued so far

    def put(self, obj: object) -> None:
        data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
        self._buf += _LEN.pack(len(data)) + data  # one append: a frame is never split by another thread's
        self.sent += 1

    @property
    def pending(self) -> int:
        """Bytes queued and not yet written."""
        return len(self._buf)

    def flush(self, until: float = float("inf")) -> bool:
        """Write while the pipe takes it and the clock is before ``until``; True when nothing is left. Raises
        :class:`ChannelClosed` once the reader has gone (EPIPE)."""
        buf = self._buf
        while buf:
            if time.monotonic() >= until:
                return False
            try:
                n = os.write(self.fd, buf[:65536])
            except BlockingIOError:
                return False
            except BrokenPipeError:
                self.closed = True
                raise ChannelClosed("the ROS side closed the channel") from None
            del buf[:n]
        return True

    def flush_all(self, timeout: float = 30.0) -> bool:
        """Block until every queued byte is written (or ``timeout`` [s]); True when it was."""
        end = time.monotonic() + timeout
        while not self.flush():
            left = end - time.monotonic()
            if left <= 0.0:
                return False
            select.select([], [self.fd], [], min(left, 0.1))
        return True

    def close(self) -> None:
        try:
            os.close(self.fd)
        except OSError:
            pass


class Receiver:
    """Reads the frames of a :class:`Sender` (or of :func:`send_blocking`) from ``fd``, blocking."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        os.set_blocking(fd, True)
        self._buf = bytearray()

    def _fill(self, n: int, end: float) -> None:
        while len(self._buf) < n:
            if end < float("inf"):
                left = end - time.monotonic()
                if left <= 0.0 or not select.select([self.fd], [], [], left)[0]:
                    raise TimeoutError("nothing came from the other side in time")
            try:
                chunk = os.read(self.fd, max(65536, n - len(self._buf)))
            except OSError as exc:
                if exc.errno == errno.EINTR:
                    continue
                raise ChannelClosed(str(exc)) from None
            if not chunk:
                raise ChannelClosed("the other side closed the channel")
            self._buf += chunk

    def get(self, timeout: float | None = None) -> object:
        """The next object; :class:`ChannelClosed` when the writer has gone, :class:`TimeoutError` when it has not
        come whole within ``timeout`` [s] (None: wait for ever; a frame begun stays buffered for the next call)."""
        end = float("inf") if timeout is None else time.monotonic() + timeout
        self._fill(_LEN.size, end)
        (n,) = _LEN.unpack_from(self._buf)
        self._fill(_LEN.size + n, end)
        data = bytes(self._buf[_LEN.size:_LEN.size + n])
        del self._buf[:_LEN.size + n]
        return pickle.loads(data)

    def close(self) -> None:
        try:
            os.close(self.fd)
        except OSError:
            pass


def send_blocking(fd: int, obj: object) -> None:
    """One frame, written whole (the ROS side's commands to the loop's process: rare and small)."""
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    view = memoryview(_LEN.pack(len(data)) + data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


class SharedWrench:
    """The newest wrench [f; n] [N, N·m] and when it arrived [s, monotonic], in a memfd both processes map.

    One writer (:meth:`write`, the ROS side's subscription) and one reader (:meth:`read`, the loop): a sequence
    lock — the writer makes the count odd, writes, makes it even; a reader that sees it odd or changed reads
    again — so the loop never waits for a lock and never reads a torn sample."""

    SLOTS = 8  # [seq, arrived, fx, fy, fz, nx, ny, nz]

    def __init__(self, fd: int | None = None) -> None:
        if fd is None:
            fd = os.memfd_create("hic_robot_wrench", 0)
            os.ftruncate(fd, self.SLOTS * 8)
        self.fd = fd
        self._map = mmap.mmap(fd, self.SLOTS * 8)
        self._a = np.frombuffer(self._map, dtype=np.float64, count=self.SLOTS)

    def write(self, wrench: np.ndarray, arrived: float) -> None:
        a = self._a
        a[0] += 1.0
        a[1] = arrived
        a[2:8] = wrench
        a[0] += 1.0

    def read(self) -> tuple[np.ndarray, float | None]:
        """(the wrench, its arrival [s, monotonic]; None before the first)."""
        a = self._a
        while True:
            seq = a[0]
            w = a[2:8].copy()
            arrived = float(a[1])
            if seq == a[0] and int(seq) % 2 == 0:
                return w, (arrived if seq > 0 else None)
