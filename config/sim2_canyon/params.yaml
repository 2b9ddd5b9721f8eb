# ROS 2 params file for simulation 2 (every node of the run reads it).
/**:
  ros__parameters:
    robots: [r1, r2, r3]
    wheelbase: 1.9            # [m], as in the paper
    wheel_radius: 0.4         # [m]
    max_steering_angle: 0.6   # [rad]

/plant:
  ros__parameters:
    control_period: 0.025
    # r3 is stepped in a second process, in parallel with r1 and r2 (rough ground's
    # physics is most of a period). The robots stay metres apart, so they move exactly as
    # in one world (the same formation errors, bit for bit); were two of different
    # worlds to come within reach, the plant would warn that they cannot collide.
    physics_workers: 1
    world:
      terrain: rough
      rough:
        amplitude: 0.15       # [m] peak height of the bumps
        wavelength: 4.0       # [m]
        extent: 160.0         # [m] side of the square heightfield
        resolution: 0.4       # [m] grid spacing
        centre_xy: [15.0, 0.0]
        seed: 7
      canyon:
        enabled: true
        centre_xy: [0.0, 0.0] # the route runs along +x through it
        heading: 0.0
        length: 30.0          # [m], x from -15 to 15
        width: 6.0            # [m] free passage between the walls
        wall_height: 3.0
    # Start in the wedge: r2 7 m behind and 30 deg to the right, r3 to the left.
    r1: {initial_pose: [-45.0, 0.0, 0.0], load: {schedule: constant, initial: 2000.0}}
    r2: {initial_pose: [-51.0622, -3.5, 0.0], load: {schedule: constant, initial: 2000.0}}
    r3: {initial_pose: [-51.0622, 3.5, 0.0], load: {schedule: constant, initial: 2000.0}}

/r1/leader_planner:
  ros__parameters:
    trajectory:
      type: route
      waypoints: [-45.0, 0.0, 75.0, 0.0]   # [m] x0, y0, x1, y1: straight through the canyon
      cruise_speed: 1.5                    # [m/s]

# The paper's virtual robot (eq. 1): on this straight route it has no steady error, and it
# takes the leader's heading rather than differentiating the offset point, which on rough
# ground would pass the leader's bumpy yaw rate, times rho, into the reference heading.
# Formation switches are steps, as in the paper.
/r2/virtual_robot:
  ros__parameters: {leader: r1, rho: 7.0, phi: 0.5235987755982988, variant: paper}
/r3/virtual_robot:
  ros__parameters: {leader: r1, rho: 7.0, phi: -0.5235987755982988, variant: paper}

/**/kinematic_controller:
  ros__parameters: {k1: 1.0, k2: 0.5, k3: 1.0}
