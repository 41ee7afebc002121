# Franka Panda (example-robot-data, fingers locked) under gravity: 6-D pose task, full
# compensation of h, joint impedance sub-task in the 1-D null space.
hic_sim:
  ros__parameters:
    robot: panda
    initial_positions: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
    dt: 0.001
    clock_mode: lockstep
    duration: 2.0

hic_controller:
  ros__parameters:
    use_sim_time: true
    robot: panda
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
    # no use_sim_time: it reads /clock itself (reliably: in lockstep no tick may be lost);
    # use_sim_time would add rclpy's own best-effort /clock subscription, a second take per step
    profile: step
    force: [6.0, -4.0, 8.0]
    start_time: 0.1
