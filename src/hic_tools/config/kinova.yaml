# Your own arm, worked example: Kinova Jaco2 6-DOF (j2s6s200) from example-robot-data, not a hic built-in.
# Three of its joints are continuous (no position limits): hic takes their JointState angles as they are.
# The URDF's <limit effort/velocity> become effort_limits and the runaway speed check.
hic_sim:
  ros__parameters:
    robot_description_file: package://example-robot-data/robots/kinova_description/robots/kinova.urdf
    ee_frame: j2s6s200_end_effector   # the URDF's tip has fingers too: name the hand
    initial_positions: [0.0, 3.5, 1.5, 2.0, 2.5, 0.0]
    duration: 2.0

hic_controller:
  ros__parameters:
    use_sim_time: true
    robot_description_file: package://example-robot-data/robots/kinova_description/robots/kinova.urdf
    ee_frame: j2s6s200_end_effector
    task: position                    # 3-D task, 6 joints: the joint impedance has a 3-D null space
    compensation: full                # gravity
    ee_inertia: [2.0, 2.0, 2.0]       # Me [kg]
    ee_damping: [56.6, 56.6, 56.6]    # Be [N s/m]: critically damped
    ee_stiffness: [400.0, 400.0, 400.0]  # Ke [N/m]
    joint_inertia: [0.02, 0.02, 0.02, 0.02, 0.02, 0.02]
    joint_damping: [2.0, 2.0, 2.0, 2.0, 2.0, 2.0]
    joint_stiffness: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]

hic_disturbance:
  ros__parameters:
    profile: step
    force: [3.0, 0.0, -3.0]
    start_time: 0.1
