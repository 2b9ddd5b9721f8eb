# ROS 2 params file for the convoy6 scenario (every node of the run reads it).
/**:
  ros__parameters:
    robots: [r1, r2, r3, r4, r5, r6]
    wheelbase: 1.9            # [m]
    wheel_radius: 0.4         # [m]
    max_steering_angle: 0.6   # [rad]

/plant:
  ros__parameters:
    control_period: 0.025
    world:
      terrain: flat
    # In a column at rest, 6 m apart, each exactly on its virtual robot.
    r1: {initial_pose: [0.0, 0.0, 0.0], load: {schedule: constant, initial: 1000.0}}
    r2: {initial_pose: [-6.0, 0.0, 0.0], load: {schedule: constant, initial: 1000.0}}
    r3: {initial_pose: [-12.0, 0.0, 0.0], load: {schedule: constant, initial: 1000.0}}
    r4: {initial_pose: [-18.0, 0.0, 0.0], load: {schedule: constant, initial: 1000.0}}
    r5: {initial_pose: [-24.0, 0.0, 0.0], load: {schedule: constant, initial: 1000.0}}
    r6: {initial_pose: [-30.0, 0.0, 0.0], load: {schedule: constant, initial: 1000.0}}

# A left turn at (40, 0) and a right turn at (40, 40), both with 15 m arcs (clothoid
# transitions of 3 m), 2 m/s; from rest, ending at rest at (100, 40) once the last robot
# has left the second turn.
/r1/leader_planner:
  ros__parameters:
    trajectory:
      type: route
      waypoints: [0.0, 0.0, 40.0, 0.0, 40.0, 40.0, 100.0, 40.0]   # [m]
      cruise_speed: 2.0        # [m/s]
      corner_radius: 15.0      # [m]

# Each robot follows the one ahead (a chain): formation "convoy" of config/formations.yaml.
/r2/virtual_robot:
  ros__parameters: {leader: r1, rho: 6.0, phi: 0.0}
/r3/virtual_robot:
  ros__parameters: {leader: r2, rho: 6.0, phi: 0.0}
/r4/virtual_robot:
  ros__parameters: {leader: r3, rho: 6.0, phi: 0.0}
/r5/virtual_robot:
  ros__parameters: {leader: r4, rho: 6.0, phi: 0.0}
/r6/virtual_robot:
  ros__parameters: {leader: r5, rho: 6.0, phi: 0.0}

/**/kinematic_controller:
  ros__parameters: {k1: 1.0, k2: 0.5, k3: 1.0}
