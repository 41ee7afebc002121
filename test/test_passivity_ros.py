"""The passivity tank over ROS: a posture the paper's W runs away from, the guard off, settles with the tank."""

from __future__ import annotations

import numpy as np

from hic_tools.bags.check import check_bag

from ros_rig import CONFIG, hic_cli, stamp

POSTURE_C = [np.pi / 2, -np.pi / 2, np.pi / 2, -np.pi / 2]  # docs/equations.md: the paper's W runs away here


def test_the_tank_brings_a_runaway_posture_to_rest_and_the_status_shows_it(tmp_path):
    """hic run from posture C with the stability guard off: without the tank the runaway stop trips (exit 1);
    with ``passivity:=tank`` the run ends ok, the arm at rest (every joint under 0.05 rad/s over the last 0.5 s)
    with the hand where the 15 N step holds it against Ke = 100 N/m (150 mm per axis, within 5 mm), the status
    showing the tank acting (the sub-task scaled to nearly 0, its tank under half its start) and what it holds
    [J]; hic check recomputes every torque of the bag, the tank's included, to 0 N·m."""
    from hic_common.bag import read_messages

    common = ["--duration", "5.0", "--quiet", "-p", f"hic_sim.initial_positions:={POSTURE_C}", "-p",
              "hic_controller.stability_guard:=false"]
    off = hic_cli("run", str(CONFIG), *common, "--logdir", str(tmp_path / "logs_none"), timeout=300)
    assert off.returncode == 1 and "runaway" in off.stdout, off.stdout + off.stderr

    bag = tmp_path / "tank"
    r = hic_cli("run", str(CONFIG), *common, "--bag", str(bag), "-p", "hic_controller.passivity:=tank",
                "--logdir", str(tmp_path / "logs_tank"), timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "passivity tank" in r.stdout  # faults seen
    assert "passivity tank        at the end" in r.stdout and "scaling: the sub-task x0.00" in r.stdout, r.stdout
    status = [m for _t, _ty, _lt, m in read_messages(bag, ["/hic_controller/status"]) if len(m.ee_error)]
    states = [m for _t, _ty, _lt, m in read_messages(bag, ["/joint_states"])]
    assert not any(s.runaway_stopped for s in status)
    t_end = stamp(status[-1])
    late = [m for m in states if stamp(m) > t_end - 0.5]
    assert late and max(np.abs(m.velocity).max() for m in late) < 0.05
    np.testing.assert_allclose(status[-1].ee_error, [-0.15, 0.15], atol=5e-3)
    acting = [s for s in status if s.tank_acting]
    assert len(acting) > len(status) // 2
    # the sub-task given up: its scale near 0, its tank under half its 10 J start (the level it must be back at
    # before the sub-task may return)
    assert status[-1].tank_subtask_scale < 0.01 and status[-1].tank_subtask_energy < 5.0
    assert np.isfinite(status[-1].tank_energy) and status[-1].tank_energy > 0.0
    check = check_bag(bag)  # what `hic check` computes, in this process (test_bags runs the command)
    assert check.cycles > 0 and check.max_diff == 0.0, check
