"""The ``hic_controller`` node's parameters (rclpy-free): the schema, per-robot defaults, the law they build.

Gains are a diagonal (n values) or a full row-major matrix (n² values) each, n = l (task
dimension, ``dim``) for the end-effector and m (joints, ``nv``) for the sub-task; the set is
validated as a whole by :func:`build_law` (Me, W positive definite; the others semi-definite).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from hic_common.errors import ConfigError
from hic_common.model import RobotModel, Task
from hic_common.robot_source import ROBOT_PARAMS
from hic_common.schema import Param, ParamValues, PType, Schema

from .brake import SAFE_STOPS, LoopLag, SafeStopBrake
from .controller import HicController, SafetyOptions
from .cycle import STALE_ACTIONS
from .friction import FrictionCompensation
from .gain_matrix import GAINS
from .law import PAPER_GAINS, HicGains, HicLaw, HicOptions, Reference
from .points import ImpedancePoint, point_task
from .safety import JointLimitGuard, WrenchConditioner
from .sampling import check_law
from .schedule import TargetSchedule, parse_schedule
from .tank import PASSIVITY_MODES, TankOptions, compile_split

__all__ = ["SCHEMA", "GAIN_PARAMS", "SAFETY_PARAMS", "POINT_PARAMS", "build_points", "default_gains", "sizes_of",
           "build_law", "checked_law", "build_safety", "build_controller", "warm_up"]

GAIN_PARAMS = {g.param: g.field for g in GAINS}  # parameter name -> HicGains field (gain_matrix.GAINS)
"""Parameter name → :class:`~hic_controller.law.HicGains` field."""

_ROBOT_GAINS = "per robot: the paper's for planar4"
_GAINS = (  # name, unit, description, size symbol: l = dim task coordinates, m = nv joints
    ("ee_inertia", "kg", "Me: diagonal (l values) or full row-major (l*l); positive definite", "dim"),
    ("ee_damping", "N·s/m", "Be: diagonal or full row-major; positive semi-definite", "dim"),
    ("ee_stiffness", "N/m", "Ke: diagonal or full row-major; positive semi-definite", "dim"),
    ("joint_inertia", "kg·m²", "Mj: diagonal (m values) or full row-major (m*m); positive semi-definite", "nv"),
    ("joint_damping", "N·m·s/rad", "Bj: diagonal or full row-major; positive semi-definite", "nv"),
    ("joint_stiffness", "N·m/rad", "Kj: diagonal or full row-major; positive semi-definite", "nv"),
    ("nullspace_weights", "", "W of the least-squares projection (eq. 11); positive definite (identity for "
     "robots other than planar4)", "nv"),
)

def _positive(v: tuple[float, ...]) -> str | None:
    return "every value must be > 0 ([] switches it off)" if any(x <= 0.0 for x in v) else None


SAFETY_PARAMS = (
    Param("max_effort_rate", PType.DOUBLE_ARRAY, (1000.0,), "N·m/s", "Torque-rate limit |tau_k - tau_k-1| <= "
          "rate*dt on every joint, every cycle, after every other term (flagged effort_rate_limited); also ramps a "
          "fault's zero effort (never a runaway stop's). One value for all joints or one per joint; [] = off. "
          "Default: 1 N·m per 1 ms cycle, franka_ros's", size="0|1|nv", min=0.0, validator=_positive),
    Param("max_target_velocity", PType.DOUBLE_ARRAY, (0.25, 1.0), "m/s, rad/s", "Target limiter: "
          "~/target_pose is approached with at most this speed [linear, angular] (second order, no overshoot, "
          "SO(3) for the orientation), X_d, dX_d, ddX_d fed to the law; [] = off (a new target is jumped to)",
          size="0|2", min=0.0, validator=_positive),
    Param("max_target_acceleration", PType.DOUBLE_ARRAY, (1.0, 4.0), "m/s², rad/s²", "Target limiter's "
          "acceleration bound [linear, angular]; [] = none (speed only)", size="0|2", min=0.0,
          validator=_positive),
    Param("stability_guard", PType.BOOL, True, "", "HIC mode: watch the closed loop's frozen linearisation (one "
          "probe law evaluation per cycle, 2n+1 cycles each) and, when it grows faster than stability_guard_rate, fade "
          "the sub-task (W to I, then Mj, then Kj) before a runaway, as far as needed; the end-effector impedance "
          "is kept (HicStatus.stability_guard_active, growth_rate). false = the law exactly as configured"),
    Param("stability_guard_rate", PType.DOUBLE, 1.0, "1/s", "The guard acts when the fastest mode of the frozen "
          "closed loop grows faster than this (e^{rate·t}); it restores the sub-task below rate − 1",
          min=0.0, max=1e4),
    Param("stability_guard_fade_time", PType.DOUBLE, 0.05, "s", "The guard fades the sub-task out (and back in) "
          "over this time", min=0.001, max=10.0),
    Param("stability_guard_restore_time", PType.DOUBLE, 0.5, "s", "The full law must be predicted stable this "
          "long before the guard fades the sub-task back in", min=0.0, max=60.0),
    Param("stability_guard_every", PType.INT, 1, "", "The guard's probe runs every this many cycles (its CPU cost "
          "divided by it; a linearisation then takes (2n+1) x this many cycles, so the guard reacts that much later)",
          min=1, max=100),
    Param("passivity", PType.STRING, "none", "", "tank: an energy tank makes the command passive whatever the "
          "gains, targets and postures do (hic_controller.tank, docs/passivity.md): the last command's work on the "
          "arm is paid from the tank, what the law takes back fills it, and when it would fall below "
          "tank_min_energy the non-passive part of the torque (all but gravity and the Be, Bj dampers) is scaled "
          "down just enough (HicStatus.tank_energy, tank_scale); none = the law as it is", choices=PASSIVITY_MODES),
    Param("tank_initial_energy", PType.DOUBLE, 10.0, "J", "The tank's energy when passivity turns on: what the "
          "controller may spend on the arm before it has taken any back", min=0.0, max=1e6),
    Param("tank_subtask_energy", PType.DOUBLE, 10.0, "J", "The sub-task's own tank when passivity turns on: the "
          "sub-task (the joint impedance in the null space) pays its work from it and is refilled only by what it "
          "takes back, so a sub-task that keeps putting energy in (an unstable W) is scaled down and stays down",
          min=0.0, max=1e6),
    Param("tank_max_energy", PType.DOUBLE, 20.0, "J", "The tank's ceiling: energy given back above it is thrown "
          "away (what a long run can store up to spend later)", min=0.0, max=1e6),
    Param("tank_min_energy", PType.DOUBLE, 0.05, "J", "The tank's floor: the non-passive part is scaled so the tank "
          "stays above it", min=0.0, max=1e6),
    Param("tank_fill_power", PType.DOUBLE, 0.0, "W", "Power poured into the tank besides what the law gives back "
          "(a budget for work a task must do, friction on a long slide); 0 = strictly passive", min=0.0, max=1e6),
    Param("tank_restore_time", PType.DOUBLE, 0.1, "s", "The non-passive part's scale comes back from 0 to 1 in no "
          "less than this once the tank can pay again", min=1e-3, max=60.0),
    Param("target_twist_timeout", PType.DOUBLE, 0.1, "s", "A ~/target_twist (teleoperation: the target's goal moves "
          "at it, capped at max_target_velocity) holds this long after its stamp's arrival; a stream that stops "
          "stops the target within it", min=0.001, max=10.0),
    Param("max_joint_target_velocity", PType.DOUBLE, 0.5, "rad/s", "theta_d's limiter: a new joint target "
          "(~/joint_targets, the joint_targets parameter) is approached along a straight line in joint space with "
          "|dtheta_d| (the norm over the joints) at most this speed; 0 = off", min=0.0, max=100.0),
    Param("max_joint_target_acceleration", PType.DOUBLE, 2.0, "rad/s²", "theta_d's limiter's acceleration "
          "bound; 0 = none", min=0.0, max=1e4),
    Param("gain_ramp_time", PType.DOUBLE, 0.0, "s", "An accepted change of any gain blends from the old to the "
          "new matrices over this time (SPD all the way; HicStatus.gain_ramp_active); 0 = at once (max_effort_rate "
          "still bounds the torque step)", min=0.0, max=60.0),
    Param("friction_compensation", PType.BOOL, False, "", "Add the model's joint friction to the command, from the "
          "measured velocity: f_c tanh(theta_dot/v_s) + f_v theta_dot per joint (f_c, f_v: joint_friction_coulomb, "
          "joint_friction_viscous or joint_dynamics_file; docs/friction.md). It gives nothing at rest: dry "
          "friction still holds the arm in a band around the target"),
    Param("friction_velocity", PType.DOUBLE, 0.01, "rad/s", "friction_compensation's v_s: the joint speed at which "
          "the Coulomb part reaches 76 % of f_c (its slope f_c/v_s at rest is a negative damping)", min=1e-5,
          max=10.0),
    Param("joint_limit_margin", PType.DOUBLE, 0.1, "rad", "Inside this distance of a position limit a repulsion "
          "acts in the sub-task (never on the end-effector), and inside half of it a hard clamp; 0 = off "
          "(HIC mode only for the repulsion)", min=0.0, max=10.0),
    Param("joint_limit_stiffness", PType.DOUBLE, 50.0, "N·m/rad", "Repulsion k*(margin - distance)", min=0.0,
          max=1e6),
    Param("joint_limit_damping", PType.DOUBLE, 5.0, "N·m·s/rad", "Repulsion's damping of motion towards the limit",
          min=0.0, max=1e5),
    Param("position_limits_lower", PType.DOUBLE_ARRAY, (), "rad", "Lower position limit per joint", size="0|nv",
          default_doc="[] = the URDF's &lt;limit lower&gt;"),
    Param("position_limits_upper", PType.DOUBLE_ARRAY, (), "rad", "Upper position limit per joint", size="0|nv",
          default_doc="[] = the URDF's &lt;limit upper&gt;"),
    Param("ft_filter_cutoff", PType.DOUBLE, 0.0, "Hz", "First-order low-pass of the measured wrench "
          "(white noise std drops by sqrt(a/(2-a)), a = 1-exp(-2 pi fc dt)); 0 = off", min=0.0, max=1e5),
    Param("ft_dead_band", PType.DOUBLE_ARRAY, (), "N, N·m", "Wrench dead band [force, torque]: |w_i| <= band -> "
          "0, else shrunk by band; [] = off", size="0|2", min=0.0),
    Param("payload_mass", PType.DOUBLE, 0.0, "kg", "Tool/payload weight subtracted from the measured wrench",
          min=0.0, max=1e3),
    Param("payload_com", PType.DOUBLE_ARRAY, (0.0, 0.0, 0.0), "m", "Payload centre of mass in the end-effector "
          "frame", size="3"),
    Param("max_wrench", PType.DOUBLE_ARRAY, (2000.0, 500.0), "N, N·m", "A measured wrench above [force, torque] "
          "is refused (input rejected, the last good one stays in use): a sensor fault or a unit error",
          size="2", min=0.0, validator=_positive),
    Param("max_task_error_step", PType.DOUBLE_ARRAY, (), "m, rad", "Clip of the end-effector error the "
          "stiffness acts on, per task axis (one value or dim): caps the pull at Ke*clip, so a far target pulls "
          "no harder than a near one, at the price of the stiffness felt beyond it; [] = off", size="0|1|dim",
          min=0.0, validator=_positive),
)
"""The protections' parameters (:mod:`hic_controller.safety`), all live-tunable like the gains."""


def _priorities(v: tuple[float, ...]) -> str | None:
    return "every priority must be an integer >= 1" if any(x < 1 or x != int(x) for x in v) else None


POINT_PARAMS = (
    Param("points", PType.STRING_ARRAY, (), "", "Impedance points below the end-effector (hic_controller.points: "
          "each a level in the null space the end-effector and the points above it leave; the joint impedance "
          "below them all): their names, the order of every point_* list", read_only=True,
          default_doc="[] = none (the paper's law)"),
    Param("point_frames", PType.STRING_ARRAY, (), "", "Each point's robot frame (one per point)", read_only=True),
    Param("point_offsets", PType.DOUBLE_ARRAY, (), "m", "Each point's offset in its frame [x, y, z] (3 per point): "
          "a point fixed in a link away from a frame", read_only=True, default_doc="[] = the frames' origins"),
    Param("point_tasks", PType.STRING_ARRAY, (), "", "Each point's task: position (a planar arm's x, y) or pose",
          read_only=True, choices=("position", "pose"), default_doc="[] = position for every point"),
    Param("point_priorities", PType.DOUBLE_ARRAY, (), "", "Each point's level: 1 right below the end-effector, "
          "larger lower; equal priorities are one stacked level (integers)", min=1.0, validator=_priorities,
          default_doc="[] = 1 for every point (one level)"),
    Param("point_inertia", PType.DOUBLE_ARRAY, (), "kg", "Mp of every point: the diagonals one after the other "
          "(2 values for a planar point, 3 position, 6 pose; rotation rows kg·m²); positive", min=0.0,
          default_doc="[] = 1 kg (0.1 kg·m² rotation)"),
    Param("point_damping", PType.DOUBLE_ARRAY, (), "N·s/m", "Bp of every point, as point_inertia (rotation rows "
          "N·m·s/rad)", min=0.0, default_doc="[] = critical with point_inertia and point_stiffness"),
    Param("point_stiffness", PType.DOUBLE_ARRAY, (), "N/m", "Kp of every point, as point_inertia (rotation rows "
          "N·m/rad)", min=0.0, default_doc="[] = 400 N/m (50 N·m/rad rotation)"),
    Param("point_force_source", PType.STRING, "wrench", "", "Where the external force at each point comes from: "
          "wrench = a measured WrenchStamped per point (point_wrench_topics); joint_torques = the external joint "
          "torques (external_joint_torques, sensor_msgs/JointState effort by name: what a torque-sensing arm "
          "estimates), F_p = (J_P^T)^+ (tau_ext - J^T F_ext)", choices=("wrench", "joint_torques"),
          read_only=True),
    Param("point_wrench_topics", PType.STRING_ARRAY, (), "", "The wrench topic of each point (world frame)",
          read_only=True, default_doc="[] = ft_sensor/<frame>/wrench (hic_sim's ft_frames)"),
    Param("point_singular_threshold", PType.DOUBLE, 1e-2, "", "A point level's Lambda_k^-1 eigenvalues are clamped "
          "to at least this x the largest: the directions the null space above leaves it only weakly get a "
          "bounded share (HicStatus.point_rank counts the others)", min=1e-9, max=0.5),
)
"""The impedance points' parameters (:mod:`hic_controller.points`): the set is fixed at start, the gains and
priorities live-tunable."""


SCHEMA = Schema("hic_controller", (
    *ROBOT_PARAMS,
    Param("mode", PType.STRING, "hic", "", "hic: HIC (eq. 6); impedance: conventional (eq. 3)",
          choices=("hic", "impedance")),
    *(Param(name, PType.DOUBLE_ARRAY, (), unit, text, size=f"{n}|{n}^2", default_doc=_ROBOT_GAINS)
      for name, unit, text, n in _GAINS),
    Param("control_period", PType.DOUBLE, 0.001, "s", "The period of the loop the controller runs in (the "
          "simulator's dt, a robot's 1 ms): at start and on every set, an impedance (end-effector, joint with "
          "joint_inertia > 0, each point) that a loop sampled at this period cannot render is refused, with the "
          "largest gain accepted (per axis K*dt/2 < B < 2*M/dt: docs/sampling.md); 0 = no check. hic_robot "
          "checks at its own loop's period instead", min=0.0, max=1.0),
    Param("compensation", PType.STRING, "task", "", "task: tau_comp = J^T Jbar^T h (paper); full: h",
          choices=("task", "full")),
    Param("nullspace_weights_mode", PType.STRING, "fixed", "", "W of the sub-task's projection: fixed = "
          "nullspace_weights (the paper); inverse_inertia = M(theta)^-1/2 each cycle (Gamma = I - J^T Jbar^T, the "
          "dynamically consistent null-space projector: the most stable measured, see scripts/hic stability); "
          "inertia = M(theta)^1/2. With a mode other than fixed nullspace_weights is not used",
          choices=("fixed", "inertia", "inverse_inertia")),
    Param("accel_source", PType.STRING, "model", "", "theta_ddot in the Mj term: model (exact loop), measured, none",
          choices=("model", "measured", "none")),
    Param("singular_threshold", PType.DOUBLE, 1e-6, "", "Eigenvalue ratio of Lambda^-1 below which J is singular",
          min=1e-12, max=0.5),
    Param("safe_stop", PType.STRING, "brake", "", "What a latched stop (a runaway, a law failure) commands: brake = "
          "every joint damped to rest (plus the gravity torque, so an arm under gravity does not fall), then "
          "held where it came to rest, through max_effort_rate (docs/safety.md); zero = zero efforts at once "
          "(before: the only stop)", choices=SAFE_STOPS),
    Param("safe_stop_time", PType.DOUBLE, 0.02, "s", "brake: every joint's velocity decays as exp(-t/T) with this "
          "time constant T (the full joint-space inertia, critically damped, anchored one T ahead of the stop), or "
          "a longer T where the loop's measured lag or max_effort_rate needs it (docs/safety.md)", min=1e-3,
          max=10.0),
    Param("safe_stop_rest_velocity", PType.DOUBLE, 0.01, "rad/s", "brake: the arm is at rest (and held there) "
          "once every joint is slower than this", min=1e-6, max=10.0),
    Param("gravity_by_robot", PType.BOOL, False, "", "The robot adds the gravity torque g(theta) to every command "
          "itself (a Franka through libfranka or franka_ros2's effort interface): the efforts sent exclude it, the "
          "law's limits act on the total, and zero efforts (a stop, stale input) leave the robot holding the arm "
          "against gravity", read_only=True),
    Param("effort_limits", PType.DOUBLE_ARRAY, (), "N·m", "Per-joint |tau| limit (clip, flagged)", min=0.0,
          size="0|nv", validator=lambda v: "every limit must be > 0" if any(x <= 0.0 for x in v) else None,
          default_doc="[] = the URDF's &lt;limit effort&gt; (0 or none: no limit)"),
    Param("max_joint_velocity", PType.DOUBLE, 50.0, "rad/s", "Runaway: safe stop above this joint speed",
          min=0.01, max=1e4),
    Param("velocity_limits", PType.DOUBLE_ARRAY, (), "rad/s", "Runaway: safe stop above this speed per joint "
          "(lowers max_joint_velocity)", min=0.0, size="0|nv",
          validator=lambda v: "every limit must be > 0" if any(x <= 0.0 for x in v) else None,
          default_doc="[] = the URDF's &lt;limit velocity&gt; (0 or none: no limit)"),
    Param("max_task_error", PType.DOUBLE, 2.0, "m", "Runaway: safe stop above this end-effector error",
          min=1e-4, max=100.0),
    Param("joint_targets", PType.DOUBLE_ARRAY, (), "rad", "theta_d of the joint impedance", size="0|nv",
          default_doc="[] = hold the first received posture"),
    Param("target_schedule", PType.STRING_ARRAY, (), "s, m, rad", "Timed targets (hic_controller.schedule): each "
          "'{t: 2.0, offset: [0.0, 0.2, -0.03], rpy: [0, 0, 0]}' sends X_d's goal, t [s] after the first cycle, to "
          "the hand's start pose moved by offset [m] and turned by rpy [rad] (world frame; rpy optional), through "
          "the target limiter; times in order", read_only=True, validator=lambda v: _schedule_problem(v),  # noqa: PLW0108 - defined below
          default_doc="[] = none (targets from the topics only)"),
    Param("input_timeout", PType.DOUBLE, 0.5, "s", "Inputs older than this are stale (node clock: sim time under "
          "use_sim_time, so a paused lockstep sim is not stale)", min=0.001, max=60.0),
    Param("stale_action", PType.STRING, "brake", "", "On stale input: zero the efforts, hold the last, or brake "
          "(the joints damped to rest and held there, gravity compensated as the law does, while the input is "
          "stale; the law again once it is fresh). Without joint states there is nothing to brake with: brake "
          "then zeroes like zero", choices=STALE_ACTIONS),
    Param("wrench_sync_timeout", PType.DOUBLE, 0.05, "s",
          "How long a cycle waits for the wrench stamped like its JointState (sim time)", min=0.0, max=5.0),
    *SAFETY_PARAMS,
    *POINT_PARAMS,
    Param("view_every", PType.INT, 33, "cycles", "Publish the status on ~/status_view (best effort, with the joint "
          "positions) every N cycles, for viewers (hic view reads it instead of the 1 kHz /joint_states and "
          "~/status, which would make the loop send every sample to one more reader); 0 = off", min=0, max=100000),
    Param("status_every", PType.INT, 1, "cycles", "Publish the full HicStatus every N cycles (and at once when a "
          "fault starts or clears); its running statistics and faults stay exact every cycle. 1: every cycle, "
          "what hic check replays; N > 1 saves the status's cost in a fast loop", min=1, max=10000),
))


def default_gains(robot_name: str, dim: int, nv: int) -> dict[str, tuple[float, ...]]:
    """Per-robot gain defaults as parameter values: the paper's (:data:`~hic_controller.law.PAPER_GAINS`)
    for planar4 with its planar task; otherwise a critically damped hand at 20 rad/s (Ke 400 N/m
    with Me 1 kg on translation, 50 N·m/rad with 0.1 kg·m² on rotation) and a soft joint impedance."""
    if robot_name == "planar4" and dim == 2 and nv == 4:
        g = PAPER_GAINS
    else:
        ke = [400.0] * min(dim, 3) + [50.0] * max(dim - 3, 0)
        me = [1.0] * min(dim, 3) + [0.1] * max(dim - 3, 0)
        be = [2.0 * float(np.sqrt(k * m)) for k, m in zip(ke, me, strict=True)]
        g = dict(Me=me, Be=be, Ke=ke, Mj=[0.05] * nv, Bj=[5.0] * nv, Kj=[50.0] * nv, W=[1.0] * nv)
    return {param: tuple(g[field]) for param, field in GAIN_PARAMS.items()}


def sizes_of(robot: RobotModel) -> dict[str, int]:
    """The run-time sizes of the schema's ``size`` rules."""
    return {"nv": robot.nv, "dim": robot.dim}


def warm_up(robot: RobotModel, values: ParamValues | Mapping[str, Any]) -> None:
    """Run the law these values build once, at the robot's default posture: the compiled kernel (numba, cached
    per machine) is loaded or compiled now, not in a loop's first cycle. On a law of its own: the law in use
    keeps no trace of it (its warm-started eigenvectors stay the first cycle's). The safe stop's first cycle too:
    a lag estimated and a brake started and run, on objects of their own. The first call of some of numpy's and
    Pinocchio's functions loads code; a stop that waited for it would leave the law's last command acting that
    much longer (over DDS in realtime: the arm speeding on before the brake's first command)."""
    q = robot.default_q
    law = build_law(robot, values)
    zero = np.zeros(robot.nv)
    law.compute(q, zero, np.zeros(robot.dim), Reference.hold(robot, q))
    if law.options.backend == "numba":  # the passivity tank's split too: passivity may be switched on live
        compile_split(robot.nv, robot.dim)
    lag = LoopLag()
    lag.observe(1e-3)
    brake = SafeStopBrake(robot, torque_limits=law.torque_limits, torque_rate=np.ones(robot.nv))
    brake.start(0.0, q, lag.estimate(), zero)
    for k in (1, 2):
        brake.torque(k * 1e-3, q, zero)


def build_law(robot: RobotModel, values: ParamValues | Mapping[str, Any]) -> HicLaw:
    """The law a parameter set configures: the node's and ``hic check``'s single recipe.

    ``values`` from :data:`SCHEMA` (a mapping is validated first, per-robot defaults filling in
    what it lacks); raises ConfigError/GainError naming the parameter.
    """
    if not isinstance(values, ParamValues):
        values = SCHEMA.validate(values, sizes_of(robot), default_gains(robot.name, robot.dim, robot.nv))
    gains = HicGains.from_values(robot.dim, robot.nv, **{field: values[p] for p, field in GAIN_PARAMS.items()})
    opts = HicOptions(mode=values.mode, compensation=values.compensation, accel_source=values.accel_source,
                      singular_threshold=values.singular_threshold,
                      effort_limits=_limits(values.effort_limits, robot.effort_limits),
                      max_joint_velocity=values.max_joint_velocity, max_task_error=values.max_task_error,
                      velocity_limits=_limits(values.velocity_limits, robot.velocity_limits),
                      max_task_error_step=_per(values.max_task_error_step, robot.dim),
                      nullspace_weights_mode=values.nullspace_weights_mode,
                      point_singular_threshold=values.point_singular_threshold)
    return HicLaw(robot, gains, opts, points=build_points(robot, values))


def checked_law(robot: RobotModel, values: ParamValues | Mapping[str, Any], period: float) -> HicLaw:
    """:func:`build_law`, then every impedance level renderable by a loop sampled every ``period`` [s] (0: not
    checked): GainError naming the gain and the largest value accepted (:mod:`~hic_controller.sampling`)."""
    law = build_law(robot, values)
    check_law(law, period)
    return law


def build_points(robot: RobotModel, v: ParamValues) -> tuple[ImpedancePoint, ...]:
    """The impedance points the point_* parameters configure (ConfigError/GainError naming the parameter)."""
    names = v.points
    n = len(names)
    given = [p.name for p in POINT_PARAMS[1:8] if v[p.name]] + (["point_wrench_topics"] if v.point_wrench_topics
                                                                 else [])
    if not n:
        if given:
            raise ConfigError(given[0], "given without points (name the points first: points: [elbow, ...])")
        return ()

    def per_point(name: str, values: tuple, each: int = 1, default=None) -> list:
        if not values:
            return [default] * n
        if len(values) != n * each:
            raise ConfigError(name, f"expected {n * each} values ({each} per point of {list(names)}), "
                                    f"got {len(values)}")
        return [values[i * each:(i + 1) * each] if each > 1 else values[i] for i in range(n)]

    frames = per_point("point_frames", v.point_frames)
    if None in frames:
        raise ConfigError("point_frames", f"one frame per point of {list(names)} (none given)")
    offsets = per_point("point_offsets", v.point_offsets, 3, (0.0, 0.0, 0.0))
    tasks = [point_task(robot, t) for t in per_point("point_tasks", v.point_tasks, 1, "position")]
    prios = per_point("point_priorities", v.point_priorities, 1, 1.0)
    dims = [t.dim for t in tasks]
    total = sum(dims)

    def gains_of(name: str, values: tuple, default) -> list:
        if values and len(values) != total:
            raise ConfigError(name, f"expected {total} values (the diagonals of {list(names)}, "
                                    f"{' + '.join(map(str, dims))} rows), got {len(values)}")
        out, i = [], 0
        for t, d in zip(tasks, dims, strict=True):
            out.append(tuple(values[i:i + d]) if values else default(t, d))
            i += d
        return out

    lin_rot = {True: (1.0, 400.0), False: (0.1, 50.0)}  # (inertia, stiffness) per row: translation, rotation

    def rows(t, d, k):
        return tuple(lin_rot[i < 3 or t is not Task.POSE][k] for i in range(d))

    Mp = gains_of("point_inertia", v.point_inertia, lambda t, d: rows(t, d, 0))
    Kp = gains_of("point_stiffness", v.point_stiffness, lambda t, d: rows(t, d, 1))
    Bp = gains_of("point_damping", v.point_damping, lambda t, d: None)
    Bp = [b if b is not None else tuple(2.0 * float(np.sqrt(k * m)) for k, m in zip(kp, mp, strict=True))
          for b, kp, mp in zip(Bp, Kp, Mp, strict=True)]
    return tuple(ImpedancePoint.build(robot, names[i], frames[i], tasks[i].value if tasks[i] is not Task.PLANAR
                                      else "position", Mp[i], Bp[i], Kp[i], int(prios[i]), offsets[i])
                 for i in range(n))


def build_safety(robot: RobotModel, values: ParamValues | Mapping[str, Any]) -> SafetyOptions:
    """The protections a parameter set configures (the node's and ``hic check``'s recipe)."""
    if not isinstance(values, ParamValues):
        values = SCHEMA.validate(values, sizes_of(robot), default_gains(robot.name, robot.dim, robot.nv))
    v = values
    lower = np.array(v.position_limits_lower) if v.position_limits_lower else robot.lower
    upper = np.array(v.position_limits_upper) if v.position_limits_upper else robot.upper
    if (lower >= upper).any():
        j = int(np.argmax(lower >= upper))
        raise ConfigError("position_limits_lower", f"joint {robot.joint_names[j]}: lower limit {lower[j]:g} rad is "
                                                   f"not below the upper {upper[j]:g} rad")
    band = v.ft_dead_band or (0.0, 0.0)
    return SafetyOptions(
        max_effort_rate=_per(v.max_effort_rate, robot.nv),
        max_target_velocity=tuple(v.max_target_velocity) or None,
        max_target_acceleration=tuple(v.max_target_acceleration) or None,
        max_joint_target_velocity=v.max_joint_target_velocity or None,
        max_joint_target_acceleration=v.max_joint_target_acceleration or None,
        gain_ramp_time=v.gain_ramp_time,
        gravity_by_robot=v.gravity_by_robot,
        safe_stop=v.safe_stop, safe_stop_time=v.safe_stop_time, safe_stop_rest_velocity=v.safe_stop_rest_velocity,
        target_twist_timeout=v.target_twist_timeout,
        stability_guard=v.stability_guard,
        stability_guard_rate=v.stability_guard_rate,
        stability_guard_fade_time=v.stability_guard_fade_time,
        stability_guard_restore_time=v.stability_guard_restore_time,
        stability_guard_every=v.stability_guard_every,
        passivity=v.passivity,
        tank=TankOptions(v.tank_initial_energy, v.tank_max_energy, v.tank_min_energy, v.tank_fill_power,
                         v.tank_restore_time, v.tank_subtask_energy),
        joint_limits=JointLimitGuard(lower, upper, v.joint_limit_margin, v.joint_limit_stiffness,
                                     v.joint_limit_damping) if v.joint_limit_margin > 0.0 else None,
        friction=FrictionCompensation(robot.friction_coulomb, robot.friction_viscous, v.friction_velocity)
        if v.friction_compensation else None,
        wrench=WrenchConditioner(cutoff=v.ft_filter_cutoff, dead_band=tuple(band), payload_mass=v.payload_mass,
                                 payload_com=tuple(v.payload_com), max_force=v.max_wrench[0],
                                 max_torque=v.max_wrench[1], gravity=tuple(robot.gravity_in_base())),
    )


def build_controller(robot: RobotModel, values: ParamValues | Mapping[str, Any]) -> HicController:
    """The law and its protections a parameter set configures (the offline loop's and ``hic check``'s)."""
    if not isinstance(values, ParamValues):
        values = SCHEMA.validate(values, sizes_of(robot), default_gains(robot.name, robot.dim, robot.nv))
    return HicController(robot, build_law(robot, values), build_safety(robot, values), schedule_of(robot, values))


def _schedule_problem(entries: tuple[str, ...]) -> str | None:
    try:
        parse_schedule(entries, position_size=2)  # the task's own size is checked by schedule_of
    except ValueError as exc:
        return str(exc)
    return None


def schedule_of(robot: RobotModel, values) -> TargetSchedule | None:
    """``target_schedule``'s waypoints for this robot's task (None: none); ConfigError naming the parameter."""
    if not values.target_schedule:
        return None
    try:
        return TargetSchedule(parse_schedule(values.target_schedule, 2 if robot.task is Task.PLANAR else 3))
    except ValueError as exc:
        raise ConfigError("target_schedule", str(exc)) from None


def _per(given: tuple[float, ...], n: int) -> np.ndarray | None:
    """One value for all or one each, as n values; [] → None."""
    if not given:
        return None
    return np.full(n, given[0]) if len(given) == 1 else np.array(given, dtype=float)


def _limits(given: tuple[float, ...], urdf: np.ndarray) -> np.ndarray | None:
    """Per-joint limits: the parameter's, or the URDF's where it has one (> 0; else none: inf)."""
    if given:
        return np.array(given, dtype=float)
    lim = np.where(urdf > 0.0, urdf, np.inf)
    return None if np.isinf(lim).all() else lim
