"""hic benchmarks. Speed is reported as ratios measured in the same run (absolute times are noisy)."""

from __future__ import annotations

import argparse
import pathlib
import statistics
import sys
import time

import numpy as np


def _median_us(fn, n: int) -> float:
    """Median time of ``fn(i)`` over i = 0 … n−1 [µs] (after a warm-up pass over the first 50)."""
    for i in range(50):
        fn(i)
    samples = []
    for i in range(n):
        t0 = time.perf_counter()
        fn(i)
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples) * 1e6


def _paired_us(fn_a, fn_b, n: int) -> tuple[float, float, float]:
    """Medians of ``fn_a(i)`` and ``fn_b(i)`` [µs] timed back to back on each i = 0 … n−1 (after a warm-up over
    the first 50), and the median of their per-i difference b − a: what b costs beyond a, the machine's noise of
    that moment common to both."""
    for i in range(50):
        fn_a(i)
        fn_b(i)
    a, b = [], []
    for i in range(n):
        t0 = time.perf_counter()
        fn_a(i)
        t1 = time.perf_counter()
        fn_b(i)
        a.append(t1 - t0)
        b.append(time.perf_counter() - t1)
    a, b = np.array(a) * 1e6, np.array(b) * 1e6
    return float(np.median(a)), float(np.median(b)), float(np.median(b - a))


def _trajectory(robot, n: int, dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """n consecutive 1 kHz states (θ, θ̇) of a smooth motion about the default posture: each
    joint swings ±0.3 rad at its own frequency (0.5–1.2 Hz), as a loop at 1 kHz sees them."""
    t = np.arange(n)[:, None] * dt
    freq = np.linspace(0.5, 1.2, robot.nv)[None, :] * 2 * np.pi
    phase = np.linspace(0.0, 2.0, robot.nv)[None, :]
    q = robot.default_q[None, :] + 0.3 * np.sin(freq * t + phase)
    v = 0.3 * freq * np.cos(freq * t + phase)
    return q, v


def _with_every_protection(robot, Q, V, f, acting: bool = True, **extra):
    """One HicController cycle + command per state with every protection on: the rate limit, joint limits,
    F/T payload, filter and dead band, error clipping; ``acting``: also a moving target and joint target, a
    gain ramp, a wrench feed-forward (else they are on but idle, a loop's steady state)."""
    from hic_common.model import load_robot
    from hic_controller.cycle import ControlCycle
    from hic_controller.parameters import SCHEMA, build_controller, build_law, build_safety, default_gains, sizes_of

    own = load_robot(robot.name)
    margin = 0.1
    values = dict(max_effort_rate=[1000.0], gain_ramp_time=60.0, joint_limit_margin=margin,
                  position_limits_lower=list(Q.min(axis=0) - 0.5 * margin), position_limits_upper=list(Q.max(axis=0)
                                                                                                     + 5.0),
                  ft_filter_cutoff=30.0, ft_dead_band=[0.5, 0.05], payload_mass=1.0, payload_com=[0.0, 0.0, 0.05],
                  max_task_error_step=[0.05], **extra)
    ctrl = build_controller(own, values)
    ctrl.start(Q[0])
    stiffer = SCHEMA.validate({**values, "ee_stiffness": [800.0] * own.dim}, sizes_of(own),
                              default_gains(own.name, own.dim, own.nv))
    if acting:
        ctrl.reconfigure(build_law(own, stiffer), build_safety(own, stiffer))  # a 60 s ramp: active throughout
        p, R = own.frame_pose(Q[0])
        ctrl.set_target_pose(p + [0.3, 0.0, 0.0], R.T)
        ctrl.set_joint_targets(Q[0] + 0.5)
        ctrl.set_wrench_feedforward(np.array([2.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
    w = np.concatenate([f[:3], np.zeros(3)]) if f.size < 6 else f

    rules = ControlCycle(ctrl)  # the node's cycle: the policy around the controller

    def cycle(i):
        rules.step(i * 1e-3, Q[i], V[i], w)
    return cycle


def bench_law(n: int = 3000) -> None:
    import pinocchio as pin

    from hic_common.model import load_robot
    from hic_controller.law import HicGains, HicLaw, HicOptions, Reference
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent / "src/hic_controller/test"))
    from naive import naive_torque  # the tests' naive reference law

    from hic_sim.disturbance import Disturbance
    from hic_sim.offline import run_closed_loop

    print(f"== law: one control cycle (median over {n} consecutive 1 kHz states) ==")
    print(f"{'robot':8} {'hic [us]':>9} {'pin floor [us]':>15} {'naive [us]':>11} {'hic/floor':>10} {'naive/hic':>10}")
    for name in ("planar4", "panda"):
        robot = load_robot(name)
        dim, nv = robot.dim, robot.nv
        if name == "planar4":
            gains = HicGains.paper()
        else:
            gains = HicGains.from_values(dim, nv, Me=[1.0] * dim, Be=[40.0] * dim, Ke=[400.0] * dim, Mj=[0.05] * nv,
                                         Bj=[5.0] * nv, Kj=[50.0] * nv, W=[1.0] * nv)
        opts = HicOptions(compensation="task" if name == "planar4" else "full")
        law = HicLaw(robot, gains, opts)
        rng = np.random.default_rng(0)
        Q, V = _trajectory(robot, n)  # every timing runs over the same n consecutive states
        f = rng.normal(size=dim)
        ref = Reference.hold(robot, robot.default_q)
        model, data, fid, zero = robot.model, robot.model.createData(), robot.frame_id, np.zeros(nv)

        def floor(i):
            q, v = Q[i], V[i]
            pin.computeAllTerms(model, data, q, v)
            pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            pin.forwardKinematics(model, data, q, v, zero)
            pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)

        other = load_robot(name)
        t_hic = _median_us(lambda i: law.compute(Q[i], V[i], f, ref), n)
        t_floor = _median_us(floor, n)
        t_naive = _median_us(lambda i: naive_torque(other, gains, opts, Q[i], V[i], f, ref), n)
        print(f"{name:8} {t_hic:9.1f} {t_floor:15.1f} {t_naive:11.1f} {t_hic / t_floor:10.2f} {t_naive / t_hic:10.2f}")
        if name == "panda":
            for acting, what in ((False, "on, idle (steady state)"), (True, "on and acting")):
                t_all = _median_us(_with_every_protection(robot, Q, V, f, acting), n)
                print(f"{name:8} {t_all:9.1f} {t_floor:15.1f} {'':>11} {t_all / t_floor:10.2f}   <- HicController, "
                      f"every protection {what} (target: <= 5x floor)")
                # the tank's cost: the same controller with and without it on each state, back to back (the
                # states are prescribed: the tank's command does not change them), the guard off (its probe's
                # noise would hide the tank's microseconds)
                without, with_tank, cost = _paired_us(
                    _with_every_protection(robot, Q, V, f, acting, stability_guard=False),
                    _with_every_protection(robot, Q, V, f, acting, stability_guard=False, passivity="tank"), n)
                print(f"{name:8} {with_tank:9.1f} {t_floor:15.1f} {'':>11} {with_tank / t_floor:10.2f}   <- the same, "
                      f"guard off, with passivity tank (without: {without:.1f} us): tank-cost {cost:+.1f} us per "
                      "cycle (target: <= 10 us)")
    d = Disturbance("step", force=(-15.0, 15.0, 0.0), start_time=0.1)
    q0 = np.array([np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4])
    run_closed_loop(HicLaw(load_robot("planar4"), HicGains.paper()), load_robot("planar4"), q0, 0.2, 1e-3, d)
    rates = []
    for _ in range(3):  # best of three: the machine is shared
        law = HicLaw(load_robot("planar4"), HicGains.paper())
        t0 = time.perf_counter()
        r = run_closed_loop(law, load_robot("planar4"), q0, 2.0, 1e-3, d)
        rates.append(len(r.t) / (time.perf_counter() - t0))
    plant = load_robot("planar4")
    model, data, fid = plant.model, plant.data, plant.frame_id
    V = np.full(4, 0.1)
    tau0 = np.zeros(4)

    def floor_step(i):  # what a step cannot do without: the law's Pinocchio terms, and ABA at the four stages
        plant.terms(q0, V)
        for _ in range(4):
            pin.aba(model, data, q0, V, tau0)
    t_floor = _median_us(floor_step, n)
    rate = max(rates)
    print(f"offline closed loop (planar4, HIC + RK4, the step force on): {rate:.0f} steps/s ({rate / 1000:.2f}x real "
          f"time at 1 kHz) = {1e6 / rate:.1f} us per step, {1e6 / rate / t_floor:.1f}x its floor (Pinocchio's terms + "
          f"ABA x4: {t_floor:.1f} us; target >= 20,000 steps/s)")


def bench_sweep() -> None:
    """A sweep's speed on Ray with 1 and 2 local workers: the same 48-point grid of the paper's arm (2 s of sim
    each), timed from Ray's start to the last result (the sweep's own report; Ray's start is not the sweep's)."""
    import os
    import re
    import shutil
    import subprocess
    import tempfile

    root = pathlib.Path(__file__).resolve().parent.parent
    print("== sweep: hic sweep on a local Ray, 48 points (paper arm, theta2 x theta4, 2 s each), 1 vs 2 workers ==")
    rate = {}
    for workers in (1, 2):
        tmp = tempfile.mkdtemp(prefix="hicray", dir="/tmp")
        try:
            r = subprocess.run([sys.executable, "-m", "hic_tools.cli", "sweep", str(root / "config/paper_4link.yaml"),
                                "--grid", "hic_sim.initial_positions[1]=-1.5:1.5:6", "--grid",
                                "hic_sim.initial_positions[3]=-1.5:1.5:8", "-p",
                                "hic_controller.stability_guard:=false", "--duration", "2.0", "--workers",
                                str(workers), "--out", f"{tmp}/t.csv", "--quiet"],
                               check=True, capture_output=True, text=True, env=dict(os.environ, RAY_TMPDIR=tmp))
            m = re.search(r"computed (\d+) points in ([0-9.]+) s", r.stderr)
            rate[workers] = int(m.group(1)) / float(m.group(2))
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    for w, x in rate.items():
        print(f"  {w} worker(s): {x:5.2f} points/s = {x * 2001:6.0f} sim steps/s (each point: the local analysis and "
              "the nonlinear run)")
    print(f"sweep-2-vs-1-workers: {rate[2] / rate[1]:.2f}x  (target >= 1.7x)")


def bench_contact(steps: int = 3000) -> None:
    """The MuJoCo engine against the Pinocchio engine, offline, same run: the Panda under config/panda_table_push.yaml's
    controller, its target 2 cm into the table (MuJoCo, contact on) and the same cycle with no table (Pinocchio,
    RK4); steps/s of the plant alone and of controller + plant. Then the table scene in realtime at 1 kHz over DDS:
    the simulator's own count of missed deadlines."""
    import re
    import subprocess
    import tempfile

    import yaml

    from hic_common.model import build_robot, describe_builtin
    from hic_controller.cycle import ControlCycle
    from hic_controller.parameters import build_controller
    from hic_sim.dynamics import SimState, step
    from hic_sim.mujoco_engine import MujocoPlant
    from hic_sim.scene import parse_scene

    print(f"== contact: the MuJoCo engine with a table vs the Pinocchio engine without ({steps} steps, same run) ==")
    root = pathlib.Path(__file__).resolve().parent.parent
    cfg = yaml.safe_load((root / "config" / "panda_table_push.yaml").read_text())
    params = {k: v for k, v in cfg["hic_controller"]["ros__parameters"].items() if k != "use_sim_time"}
    desc = describe_builtin("panda")
    q0 = np.array(cfg["hic_sim"]["ros__parameters"]["initial_positions"])
    scene = parse_scene(cfg["hic_sim"]["ros__parameters"]["scene_objects"], 1e-3)
    rates = {}
    for engine in ("pinocchio", "mujoco"):
        robot = build_robot(desc)
        plant_model = build_robot(desc)
        mj = MujocoPlant(desc, plant_model, "implicitfast", scene) if engine == "mujoco" else None
        ctrl = build_controller(robot, params)
        cycle = ControlCycle(ctrl)
        p0, R0 = robot.frame_pose(q0)
        state, tau = SimState(0.0, q0.copy(), np.zeros(7)), np.zeros(7)
        t_plant = 0.0
        t0 = time.perf_counter()
        contacts = 0
        for k in range(steps):
            if k == 10:
                ctrl.set_target_pose(p0 - [0.0, 0.0, 0.03], R0)  # 2 cm into the table (its top 1 cm below)
            w = mj.contact_wrench(state, tau, robot.frame_id) if mj else np.zeros(6)
            tau = cycle.step(k * 1e-3, state.q, state.v, w).tau
            a = time.perf_counter()
            state = mj.step(state, tau, None, 1e-3) if mj else step(plant_model, state, tau, None, 1e-3)
            t_plant += time.perf_counter() - a
            contacts += bool(mj is not None and mj.data.ncon)
        total = time.perf_counter() - t0
        rates[engine] = (steps / t_plant, steps / total)
        print(f"  {engine:9s}: the plant {steps / t_plant:8.0f} steps/s, controller + plant {steps / total:6.0f} "
              f"steps/s" + (f" ({contacts} of {steps} steps in contact)" if mj else ""))
    print(f"contact-plant-vs-pinocchio: {rates['mujoco'][0] / rates['pinocchio'][0]:.2f}x  (the MuJoCo plant with "
          "the table in contact against the Pinocchio RK4 plant without, steps/s)")
    for config, what in (("panda_table_push", "the MuJoCo engine, the hand on the table"),
                         ("panda", "its peer: the Pinocchio engine, no table")):
        with tempfile.TemporaryDirectory() as tmp:
            subprocess.run([sys.executable, "-m", "hic_tools.cli", "run", str(root / "config" / f"{config}.yaml"),
                            "--quiet", "--logdir", tmp, "--duration", "10", "-p", "hic_sim.clock_mode:=realtime"],
                           capture_output=True, text=True, check=False)
            log = (pathlib.Path(tmp) / "hic_sim.log").read_text()
        m = re.search(r"realtime: (\d+) of (\d+) steps missed their deadline \(([0-9.]+) %\)", log)
        if m is None:
            print(f"contact-realtime: no count in the simulator's log: {log[-500:]}")
            continue
        print(f"contact-realtime: {100.0 - float(m.group(3)):.2f} % on time  (config/{config}.yaml, {what}, 10 s at "
              f"1 kHz realtime over DDS: {m.group(1)} of {m.group(2)} steps missed their deadline)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("sections", nargs="*",
                        default=["law", "sweep", "latency", "dds", "recorder", "view", "loop", "robot", "contact"])
    args = parser.parse_args()
    table = {"law": bench_law, "sweep": bench_sweep, "contact": bench_contact}
    try:
        sys.path.insert(0, str(pathlib.Path(__file__).parent))
        from bench_ros import bench_dds, bench_latency, bench_loop, bench_recorder, bench_robot, bench_view
        table.update(dds=bench_dds, latency=bench_latency, recorder=bench_recorder, view=bench_view, loop=bench_loop,
                     robot=bench_robot)
    except ImportError:
        pass
    for s in args.sections:
        if s not in table:
            print(f"== {s}: not available ==")
            continue
        table[s]()


if __name__ == "__main__":
    main()
