"""``hic check BAG``: recompute every recorded cycle with the recorded parameters; compare with the recorded τ.

Parameters: the controller's snapshot in the bag and the changes on ``/parameter_events``,
applied in order; each HicStatus says how many changes were in force (``parameter_revision``).
``-p NAME:=VALUE`` replaces a recorded value: "what would this gain have commanded, and where".
The cycles run in order through the node's own rules (:class:`~hic_controller.cycle.ControlCycle` around the
node's :class:`~hic_controller.controller.HicController`: gain ramps, F/T filter, the stale action as the node
flagged it, the runaway latch, the rate limit from the recorded previous τ);
live targets (``target_pose``, ``target_twist``, ``joint_targets``, ``wrench_feedforward``) are not replayed: a run
that used them checks exactly only up to the first.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
from dataclasses import dataclass

import numpy as np
import yaml

from hic_common.bag import read_messages
from hic_common.errors import HicError
from hic_common.msgutil import JointIndex, nanoseconds, seconds, wrench_to_array
from hic_common.robot_source import ROBOT_DESCRIPTION_TOPIC
from hic_tools.bags.recorded import CONTROLLER_NODE, controller_keys, parameter_change, recorded_controller
from hic_tools.topics import point_input_topics

__all__ = ["CheckResult", "check_bag", "register"]


@dataclass
class CheckResult:
    cycles: int
    max_diff: float  # [N·m]
    where: str  # "" when max_diff is 0
    skipped: int


def _point_inputs(recorded) -> tuple[list[str], str | None]:
    """The topics a controller's impedance points read (its recorded parameters): one wrench topic per point,
    or the external joint torques (namespaced like the controller)."""
    topics = point_input_topics(recorded.key, recorded.values)
    if topics and recorded.values.get("point_force_source", "wrench") == "joint_torques":
        return [], topics[0]
    return topics, None


def check_bag(bag: pathlib.Path, overrides: dict[str, object] | None = None,
              controller: str = CONTROLLER_NODE) -> CheckResult:
    """Recompute every recorded cycle of one controller (see the module docstring); HicError if the bag
    cannot be checked. ``controller``: its node (``left_arm/hic_controller`` in a two-arm run)."""
    from hic_controller.cycle import ControlCycle
    from hic_controller.parameters import build_controller

    recorded = recorded_controller(bag, [], controller)  # HicError before the pass if it has no parameters
    ft_topic, status = f"{recorded.namespace}/ft_sensor/wrench", recorded.status_topic
    changes = recorded.changes
    states: dict[int, object] = {}
    wrenches: dict[int, np.ndarray] = {}
    statuses = []
    point_topics, torques_topic = _point_inputs(recorded)
    point_wrenches: dict[str, dict[int, np.ndarray]] = {t: {} for t in point_topics}
    torques: dict[int, object] = {}
    for topic, _type, _t, m in read_messages(bag, ["/joint_states", ft_topic, status, "/parameter_events",
                                                   ROBOT_DESCRIPTION_TOPIC, *point_topics,
                                                   *([torques_topic] if torques_topic else [])]):
        if topic in point_wrenches:
            point_wrenches[topic][nanoseconds(m.header.stamp)] = wrench_to_array(m.wrench)
        elif topic == torques_topic:
            torques[nanoseconds(m.header.stamp)] = m
        elif topic == ROBOT_DESCRIPTION_TOPIC:
            recorded.urdf = m.data  # for a controller that took its robot from the topic
        elif topic == "/joint_states":
            states[nanoseconds(m.header.stamp)] = m
        elif topic == ft_topic:
            wrenches[nanoseconds(m.header.stamp)] = wrench_to_array(m.wrench)
        elif topic == status:
            statuses.append(m)
        elif (change := parameter_change(m, controller)) is not None:
            changes.append(change)
    robot = recorded.robot()
    joints = JointIndex(robot.joint_names)
    cycle: ControlCycle | None = None
    rev_in_force = -1
    tau_prev: np.ndarray | None = None
    last_count = 0
    worst, where, cycles, skipped = 0.0, "", 0, 0
    zero = np.zeros(6)
    for s in statuses:
        key = nanoseconds(s.header.stamp)
        st = states.get(key)
        if s.cycles <= last_count or not s.tau:  # a status without a cycle (a refused input, a fault said at once)
            continue
        last_count = s.cycles
        if st is None:
            skipped += 1
            continue
        mapped = joints.positions_velocities(st)
        if isinstance(mapped, str):  # the controller refused it too: no cycle of it to check
            skipped += 1
            continue
        q, v = mapped
        rev = s.parameter_revision
        if rev != rev_in_force:
            if rev > len(changes):
                raise HicError(f"status at t = {seconds(s.header.stamp):.4f} s has parameter revision {rev} but "
                               f"the bag holds {len(changes)} parameter events")
            values = recorded.controller_values(rev, overrides)
            fresh = build_controller(robot, values)  # the node's recipe
            if cycle is None:
                cycle = ControlCycle(fresh, values.get("stale_action", "zero"))
                if recorded.values.get("joint_targets"):
                    fresh.start(q, q_d=np.array(recorded.values["joint_targets"]))
            else:
                cycle.ctrl.reconfigure(fresh.law, fresh.options)
                cycle.stale_action = values.get("stale_action", "zero")
            rev_in_force = rev
        t = seconds(s.header.stamp)
        pw = [point_wrenches[tp].get(key, zero) for tp in point_topics] if point_topics else None
        te = None
        if torques_topic and key in torques:
            m = torques[key]
            ti = {n: i for i, n in enumerate(m.name)}
            te = np.array([m.effort[ti[n]] for n in robot.joint_names])
        # the node's cycle (hic_controller.cycle): its stale flag and the state's age as it measured them, the rate
        # limit from what was commanded (not from a recomputation)
        out = cycle.step(t, q, v, wrenches.get(key, zero), pw, te, stale=s.input_stale, tau_prev=tau_prev,
                         age=s.state_age)  # the age the node measured: the brake is set for the loop's lag
        tau_prev = np.array(s.tau)
        if out.tau is None:
            skipped += 1
            continue
        diff = np.abs(out.tau - tau_prev)
        cycles += 1
        j = int(np.argmax(diff))
        if diff[j] > worst:
            worst = float(diff[j])
            where = (f"t = {t:.4f} s, joint {robot.joint_names[j]}: recorded {s.tau[j]:.6g}, "
                     f"recomputed {out.tau[j]:.6g}")
    return CheckResult(cycles, worst, where, skipped)


def cmd_check(args: argparse.Namespace) -> int:
    overrides = {}
    for item in args.param or []:
        if ":=" not in item:
            raise SystemExit(f"hic check: -p takes NAME:=VALUE, got '{item}'")
        name, value = item.split(":=", 1)
        overrides[name] = yaml.safe_load(value)
    bag = pathlib.Path(args.bag)
    keys = [args.controller] if args.controller else (controller_keys(bag) or [CONTROLLER_NODE])
    code = 0
    for key in keys:
        pre = f"[{key}] " if len(keys) > 1 else ""
        try:
            res = check_bag(bag, overrides, key)
        except HicError as exc:
            print(f"hic check: {exc}", file=sys.stderr)
            return 2
        print(f"{pre}checked {res.cycles} cycles ({res.skipped} skipped: no usable recorded state)")
        where = f" at {res.where}" if res.where else ""
        print(f"{pre}largest |tau recomputed - tau recorded| = {res.max_diff:.3g} N·m{where}")
        if res.cycles == 0:
            print(f"hic check: {pre}nothing to check", file=sys.stderr)
            code = 1
        elif res.max_diff > args.tolerance:
            code = 1
    return code


def register(sub) -> None:
    p = sub.add_parser("check", help="recompute the recorded cycles with the recorded parameters")
    p.add_argument("bag")
    p.add_argument("-p", "--param", action="append", metavar="NAME:=VALUE",
                   help="replace a recorded controller parameter")
    p.add_argument("--tolerance", type=float, default=1e-9, help="exit 1 above this difference [N·m]")
    p.add_argument("--controller", help="only this controller (NS/hic_controller); default: every one in the bag")
    p.set_defaults(func=cmd_check)
