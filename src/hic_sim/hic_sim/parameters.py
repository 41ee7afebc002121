"""The parameters of the ``hic_sim`` and ``hic_disturbance`` nodes (rclpy-free schemas)."""

from __future__ import annotations

from hic_common.robot_source import ROBOT_PARAMS
from hic_common.schema import Param, PType, Schema

from .disturbance import PROFILES
from .dynamics import INTEGRATORS
from .mujoco_engine import MUJOCO_INTEGRATORS

__all__ = ["SIM_SCHEMA", "DISTURBANCE_SCHEMA"]

SIM_SCHEMA = Schema("hic_sim", (
    *(p for p in ROBOT_PARAMS if p.name != "task"),
    Param("initial_positions", PType.DOUBLE_ARRAY, [], "rad", "theta(0), one per joint in joints (/joint_states) "
          "order", size="0|nv", read_only=True, default_doc="[] = the robot's default posture (URDF: zeros)"),
    Param("initial_positions_by_name", PType.DOUBLE_MAP, {}, "rad", "theta(0) of single joints by name "
          "(initial_positions_by_name.<joint>: value), over initial_positions", read_only=True,
          default_doc="{} = none"),
    Param("effort_groups", PType.STRING_ARRAY, [], "", "Namespaces of the effort command groups: each takes "
          "/<ns>/effort_controller/commands for its group_joints, publishes /<ns>/ft_sensor/wrench at its "
          "group_ee_frames and takes /<ns>/external_wrench (two JointGroupEffortControllers, one per arm)",
          read_only=True, default_doc="[] = one group of every joint on /effort_controller/commands"),
    Param("group_joints", PType.STRING_ARRAY_MAP, {}, "", "Each group's joints in its command's order "
          "(group_joints.<ns>: [...])", read_only=True, default_doc="{}"),
    Param("group_ee_frames", PType.STRING_MAP, {}, "", "Each group's end-effector frame: its F/T sensor and where "
          "its /<ns>/external_wrench acts by default (group_ee_frames.<ns>: frame)", read_only=True,
          default_doc="{} = the tip of the group's chain"),
    Param("wrench_topics", PType.STRING_ARRAY, [], "", "More external-wrench topics (geometry_msgs/WrenchStamped, "
          "world frame), each wrench acting at the robot frame its header.frame_id names: a second disturbance "
          "pushing at the elbow (hic_disturbance in a namespace with apply_frame); lockstep waits for them as for "
          "/external_wrench", read_only=True, default_doc="[] = none"),
    Param("ft_frames", PType.STRING_ARRAY, [], "", "Frames with an ideal F/T sensor: ft_sensor/<frame>/wrench "
          "(world frame) stamped t_k carries the external wrench acting at that frame over step k, published "
          "before the state (what a controller's impedance point at a link reads: point_force_source wrench); "
          "with effort_groups in the namespace of the arm carrying the frame: /<ns>/ft_sensor/<frame>/wrench",
          read_only=True, default_doc="[] = none"),
    Param("publish_external_torques", PType.BOOL, False, "", "Publish external_joint_torques (sensor_msgs/"
          "JointState, effort = sum of J_f^T F_f over every external wrench [N·m], by joint name) stamped t_k "
          "before the state: what a torque-sensing arm (a Franka) estimates (point_force_source joint_torques); "
          "with effort_groups also /<ns>/external_joint_torques per arm (its joints)", read_only=True),
    Param("dt", PType.DOUBLE, 0.001, "s", "Integration and publishing period", min=1e-5, max=0.1, read_only=True),
    Param("integrator", PType.STRING, "rk4", "", "rk4 or semi-implicit euler", choices=INTEGRATORS),
    Param("substeps", PType.INT, 1, "", "Integrator substeps per dt", min=1, max=1000),
    Param("engine", PType.STRING, "pinocchio", "", "The dynamics: pinocchio (ABA, no contact: the paper's system) "
          "or mujoco (MuJoCo compiles the same URDF; the arm touches scene_objects and its F/T sensors feel it)",
          choices=("pinocchio", "mujoco"), read_only=True),
    Param("mujoco_integrator", PType.STRING, "implicitfast", "", "engine mujoco: MuJoCo's integrator "
          "(implicitfast for stiff contact; rk4 is the Pinocchio engine's)", choices=MUJOCO_INTEGRATORS,
          read_only=True),
    Param("scene_objects", PType.STRING_ARRAY, [], "", "engine mujoco: the objects the arm can touch, each a YAML "
          "mapping \"{name: table, shape: box, position: [0.5, 0, 0.2], size: [0.3, 0.3, 0.02], friction: 0.8}\" "
          "(shapes plane, box, sphere, cylinder; position [m], rpy [rad], size [m] half-extents, contact_time [s], "
          "contact_damping: docs/contact.md)", read_only=True, default_doc="[] = none"),
    Param("scene_file", PType.STRING, "", "", "engine mujoco: an MJCF file whose bodies and geoms join the scene "
          "beside scene_objects (meshes and anything else MuJoCo reads; a path or package://PKG/REL), fixed to the "
          "world (a body with a joint is refused); its geoms touch the arm with their own friction, solref and "
          "solimp and are named scene/<name>", read_only=True, default_doc="'' = none"),
    Param("self_collision", PType.BOOL, False, "", "engine mujoco: the arm's links collide with each other too "
          "(never a link with its parent)", read_only=True),
    Param("contacts_every", PType.INT, 10, "", "engine mujoco: publish the arm's contact points on contacts "
          "(hic_msgs/Contacts: the link, the object, the point [m], the force on the link [N]) every this many steps, "
          "stamped with the state they are of (what hic view draws); 0 = never", min=0, max=1000000,
          read_only=True),
    Param("clock_mode", PType.STRING, "lockstep", "", "lockstep (deterministic) or realtime (wall-clock pacing)",
          choices=("lockstep", "realtime"), read_only=True),
    Param("duration", PType.DOUBLE, 0.0, "s", "Sim time after which the node exits (0 = run for ever)", min=0.0,
          max=1e9),
    Param("wait_for_wrench", PType.STRING, "auto", "", "lockstep: wait for /external_wrench stamped t_k (auto = while "
          "a publisher is matched; always = also start only once one is: what hic run sets with a disturbance)",
          choices=("auto", "always", "never")),
    Param("wrench_noise", PType.DOUBLE, 0.0, "N", "Std. dev. of Gaussian noise on /ft_sensor/wrench", min=0.0,
          max=1e3),
    Param("noise_seed", PType.INT, 0, "", "Seed of the wrench noise", min=0, max=2**31 - 1),
    Param("max_joint_velocity", PType.DOUBLE, 100.0, "rad/s", "Runaway: stop above this joint speed", min=0.01,
          max=1e5),
    Param("start_subscribers", PType.INT, 1, "", "Start once /joint_states has this many subscribers "
          "(the controllers, plus any recorder that must see step 0)", min=0, max=100),
    Param("start_wrench_publishers", PType.INT, 0, "", "Start once this many external-wrench topics have a "
          "publisher (hic run sets it to the number of disturbances)", min=0, max=100),
    Param("start_nodes", PType.STRING_ARRAY, [], "", "Start once these nodes are in the ROS graph too (e.g. a "
          "monitor: discovered before step 0, not in the middle of a realtime run)", read_only=True,
          default_doc="[] = none"),
    Param("start_delay", PType.DOUBLE, 0.0, "s", "Extra wall time to wait once the subscribers are there "
          "(lets every endpoint of a recorder match before step 0)", min=0.0, max=60.0),
    Param("realtime_priority", PType.INT, 50, "", "realtime: SCHED_FIFO priority of the stepping thread, as "
          "ros2_control's update loop takes (0 = normal scheduling; refused without CAP_SYS_NICE: a warning)",
          min=0, max=99, read_only=True),
    Param("realtime_cpu_latency", PType.INT, 0, "us", "realtime: hold /dev/cpu_dma_latency at this while running "
          "(the CPUs then do not idle deeply between 1 ms cycles, and a cycle after a halt is not slower); "
          "-1 = leave the machine as it is; root only (else a warning)", min=-1, max=10000, read_only=True),
    Param("paused", PType.BOOL, False, "", "Hold the simulation (live: scripts/hic param set hic_sim paused true): "
          "lockstep takes the command for the current state and steps on it once resumed; realtime holds the "
          "state (sim time stops). A controller on the wall clock sees its input go stale, one on sim time does not"),
    Param("resend_after", PType.DOUBLE, 1.0, "s", "lockstep: re-send the state if no command came for this long "
          "(wall)", min=0.01, max=60.0),
))

DISTURBANCE_SCHEMA = Schema("hic_disturbance", (
    Param("profile", PType.STRING, "step", "", "Shape of F(t)", choices=PROFILES),
    Param("force", PType.DOUBLE_ARRAY, [0.0, 0.0, 0.0], "N", "Force amplitude, world frame [fx, fy, fz]", size="3"),
    Param("torque", PType.DOUBLE_ARRAY, [0.0, 0.0, 0.0], "N·m", "Torque amplitude, world frame [nx, ny, nz]",
          size="3"),
    Param("start_time", PType.DOUBLE, 0.0, "s", "When the profile starts (sim time)", min=0.0, max=1e9),
    Param("duration", PType.DOUBLE, 0.0, "s", "Length of a pulse or ramp (sine: 0 = for ever)", min=0.0, max=1e9),
    Param("frequency", PType.DOUBLE, 1.0, "Hz", "Sine frequency", min=0.0, max=1e4),
    Param("impulse_width", PType.DOUBLE, 0.001, "s", "Width of an impulse (one sim step)", min=1e-6, max=10.0),
    Param("frame_id", PType.STRING, "world", "", "header.frame_id of the published wrench (the frame it is "
          "expressed in: world)"),
    Param("apply_frame", PType.STRING, "", "", "The robot frame the wrench acts at, sent as header.frame_id "
          "(the sim reads it so)", default_doc="'' = the end-effector (frame_id as given)"),
    Param("time_source", PType.STRING, "clock", "", "clock: answer every /clock tick (its own reliable subscription: "
          "use_sim_time is not needed); wall: publish F(now) at rate on the node clock", choices=("clock", "wall"),
          read_only=True),
    Param("rate", PType.DOUBLE, 1000.0, "Hz", "Publishing rate with time_source wall", min=0.1, max=1e5),
    Param("preview", PType.DOUBLE, 0.001, "s", "The simulator's dt: on each /clock tick t also publish "
          "F(t + j preview), j = 1 .. preview_steps, so a lockstep step does not wait for its wrench (0 = only F(t))",
          min=0.0, max=10.0),
    Param("preview_steps", PType.INT, 2, "", "How many steps ahead the preview reaches (0 = only F(t))", min=0,
          max=1000),
))

FR3_HOME = (0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785)  # [rad] franky-sim's default start posture of the FR3

FRANKA_SIM_SCHEMA = Schema("hic_franka_sim", (
    Param("address", PType.STRING, "127.0.0.2", "", "The loopback address the simulated robot answers on (what "
          "libfranka's robot_ip names: its TCP port 1337 and the UDP state stream)", read_only=True),
    Param("initial_positions", PType.DOUBLE_ARRAY, FR3_HOME, "rad", "The FR3's 7 joint positions at start",
          size="7", read_only=True),
    Param("apply_offset", PType.DOUBLE_ARRAY, (0.0, 0.0, 0.1034), "m", "Where external_wrench acts: this point of "
          "the hand body (its frame, fr3_hand's), e.g. the controller's end-effector; the wrench's moment is "
          "taken about it", size="3", read_only=True),
    Param("realtime", PType.BOOL, True, "", "Step the simulation at 1 kHz on the wall clock, as a robot does "
          "(false: as fast as it goes, for a client that paces itself)", read_only=True),
    Param("start_wrench_publishers", PType.INT, 0, "", "Say it is ready (so a client connects and its loop starts) "
          "only once this many external_wrench publishers are matched: a disturbance's first push is not lost to "
          "discovery (hic run sets it); waits at most 30 s, then says so", min=0, max=100, read_only=True),
    Param("joint_friction", PType.BOOL, True, "", "The FR3 model's joint friction (MuJoCo frictionloss, up to "
          "1.1 N·m per joint, as a real arm has); false = none, to see the controller apart from it",
          read_only=True),
))
"""``hic_franka_sim``: franky-sim's MuJoCo FR3 behind the libfranka protocol, the disturbance's wrench on it."""
