# The Panda above a table, MuJoCo engine: the fingertips start 1 cm above the table's top (z = 0.467 m); from
# 0.1 s the disturbance pushes the hand down with 20 N. The table stops it 1 cm down: the hand's F/T sensor
# reads the push and the table's reaction together, -20 N + 16 N = -4 N = -Ke_z x 1 cm, what the impedance's
# spring holds. docs/contact.md.
hic_sim:
  ros__parameters:
    robot: panda
    initial_positions: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
    dt: 0.001
    clock_mode: lockstep
    duration: 2.0
    engine: mujoco
    scene_objects:
      - "{name: table, shape: box, position: [0.5, 0.0, 0.44737], size: [0.25, 0.4, 0.02], friction: 0.5}"

hic_controller:
  ros__parameters:
    use_sim_time: true
    robot: panda
    task: pose
    mode: hic
    # Me near the arm's own inertia at the hand: with config/panda.yaml's 1 kg the law's inertia shaping,
    # (Lambda Me^-1 - I) F_ext, amplifies the measured contact force and the contact chatters (docs/contact.md);
    # the damping keeps each axis critically damped (B = 2 sqrt(K Me))
    ee_inertia: [3.0, 3.0, 3.0, 0.3, 0.3, 0.3]
    ee_damping: [69.3, 69.3, 69.3, 7.75, 7.75, 7.75]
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
    force: [0.0, 0.0, -20.0]
    start_time: 0.1
