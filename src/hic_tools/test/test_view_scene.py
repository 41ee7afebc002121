"""What the web view draws, as data (hic_tools.view_scene): no browser needed."""

from __future__ import annotations

import numpy as np
import pytest

from hic_common.model import Task, load_robot
from hic_controller.parameters import SCHEMA
from hic_controller.target import target_response
from hic_tools.view_scene import (
    TargetTracker,
    Timeline,
    arm_pose,
    field_text,
    parse_field,
    stiffness_ellipsoid,
    tunable,
)

Q0 = np.array([np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4])


def test_stiffness_ellipsoid_is_long_where_the_hand_is_stiff():
    radii, R = stiffness_ellipsoid(np.diag([100.0, 400.0]), Task.PLANAR, scale=0.1)
    assert np.allclose(R.T @ R, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
    world = R @ np.diag(radii)  # the semi-axes as columns
    longest = world[:, int(np.argmax(radii))]
    assert np.isclose(abs(longest[1]), 0.1)  # along y, the stiff direction, at the full scale
    assert np.isclose(sorted(radii)[-2], 0.025)  # x: 100/400 of it
    K = np.array([[300.0, 100.0, 0.0], [100.0, 300.0, 0.0], [0.0, 0.0, 50.0]])
    radii, R = stiffness_ellipsoid(K, Task.POSITION, scale=1.0)
    axis = R[:, int(np.argmax(radii))]
    assert np.isclose(abs(axis @ np.array([1.0, 1.0, 0.0]) / np.sqrt(2)), 1.0)  # the eigenvector of 400


def test_target_tracker_is_the_closed_form_target_response():
    rng = np.random.default_rng(0)
    F = np.repeat(rng.normal(size=(5, 2)) * 10, 40, axis=0)
    Me, Be, Ke = np.eye(2), 20 * np.eye(2), 100 * np.eye(2)
    tr = TargetTracker()
    live = np.array([tr.step(f, 1e-3, Me, Be, Ke) for f in F])
    np.testing.assert_allclose(live, target_response(F, 1e-3, Me, Be, Ke), atol=1e-12)


def test_timeline_shows_the_last_sample_at_or_before_t():
    tl = Timeline(np.array([0.0, 0.001, 0.002, 1.0, 1.001]))
    assert tl.index(1.0) == 3 and tl.index(0.9995) == 2 and tl.index(-1.0) == 0 and tl.index(9.0) == 4
    with pytest.raises(ValueError):
        Timeline(np.array([]))


def test_the_panel_lists_the_live_tunable_parameters_and_reads_their_text():
    names = [p.name for p in tunable(SCHEMA)]
    assert "ee_stiffness" in names and "point_stiffness" in names and "mode" in names
    assert "robot" not in names and "points" not in names  # read-only: fixed at start
    p = SCHEMA.by_name["ee_stiffness"]
    assert parse_field(p, "[150, 150]") == [150.0, 150.0]
    assert field_text(p, (150.0, 150.0)) == "[150, 150]"
    with pytest.raises(ValueError, match="ee_stiffness"):
        parse_field(p, "[1, x]")
    assert parse_field(SCHEMA.by_name["gain_ramp_time"], "0.5") == 0.5
    assert parse_field(SCHEMA.by_name["stability_guard"], "false") is False


def test_arm_pose_has_every_joint_the_hand_and_the_target():
    robot = load_robot("planar4")
    pose = arm_pose(robot, Q0, target=np.array([0.3, 0.2]), force=np.array([-15.0, 15.0, 0.0]),
                    tau=np.array([10.0, 5.0, 1.0, 0.0]), tau_add=np.array([0.0, 5.0, 0.5, 0.0]))
    assert pose.points.shape == (robot.nv + 1, 3)
    assert np.allclose(pose.points[-1], robot.frame_pose(Q0)[0])
    assert np.allclose(pose.target[:2], [0.3, 0.2])
    assert np.allclose(pose.nullspace, [0.0, 0.5, 0.05, 0.0])


def test_visual_meshes_of_a_urdf_with_meshes_and_of_one_without():
    """Panda (example-robot-data): its COLLADA visuals, each on its link's frame; the paper's arm has none
    (drawn with simple shapes, and the reason said); a box primitive is built."""
    from hic_common.model import _erd_share, describe_builtin
    from hic_tools.view_scene import frame_placements, visual_meshes

    dirs = [str(_erd_share()), str(_erd_share().parent)]
    meshes, why = visual_meshes(describe_builtin("panda").urdf, dirs)
    assert why == "" and len(meshes) >= 8
    assert {m.frame for m in meshes} >= {f"panda_link{i}" for i in range(8)}
    assert all(m.vertices.shape[1] == 3 and len(m.faces) > 100 for m in meshes)
    none, why = visual_meshes(describe_builtin("planar4").urdf, dirs)
    assert none == [] and "no visuals" in why
    box_urdf = """<robot name="b"><link name="base"><visual><origin xyz="0 0 0.1"/><geometry><box size="0.2 0.1 0.05"/>
      </geometry></visual><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/>
      </inertial></link></robot>"""
    (box,), why = visual_meshes(box_urdf, dirs)
    assert why == "" and np.allclose(np.ptp(box.vertices, axis=0), [0.2, 0.1, 0.05], atol=1e-6)
    assert np.allclose(box.placement[:3, 3], [0.0, 0.0, 0.1])
    robot = load_robot("planar4")
    (T,) = frame_placements(robot, Q0, ["ee"])
    assert np.allclose(T[:3, 3], robot.frame_pose(Q0)[0])
