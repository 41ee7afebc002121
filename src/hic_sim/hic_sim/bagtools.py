"""Bag commands of ``scripts/hic``: plot (the paper's Figs. 3 and 4) and demo (the main job)."""

from __future__ import annotations

import argparse
import pathlib
import shutil
import sys
import time
from dataclasses import dataclass

import numpy as np

from hic_controller.msgutil import seconds, time_msg

from .bag import read_messages


@dataclass
class Run:
    """The time series of one recorded run."""

    name: str
    mode: str
    joint_names: list[str]
    t: np.ndarray  # JointState stamps [s]
    q: np.ndarray
    t_status: np.ndarray
    dX: np.ndarray
    leak: np.ndarray
    force: np.ndarray  # applied wrench per JointState step (from /external_wrench, by stamp)


def load_run(bag: pathlib.Path) -> Run:
    js, st, wr = [], [], {}
    for topic, _type, _t, m in read_messages(bag, ["/joint_states", "/hic_controller/status", "/external_wrench"]):
        if topic == "/joint_states":
            js.append(m)
        elif topic == "/hic_controller/status":
            if m.ee_error:
                st.append(m)
        else:
            wr[round(_stamp_of(m) * 1e6)] = [m.wrench.force.x, m.wrench.force.y]
    if not js:
        raise SystemExit(f"hic: bag {bag} has no /joint_states")
    t = np.array([_stamp_of(m) for m in js])
    q = np.array([list(m.position) for m in js])
    force = np.array([wr.get(round(x * 1e6), [0.0, 0.0]) for x in t])
    return Run(name=pathlib.Path(bag).name, mode=st[0].mode if st else "?", joint_names=list(js[0].name), t=t, q=q,
               t_status=np.array([_stamp_of(m) for m in st]), dX=np.array([list(m.ee_error) for m in st]),
               leak=np.array([m.nullspace_leak for m in st]), force=force)


def _step_onset(run: Run) -> tuple[float, np.ndarray] | None:
    nz = np.flatnonzero(np.abs(run.force).sum(axis=1) > 0)
    if nz.size == 0:
        return None
    return float(run.t[nz[0]]), run.force[nz[0]]


def analytic(run: Run, Me=1.0, Be=20.0, Ke=100.0) -> np.ndarray | None:
    from .offline import target_step_response

    onset = _step_onset(run)
    if onset is None or run.t_status.size == 0:
        return None
    return target_step_response(run.t_status, onset[0], onset[1], Me, Be, Ke)


def plot_runs(runs: list[Run], out: pathlib.Path) -> list[str]:
    """Per run a column: (a) posture snapshots, (b) dX with the analytic target, (c) joint angles."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hic_controller.model import load_robot

    robot = load_robot("planar4")
    fig, axes = plt.subplots(3, len(runs), figsize=(5.5 * len(runs), 12), squeeze=False)
    for col, run in enumerate(runs):
        title = {"hic": "Hierarchical impedance control (Fig. 4)",
                 "impedance": "Conventional impedance control (Fig. 3)"}.get(run.mode, run.name)
        ax = axes[0][col]
        snaps = np.linspace(0, len(run.t) - 1, 8).astype(int)
        for i, k in enumerate(snaps):
            pts = robot.joint_positions(run.q[k])
            ax.plot(pts[:, 0], pts[:, 1], "-o", ms=3, color=plt.cm.viridis(i / (len(snaps) - 1)),
                    label=f"t = {run.t[k]:.2f} s" if i in (0, len(snaps) - 1) else None)
        ax.set_aspect("equal")
        ax.set_title(f"{title}\n(a) posture")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.legend(fontsize=8)
        ax = axes[1][col]
        target = analytic(run)
        for j, lab in enumerate(("dx", "dy")):
            ax.plot(run.t_status, run.dX[:, j] * 1e3, label=f"{lab} (simulated)")
            if target is not None:
                ax.plot(run.t_status, target[:, j] * 1e3, "k--", lw=1, label=f"{lab} target" if j == 0 else None)
        ax.set_title("(b) end-effector displacement")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("dX [mm]")
        ax.legend(fontsize=8)
        ax = axes[2][col]
        for j, name in enumerate(run.joint_names):
            ax.plot(run.t, run.q[:, j] - run.q[0, j], label=f"{name}")
        ax.set_title("(c) joint angles (change from theta(0))")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("theta - theta(0) [rad]")
        ax.legend(fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    titles = [ax.get_title() for row in axes for ax in row]
    plt.close(fig)
    return titles


def cmd_plot(args: argparse.Namespace) -> int:
    runs = [load_run(pathlib.Path(b)) for b in args.bags]
    order = {"impedance": 0, "hic": 1}
    runs.sort(key=lambda r: order.get(r.mode, 2))
    plot_runs(runs, pathlib.Path(args.out))
    print(f"wrote {args.out}")
    return 0


def table(runs: list[Run]) -> str:
    lines = [f"{'mode':10} {'max |dX - target| [mm]':>23} {'max joint motion [rad]':>40} {'max |Jbar^T tau_add|':>21}"]
    for r in runs:
        target = analytic(r)
        dev = float(np.abs(r.dX - target).max() * 1e3) if target is not None else float("nan")
        motion = np.abs(r.q - r.q[0]).max(axis=0)
        lines.append(f"{r.mode:10} {dev:23.3f} {str(np.round(motion, 4).tolist()):>40} {r.leak.max():21.3g}")
    return "\n".join(lines)


def cmd_demo(args: argparse.Namespace) -> int:
    from .cli import print_summary, run_system

    root = pathlib.Path(args.config).resolve()
    out = pathlib.Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    bags = []
    for i, mode in enumerate(("impedance", "hic")):
        bag = out / f"paper_{mode}"
        if bag.exists():
            shutil.rmtree(bag)
        print(f"[demo {i + 1}/3] running the paper's scenario under {mode} control for {args.duration} s of sim "
              f"time over ROS, recording {bag}", flush=True)
        overrides = {"hic_controller": [f"mode:={mode}"], "hic_sim": [f"duration:={args.duration}"],
                     "hic_recorder": [f"output:={bag}"]}
        code, summary = run_system(root, overrides, out / "logs" / mode, ("hic_recorder",), progress=True)
        if code != 0:
            print_summary(summary, code)
            return code
        bags.append(bag)
    print("[demo 3/3] plotting", flush=True)
    runs = [load_run(b) for b in bags]
    fig = out / "paper_figures.png"
    plot_runs(runs, fig)
    print(table(runs))
    print(f"bags: {', '.join(str(b) for b in bags)}\nfigure: {fig}")
    return 0


def add_commands(sub) -> None:
    p = sub.add_parser("plot", help="the paper's Figs. 3 and 4 from bags")
    p.add_argument("bags", nargs="+")
    p.add_argument("--out", required=True)
    p.set_defaults(func=cmd_plot)
    p = sub.add_parser("demo", help="the main job: the paper's scenario in both modes, bags, figure, table")
    p.add_argument("--config", default=str(pathlib.Path.cwd() / "config" / "paper_4link.yaml"))
    p.add_argument("--out", default=str(pathlib.Path.cwd() / "out" / "demo"))
    p.add_argument("--duration", type=float, default=1.5)
    p.set_defaults(func=cmd_demo)
    _add_more(sub)


# ---------------------------------------------------------------------------- check
@dataclass
class CheckResult:
    cycles: int
    max_diff: float  # [N·m]
    where: str  # "" when max_diff is 0
    skipped: int


def _stamp_of(m) -> float:
    return seconds(m.header.stamp)


def check_bag(bag: pathlib.Path, overrides: dict[str, object] | None = None) -> CheckResult:
    """Recompute every recorded cycle with the recorded parameters; compare with the recorded τ.

    Parameters: the controller's snapshot (MCAP metadata ``ros_parameters/hic_controller``) and
    the changes on ``/parameter_events``, applied in order; each HicStatus says how many
    changes were in force (``parameter_revision``). ``overrides`` replace recorded values (to
    ask "what would this gain have commanded").
    """
    import json

    from hic_controller.controller_node import SCHEMA, build_law
    from hic_controller.law import Reference
    from hic_controller.model import load_robot
    from rclpy.parameter import parameter_value_to_python

    from .bag import read_metadata
    from .offline import task_wrench

    meta = read_metadata(bag).get("ros_parameters/hic_controller")
    if meta is None:
        raise SystemExit(f"hic check: bag {bag} holds no parameters of /hic_controller (recorded by hic_recorder)")
    values = {k: json.loads(v) for k, v in meta.items()}
    schema_names = {p.name for p in SCHEMA}
    changes: list[dict[str, object]] = []
    states: dict[int, object] = {}
    wrenches: dict[int, list[float]] = {}
    statuses = []
    key = lambda t: round(t * 1e9)  # noqa: E731
    for topic, _type, _t, m in read_messages(bag, ["/joint_states", "/ft_sensor/wrench", "/hic_controller/status",
                                                   "/parameter_events"]):
        if topic == "/joint_states":
            states[key(_stamp_of(m))] = m
        elif topic == "/ft_sensor/wrench":
            f, n = m.wrench.force, m.wrench.torque
            wrenches[key(_stamp_of(m))] = [f.x, f.y, f.z, n.x, n.y, n.z]
        elif topic == "/hic_controller/status":
            statuses.append(m)
        elif m.node.lstrip("/") == "hic_controller" and m.changed_parameters:
            changes.append({p.name: parameter_value_to_python(p.value) for p in m.changed_parameters})
    robot = load_robot(values["robot"], values.get("ee_frame") or None, values.get("task") or None)
    import numpy as np

    def law_at(revision: int):
        v = dict(values)
        for ch in changes[:revision]:
            v.update(ch)
        v.update(overrides or {})
        v = {k: (list(x) if isinstance(x, (list, tuple)) or hasattr(x, "tolist") else x) for k, x in v.items()}
        return build_law(robot, {k: v[k] for k in schema_names | {"robot"} if k in v})

    laws: dict[int, object] = {}
    ref = None
    prev = None
    worst, where, cycles, skipped = 0.0, "", 0, 0
    for s in statuses:
        st = states.get(key(_stamp_of(s)))
        if not s.tau_effector or st is None or s.runaway_stopped or s.input_stale:
            skipped += 1
            continue
        idx = {n: i for i, n in enumerate(st.name)}
        q = np.array([st.position[idx[n]] for n in robot.joint_names])
        v = np.array([st.velocity[idx[n]] for n in robot.joint_names])
        if ref is None:
            ref = Reference.hold(robot, q)
            if values.get("joint_targets"):
                ref.q_d = np.array(values["joint_targets"])
        rev = s.parameter_revision
        if rev not in laws:
            if rev > len(changes):
                raise SystemExit(f"hic check: status at t = {_stamp_of(s):.4f} s has parameter revision {rev} but "
                                 f"the bag holds {len(changes)} parameter events")
            laws[rev] = law_at(rev)
        t = _stamp_of(s)
        qdd = None if prev is None or t <= prev[0] else (v - prev[1]) / (t - prev[0])
        prev = (t, v)
        w = np.array(wrenches.get(key(t), [0.0] * 6))
        r = laws[rev].compute(q, v, task_wrench(robot, w), ref, qdd)
        diff = np.abs(r.tau - np.array(s.tau))
        cycles += 1
        j = int(np.argmax(diff))
        if diff[j] > worst:
            worst = float(diff[j])
            where = f"t = {t:.4f} s, joint {robot.joint_names[j]}: recorded {s.tau[j]:.6g}, recomputed {r.tau[j]:.6g}"
    return CheckResult(cycles, worst, where, skipped)


def cmd_check(args: argparse.Namespace) -> int:
    import yaml

    overrides = {}
    for item in args.param or []:
        if ":=" not in item:
            raise SystemExit(f"hic check: -p takes NAME:=VALUE, got '{item}'")
        name, value = item.split(":=", 1)
        overrides[name] = yaml.safe_load(value)
    res = check_bag(pathlib.Path(args.bag), overrides)
    print(f"checked {res.cycles} cycles ({res.skipped} skipped: faults or no state)")
    print(f"largest |tau recomputed - tau recorded| = {res.max_diff:.3g} N·m" + (f" at {res.where}" if res.where else ""))
    if res.cycles == 0:
        print("hic check: nothing to check", file=sys.stderr)
        return 1
    return 0 if res.max_diff <= args.tolerance else 1


# ---------------------------------------------------------------------------- replay
def cmd_replay(args: argparse.Namespace) -> int:
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from .recorder_node import get_message

    bag = pathlib.Path(args.bag)
    wanted = set(args.topics) if args.topics else None
    records = [(topic, type_name, t, data) for topic, type_name, t, data in read_messages(bag, decode=False)
               if (wanted is None or topic in wanted) and topic != "/clock"]
    if not records:
        print(f"hic replay: nothing to replay in {bag}", file=sys.stderr)
        return 1
    records.sort(key=lambda r: r[2])
    rclpy.init()
    node = Node("hic_replay")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {}
    for topic, type_name, _t, _d in records:
        if topic not in pubs:
            pubs[topic] = node.create_publisher(get_message(type_name), topic, qos)
    clock_pub = node.create_publisher(Clock, "/clock", qos) if args.clock else None
    deadline = time.monotonic() + args.wait
    while time.monotonic() < deadline and any(p.get_subscription_count() == 0 for p in pubs.values()):
        rclpy.spin_once(node, timeout_sec=0.05)  # let subscribers match before the first message
    counts = dict.fromkeys(pubs, 0)
    try:
        while True:
            t0_bag = records[0][2]
            t0 = time.monotonic()
            last_clock = None
            for topic, _type, t, data in records:
                due = t0 + (t - t0_bag) * 1e-9 / args.rate
                delay = due - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                if clock_pub is not None and t != last_clock:
                    clock_pub.publish(Clock(clock=time_msg(t)))
                    last_clock = t
                pubs[topic].publish(data)
                counts[topic] += 1
            if not args.loop:
                break
    except KeyboardInterrupt:
        pass
    finally:
        end = time.monotonic() + 0.5  # let the last messages leave
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        node.destroy_node()
        rclpy.try_shutdown()
    print("replayed: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    return 0


def _add_more(sub) -> None:
    p = sub.add_parser("check", help="recompute the recorded cycles with the recorded parameters")
    p.add_argument("bag")
    p.add_argument("-p", "--param", action="append", metavar="NAME:=VALUE",
                   help="replace a recorded controller parameter")
    p.add_argument("--tolerance", type=float, default=1e-9, help="exit 1 above this difference [N·m]")
    p.set_defaults(func=cmd_check)
    p = sub.add_parser("replay", help="republish a bag with its recorded timing")
    p.add_argument("bag")
    p.add_argument("--rate", type=float, default=1.0)
    p.add_argument("--loop", action="store_true")
    p.add_argument("--topics", nargs="+")
    p.add_argument("--clock", action="store_true", help="publish /clock from the bag's log times")
    p.add_argument("--wait", type=float, default=5.0, help="wait this long [s] for subscribers to match")
    p.set_defaults(func=cmd_replay)
