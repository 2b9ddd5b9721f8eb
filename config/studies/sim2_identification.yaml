# Simulation 2 with the identifier settings that met the 10 % target in simulation 1 with
# sensor noise (study sim1, variant freeze), and with one 2 Hz prefilter for every robot,
# in both characteristic-model modes. Its base
# variant is study sim2's runs of these two modes exactly (same scenario, noise and
# seeds: the same fingerprints, so copied results count as finished here).
study:
  description: Simulation 2, the default identifier against sim 1's freeze settings and a 2 Hz prefilter, in cm_compensation and cm_dynamics
  scenario: sim2_canyon
  duration: 100.0
  seeds: 10
  modes: [cm_compensation, cm_dynamics]
  followers: [r2, r3]
  terrain_seed: true               # every seed its own rough ground, as in study sim2
  noise:                           # study sim2's, unchanged
    odom_position_sigma: 0.01
    odom_yaw_sigma: 0.002
    odom_speed_sigma: 0.01
    odom_yaw_rate_sigma: 0.005
    wheel_speed_sigma: 0.02
    steering_sigma: 0.001
    load_uncertainty: 0.15
    initial_position_sigma: 0.3
    initial_yaw_sigma: 0.02
  variants:
    - name: base
      label: 'default identifier (study sim2)'
      params: {}
    # the leader cruises unexcited: its speed identifier low-passes the regression; the
    # followers' identifiers skip the periods next to a clipped input instead
    - name: identify
      label: 'leader prefiltered, followers skip clipped periods'
      params:
        /r1/inner_loop: {speed.prefilter_cutoff_hz: 0.5}
        /r2/inner_loop: {speed.freeze_when_saturated: true}
        /r3/inner_loop: {speed.freeze_when_saturated: true}
    # one prefilter for every robot at 2 Hz (offline on study sim2's torque-mode runs: speed
    # g0 within 5 % for leader and follower, against 20 % and 16 % at 0.5 Hz)
    - name: prefilter_2hz
      label: 'every robot prefiltered at 2 Hz'
      params:
        /r1/inner_loop: {speed.prefilter_cutoff_hz: 2.0}
        /r2/inner_loop: {speed.prefilter_cutoff_hz: 2.0}
        /r3/inner_loop: {speed.prefilter_cutoff_hz: 2.0}
