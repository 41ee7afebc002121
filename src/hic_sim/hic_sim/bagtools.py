"""Bag commands of ``scripts/hic``: plot (the paper's Figs. 3 and 4) and demo (the main job)."""

from __future__ import annotations

import argparse
import pathlib
import shutil
import sys
import time
from dataclasses import dataclass

import numpy as np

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
            wr[round((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9) * 1e6)] = [m.wrench.force.x, m.wrench.force.y]
    if not js:
        raise SystemExit(f"hic: bag {bag} has no /joint_states")
    stamp = lambda m: m.header.stamp.sec + m.header.stamp.nanosec * 1e-9  # noqa: E731
    t = np.array([stamp(m) for m in js])
    q = np.array([list(m.position) for m in js])
    force = np.array([wr.get(round(x * 1e6), [0.0, 0.0]) for x in t])
    return Run(name=pathlib.Path(bag).name, mode=st[0].mode if st else "?", joint_names=list(js[0].name), t=t, q=q,
               t_status=np.array([stamp(m) for m in st]), dX=np.array([list(m.ee_error) for m in st]),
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
