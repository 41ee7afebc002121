# The paper's arm and gains (config/paper_4link.yaml) with an impedance point at the elbow (link2_tip, the end of
# link 2): a step push at the elbow only, the hand holds (hic_controller.points; README "Impedance points").
# The elbow's target: Mp 1 kg, Bp 40 N s/m, Kp 400 N/m (critically damped, 20 rad/s): a 10 N push moves it
# 25 mm per axis. 4 joints - 2 hand rows leave exactly the elbow's plane: the joint impedance gets nothing here.
hic_sim:
  ros__parameters:
    robot: planar4
    initial_positions: [1.5707963267948966, -0.7853981633974483, -0.7853981633974483, -0.7853981633974483]
    dt: 0.001
    integrator: rk4
    clock_mode: lockstep
    duration: 1.5
    wrench_topics: [/elbow/external_wrench]   # the elbow disturbance's (it names link2_tip in frame_id)
    ft_frames: [link2_tip]                   # an F/T sensor at the elbow: ft_sensor/link2_tip/wrench
    publish_external_torques: true           # external_joint_torques, for point_force_source joint_torques

hic_controller:
  ros__parameters:
    use_sim_time: true
    robot: planar4
    mode: hic
    ee_inertia: [1.0, 1.0]
    ee_damping: [20.0, 20.0]
    ee_stiffness: [100.0, 100.0]
    joint_inertia: [0.1, 0.01, 0.1, 0.01]
    joint_damping: [20.0, 2.0, 20.0, 2.0]
    joint_stiffness: [1000.0, 100.0, 1000.0, 100.0]
    nullspace_weights: [50.0, 1.0, 50.0, 1.0]
    compensation: task
    accel_source: model
    max_effort_rate: []
    points: [elbow]
    point_frames: [link2_tip]
    point_tasks: [position]
    point_inertia: [1.0, 1.0]          # Mp [kg]
    point_damping: [40.0, 40.0]        # Bp [N s/m]
    point_stiffness: [400.0, 400.0]    # Kp [N/m]
    point_force_source: wrench         # or joint_torques (external_joint_torques, as a Franka estimates)

# the push at the elbow: a second disturbance, in the namespace elbow (/elbow/external_wrench)
elbow/hic_disturbance:
  ros__parameters:
    profile: step
    force: [10.0, -10.0, 0.0]
    start_time: 0.1
    apply_frame: link2_tip
