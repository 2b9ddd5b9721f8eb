# Example params file for the plant node (sim_bridge plant_node, console script `plant`):
# two robots on flat ground, lockstep stepping.
#   plant --ros-args --params-file config/plant_example.yaml
# Parameters shared with other nodes (wheelbase, wheel_radius, max_steering_angle) would
# normally sit under `/**:` in a scenario's params file; they are repeated here so that
# this file stands alone.
plant:
  ros__parameters:
    robots: [r1, r2]
    control_period: 0.025          # [s] T
    physics_substeps: 6            # physics step T/6 = 1/240 s
    mode: lockstep                 # lockstep | realtime
    missing_command_policy: wait   # wait (never step without every command) | hold | stop
    stall_timeout: 30.0            # [s wall] wait: no command this long ends the run (exit 3)
    lockstep_timeout: 1.0          # [s wall] hold/stop: then apply the policy; wait: log it
    command_timeout: 0.15          # [s wall] realtime watchdog
    startup_timeout: 10.0          # [s wall] wait for command publishers before t = 0
    duration: 0.0                  # [s sim] 0 = until stopped
    progress_period: 5.0           # [s wall] progress log lines
    marker_period: 0.25            # [s sim] /plant/markers
    wheelbase: 1.9                 # [m]
    wheel_radius: 0.4              # [m]
    max_steering_angle: 0.6        # [rad]
    max_drive_torque: 4000.0       # [N m] total of both rear wheels
    max_steering_torque: 400.0     # [N m]
    world:
      terrain: flat                # flat | rough
      rough:
        amplitude: 0.15            # [m]
        wavelength: 4.0            # [m]
        seed: 0
        sphere_wheels: false       # true: wheels collide as spheres (faster, docs/design.md)
        solver_iterations: 50
        cone_friction: true        # false: pyramid friction (faster, docs/design.md)
        solver_residual: 1.0e-7    # solver stops below this residual (PyBullet's default)
      canyon:
        enabled: false
        centre_xy: [30.0, 0.0]     # [m]
        width: 6.0                 # [m] between the walls' inner faces
        length: 30.0               # [m]
      friction_patches:            # one entry per patch in friction; 2 per patch in centres/sizes
        centres: [20.0, 0.0]       # [m] x, y
        sizes: [4.0, 4.0]          # [m]
        friction: [0.4]
    r1:
      initial_pose: [0.0, 0.0, 0.0]    # x [m], y [m], yaw [rad]
      actuator: effort                 # effort (cmd_effort) | drive (cmd_drive)
      load:
        schedule: constant
        initial: 2000.0                # [kg]
    r2:
      initial_pose: [-5.0, -5.0, 0.0]
      actuator: effort
      load:
        schedule: ramp                 # simulation 1: 2000 kg, minus 5 kg every second
        initial: 2000.0                # [kg]
        rate: -5.0                     # [kg/s]
        floor: 0.0                     # [kg]
