"""The QoS profiles of hic's topics, in one place."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["DEEP_RELIABLE", "LATEST_RELIABLE", "INPUT", "INPUT_DEPTH", "STATUS", "STATUS_LATEST", "LATCHED", "VIEW",
           "RECORDER", "RECORDER_LATCHED",
           "DEEP_DEPTH"]

DEEP_DEPTH = 1000
"""Samples a writer keeps for a slow reader: 1 s of a 1 kHz loop."""

DEEP_RELIABLE = QoSProfile(depth=DEEP_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
"""Outputs of the loop: reliable and deep, so that a slow reader (a recorder) loses nothing."""

LATEST_RELIABLE = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
"""A controller's inputs: only the newest sample matters (a deep queue would add latency)."""

INPUT_DEPTH = 4
INPUT = QoSProfile(depth=INPUT_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
"""A controller's inputs (/joint_states, the F/T wrench): a few samples, not one. KEEP_LAST counts the
samples of every writer together: with depth 1 a second publisher's sample (a stray script, a replay)
displaces the one the lockstep loop awaits, and the loop stalls for ``resend_after``. Few enough that a
controller that fell behind is never more than three cycles late."""

STATUS = QoSProfile(depth=DEEP_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""HicStatus: deep and transient local, so that a tool joining late still gets the newest one."""

STATUS_LATEST = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""A monitor of HicStatus that reads only the newest one (hic run's summary)."""

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""A value that late joiners must still get (/robot_description, as robot_state_publisher offers it)."""

RECORDER = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
"""A recorder's readers: every sample waits in the reader's history however far Python lags."""

RECORDER_LATCHED = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""A recorder's reader of a latched topic (/robot_description): it gets the sample published before it joined."""


VIEW = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT,
                  durability=DurabilityPolicy.VOLATILE)
"""For viewers (hic view): best effort, newest only; a reader that falls behind never holds the writer."""
