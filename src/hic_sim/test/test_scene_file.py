"""A scene from an MJCF file (``scene_file``): its bodies and geoms fixed to the world beside scene_objects, meshes
included. A table in the file presses as the same table in scene_objects; a mesh table holds the spring's force;
a moving body and an unreadable file are refused, named; the view gets the file's shapes and is told what it
cannot draw."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

from hic_common.errors import ConfigError
from hic_common.model import build_robot, describe_builtin
from hic_sim.dynamics import SimState
from hic_sim.mujoco_engine import MujocoPlant, scene_file_objects, scene_of
from hic_sim.scene import parse_scene

from .test_mujoco_contact import DT, fingertips_z, table_rig

TABLE = "{{name: table, shape: box, position: [0.5, 0.0, {z}], size: [0.25, 0.4, 0.02], friction: 0.5}}"


def box_stl(path: pathlib.Path, half: tuple[float, float, float]) -> None:
    """A binary STL (MuJoCo reads no ASCII STL) of a box with these half-extents [m] about its origin: 12 triangles,
    outward normals."""
    import struct

    hx, hy, hz = half
    v = np.array([[x, y, z] for x in (-hx, hx) for y in (-hy, hy) for z in (-hz, hz)])
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1), (2, 3, 7), (2, 7, 6), (0, 2, 6),
             (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    out = bytearray(b"hic box".ljust(80, b" ") + struct.pack("<I", len(faces)))
    for a, b, c in faces:
        n = np.cross(v[b] - v[a], v[c] - v[a])
        out += struct.pack("<12fH", *(n / np.linalg.norm(n)), *v[a], *v[b], *v[c], 0)
    path.write_bytes(bytes(out))


def scene_xml(tmp: pathlib.Path, body: str, assets: str = "") -> str:
    path = tmp / "scene.xml"
    path.write_text(f"<mujoco model='bench'><asset>{assets}</asset><worldbody>{body}</worldbody></mujoco>")
    return str(path)


def press_force(plant: MujocoPlant, rig) -> np.ndarray:
    """The rig's controller holding the hand 2 cm into the table 1 cm below its fingertips, 1.5 s on ``plant``: the
    hand's contact wrench over the last 0.5 s (rows)."""
    robot, _plant, ctrl, cycle, q, (p0, R0) = rig
    state, tau = SimState(0.0, q.copy(), np.zeros(7)), np.zeros(7)
    out = []
    for k in range(1500):
        if k == 10:
            ctrl.set_target_pose(p0 - [0.0, 0.0, 0.03], R0)
        wrench = plant.contact_wrench(state, tau, robot.frame_id)
        tau = cycle.step(k * DT, state.q, state.v, wrench).tau
        if k >= 1000:
            out.append(wrench)
        state = plant.step(state, tau, None, DT)
    assert not cycle.stopped, cycle.stop_reason
    return np.array(out)


def test_a_table_in_a_scene_file_presses_as_the_same_table_in_scene_objects(tmp_path):
    desc = describe_builtin("panda")
    top = fingertips_z(desc, np.array(desc.default_q)) - 0.01
    path = scene_xml(tmp_path, f"<body name='bench' pos='0.5 0 {top - 0.02}'><geom name='top' type='box' "
                               "size='0.25 0.4 0.02' friction='0.5 0.005 0.0001'/></body>")
    from_file = MujocoPlant(desc, build_robot(desc), "implicitfast", scene_file=path)
    rig = table_rig("panda_table_push.yaml")
    objects = rig[1]
    assert [g.name for g in objects.scene] == ["table"]
    a, b = press_force(objects, rig), press_force(from_file, table_rig("panda_table_push.yaml"))
    # the same contact, whichever way it came (to the solver's tolerance: its contacts come in another order)
    np.testing.assert_allclose(b, a, rtol=0.0, atol=1e-6)
    assert 7.5 < a[:, 2].mean() < 8.5, a[:, 2].mean()  # Ke_z × (depth − penetration), ~8 N
    state = SimState(0.0, np.array(desc.default_q), np.zeros(7))
    assert from_file.contacts(state, np.zeros(7)) == []  # not touching at the start


def test_a_mesh_table_holds_the_springs_force_and_an_arm_inside_it_is_named(tmp_path):
    desc = describe_builtin("panda")
    top = fingertips_z(desc, np.array(desc.default_q)) - 0.01
    box_stl(tmp_path / "slab.stl", (0.25, 0.4, 0.02))
    path = scene_xml(tmp_path, f"<geom name='slab' type='mesh' mesh='slab' pos='0.5 0 {top - 0.02}' "
                               "friction='0.5 0.005 0.0001'/>", "<mesh name='slab' file='slab.stl'/>")
    plant = MujocoPlant(desc, build_robot(desc), "implicitfast", scene_file=path)
    rig = table_rig("panda_table_push.yaml")
    f = press_force(plant, rig)
    assert 7.5 < f[:, 2].mean() < 8.5 and f[:, 2].std() < 0.1, (f[:, 2].mean(), f[:, 2].std())
    q = rig[4]
    assert plant.overlaps(q) == []
    z = top + 0.015 - 0.02  # the same slab 5 mm above the fingertips: they start inside it (as scene_objects too)
    inside = MujocoPlant(desc, build_robot(desc), "implicitfast", parse_scene([TABLE.format(z=z)], DT),
                         scene_file=scene_xml(tmp_path, f"<geom name='slab' type='mesh' mesh='slab' pos='0.5 0 {z}'/>",
                                              "<mesh name='slab' file='slab.stl'/>"))
    said = inside.overlaps(q)
    assert any(line.startswith("'scene/slab' overlaps panda_") and "by 5.0 mm" in line for line in said), said
    assert any(line.startswith("'table' overlaps panda_") and "by 5.0 mm" in line for line in said), said


@pytest.mark.parametrize("body, says", [
    ("<body name='cart'><joint name='wheel' type='hinge'/><geom type='sphere' size='0.1'/></body>",
     "['wheel'] is a joint"),
    ("<body name='ball' pos='1 1 1'><freejoint name='loose'/><geom type='sphere' size='0.1'/></body>",
     "['loose'] is a joint"),
])
def test_a_scene_file_with_a_moving_body_is_refused_naming_the_joint(tmp_path, body, says):
    desc = describe_builtin("panda")
    with pytest.raises(ConfigError) as err:
        MujocoPlant(desc, build_robot(desc), "implicitfast", scene_file=scene_xml(tmp_path, body))
    assert says in str(err.value) and "scene_file" in str(err.value), str(err.value)


def test_a_scene_file_mujoco_cannot_read_is_refused_with_mujocos_own_message(tmp_path):
    desc = describe_builtin("panda")
    bad = tmp_path / "broken.xml"
    bad.write_text("<mujoco><worldbody><geom type='box' size='0.1 0.1'/></worldbody>")
    for path, says in ((str(bad), "broken.xml"), (str(tmp_path / "missing.xml"), "missing.xml")):
        with pytest.raises(ConfigError) as err:
            MujocoPlant(desc, build_robot(desc), "implicitfast", scene_file=path)
        assert says in str(err.value) and "MuJoCo cannot read" in str(err.value), str(err.value)


def test_the_view_gets_the_scene_files_shapes_where_they_are_and_is_told_what_it_cannot_draw(tmp_path):
    box_stl(tmp_path / "slab.stl", (0.1, 0.1, 0.1))
    path = scene_xml(tmp_path, "<body name='shelf' pos='0.5 0 0.3' euler='0 0 90'>"
                               "<geom name='board' type='box' size='0.3 0.1 0.01' pos='0.1 0 0' friction='0.7'/>"
                               "<geom name='rod' type='capsule' size='0.01 0.2'/></body>"
                               "<geom name='floor' type='plane' size='0 0 1'/>"
                               "<geom name='slab' type='mesh' mesh='slab' pos='1 0 0'/>",
                     "<mesh name='slab' file='slab.stl'/>")
    objects, skipped = scene_file_objects(path)
    by = {o.name: o for o in objects}
    assert sorted(by) == ["scene/board", "scene/floor"]
    assert sorted(skipped) == ["scene/rod (capsule)", "scene/slab (mesh)"]
    board = by["scene/board"]
    np.testing.assert_allclose(board.position, [0.5, 0.1, 0.3], atol=1e-9)  # the body turned 90° about z
    np.testing.assert_allclose(board.rpy, [0.0, 0.0, np.pi / 2], atol=1e-9)
    assert board.shape == "box" and board.size == pytest.approx((0.3, 0.1, 0.01)) and board.friction == 0.7
    assert by["scene/floor"].shape == "plane" and by["scene/floor"].size == ()
    values = {"engine": "mujoco", "scene_objects": [TABLE.format(z=0.2)], "scene_file": path}
    drawn, (note,) = scene_of(values)
    assert sorted(o.name for o in drawn) == ["scene/board", "scene/floor", "table"]
    assert "2 geoms not drawn" in note and "scene/slab (mesh)" in note, note
    drawn, notes = scene_of({**values, "scene_file": str(tmp_path / "moved.xml")})
    assert [o.name for o in drawn] == ["table"]
    assert "not drawn" in notes[0] and "moved.xml" in notes[0], notes
