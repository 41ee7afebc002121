# One control cycle of the hic controller: what it commanded and why.
# Vectors in joint space follow joint_names; task-space vectors follow the task
# (planar: [x, y]; position: [x, y, z]; pose: [x, y, z, rx, ry, rz] with the
# rotation error as the SO(3) log [rad]). All in SI units.

std_msgs/Header header          # stamp = the JointState the cycle used

string mode                     # "hic" or "impedance"
string task                     # "planar", "position" or "pose"
string[] joint_names

float64[] tau                   # commanded joint torque [N·m] (after limits)
float64[] tau_effector          # end-effector impedance part, eq. (4) [N·m]
float64[] tau_comp              # compensation part, eq. (5) or full h [N·m]
float64[] tau_add_star          # joint impedance demand tau*_add, eq. (13) [N·m]
float64[] tau_add               # projected sub-task torque Gamma tau*_add, eq. (11) [N·m]

float64[] ee_error              # dX = X - X_d [m, rad] (after a stop: the arm's, from the model's kinematics)
float64[] ee_error_rate         # dX_dot [m/s, rad/s]
float64[] f_ext                 # external wrench used by the law, task space [N, N·m]

float64 nullspace_leak          # ||Jbar^T tau_add|| [N·m-equivalent]; 0 by construction
float64 lambda_condition        # condition number of the task-space inertia Lambda
float64 manipulability          # sqrt(det(J M^-1 J^T)), inertia-weighted
float64 compute_time_us         # wall time of the law for this cycle [us]
uint32 parameter_revision       # accepted parameter changes so far (scripts/hic check pairs it with /parameter_events)

# Fault flags (any true: the effort was zeroed, held, or clipped; see fault_message)
bool input_stale                # joint states or wrench older than the timeout
bool input_rejected             # last input message malformed (NaN, missing names, lengths)
bool singular                   # J near singular: regularised inverse used
bool torque_saturated           # at least one joint clipped to effort_limits
bool runaway_stopped            # runaway detected: controller in safe stop
string safe_stop                # the stop acting: "" (none), "zero", or the brake's "braking" / "holding" (safe_stop)
float64 safe_stop_since         # [s] the stopped cycle's time (the header's clock); NaN while running
float64 safe_stop_max_speed     # [rad/s] the largest |joint velocity| since the stop (0 while running)
float64 safe_stop_time_constant # [s] the brake's time constant T in force (set for the loop's lag and rate limit); NaN: no brake
float64 state_age               # [s] how old the joint state was when its cycle ran, on the loop's clock (0: not measured)
string fault_message            # human-readable reason of the most recently raised active fault, "" if none

# Protections acting this cycle (not faults: the controller works as configured; see the README's safety section)
bool effort_rate_limited        # max_effort_rate clipped at least one joint's step
bool gain_ramp_active           # a gain change is being blended in (gain_ramp_time)
bool target_moving              # the target limiter is moving X_d or theta_d towards a new goal
bool joint_limit_active         # a joint is inside joint_limit_margin: repulsion in the sub-task
bool joint_limit_clamped        # the hard joint-limit clamp changed tau (may move the end-effector)
bool stability_guard_active     # the stability guard has faded the sub-task (HIC mode; stability_guard)
float64 stability_guard_stage   # how far: 0 none, 1 W -> I, 2 and no Mj, 3 and no Kj (a damper left)
float64 growth_rate             # fastest growth rate of the law's frozen closed loop, last linearisation [1/s]; NaN: not watched
bool tank_acting                # the passivity tank scaled the command this cycle (passivity tank; see docs/passivity.md)
float64 tank_energy             # [J] the end-effector law's tank after this cycle; NaN: passivity none
float64 tank_subtask_energy     # [J] the sub-task's own tank; NaN: passivity none
float64 tank_scale              # the scale of the end-effector law's non-passive rest this cycle (1: as the law asks)
float64 tank_subtask_scale      # the sub-task's scale this cycle (1: as the law asks; it is given up first)

# Since the controller started: what `scripts/hic run` summarises from the newest status
uint64 cycles                   # control cycles run so far
float64 max_nullspace_leak      # largest nullspace_leak so far [N·m-equivalent]
float64 max_ee_error            # largest |ee_error| so far [m, rad]
float64[] max_joint_motion      # largest |theta - theta at the first cycle| per joint so far [rad]
string[] faults_seen            # every fault raised so far ("input stale", "singular posture", ...)
uint64 robot_periods            # a robot that paces the loop (hic_robot, interface franka): its 1 ms periods since the first state; 0: no such robot
uint64 robot_periods_missed     # of them, the periods that passed without a command in time (the robot's own clock)

# Impedance points (the points parameter; empty without points): vectors stacked over the points' task rows
# in points order (planar point: x, y; position: x, y, z; pose: x, y, z, rx, ry, rz)
string[] point_names
uint32[] point_dims             # task rows of each point
float64[] point_error           # dx_p = x_p - x_p,d [m, rad]
float64[] point_error_rate      # dx_p_dot [m/s, rad/s]
float64[] point_force           # F_p the law used, measured or estimated from the joint torques [N, N·m]
float64[] tau_points            # the points' torque (part of tau_add) [N·m]
uint32[] point_rank             # per point level: the directions the null space above leaves it (clamp: point_singular_threshold)

float64[] position              # theta the cycle used [rad], joint_names order (what a viewer of ~/status_view draws)
