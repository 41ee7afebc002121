"""The view draws the simulator's scene: a MuJoCo run's bag holds the scene (the recorder snapshots hic_sim's
parameters when the engine is MuJoCo) and the page draws each object where the arm touched it."""

from __future__ import annotations

import pathlib
import subprocess

import numpy as np

from hic_common.testing import PYTHON

ROOT = pathlib.Path(__file__).resolve().parents[3]
HIC = [PYTHON, "-m", "hic_tools.cli"]


def record(tmp_path: pathlib.Path, config: str) -> pathlib.Path:
    """A 0.3 s `hic run` of ``config`` into a bag."""
    bag = tmp_path / "bag"
    r = subprocess.run([*HIC, "run", str(ROOT / "config" / config), "--quiet", "--duration", "0.3",
                        "--bag", str(bag), "--logdir", str(tmp_path / "logs")], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return bag


def test_a_mujoco_runs_bag_holds_its_table_and_the_page_draws_it(tmp_path):
    import viser

    from hic_tools.view.bags import BagSource
    from hic_tools.view.page import ViewPage

    src = BagSource(record(tmp_path, "panda_table.yaml"))
    (table,) = src.scene
    assert table.name == "table" and table.shape == "box" and table.size == (0.25, 0.4, 0.02), table
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        page = ViewPage(server, [("table", src.robot)], [[]], [src.scene])
        (node,) = page.scene_nodes
        np.testing.assert_allclose(node.dimensions, [0.5, 0.8, 0.04])  # the box's full extents [m]
        np.testing.assert_allclose(node.position, table.position)
    finally:
        server.stop()


def test_a_pinocchio_runs_bag_has_no_scene(tmp_path):
    from hic_tools.view.bags import BagSource

    assert BagSource(record(tmp_path, "panda.yaml")).scene == []
