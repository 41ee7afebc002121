# Franka FR3 through libfranka: the controller inside the robot's own 1 kHz loop (hic_robot, interface franka).
# robot_ip sim (the default) starts the simulated FR3 -- franky-sim, a MuJoCo FR3 that speaks libfranka's
# network protocol on loopback -- in a process of its own; the disturbance node's step pushes its hand.
# On a real arm: -p hic_robot.robot_ip:=<the robot's FCI address> (read docs/franka.md first). An FR3 only: a Panda
# (Franka Emika Robot) needs libfranka < 0.10, and hic's pylibfranka is 0.21.3.
# The URDF is franky-sim's FR3 (7 arm joints; the fingers locked); the robot adds gravity itself.
hic_robot:
  ros__parameters:
    interface: franka
    robot_ip: sim
    robot_description_file: package://franky_sim/assets/fr3.urdf
    # the joints' drives, armature (rotor inertia) and friction, from franky-sim's MJCF: the plant it simulates.
    # The URDF has no armature, and on the FR3's wrist it is most of the inertia (docs/friction.md). On a real arm
    # these are its own (identified, or the vendor's), not the simulator's.
    joint_dynamics_file: package://franky_sim/assets/fr3.xml
    friction_compensation: true     # the joints' friction of joint_dynamics_file given back while they move; on a
                                    # real arm: false until the values are that arm's (too much drives the arm)
    joints: [fr3_joint1, fr3_joint2, fr3_joint3, fr3_joint4, fr3_joint5, fr3_joint6, fr3_joint7]
    ee_frame: fr3_hand_tcp
    task: pose
    mode: hic
    gravity_by_robot: true          # libfranka: the torque sent is on top of the robot's own gravity torque
    wrench_source: robot            # -O_F_ext_hat_K, the robot's estimate (the simulator's: the wrench it applies)
    initial_positions: [0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785]   # the simulated robot's start
    duration: 5.0                   # [s] of the robot's time; 0 = until stopped
    compensation: full
    ee_inertia: [2.0, 2.0, 2.0, 0.2, 0.2, 0.2]
    ee_damping: [90.0, 90.0, 90.0, 16.0, 16.0, 16.0]      # about critical for ee_inertia
    ee_stiffness: [1000.0, 1000.0, 1000.0, 300.0, 300.0, 300.0]
    joint_inertia: [0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
    joint_damping: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0]
    joint_stiffness: [50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0]
    nullspace_weights: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    effort_limits: [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]
    stability_guard: true

hic_disturbance:
  ros__parameters:
    profile: step
    force: [20.0, 0.0, -25.0]       # [N] world frame, at the hand (the controller's ee_frame), from 1 s:
                                    # F/K = 20 mm and -25 mm
    start_time: 1.0
    preview: 0.0
