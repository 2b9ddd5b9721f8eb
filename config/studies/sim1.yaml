# Study (a): simulation 1 of the paper (time-varying load, a formation switch at 60 s),
# the characteristic-model inner loop against the PID tuned at the nominal load.
study:
  description: Simulation 1, cm_dynamics against pid, 10 seeds of noise, load and start
  scenario: sim1_circle
  duration: 120.0
  seeds: 10
  modes: [cm_dynamics, pid]
  followers: [r2]
  noise: &noise
    odom_position_sigma: 0.01      # [m]
    odom_yaw_sigma: 0.002          # [rad]
    odom_speed_sigma: 0.01         # [m/s]
    odom_yaw_rate_sigma: 0.005     # [rad/s]
    wheel_speed_sigma: 0.02        # [rad/s]
    steering_sigma: 0.001          # [rad]
    load_uncertainty: 0.15         # true load = nominal x U[0.85, 1.15]
    initial_position_sigma: 0.3    # [m]
    initial_yaw_sigma: 0.02        # [rad]
  # base: the study's noise as above; quiet: no sensor noise, only the uncertain load and
  # start (the paper's simulation is noise-free: this is its claim on its own terms)
  variants:
    # with sensor noise the characteristic-model loops low-pass what their speed-axis
    # identifier regresses (prefilter_cutoff_hz: plain RLS drifts with noisy increments;
    # the PID runs ignore it)
    - name: base
      label: 'sensor noise, uncertain load and start'
      params:
        /r1/inner_loop: {speed.prefilter_cutoff_hz: 0.5}
        /r2/inner_loop: {speed.prefilter_cutoff_hz: 0.5}
    # the follower's noisy reference keeps its torque at the limit about half the time, and
    # the tyres give less than the rigid-rolling model there: its speed identifier skips
    # the periods next to a clipped input instead of low-passing (the prefilter smears
    # those periods into every sample); the leader, never clipped, keeps the prefilter
    - name: freeze
      label: 'sensor noise, the follower identifies only from unclipped periods'
      params:
        /r1/inner_loop: {speed.prefilter_cutoff_hz: 0.5}
        /r2/inner_loop: {speed.prefilter_cutoff_hz: 0.0, speed.freeze_when_saturated: true}
    # one prefilter for both robots, at 2 Hz: replayed offline on this study's base runs it
    # brought both robots' speed g0 under 10 % (the leader 5 %, the follower 7 %; 0.5 Hz:
    # 3 % and 23 %), also on sim 2's rough ground
    - name: prefilter_2hz
      label: 'sensor noise, both robots prefiltered at 2 Hz'
      params:
        /r1/inner_loop: {speed.prefilter_cutoff_hz: 2.0}
        /r2/inner_loop: {speed.prefilter_cutoff_hz: 2.0}
    - name: quiet
      label: 'no sensor noise (uncertain load and start)'
      params:
        plant: {noise.odom_position_sigma: 0.0, noise.odom_yaw_sigma: 0.0,
                noise.odom_speed_sigma: 0.0, noise.odom_yaw_rate_sigma: 0.0,
                noise.wheel_speed_sigma: 0.0, noise.steering_sigma: 0.0}
  # Settling of the position error (0.2 m): with sensor noise the heading error jitters
  # beyond the 2 degree angle tolerance of the full settling time (also in the tables).
  claims:
    - {name: 'the adaptive loop converges faster (start)', metric: r2.seg0.settling_position_s,
       better: cm_dynamics, than: pid}
    - {name: 'the adaptive loop converges faster (after the switch)', metric: r2.seg1.settling_position_s,
       better: cm_dynamics, than: pid}
    - {name: 'smaller integrated error after the switch', metric: r2.seg1.iae_position_m_s,
       better: cm_dynamics, than: pid}
    - {name: 'tighter speed tracking', metric: r2.speed.tracking_rms,
       better: cm_dynamics, than: pid}
