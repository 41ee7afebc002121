"""Nothing silent: each fault a new user meets gives a named error (exit 2) or a handled, flagged fault.

Beyond the fault table (test_fault_table.py, one real `hic run` per row): more config cases, and
the node's own check as `ros2 run` starts it.
"""

from __future__ import annotations

import pathlib
import subprocess

import pytest
import yaml

from hic_common.testing import PYTHON

ROOT = pathlib.Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "paper_4link.yaml"
HIC = [PYTHON, "-m", "hic_tools.cli"]


def hic(*args: str, timeout: float = 120, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([*HIC, *args], capture_output=True, text=True, timeout=timeout, env=env)


def paper_with(tmp: pathlib.Path, edit) -> pathlib.Path:
    cfg = yaml.safe_load(CONFIG.read_text())
    edit(cfg)
    path = tmp / "config.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


# ------------------------------------------------------------------ configs: refused before anything starts
@pytest.mark.parametrize("edit,message", [
    (lambda c: c["hic_sim"]["ros__parameters"].update(integrator="rk45"),
     "[hic_sim] integrator: 'rk45' is not one of ['rk4', 'euler']"),
    (lambda c: c.update({"/**": {"ros__parameters": {"duration": 1.0}}}),
     "the '/**' section sets 'duration' for every node"),
])
def test_a_bad_config_is_refused_before_anything_starts(tmp_path, edit, message):
    r = hic("run", str(paper_with(tmp_path, edit)), "--logdir", str(tmp_path / "logs"))
    assert r.returncode == 2, r.stdout + r.stderr
    assert message in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "logs" / "hic_sim.log").exists()  # nothing was started


def test_a_one_process_loop_beside_a_simulator_in_its_namespace_is_refused_before_anything_starts(tmp_path):
    """A -p hic_robot.* override on a DDS config starts a hic_robot too: both would publish /joint_states and the
    simulator, refusing the loop's commands, waited for ever."""
    r = hic("run", str(ROOT / "config" / "panda.yaml"), "--duration", "0.3", "-p", "hic_robot.duration:=0.3",
            "--logdir", str(tmp_path / "logs"))
    assert r.returncode == 2, r.stdout + r.stderr
    assert "'hic_robot' runs its controller and its robot in one process; ['hic_sim', 'hic_controller']" in r.stderr
    assert not (tmp_path / "logs" / "hic_sim.log").exists()  # refused before any node started


def test_a_typo_in_a_p_override_is_refused():
    r = hic("run", str(CONFIG), "-p", "hic_controller.ee_stifness:=[1.0, 1.0]")
    assert r.returncode == 2
    assert "-p hic_controller.ee_stifness:=[1.0, 1.0]: ee_stifness: node 'hic_controller' has no parameter" \
           " 'ee_stifness' (did you mean 'ee_stiffness'" in r.stderr, r.stderr


def test_an_integer_in_a_double_array_is_the_double_it_means(tmp_path):
    path = tmp_path / "ints.yaml"
    path.write_text(CONFIG.read_text().replace("joint_inertia: [0.1, 0.01, 0.1, 0.01]",
                                               "joint_inertia: [0.1, 0.01, 0.1, 0.01]\n    input_timeout: 1")
                    .replace("duration: 2.0", "duration: 0.2\n    initial_positions_by_name: {joint3: 0}"))
    r = hic("run", str(path), "--quiet", "--logdir", str(tmp_path / "logs"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "result                ok" in r.stdout
    # as ros2 run would start it, the node itself says why rcl cannot read such a file (exit 2, no traceback)
    from ament_index_python.packages import get_package_prefix

    mixed = tmp_path / "mixed.yaml"
    mixed.write_text("hic_sim:\n  ros__parameters:\n    initial_positions: [1.57, -0.78, 0, -0.78]\n")
    exe = pathlib.Path(get_package_prefix("hic_sim")) / "lib" / "hic_sim" / "hic_sim"
    r = subprocess.run([str(exe), "--ros-args", "--params-file", str(mixed)], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2 and "write 0.0, not 0" in r.stdout and "Traceback" not in r.stdout + r.stderr


def test_a_node_refuses_an_undeclared_override_as_ros2_run_starts_it():
    from ament_index_python.packages import get_package_prefix

    exe = pathlib.Path(get_package_prefix("hic_controller")) / "lib" / "hic_controller" / "hic_controller"
    r = subprocess.run([str(exe), "--ros-args", "--params-file", str(CONFIG), "-p", "ee_stifness:=[1.0, 1.0]"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "hic_controller: ee_stifness: node 'hic_controller' has no parameter 'ee_stifness' (did you mean " \
           "'ee_stiffness'" in r.stdout, r.stdout
