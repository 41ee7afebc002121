"""Where a robot's URDF comes from: package:// (the ament index, then Python packages), and a file's meshes
made absolute so that the text published on /robot_description stands on its own."""

from __future__ import annotations

import pathlib

from hic_common.robot_source import absolute_resources, resolve_uri


def test_relative_mesh_paths_become_file_uris_and_others_stay():
    urdf = ('<mesh filename="meshes/a.dae"/><mesh filename="package://p/b.stl"/>'
            '<mesh filename="/abs/c.stl"/><mesh filename="file:///x/d.stl"/>')
    out = absolute_resources(urdf, "/robots/fr3")
    assert 'filename="file:///robots/fr3/meshes/a.dae"' in out
    assert 'filename="package://p/b.stl"' in out and 'filename="/abs/c.stl"' in out
    assert 'filename="file:///x/d.stl"' in out


def test_package_uri_falls_back_to_an_installed_python_package():
    path = pathlib.Path(resolve_uri("package://franky_sim/assets/fr3.urdf"))
    assert path.is_file() and path.parent.name == "assets"


def test_the_fr3s_meshes_load_from_the_published_text():
    import pinocchio as pin

    path = resolve_uri("package://franky_sim/assets/fr3.urdf")
    urdf = absolute_resources(pathlib.Path(path).read_text(), str(pathlib.Path(path).parent))
    model = pin.buildModelFromXML(urdf)
    geom = pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.VISUAL, package_dirs=[])
    assert geom.ngeoms > 5 and all(pathlib.Path(g.meshPath).is_file() for g in geom.geometryObjects if g.meshPath)
