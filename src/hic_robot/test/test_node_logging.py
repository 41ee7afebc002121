"""The loop's log lines reach the ROS side's logger at every level, in any order (#36: rclpy refused the second
level of one call site — "Logger severity cannot be changed between calls" — and the node stopped handing on
records in the middle of a safe stop)."""

from __future__ import annotations

import itertools

import rclpy.logging

from hic_robot.robot_node import LOG_AT


def test_every_level_logs_after_every_other_through_the_same_table():
    log = rclpy.logging.get_logger("test_node_logging")
    for first, second in itertools.permutations(LOG_AT, 2):
        LOG_AT[first](log, f"{first} then {second}")
        LOG_AT[second](log, f"{second} after {first}")  # raised ValueError for debug/info and warning/error


def test_the_table_names_each_level_rclpy_has_once():
    assert sorted(LOG_AT) == ["debug", "error", "info", "warning"]
