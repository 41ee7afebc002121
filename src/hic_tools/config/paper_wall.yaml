# The paper's scenario pushed into a wall (MuJoCo engine): the four-link planar arm, F_ext = [-15, 15] N
# from 0.1 s; a frictionless wall 2 cm to the hand's -x side (its face at x = 0.44284 m, the hand a 2 cm ball at
# x = 0.48284 m). The wall stops the hand 2 cm along x, where the impedance's spring holds Ke_x x 2 cm = 2 N of
# the push and the wall the other 13 N; along y nothing stops it: dX_y = 15 N / Ke_y = 0.15 m, as without the
# wall. The plane of the motion is the joints' (about z): MuJoCo needs no constraint for it. docs/contact.md.
hic_sim:
  ros__parameters:
    robot: planar4
    initial_positions: [1.5707963267948966, -0.7853981633974483, -0.7853981633974483, -0.7853981633974483]
    dt: 0.001
    integrator: rk4
    clock_mode: lockstep
    duration: 2.0
    engine: mujoco
    scene_objects:
      - "{name: wall, shape: box, position: [0.43284, 0.2, 0.0], size: [0.01, 0.6, 0.1], friction: 0.0}"

hic_controller:
  ros__parameters:
    use_sim_time: true
    robot: planar4
    mode: hic                       # or: impedance (conventional, eqs. 3-5)
    # Me near the arm's own inertia at the hand (Lambda's eigenvalues 11.2 and 13.4 kg here): with the paper's
    # 1 kg the law's (Lambda Me^-1 - I) F_ext feeds the wall's force back elevenfold and the contact chatters
    # (the F/T's std 75 N); the damping keeps each axis critically damped, B = 2 sqrt(K Me)
    ee_inertia: [12.0, 12.0]        # Me [kg]
    ee_damping: [69.3, 69.3]        # Be [N s/m]
    ee_stiffness: [100.0, 100.0]    # Ke [N/m]
    joint_inertia: [0.1, 0.01, 0.1, 0.01]        # Mj [kg m^2]
    joint_damping: [20.0, 2.0, 20.0, 2.0]        # Bj [N m s/rad]
    joint_stiffness: [1000.0, 100.0, 1000.0, 100.0]  # Kj [N m/rad]
    nullspace_weights: [50.0, 1.0, 50.0, 1.0]    # W
    compensation: task              # the paper's tau_comp = (Jbar J)^T h
    accel_source: model
    # the paper's behaviour: no torque-rate limit (its HIC gains need >= 1.5 kN·m/s of torque slew for the
    # 15 N step: at the 1 kN·m/s default the exact loop runs away, see the README's safety section)
    max_effort_rate: []

hic_disturbance:
  ros__parameters:
    # no use_sim_time: it reads /clock itself (reliably: in lockstep no tick may be lost);
    # use_sim_time would add rclpy's own best-effort /clock subscription, a second take per step
    profile: step
    force: [-15.0, 15.0, 0.0]
    start_time: 0.1
