"""The law's maths by properties, finite differences and an independent implementation."""

from __future__ import annotations

import numpy as np
import pytest
from naive import gamma_pinv, naive_torque

from hic_common.errors import ConfigError, GainError, InputError
from hic_common.model import ROBOTS, load_robot
from hic_controller.law import HicGains, HicLaw, HicOptions, Reference, as_gain_matrix, projector

SEEDS = range(8)


def random_state(robot, rng):
    q = robot.default_q + rng.uniform(-0.6, 0.6, robot.nv)
    v = rng.uniform(-1.0, 1.0, robot.nv)
    return q, v


def random_gains(robot, rng) -> HicGains:
    """Diagonal gains drawn at random (same draws, same order, for a given generator state)."""
    dim, nv = robot.dim, robot.nv
    return HicGains.from_values(dim, nv, Me=rng.uniform(0.5, 2, dim), Be=rng.uniform(5, 30, dim),
                                Ke=rng.uniform(50, 300, dim), Mj=rng.uniform(0.01, 0.2, nv),
                                Bj=rng.uniform(1, 20, nv), Kj=rng.uniform(10, 500, nv), W=rng.uniform(1, 50, nv))


def jbar_at(robot, q):
    kin = robot.compute(q, np.zeros(robot.nv))
    Minv = np.linalg.inv(kin.M)
    return Minv @ kin.J.T @ np.linalg.inv(kin.J @ Minv @ kin.J.T)


@pytest.mark.parametrize("name,task", [("planar4", "planar"), ("panda", "pose"), ("panda", "position")])
@pytest.mark.parametrize("seed", SEEDS)
def test_gamma_properties(name, task, seed):
    rng = np.random.default_rng(seed)
    robot = load_robot(name, task=task)
    q, _ = random_state(robot, rng)
    Jbar = jbar_at(robot, q)
    W = np.diag(rng.uniform(0.5, 50.0, robot.nv))
    G = projector(Jbar, np.linalg.inv(W) @ np.linalg.inv(W))
    scale = np.abs(G).max()
    assert np.abs(Jbar.T @ G).max() < 1e-10 * scale
    assert np.abs(G @ G - G).max() < 1e-10 * scale
    # the paper's pinv form (eq. 12) is the same matrix
    assert np.allclose(G, gamma_pinv(Jbar, W), atol=1e-9 * scale)
    # W = I: the orthogonal projector onto null(J̄ᵀ)
    G_I = projector(Jbar, np.eye(robot.nv))
    assert np.allclose(G_I, np.eye(robot.nv) - Jbar @ np.linalg.pinv(Jbar), atol=1e-10)
    # Γτ* is the constrained least-squares minimiser (KKT system solved independently)
    tau_star = rng.normal(size=robot.nv) * 10
    m, l = Jbar.shape
    kkt = np.block([[2 * W @ W, Jbar], [Jbar.T, np.zeros((l, l))]])
    sol = np.linalg.solve(kkt, np.concatenate([2 * W @ W @ tau_star, np.zeros(l)]))[:m]
    assert np.allclose(G @ tau_star, sol, atol=1e-8 * np.abs(sol).max())


@pytest.mark.parametrize("name,task", [("planar4", "planar"), ("panda", "pose"), ("ur5", "position"),
                                       ("xarm7", "pose")])
@pytest.mark.parametrize("seed", range(4))
def test_jacobian_and_bias_against_finite_differences(name, task, seed):
    rng = np.random.default_rng(100 + seed)
    robot = load_robot(name, task=task)
    q, v = random_state(robot, rng)
    kin = robot.compute(q, v)
    eps = 1e-6
    R0 = kin.rotation
    for i in range(robot.nv):
        dq = np.zeros(robot.nv)
        dq[i] = eps
        kp, km = robot.compute(q + dq, v), robot.compute(q - dq, v)
        col = (kp.x - km.x) / (2 * eps)
        if task == "pose":
            import pinocchio as pin
            rot = (pin.log3(kp.rotation @ R0.T) - pin.log3(km.rotation @ R0.T)) / (2 * eps)
            col = np.concatenate([(kp.position - km.position) / (2 * eps), rot])
        assert np.allclose(kin.J[:, i], col, atol=1e-6), (i, kin.J[:, i], col)
    # J̇θ̇ = d/dt (J(θ(t)) θ̇) along θ(t) = θ + t θ̇ (θ̈ = 0)
    h = 1e-6
    Jdot_v = (robot.compute(q + h * v, v).J @ v - robot.compute(q - h * v, v).J @ v) / (2 * h)
    assert np.allclose(kin.dJdq, Jdot_v, atol=1e-5), (kin.dJdq, Jdot_v)


@pytest.mark.parametrize("mode", ["hic", "impedance"])
@pytest.mark.parametrize("compensation", ["task", "full"])
@pytest.mark.parametrize("accel", ["model", "none"])
@pytest.mark.parametrize("name", ["planar4", "panda"])
def test_fast_law_matches_naive_transcription(mode, compensation, accel, name):
    rng = np.random.default_rng(7)
    robot = load_robot(name)
    dim = robot.dim
    gains = random_gains(robot, rng)
    opts = HicOptions(mode=mode, compensation=compensation, accel_source=accel)
    law = HicLaw(robot, gains, opts)
    for _ in range(5):
        q, v = random_state(robot, rng)
        ref = Reference.hold(robot, robot.default_q)
        f = rng.normal(size=dim) * 5
        r = law.compute(q, v, f, ref)
        tau_naive = naive_torque(load_robot(name), gains, opts, q, v, f, ref)
        assert np.allclose(r.tau, tau_naive, rtol=1e-8, atol=1e-8), (r.tau, tau_naive)
        assert np.allclose(r.tau, r.tau_effector + r.tau_comp + r.tau_add)
        assert r.nullspace_leak < 1e-9 * max(1.0, np.abs(r.tau_add).max())
        # the result names every diagnostic, each finite
        for field in ("tau_effector", "tau_comp", "tau_add_star", "tau_add", "dX", "dX_dot", "qdd"):
            assert np.isfinite(getattr(r, field)).all()
        assert r.lambda_condition >= 1.0 and r.manipulability > 0


def test_model_algebraic_loop_is_consistent():
    """With accel_source=model, θ̈ used in τ*_add is the plant's θ̈ under the commanded τ."""
    robot = load_robot("planar4")
    law = HicLaw(robot, HicGains.paper())
    rng = np.random.default_rng(3)
    q, v = random_state(robot, rng)
    ref = Reference.hold(robot, robot.default_q)
    f = np.array([-15.0, 15.0])
    r = law.compute(q, v, f, ref)
    kin = robot.compute(q, v)
    qdd = np.linalg.solve(kin.M, r.tau - kin.h + kin.J.T @ f)
    g = law.gains
    expected_star = -g.Mj @ qdd - g.Bj @ v - g.Kj @ (q - ref.q_d)
    assert np.allclose(r.tau_add_star, expected_star, atol=1e-9)
    # the end-effector acceleration is exactly the target impedance's
    xdd = kin.J @ qdd + kin.dJdq
    target = np.linalg.solve(g.Me, f - g.Be @ (kin.J @ v) - g.Ke @ r.dX)
    assert np.allclose(xdd, target, atol=1e-9)


@pytest.mark.parametrize("bad,msg", [
    ({"Ke": [100.0]}, "ee_stiffness"),
    ({"Me": [1.0, -1.0]}, "ee_inertia"),
    ({"W": [50, 1, float("nan"), 1]}, "nullspace_weights"),
    ({"Kj": [[1, 2, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}, "joint_stiffness"),
    ({"Bj": [-1, 2, 20, 2]}, "joint_damping"),
    ({"Mj": "abc"}, "joint_inertia"),
])
def test_bad_gains_raise_naming_the_gain(bad, msg):
    values = dict(Me=[1, 1], Be=[20, 20], Ke=[100, 100], Mj=[0.1, 0.01, 0.1, 0.01], Bj=[20, 2, 20, 2],
                  Kj=[1000, 100, 1000, 100], W=[50, 1, 50, 1])
    values.update(bad)
    with pytest.raises(GainError, match=msg):
        HicGains.from_values(2, 4, **values)


def test_full_matrix_gains_accepted_row_major():
    K = as_gain_matrix("ee_stiffness", [100, 10, 10, 200], 2)
    assert np.array_equal(K, [[100, 10], [10, 200]])
    with pytest.raises(GainError, match="not positive definite"):
        as_gain_matrix("ee_inertia", [1, 2, 2, 1], 2)


def test_gains_of_wrong_robot_rejected_at_construction():
    with pytest.raises(GainError, match="ee_inertia.*6x6"):
        HicLaw(load_robot("panda"), HicGains.paper())
    with pytest.raises(ConfigError, match="mode: 'bogus' is not one of"):
        HicOptions(mode="bogus")
    with pytest.raises(ConfigError, match="effort_limits: expected 4 values, got 3"):
        HicLaw(load_robot("planar4"), HicGains.paper(), HicOptions(effort_limits=np.ones(3)))


def test_bad_state_raises_input_error():
    law = HicLaw(load_robot("planar4"), HicGains.paper())
    ref = Reference.hold(law.robot, law.robot.default_q)
    with pytest.raises(InputError):
        law.compute(np.zeros(3), np.zeros(4), np.zeros(2), ref)
    with pytest.raises(InputError):
        law.compute(np.array([0, np.nan, 0, 0]), np.zeros(4), np.zeros(2), ref)
    with pytest.raises(InputError):
        law.compute(np.zeros(4), np.zeros(4), np.array([np.inf, 0]), ref)


@pytest.mark.parametrize("mode", ["hic", "impedance"])
def test_singular_posture_is_flagged_and_bounded(mode):
    robot = load_robot("planar4")
    law = HicLaw(robot, HicGains.paper(), HicOptions(mode=mode))
    ref = Reference.hold(robot, robot.default_q)
    for q in (np.zeros(4), np.array([0.3, 0.0, 0.0, 0.0]), np.array([0.0, np.pi, 0.0, 0.0])):
        r = law.compute(q, np.zeros(4), np.array([-15.0, 15.0]), ref)
        assert r.singular
        assert all(np.isfinite(x).all() for x in r[:9])
        assert np.abs(r.tau).max() < 1e7
    r = law.compute(robot.default_q, np.zeros(4), np.zeros(2), ref)
    assert not r.singular


def test_effort_limits_clip_and_flag():
    robot = load_robot("planar4")
    law = HicLaw(robot, HicGains.paper(), HicOptions(effort_limits=np.full(4, 0.5)))
    ref = Reference.hold(robot, robot.default_q)
    r = law.compute(robot.default_q + 0.2, np.zeros(4), np.array([-15.0, 15.0]), ref)
    assert r.saturated and np.abs(r.tau).max() <= 0.5


def test_runaway_detected_and_torque_zeroed():
    robot = load_robot("planar4")
    law = HicLaw(robot, HicGains.paper(), HicOptions(max_joint_velocity=10.0))
    ref = Reference.hold(robot, robot.default_q)
    r = law.compute(robot.default_q, np.full(4, 11.0), np.zeros(2), ref)
    assert r.runaway and "max_joint_velocity" in r.runaway_reason
    assert not np.any(r.tau)


def test_every_named_robot_loads():
    for name in ROBOTS:
        robot = load_robot(name)
        assert len(robot.joint_names) == robot.nv and robot.dim <= 6


@pytest.mark.parametrize("accel", ["model", "measured", "none"])
@pytest.mark.parametrize("name", ["planar4", "panda"])
def test_moving_references_and_both_backends_agree(accel, name):
    """X_d(t), Ẋ_d, Ẍ_d and θ_d(t), θ̇_d, θ̈_d: the compiled kernel and numpy give the same τ, and with
    the model loop the end-effector acceleration is the target impedance's about the moving X_d."""
    rng = np.random.default_rng(11)
    robot = load_robot(name)
    dim, nv = robot.dim, robot.nv
    gains = random_gains(robot, rng)
    laws = {b: HicLaw(robot, gains, HicOptions(accel_source=accel, compensation="full", backend=b))
            for b in ("numba", "numpy")}
    q, v = random_state(robot, rng)
    ref = Reference.hold(robot, robot.default_q)
    ref.xd_dot, ref.xd_ddot = rng.normal(size=dim) * 0.1, rng.normal(size=dim)
    ref.qd_dot, ref.qd_ddot = rng.normal(size=nv) * 0.1, rng.normal(size=nv)
    f = rng.normal(size=dim) * 3
    qdd_meas = rng.normal(size=nv)
    res = {b: law.compute(q, v, f, ref, qdd_meas) for b, law in laws.items()}
    for field in ("tau", "tau_effector", "tau_comp", "tau_add_star", "tau_add", "dX_dot", "qdd"):
        np.testing.assert_allclose(getattr(res["numba"], field), getattr(res["numpy"], field), rtol=1e-9,
                                   atol=1e-9, err_msg=field)
    r = res["numba"]
    kin = robot.compute(q, v)
    xdd = kin.J @ r.qdd + kin.dJdq
    target = ref.xd_ddot + np.linalg.solve(gains.Me, f - gains.Be @ (kin.J @ v - ref.xd_dot) - gains.Ke @ r.dX)
    np.testing.assert_allclose(xdd, target, atol=1e-8)
    assert r.nullspace_leak < 1e-9 * max(1.0, np.abs(r.tau_add).max())


@pytest.mark.parametrize("mode", ["inverse_inertia", "inertia"])
@pytest.mark.parametrize("name", ["planar4", "panda"])
def test_posture_dependent_weights_both_backends_and_the_projector_they_make(mode, name):
    """nullspace_weights_mode: W from M(θ) at every cycle (the gains' W unused). Both backends agree; with
    inverse_inertia (W⁻² = M) τ_add = (I − JᵀJ̄ᵀ) τ*_add, the dynamically consistent null-space projection;
    the end-effector untouched either way (leak ~0), at seeded random states."""
    rng = np.random.default_rng(5)
    robot = load_robot(name)
    gains = random_gains(robot, rng)
    laws = {b: HicLaw(robot, gains, HicOptions(nullspace_weights_mode=mode, compensation="full", backend=b))
            for b in ("numba", "numpy")}
    for _ in range(3):
        q, v = random_state(robot, rng)
        ref = Reference.hold(robot, robot.default_q)
        f = rng.normal(size=robot.dim)
        res = {b: law.compute(q, v, f, ref) for b, law in laws.items()}
        for field in ("tau", "tau_add", "tau_add_star"):
            np.testing.assert_allclose(getattr(res["numba"], field), getattr(res["numpy"], field), rtol=1e-9,
                                       atol=1e-9, err_msg=field)
        r = res["numpy"]
        assert r.nullspace_leak < 1e-9 * max(1.0, np.abs(r.tau_add).max())
        if mode == "inverse_inertia":
            J, Jbar = robot.compute(q, v).J, jbar_at(robot, q)
            np.testing.assert_allclose(r.tau_add, (np.eye(robot.nv) - J.T @ Jbar.T) @ r.tau_add_star, atol=1e-8)
    with pytest.raises(ConfigError, match="nullspace_weights_mode"):
        HicOptions(nullspace_weights_mode="diagonal")


# ---------------------------------------------------------------------- the compiled kernel's own algebra
def test_kernel_log3_matches_pinocchio_near_zero_and_pi():
    import pinocchio as pin

    from hic_controller import _kernel

    rng = np.random.default_rng(5)
    for angle in (0.0, 1e-9, 1e-5, 1e-3, 0.5, 2.0, np.pi - 1e-2, np.pi - 1e-4, np.pi - 1e-7, np.pi):
        for _ in range(5):
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            R = pin.exp3(axis * angle)
            w = _kernel.log3(R)
            np.testing.assert_allclose(pin.exp3(w), R, atol=1e-12)  # a rotation vector of R
            assert np.linalg.norm(w) <= np.pi + 1e-12
            if angle < np.pi - 1e-6:  # away from π the vector is unique
                np.testing.assert_allclose(w, pin.log3(R), atol=1e-9)


@pytest.mark.parametrize("seed", range(5))
def test_kernel_eigh_matches_lapack_from_any_start(seed):
    from hic_controller import _kernel

    rng = np.random.default_rng(seed)
    for n, rank in ((2, 2), (3, 3), (6, 6), (6, 4)):
        A = rng.normal(size=(n, rank))
        S = A @ A.T
        start = np.linalg.qr(rng.normal(size=(n, n)))[0]  # any orthonormal basis: a warm start
        for w, V in (_kernel.eigh(S), _kernel.eigh_from(S, start)):
            np.testing.assert_allclose(w, np.linalg.eigvalsh(S), atol=1e-12 * np.abs(S).max())
            np.testing.assert_allclose(V @ np.diag(w) @ V.T, S, atol=1e-12 * np.abs(S).max())
            np.testing.assert_allclose(V.T @ V, np.eye(n), atol=1e-12)


@pytest.mark.parametrize("mode", ["hic", "impedance"])
def test_backends_agree_at_singular_postures_and_along_a_path(mode):
    """The kernel's warm-started eigen-decomposition and the numpy path agree step after step,
    at singular postures too (same damped inverse, same pseudo-inverse in Γ)."""
    robot = load_robot("planar4")
    laws = {b: HicLaw(robot, HicGains.paper(), HicOptions(mode=mode, backend=b)) for b in ("numba", "numpy")}
    ref = Reference.hold(robot, robot.default_q)
    f = np.array([-15.0, 15.0])
    path = [robot.default_q + 0.001 * k * np.array([1.0, -2.0, 0.5, 1.0]) for k in range(50)]
    for q in path + [np.zeros(4), np.array([0.3, 0.0, 0.0, 0.0]), np.array([0.0, np.pi, 0.0, 0.0])]:
        v = np.full(4, 0.1)
        r = {b: law.compute(q, v, f, ref) for b, law in laws.items()}
        assert r["numba"].singular == r["numpy"].singular
        scale = max(1.0, np.abs(r["numpy"].tau).max())
        np.testing.assert_allclose(r["numba"].tau, r["numpy"].tau, atol=1e-7 * scale, rtol=1e-7)
        if not r["numpy"].singular:  # at a singularity cond(Λ) is rounding noise (1e16 or inf)
            np.testing.assert_allclose(r["numba"].lambda_condition, r["numpy"].lambda_condition, rtol=1e-6)
        else:
            assert r["numba"].lambda_condition > 1e6
