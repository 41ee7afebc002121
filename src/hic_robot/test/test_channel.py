"""The channel between the loop's process and its ROS side: frames over a pipe, whole, in order, and its ends."""

import os
import threading

import pytest

from hic_robot.channel import ChannelClosed, Receiver, Sender, send_blocking


def test_frames_cross_whole_and_in_order_even_larger_than_the_pipe():
    """A frame of 3 MiB (the pipe holds 1 MiB at most) goes out in pieces from a sender that never blocks and is
    read whole, between two small ones, in the order they were put."""
    r, w = os.pipe()
    out, rx = Sender(w), Receiver(r)
    big = bytes(range(256)) * (3 << 12)
    got = []
    reader = threading.Thread(target=lambda: got.extend(rx.get(timeout=30.0) for _ in range(3)))
    reader.start()
    for frame in (("a", 1), ("big", big), ("end", None)):
        out.put(frame)
    assert out.flush_all(30.0)
    reader.join(30.0)
    assert got == [("a", 1), ("big", big), ("end", None)]
    assert out.sent == 3 and out.pending == 0
    out.close()
    rx.close()


def test_a_receiver_waits_no_longer_than_its_timeout_and_keeps_a_begun_frame():
    """Nothing sent: TimeoutError. Half a frame sent: TimeoutError again, and the next call, once the rest has
    come, returns the frame whole."""
    r, w = os.pipe()
    rx = Receiver(r)
    with pytest.raises(TimeoutError):
        rx.get(timeout=0.05)
    rw, ww = os.pipe()
    send_blocking(ww, ("start", list(range(100))))
    frame = os.read(rw, 1 << 16)
    os.write(w, frame[:10])
    with pytest.raises(TimeoutError):
        rx.get(timeout=0.05)
    os.write(w, frame[10:])
    assert rx.get(timeout=5.0) == ("start", list(range(100)))
    for fd in (w, rw, ww):
        os.close(fd)
    rx.close()


def test_either_end_gone_is_said_as_channel_closed():
    """The writer closed: the reader's get raises ChannelClosed; the reader closed: the sender's flush does."""
    r, w = os.pipe()
    rx = Receiver(r)
    os.close(w)
    with pytest.raises(ChannelClosed):
        rx.get(timeout=5.0)
    rx.close()
    r, w = os.pipe()
    out = Sender(w)
    os.close(r)
    out.put(("rec", 0, []))
    with pytest.raises(ChannelClosed):
        out.flush()
    assert out.closed
    out.close()
