"""The ``hic_recorder`` node's parameters (rclpy-free schema) and the topics it records by default."""

from __future__ import annotations

from hic_common.schema import Param, PType, Schema

__all__ = ["HIC_TOPICS", "RECORDER_SCHEMA", "topic_type", "optional", "split_key", "prefix", "status_topic",
           "contacts_topics", "point_input_topics"]

HIC_TOPICS = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/effort_controller/commands": "std_msgs/msg/Float64MultiArray",
    "/ft_sensor/wrench": "geometry_msgs/msg/WrenchStamped",
    "/external_wrench": "geometry_msgs/msg/WrenchStamped",
    "/hic_controller/status": "hic_msgs/msg/HicStatus",
    "/contacts": "hic_msgs/msg/Contacts",
    "/hic_controller/target_pose": "geometry_msgs/msg/PoseStamped",
    "/hic_controller/target_twist": "geometry_msgs/msg/TwistStamped",
    "/hic_controller/joint_targets": "sensor_msgs/msg/JointState",
    "/hic_controller/wrench_feedforward": "geometry_msgs/msg/WrenchStamped",
    "/parameter_events": "rcl_interfaces/msg/ParameterEvent",
    "/robot_description": "std_msgs/msg/String",
}
"""Every topic of a hic system and its type: what a recorder takes by default."""

RECORDER_LOST_EXIT = 4  # hic_recorder's exit code when a recorded topic lost samples (hic run then fails the run)

RECORDER_SCHEMA = Schema("hic_recorder", (
    Param("output", PType.STRING, "", "", "Bag folder to create (must not exist or be empty)", read_only=True,
          default_doc="(required)"),
    Param("topics", PType.STRING_ARRAY, list(HIC_TOPICS), "", "Topics to record ([] = the hic topics); others are "
          "typed by discovery", read_only=True),
    Param("chunk_size", PType.INT, 256 * 1024, "B", "MCAP chunk size", min=1024, max=1 << 30, read_only=True),
    Param("compression", PType.STRING, "zstd", "", "Chunk compression", choices=("zstd", "lz4", "none"),
          read_only=True),
    Param("log_time", PType.STRING, "header", "", "Log time of a message: header = its header stamp (or, for types "
          "without one, the latest /clock seen, or the latest header stamp where no /clock is recorded), i.e. sim "
          "time; receipt = the node clock on arrival",
          choices=("header", "receipt"), read_only=True),
    Param("snapshot_nodes", PType.STRING_ARRAY, ["hic_controller"], "", "Nodes whose parameters are stored in the bag "
          "(MCAP metadata 'ros_parameters/<node>') before recording starts; live changes come from "
          "/parameter_events", read_only=True),
    Param("snapshot_timeout", PType.DOUBLE, 10.0, "s", "Give up waiting for a snapshot node after this long", min=0.0,
          max=600.0, read_only=True),
    Param("from_first_topics", PType.STRING_ARRAY, [], "", "Recorded topics whose publisher starts publishing after "
          "the recorder is there (hic run: the simulator's and the controllers' outputs): a first sample received "
          "later than the publisher's first (its sequence number 1) counts as lost, and says so", read_only=True),
))


OPTIONAL_TOPICS = ("/hic_controller/target_pose", "/hic_controller/target_twist", "/hic_controller/joint_targets",
                   "/hic_controller/wrench_feedforward", "/contacts")
"""Topics nobody may publish: the recorder does not wait for a publisher of these (or their namespaced copies)."""


def topic_type(topic: str) -> str | None:
    """The type of a hic topic, namespaced ones too (``/left_arm/ft_sensor/wrench``); None if not one."""
    if topic in HIC_TOPICS:
        return HIC_TOPICS[topic]
    for name, type_name in HIC_TOPICS.items():
        if name.count("/") > 1 and topic.endswith(name):
            return type_name
    return None


def optional(topic: str) -> bool:
    return any(topic.endswith(name) for name in OPTIONAL_TOPICS)


def split_key(key: str) -> tuple[str, str]:
    """A node's key, ``[/]NS/NAME`` or ``NAME`` (a config section, a ``-p`` target, a bag's parameter
    record), as (namespace, node name)."""
    ns, _, name = key.strip("/").rpartition("/")
    return ns, name


def prefix(key: str) -> str:
    """'' or '/NS': what a node's relative topics are prefixed with."""
    ns = split_key(key)[0]
    return f"/{ns}" if ns else ""


def status_topic(key: str) -> str:
    """The HicStatus topic of a controller (``/hic_controller/status``, ``/left_arm/hic_controller/status``)."""
    return f"/{key.strip('/')}/status"


def contacts_topics(key: str) -> list[str]:
    """Where a controller's MuJoCo contact points come on (hic_msgs/Contacts): the one-process loop's, in the
    controller's namespace, then the simulator node's ``/contacts`` (one topic when the controller has none)."""
    return list(dict.fromkeys([f"{prefix(key)}/contacts", "/contacts"]))


def point_input_topics(key: str, values: dict) -> list[str]:
    """The topics a controller's impedance points read (its parameters ``points``, ``point_force_source``,
    ``point_wrench_topics``, ``point_frames``), resolved in its namespace: one wrench topic per point, or its
    external joint torques; [] without points."""
    if not values.get("points"):
        return []
    ns = prefix(key)
    if values.get("point_force_source", "wrench") == "joint_torques":
        return [f"{ns}/external_joint_torques"]
    topics = list(values.get("point_wrench_topics") or []) or [f"ft_sensor/{f}/wrench"
                                                              for f in values.get("point_frames") or []]
    return [t if t.startswith("/") else f"{ns}/{t}" for t in topics]
