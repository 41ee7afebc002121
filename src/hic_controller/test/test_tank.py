"""The passivity tank (``passivity: tank``, hic_controller.tank): the controller never gives the arm more energy
than it took, measured on the simulated arm (its kinetic energy, the world's work on it), not on the tank's
own books."""

from __future__ import annotations

import numpy as np
import pytest

from hic_common.errors import ConfigError
from hic_common.model import load_robot
from hic_controller.parameters import SCHEMA, build_controller, build_law, build_safety, default_gains, sizes_of
from hic_sim.offline import run_closed_loop

DT = 1e-3
PAPER_Q = [np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4]
# docs/equations.md: the paper's W runs away from these under its 15 N step (with the stability guard off)
RUNAWAY = {
    "A": [np.pi / 6, np.pi / 3, -np.pi / 6, np.pi / 3],
    "B": [np.pi / 4] * 4,
    "C": [np.pi / 2, -np.pi / 2, np.pi / 2, -np.pi / 2],
}
STEP = np.array([-15.0, 15.0, 0.0, 0.0, 0.0, 0.0])  # the paper's step at the hand [N], from 0.1 s


def step(t: float) -> np.ndarray:
    return STEP if t >= 0.1 else np.zeros(6)


def paper(**values):
    """The paper's controller (its gains, W, task compensation, no rate limit) with the guard off."""
    return build_controller(load_robot("planar4"), {"robot": "planar4", "max_effort_rate": [],
                                                    "stability_guard": False, **values})


def run(ctrl, q0, duration, disturbance, on_cycle=None):
    return run_closed_loop(ctrl, load_robot("planar4"), np.array(q0, dtype=float), duration, DT, disturbance,
                           on_cycle=on_cycle)


def world_work(r) -> np.ndarray:
    """The world's work on the arm step by step [J]: the wrench held over each step, through the hand's Jacobian
    at its start (what the simulator applies), times the step's joint displacement."""
    plant = load_robot("planar4")
    return np.array([float((plant.compute(r.q[k], r.v[k]).J6.T @ r.wrench[k]) @ (r.q[k + 1] - r.q[k]))
                     for k in range(len(r.t) - 1)])


def kinetic(r) -> np.ndarray:
    """½ θ̇ᵀ M(θ) θ̇ [J] of the simulated arm at every sample."""
    plant = load_robot("planar4")
    out = []
    for q, v in zip(r.q, r.v, strict=True):
        M = plant.compute(q, v).M
        out.append(0.5 * float(v @ M @ v))
    return np.array(out)


@pytest.mark.parametrize("acting", [False, True])
def test_the_compiled_split_equals_the_numpy_split(acting):
    """hic_controller._kernel.tank_split against tank.split_numpy at seeded random inputs (7 joints, a pose task, a
    rate limit and effort limits that bite): the same command, sub-task share and scales to 1e-12."""
    from hic_controller import _kernel
    from hic_controller.tank import split_numpy

    rng = np.random.default_rng(5)
    nv, dim = 7, 6
    for _ in range(50):
        v, qdd, tau, tau_add, nle, tau_comp, g = (rng.normal(size=nv) for _ in range(7))
        J = rng.normal(size=(dim, nv))
        A, B = (rng.normal(size=(dim, dim)) for _ in range(2))
        Kp, Be = A @ A.T, B @ B.T
        X = rng.normal(size=(nv, nv))
        Bj = X @ X.T
        dX, xd = rng.normal(size=dim) * 0.1, rng.normal(size=dim) * 0.05
        rate, limits = np.full(nv, 1000.0), np.full(nv, 2.0)
        energy = 0.01 if acting else 1e4  # a tank nearly at its 0.05 J floor, or a full one
        prev = (0.7, 0.4) if acting else (1.0, 1.0)  # the scales of the last cycle
        s_in = np.array([rng.uniform(0.5, 1.0), 1e-3, energy, energy * 0.9, 0.05, *prev, 0.01, 0.5, 0.4])
        args = (v, qdd, tau * (5.0 if acting else 0.1), tau_add, nle, tau_comp, g, J, Kp, dX, Be, Bj, xd, rate,
                limits, s_in)
        out_n, sub_n, s_n = split_numpy(*args)
        out_k, sub_k, s_k = _kernel.tank_split(*args)
        np.testing.assert_allclose(out_k, out_n, rtol=0, atol=1e-12)
        np.testing.assert_allclose(sub_k, sub_n, rtol=0, atol=1e-12)
        np.testing.assert_allclose(s_k, s_n, rtol=0, atol=1e-12)
        assert bool(s_n[2]) is acting


def test_the_compiled_tank_step_equals_the_numpy_step_through_a_run_that_scales():
    """The whole compiled cycle of the tank (``_kernel.tank_step``: books, split, damper share, counts, in one call)
    against its numpy twin (:func:`hic_controller.tank.step_numpy`) fed the same inputs every cycle of a run that
    scales (posture A, guard off, the paper's step, 1 s): the same command to 1e-9 N·m and the same energies to
    1e-9 J at every cycle, the same counts at the end."""
    from hic_controller.tank import EnergyTank

    ctrl = paper(passivity="tank")
    tank = ctrl.tank
    twin = EnergyTank(ctrl.robot, tank.options, tank.gravity_by_robot, None, compiled=False)
    compiled_scale, worst = tank.scale, [0.0, 0.0]

    def both(*args, **kw):
        want = twin.scale(*args, **kw)
        got = compiled_scale(*args, **kw)
        worst[0] = max(worst[0], float(np.abs(got - want).max()))
        worst[1] = max(worst[1], abs(tank.energy - twin.energy), abs(tank.subtask_energy - twin.subtask_energy))
        return got
    tank.scale = both
    r = run(ctrl, RUNAWAY["A"], 1.0, step)
    assert not r.runaway
    assert tank.cycles_scaled == twin.cycles_scaled > 100, (tank.cycles_scaled, twin.cycles_scaled)
    assert worst[0] < 1e-9 and worst[1] < 1e-9, worst
    assert tank.min_alpha == pytest.approx(twin.min_alpha, abs=1e-12)
    assert tank.overdrawn == pytest.approx(twin.overdrawn, abs=1e-12)


def test_the_compiled_damper_share_equals_the_numpy_one():
    """hic_controller._kernel.tank_damper_share against tank.damper_share_numpy: the Panda's M at random postures
    (its upper triangle, as Pinocchio leaves it), random dampers scaled so that h λ_max(M⁻¹D) falls on both
    sides of 1: the same κ to 1e-12 relative (the kernel's Jacobi warm-started from the last call's vectors),
    and κ < 1 exactly where h λ_max > 1."""
    from hic_controller import _kernel
    from hic_controller.tank import damper_share_numpy

    robot = load_robot("panda")
    rng = np.random.default_rng(11)
    below = 0
    V = np.eye(robot.nv)  # the kernel's warm start, carried from posture to posture as in a loop
    for k in range(40):
        q = robot.default_q + rng.uniform(-0.8, 0.8, robot.nv)
        robot.terms(q, np.zeros(robot.nv))
        M, J = robot.data.M.copy(), robot.task_jacobian().copy()
        A, X = rng.normal(size=(6, 6)), rng.normal(size=(7, 7))
        Be, Bj = A @ A.T, X @ X.T * rng.uniform(0.0, 1.0)
        Mfull = np.triu(M) + np.triu(M, 1).T
        lam = float(np.max(np.real(np.linalg.eigvals(np.linalg.solve(Mfull, J.T @ Be @ J + Bj)))))
        c = 10.0 ** rng.uniform(-1.5, 1.5) / (1e-3 * lam)  # h λ_max from 0.03 to 30
        Be, Bj, lam = c * Be, c * Bj, c * lam
        kn = damper_share_numpy(M, J, Be, Bj, 1e-3)
        kk = _kernel.tank_damper_share(np.ascontiguousarray(M), np.ascontiguousarray(J), Be, Bj, 1e-3, V)
        assert kk == pytest.approx(kn, rel=1e-12, abs=0.0), (k, kk, kn)
        assert (kn < 1.0) == (lam * 1e-3 > 1.0), (lam, kn)
        below += kn < 1.0
    assert 5 < below < 35, below  # both sides of 1 were tried


def test_at_the_papers_scenario_the_tank_never_acts_and_the_torques_are_bit_identical():
    """The paper's HIC run (its posture, its 15 N step): the tank follows the energy (the spring stretched by the
    push fills it) but never scales, and every torque equals the run without it, bit for bit."""
    off = run(paper(), PAPER_Q, 2.0, step)
    ctrl = paper(passivity="tank")
    on = run(ctrl, PAPER_Q, 2.0, step)
    np.testing.assert_array_equal(on.tau, off.tau)
    tank = ctrl.tank
    assert tank.cycles_scaled == 0 and tank.min_alpha == 1.0
    # 0.2121 m stretched at 100 N/m holds ½ K dX² = 2.25 J in the spring; the push did that work and more
    assert tank.spring == pytest.approx(0.5 * 100.0 * 0.2121 ** 2 * 1.0, rel=0.01)
    assert tank.energy > tank.options.initial  # the dampers' take: the tank ends fuller than it began


def test_conventional_impedance_with_me_equal_to_lambda_never_acts_under_random_pushes():
    """Conventional impedance with Me = Λ(θ0) (no inertia shaping at the start), fixed gains and target, a seeded
    sequence of pushes: nothing non-passive to pay for, the tank never scales, the torques are bit-identical."""
    robot = load_robot("planar4")
    kin = robot.compute(np.array(PAPER_Q), np.zeros(4))
    lam = np.linalg.inv(kin.J @ kin.Minv @ kin.J.T)
    values = {"mode": "impedance", "ee_inertia": [float(x) for x in lam.ravel()]}
    rng = np.random.default_rng(11)
    pushes = [(0.05 + 0.2 * i, rng.normal(size=2) * 5.0) for i in range(10)]

    def push(t):
        f = np.zeros(6)
        for t0, fp in pushes:
            if t0 <= t < t0 + 0.05:
                f[:2] = fp
        return f
    off = run(paper(**values), PAPER_Q, 2.0, push)
    ctrl = paper(passivity="tank", **values)
    on = run(ctrl, PAPER_Q, 2.0, push)
    assert np.abs(off.dX).max() > 0.01  # the pushes move the hand
    np.testing.assert_array_equal(on.tau, off.tau)
    assert ctrl.tank.cycles_scaled == 0


def test_the_tanks_books_are_the_arms_energy_balance():
    """Kinetic energy + the spring's V + both tanks change by exactly the world's work (the ceiling dropped
    nothing here): the books follow the simulated arm, at every sample, to the integrator's accuracy."""
    ctrl = paper(passivity="tank")
    rows = []
    r = run(ctrl, PAPER_Q, 1.0, step, on_cycle=lambda t, c: rows.append((c.tank.total, c.tank.spring)))
    # on_cycle runs before each cycle: row k+1 holds the books after cycle k (the step k-1 -> k paid, V at k)
    books = np.array([a + b for a, b in rows[1:]])
    H = kinetic(r)[: len(books)]
    ext = np.concatenate([[0.0], np.cumsum(world_work(r))])[: len(books)]
    assert ctrl.tank.dropped == 0.0
    balance = H + books - (H[0] + books[0]) - ext
    assert ext[-1] > 2.0  # the push did joules of work
    assert np.abs(balance).max() < 1e-3 * ext[-1], np.abs(balance).max()


@pytest.mark.parametrize("name", sorted(RUNAWAY))
def test_where_the_papers_w_runs_away_the_tank_keeps_the_arm_bounded(name):
    """Guard off, the paper's step: without the tank the arm thrashes at 30+ rad/s or trips the runaway stop; with
    it no runaway in 5 s, the joints ten times slower, and the arm never holds more energy than the push gave it
    plus both tanks' start. (It need not settle: the tanks refill from the dampers and the unstable sub-task comes
    back, again and again; the stability guard is what settles them: docs/passivity.md.)"""
    q0 = RUNAWAY[name]
    off = run(paper(), q0, 5.0, step)
    fast_off = np.abs(off.v[-1000:]).max()
    assert off.runaway or fast_off > 30.0, (off.runaway_reason, fast_off)
    ctrl = paper(passivity="tank")
    on = run(ctrl, q0, 5.0, step)
    assert not on.runaway, on.runaway_reason
    assert np.abs(on.v[-1000:]).max() < 10.0
    assert ctrl.tank.cycles_scaled > 0 and ctrl.tank.min_alpha < 0.01
    start = ctrl.tank.options.initial + ctrl.tank.options.subtask
    gained = kinetic(on) - np.concatenate([[0.0], np.cumsum(world_work(on))])  # the arm's energy beyond the push's
    assert gained.max() < start + 0.1 * start


def _pumped(mode: str, duration: float, disturbance, extra=None, frame_wrenches=None):
    """Ke modulated by ±80 % at twice the hand's natural frequency (Me 1 kg, Ke 100 N/m: 2·10 rad/s), light
    damping (Be 2 N·s/m): a parametric pump. The gains set live each cycle, as a node would."""
    robot = load_robot("planar4")
    values = {"robot": "planar4", "ee_damping": [2.0, 2.0], "max_effort_rate": [], "stability_guard": False,
              "passivity": mode, "tank_initial_energy": 0.5, "tank_subtask_energy": 0.5, **(extra or {})}
    checked = SCHEMA.validate(values, sizes_of(robot), default_gains(robot.name, robot.dim, robot.nv))
    ctrl = build_controller(robot, checked)

    def pump(t, c):  # a node's accepted set: the checked values with the one changed, law and protections rebuilt
        k = 100.0 * (1.0 + 0.8 * np.sin(20.0 * t))
        vals = checked.replace(ee_stiffness=(k, k))
        c.reconfigure(build_law(robot, vals), build_safety(robot, vals))
    return ctrl, run_closed_loop(ctrl, load_robot("planar4"), np.array(PAPER_Q), duration, DT, disturbance,
                                 on_cycle=pump, frame_wrenches=frame_wrenches)


def test_a_stiffness_pumped_at_twice_the_natural_frequency_grows_without_the_tank_and_stays_bounded_with_it():
    kick = lambda t: np.array([5.0, 0, 0, 0, 0, 0]) if t < 0.05 else np.zeros(6)  # noqa: E731
    _, off = _pumped("none", 6.0, kick)
    per_second = [np.linalg.norm(off.dX[k * 1000:(k + 1) * 1000], axis=1).max() for k in range(6)]
    assert off.runaway or per_second[-1] > 10.0 * per_second[0], per_second  # the pump feeds it
    ctrl, on = _pumped("tank", 6.0, kick)
    assert not on.runaway
    late = np.linalg.norm(on.dX[3000:], axis=1).max()
    # it stops growing: the last 3 s no wider than the 1 s to 3 s, and within what the joules it was given (the
    # kick's, both tanks' 0.5 J) can stretch the softest spring of the pump, 20 N/m
    assert late <= 1.1 * np.linalg.norm(on.dX[1000:3000], axis=1).max()
    assert 0.5 * 20.0 * late ** 2 < 1.0 + world_work(on).clip(min=0.0).sum()
    assert late < 0.3 * per_second[-1]
    assert ctrl.tank.cycles_scaled > 0


ELBOW = {"points": ["elbow"], "point_frames": ["link2_tip"], "point_tasks": ["position"], "point_inertia": [1.0, 1.0],
         "point_damping": [40.0, 40.0], "point_stiffness": [400.0, 400.0]}  # config/paper_elbow.yaml's point


@pytest.mark.parametrize("at_point", [False, True], ids=["hand", "hand_and_elbow_point"])
def test_passivity_measured_the_arm_never_gives_back_more_than_it_held_plus_the_tanks(at_point):
    """HIC with the pumped stiffness, a seeded sequence of pushes (at the hand; and at the elbow, an impedance
    point of the law) and a viscous world at the hand (it takes every joule the arm gives it): the energy the arm
    has given back to the world, −Σ W_ext (the elbow's pushes included), never exceeds what it started with (at
    rest on its target: 0) plus both tanks' start, at any sample. Without the tank it does."""
    import pinocchio as pin

    rng = np.random.default_rng(9 if at_point else 7)
    pushes = [(0.05 + 0.25 * i, rng.normal(size=2) * 3.0, rng.normal(size=2) * 3.0) for i in range(24)]
    world = load_robot("planar4")

    def pushed(t, k):
        f = np.zeros(6)
        for push in pushes:
            if push[0] <= t < push[0] + 0.02:
                f[:2] = push[k]
        return f

    def hand(t, q, v):
        f = pushed(t, 1)
        f[:3] -= 0.5 * (world.compute(q, v).J6 @ v)[:3]  # 0.5 N·s/m
        return f

    def elbow(t):
        return [("link2_tip", pushed(t, 2))] if at_point else []
    extra = {"mode": "hic", **(ELBOW if at_point else {})}
    plant = load_robot("planar4")
    fid = plant.model.getFrameId("link2_tip")

    def returned(r) -> np.ndarray:
        work = world_work(r)
        if at_point:
            for k in range(len(work)):
                Je = pin.computeFrameJacobian(plant.model, plant.data, plant.configuration(r.q[k]), fid,
                                              pin.LOCAL_WORLD_ALIGNED)
                work[k] += float((Je.T @ pushed(r.t[k], 2)) @ (r.q[k + 1] - r.q[k]))
        return -np.cumsum(work)
    bound = 0.5 + 0.5  # tank_initial_energy + tank_subtask_energy [J]
    _, off = _pumped("none", 6.0, hand, extra, elbow)
    assert returned(off).max() > bound
    ctrl, on = _pumped("tank", 6.0, hand, extra, elbow)
    assert returned(on).max() <= bound, returned(on).max()
    assert ctrl.tank.cycles_scaled > 0


@pytest.mark.parametrize("values,param", [
    ({"tank_min_energy": 30.0}, "tank_min_energy"),  # above the 20 J ceiling
    ({"tank_initial_energy": 25.0}, "tank_initial_energy"),
    ({"tank_subtask_energy": 0.01}, "tank_subtask_energy"),  # below the 0.05 J floor
])
def test_tank_settings_that_cannot_hold_are_refused_naming_the_parameter(values, param):
    with pytest.raises(ConfigError) as e:
        paper(passivity="tank", **values)
    assert e.value.name == param, str(e.value)


def test_passivity_switched_live_starts_a_tank_at_its_initial_energy_and_none_removes_it():
    robot = load_robot("planar4")
    ctrl = paper()
    assert ctrl.tank is None
    on = {"robot": "planar4", "max_effort_rate": [], "stability_guard": False, "passivity": "tank",
          "tank_initial_energy": 3.0}
    ctrl.reconfigure(build_law(robot, on), build_safety(robot, on))
    assert ctrl.tank is not None and ctrl.tank.energy == 3.0
    ctrl.reconfigure(build_law(robot, dict(on, passivity="none")), build_safety(robot, dict(on, passivity="none")))
    assert ctrl.tank is None


@pytest.mark.parametrize("name", sorted(RUNAWAY))
def test_with_the_guard_on_the_runaway_postures_settle_and_the_tank_never_scales(name):
    """The guard (on by default) fades the unstable sub-task before it has spent its tank: with both on, the arm
    comes to rest and the tank never scales (the two do not fight)."""
    ctrl = paper(passivity="tank", stability_guard=True)
    r = run(ctrl, RUNAWAY[name], 2.0, step)
    assert not r.runaway
    assert np.abs(r.v[-100:]).max() < 0.05
    assert ctrl.tank.cycles_scaled == 0


def test_a_scale_cut_in_a_transient_comes_back_at_rest_without_the_tank_refilling():
    """Guard and tank on, the paper's step at (π/2, −2.513, −π/4, −π) (a posture where the guard fades the
    sub-task): the transient empties the end-effector's tank and the shaping is cut to under 0.1. At rest the
    shaping costs nothing, so it comes back although nothing refills the tank to half its start (no motion, no
    dissipation): both scales are 1 again by 2 s, the tank still under its refill level, and the hand on the
    target impedance's steady response within 0.1 mm (the arm keeps the law it was configured with)."""
    from hic_controller.target import target_response

    ctrl = paper(passivity="tank", stability_guard=True)
    r = run(ctrl, [np.pi / 2, -2.513272, -np.pi / 4, -np.pi], 2.0, step)
    tank, g = ctrl.tank, ctrl.law.gains
    assert not r.runaway
    assert tank.cycles_scaled > 0 and tank.min_alpha < 0.1, (tank.cycles_scaled, tank.min_alpha)
    refill = tank.options.floor + 0.5 * (tank.options.initial - tank.options.floor)
    assert tank.energy < refill, tank.energy  # it was not the tank refilling that brought the shaping back
    assert tank.alpha_shape == 1.0 and tank.alpha_subtask == 1.0
    F = np.array([step(t)[:2] for t in r.t])
    ref = target_response(F, DT, g.Me, g.Be, g.Ke)
    assert np.linalg.norm(r.dX[-1, :2] - ref[len(r.dX) - 1]) < 1e-4
