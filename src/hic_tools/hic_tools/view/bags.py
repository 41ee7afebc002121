"""Bag mode of the view: recorded runs sampled by time on a timeline (play, pause, time, speed; two bags side
by side)."""


from __future__ import annotations

import pathlib
import threading
import time

import numpy as np

from hic_common.errors import HicError
from hic_common.model import Task
from hic_tools.view.scene import (
    Timeline,
    arm_pose,
    point_marks,
    point_specs,
    visual_meshes,
)

__all__ = ["BagSource", "serve_bags"]

from hic_tools.view.page import FPS, Frame, TankLevel, ViewPage


# ---------------------------------------------------------------------- bag mode
class BagSource:
    """One recorded run, sampled by time (states, and the controller's statuses by stamp)."""

    def __init__(self, bag: pathlib.Path) -> None:
        from hic_tools.bags.plot import load_run
        from hic_tools.bags.recorded import CONTROLLER_NODE, controller_keys

        self.key = (controller_keys(bag) or [CONTROLLER_NODE])[0]  # the controller node or the one-process loop
        self.run = run = load_run(bag, self.key)
        if run.robot is None:
            raise HicError(f"hic view: {bag}: no robot model in the bag ({run.note})")
        self.robot = run.robot
        self.meshes, self.meshes_note = visual_meshes(run.controller.description().urdf,
                                                      run.controller.package_dirs())
        self.scene = list(run.scene)  # the MuJoCo engine's objects ([]: the Pinocchio engine, or no snapshot)
        self.scene_notes = list(run.scene_notes)  # what of a scene_file is not drawn
        self.timeline = Timeline(run.t)
        order = [run.joint_names.index(n) for n in self.robot.joint_names]
        self.q = run.q[:, order]
        self._status = self._statuses(bag)
        self.contact_times, self._contacts = self._contact_points(bag)
        law = run.controller.law(self.robot) if run.controller is not None else None
        self._points = point_specs(run.controller.values_at(0)) if run.controller is not None else []
        self.Ke = None if law is None else law.gains.Ke
        self._target = None
        gains = run.controller.target_impedance(self.robot) if run.controller is not None else None
        from hic_tools.bags.plot import analytic

        self._target = analytic(run) if gains is not None else None

    def _statuses(self, bag: pathlib.Path) -> dict[float, object]:
        from hic_common.bag import read_messages
        from hic_common.msgutil import seconds
        from hic_tools.topics import status_topic

        out = {}
        for _topic, _ty, _t, m in read_messages(bag, [status_topic(self.key)]):
            if m.ee_error:
                out[round(seconds(m.header.stamp), 9)] = m
        return out

    def _contact_points(self, bag: pathlib.Path) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
        """The MuJoCo engine's contact points in the bag (the simulator's ``/contacts``, or the one-process loop's
        in its namespace): their stamps [s] and (points [m], forces [N]) each; none in a Pinocchio run."""
        from hic_common.bag import read_messages
        from hic_common.msgutil import contacts_arrays, seconds
        from hic_tools.topics import contacts_topics

        got = sorted(((seconds(m.header.stamp), contacts_arrays(m))
                      for *_rest, m in read_messages(bag, contacts_topics(self.key))),
                     key=lambda item: item[0])
        return np.array([t for t, _ in got]), [c for _, c in got]

    def contacts_at(self, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The contact points of the newest listing at or before ``t`` [s] (None: none recorded by then)."""
        k = int(np.searchsorted(self.contact_times, t + 1e-9, side="right")) - 1
        return self._contacts[k] if k >= 0 else None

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
        return Frame(arm_pose(self.robot, q, target, force, tau, tau_add), q, ts, self.Ke, dX, dXt, parts, marks,
                     TankLevel.of(st), self.contacts_at(ts))


def serve_bags(bags: list[pathlib.Path], host: str, port: int, stop: threading.Event | None = None,
               fps: float = FPS) -> None:
    import viser

    sources = [BagSource(b) for b in bags]
    server = viser.ViserServer(host=host, port=port, verbose=False)
    page = ViewPage(server, [(f"{b.name} ({s.run.mode})", s.robot) for b, s in zip(bags, sources, strict=True)],
                    [s.meshes for s in sources], [s.scene for s in sources])
    for b, s in zip(bags, sources, strict=True):
        if s.meshes_note:
            print(f"hic view: {b.name}: {s.meshes_note}: simple shapes", flush=True)
        for line in s.scene_notes:
            print(f"hic view: {b.name}: {line}", flush=True)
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
