# ROS 2 params file for the convoy3_short scenario (every node of the run reads it).
/**:
  ros__parameters:
    robots: [r1, r2, r3]
    wheelbase: 1.9            # [m]
    wheel_radius: 0.4         # [m]
    max_steering_angle: 0.6   # [rad]

/plant:
  ros__parameters:
    control_period: 0.025
    world:
      terrain: flat
    r1: {initial_pose: [0.0, 0.0, 0.0], load: {schedule: constant, initial: 1000.0}}
    r2: {initial_pose: [-6.0, 0.0, 0.0], load: {schedule: constant, initial: 1000.0}}
    r3: {initial_pose: [-12.0, 0.0, 0.0], load: {schedule: constant, initial: 1000.0}}

/r1/leader_planner:
  ros__parameters:
    trajectory:
      type: route
      waypoints: [0.0, 0.0, 20.0, 0.0, 20.0, 40.0]   # [m]: one left turn
      cruise_speed: 2.0        # [m/s]
      corner_radius: 15.0      # [m]

/r2/virtual_robot:
  ros__parameters: {leader: r1, rho: 6.0, phi: 0.0}
/r3/virtual_robot:
  ros__parameters: {leader: r2, rho: 6.0, phi: 0.0}

/**/kinematic_controller:
  ros__parameters: {k1: 1.0, k2: 0.5, k3: 1.0}
