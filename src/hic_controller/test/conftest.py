"""hic_controller's tests on their own: the shared fixtures, and this folder importable (naive.py)."""

import pathlib
import sys

from hic_common.testing import own_domain, rclpy_context, spawn  # noqa: F401 - fixtures

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
