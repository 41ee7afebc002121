"""A joint's drive in the model: rotor inertia (armature) in M(θ), Coulomb and viscous friction, read from an MJCF
as MuJoCo resolves its defaults, from the URDF's <dynamics>, or given per joint."""

from __future__ import annotations

import numpy as np
import pytest

from hic_common.errors import ModelError
from hic_common.joint_dynamics import JointDynamics, mjcf_joint_dynamics
from hic_common.model import load_robot
from hic_common.robot_source import ROBOT_SCHEMA, description_of, resolve_uri

MJCF = """<mujoco>
  <default>
    <joint damping="0.5"/>
    <default class="arm">
      <joint armature="0.2" frictionloss="1.0"/>
      <default class="wrist"><joint armature="0.05"/></default>
    </default>
  </default>
  <worldbody>
    <body name="a" childclass="arm">
      <joint name="j1"/>
      <body name="b">
        <joint name="j2" frictionloss="0.3"/>
        <body name="c"><joint name="j3" class="wrist"/></body>
      </body>
    </body>
    <body name="d"><joint name="j4"/></body>
  </worldbody>
</mujoco>"""


def test_mjcf_defaults_resolve_by_class_childclass_and_nesting_as_mujoco_does():
    d = mjcf_joint_dynamics(MJCF)
    assert d["j1"] == JointDynamics(armature=0.2, coulomb=1.0, viscous=0.5)  # childclass arm, damping from main
    assert d["j2"] == JointDynamics(armature=0.2, coulomb=0.3, viscous=0.5)  # its own frictionloss wins
    assert d["j3"] == JointDynamics(armature=0.05, coulomb=1.0, viscous=0.5)  # wrist inherits arm, then main
    assert d["j4"] == JointDynamics(armature=0.0, coulomb=0.0, viscous=0.5)  # main only


def test_the_franky_sim_fr3s_mjcf_gives_the_numbers_mujoco_compiles():
    import pathlib

    import mujoco

    path = pathlib.Path(resolve_uri("package://franky_sim/assets/fr3.xml"))
    text = path.read_text()
    ours = mjcf_joint_dynamics(text)
    compiled = mujoco.MjModel.from_xml_string(text.replace('meshdir="assets"', f'meshdir="{path.parent}/meshes"'))
    for i in range(1, 8):
        j = compiled.joint(f"fr3_joint{i}")
        dof = int(j.dofadr[0])
        assert ours[f"fr3_joint{i}"] == JointDynamics(float(compiled.dof_armature[dof]),
                                                      float(compiled.dof_frictionloss[dof]),
                                                      float(compiled.dof_damping[dof]))
    assert ours["fr3_joint1"].armature > 0.1 and ours["fr3_joint1"].coulomb > 1.0  # a plant the URDF does not have


def test_bad_mjcf_is_refused_naming_the_file_and_the_cause():
    with pytest.raises(ModelError, match="not an MJCF"):
        mjcf_joint_dynamics("<robot/>", "x.xml")
    with pytest.raises(ModelError, match="does not parse"):
        mjcf_joint_dynamics("<mujoco>", "x.xml")
    with pytest.raises(ModelError, match="class 'nope'"):
        mjcf_joint_dynamics('<mujoco><worldbody><body><joint name="j" class="nope"/></body></worldbody></mujoco>')
    with pytest.raises(ModelError, match='armature="a"'):
        mjcf_joint_dynamics('<mujoco><worldbody><body><joint name="j" armature="a"/></body></worldbody></mujoco>')


def fr3_values(**extra):
    values = dict(robot_description_file="package://franky_sim/assets/fr3.urdf",
                  joints=[f"fr3_joint{i}" for i in range(1, 8)], **extra)
    return ROBOT_SCHEMA.validate(values, {}, {})


def test_the_armature_is_in_the_models_inertia_and_the_friction_is_the_models():
    from hic_common.model import build_robot

    plain = build_robot(description_of(fr3_values()))
    plant = build_robot(description_of(fr3_values(joint_dynamics_file="package://franky_sim/assets/fr3.xml")))
    q = np.array([0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785])
    a = np.array([0.195] * 4 + [0.074] * 3)
    np.testing.assert_allclose(plant.compute(q, np.zeros(7)).M - plain.compute(q, np.zeros(7)).M, np.diag(a),
                               atol=1e-12)
    np.testing.assert_allclose(plant.armature, a)
    np.testing.assert_allclose(plant.friction_coulomb, [1.137] * 4 + [0.763, 0.44, 0.248])
    np.testing.assert_allclose(plant.friction_viscous, [0.21] * 7)
    # h and g are the rigid bodies' alone: friction is for a compensation to use, never in the bias
    np.testing.assert_allclose(plant.compute(q, np.ones(7)).h, plain.compute(q, np.ones(7)).h, atol=1e-9)
    # without a file: the URDF's <dynamics friction="0.2" damping="0.003">, no armature
    np.testing.assert_allclose(plain.friction_coulomb, [0.2] * 7)
    np.testing.assert_allclose(plain.friction_viscous, [0.003] * 7)
    assert not plain.armature.any()


def test_values_per_joint_replace_the_files_and_a_wrong_count_names_the_parameter():
    from hic_common.model import build_robot

    given = build_robot(description_of(fr3_values(joint_dynamics_file="package://franky_sim/assets/fr3.xml",
                                                  joint_friction_coulomb=[0.5] * 7, joint_armature=[0.0] * 7)))
    np.testing.assert_allclose(given.friction_coulomb, [0.5] * 7)
    assert not given.armature.any()
    np.testing.assert_allclose(given.friction_viscous, [0.21] * 7)  # not given: the file's
    with pytest.raises(ModelError, match=r"joint_friction_viscous must be 7 finite values >= 0"):
        build_robot(description_of(fr3_values(joint_friction_viscous=[0.1] * 6)))
    with pytest.raises(ModelError, match=r"joint_armature must be 7 finite values >= 0"):
        build_robot(description_of(fr3_values(joint_armature=[-0.1] * 7)))


def test_a_dynamics_file_without_a_moving_joint_is_refused_naming_it(tmp_path):
    f = tmp_path / "plant.xml"
    f.write_text(MJCF)
    with pytest.raises(ModelError, match=r"has no joint \['fr3_joint1'"):
        description_of(fr3_values(joint_dynamics_file=str(f)))
    with pytest.raises(ModelError, match="cannot read"):
        description_of(fr3_values(joint_dynamics_file=str(tmp_path / "missing.xml")))


def test_a_builtin_robot_takes_its_drives_from_the_parameters():
    from hic_common.model import build_robot

    values = ROBOT_SCHEMA.validate(dict(robot="panda", joint_armature=[0.1] * 7), {}, {})
    panda = build_robot(description_of(values))
    q = load_robot("panda").default_q
    np.testing.assert_allclose(np.diag(panda.compute(q, np.zeros(7)).M - load_robot("panda").compute(q, np.zeros(7)).M),
                               [0.1] * 7, atol=1e-12)
