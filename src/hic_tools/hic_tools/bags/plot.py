"""``hic plot BAG [BAG ...] --out FIG.png``: per run (a) posture snapshots, (b) dX against the target
impedance's own step response, (c) joint angles — the paper's Figs. 3 and 4 for its bags; (d) the impedance
points when a run has them; (e) the hand's F/T sensor when the run touched a scene (the MuJoCo engine's objects
recorded with the bag): the contact force's components and the normal force's 20 ms mean.

The robot, the task and the target impedance (Me, Be, Ke in force when the step came) are the
bag's own recorded controller parameters, so any robot's bag plots; without them (a bag not
made by hic_recorder) the run is drawn without the target curve, and the page says so.
"""

from __future__ import annotations

import argparse
import pathlib
from dataclasses import dataclass

import numpy as np

from hic_common.bag import read_messages
from hic_common.errors import HicError
from hic_common.model import RobotModel, Task
from hic_common.msgutil import nanoseconds, seconds, wrench_to_array
from hic_common.robot_source import ROBOT_DESCRIPTION_TOPIC
from hic_tools.bags.recorded import (
    CONTROLLER_NODE,
    RecordedController,
    controller_keys,
    recorded_controller,
    recorded_scene,
)
from hic_tools.topics import prefix, split_key, status_topic

__all__ = ["Run", "load_run", "analytic", "plot_runs", "table", "register"]

AXES = {Task.PLANAR: ("x", "y"), Task.POSITION: ("x", "y", "z"), Task.POSE: ("x", "y", "z", "rx", "ry", "rz")}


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
    force: np.ndarray  # applied task wrench per JointState step (from /external_wrench, by stamp) [N, N·m]
    robot: RobotModel | None = None
    controller: RecordedController | None = None
    note: str = ""  # why something is not drawn
    # impedance points (HicStatus point fields; empty without points): names, rows, dx_p and F_p per status
    point_names: tuple[str, ...] = ()
    point_dims: tuple[int, ...] = ()
    point_dX: np.ndarray | None = None
    point_force: np.ndarray | None = None
    point_rank: tuple[int, ...] = ()
    sensed: np.ndarray | None = None  # the hand's F/T wrench per JointState step [N, N·m, world] (a scene's runs)
    scene: tuple = ()  # the simulator's scene objects (hic_sim.scene.SceneObject; the MuJoCo engine's, recorded)
    scene_notes: tuple = ()  # what of the scene cannot be drawn (a scene_file's meshes, a file not on this machine)


def load_run(bag: pathlib.Path, key: str = CONTROLLER_NODE) -> Run:
    """One controller's run in a bag (``key``: its node, ``left_arm/hic_controller`` in a two-arm run)."""
    ns, status, wrench_topic = split_key(key)[0], status_topic(key), f"{prefix(key)}/external_wrench"
    measured_topic = f"{prefix(key)}/ft_sensor/wrench"
    js, st, wr, measured, urdf = [], [], {}, {}, None
    for topic, _type, _t, m in read_messages(bag, ["/joint_states", status, wrench_topic, measured_topic,
                                                   ROBOT_DESCRIPTION_TOPIC]):
        if topic == ROBOT_DESCRIPTION_TOPIC:
            urdf = m.data  # for a controller that took its robot from the topic
        elif topic == "/joint_states":
            js.append(m)
        elif topic == status:
            if m.ee_error:
                st.append(m)
        elif topic == wrench_topic:
            wr[nanoseconds(m.header.stamp)] = wrench_to_array(m.wrench)
        else:
            measured[nanoseconds(m.header.stamp)] = wrench_to_array(m.wrench)
    if not wr:  # no applied wrench recorded (a robot's run: only the robot knows what pushed it): the measured one
        wr = measured
    if not js:
        raise HicError(f"bag {bag} has no /joint_states")
    robot, controller, note = None, None, ""
    try:
        controller = recorded_controller(bag, key=key, urdf=urdf)
        robot = controller.robot()
    except HicError as exc:
        note = str(exc)
    task = robot.task if robot is not None else Task.PLANAR
    zero = np.zeros(6)
    to_task = robot.task_wrench if robot is not None else task.wrench
    force = np.array([to_task(wr.get(nanoseconds(m.header.stamp), zero)) for m in js])
    name = pathlib.Path(bag).name + (f" {ns}" if ns else "")
    points = {}
    if st and st[-1].point_names:
        points = dict(point_names=tuple(st[-1].point_names), point_dims=tuple(int(d) for d in st[-1].point_dims),
                      point_dX=np.array([list(m.point_error) for m in st]),
                      point_force=np.array([list(m.point_force) for m in st]),
                      point_rank=tuple(int(r) for r in st[-1].point_rank))
    scene, scene_notes = (tuple(x) for x in recorded_scene(bag))
    touched = bool(scene or scene_notes)  # a scene, drawable or not (a scene_file of meshes only)
    sensed = np.array([measured.get(nanoseconds(m.header.stamp), zero) for m in js]) if touched and not ns else None
    return Run(name=name, mode=st[0].mode if st else "?", joint_names=list(js[0].name),
               t=np.array([seconds(m.header.stamp) for m in js]), q=np.array([list(m.position) for m in js]),
               t_status=np.array([seconds(m.header.stamp) for m in st]), dX=np.array([list(m.ee_error) for m in st]),
               leak=np.array([m.nullspace_leak for m in st]), force=force, robot=robot, controller=controller,
               note=note, sensed=sensed, scene=scene, scene_notes=scene_notes, **points)


def _step_onset(run: Run) -> tuple[float, np.ndarray] | None:
    nz = np.flatnonzero(np.abs(run.force).sum(axis=1) > 0)
    if nz.size == 0:
        return None
    return float(run.t[nz[0]]), run.force[nz[0]]


def analytic(run: Run) -> np.ndarray | None:
    """The target impedance's response to the run's first force step, per task axis [m]; None when the
    bag has no step, no recorded parameters, or gains that couple the axes (not diagonal)."""
    from hic_controller.target import target_step_response

    onset = _step_onset(run)
    if run.t_status.size == 0 or run.controller is None or run.robot is None:
        return None
    if onset is None:  # no force at the hand: its target is to stay (a run that pushes elsewhere)
        return np.zeros_like(run.dX) if run.point_dX is not None else None
    gains = run.controller.target_impedance(run.robot)
    if gains is None:
        return None
    Me, Be, Ke = gains
    return target_step_response(run.t_status, onset[0], onset[1], Me, Be, Ke)


def point_analytic(run: Run) -> np.ndarray | None:
    """Each impedance point's own target impedance (Mp, Bp, Kp recorded) answering the first step of the force
    the law saw at it (HicStatus.point_force), per point row [m]: what the point does where the null space
    above leaves it the room (HicStatus.point_rank of its rows); None without points or parameters."""
    from hic_controller.target import target_step_response

    if run.point_dX is None or run.controller is None or run.robot is None or not run.point_dX.size:
        return None
    law = run.controller.law(run.robot)
    F = run.point_force
    nz = np.flatnonzero(np.abs(F).sum(axis=1) > 0)
    if nz.size == 0:
        return np.zeros_like(run.point_dX)
    k = int(nz[0])
    cols = []
    for p in law.points:
        cols.append((np.diag(p.Mp), np.diag(p.Bp), np.diag(p.Kp)))
    Mp, Bp, Kp = (np.concatenate([c[i] for c in cols]) for i in range(3))
    return target_step_response(run.t_status, float(run.t_status[k]), F[k], Mp, Bp, Kp)


def _point_labels(run: Run) -> list[str]:
    out = []
    for name, d in zip(run.point_names, run.point_dims, strict=True):
        axes = ("x", "y") if d == 2 else AXES[Task.POSITION] if d == 3 else AXES[Task.POSE]
        out += [f"{name} d{a}" for a in axes]
    return out


def posture_plane(points: np.ndarray, task) -> list[int]:
    """The two world axes the posture is drawn in: x-y for a planar task, else the two along which the arm's
    joints spread most (an FR3 standing in x-z is a line in x-y)."""
    from hic_common.model import Task

    if task is Task.PLANAR:
        return [0, 1]
    spread = np.ptp(points, axis=0)
    return sorted(int(i) for i in np.argsort(spread)[-2:])


def _column(axes, run: Run, plt) -> None:
    title = {"hic": "Hierarchical impedance control (Fig. 4)",
             "impedance": "Conventional impedance control (Fig. 3)"}.get(run.mode, run.name)
    if run.point_names:  # not the paper's figures
        title = {"hic": f"HIC, impedance points {', '.join(run.point_names)}",
                 "impedance": "Conventional impedance control (points watched)"}.get(run.mode, run.name)
    ax = axes[0]
    plane = [0, 1]  # the world axes the posture is drawn in
    if run.robot is not None and all(n in run.joint_names for n in run.robot.joint_names):
        order = [run.joint_names.index(n) for n in run.robot.joint_names]
        snaps = np.linspace(0, len(run.t) - 1, 8).astype(int)
        frames = list(run.controller.law(run.robot).points) if run.point_names and run.controller else []
        plane = posture_plane(run.robot.joint_positions(run.q[0][order]), run.robot.task)
        for i, k in enumerate(snaps):
            q = run.q[k][order]
            pts = run.robot.joint_positions(q)[:, plane]
            color = plt.cm.viridis(i / (len(snaps) - 1))
            ax.plot(pts[:, 0], pts[:, 1], "-o", ms=3, color=color,
                    label=f"t = {run.t[k]:.2f} s" if i in (0, len(snaps) - 1) else None)
            for j, p in enumerate(frames):
                xy = run.robot.frame_pose(q, p.frame)[0][plane]
                ax.plot(xy[0], xy[1], "s", ms=7, mfc="none", color="tab:red",
                        label=f"point {p.name}" if i == 0 and j == 0 else None)
        ax.set_aspect("equal")
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no robot model in the bag:\n" + run.note, ha="center", va="center", fontsize=7, wrap=True,
                transform=ax.transAxes)
    names = "xyz"
    ax.set_title(f"{title}\n(a) posture ({names[plane[0]]}-{names[plane[1]]})")
    ax.set_xlabel(f"{names[plane[0]]} [m]")
    ax.set_ylabel(f"{names[plane[1]]} [m]")
    ax = axes[1]
    target = analytic(run)
    labels = AXES[run.robot.task] if run.robot is not None else tuple(f"{i}" for i in range(run.dX.shape[1]))
    for j in range(run.dX.shape[1] if run.dX.size else 0):
        ax.plot(run.t_status, run.dX[:, j] * 1e3, label=f"d{labels[j]} (simulated)")
        if target is not None and np.any(target[:, j]):
            ax.plot(run.t_status, target[:, j] * 1e3, "k--", lw=1,
                    label="target impedance (closed form)" if j == 0 or not np.any(target[:, 0]) else None)
    ax.set_title("(b) end-effector displacement" + ("" if target is not None else " (no target: see the log)"))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("dX [mm, mrad]")
    ax.legend(fontsize=8)
    ax = axes[2]
    for j, name in enumerate(run.joint_names):
        ax.plot(run.t, run.q[:, j] - run.q[0, j], label=f"{name}")
    ax.set_title("(c) joint angles (change from theta(0))")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("theta - theta(0) [rad]")
    ax.legend(fontsize=8)
    if len(axes) < 4:
        return
    ax = axes[3]
    if run.point_dX is None:
        ax.text(0.5, 0.5, "no impedance points", ha="center", va="center", transform=ax.transAxes)
        ax.set_title("(d) impedance points")
        return
    target = point_analytic(run)
    for j, label in enumerate(_point_labels(run)):
        ax.plot(run.t_status, run.point_dX[:, j] * 1e3, label=f"{label} (simulated)")
        if target is not None and np.any(target[:, j]):
            ax.plot(run.t_status, target[:, j] * 1e3, "k--", lw=1,
                    label="its target impedance (closed form)" if j == 0 or not np.any(target[:, 0]) else None)
    ranks = ", ".join(f"{n}: {r} of {d}" for n, r, d in zip(run.point_names, run.point_rank, run.point_dims,
                                                            strict=False))
    what = "controlled (HIC)" if run.mode == "hic" else "watched, not controlled"
    ax.set_title(f"(d) impedance points, {what}" + (f"\n(rows the null space leaves: {ranks})" if ranks else ""))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("dx_p [mm, mrad]")
    ax.legend(fontsize=8)


def plot_runs(runs: list[Run], out: pathlib.Path) -> list[str]:
    """One column per run (see the module docstring); returns the panels' titles."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = any(r.point_dX is not None for r in runs)
    contact = any(r.sensed is not None for r in runs)
    rows = 3 + points + contact
    fig, axes = plt.subplots(rows, len(runs), figsize=(5.5 * len(runs), 4 * rows), squeeze=False)
    for col, run in enumerate(runs):
        column = [axes[row][col] for row in range(rows)]
        _column(column[:3 + points], run, plt)
        if contact:
            _contact(column[-1], run)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    titles = [ax.get_title() for row in axes for ax in row]
    plt.close(fig)
    return titles


def _contact(ax, run: Run) -> None:
    """(e) the hand's sensor in contact: F_x, F_y, F_z [N] (world) and F_z's 20 ms mean."""
    with_what = ", ".join(o.name for o in run.scene) or ("the scene file" if run.scene_notes else "no scene")
    ax.set_title("(e) the hand's F/T sensor: contact with " + with_what)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("F [N] (world)")
    if run.sensed is None:
        ax.text(0.5, 0.5, "no scene in this run", ha="center", va="center", transform=ax.transAxes)
        return
    for j, axis in enumerate("xyz"):
        ax.plot(run.t, run.sensed[:, j], lw=0.6, label=f"F_{axis}")
    n = 20 if len(run.t) > 20 else 1
    ax.plot(run.t[n - 1:], np.convolve(run.sensed[:, 2], np.ones(n) / n, mode="valid"), "k", lw=1.5,
            label=f"F_z, {n}-sample mean")
    ax.legend(fontsize=8)


def nullspace_path(run: Run) -> float:
    """Σ_k |N(θ_k) (θ_k+1 − θ_k)| [rad] over the recorded joint states: how far the posture moved in the null
    space the task leaves (:meth:`hic_common.model.RobotModel.nullspace_motion`); NaN without a robot model or
    without redundancy."""
    robot = run.robot
    if robot is None or robot.nv <= robot.dim or not all(n in run.joint_names for n in robot.joint_names):
        return float("nan")
    Q = run.q[:, [run.joint_names.index(n) for n in robot.joint_names]]
    return float(sum(np.linalg.norm(robot.nullspace_motion(Q[k], Q[k + 1] - Q[k])) for k in range(len(Q) - 1)))


def table(runs: list[Run]) -> str:
    points = any(r.point_dX is not None for r in runs)
    head = f"{'mode':10} {'max |dX - target| [mm]':>23} {'max joint motion [rad]':>40} {'max |Jbar^T tau_add|':>21} " \
           f"{'null-space path [rad]':>22}"
    if points:
        head += f" {'max |dX|':>9} {'points: max |dx_p - target| [mm]':>33}"
    lines = [head]
    for r in runs:
        target = analytic(r)
        dev = float(np.abs(r.dX - target).max() * 1e3) if target is not None else float("nan")
        motion = np.abs(r.q - r.q[0]).max(axis=0)
        line = f"{r.mode:10} {dev:23.3f} {str(np.round(motion, 4).tolist()):>40} {r.leak.max():21.3g} " \
               f"{nullspace_path(r):22.4f}"
        if points:
            pt = point_analytic(r) if r.point_dX is not None else None
            pdev = float(np.abs(r.point_dX - pt).max() * 1e3) if pt is not None else float("nan")
            line += f" {np.abs(r.dX).max() * 1e3:9.3f} {pdev:33.3f}"
        lines.append(line)
    return "\n".join(lines)


def cmd_plot(args: argparse.Namespace) -> int:
    runs = [load_run(pathlib.Path(b), key) for b in args.bags
            for key in (controller_keys(pathlib.Path(b)) or [CONTROLLER_NODE])]
    order = {"impedance": 0, "hic": 1}
    runs.sort(key=lambda r: order.get(r.mode, 2))
    for r in runs:
        if r.note:
            print(f"hic plot: {r.name}: drawn without the target impedance: {r.note}")
    plot_runs(runs, pathlib.Path(args.out))
    print(f"wrote {args.out}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("plot", help="posture, dX against the target impedance, joint angles, from bags")
    p.add_argument("bags", nargs="+")
    p.add_argument("--out", required=True)
    p.set_defaults(func=cmd_plot)
