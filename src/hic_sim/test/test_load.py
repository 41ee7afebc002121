"""A load at the hand (``load_mass``, ``load_com``, ``load_inertia``): in the model's dynamics, and
what the hand does when the model knows it or not (the Panda, offline, the plant carrying it)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hic_common.errors import ConfigError, ModelError
from hic_common.model import build_robot, describe_builtin, load_robot
from hic_controller.parameters import build_controller
from hic_sim.offline import run_closed_loop

DT = 1e-3
MASS, COM = 1.5, (0.02, -0.01, 0.05)  # [kg], [m] in the hand's frame
INERTIA = (0.004, 0.005, 0.003, 0.0005, -0.0002, 0.0001)  # [kg·m²] Ixx Iyy Izz Ixy Ixz Iyz about the CoM


def panda(mass: float = 0.0, com=(0.0, 0.0, 0.0), inertia=(0.0,) * 6):
    return build_robot(describe_builtin("panda", load_mass=mass, load_com=tuple(com),
                                        load_inertia=tuple(inertia)))


def test_a_load_adds_its_weight_to_g_and_its_inertia_to_m_as_a_rigid_body_at_the_hand():
    """Against the body's own terms, from the hand's frame Jacobian (no Pinocchio payload involved): the CoM's
    linear Jacobian J_c = J_v − [R c]× J_ω, Δg = −m J_cᵀ g_world, ΔM = m J_cᵀ J_c + J_ωᵀ (R I Rᵀ) J_ω."""
    bare, loaded = panda(), panda(MASS, COM, INERTIA)
    rng = np.random.default_rng(7)
    c, (ixx, iyy, izz, ixy, ixz, iyz) = np.array(COM), INERTIA
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    for _ in range(5):
        q = bare.default_q + rng.uniform(-0.5, 0.5, bare.nv)
        data = bare.model.createData()
        pin.forwardKinematics(bare.model, data, q)
        pin.updateFramePlacements(bare.model, data)
        J = pin.computeFrameJacobian(bare.model, data, q, bare.frame_id, pin.LOCAL_WORLD_ALIGNED)
        R = data.oMf[bare.frame_id].rotation
        Jc = J[:3] - pin.skew(R @ c) @ J[3:]
        dg = -MASS * Jc.T @ bare.model.gravity.linear
        dM = MASS * Jc.T @ Jc + J[3:].T @ (R @ inertia @ R.T) @ J[3:]
        np.testing.assert_allclose(loaded.gravity_torque(q) - bare.gravity_torque(q), dg, atol=1e-10)
        np.testing.assert_allclose(pin.crba(loaded.model, loaded.model.createData(), q)
                                   - pin.crba(bare.model, bare.model.createData(), q), dM, atol=1e-10)
    assert np.abs(dg).max() > 1.0  # 1.5 kg on a Panda's hand: newton-metres on the shoulder


@pytest.mark.parametrize("known", [False, True], ids=["unknown_to_the_model", "in_the_model"])
def test_a_load_the_model_knows_holds_the_hand_one_it_does_not_moves_it_by_what_the_shaping_leaves(known):
    """1.5 kg at the hand's origin (its weight F = [0, 0, −m g] and no moment), carried by the plant from t = 0,
    nothing else pushing, no F/T sensor, HIC at the Panda's defaults (Ke 400 N/m, Me 1 kg). Unknown to the
    model, the weight is a force the law never measures: the inertia shaping, which turns a measured force's
    Λ into Me, leaves an unmeasured one the apparent stiffness Λ Me⁻¹ Ke, so the hand settles at
    e = Ke⁻¹ Me Λ(θ)⁻¹ F (all six components, to 1 %: 9.1 mm down, 2.9 mm back, 29 mrad of tilt here, not
    F/Ke's 36.8 mm straight down), still by < 0.01 mm over the last 0.5 s of 3. In the model (load_* as the
    plant's): the law compensates its weight, and the hand stays within 0.1 mm of where it started at every
    cycle, not only at the end."""
    plant = panda(MASS)
    model = panda(MASS) if known else panda()
    ctrl = build_controller(model, {})
    r = run_closed_loop(ctrl, plant, plant.default_q, 3.0, DT, lambda t: np.zeros(6))
    assert not r.runaway, r.runaway_reason
    if known:
        assert np.abs(r.x - r.x[0]).max() < 1e-4, np.abs(r.x - r.x[0]).max()
        return
    k = model.compute(r.q[-1], np.zeros(model.nv))
    lam = np.linalg.inv(k.J @ k.Minv @ k.J.T)  # the model's Λ(θ) at the rest posture [kg, kg·m]
    g = ctrl.law.gains
    weight = np.array([0.0, 0.0, -MASS * 9.81, 0.0, 0.0, 0.0])
    expected = np.linalg.solve(g.Ke, g.Me @ np.linalg.solve(lam, weight))
    np.testing.assert_allclose(r.dX[-1], expected, rtol=0.01, atol=1e-5)
    assert expected[2] < -0.005 and abs(expected[2]) < 0.5 * MASS * 9.81 / g.Ke[2, 2]  # stiffer than Ke here
    late = r.t >= r.t[-1] - 0.5
    assert np.ptp(r.x[late], axis=0).max() < 1e-5, np.ptp(r.x[late], axis=0)


def test_a_load_that_is_not_a_body_is_refused_by_name():
    with pytest.raises(ModelError, match="load"):
        panda(0.0, inertia=(1.0, 1.0, 1.0, 0.0, 0.0, 0.0))  # an inertia without a mass
    with pytest.raises(ModelError, match="positive semi-definite"):
        panda(1.0, inertia=(0.001, 0.001, 0.001, 0.01, 0.0, 0.0))


def test_the_mujoco_engine_refuses_a_load_it_would_leave_out():
    from types import SimpleNamespace

    from hic_sim.mujoco_engine import scene_plant

    desc = describe_builtin("panda", load_mass=MASS)
    with pytest.raises(ConfigError, match="load_mass"):
        scene_plant(desc, load_robot("panda"), SimpleNamespace(), load_robot("panda").default_q)
