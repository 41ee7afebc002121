# Two arms, two controllers: Rethink Baxter (example-robot-data), one hic_controller per arm in its own
# namespace, as two JointGroupEffortControllers in ros2_control: /left_arm/effort_controller/commands and
# /right_arm/effort_controller/commands. The sim simulates both arms (head and grippers locked) and
# applies each group's efforts to its joints; each arm is pushed by its own disturbance at its gripper.
hic_sim:
  ros__parameters:
    robot_description_file: package://example-robot-data/robots/baxter_description/urdf/baxter.urdf
    joints: [left_s0, left_s1, left_e0, left_e1, left_w0, left_w1, left_w2,
             right_s0, right_s1, right_e0, right_e1, right_w0, right_w1, right_w2]
    initial_positions: [0.3, -0.9, -0.2, 1.9, 0.1, 0.6, 0.0,
                        -0.3, -0.9, 0.2, 1.9, -0.1, 0.6, 0.0]   # shoulders within their 50 N·m
    effort_groups: [left_arm, right_arm]
    group_joints:
      left_arm: [left_s0, left_s1, left_e0, left_e1, left_w0, left_w1, left_w2]
      right_arm: [right_s0, right_s1, right_e0, right_e1, right_w0, right_w1, right_w2]
    group_ee_frames:
      left_arm: left_gripper
      right_arm: right_gripper
    dt: 0.001
    duration: 2.0

left_arm/hic_controller:
  ros__parameters:
    use_sim_time: true
    robot_description_file: package://example-robot-data/robots/baxter_description/urdf/baxter.urdf
    joints: [left_s0, left_s1, left_e0, left_e1, left_w0, left_w1, left_w2]
    ee_frame: left_gripper
    task: position                  # 3-D task, 7 joints: a 4-D null space for the joint impedance
    compensation: full
    ee_inertia: [2.0, 2.0, 2.0]
    ee_damping: [56.6, 56.6, 56.6]
    ee_stiffness: [400.0, 400.0, 400.0]

right_arm/hic_controller:
  ros__parameters:
    use_sim_time: true
    robot_description_file: package://example-robot-data/robots/baxter_description/urdf/baxter.urdf
    joints: [right_s0, right_s1, right_e0, right_e1, right_w0, right_w1, right_w2]
    ee_frame: right_gripper
    task: position
    compensation: full
    ee_inertia: [2.0, 2.0, 2.0]
    ee_damping: [56.6, 56.6, 56.6]
    ee_stiffness: [400.0, 400.0, 400.0]

left_arm/hic_disturbance:
  ros__parameters:
    profile: step
    force: [0.0, 0.0, -6.0]         # world frame, at the left gripper (/left_arm/external_wrench)
    start_time: 0.1

right_arm/hic_disturbance:
  ros__parameters:
    profile: step
    force: [4.0, 0.0, 0.0]
    start_time: 0.1
