# A short chain for the tests: three robots, r3 follows r2 follows r1 at 6 m, one left
# turn of 15 m radius at 2 m/s, flat ground, 25 s (r3 is through the turn by then).
scenario:
  description: Short convoy of three robots in a chain, one 15 m turn, 25 s
  duration: 25.0
  mode: cm_dynamics
  params: params.yaml
  robots:
    r1: {role: leader}
    r2: {role: follower}
    r3: {role: follower}
