"""Contact in the MuJoCo engine: the Panda's hand pressed into a table under config/panda_table_push.yaml's HIC
controller.
The contact wrench the plant senses at the hand is the force that holds the impedance's spring, Ke_z × (target
depth − penetration) within 1 %, steady, pushing up, little sideways; with a target inertia well below the arm's
it chatters; an object the arm starts inside and scene entries that make no sense are refused, named."""

from __future__ import annotations

import pathlib

import mujoco
import numpy as np
import pytest
import yaml

from hic_common.errors import ConfigError
from hic_common.model import build_robot, describe_builtin
from hic_controller.cycle import ControlCycle
from hic_controller.parameters import build_controller
from hic_sim.dynamics import SimState
from hic_sim.mujoco_engine import MujocoPlant
from hic_sim.scene import parse_scene

ROOT = pathlib.Path(__file__).resolve().parents[3]
DT = 1e-3  # [s]
FINGERS = ("panda_leftfinger", "panda_rightfinger")


def fingertips_z(desc, q) -> float:
    """The lowest point [m] of the Panda's finger geoms at posture q (where the hand first touches a table)."""
    plant = MujocoPlant(desc, build_robot(desc))
    m, d = plant.model, plant.data
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f) for f in FINGERS]
    return min(float((d.geom_xpos[i] - np.abs(d.geom_xmat[i].reshape(3, 3)) @ m.geom_size[i])[2])
               for i in range(m.ngeom) if m.geom_bodyid[i] in ids)


def table_rig(config: str, **overrides):
    """config's controller (``overrides`` on its parameters) and the Panda in MuJoCo above a table whose top is 1 cm
    below the fingertips (friction 0.5): (robot, plant, controller, its cycle, θ0, the hand's start pose)."""
    desc = describe_builtin("panda")
    robot = build_robot(desc)
    q = np.array(desc.default_q)
    params = yaml.safe_load((ROOT / "config" / config).read_text())["hic_controller"]["ros__parameters"]
    params.pop("use_sim_time", None)
    params.update(overrides)
    top = fingertips_z(desc, q) - 0.01
    scene = parse_scene([f"{{name: table, shape: box, position: [0.5, 0.0, {top - 0.02}], size: [0.25, 0.4, 0.02], "
                         "friction: 0.5}"], DT)
    plant = MujocoPlant(desc, build_robot(desc), "implicitfast", scene)
    ctrl = build_controller(build_robot(desc), params)
    return robot, plant, ctrl, ControlCycle(ctrl), q, robot.frame_pose(q)


def press(config: str) -> tuple[np.ndarray, np.ndarray, float]:
    """The controller of ``config`` holding the Panda's hand 2 cm into a table (its top 1 cm below the fingertips),
    2 s; the contact wrench at the hand over the last second (rows), and Ke_z × (depth − mean penetration) [N]."""
    robot, plant, ctrl, cycle, q, (p0, R0) = table_rig(config)
    depth = 0.02  # [m] the target below the surface
    state, tau = SimState(0.0, q.copy(), np.zeros(7)), np.zeros(7)
    forces, pen = [], []
    for k in range(2000):
        if k == 10:
            ctrl.set_target_pose(p0 - [0.0, 0.0, 0.01 + depth], R0)
        wrench = plant.contact_wrench(state, tau, robot.frame_id)
        tau = cycle.step(k * DT, state.q, state.v, wrench).tau
        if k >= 1000:  # the last second: on the table
            forces.append(wrench)
            d = plant.data
            pen.append(max([-d.contact[i].dist for i in range(d.ncon)] or [0.0]))
        state = plant.step(state, tau, None, DT)
    assert not cycle.stopped, cycle.stop_reason
    return np.array(forces), np.array(pen), ctrl.law.gains.Ke[2, 2] * (depth - np.mean(pen))


def test_a_soft_pad_is_the_scene_objects_solimp_and_the_default_is_mujocos_own():
    desc = describe_builtin("panda")
    pad, plain = parse_scene(["{name: p, shape: box, size: [0.1, 0.1, 0.1], contact_impedance: [0.1, 0.95, 0.01]}",
                              "{name: q, shape: box, position: [0, 0, -1], size: [0.1, 0.1, 0.1]}"], DT)
    m = MujocoPlant(desc, build_robot(desc), "implicitfast", [pad, plain]).model
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in ("p", "q")]
    np.testing.assert_array_equal(m.geom_solimp[ids[0]], [0.1, 0.95, 0.01, 0.5, 2.0])
    spec = mujoco.MjSpec()  # what MuJoCo gives a geom nobody set: the default's contact is unchanged
    np.testing.assert_array_equal(m.geom_solimp[ids[1]], spec.worldbody.add_geom().solimp)


def test_the_hand_pressed_into_a_table_feels_the_impedances_spring_force():
    forces, _pen, expected = press("panda_table_push.yaml")  # Me 3 kg: near the arm's own inertia at the hand
    F = forces.mean(axis=0)
    assert F[2] > 0.0, F  # the table pushes up
    assert abs(F[2] - expected) <= 0.01 * expected, (F, expected)
    assert forces[:, 2].std() < 0.01 * expected, forces[:, 2].std()  # steady
    assert np.linalg.norm(F[:2]) <= 0.05 * F[2], F


def test_with_a_small_target_inertia_the_contact_force_chatters():
    """config/panda.yaml's Me = 1 kg: the law's (Λ Me⁻¹ − I) F_ext feeds the measured contact force back with a
    gain above one: the hand bounces on the table, the force swings between none and several times the spring's
    (docs/contact.md)."""
    forces, _pen, expected = press("panda.yaml")
    assert forces[:, 2].std() > 0.5 * expected, forces[:, 2].std()
    assert forces[:, 2].min() < 0.1 * expected < 2.0 * expected < forces[:, 2].max(), (forces[:, 2].min(),
                                                                                         forces[:, 2].max())


def test_the_contact_points_forces_add_up_to_what_the_hands_sensor_reads():
    """While the hand presses and slides on the table, each contact point: a finger on 'table', at the table's top
    (within the overlap), pushed up (the normal force ≥ 0), friction within μ × normal; together the points' forces
    and their moments about the hand are the hand's F/T wrench (the same contacts, the view draws them)."""
    seen = []

    def look(k, robot, plant, state, tau, wrench):
        if k % 100:
            return
        top = plant.scene[0].position[2] + plant.scene[0].size[2]
        points = plant.contacts(state, tau)
        hand = plant.frame_position(robot.frame_id)
        f = sum((c.force for c in points), np.zeros(3))
        n = sum((np.cross(c.position - hand, c.force) for c in points), np.zeros(3))
        np.testing.assert_allclose(np.r_[f, n], wrench, rtol=0.0, atol=1e-9)
        for c in points:
            assert c.link in FINGERS and c.object == "table", c
            assert abs(c.position[2] - top) <= c.depth + 1e-6 and c.depth >= 0.0, (c.position, top, c.depth)
            assert c.force[2] >= 0.0 and np.linalg.norm(c.force[:2]) <= 0.5 * c.force[2] + 1e-9, c.force
        seen.append(len(points))

    slide("hic", steps=2500, slide_at=1500, look=look)
    assert len(seen) == 25 and sum(seen) >= 2 * 20, seen  # on the table from the first second: two points or more


@pytest.mark.parametrize("entry, says", [
    ("{name: a, shape: cone, size: [1]}", "unknown shape 'cone'"),
    ("{name: a, shape: box, size: [0.1, -0.1, 0.1]}", "size must be > 0"),
    ("{name: a, shape: sphere, size: [0.1], contact_time: 0.001}", "shorter than two simulator steps"),
    ("{name: a, shape: sphere, size: [0.1], contact_damping: -1}", "contact_damping must be > 0"),
    ("{name: a, shape: box, size: [0.1, 0.1]}", "size needs 3 finite values"),
    ("{name: a, shape: box, size: [0.1, 0.1, 0.1], contact_impedance: [0.0, 0.95, 0.01]}",
     "contact_impedance [d0, d1, width] needs 0 < d0, d1 < 1 and width > 0"),
    ("{name: a, shape: box, size: [0.1, 0.1, 0.1], contact_impedance: [0.1, 0.95]}",
     "contact_impedance needs 3 finite values"),
    ("{name: a, shape: box, size: [0.1, 0.1, 0.1], colour: red}", "unknown key(s) ['colour']"),
    ("[1, 2]", "must be a mapping"),
])
def test_a_scene_entry_that_makes_no_sense_is_refused_naming_it(entry, says):
    with pytest.raises(ConfigError) as err:
        parse_scene([entry], DT)
    assert says in str(err.value) and "scene_objects" in str(err.value), str(err.value)


def test_an_object_the_arm_starts_inside_is_named_with_the_link_and_the_depth():
    desc = describe_builtin("panda")
    q = np.array(desc.default_q)
    top = fingertips_z(desc, q) + 0.005  # the table's top 5 mm above the fingertips: they start inside it
    scene = parse_scene([f"{{name: table, shape: box, position: [0.5, 0.0, {top - 0.02}], size: [0.25, 0.4, 0.02]}}"],
                        DT)
    said = MujocoPlant(desc, build_robot(desc), "implicitfast", scene).overlaps(q)
    assert said and all(line.startswith("'table' overlaps panda_") for line in said), said
    assert any("finger by 5.0 mm" in line for line in said), said
    clear = parse_scene([f"{{name: table, shape: box, position: [0.5, 0.0, {top - 0.03}], size: [0.25, 0.4, 0.02]}}"],
                        DT)
    assert MujocoPlant(desc, build_robot(desc), "implicitfast", clear).overlaps(q) == []


def slide(mode: str, steps: int = 8000, slide_at: int = 2000, look=None) -> dict:
    """config/panda_table_push.yaml's controller in ``mode``: the target 2 cm into the table, then (at step
    ``slide_at``) 20 cm along y at max_target_velocity 0.05 m/s; ``steps`` of 1 ms. The hand's height and y, the
    normal force, θ at the slide's start and end, the null-space path over the slide (Σ |N dθ| [rad]:
    RobotModel.nullspace_motion). ``look(k, robot, plant, state, tau, wrench)`` sees each step before the
    controller's cycle."""
    robot, plant, ctrl, cycle, q, (p0, R0) = table_rig("panda_table_push.yaml", mode=mode,
                                                       max_target_velocity=[0.05, 0.5])
    state, tau = SimState(0.0, q.copy(), np.zeros(7)), np.zeros(7)
    t, z, y, fz, q_start = [], [], [], [], None
    null_path = 0.0
    for k in range(steps):
        if k == 10:
            ctrl.set_target_pose(p0 - [0.0, 0.0, 0.03], R0)
        if k == slide_at:
            ctrl.set_target_pose(p0 - [0.0, 0.0, 0.03] + [0.0, 0.2, 0.0], R0)
            q_start = state.q.copy()
        wrench = plant.contact_wrench(state, tau, robot.frame_id)
        if look is not None:
            look(k, robot, plant, state, tau, wrench)
        tau = cycle.step(k * DT, state.q, state.v, wrench).tau
        q_before = state.q
        state = plant.step(state, tau, None, DT)
        if k >= slide_at:
            null_path += float(np.linalg.norm(robot.nullspace_motion(q_before, state.q - q_before)))
        p = robot.frame_pose(state.q)[0]
        t.append(k * DT)
        z.append(p[2])
        y.append(p[1] - p0[1])
        fz.append(wrench[2])
    assert not cycle.stopped, cycle.stop_reason
    return dict(t=np.array(t), z=np.array(z), y=np.array(y), fz=np.array(fz), drift=np.abs(state.q - q_start),
                null_path=null_path)


def test_sliding_on_the_table_the_hand_keeps_to_the_surface_and_only_hic_holds_the_null_space():
    """On MuJoCo's stiff default contact the normal force chatters step to step while sliding (its 20 ms mean
    stays within 5.9-10.9 N of the steady 8.0 N: docs/contact.md); the hand keeps to the surface in both modes.
    The contact stirs the posture the task leaves free: impedance mode lets it wander (no torque acts there),
    HIC's joint impedance holds it: its null-space path over the slide is a small fraction of impedance mode's."""
    runs = {mode: slide(mode) for mode in ("hic", "impedance")}
    for mode, r in runs.items():
        rest = (r["t"] > 1.5) & (r["t"] < 2.0)
        moving = (r["t"] > 2.2) & (r["t"] < 6.0)
        assert np.abs(r["z"][moving] - r["z"][rest].mean()).max() < 0.002, mode  # on the surface within 2 mm
        assert 0.18 < r["y"][-1] < 0.2, (mode, r["y"][-1])  # slid its 20 cm, friction's lag behind the target
        mean20 = np.convolve(r["fz"][moving], np.ones(20) / 20, mode="valid")
        assert 0.5 * 8.0 < mean20.min() and mean20.max() < 1.5 * 8.0, (mode, mean20.min(), mean20.max())
    # the joints' motion itself is not compared: the task needs most of it (the same in both modes)
    print("joint motion over the slide [rad]:", {m: np.round(r["drift"], 3).tolist() for m, r in runs.items()})
    print("null-space path over the slide [rad]:", {m: round(r["null_path"], 4) for m, r in runs.items()})
    assert runs["hic"]["null_path"] < 0.1 * runs["impedance"]["null_path"], {m: r["null_path"] for m, r in runs.items()}
