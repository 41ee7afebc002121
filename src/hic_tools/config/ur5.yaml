# Universal Robots UR5 from its URDF (example-robot-data): 6 joints, 3-D position task, so the joint
# impedance has a 3-D null space; gravity, full compensation.
hic_sim:
  ros__parameters:
    robot_description_file: package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf
    ee_frame: tool0
    initial_positions: [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
    dt: 0.001
    duration: 2.0

hic_controller:
  ros__parameters:
    use_sim_time: true
    robot_description_file: package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf
    ee_frame: tool0
    task: position
    compensation: full
    ee_inertia: [2.0, 2.0, 2.0]
    ee_damping: [56.6, 56.6, 56.6]
    ee_stiffness: [400.0, 400.0, 400.0]

hic_disturbance:
  ros__parameters:
    profile: step
    force: [0.0, 8.0, -8.0]
    start_time: 0.1
