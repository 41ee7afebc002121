# Franka Panda (config/panda.yaml: 6-D pose task, gravity, full compensation) with an impedance point at the elbow
# (panda_link4, position task): a push at the elbow, the hand holds its pose. The pose task leaves the arm one
# null-space direction (the elbow's swivel about the shoulder-wrist line): the elbow yields softly along it
# (HicStatus.point_rank 1) and is held by the hand's task in the others.
hic_sim:
  ros__parameters:
    robot: panda
    initial_positions: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
    dt: 0.001
    clock_mode: lockstep
    duration: 1.5
    wrench_topics: [/elbow/external_wrench]
    ft_frames: [panda_link4]
    publish_external_torques: true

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
    points: [elbow]
    point_frames: [panda_link4]
    point_tasks: [position]
    point_inertia: [1.0, 1.0, 1.0]         # Mp [kg]
    point_damping: [40.0, 40.0, 40.0]      # Bp [N s/m]
    point_stiffness: [200.0, 200.0, 200.0] # Kp [N/m]: a soft elbow
    point_force_source: wrench

elbow/hic_disturbance:
  ros__parameters:
    profile: step
    force: [0.0, 8.0, 0.0]
    start_time: 0.1
    apply_frame: panda_link4
