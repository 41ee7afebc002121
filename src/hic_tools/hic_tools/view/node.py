"""The web view's rclpy node: reads the running system without slowing it, tunes the controller through its
standard parameter services, publishes RViz/Foxglove markers. Messages in, plain values out (``hic_tools.view.command``
draws them)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from hic_common.errors import HicError
from hic_common.model import RobotModel

__all__ = ["HicViewNode", "VIEW_QOS", "MARKERS_TOPIC"]

# best effort, newest only: a reliable reader that falls behind could hold a reliable writer's history; this one
# takes what arrives and never asks for a re-send
VIEW_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)
MARKERS_TOPIC = "markers"  # relative to the controller: /hic_controller/markers
MARKERS_PERIOD = 0.1  # [s] markers are for a human: 10 Hz


class HicViewNode(Node):
    """Subscribes /joint_states and <controller>/status (best effort), /parameter_events; parameter clients."""

    def __init__(self, controller: str = "hic_controller") -> None:
        super().__init__("hic_view")
        from rcl_interfaces.msg import ParameterEvent
        from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
        from sensor_msgs.msg import JointState
        from visualization_msgs.msg import MarkerArray

        from hic_msgs.msg import HicStatus

        self.controller = controller.strip("/")
        self._js = None
        self._status = None
        self._contacts = None  # the newest hic_msgs/Contacts (the MuJoCo engine's; None: none came)
        self._lock = threading.Lock()
        self.values: dict[str, Any] = {}
        self.on_parameter_change: Callable[[str, Any], None] | None = None
        self._gains_cache: tuple | None = None
        self._gains_key: tuple | None = None
        self._types = (JointState, HicStatus)
        from hic_msgs.msg import Contacts
        from hic_tools.topics import contacts_topics

        # the contact points: the simulator's (/contacts) or the one-process loop's, in its namespace
        for topic in contacts_topics(self.controller):
            self.create_subscription(Contacts, topic, self._on_contacts, VIEW_QOS)
        self.create_subscription(ParameterEvent, "/parameter_events", self._on_event, 100)
        self._get = self.create_client(GetParameters, f"/{self.controller}/get_parameters")
        self._list = self.create_client(ListParameters, f"/{self.controller}/list_parameters")
        self._set = self.create_client(SetParameters, f"/{self.controller}/set_parameters")
        self.markers = self.create_publisher(MarkerArray, f"/{self.controller}/{MARKERS_TOPIC}", 10)
        self._urdf: str | None = None
        self._last_markers = 0.0

    # ------------------------------------------------------------------ inputs
    def _on_view(self, m) -> None:
        if not m.position or list(m.joint_names) == []:
            return
        from sensor_msgs.msg import JointState

        js = JointState(name=list(m.joint_names), position=list(m.position))
        js.header = m.header
        with self._lock:
            self._js, self._status = js, m

    def subscribe_inputs(self) -> str:
        """The controller's decimated status (its ``view_every``, with θ): nothing on the loop's 1 kHz topics.
        A controller with view_every 0 (or without it) is read on /joint_states and its status. Returns which."""
        JointState, HicStatus = self._types
        if self.values.get("view_every"):
            self.create_subscription(HicStatus, f"/{self.controller}/status_view", self._on_view, VIEW_QOS)
            return f"/{self.controller}/status_view (every {self.values['view_every']} cycles)"
        self.create_subscription(JointState, "/joint_states", self._on_js, VIEW_QOS)
        self.create_subscription(HicStatus, f"/{self.controller}/status", self._on_status, VIEW_QOS)
        return f"/joint_states and /{self.controller}/status (the controller's view_every is 0: every sample)"

    def _on_js(self, m) -> None:
        with self._lock:
            self._js = m

    def _on_status(self, m) -> None:
        with self._lock:
            self._status = m

    def _on_contacts(self, m) -> None:
        with self._lock:
            self._contacts = m

    def latest(self):
        with self._lock:
            return self._js, self._status

    def latest_contacts(self):
        """The newest contact points (hic_msgs/Contacts), or None."""
        with self._lock:
            return self._contacts

    def _on_event(self, msg) -> None:
        if msg.node.strip("/") != self.controller:
            return
        from rclpy.parameter import parameter_value_to_python

        for p in (*msg.new_parameters, *msg.changed_parameters):
            value = parameter_value_to_python(p.value)
            self.values[p.name] = value
            if self.on_parameter_change is not None:
                self.on_parameter_change(p.name, value)

    # ------------------------------------------------------------------ the controller
    def _call(self, client, request, timeout: float):
        """A service call from a thread other than the executor's (which delivers the answer)."""
        if not client.wait_for_service(timeout_sec=timeout):
            raise HicError(f"the controller /{self.controller} is not running (no {client.srv_name} service within "
                           f"{timeout:g} s): start the system first (scripts/hic run CONFIG), or name it "
                           "with --controller")
        future = client.call_async(request)
        end = time.monotonic() + timeout
        while not future.done() and time.monotonic() < end:
            time.sleep(0.005)
        if not future.done():
            raise HicError(f"{client.srv_name} did not answer within {timeout:g} s")
        return future.result()

    def fetch_values(self, timeout: float = 30.0) -> dict[str, Any]:
        from rcl_interfaces.srv import GetParameters, ListParameters
        from rclpy.parameter import parameter_value_to_python

        names = list(self._call(self._list, ListParameters.Request(), timeout).result.names)
        answers = self._call(self._get, GetParameters.Request(names=names), timeout).values
        self.values = {n: parameter_value_to_python(v) for n, v in zip(names, answers, strict=True)}
        return self.values

    def simulator_values(self, timeout: float = 2.0) -> dict[str, Any]:
        """The simulator's ``engine``, ``scene_objects`` and ``scene_file`` ({} when no /hic_sim answers: a real
        robot)."""
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        client = self.create_client(GetParameters, "/hic_sim/get_parameters")
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                return {}
            names = ["engine", "scene_objects", "scene_file"]
            answers = self._call(client, GetParameters.Request(names=names), timeout).values
            return {n: parameter_value_to_python(v) for n, v in zip(names, answers, strict=False)}
        except HicError:
            return {}
        finally:
            self.destroy_client(client)

    def robot_model(self, timeout: float = 30.0) -> tuple[RobotModel, object, list[str]]:
        """The controller's robot, from its own parameters (``robot``, ``robot_description``, ``joints``, ...),
        or from ``/robot_description`` when it reads its robot there; with its description (the URDF) and where
        its meshes are looked for."""
        from hic_tools.bags.recorded import RecordedController

        values = self.fetch_values(timeout)
        urdf = None
        if not values.get("robot") and not values.get("robot_description") and not values.get(
                "robot_description_file"):
            urdf = self._robot_description(timeout)
        rec = RecordedController(values, [], self.controller, urdf)
        desc = rec.description()
        from hic_common.model import build_robot

        return build_robot(desc), desc, rec.package_dirs()

    def _robot_description(self, timeout: float) -> str:
        from std_msgs.msg import String

        from hic_common.qos import LATCHED
        from hic_common.robot_source import ROBOT_DESCRIPTION_TOPIC

        got: list[str] = []
        sub = self.create_subscription(String, ROBOT_DESCRIPTION_TOPIC, lambda m: got.append(m.data), LATCHED)
        end = time.monotonic() + timeout
        while not got and time.monotonic() < end:
            time.sleep(0.01)
        self.destroy_subscription(sub)
        if not got:
            raise HicError(f"no {ROBOT_DESCRIPTION_TOPIC} within {timeout:g} s (the controller reads its robot there)")
        return got[0]

    def set_parameter(self, name: str, value, timeout: float = 10.0) -> tuple[bool, str]:
        """Set one controller parameter through its set_parameters service: (accepted, the node's reason)."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        try:
            msg = Parameter(name, value=value).to_parameter_msg()
        except (TypeError, ValueError) as exc:
            return False, str(exc)
        try:
            res = self._call(self._set, SetParameters.Request(parameters=[msg]), timeout)
        except HicError as exc:
            return False, str(exc)
        r = res.results[0]
        if r.successful:
            self.values[name] = value
        return bool(r.successful), r.reason

    def gains(self, robot: RobotModel):
        """(Me, Be, Ke) matrices in force (the controller's own recipe from its parameters), cached."""
        from hic_controller.gain_matrix import GAINS, as_gain_matrix
        from hic_controller.parameters import default_gains

        v = self.values
        task = [g for g in GAINS if g.space == "task"]  # Me, Be, Ke
        names = tuple(g.param for g in task)
        key = tuple(tuple(v.get(n) or ()) for n in names)
        if key != self._gains_key:
            defaults = default_gains(robot.name, robot.dim, robot.nv)
            try:
                mats = tuple(as_gain_matrix(g.param, list(v.get(g.param) or defaults[g.param]), robot.dim, g.definite)
                             for g in task)
            except HicError:
                mats = None
            self._gains_key, self._gains_cache = key, mats
        return self._gains_cache

    # ------------------------------------------------------------------ markers
    def publish_markers(self, frame, robot: RobotModel) -> None:
        """/hic_controller/markers (frame ``world``): the stiffness ellipsoid, the force arrow, the target; per
        impedance point (namespace ``hic/point/<name>``) its target and the force on it."""
        now = time.monotonic()
        if now - self._last_markers < MARKERS_PERIOD:
            return
        self._last_markers = now
        from geometry_msgs.msg import Point
        from visualization_msgs.msg import Marker, MarkerArray

        from hic_tools.view.scene import ELLIPSOID_SCALE, FORCE_SCALE, stiffness_ellipsoid

        pose = frame.pose
        tip = pose.points[-1]
        out = MarkerArray()
        stamp = self.get_clock().now().to_msg()

        def marker(mid: int, kind: int) -> Marker:
            m = Marker()
            m.header.frame_id = "world"
            m.header.stamp = stamp
            m.ns = "hic"
            m.id = mid
            m.type = kind
            m.action = Marker.ADD
            m.pose.orientation.w = 1.0
            return m

        def segment(a, b) -> list:
            """An arrow from a to b [m]."""
            return [Point(x=float(a[0]), y=float(a[1]), z=float(a[2])), Point(x=float(b[0]), y=float(b[1]),
                                                                              z=float(b[2]))]

        if frame.Ke is not None:
            import pinocchio as pin

            radii, V = stiffness_ellipsoid(frame.Ke, robot.task)
            m = marker(0, Marker.SPHERE)
            m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(x) for x in tip)
            qt = pin.Quaternion(V)
            m.pose.orientation.w, m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z = (
                float(qt.w), float(qt.x), float(qt.y), float(qt.z))
            m.scale.x, m.scale.y, m.scale.z = (float(2 * r) for r in radii)
            m.color.r, m.color.g, m.color.b, m.color.a = 0.15, 0.8, 0.45, 0.35
            out.markers.append(m)
        m = marker(1, Marker.ARROW)
        start = tip - pose.force * FORCE_SCALE
        m.points = segment(start, tip)
        m.scale.x, m.scale.y, m.scale.z = 0.01, 0.025, 0.04
        m.color.r, m.color.a = 0.9, 1.0
        out.markers.append(m)
        if pose.target is not None:
            m = marker(2, Marker.SPHERE)
            m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(x) for x in pose.target)
            m.scale.x = m.scale.y = m.scale.z = 0.3 * ELLIPSOID_SCALE
            m.color.b, m.color.g, m.color.a = 1.0, 0.6, 0.9
            out.markers.append(m)
        for i, pm in enumerate(frame.points):  # each impedance point: its target, the force on it
            m = marker(10 + 2 * i, Marker.SPHERE)
            m.ns = f"hic/point/{pm.name}"
            m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(x) for x in pm.target)
            m.scale.x = m.scale.y = m.scale.z = 0.2 * ELLIPSOID_SCALE
            m.color.r, m.color.b, m.color.a = 0.6, 0.8, 0.9
            out.markers.append(m)
            m = marker(11 + 2 * i, Marker.ARROW)
            m.ns = f"hic/point/{pm.name}"
            start = pm.position - pm.force * FORCE_SCALE
            m.points = segment(start, pm.position)
            m.scale.x, m.scale.y, m.scale.z = 0.008, 0.02, 0.03
            m.color.r, m.color.a = 0.9, 1.0
            out.markers.append(m)
        self.markers.publish(out)
