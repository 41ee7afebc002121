"""The franka interface against franky-sim: pylibfranka talking libfranka's protocol over loopback to a MuJoCo
FR3 in a process of its own (the code path of a real arm; nothing here has touched one). Each run is
``hic run config/fr3.yaml`` as a user starts it, on a ROS domain and a loopback address of its own."""

from __future__ import annotations

import os
import pathlib
import re
import signal
import subprocess
import time

import numpy as np
import pytest

from hic_common.testing import PYTHON, domain_env, share, wait_for

pytestmark = pytest.mark.solo  # the FR3 against franky-sim: a 1 kHz robot clock that misses periods under load

ROOT = pathlib.Path(__file__).resolve().parents[3]
CONFIG = ROOT / "config" / "fr3.yaml"
HIC = [PYTHON, "-m", "hic_tools.cli"]
K = np.array([1000.0, 1000.0, 1000.0])  # config/fr3.yaml's translational ee_stiffness [N/m]
F = np.array([20.0, 0.0, -25.0])  # its step at the hand [N], from t = 1 s
STEP_AT = 1.0  # [s]
NO_FRICTION = ("-p", "hic_robot.sim_joint_friction:=false",  # the law apart from the joints' friction: none in the
               "-p", "hic_robot.friction_compensation:=false")  # simulator, none given back


def hic(*args: str, env: dict | None = None, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run([*HIC, *args], capture_output=True, text=True, timeout=timeout, env=env)


def statuses(bag: pathlib.Path) -> tuple[np.ndarray, np.ndarray, list]:
    """(t [s], ee_error [m, rad] per cycle, the messages) of a run's bag."""
    from hic_common.bag import read_messages

    msgs = [m for _t, _ty, _lt, m in read_messages(bag, ["/hic_robot/status"])]
    t = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in msgs])
    return t, np.array([m.ee_error for m in msgs]), msgs


def mcap_bytes(bag: pathlib.Path) -> int:
    """What the bag's MCAP files hold so far [bytes] (0 before the first; the writer's temporary files ignored)."""
    total = 0
    for p in bag.glob("*.mcap"):
        try:
            total += p.stat().st_size
        except FileNotFoundError:
            pass
    return total


def joint_positions(bag: pathlib.Path) -> np.ndarray:
    from hic_common.bag import read_messages

    return np.array([m.position for _t, _ty, _lt, m in read_messages(bag, ["/joint_states"])])


def gains(Me: float, Ke: float) -> tuple[str, ...]:
    """The hand's translational impedance Me [kg], Ke [N/m], critically damped (the rotation's as configured)."""
    Be = 2.0 * float(np.sqrt(Me * Ke))
    return ("-p", f"hic_robot.ee_inertia:=[{Me}, {Me}, {Me}, 0.2, 0.2, 0.2]",
            "-p", f"hic_robot.ee_damping:=[{Be}, {Be}, {Be}, 16.0, 16.0, 16.0]",
            "-p", f"hic_robot.ee_stiffness:=[{Ke}, {Ke}, {Ke}, 300.0, 300.0, 300.0]")


GAIN_SETS = {"config": (2.0, 1000.0), "soft_heavy": (4.0, 300.0), "stiff_heavy": (4.0, 1500.0)}  # (Me, Ke)
# config/fr3.yaml's step, 5 s each: without the simulated joint friction in hic and in impedance mode with the
# paper's compensation (task); with it at three gain sets, compensated (the config's friction_compensation);
# with it and without its compensation
STEP_RUNS = {
    "hic": ("-p", "hic_robot.mode:=hic", "-p", "hic_robot.compensation:=task", *NO_FRICTION),
    "impedance": ("-p", "hic_robot.mode:=impedance", "-p", "hic_robot.compensation:=task", *NO_FRICTION),
    **{f"friction_{name}": gains(*g) for name, g in GAIN_SETS.items()},
    "friction_uncompensated": ("-p", "hic_robot.friction_compensation:=false"),
}
AT_ONCE = 2  # FR3 runs side by side: each simulator and its loop take about one core (0 periods missed measured)


@pytest.fixture(scope="module")
def step_runs(tmp_path_factory) -> dict[str, pathlib.Path]:
    """Every run of STEP_RUNS (each ``hic run config/fr3.yaml`` on a domain and a loopback address of its own),
    AT_ONCE at a time."""
    out, names = {}, list(STEP_RUNS)
    for i in range(0, len(names), AT_ONCE):
        started = []
        for name in names[i:i + AT_ONCE]:
            d = tmp_path_factory.mktemp(name)
            env = domain_env()
            taken = {e["ROS_DOMAIN_ID"] for _n, _d, _p, e in started}
            while env["ROS_DOMAIN_ID"] in taken:  # the other run has not joined its domain yet
                env = domain_env()
            p = subprocess.Popen([*HIC, "run", str(CONFIG), "--quiet", "--bag", str(d / "bag"), "--logdir",
                                  str(d / "logs"), *STEP_RUNS[name]], stdout=subprocess.PIPE,
                                 stderr=subprocess.STDOUT, text=True, env=env)
            started.append((name, d, p, env))
        for name, d, p, _env in started:
            text = p.communicate(timeout=180)[0]
            assert p.returncode == 0 and "result                ok" in text, f"{name}: {text}"
            out[name] = d
    return out


def step_of(d: pathlib.Path, Me: float, Ke: float):
    """The run's step against the target impedance's analytic response (hic_tools.analysis.step_response), and
    the hand's largest turn after 1.3 s [rad] (a force at the TCP has no moment there)."""
    from hic_tools.analysis.step_response import hand_step

    t, err, _ = statuses(d / "bag")
    Be = 2.0 * np.sqrt(Me * Ke)
    return hand_step(t, err, STEP_AT, [Me] * 3, [Be] * 3, [Ke] * 3, F)


def test_the_fr3_connects_and_holds_its_hand_within_2_mm_and_10_mrad(tmp_path):
    """5 s, no push, the simulated joint friction on: what is left is the gap between the robot's own gravity
    model (franky-sim's) and the URDF's the controller compensates with."""
    bag = tmp_path / "bag"
    r = hic("run", str(CONFIG), "--quiet", "--bag", str(bag), "--logdir", str(tmp_path / "logs"),
            "-p", "hic_disturbance.profile:=none")
    assert r.returncode == 0, r.stdout + r.stderr
    log = (tmp_path / "logs" / "hic_robot.log").read_text()
    assert "franka: connected to 127.0.0." in log and "torque control at 1 kHz" in log, log
    t, err, _ = statuses(bag)
    assert t[-1] > 4.99  # the robot's clock: 5 s of its periods
    pos, rot = np.abs(err[:, :3]).max(), np.abs(err[:, 3:]).max()
    assert pos < 2e-3 and rot < 10e-3, f"hold residual {pos * 1e3:.2f} mm, {rot * 1e3:.2f} mrad"
    assert pos > 0.0  # a real robot's state moved it: nothing was faked
    # the summary says what the robot's clock counted, as the node's own log line does
    periods, missed = map(int, re.search(r"(\d+) periods of 1 ms on its clock, (\d+) without", log).groups())
    said = re.search(r"robot periods +(\d+) of 1 ms on the robot's clock, (\d+) without a command in time", r.stdout)
    assert said and (int(said.group(1)), int(said.group(2))) == (periods, missed), r.stdout
    assert periods >= 5000  # 5 s of the robot's 1 ms periods


def test_a_step_at_the_hand_moves_it_by_f_over_k_within_5_percent_per_axis(step_runs):
    t, err, _ = statuses(step_runs["hic"] / "bag")
    before = err[np.searchsorted(t, STEP_AT) - 1, :3]
    # the push reached the simulated arm in time (the ROS side kept up with the loop: /clock to the disturbance,
    # its wrench to the simulator): at F/Me = 10 m/s² the hand is 1 mm off within ~15 ms of the step
    started = t[np.argmax(np.abs(err[:, :3] - before).max(axis=1) > 1e-3)]
    assert STEP_AT < started < STEP_AT + 0.1, f"the hand moved 1 mm at {started:.3f} s, the step came at {STEP_AT} s"
    moved = err[-1, :3] - before  # the displacement the step made, at the end of the run (4 s after it)
    expected = F / K
    tol = 0.05 * np.abs(expected).max()
    assert np.all(np.abs(moved - expected) <= np.maximum(0.05 * np.abs(expected), tol * (expected == 0))), (
        f"moved {moved * 1e3} mm, F/K {expected * 1e3} mm")


@pytest.mark.parametrize("name", ["hic", *(f"friction_{g}" for g in GAIN_SETS)])
def test_the_hand_follows_the_target_impedances_step_response_within_5_percent(step_runs, name):
    """Not only the end: from 0.3 s after the step to the end, the hand's displacement stays within 5 % of |F/K| of
    Me ẍ + Be ẋ + Ke x = F, at the config's gains and two more, the simulated joints' friction on and compensated
    (and off: the law alone); it hardly creeps (under 0.2 mm/s over the last 3 s of 5; uncompensated, the soft
    gains crept twice that over a 10 s run's last 3: ``scripts/bench robot`` measures 10 s) nor turns (< 1 mrad)."""
    Me, Ke = GAIN_SETS[name.removeprefix("friction_")] if name != "hic" else GAIN_SETS["config"]
    dev, turn = step_of(step_runs[name], Me, Ke)
    assert dev.error < 0.05, f"{name}: {dev.error * 100:.1f} % of |F/K| off the target's response (axis {dev.axis})"
    assert dev.drift < 2e-4, f"{name}: still moving {dev.drift * 1e3:.3f} mm/s"
    assert turn < 1e-3, f"{name}: the hand turned {turn * 1e3:.2f} mrad"
    np.testing.assert_allclose(dev.final, F / Ke, rtol=0, atol=0.02 * np.abs(F / Ke).max())


def test_without_its_compensation_the_joints_friction_holds_the_hand_off_its_response(step_runs):
    """The same step, friction not compensated: dry friction holds the hand off the target's response (the band
    where the impedance's force is below the friction's) by several times more than with the compensation."""
    Me, Ke = GAIN_SETS["config"]
    off, turn_off = step_of(step_runs["friction_uncompensated"], Me, Ke)
    on, turn_on = step_of(step_runs["friction_config"], Me, Ke)
    assert off.error > 3.0 * on.error and off.error > 0.02, (off.error, on.error)
    assert turn_off > 3.0 * turn_on, (turn_off, turn_on)  # the stuck joints turn the hand under a pure force


def null_space_motion(q: np.ndarray) -> float:
    """The largest |N (θ(t) − θ(0))| [rad]: the joint motion the end-effector's task does not need (N = I − J⁺J
    at the start posture, the FR3's one redundant direction, the elbow's swivel)."""
    import yaml

    from hic_common.model import load_urdf
    from hic_common.robot_source import resolve_uri

    v = yaml.safe_load(CONFIG.read_text())["hic_robot"]["ros__parameters"]
    robot = load_urdf(resolve_uri(v["robot_description_file"]), joints=tuple(v["joints"]), ee_frame=v["ee_frame"],
                      task="pose")
    J = robot.compute(q[0], np.zeros(7)).J
    N = np.eye(7) - np.linalg.pinv(J) @ J
    return float(np.abs((q - q[0]) @ N.T).max())


def test_in_hic_mode_the_joints_move_less_than_in_impedance_mode(step_runs):
    """The paper's claim on the FR3, with the paper's compensation (τ_comp = Jᵀ J̄ᵀ h: the null-space part of h
    left to the sub-task): HIC's joint impedance holds the posture; the conventional law leaves the null space
    free, and the arm's swivel drifts. The hand moves the same in both."""
    motion = {mode: null_space_motion(joint_positions(d / "bag")) for mode, d in step_runs.items()}
    assert 3.0 * motion["hic"] < motion["impedance"], motion
    ends = {mode: statuses(d / "bag")[1][-1, :3] for mode, d in step_runs.items()}
    np.testing.assert_allclose(ends["hic"], ends["impedance"], rtol=0, atol=1e-3)  # the same push, as far


def test_the_recorded_bag_checks_to_zero_and_plots(step_runs, tmp_path):
    bag = step_runs["hic"] / "bag"
    chk = hic("check", str(bag))
    assert chk.returncode == 0, chk.stdout + chk.stderr
    assert float(re.search(r"tau recorded\| = (\S+) N·m", chk.stdout).group(1)) < 1e-9, chk.stdout
    n = int(re.search(r"checked (\d+) cycles", chk.stdout).group(1))
    assert n == len(joint_positions(bag)) > 4900  # every recorded cycle recomputed
    plot = hic("plot", str(bag), "--out", str(tmp_path / "fr3.png"))
    assert plot.returncode == 0, plot.stdout + plot.stderr
    assert (tmp_path / "fr3.png").stat().st_size > 10_000


def test_hic_param_set_mid_run_is_taken_ramped_and_changes_the_compliance(tmp_path, spawn):
    """ee_stiffness 1000 -> 500 N/m (translation) set while the arm holds, before a step at 4 s: the hand then
    moves F/500, twice as far."""
    bag, logs = tmp_path / "bag", tmp_path / "logs"
    run = spawn([*HIC, "run", str(CONFIG), "--quiet", "--bag", str(bag), "--logdir", str(logs), *NO_FRICTION,
                 "-p", "hic_robot.duration:=8.0", "-p", "hic_disturbance.start_time:=4.0",
                 "-p", "hic_robot.gain_ramp_time:=0.5"])
    log = logs / "hic_robot.log"
    wait_for(lambda: (log.exists() and "torque control at 1 kHz" in log.read_text()) or run.poll() is not None,
             timeout=90, what="the loop's node connected to the simulated robot")
    r = hic("param", "set", "hic_robot", "ee_stiffness", "[500, 500, 500, 300, 300, 300]", timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    assert run.wait(timeout=120) == 0, run.stdout.read()
    t, err, msgs = statuses(bag)
    changed = next(i for i, m in enumerate(msgs) if m.parameter_revision == 1)
    assert t[changed] < 4.0, f"the change came at {t[changed]:.2f} s, after the step"  # the test's premise
    assert any(m.gain_ramp_active for m in msgs[changed:])
    moved = err[-1, :3] - err[np.searchsorted(t, 4.0) - 1, :3]
    np.testing.assert_allclose(moved, F / 500.0, rtol=0, atol=0.05 * 0.05)


def test_nothing_at_robot_ip_is_one_line_naming_the_address_and_exit_2(tmp_path):
    from hic_robot.franka import free_loopback

    address = free_loopback()  # nothing answers there
    begin = time.monotonic()
    node = share("hic_robot").parents[1] / "lib" / "hic_robot" / "hic_robot"  # what ros2 run starts
    r = subprocess.run([str(node), "--ros-args", "--params-file", str(CONFIG), "-p", f"robot_ip:={address}"],
                       capture_output=True, text=True, timeout=60)
    took = time.monotonic() - begin
    assert r.returncode == 2, r.stdout + r.stderr
    lines = [ln for ln in (r.stdout + r.stderr).splitlines() if ln.startswith("hic_robot:")]
    assert len(lines) == 1 and f"no robot at {address}" in lines[0] and "libfranka" in lines[0], r.stdout
    print(f"refused in {took:.2f} s (node start included): {lines[0]}")


def test_a_load_on_a_franka_is_refused_before_connecting_naming_set_load_and_exit_2():
    """load_* would put the load in the law's model while libfranka's set_load (not wired in yet) leaves the
    robot's own gravity without it: refused, before any connection (nothing answers at the address: a refusal
    after connecting would say that instead)."""
    from hic_robot.franka import free_loopback

    node = share("hic_robot").parents[1] / "lib" / "hic_robot" / "hic_robot"
    r = subprocess.run([str(node), "--ros-args", "--params-file", str(CONFIG), "-p", f"robot_ip:={free_loopback()}",
                        "-p", "load_mass:=1.0"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = [ln for ln in (r.stdout + r.stderr).splitlines() if ln.startswith("hic_robot:")]
    assert len(lines) == 1 and "load_mass" in lines[0] and "set_load" in lines[0], r.stdout + r.stderr


def test_the_simulated_robot_killed_mid_run_is_said_exits_non_zero_and_the_bag_reads(tmp_path, spawn):
    bag, logs = tmp_path / "bag", tmp_path / "logs"
    run = spawn([*HIC, "run", str(CONFIG), "--quiet", "--bag", str(bag), "--logdir", str(logs),
                 "-p", "hic_robot.duration:=30.0"])
    log = logs / "hic_robot.log"
    wait_for(lambda: (log.exists() and "torque control at 1 kHz" in log.read_text()) or run.poll() is not None,
             timeout=90, what="the loop's node connected to the simulated robot")
    pid = int(re.search(r"pid (\d+)", log.read_text()).group(1))
    wait_for(lambda: mcap_bytes(bag) > 200_000, timeout=60, what="the bag filling")
    os.kill(pid, signal.SIGKILL)
    assert run.wait(timeout=60) != 0
    text = log.read_text()
    assert "libfranka: UDP receive: Timeout" in text, text  # the robot's own words
    assert "loop ended (libfranka" in text
    q = joint_positions(bag)
    assert len(q) > 200  # what came before the loss, readable
    chk = hic("check", str(bag))
    assert chk.returncode == 0, chk.stdout + chk.stderr


def test_libfranka_leaves_the_executor_and_the_loop_thread_scheduled_as_they_were(tmp_path):
    """pylibfranka's Robot() and start_torque_control() raise the calling thread to SCHED_FIFO 99 (as root): the
    node's executor would then outrank the loop it serves. FrankaInterface keeps each caller's own scheduling."""
    import threading

    from hic_robot.franka import FrankaInterface, SimulatedRobot, free_loopback
    from hic_sim.parameters import FR3_HOME

    def scheduling() -> tuple[int, int]:
        return os.sched_getscheduler(0), os.sched_getparam(0).sched_priority

    address = free_loopback()
    sim = SimulatedRobot(address, FR3_HOME, (0.0, 0.0, 0.1034), "/", tmp_path / "sim.log")
    try:
        sim.wait_ready()
        robot = FrankaInterface(address)
        before = scheduling()
        robot.connect()
        assert scheduling() == before, "connect() changed the executor thread's scheduling"
        seen: dict[str, object] = {}

        def loop_thread() -> None:
            seen["before"] = scheduling()
            try:
                state = robot.start()
                seen["after"] = scheduling()
                robot.write(np.zeros(7))
                seen["t"] = robot.read().t - state.t
            finally:
                robot.stop()

        t = threading.Thread(target=loop_thread)
        t.start()
        t.join(30)
        assert seen.get("after") == seen["before"], f"start() changed the loop thread's scheduling: {seen}"
        assert seen["t"] == pytest.approx(0.001, abs=1e-6)  # one period of the robot's clock: the loop ran
    finally:
        sim.stop()
