# A tiny study for the test suite and a first try: the quick scenario, 2 seeds, 8 s.
study:
  description: Smoke test, quick scenario, cm_dynamics against pid, 2 seeds of 8 s
  scenario: quick
  duration: 8.0
  seeds: 2
  modes: [cm_dynamics, pid]
  followers: [r2]
  noise:
    odom_position_sigma: 0.01
    wheel_speed_sigma: 0.02
    load_uncertainty: 0.1
    initial_position_sigma: 0.2
  claims:
    - {name: 'the adaptive loop converges faster', metric: r2.seg0.settling_s,
       better: cm_dynamics, than: pid}
