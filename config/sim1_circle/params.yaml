# ROS 2 params file for simulation 1 (every node of the run reads it).
/**:
  ros__parameters:
    robots: [r1, r2]
    wheelbase: 1.9            # [m], as in the paper
    wheel_radius: 0.4         # [m]
    max_steering_angle: 0.6   # [rad]

/plant:
  ros__parameters:
    control_period: 0.025     # [s] T, 6 physics sub-steps of 1/240 s
    world:
      terrain: flat
    r1:
      initial_pose: [20.0, 0.0, 1.5707963267948966]   # on the leader's circle, heading +y
      load: {schedule: constant, initial: 1000.0}
    r2:
      # the virtual robot starts at (20, -5) heading +y; this pose gives (x_e, y_e) = (5, 5)
      initial_pose: [25.0, -10.0, 1.5707963267948966]
      load: {schedule: ramp, initial: 2000.0, rate: -5.0, floor: 0.0}   # [kg], [kg/s]

/r1/leader_planner:
  ros__parameters:
    trajectory:
      type: circle
      center: [0.0, 0.0]      # [m]
      radius: 20.0            # [m]
      speed: 2.0              # [m/s]
      direction: 1            # counter-clockwise
      start_angle: 0.0        # [rad] position angle on the circle at t = 0

/r2/virtual_robot:
  ros__parameters:
    leader: r1
    rho: 5.0                  # [m]
    phi: 0.0                  # [rad]
    variant: exact            # "paper" = eq. 1 as printed (keeps a steady error on curves)
    # The paper switches the formation as a step; the exact virtual robot moves its point
    # smoothly instead, here fast (-90 deg in about 1 s) so the switch is a real transient.
    max_phi_rate: 3.0         # [rad/s]
    max_rho_rate: 5.0         # [m/s]

/**/kinematic_controller:
  ros__parameters: {k1: 1.0, k2: 0.5, k3: 1.0}
