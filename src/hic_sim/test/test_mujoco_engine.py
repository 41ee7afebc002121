"""The MuJoCo engine is the same robot as the Pinocchio plant: MuJoCo's mass matrix equals Pinocchio's at random
postures (the URDF import keeps the inertias exactly), and without contact the paper's 2 s step run follows the
Pinocchio engine's end-effector path within 0.05 mm (the import and the integrators agree)."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest
import yaml

from hic_common.model import build_robot, describe_builtin
from hic_controller.cycle import ControlCycle
from hic_controller.parameters import build_controller
from hic_sim.dynamics import SimState, step
from hic_sim.mujoco_engine import MujocoPlant, mujoco_urdf

ROOT = pathlib.Path(__file__).resolve().parents[3]
PAPER_Q0 = np.array([np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4])


@pytest.mark.parametrize("name", ["planar4", "panda"])
def test_mujocos_mass_matrix_equals_pinocchios_at_random_postures(name):
    desc = describe_builtin(name)
    robot = build_robot(desc)
    plant = MujocoPlant(desc, robot)
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = rng.uniform(-1.5, 1.5, robot.nv)
        M_pin = robot.compute(q, np.zeros(robot.nv)).M
        M_mj = plant.mass_matrix(q)
        scale = np.abs(M_pin).max()
        assert np.abs(M_mj - M_pin).max() <= 1e-9 * scale, (q, np.abs(M_mj - M_pin).max())


def test_a_locked_joint_is_fixed_at_its_locked_position_in_mujoco_too():
    """The Panda with joint 7 locked at 0.5 rad: the hand is where Pinocchio's reduced model puts it."""
    import mujoco

    full = describe_builtin("panda")
    joints = full.joints[:6]
    desc = describe_builtin("panda", joints=joints, locked={"panda_joint7": 0.5}, default_q=full.default_q[:6])
    robot = build_robot(desc)
    plant = MujocoPlant(desc, robot)
    q = np.array(full.default_q[:6])
    p_pin, R_pin = robot.frame_pose(q)
    d = plant.data
    d.qpos[:] = q
    mujoco.mj_kinematics(plant.model, d)
    np.testing.assert_allclose(plant.frame_position(robot.frame_id), p_pin, atol=1e-12)
    bid, _link = plant.body_of(robot.frame_id)  # the hand sits on joint 7's axis: its turn shows in the rotation
    np.testing.assert_allclose(d.xmat[bid].reshape(3, 3), R_pin, atol=1e-12)
    assert "panda_joint7" not in [plant.model.joint(i).name for i in range(plant.model.njnt)]
    assert 'type="fixed"' in mujoco_urdf(desc, robot.joint_names)


def _paper_run(engine: str, duration: float = 2.0, dt: float = 1e-3) -> np.ndarray:
    """The paper's scenario (config/paper_4link.yaml's controller, the 15 N step at the hand from 0.1 s, RK4 at
    1 kHz): the hand's path [m]."""
    desc = describe_builtin("planar4")
    plant_model = build_robot(desc)
    mj = MujocoPlant(desc, plant_model) if engine == "mujoco" else None
    params = yaml.safe_load((ROOT / "config" / "paper_4link.yaml").read_text())["hic_controller"]["ros__parameters"]
    params.pop("use_sim_time", None)
    cycle = ControlCycle(build_controller(build_robot(desc), params))
    state = SimState(0.0, PAPER_Q0.copy(), np.zeros(4))
    path = []
    for k in range(int(round(duration / dt))):
        t = k * dt
        wrench = np.array([15.0, -15.0, 0, 0, 0, 0]) if t >= 0.1 else np.zeros(6)
        out = cycle.step(t, state.q, state.v, wrench)
        path.append(plant_model.frame_pose(state.q)[0])
        state = mj.step(state, out.tau, wrench, dt) if mj else step(plant_model, state, out.tau, wrench, dt)
    return np.array(path)


def test_without_contact_mujoco_follows_the_pinocchio_engines_hand_path_within_0_05_mm():
    pin_path = _paper_run("pinocchio")
    mj_path = _paper_run("mujoco")
    moved = np.linalg.norm(pin_path - pin_path[0], axis=1).max()
    assert moved > 0.01  # the push moved the hand: the comparison means something
    gap = np.linalg.norm(mj_path - pin_path, axis=1).max()
    assert gap < 5e-5, f"the engines' hand paths part by {gap * 1e3:.4f} mm (moved {moved * 1e3:.1f} mm)"
