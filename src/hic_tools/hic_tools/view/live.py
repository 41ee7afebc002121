"""Live mode of the view: joins a running system (the view's node), the page and the tuning panel."""


from __future__ import annotations

import threading

import numpy as np

from hic_common.model import Task
from hic_common.msgutil import contacts_arrays
from hic_tools.view.scene import (
    TargetTracker,
    arm_pose,
    field_text,
    parse_field,
    point_marks,
    point_specs,
    tunable,
    visual_meshes,
)

__all__ = ["LiveView"]

from hic_tools.view.page import FPS, Frame, TankLevel, ViewPage


# ---------------------------------------------------------------------- live mode
class LiveView:
    """Joins a running system: the view's rclpy node, the page, the tuning panel."""

    def __init__(self, host: str, port: int, controller: str = "hic_controller", timeout: float = 30.0) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        from hic_tools.view.node import HicViewNode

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
        from hic_sim.mujoco_engine import scene_of

        # the MuJoCo engine's objects: the simulator's, or the one-process loop's own (it steps the engine)
        scene, notes = scene_of(self.node.simulator_values() or self.node.values)
        for line in notes:
            print(f"hic view: {line}", flush=True)
        self.page = ViewPage(self.server, [(f"/{controller}", robot)], [meshes], [scene])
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
        touching = self.node.latest_contacts()
        return Frame(arm_pose(robot, q, target, force, tau, tau_add), q, t, Ke, dX, dXt, parts, marks,
                     TankLevel.of(st), None if touching is None else contacts_arrays(touching))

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
