"""The system tests (several packages at once, the workspace, the README): the shared fixtures."""

from __future__ import annotations

from hic_common.testing import own_domain, rclpy_context, spawn  # noqa: F401 - fixtures
