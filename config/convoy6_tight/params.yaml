# ROS 2 params file for the convoy6_tight scenario (every node of the run reads it).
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

# A left turn at (40, 0) and a right turn at (40, 40), both with 8 m arcs (clothoid
# transitions of 3 m), 2 m/s; from rest, ending at rest at (100, 40) once the last robot
# has left the second turn.
/r1/leader_planner:
  ros__parameters:
    trajectory:
      type: route
      waypoints: [0.0, 0.0, 40.0, 0.0, 40.0, 40.0, 100.0, 40.0]   # [m]
      cruise_speed: 2.0        # [m/s]
      corner_radius: 8.0       # [m]

# Each robot follows the one ahead (a chain): formation "convoy" of config/formations.yaml.
# r2 follows r1's planned path (head_reference: path), not eq. 1 on r1's odometry as in
# convoy6: eq. 1's point 6 m behind r1 swings out in r1's turns, so r2's reference speed
# rises by up to sqrt(1 + (rho / R)^2) - 1 = 25 % on 8 m turns, and every robot behind,
# following at an arc-length delay, takes its leader's current speed: r6, in its first
# turn while r1 drove the second, peaked 14 % above r5 (smooth_path; bench/convoy.md).
/r2/virtual_robot:
  ros__parameters: {leader: r1, rho: 6.0, phi: 0.0, head_reference: path}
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
