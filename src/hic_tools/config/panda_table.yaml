# The Panda pressing on a table and sliding along it, MuJoCo engine (issue #27's scenario). The fingertips start
# 1 cm above the table's top (z = 0.467 m, friction 0.5). The target is scripted (target_schedule): at once 2 cm
# below the surface (3 cm below the hand's start), then at 2 s 20 cm along +y, travelled at max_target_velocity
# 0.05 m/s. The hand presses with Ke_z x (2 cm - the pad's ~1 mm) = 7.6 N and drags friction behind it. The
# table is a soft pad (contact_impedance): on MuJoCo's default stiff contact the sliding finger hops and the
# normal force chatters. Nobody pushes (the disturbance is off). docs/contact.md.
hic_sim:
  ros__parameters:
    robot: panda
    initial_positions: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
    dt: 0.001
    clock_mode: lockstep
    duration: 8.0
    engine: mujoco
    scene_objects:
      - "{name: table, shape: box, position: [0.5, 0.0, 0.44737], size: [0.25, 0.4, 0.02], friction: 0.5, contact_impedance: [0.1, 0.95, 0.01]}"

hic_controller:
  ros__parameters:
    use_sim_time: true
    robot: panda
    task: pose
    mode: hic
    # as config/panda_table_push.yaml: Me near the arm's own inertia at the hand, each axis critically damped
    ee_inertia: [3.0, 3.0, 3.0, 0.3, 0.3, 0.3]
    ee_damping: [69.3, 69.3, 69.3, 7.75, 7.75, 7.75]
    ee_stiffness: [400.0, 400.0, 400.0, 50.0, 50.0, 50.0]
    joint_inertia: [0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
    joint_damping: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0]
    joint_stiffness: [50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0]
    nullspace_weights: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    compensation: full
    effort_limits: [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]
    max_target_velocity: [0.05, 0.5]    # [m/s, rad/s] the slide's speed
    target_schedule:
      - "{t: 0.01, offset: [0.0, 0.0, -0.03]}"    # 2 cm into the table
      - "{t: 2.0, offset: [0.0, 0.2, -0.03]}"     # then 20 cm along the table, still 2 cm in

hic_disturbance:
  ros__parameters:
    profile: none
