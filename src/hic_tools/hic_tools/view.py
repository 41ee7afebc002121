"""``hic view [BAG [BAG]] [--port 8080] [--host 127.0.0.1]``: watch and tune the arm in a browser.

A viser page (its browser client ships in the wheel: nothing is downloaded at run time) with the arm, the
end-effector target, the force at the hand as an arrow, the commanded translational stiffness as an
ellipsoid at the hand, each joint coloured by its null-space share |τ_add,i| / max|τ|, and live plots of dX
against the target impedance's own response and of τ and its parts.

Live mode (no BAG) joins the running system: the robot model from the controller's own parameters (or
``/robot_description``), ``/joint_states`` and the controller's ``status`` taken best-effort (the view never
back-pressures the loop), a tuning panel of every live-tunable controller parameter (unit and bounds from the
schema) that sets values through the controller's standard parameter services, as ``hic param set`` does, and
shows a refused value's reason; it follows ``/parameter_events``. It also publishes
``visualization_msgs/MarkerArray`` on ``/hic_controller/markers`` (frame ``world``) for RViz and Foxglove.

Bag mode: the same page on recorded bags, a timeline (play, pause, time, speed); two bags side by side.
The page's "state" line holds the time and joint angles shown (what the browser tests read).
"""

from __future__ import annotations

import argparse
import pathlib
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from hic_common.errors import HicError
from hic_common.model import RobotModel, Task

from .view_scene import (
    ELLIPSOID_SCALE,
    FORCE_SCALE,
    ArmPose,
    PointMark,
    TargetTracker,
    Timeline,
    VisualMesh,
    arm_pose,
    field_text,
    frame_placements,
    parse_field,
    point_marks,
    point_specs,
    stiffness_ellipsoid,
    tunable,
    visual_meshes,
)

__all__ = ["ViewPage", "BagSource", "register"]

FPS = 30.0  # frames pushed to the page per second
NICE = 10  # the view's CPU priority below the loop's: it yields to the simulator and the controller
PLOT_SAMPLES = 600  # samples in the live plots' window
PLOT_PERIOD = 0.25  # [s] wall time between plot redraws (a plot's data is the heavy part of a frame)
ARM_SPACING = 0.8  # [m] at least, between two bags' arms side by side


def _wxyz(R: np.ndarray) -> tuple[float, float, float, float]:
    import pinocchio as pin

    q = pin.Quaternion(np.asarray(R, dtype=float))
    return (q.w, q.x, q.y, q.z)


def _share_color(share: float) -> tuple[int, int, int]:
    """Grey (nothing from the sub-task) to orange (the joint's torque is all null-space torque)."""
    s = min(max(share, 0.0), 1.0)
    return (int(150 + 105 * s), int(150 - 20 * s), int(150 - 130 * s))


@dataclass
class Frame:
    """What one arm shows now: its pose, the stiffness matrix Ke, the time, the plot rows."""

    pose: ArmPose
    q: np.ndarray
    t: float
    Ke: np.ndarray | None = None
    dX: np.ndarray | None = None
    dX_target: np.ndarray | None = None
    tau_parts: dict[str, float] = field(default_factory=dict)
    points: list[PointMark] = field(default_factory=list)  # the impedance points (hic_controller.points)


class ViewPage:
    """The page: one arm per source, the state line, plots, and (live) the tuning panel."""

    def __init__(self, server, robots: list[tuple[str, RobotModel]],
                 meshes: list[list[VisualMesh]] | None = None) -> None:
        self.server = server
        self.robots = robots
        self._lock = threading.Lock()
        sc, gui = server.scene, server.gui
        # the camera above the arms, looking down at them (a planar arm lies in the x-y plane)
        spans = [robot.joint_positions(robot.default_q if robot.default_q.any() else np.zeros(robot.nv))
                 for _l, robot in robots]
        reach = max(float(np.linalg.norm(p, axis=1).max()) for p in spans) or 0.5
        self.spacing = spacing = max(ARM_SPACING, 2.2 * reach)  # two bags side by side along x
        centre = np.array([0.5 * spacing * (len(robots) - 1), 0.0, 0.0])
        width = reach + 0.5 * spacing * (len(robots) - 1)
        server.initial_camera.look_at = tuple(centre + np.array([0.0, 0.3 * reach, 0.0]))
        server.initial_camera.position = tuple(centre + np.array([0.0, -1.2 * width, 2.2 * width]))
        server.initial_camera.up = (0.0, 0.0, 1.0)
        sc.add_grid("/grid", width=4 * reach + spacing * (len(robots) - 1), height=4 * reach,
                    cell_size=0.05, position=tuple(centre))
        self.arms = []
        for i, (label, robot) in enumerate(robots):
            off = np.array([i * spacing, 0.0, 0.0])
            root = f"/arm{i}"
            sc.add_frame(root, show_axes=False, position=tuple(off))
            links = sc.add_line_segments(f"{root}/links", np.zeros((robot.nv, 2, 3)), (40, 70, 160), thickness=0.025)
            joints = [sc.add_icosphere(f"{root}/joint{j}", radius=0.02, color=_share_color(0.0))
                      for j in range(robot.nv)]
            ee = sc.add_frame(f"{root}/ee", axes_length=0.08, axes_radius=0.006)
            target = sc.add_frame(f"{root}/target", axes_length=0.05, axes_radius=0.004, origin_color=(0, 160, 255))
            force = sc.add_arrows(f"{root}/force", np.zeros((1, 2, 3)), (220, 30, 30), shaft_radius=0.006,
                                  head_radius=0.014, head_length=0.03)
            ell = sc.add_icosphere(f"{root}/stiffness", radius=1.0, color=(40, 200, 120), opacity=0.35,
                                   scale=(ELLIPSOID_SCALE,) * 3)
            visuals = (meshes[i] if meshes else None) or []
            mesh_nodes = []
            for k, vm in enumerate(visuals):  # the URDF's own look; the links' lines then stay thin inside
                node = sc.add_frame(f"{root}/visual{k}", show_axes=False)
                sc.add_mesh_simple(f"{root}/visual{k}/mesh", vm.vertices, vm.faces, color=vm.color,
                                   position=tuple(vm.placement[:3, 3]), wxyz=_wxyz(vm.placement[:3, :3]))
                mesh_nodes.append(node)
            if visuals:
                links.thickness = 0.004
            sc.add_label(f"{root}/label", label, position=(0.0, -0.12, 0.0))
            self.arms.append(dict(robot=robot, links=links, joints=joints, ee=ee, target=target, force=force,
                                  ell=ell, visuals=visuals, mesh_nodes=mesh_nodes,
                                  mesh_frames=[vm.frame for vm in visuals], root=root, points={}))
        self.state = gui.add_markdown("state: waiting for the first state", order=0)
        self.points_text = None  # a line per arm with impedance points, made at the first one
        self.plot_dx = None
        self.plot_tau = None
        self._rows_dx: list[list[float]] = []
        self._rows_tau: list[list[float]] = []
        self._plotted = 0.0

    # ------------------------------------------------------------------ drawing
    def draw(self, frames: list[Frame | None]) -> None:
        """Push one frame per arm to every connected browser (called at :data:`FPS`): nothing while no page is
        open (a view left running costs the machine nothing then), one batched message otherwise."""
        if not self.server.get_clients():
            return
        with self._lock, self.server.atomic():
            texts = []
            for arm, fr in zip(self.arms, frames, strict=True):
                if fr is None:
                    continue
                self._draw_arm(arm, fr)
                texts.append(f"t = {fr.t:.3f} s, q = [" + ", ".join(f"{x:.4f}" for x in fr.q) + "] rad")
            if texts:
                self.state.content = "state: " + " | ".join(texts)
            marks = [", ".join(f"{m.name} |dx_p| {m.error * 1e3:.2f} mm, |F_p| {np.linalg.norm(m.force):.1f} N"
                               + (f" (rank {m.rank})" if m.rank is not None else "") for m in fr.points)
                     for fr in frames if fr is not None and fr.points]
            if marks:
                if self.points_text is None:
                    self.points_text = self.server.gui.add_markdown("", order=0.1)
                self.points_text.content = "points: " + " | ".join(marks)
            first = next((f for f in frames if f is not None), None)
            if first is not None:
                self._plot(first)

    def _draw_arm(self, arm: dict, fr: Frame) -> None:
        robot: RobotModel = arm["robot"]
        p = fr.pose
        pts = p.points
        segs = np.stack([pts[:-1], pts[1:]], axis=1)
        if segs.shape[0] == arm["links"].points.shape[0]:
            arm["links"].points = segs
        for j, h in enumerate(arm["joints"]):
            h.position = tuple(pts[min(j, len(pts) - 1)])
            h.color = _share_color(float(p.nullspace[j]) if j < p.nullspace.size else 0.0)
        if arm["visuals"]:
            for node, T in zip(arm["mesh_nodes"], frame_placements(robot, fr.q, arm["mesh_frames"]), strict=True):
                node.position = tuple(T[:3, 3])
                node.wxyz = _wxyz(T[:3, :3])
        arm["ee"].position = tuple(pts[-1])
        arm["ee"].wxyz = _wxyz(p.ee_rotation)
        arm["target"].visible = p.target is not None
        if p.target is not None:
            arm["target"].position = tuple(p.target)
        f = p.force
        tip = pts[-1]
        arm["force"].visible = bool(np.linalg.norm(f) > 1e-9)
        # the arrow ends at the hand: it pushes there
        arm["force"].points = np.array([[tip - f * FORCE_SCALE, tip]])
        if fr.Ke is not None:
            radii, V = stiffness_ellipsoid(fr.Ke, robot.task)
            arm["ell"].position = tuple(tip)
            arm["ell"].wxyz = _wxyz(V)
            arm["ell"].scale = tuple(radii)
        for m in fr.points:
            self._draw_point(arm, m)

    def _draw_point(self, arm: dict, m: PointMark) -> None:
        """An impedance point: a violet sphere where it is, a small blue one at its target, the force on it as
        an arrow ending at it (made at its first frame)."""
        nodes = arm["points"].get(m.name)
        if nodes is None:
            sc, root = self.server.scene, f"{arm['root']}/point_{m.name}"
            nodes = arm["points"][m.name] = dict(
                at=sc.add_icosphere(f"{root}/at", radius=0.018, color=(150, 60, 200)),
                target=sc.add_icosphere(f"{root}/target", radius=0.01, color=(0, 160, 255)),
                force=sc.add_arrows(f"{root}/force", np.zeros((1, 2, 3)), (220, 30, 30), shaft_radius=0.005,
                                    head_radius=0.012, head_length=0.025),
                label=sc.add_label(f"{root}/label", m.name))
        nodes["at"].position = tuple(m.position)
        nodes["target"].position = tuple(m.target)
        nodes["label"].position = tuple(m.position + np.array([0.0, 0.0, 0.04]))
        nodes["force"].visible = bool(np.linalg.norm(m.force) > 1e-9)
        nodes["force"].points = np.array([[m.position - m.force * FORCE_SCALE, m.position]])

    def _plot(self, fr: Frame) -> None:
        from viser import uplot

        if fr.dX is None:
            return
        l = fr.dX.size
        row = [fr.t, *(fr.dX * 1e3), *((fr.dX_target if fr.dX_target is not None else np.full(l, np.nan)) * 1e3)]
        if self._rows_dx and (len(self._rows_dx[-1]) != len(row) or fr.t < self._rows_dx[-1][0]):
            self._rows_dx, self._rows_tau = [], []  # the task changed, or a bag scrubbed back
        if self._rows_dx and fr.t == self._rows_dx[-1][0]:
            return
        self._rows_dx = (self._rows_dx + [row])[-PLOT_SAMPLES:]
        parts = fr.tau_parts or {}
        self._rows_tau = (self._rows_tau + [[fr.t, *parts.values()]])[-PLOT_SAMPLES:]
        now = time.monotonic()
        if self.plot_dx is not None and now - self._plotted < PLOT_PERIOD:
            return
        self._plotted = now
        data_dx = tuple(np.array(c) for c in zip(*self._rows_dx, strict=True))
        if self.plot_dx is None:
            names = ("x", "y", "z", "rx", "ry", "rz")[:l] if l != 2 else ("x", "y")
            units = ["mrad" if n.startswith("r") else "mm" for n in names]
            series = (uplot.Series(label="t [s]"),
                      *(uplot.Series(label=f"d{n} [{u}]", stroke=c, width=2) for n, u, c in
                        zip(names, units, ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"),
                            strict=False)),
                      *(uplot.Series(label=f"d{n} target", stroke="#000000", dash=(4, 4), width=1) for n in names))
            self.plot_dx = self.server.gui.add_uplot(data_dx, series, title="dX against the target impedance",
                                                     scales={"x": uplot.Scale(time=False)}, aspect=1.6, order=1)
        else:
            self.plot_dx.data = data_dx
        if parts:
            data_tau = tuple(np.array(c) for c in zip(*self._rows_tau, strict=True))
            if self.plot_tau is None:
                series = (uplot.Series(label="t [s]"),
                          *(uplot.Series(label=f"|{k}| [N·m]", stroke=c, width=2) for k, c in
                            zip(parts, ("#000000", "#1f77b4", "#2ca02c", "#ff7f0e"), strict=False)))
                self.plot_tau = self.server.gui.add_uplot(data_tau, series, title="tau and its parts",
                                                          scales={"x": uplot.Scale(time=False)}, aspect=1.6, order=2)
            else:
                self.plot_tau.data = data_tau


# ---------------------------------------------------------------------- bag mode
class BagSource:
    """One recorded run, sampled by time (states, and the controller's statuses by stamp)."""

    def __init__(self, bag: pathlib.Path) -> None:
        from .plot import load_run

        self.run = run = load_run(bag)
        if run.robot is None:
            raise HicError(f"hic view: {bag}: no robot model in the bag ({run.note})")
        self.robot = run.robot
        self.meshes, self.meshes_note = visual_meshes(run.controller.description().urdf,
                                                      run.controller.package_dirs())
        self.timeline = Timeline(run.t)
        order = [run.joint_names.index(n) for n in self.robot.joint_names]
        self.q = run.q[:, order]
        self._status = self._statuses(bag)
        law = run.controller.law(self.robot) if run.controller is not None else None
        self._points = point_specs(run.controller.values_at(0)) if run.controller is not None else []
        self.Ke = None if law is None else law.gains.Ke
        self._target = None
        gains = run.controller.target_impedance(self.robot) if run.controller is not None else None
        from .plot import analytic

        self._target = analytic(run) if gains is not None else None

    def _statuses(self, bag: pathlib.Path) -> dict[float, object]:
        from hic_common.msgutil import seconds

        from .bag import read_messages
        from .parameters import status_topic

        out = {}
        for _topic, _ty, _t, m in read_messages(bag, [status_topic("hic_controller")]):
            if m.ee_error:
                out[round(seconds(m.header.stamp), 9)] = m
        return out

    def frame(self, t: float) -> Frame:
        i = self.timeline.index(t)
        ts = float(self.timeline.t[i])
        q = self.q[i]
        st = self._status.get(round(ts, 9))
        target = force = tau = tau_add = dX = None
        parts = {}
        if st is not None:
            x_now = self.robot.frame_pose(q)[0]
            dX = np.array(st.ee_error)
            rows = 2 if self.robot.task is Task.PLANAR else 3
            target = x_now[:rows] - dX[:rows]
            f = np.zeros(3)
            f[:min(3, len(st.f_ext))] = np.array(st.f_ext)[:3]
            force = f
            tau, tau_add = np.array(st.tau), np.array(st.tau_add)
            parts = {k: float(np.linalg.norm(getattr(st, k))) for k in ("tau", "tau_effector", "tau_comp", "tau_add")}
        dXt = None
        if self._target is not None and dX is not None:
            k = int(np.searchsorted(self.run.t_status, ts + 1e-9, side="right")) - 1
            dXt = self._target[max(k, 0)]
        marks = point_marks(self.robot, q, self._points, st)
        return Frame(arm_pose(self.robot, q, target, force, tau, tau_add), q, ts, self.Ke, dX, dXt, parts, marks)


def serve_bags(bags: list[pathlib.Path], host: str, port: int, stop: threading.Event | None = None,
               fps: float = FPS) -> None:
    import viser

    sources = [BagSource(b) for b in bags]
    server = viser.ViserServer(host=host, port=port, verbose=False)
    page = ViewPage(server, [(f"{b.name} ({s.run.mode})", s.robot) for b, s in zip(bags, sources, strict=True)],
                    [s.meshes for s in sources])
    for b, s in zip(bags, sources, strict=True):
        if s.meshes_note:
            print(f"hic view: {b.name}: {s.meshes_note}: simple shapes", flush=True)
    start = min(s.timeline.start for s in sources)
    end = max(s.timeline.end for s in sources)
    gui = server.gui
    with gui.add_folder("timeline", order=0.5):
        play = gui.add_button("play / pause")
        slider = gui.add_slider("time [s]", min=start, max=end, step=0.001, initial_value=start)
        goto = gui.add_number("go to time [s]", initial_value=start, min=start, max=end, step=0.001)
        speed = gui.add_dropdown("speed", ("0.25", "0.5", "1", "2", "4"), initial_value="1")
    clock = {"t": start, "playing": False, "wall": time.monotonic()}

    @play.on_click
    def _(_event) -> None:
        clock["playing"] = not clock["playing"]
        clock["wall"] = time.monotonic()

    @slider.on_update
    def _(_event) -> None:
        clock["t"] = float(slider.value)

    @goto.on_update
    def _(_event) -> None:
        clock["t"] = min(max(float(goto.value), start), end)
        clock["playing"] = False
        slider.value = clock["t"]

    print(f"hic view: {', '.join(str(b) for b in bags)} at http://{host}:{port}", flush=True)
    stop = stop or threading.Event()
    try:
        while not stop.is_set():
            now = time.monotonic()
            if clock["playing"]:
                clock["t"] += (now - clock["wall"]) * float(speed.value)
                if clock["t"] >= end:
                    clock["t"], clock["playing"] = end, False
                slider.value = clock["t"]
            clock["wall"] = now
            page.draw([s.frame(clock["t"]) for s in sources])
            stop.wait(1.0 / fps)
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()


# ---------------------------------------------------------------------- live mode
class LiveView:
    """Joins a running system: the view's rclpy node, the page, the tuning panel."""

    def __init__(self, host: str, port: int, controller: str = "hic_controller", timeout: float = 30.0) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        from .view_node import HicViewNode

        if not rclpy.ok():  # (hic view's own SIGINT/SIGTERM handling ends the page and the node cleanly)
            rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.node = HicViewNode(controller)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._spin = threading.Thread(target=self._spin_loop, daemon=True)
        self._spin.start()
        robot, desc, dirs = self.node.robot_model(timeout)
        print(f"hic view: reading {self.node.subscribe_inputs()}", flush=True)
        meshes, note = visual_meshes(desc.urdf, dirs)
        if note:
            print(f"hic view: {robot.name}: {note}: simple shapes", flush=True)
        import viser

        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.page = ViewPage(self.server, [(f"/{controller}", robot)], [meshes])
        self.robot = robot
        self.tracker = TargetTracker()
        self._last_t: float | None = None
        self._fields: dict[str, object] = {}
        self._build_panel()
        self.host, self.port = host, port

    def _spin_loop(self) -> None:
        """rclpy's executor, woken by what arrives: the controller's ~/status_view at ~30 Hz, parameter events,
        service answers (a wake-up costs ~0.2 ms here; taking the loop's own 1 kHz topics instead, when the
        controller has view_every 0, costs a core's tenth)."""
        try:
            while self.node.context.ok():
                self.executor.spin_once(timeout_sec=0.1)
        except Exception:  # noqa: BLE001 - the context went down at exit
            pass

    def _build_panel(self) -> None:
        """Every live-tunable controller parameter (its schema: unit, bounds, description as the hint) as a
        field; edits are staged and sent together by "apply changes" (a value typed key by key is never sent
        half-typed), each through the controller's set_parameters service; its answer is shown."""
        from hic_controller.parameters import SCHEMA

        gui = self.server.gui
        values = self.node.values
        # what each field showed last from the controller: a field differing from it is an edit. Read at "apply"
        # from the handles themselves (viser sets them on its event loop, in the page's order, before the click's
        # callback runs), never from update callbacks, which viser runs in a thread pool in any order.
        self._shown: dict[str, object] = {}
        with gui.add_folder("tuning (the controller's parameter services)", order=20):
            self.reply = gui.add_markdown(f"edit a value, then apply: /{self.node.controller}/set_parameters")
            apply = gui.add_button("apply changes")
            for p in tunable(SCHEMA):
                if p.name not in values:
                    continue
                unit = f" [{p.unit}]" if p.unit else ""
                bounds = p.doc_range()
                hint = p.description + (f" (range {bounds})" if bounds else "")
                label = f"{p.name}{unit}"
                text = self._text(p, values[p.name])
                if p.type.name == "BOOL":
                    h = gui.add_checkbox(label, text, hint=hint)
                elif p.choices:
                    h = gui.add_dropdown(label, p.choices, initial_value=text, hint=hint)
                else:
                    h = gui.add_text(label, text, hint=hint)
                self._fields[p.name] = (p, h)
                self._shown[p.name] = h.value
        apply.on_click(lambda _e: self.apply())
        self.node.on_parameter_change = self._follow

    @staticmethod
    def _text(p, value) -> object:
        """A parameter's value as its field holds it (bool for a checkbox, the choice, else the panel text)."""
        if p.type.name == "BOOL":
            return bool(value)
        return str(value) if p.choices else field_text(p, value)

    def edits(self) -> dict[str, object]:
        """The fields whose value differs from what the controller last said (the staged edits)."""
        return {name: h.value for name, (_p, h) in self._fields.items() if h.value != self._shown.get(name)}

    def apply(self) -> list[str]:
        """Send the staged edits, one set_parameters call each; the page shows every answer (a failure too: viser
        runs this in its thread pool, where an exception would only reach the terminal)."""
        pending = self.edits()
        if pending:
            self.reply.content = "applying " + ", ".join(pending) + " ..."
        lines = []
        for name, raw in pending.items():
            p, _h = self._fields[name]
            try:
                value = raw if isinstance(raw, bool) else parse_field(p, str(raw))
            except ValueError as exc:
                lines.append(f"**{name} not sent**: {exc}")
                continue
            try:
                ok, reason = self.node.set_parameter(name, value)
            except Exception as exc:  # noqa: BLE001 - shown on the page, never lost in viser's thread pool
                ok, reason = False, f"{type(exc).__name__}: {exc}"
            if ok:
                self._shown[name] = self._text(p, value)
                lines.append(f"**{name} set** to {field_text(p, value)}")
            else:
                lines.append(f"**{name} refused** by the controller: {reason}")
        self.reply.content = "\n\n".join(lines) if lines else "nothing edited"
        return lines

    def _follow(self, name: str, value) -> None:
        """A change made elsewhere (hic param set, another page): the field shows it."""
        item = self._fields.get(name)
        if item is None:
            return
        p, h = item
        text = self._text(p, value)
        self._shown[name] = text
        if h.value != text:
            h.value = text

    def frame(self) -> Frame | None:
        js, st = self.node.latest()
        if js is None:
            return None
        robot = self.robot
        idx = {n: i for i, n in enumerate(js.name)}
        if not all(n in idx for n in robot.joint_names):
            return None
        q = np.array([js.position[idx[n]] for n in robot.joint_names])
        t = js.header.stamp.sec + js.header.stamp.nanosec * 1e-9
        target = force = tau = tau_add = dX = dXt = None
        parts = {}
        Ke = None
        if st is not None and st.ee_error:
            dX = np.array(st.ee_error)
            rows = 2 if robot.task is Task.PLANAR else 3
            x_now = robot.frame_pose(q)[0]
            target = x_now[:rows] - dX[:rows]
            force = np.zeros(3)
            force[:min(3, len(st.f_ext))] = np.array(st.f_ext)[:3]
            tau, tau_add = np.array(st.tau), np.array(st.tau_add)
            parts = {k: float(np.linalg.norm(getattr(st, k))) for k in ("tau", "tau_effector", "tau_comp", "tau_add")}
            gains = self.node.gains(robot)
            if gains is not None:
                Me, Be, Ke = gains
                ts = st.header.stamp.sec + st.header.stamp.nanosec * 1e-9
                dt = 0.0 if self._last_t is None else ts - self._last_t
                if self._last_t is None or dt < 0:
                    self.tracker.reset()
                    dt = 0.0
                self._last_t = ts
                dXt = self.tracker.step(np.array(st.f_ext), dt if dt > 0 else 1e-3, Me, Be, Ke)
        marks = point_marks(robot, q, point_specs(self.node.values), st)
        return Frame(arm_pose(robot, q, target, force, tau, tau_add), q, t, Ke, dX, dXt, parts, marks)

    def run(self, stop: threading.Event | None = None, fps: float = FPS) -> None:
        print(f"hic view: live at http://{self.host}:{self.port}", flush=True)
        stop = stop or threading.Event()
        try:
            while not stop.is_set():
                # nothing to compute while nobody looks (no page open, no marker subscriber)
                if self.server.get_clients() or self.node.markers.get_subscription_count() > 0:
                    fr = self.frame()
                    if fr is not None:
                        self.page.draw([fr])
                        self.node.publish_markers(fr, self.robot)
                stop.wait(1.0 / fps)
        except KeyboardInterrupt:
            pass
        finally:
            self.server.stop()
            self.node.destroy_node()
            import rclpy

            rclpy.try_shutdown()


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def cmd_view(args: argparse.Namespace) -> int:
    import signal

    try:
        import viser  # noqa: F401
    except ImportError:
        print("hic view: viser is not installed (scripts/setup installs requirements.lock)")
        return 2
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):  # every way to end it stops the page cleanly
        signal.signal(sig, _interrupt)
    import os

    os.nice(NICE)  # a viewer never takes the CPU from the control loop on the same machine
    if args.bags:
        bags = [pathlib.Path(b) for b in args.bags]
        if len(bags) > 2:
            print("hic view: one or two bags (side by side)")
            return 2
        try:
            serve_bags(bags, args.host, args.port, fps=args.fps)
        except HicError as exc:
            print(exc)
            return 2
        return 0
    try:
        LiveView(args.host, args.port, args.controller, args.timeout).run(fps=args.fps)
    except HicError as exc:
        print(f"hic view: {exc}")
        return 2
    except KeyboardInterrupt:  # ended while it waited for the controller
        return 0
    return 0


def register(sub) -> None:
    p = sub.add_parser("view", help="watch and tune the arm in a browser (live, or bags with a timeline)")
    p.add_argument("bags", nargs="*", help="one or two bags; none: join the running system")
    p.add_argument("--port", type=int, default=8080)
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--controller", default="hic_controller", help="the controller node to watch and tune")
    p.add_argument("--timeout", type=float, default=30.0, help="[s] wait this long for the controller")
    p.add_argument("--fps", type=float, default=FPS, help="frames per second pushed to the page (a machine "
                   "without a GPU renders WebGL in software: lower it there)")
    p.set_defaults(func=cmd_view)
