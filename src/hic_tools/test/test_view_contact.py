"""The view draws the simulator's scene and its contacts: a MuJoCo run's bag holds the scene (the recorder
snapshots hic_sim's parameters when the engine is MuJoCo; the one-process loop writes its own, which name the
engine it steps) and the arm's contact points (``contacts``); the page draws each object where the arm touched it
and each contact's force as an arrow ending at its point."""

from __future__ import annotations

import pathlib
import subprocess

import numpy as np
import pytest

from hic_common.testing import PYTHON

ROOT = pathlib.Path(__file__).resolve().parents[3]
HIC = [PYTHON, "-m", "hic_tools.cli"]


def record(tmp_path: pathlib.Path, config: str, *extra: str) -> pathlib.Path:
    """A 0.3 s `hic run` of ``config`` into a bag."""
    bag = tmp_path / "bag"
    r = subprocess.run([*HIC, "run", str(ROOT / "config" / config), *extra, "--quiet", "--duration", "0.3",
                        "--bag", str(bag), "--logdir", str(tmp_path / "logs")], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return bag


def hand_wrenches(bag: pathlib.Path, prefix: str) -> dict[float, np.ndarray]:
    """stamp [s] → the hand's F/T reading minus the push the disturbance applied there [N, N·m]: the contact's."""
    from hic_common.bag import read_messages
    from hic_common.msgutil import seconds, wrench_to_array

    got: dict[str, dict[float, np.ndarray]] = {"ft": {}, "push": {}}
    for topic, _ty, _t, m in read_messages(bag, [f"{prefix}/ft_sensor/wrench", f"{prefix}/external_wrench"]):
        got["ft" if topic.endswith("ft_sensor/wrench") else "push"][round(seconds(m.header.stamp), 9)] = \
            wrench_to_array(m.wrench)
    return {t: w - got["push"].get(t, np.zeros(6)) for t, w in got["ft"].items()}


@pytest.mark.parametrize("how", [[], ["--one-process"]], ids=["dds", "one_process"])
def test_a_mujoco_runs_bag_holds_its_table_and_contacts_and_the_page_draws_them(tmp_path, how):
    """0.3 s of config/panda_table_push.yaml: the push (20 N down from 0.1 s) puts the fingers on the table. The
    contact points the bag holds at its end are on the table's top, pushed up, and their forces add up to what
    the hand's sensor read of the contact at the same stamp (the state they are of); the page draws them."""
    import viser

    from hic_tools.view.bags import BagSource
    from hic_tools.view.page import ViewPage
    from hic_tools.view.scene import FORCE_SCALE

    bag = record(tmp_path, "panda_table_push.yaml", *how)
    src = BagSource(bag)
    (table,) = src.scene
    assert table.name == "table" and table.shape == "box" and table.size == (0.25, 0.4, 0.02), table
    top = table.position[2] + table.size[2]
    listed = [t for t in src.contact_times if len(src.contacts_at(t)[0])]
    assert listed and len(src.contact_times) >= 25, len(src.contact_times)  # every 10 steps, 0.3 s
    t_end = float(listed[-1])
    points, forces = src.contacts_at(t_end)
    np.testing.assert_allclose(points[:, 2], top, atol=2e-3)  # on the table's top
    assert (forces[:, 2] > 0.0).all(), forces
    contact = hand_wrenches(bag, "")[round(t_end, 9)]
    np.testing.assert_allclose(forces.sum(axis=0), contact[:3], rtol=0.0, atol=1e-6)
    assert contact[2] > 5.0, contact  # the push's 20 N, some held by the spring
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        page = ViewPage(server, [("table", src.robot)], [[]], [src.scene])
        (node,) = page.scene_nodes
        np.testing.assert_allclose(node.dimensions, [0.5, 0.8, 0.04])  # the box's full extents [m]
        np.testing.assert_allclose(node.position, table.position)
        page._draw_arm(page.arms[0], src.frame(t_end))
        arrows = page.arms[0]["contacts"]
        assert arrows.visible and arrows.points.shape == (len(points), 2, 3)
        np.testing.assert_allclose(arrows.points[:, 1], points, atol=1e-6)  # each ends at its point
        np.testing.assert_allclose(arrows.points[:, 1] - arrows.points[:, 0], forces * FORCE_SCALE, atol=1e-6)
        page._draw_arm(page.arms[0], src.frame(0.0))  # before the push: nothing touches
        assert not arrows.visible
    finally:
        server.stop()


def test_a_pinocchio_runs_bag_has_no_scene(tmp_path):
    from hic_tools.view.bags import BagSource

    src = BagSource(record(tmp_path, "panda.yaml"))
    assert src.scene == [] and src.contacts_at(0.3) is None
