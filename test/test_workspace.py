"""The workspace scripts/setup lays down: console scripts, interfaces, idempotent setup."""

from __future__ import annotations

import os
import pathlib
import subprocess
import textwrap

import pytest

from hic_common.testing import PYTHON, wait_for

pytestmark = pytest.mark.solo  # it rebuilds the workspace the other tests import from

ROOT = pathlib.Path(__file__).resolve().parents[1]  # the repository

EXECUTABLES = {
    "hic_controller": ["hic_controller"],
    "hic_sim": ["hic_sim", "hic_disturbance"],
    "hic_tools": ["hic", "hic_recorder", "hic_replay"],
}


def test_console_scripts_installed_where_ros2_run_looks() -> None:
    for pkg, exes in EXECUTABLES.items():
        for exe in exes:
            path = ROOT / "install" / "lib" / pkg / exe
            assert path.is_file(), f"{path} missing"
            assert os.access(path, os.X_OK), f"{path} not executable"
            shebang = path.read_text().splitlines()[0]
            assert shebang.startswith("#!") and ".venv" in shebang, shebang


def test_packages_registered_in_ament_index() -> None:
    from ament_index_python.packages import get_package_share_directory

    for pkg in ("hic_msgs", "hic_common", "hic_controller", "hic_sim", "hic_tools"):
        share = pathlib.Path(get_package_share_directory(pkg))
        assert (share / "package.xml").is_file()
    assert (pathlib.Path(get_package_share_directory("hic_msgs")) / "msg" / "HicStatus.json").is_file()


def test_second_setup_run_rebuilds_nothing() -> None:
    stamp = ROOT / "install" / "share" / "hic_msgs" / "package.xml"
    before = stamp.stat().st_mtime_ns
    out = subprocess.run([str(ROOT / "scripts" / "setup")], capture_output=True, text=True, check=True).stdout
    assert "rebuilt nothing" in out, out
    assert "dependencies up to date" in out, out
    assert "building:" not in out, out
    assert stamp.stat().st_mtime_ns == before


PUBLISHER = textwrap.dedent(
    """
    import sys, rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from hic_msgs.msg import HicStatus
    rclpy.init()
    node = Node("workspace_test_publisher")
    js_pub = node.create_publisher(JointState, "/ws_test/joint_states", 10)
    st_pub = node.create_publisher(HicStatus, "/ws_test/status", 10)
    def tick():
        js = JointState(name=["j1", "j2"], position=[0.5, -0.25])
        js.header.stamp = node.get_clock().now().to_msg()
        js_pub.publish(js)
        st = HicStatus(mode="hic", joint_names=["j1", "j2"], tau=[1.5, -2.5], nullspace_leak=1e-13,
                       singular=True, fault_message="test")
        st_pub.publish(st)
    node.create_timer(0.05, tick)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    """
)


def test_joint_state_and_hic_status_cross_processes(spawn, rclpy_context) -> None:
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from hic_msgs.msg import HicStatus

    spawn([PYTHON, "-c", PUBLISHER])
    node = Node("workspace_test_listener", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    got: dict[str, object] = {}
    node.create_subscription(JointState, "/ws_test/joint_states", lambda m: got.setdefault("js", m), 10)
    node.create_subscription(HicStatus, "/ws_test/status", lambda m: got.setdefault("st", m), 10)
    wait_for(lambda: "js" in got and "st" in got, timeout=20, spin=lambda: executor.spin_once(timeout_sec=0.05),
             what="JointState and HicStatus from another process")
    js, st = got["js"], got["st"]
    assert list(js.name) == ["j1", "j2"] and list(js.position) == [0.5, -0.25]
    assert st.mode == "hic" and list(st.tau) == [1.5, -2.5] and st.singular and st.fault_message == "test"
    assert st.nullspace_leak == 1e-13
    executor.shutdown()
    node.destroy_node()


def test_generated_tables_in_the_docs_are_current() -> None:
    """docs/parameters.md (from the schemas) and docs/faults.md (hic_tools.supervisor.faults)."""
    from hic_tools.cli.docs import PAGES, with_tables

    for name in PAGES:
        page = (ROOT / name).read_text()
        assert with_tables(page) == page, f"{name} is stale: scripts/hic docs --write {' '.join(PAGES)}"
