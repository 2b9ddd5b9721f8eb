# Simulation 2 of the paper (fig. 6): rough terrain and a narrow canyon. Three robots keep
# their own drive modules (actuator "drive"); compare --mode cm_compensation (the paper's
# fig. 3 compensation controller) with --mode passthrough (no compensation).
# Wedge (rho 7 m, phi +-30 deg) -> column through the canyon (rho 5 m and 10 m, phi 0)
# -> line abreast after it (rho 7 m, phi +-90 deg).
scenario:
  description: Simulation 2 of the paper, three robots through a canyon over rough terrain
  duration: 100.0
  mode: cm_compensation
  params: params.yaml
  robots:
    r1: {role: leader}
    r2: {role: follower}
    r3: {role: follower}
  events:
    - {time: 8.0, formation: column}        # before the canyon entrance (leader at ~21 s)
    - {time: 52.0, formation: line_abreast} # after the last robot has left it (~48 s)
