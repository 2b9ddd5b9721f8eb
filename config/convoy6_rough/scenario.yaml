# convoy6 over rough ground (0.15 m bumps, wavelength 4 m, as in simulation 2): six
# robots in a chain, each following the one ahead at 6 m, a left and a right turn of
# 15 m radius at 2 m/s.
scenario:
  description: Convoy of six robots in a chain, 15 m turns at 2 m/s, rough ground
  duration: 72.0
  mode: cm_dynamics
  params: params.yaml
  robots:
    r1: {role: leader}
    r2: {role: follower}
    r3: {role: follower}
    r4: {role: follower}
    r5: {role: follower}
    r6: {role: follower}
