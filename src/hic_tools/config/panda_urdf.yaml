# config/panda.yaml through the URDF file, the way any arm is configured: the same run, step for step.
hic_sim:
  ros__parameters:
    robot_description_file: package://example-robot-data/robots/panda_description/urdf/panda.urdf
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
    ee_frame: panda_hand            # the fingers are locked (at the URDF's neutral): several tips otherwise
    initial_positions: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
    dt: 0.001
    clock_mode: lockstep
    duration: 2.0

hic_controller:
  ros__parameters:
    use_sim_time: true
    robot_description_file: package://example-robot-data/robots/panda_description/urdf/panda.urdf
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
    ee_frame: panda_hand
    task: pose
    mode: hic
    ee_inertia: [1.0, 1.0, 1.0, 0.1, 0.1, 0.1]
    ee_damping: [40.0, 40.0, 40.0, 4.47, 4.47, 4.47]
    ee_stiffness: [400.0, 400.0, 400.0, 50.0, 50.0, 50.0]
    joint_inertia: [0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
    joint_damping: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0]
    joint_stiffness: [50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0]
    nullspace_weights: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    compensation: full
    effort_limits: [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]

hic_disturbance:
  ros__parameters:
    profile: step
    force: [6.0, -4.0, 8.0]
    start_time: 0.1
