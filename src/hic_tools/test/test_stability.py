"""``hic stability`` and ``hic sweep``: the linearisation, the verdicts, the guard's effect, Ray sweeps."""

from __future__ import annotations

import contextlib
import csv
import json
import os
import pathlib
import shutil
import signal
import subprocess
import tempfile
from collections.abc import Iterator

import numpy as np
import pytest

from hic_common.testing import PYTHON, share, wait_for
from hic_tools.analysis import stability as S
from hic_tools.analysis.scenario import Scenario

CONFIG = share("hic_tools") / "config" / "paper_4link.yaml"
HIC = [PYTHON, "-m", "hic_tools.cli"]
OFF = "hic_controller.stability_guard:=false"
# docs/equations.md: the paper's gains run away from these (the paper's own posture is stable)
POSTURES = {
    "A": [np.pi / 6, np.pi / 3, -np.pi / 6, np.pi / 3],
    "B": [np.pi / 4] * 4,
    "C": [np.pi / 2, -np.pi / 2, np.pi / 2, -np.pi / 2],
}


def at(q, *params: str) -> Scenario:
    return Scenario.from_config(CONFIG, [f"hic_sim.initial_positions:={json.dumps([float(x) for x in q])}", *params])


@pytest.mark.parametrize("params", [[], ["hic_controller.mode:=impedance"], ["hic_sim.integrator:=euler",
                                                                               "hic_sim.substeps:=3"]])
def test_one_step_map_equals_finite_differences_of_the_offline_step(params):
    """Φ from Pinocchio's ABA derivatives through the integrator's stages and the law's torque Jacobian,
    against central differences of the whole offline step (law + hic_sim.dynamics.step), at seeded random
    states, with and without the force acting."""
    rng = np.random.default_rng(3)
    scn = Scenario.from_config(CONFIG, params)
    for t in (0.0, 0.5):  # before and after the 15 N step
        q = scn.q0 + 0.3 * rng.normal(size=4)
        v = 0.5 * rng.normal(size=4)
        Phi, fd = S.one_step_map(scn, q, v, t), S.fd_one_step_map(scn, q, v, t)
        assert np.abs(Phi - np.eye(8)).max() > 1e-4  # it is a map, not the identity
        np.testing.assert_allclose(Phi, fd, rtol=0, atol=1e-8)


def test_one_step_map_of_panda_with_gravity_equals_finite_differences():
    scn = Scenario.from_config(share("hic_tools") / "config" / "panda.yaml")
    rng = np.random.default_rng(4)
    q = scn.q0 + 0.2 * rng.normal(size=7)
    v = 0.3 * rng.normal(size=7)
    np.testing.assert_allclose(S.one_step_map(scn, q, v, 0.5), S.fd_one_step_map(scn, q, v, 0.5), rtol=0, atol=1e-8)


ELBOW = share("hic_tools") / "config" / "paper_elbow.yaml"


def test_a_push_at_the_elbow_is_in_the_scenario_the_linearisation_and_the_verdict():
    """config/paper_elbow.yaml pushes at link2_tip only (elbow/hic_disturbance on the simulator's wrench_topics):
    the scenario applies it there, the run is the offline loop's with it (the elbow ends at F/Kp = 25 mm, the
    hand holds), and the one-step map holds it and what the points' sensors read of it (both sources)."""
    scn = Scenario.from_config(ELBOW)
    assert [f for f, _d in scn.frame_disturbances] == ["link2_tip"]
    assert not scn.wrench(0.5).any()  # nothing at the hand
    np.testing.assert_allclose(scn.frame_wrenches(0.5)[0][1][:3], [10.0, -10.0, 0.0])
    n = S.nonlinear(scn, duration=0.8)
    assert n.stable and n.max_tracking_error <= 1e-4
    np.testing.assert_allclose(n.result.extra["point_dX"][-1], [0.025, -0.025], atol=1e-4)
    assert n.point_errors["elbow"] <= 1.5e-4 and n.point_ranks["elbow"] == 2  # sampling only; the plane is its
    from hic_tools.analysis.stability_cmd import summary

    text = summary(S.analyse(scn, duration=0.3, scales=False), scn)
    assert "a push at link2_tip (step, [10, -10, 0] N)" in text and "impedance point elbow" in text, text
    # the points' gains have their largest stable scale too (the configured ones are stable: at least 1)
    assert S.largest_stable_scale(scn, "point_stiffness", duration=0.3, steps=1) >= 1.0
    rng = np.random.default_rng(5)
    for source in ("wrench", "joint_torques"):
        s = Scenario.from_config(ELBOW, [f"hic_controller.point_force_source:={source}"])
        q, v = s.q0 + 0.2 * rng.normal(size=4), 0.3 * rng.normal(size=4)
        Phi, fd = S.one_step_map(s, q, v, 0.5), S.fd_one_step_map(s, q, v, 0.5)
        assert np.abs(Phi - S.one_step_map(s, q, v, 0.0)).max() > 1e-6  # the push is in it
        np.testing.assert_allclose(Phi, fd, rtol=0, atol=1e-8)


def test_a_disturbance_the_simulator_would_reject_is_refused_by_name(tmp_path):
    import yaml

    from hic_common.errors import ConfigError

    cfg = yaml.safe_load(ELBOW.read_text())
    cfg["elbow/hic_disturbance"]["ros__parameters"].pop("apply_frame")
    bad = tmp_path / "no_frame.yaml"
    bad.write_text(yaml.safe_dump(cfg))
    with pytest.raises(ConfigError, match="apply_frame.*without an apply_frame"):
        Scenario.from_config(bad)
    cfg["elbow/hic_disturbance"]["ros__parameters"]["apply_frame"] = "link9_tip"
    bad.write_text(yaml.safe_dump(cfg))
    with pytest.raises(ConfigError, match="no frame 'link9_tip'"):
        Scenario.from_config(bad)


@pytest.mark.parametrize("params,grows", [([], False),
                                          (["hic_sim.dt:=0.005", "hic_controller.joint_damping:=[200, 20, 200, 20]"],
                                           True)])
def test_spectral_radius_predicts_how_a_small_kick_grows_or_decays(params, grows):
    """At rest with no force, a 1e-7 kick along the dominant mode: the offline (nonlinear) run's
    deviation changes per step by the spectral radius: the paper (rho 0.9907, decays) and a sampled loop made
    unstable by stiff joint damping at dt 5 ms (rho 1.64: the zero-order hold, not the law, is unstable)."""
    scn = Scenario.from_config(CONFIG, [*params, "hic_disturbance.profile:=none", OFF])
    lo = S.local(scn)
    assert (lo.spectral_radius > 1.0) is grows and lo.locally_stable is not grows
    Phi = S.one_step_map(scn)
    mu, vec = np.linalg.eig(Phi)
    k = int(np.argmax(np.abs(mu)))
    x0 = np.real(vec[:, k] * np.exp(-1j * np.angle(vec[np.argmax(np.abs(vec[:, k])), k])))
    if abs(mu[k].imag) > 1e-9:  # a complex pair: kick along its real part; the envelope grows at |mu| too
        x0 = np.real(vec[:, k])
    x0 *= 1e-7 / np.abs(x0).max()
    steps = 14 if grows else 400  # (growing: 1.64^14 ~ 1000, still linear from 1e-7)
    run = Scenario.from_config(CONFIG, [*params, "hic_disturbance.profile:=none", OFF,
                                        f"hic_sim.initial_positions:={json.dumps(list(scn.q0 + x0[:4]))}"])
    # the controller holds the kicked posture as its target: hold the unkicked one instead
    ctrl = run.controller()
    ctrl.start(scn.q0)
    r = run.run(steps * run.dt, ctrl=ctrl, kick=x0[4:])
    dev = np.linalg.norm(np.hstack([r.q - scn.q0, r.v]), axis=1)
    per_step = (dev[-1] / dev[len(dev) // 2]) ** (1.0 / (len(dev) - 1 - len(dev) // 2))
    assert per_step == pytest.approx(lo.spectral_radius, rel=2e-3), (per_step, lo.spectral_radius)


@pytest.mark.parametrize("name", sorted(POSTURES))
def test_the_three_runaway_postures_unstable_with_the_guard_off_stable_with_it(name):
    """Guard off: hic stability's nonlinear verdict is 'unstable' at the time the offline run leaves the
    target impedance's response (or runs away), although locally stable at rest (the force carries the arm
    into the region where the law's loop grows). Guard on: bounded, the end-effector within 1 mm of the
    analytic response, the guard acted."""
    off = S.nonlinear(at(POSTURES[name], OFF))
    assert not off.stable and off.runaway_time is not None and 0.1 < off.runaway_time < 0.5, off.runaway_reason
    assert S.local(at(POSTURES[name], OFF)).locally_stable
    on = S.nonlinear(at(POSTURES[name]))
    assert on.stable and on.max_tracking_error < 1e-3 and on.guard_acted_at is not None, on.runaway_reason
    assert on.guard_acted_at < off.runaway_time  # it acted before the runaway


def test_the_papers_posture_is_stable_and_the_guard_never_acts():
    v = S.nonlinear(at([np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4]))
    assert v.stable and v.guard_acted_at is None and v.max_tracking_error < 5e-4
    off = S.nonlinear(at([np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4], OFF))
    np.testing.assert_array_equal(v.result.q, off.result.q)  # the guard watching changes nothing


def test_stability_json_and_summary_from_the_command():
    """The real command: --json's last line has the promised keys; posture A with the guard off is
    unstable at the offline run's time; the human summary names both verdicts and the W that is stable."""
    q = json.dumps(POSTURES["A"])
    r = subprocess.run([*HIC, "stability", str(CONFIG), "-p", f"hic_sim.initial_positions:={q}", "-p", OFF, "--json",
                        "--quick"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    j = json.loads(r.stdout.strip().splitlines()[-1])
    for key in ("stable", "locally_stable", "spectral_radius", "runaway_time", "runaway_reason", "max_law_condition"):
        assert key in j, key
    assert j["stable"] is False and j["locally_stable"] is True and j["spectral_radius"] < 1.0
    assert j["runaway_time"] == pytest.approx(S.nonlinear(at(POSTURES["A"], OFF)).runaway_time)
    assert j["max_law_condition"] > 10.0  # the exact loop's system degrades on the way to the runaway
    r = subprocess.run([*HIC, "stability", str(CONFIG), "-p", f"hic_sim.initial_positions:={q}", "-p", OFF],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "UNSTABLE at" in r.stdout and "the two verdicts differ" in r.stdout
    assert "identity: stable" in r.stdout and "given: UNSTABLE" in r.stdout
    bad = subprocess.run([*HIC, "stability", str(CONFIG), "-p", "hic_controller.ee_stifness:=[1, 1]"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "did you mean 'ee_stiffness'" in bad.stderr


def test_a_one_process_config_is_analysed_on_its_own_arm_its_posture_and_its_push():
    """config/fr3.yaml has no hic_controller: its hic_robot section is the controller, its plant the FR3 with the
    armature of joint_dynamics_file; the push is its hic_disturbance's step. Offline the hand moves F/K."""
    scn = Scenario.from_config(share("hic_tools") / "config" / "fr3.yaml")
    robot = scn.robot()
    assert (robot.name, robot.nv, scn.controller_key) == ("fr3", 7, "hic_robot")
    np.testing.assert_allclose(scn.q0, [0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785])
    np.testing.assert_allclose(scn.disturbance(2.0), [20.0, 0.0, -25.0, 0.0, 0.0, 0.0])
    assert robot.armature[0] > 0.1  # the plant franky-sim simulates, not the URDF's bare links
    assert scn.controller_values["gravity_by_robot"] is False  # the robot's g(θ) is the model's: offline, the law's
    # the offline plant has no joint friction: compensating one would drive it, and the summary says it is off
    assert scn.controller_values["friction_compensation"] is False and "friction_compensation off" in scn.notes[0]
    v = S.nonlinear(scn)
    assert v.stable, v.runaway_reason
    r = v.result
    before = r.dX[np.searchsorted(r.t, 1.0) - 1, :3]
    np.testing.assert_allclose(r.dX[-1, :3] - before, [0.020, 0.0, -0.025], atol=0.02 * 0.025)


def test_a_config_without_a_controller_is_refused_naming_why(tmp_path):
    cfg = tmp_path / "push_only.yaml"
    cfg.write_text("hic_disturbance:\n  ros__parameters:\n    profile: step\n")
    with pytest.raises(Exception, match="configures no controller"):
        Scenario.from_config(cfg)
    r = subprocess.run([*HIC, "stability", str(cfg)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "configures no controller" in r.stderr, r.stderr


def test_largest_stable_scale_brackets_the_boundary():
    """At posture A the given W is unstable and I (W^0) stable: the largest stable power s of W^s found by
    bisection is stable itself and s + its resolution is not."""
    scn = at(POSTURES["A"])
    s = S.largest_stable_scale(scn, "nullspace_weights", steps=5)
    assert 0.0 < s < 1.0
    W = scn.controller().law.gains.W

    def stable(c):
        return S.nonlinear(at(POSTURES["A"], OFF).with_params(nullspace_weights=list(np.diag(S.matrix_power(W, c)))),
                           every=10**9).stable

    assert stable(s) and not stable(s + 1.0 / 32)


@contextlib.contextmanager
def ray_dir() -> Iterator[str]:
    """A folder for Ray's session: short (its AF_UNIX socket paths must stay under 108 bytes), removed after."""
    d = tempfile.mkdtemp(prefix="hicray", dir="/tmp")
    try:
        yield d
    finally:
        shutil.rmtree(d, ignore_errors=True)


@pytest.fixture
def ray_tmp():
    """Ray's session folder, this test's own."""
    with ray_dir() as d:
        yield d


def _sweep(ray_tmp, out, workers, *extra):
    return subprocess.run([*HIC, "sweep", str(CONFIG), "--grid", "hic_sim.initial_positions[1]=-1.5:1.5:3", "--grid",
                           "hic_sim.initial_positions[3]=-1.5:1.5:3", "-p", OFF, "--out", str(out), "--workers",
                           str(workers), "--duration", "0.6", *extra], capture_output=True, text=True, timeout=600,
                          env=dict(os.environ, RAY_TMPDIR=ray_tmp))


def _table(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def two_workers(tmp_path_factory) -> pathlib.Path:
    """The 3 x 3 sweep on two Ray workers, once: its table is the one to compare against (written anew by the
    sweep itself, whatever ran before)."""
    two = tmp_path_factory.mktemp("sweep") / "two.csv"
    with ray_dir() as d:
        r2 = _sweep(d, two, 2)
    assert r2.returncode == 0, r2.stderr
    return two


def test_sweep_on_ray_same_table_with_one_and_two_workers_and_a_map(tmp_path, ray_tmp, two_workers):
    one = tmp_path / "one.csv"
    r1 = _sweep(ray_tmp, one, 1)
    assert r1.returncode == 0, r1.stderr
    t1, t2 = _table(one), _table(two_workers)
    assert len(t1) == 9 and t1 == t2
    assert {row["stable"] for row in t1} == {"True", "False"}  # the map has both
    assert (tmp_path / "one.png").stat().st_size > 10_000
    assert "9 points" in r1.stdout


def test_a_killed_sweep_resumes_where_it_stopped(tmp_path, ray_tmp, two_workers):
    out = tmp_path / "killed.csv"
    p = subprocess.Popen([*HIC, "sweep", str(CONFIG), "--grid", "hic_sim.initial_positions[1]=-1.5:1.5:3", "--grid",
                          "hic_sim.initial_positions[3]=-1.5:1.5:3", "-p", OFF, "--out", str(out), "--workers", "1",
                          "--duration", "0.6"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=dict(os.environ, RAY_TMPDIR=ray_tmp), start_new_session=True)
    try:
        wait_for(lambda: out.exists() and len(_table(out)) >= 2, timeout=300, what="two points written")
    finally:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
    n_before = len(_table(out))
    assert 2 <= n_before < 9
    r = _sweep(ray_tmp, out, 2)
    assert r.returncode == 0, r.stderr
    assert f"{n_before} already in" in r.stderr and "resuming" in r.stderr
    assert _table(out) == _table(two_workers)  # the whole sweep's, run without a stop


def test_the_nonlinear_verdict_says_when_the_passivity_tank_acted():
    """Beside the guard's: posture C with the guard off, the tank on: it scaled from shortly after the 15 N step
    (0.1 s) and down to nearly 0; the paper's posture: it never acted; passivity none: never either."""
    c = S.nonlinear(at(POSTURES["C"], OFF, "hic_controller.passivity:=tank"))
    assert c.tank_acted_at is not None and 0.1 < c.tank_acted_at < 0.5 and c.tank_min_scale < 0.05
    paper = S.nonlinear(at([np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4], "hic_controller.passivity:=tank"))
    assert paper.tank_acted_at is None and paper.tank_min_scale == 1.0 and paper.stable
    none = S.nonlinear(at(POSTURES["C"], OFF))
    assert none.tank_acted_at is None
