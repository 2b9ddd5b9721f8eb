# convoy6 with tighter turns: six robots in a chain, each following the one ahead at 6 m,
# a left and a right turn of 8 m radius (instead of 15 m) at 2 m/s (0.5 m/s^2 lateral,
# the planner's limit), flat ground: how string stability depends on the turn's radius.
scenario:
  description: Convoy of six robots in a chain, 8 m turns at 2 m/s, flat ground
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
