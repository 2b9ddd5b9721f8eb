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
  claims:
    - {name: 'the adaptive loop converges faster (start)', metric: r2.seg0.settling_s,
       better: cm_dynamics, than: pid}
    - {name: 'the adaptive loop converges faster (after the switch)', metric: r2.seg1.settling_s,
       better: cm_dynamics, than: pid}
    - {name: 'smaller integrated error after the switch', metric: r2.seg1.iae_position_m_s,
       better: cm_dynamics, than: pid}
    - {name: 'tighter speed tracking', metric: r2.speed.tracking_rms,
       better: cm_dynamics, than: pid}
