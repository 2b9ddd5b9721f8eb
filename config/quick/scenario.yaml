# A short two-robot run for tests and smoke checks: leader on a circle, one follower
# starting 5 m behind and 5 m to the left of its place, flat ground, constant load.
scenario:
  description: Quick check, two robots on a 20 m circle, 20 s
  duration: 20.0
  mode: cm_dynamics
  params: params.yaml
  robots:
    r1: {role: leader}
    r2: {role: follower}
