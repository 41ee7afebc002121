"""The fault table: every fault a user meets, what hic does, the message they read, the exit code.

One source for docs/faults.md's table (``hic docs --write docs/faults.md``) and for the test that provokes
each fault in a real ``hic run`` (``test/test_fault_table.py``): that test asserts, per row, the
exact message where the row says it appears, the exit code, that no NaN effort was published and
that the bag (when the run got as far as recording one) reads.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Fault", "FAULTS", "fault_table"]


@dataclass(frozen=True)
class Fault:
    """One row of the fault table.

    ``message`` is the exact text (``{config}`` stands for the config's path, ``{domain}`` for the
    ROS_DOMAIN_ID, ``{robot_ip}`` for the address given); ``where`` is where it appears: ``hic run`` (its
    output), ``hic param`` (its output), or a node's log (``hic_sim``, ``hic_controller``, ``hic_robot``:
    ``--logdir``, and the terminal).
    ``exit_code`` is the command's: ``hic run``'s, or ``hic param``'s for a live parameter."""

    key: str
    fault: str
    happens: str
    message: str
    where: str
    exit_code: int


FAULTS: tuple[Fault, ...] = (
    Fault("config_key", "a config key a node does not have (`ee_stifness`), in a file or a `-p`",
          "refused before anything starts; the node refuses it too when `ros2 run` starts it",
          "[hic_controller] ee_stifness: node 'hic_controller' has no parameter 'ee_stifness' (did you mean "
          "'ee_stiffness'", "hic run", 2),
    Fault("config_section", "a section that names no node (`hic_controler`)", "refused before anything starts",
          "section 'hic_controler' names no hic node (did you mean 'hic_controller'", "hic run", 2),
    Fault("yaml_error", "a YAML syntax error", "one line with file, line and column; nothing starts",
          "{config}:4:1: YAML error: while parsing a flow sequence", "hic run", 2),
    Fault("wrong_type", "a value of the wrong type (`dt: fast`) or out of range",
          "refused with the key and the reason; nothing starts",
          "[hic_sim] dt: expected a number, got 'fast'", "hic run", 2),
    Fault("nan_joint_state", "a JointState with NaN", "rejected, no effort produced, `input_rejected` in the "
          "status, logged once", "input rejected: joint state contains NaN or inf", "hic_controller", 0),
    Fault("wrong_length", "a JointState with fewer positions than names",
          "rejected, no effort produced, `input_rejected`",
          "input rejected: joint state has 4 names but 3 positions and 4 velocities", "hic_controller", 0),
    Fault("unknown_joint", "a JointState without the controller's joints (other names)",
          "rejected, no effort produced, `input_rejected`",
          "input rejected: joint state lacks joints ['joint1', 'joint2', 'joint3', 'joint4']", "hic_controller", 0),
    Fault("nan_wrench", "a NaN wrench on the F/T topic", "rejected, not used; the last good wrench stays",
          "input rejected: wrench contains NaN or inf", "hic_controller", 0),
    Fault("stale_input", "no joint state for longer than `input_timeout` (a driver that stopped sending: the "
          "lockstep sim paused: `hic param set hic_sim paused true`, the controller on the wall clock)",
          "efforts zeroed (a ramp at `max_effort_rate` when it is on; held with `stale_action` hold; with no "
          "state there is nothing to brake with), `input_stale`; cleared when states flow again",
          "input stale: no joint state for more than input_timeout 0.2 s", "hic_controller", 0),
    Fault("point_input_missing", "an impedance point's force input that never comes (a misspelt "
          "`point_wrench_topics`, a sensor nobody publishes)", "the joints braked to rest and held there "
          "(`stale_action` brake, the default; zero or hold as asked), `input_stale`, the topic named: the law "
          "would otherwise take F_p = 0 and the hand would not hold under a push",
          "input stale: nothing on /nobody/wrench (a point's force input", "hic_controller", 0),
    Fault("non_spd_gain", "a live gain that is not positive semi-definite (`ee_stiffness [-100, 100]`)",
          "refused: the old gains stay in force, the reason goes back to the caller",
          "hic param: 'ee_stiffness' refused by /hic_controller: gain 'ee_stiffness': not positive "
          "semi-definite (smallest eigenvalue -100)", "hic param", 1),
    Fault("unrenderable_gain", "a live gain the sampled loop cannot render (`ee_stiffness [1e308, 100]`: at 1 ms "
          "K·dt/2 < B asks K < 40,000 N/m of the paper's damping)",
          "refused before it reaches the law: the old gains stay; the reason gives the nearest accepted value "
          "of each gain with the others unchanged (`ee_stiffness <= [4e+04, 100]`); checked at start too",
          "the loop sampled every 1 ms cannot render this impedance", "hic param", 1),
    Fault("kill_sim", "the simulator killed (`kill -9`)", "`hic run` names it, ends the others, nothing left",
          "hic run: node 'hic_sim' ended with exit code -9", "hic run", 1),
    Fault("kill_controller", "the controller killed (`kill -9`)", "`hic run` names it, ends the others",
          "hic run: node 'hic_controller' died (exit code -9)", "hic run", 1),
    Fault("kill_disturbance", "the disturbance killed (`kill -9`)", "`hic run` names it, ends the others",
          "hic run: node 'hic_disturbance' died (exit code -9)", "hic run", 1),
    Fault("kill_recorder", "the recorder killed (`kill -9`)",
          "`hic run` names it, ends the others; every completed chunk of the bag reads",
          "hic run: node 'hic_recorder' died (exit code -9)", "hic run", 1),
    Fault("second_system", "a second hic system on the domain",
          "`hic run` refuses before it starts, naming what it found and how to choose another domain",
          "another hic system is running on ROS_DOMAIN_ID={domain}", "hic run", 2),
    Fault("intruder", "a stray publisher on `/joint_states` and the commands (a second sim, a replay, a script)",
          "the controller flags `intruder` (on sim time it rejects states stamped ahead of the clock by more "
          "than `input_timeout`); the sim names the extra publisher once and, in lockstep, steps "
          "only on the command labelled with the stamp of the state it awaits (`joints@<ns>`): the run stays "
          "the offline loop step for step",
          "2 publishers on /effort_controller/commands (expected 1, its controller)", "hic_sim", 0),
    Fault("robot_unreachable", "nothing answers at `robot_ip` (a Franka off, FCI not enabled, a wrong address)",
          "the loop's node refuses to start: one line naming the address and libfranka's reason; nothing starts",
          "hic_robot: no robot at {robot_ip}: libfranka: Connection to FCI refused", "hic run", 2),
    Fault("robot_lost", "the robot stops answering mid-run (the simulated robot killed; a cable pulled)",
          "libfranka gives up after 1 s without a state: the loop stops (the robot stops itself, no torque sent "
          "since), the robot's words on the console and in a last `~/status`, the bag up to then",
          "robot error (sim): libfranka: UDP receive: Timeout", "hic_robot", 1),
    Fault("robot_late", "the loop leaves the robot more than 20 periods in a row without a command (its machine "
          "overloaded, its process stopped; provoked by stopping hic_robot's loop process for 0.5 s)",
          "what a Franka does then (`communication_constraints_violation`; the simulated robot does not check it, "
          "hic does for it): the loop stops, no torque sent since, the words on the console and in a last "
          "`~/status`, the bag up to then",
          "robot error (sim): communication_constraints_violation, as a real arm would stop", "hic_robot", 1),
    Fault("ros_side_stalled", "the ROS side of the robot's loop stops for a while (hic_robot's node held up: an "
          "overloaded executor, a DDS stall; provoked by stopping the node's process for 0.5 s)",
          "the loop goes on in its own process and the robot gets its commands (no robot error: exit 0); the "
          "records wait in the loop's process and reach the topics and the bag when the node runs again: every "
          "cycle in the bag", "every cycle written", "hic_robot", 0),
    Fault("loop_lost", "the loop's process dies (killed, or a crash in the law's compiled code)",
          "the robot gets no command from then on (a Franka stops itself after 20 periods); the node says so, "
          "closes the bag with every cycle that reached it, exits 1",
          "the loop's process ended (exit -9) without its summary", "hic_robot", 1),
    Fault("runaway", "a runaway (a joint faster than `max_joint_velocity` or its URDF limit, or ‖dX‖ above "
          "`max_task_error`)", "the controller latches its safe stop (`runaway_stopped`, `safe_stop`): `brake` "
          "(default) brings every joint to rest and holds it, gravity held, through `max_effort_rate`; "
          "`zero`: zero efforts at once",
          "hic run: controller 'hic_controller' detected a runaway and stopped safely", "hic run", 1),
    Fault("runaway_realtime", "a runaway in realtime over DDS (a goal out of reach: `target_schedule` 76 cm "
          "away; the simulator's `clock_mode: realtime`, so a command is several periods old when it acts)",
          "the same safe stop, its brake set for the loop's measured lag (`safe_stop_time_constant`, `state_age` in "
          "the status: the time constant at least 8 lags) and for the torque-rate limit: the arm at rest and held",
          "hic run: controller 'hic_controller' detected a runaway and stopped safely", "hic run", 1),
    Fault("runaway_robot_loop", "a runaway inside the robot's loop (`hic run --one-process`: hic_robot, its "
          "Pinocchio plant in realtime; a goal out of reach)", "the same safe stop in the loop's process: braked "
          "to rest and held, every cycle through the stop and the hold in the bag, the stop in the summary",
          "hic run: controller 'hic_robot' detected a runaway and stopped safely", "hic run", 1),
    Fault("runaway_fr3", "a runaway on the FR3 through libfranka (tested against franky-sim; a goal out of reach)",
          "the same safe stop on the robot's 1 kHz clock, gravity left to the robot: braked to rest and held, "
          "every cycle in the bag, the stop in the summary",
          "hic run: controller 'hic_robot' detected a runaway and stopped safely", "hic run", 1),
    Fault("tank_empty", "the passivity tank cannot pay for what the law puts in (`passivity: tank`; provoked with "
          "the paper's W at a posture where it runs away, the stability guard off)",
          "the part the tank cannot pay for is scaled down, the sub-task first, then the end-effector law's "
          "inertia shaping (`tank_acting`, `tank_subtask_scale`, `tank_scale`, `tank_energy`): the arm gets no more "
          "energy than the tanks hold; logged when it starts and when it ends, the run goes on",
          "passivity tank: passivity tank empty: the sub-task scaled down", "hic_controller", 0),
    Fault("disk_full", "the disk fills while recording (provoked with a file-size limit, `ulimit -f`)",
          "the recorder stops recording with one line (the path, the space left, how many messages until which "
          "one), the bag sealed at its last complete chunk (rosbags, mcap and hic read it), no `.tmp` left; the "
          "recorder exits 1 and hic run stops the others, naming it",
          "recording stopped: ", "hic run", 1),
    Fault("data_lost", "the recorder falls more than the writers' 1000 samples behind (provoked by stopping it for "
          "2 s in a 1 kHz realtime run; a recorder starved of CPU or blocked on its disk does the same)",
          "every sample it never got is counted per topic against the publisher's own sequence numbers, said in one "
          "`DATA LOST` line and in the bag's metadata (`hic_recording`), the recorder exits 4; a recorder that "
          "stops receiving altogether after such a stall (seen: Fast DDS then never delivered to it again) leaves "
          "no gap, only a missing tail: hic run finds the bag holding fewer `/joint_states` than the controller "
          "cycled on and says so. Either way hic run's summary says `recording DATA LOST` and the run fails",
          "hic run: the recording lost data (", "hic run", 1),
)
"""Every fault of the table, in the table's order."""


def fault_table() -> str:
    """The fault table (markdown, docs/faults.md)."""
    rows = ["| fault | what happens | message (where) | exit |", "| --- | --- | --- | --- |"]
    for f in FAULTS:
        message = (f.message.replace("{config}", "FILE").replace("{domain}", "N").replace("{robot_ip}", "ADDRESS")
                   .replace("|", "\\|"))
        rows.append(f"| {f.fault} | {f.happens} | `{message}` ({f.where}) | {f.exit_code} |")
    return "\n".join(rows) + "\n"
