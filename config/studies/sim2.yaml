# Study (b): simulation 2 of the paper (rough terrain, a canyon, two formation switches):
# the compensation loop on top of the robots' own drive modules against none, and the two
# torque-mode loops for reference.
study:
  description: Simulation 2, cm_compensation against passthrough (and cm_dynamics, pid), 10 seeds
  scenario: sim2_canyon
  duration: 100.0
  seeds: 10
  modes: [cm_compensation, passthrough, cm_dynamics, pid]
  followers: [r2, r3]
  terrain_seed: true               # every seed its own rough ground
  noise:
    odom_position_sigma: 0.01
    odom_yaw_sigma: 0.002
    odom_speed_sigma: 0.01
    odom_yaw_rate_sigma: 0.005
    wheel_speed_sigma: 0.02
    steering_sigma: 0.001
    load_uncertainty: 0.15
    initial_position_sigma: 0.3
    initial_yaw_sigma: 0.02
  claims:
    - {name: 'compensation converges faster into the column (r2)', metric: r2.seg1.settling_s,
       better: cm_compensation, than: passthrough}
    - {name: 'compensation converges faster into the column (r3)', metric: r3.seg1.settling_s,
       better: cm_compensation, than: passthrough}
    - {name: 'compensation converges faster into the line (r2)', metric: r2.seg2.settling_s,
       better: cm_compensation, than: passthrough}
    - {name: 'compensation converges faster into the line (r3)', metric: r3.seg2.settling_s,
       better: cm_compensation, than: passthrough}
    - {name: 'smaller integrated error (r3, whole run)', metric: r3.seg1.iae_position_m_s,
       better: cm_compensation, than: passthrough}
