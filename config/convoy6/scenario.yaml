# A convoy: six robots in a chain, each following the one ahead at 6 m (r2 follows r1,
# r3 follows r2, ...), on a route with a left and a right turn of 15 m radius at 2 m/s,
# flat ground. The target scenario of string stability (README, Convoys): the error must
# not grow from one follower to the next. convoy6_rough is the same over rough ground.
scenario:
  description: Convoy of six robots in a chain, 15 m turns at 2 m/s, flat ground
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
