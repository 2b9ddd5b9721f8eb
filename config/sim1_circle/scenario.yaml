# Simulation 1 of the paper (fig. 4): time-varying dynamics. Leader r1 drives a circle;
# follower r2 (load 2000 kg, -5 kg every second) starts at error (5, 5, 0) in formation
# rho = 5 m, phi = 0; at t = 60 s the formation switches to rho = 5 m, phi = -90 deg.
# Compare --mode cm_dynamics (the paper's) with --mode pid.
scenario:
  description: Simulation 1 of the paper, circle with a load that drops 5 kg/s, switch at 60 s
  duration: 120.0
  mode: cm_dynamics
  params: params.yaml
  robots:
    r1: {role: leader}
    r2: {role: follower}
  events:
    - {time: 60.0, robot: r2, set: {rho: 5.0, phi_deg: -90}}
