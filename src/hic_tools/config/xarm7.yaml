# UFactory xArm 7 from its URDF (example-robot-data): 6-D pose task, gravity, full compensation; the
# joint impedance lives in the 1-D null space. Effort and velocity limits come from the URDF.
hic_sim:
  ros__parameters:
    robot_description_file: package://example-robot-data/robots/xarm_description/urdf/xarm7.urdf
    ee_frame: link7
    initial_positions: [0.0, -0.5, 0.0, 0.5, 0.0, 1.0, 0.0]
    dt: 0.001
    duration: 2.0

hic_controller:
  ros__parameters:
    use_sim_time: true
    robot_description_file: package://example-robot-data/robots/xarm_description/urdf/xarm7.urdf
    ee_frame: link7
    task: pose
    compensation: full
    ee_inertia: [1.0, 1.0, 1.0, 0.1, 0.1, 0.1]
    ee_damping: [40.0, 40.0, 40.0, 4.47, 4.47, 4.47]
    ee_stiffness: [400.0, 400.0, 400.0, 50.0, 50.0, 50.0]

hic_disturbance:
  ros__parameters:
    profile: step
    force: [5.0, 0.0, -5.0]
    start_time: 0.1
