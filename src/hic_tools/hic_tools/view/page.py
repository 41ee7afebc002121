"""The view's page (viser): the arm, the target, the force, the stiffness ellipsoid, the null-space colours and
the plots, drawn from one :class:`Frame` per arm."""


from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np

from hic_common.model import RobotModel
from hic_tools.view.scene import (
    ELLIPSOID_SCALE,
    FORCE_SCALE,
    ArmPose,
    PointMark,
    VisualMesh,
    frame_placements,
    stiffness_ellipsoid,
)

__all__ = ["Frame", "ViewPage", "FPS", "NICE", "ARM_SPACING", "contact_arrows"]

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


def contact_arrows(positions: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """The contact forces as the page draws them: (n, 2, 3) arrows [m], each ending at its contact point, its
    length the force on the arm [N] × :data:`FORCE_SCALE` (pointing the way the object pushes)."""
    p = np.asarray(positions, dtype=float).reshape(-1, 3)
    f = np.asarray(forces, dtype=float).reshape(-1, 3)
    return np.stack([p - f * FORCE_SCALE, p], axis=1)


CONTACT_COLOR = (255, 150, 0)  # the contact points' forces (the hand's sensor reading: red)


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
    tank: TankLevel | None = None  # the passivity tank (None: passivity none, or no status yet)
    contacts: tuple[np.ndarray, np.ndarray] | None = None  # the arm's contact points [m] and forces on it [N]


@dataclass(frozen=True)
class TankLevel:
    """The passivity tank in one status: its two energies [J], the two scales, whether it scaled this cycle."""

    energy: float
    subtask_energy: float
    scale: float
    subtask_scale: float
    acting: bool

    @classmethod
    def of(cls, status) -> TankLevel | None:
        """From a HicStatus (None when it has no tank: its energies are NaN, or a bag older than the tank)."""
        if status is None or not np.isfinite(getattr(status, "tank_energy", np.nan)):
            return None
        return cls(float(status.tank_energy), float(status.tank_subtask_energy), float(status.tank_scale),
                   float(status.tank_subtask_scale), bool(status.tank_acting))

    def text(self) -> str:
        line = f"T {self.energy:.2f} J, sub-task T_a {self.subtask_energy:.2f} J"
        return line + (f", SCALING: shaping x{self.scale:.2f}, sub-task x{self.subtask_scale:.2f}" if self.acting
                       else ", not scaling")


class ViewPage:
    """The page: one arm per source, the state line, plots, and (live) the tuning panel."""

    def __init__(self, server, robots: list[tuple[str, RobotModel]],
                 meshes: list[list[VisualMesh]] | None = None, scenes: list[list] | None = None) -> None:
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
        self.scene_nodes = []  # the simulator's objects drawn (viser handles), every arm's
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
            for obj in (scenes[i] if scenes else None) or []:
                self.scene_nodes.append(_add_object(sc, f"{root}/scene/{obj.name}", obj))
            # the contact points' forces (the MuJoCo engine's contacts): made at the first frame that has any
            self.arms.append(dict(robot=robot, links=links, joints=joints, ee=ee, target=target, force=force,
                                  ell=ell, visuals=visuals, mesh_nodes=mesh_nodes,
                                  mesh_frames=[vm.frame for vm in visuals], root=root, points={}, contacts=None))
        self.state = gui.add_markdown("state: waiting for the first state", order=0)
        self.points_text = None  # a line per arm with impedance points, made at the first one
        self.tank_text = None  # the passivity tank's levels, made at the first status that has one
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
            tanks = [fr.tank.text() for fr in frames if fr is not None and fr.tank is not None]
            if tanks:
                if self.tank_text is None:
                    self.tank_text = self.server.gui.add_markdown("", order=0.2)
                self.tank_text.content = "passivity tank: " + " | ".join(tanks)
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
        self._draw_contacts(arm, fr.contacts)

    def _draw_contacts(self, arm: dict, contacts: tuple[np.ndarray, np.ndarray] | None) -> None:
        """The contact points' forces as orange arrows ending at the points (hidden while nothing touches)."""
        n = 0 if contacts is None else len(contacts[0])
        node = arm["contacts"]
        if n == 0:
            if node is not None:
                node.visible = False
            return
        arrows = contact_arrows(*contacts)
        if node is None:
            arm["contacts"] = self.server.scene.add_arrows(f"{arm['root']}/contacts", arrows, CONTACT_COLOR,
                                                           shaft_radius=0.003, head_radius=0.008, head_length=0.015)
            return
        node.points = arrows
        node.visible = True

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


SCENE_COLOR = (170, 150, 120)  # the world's objects: a table's wood, seen through


def _add_object(sc, name: str, obj):
    """One object of the simulator's scene (:class:`hic_sim.scene.SceneObject`) where the arm touches it; a plane
    as a 2 cm slab under its surface (2 m square when infinite)."""
    from hic_sim.scene import rpy_matrix

    R = rpy_matrix(obj.rpy)
    pos = np.asarray(obj.position, dtype=float)
    if obj.shape == "box":
        return sc.add_box(name, SCENE_COLOR, tuple(2.0 * np.asarray(obj.size)), wxyz=_wxyz(R),
                          position=tuple(pos), opacity=0.6)
    if obj.shape == "sphere":
        return sc.add_icosphere(name, radius=obj.size[0], color=SCENE_COLOR, position=tuple(pos), opacity=0.6)
    if obj.shape == "cylinder":
        import trimesh

        m = trimesh.creation.cylinder(radius=obj.size[0], height=2.0 * obj.size[1], sections=32)
        return sc.add_mesh_simple(name, np.asarray(m.vertices, dtype=np.float32),
                                  np.asarray(m.faces, dtype=np.uint32), color=SCENE_COLOR, wxyz=_wxyz(R),
                                  position=tuple(pos), opacity=0.6)
    half = obj.size if obj.size else (1.0, 1.0)  # a plane: its normal is its z
    return sc.add_box(name, SCENE_COLOR, (2.0 * half[0], 2.0 * half[1], 0.02), wxyz=_wxyz(R),
                      position=tuple(pos - R[:, 2] * 0.01), opacity=0.6)
