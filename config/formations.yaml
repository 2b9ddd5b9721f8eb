# Named formations: scripts/set_formation.sh --formation NAME, or scenario events
# `{time: T, formation: NAME}`. rho [m]; phi [rad] or phi_deg [deg]:
# 0 = behind the leader, -90 = to its left, +90 = to its right (docs/method.md, eq. 1).
formations:
  # Simulation 1 of the paper
  trail:          {r2: {leader: r1, rho: 5.0, phi_deg: 0}}
  left_flank:     {r2: {leader: r1, rho: 5.0, phi_deg: -90}}
  # Simulation 2 of the paper (three robots)
  wedge:          {r2: {leader: r1, rho: 7.0, phi_deg: 30},  r3: {leader: r1, rho: 7.0, phi_deg: -30}}
  column:         {r2: {leader: r1, rho: 5.0, phi_deg: 0},   r3: {leader: r1, rho: 10.0, phi_deg: 0}}
  line_abreast:   {r2: {leader: r1, rho: 7.0, phi_deg: 90},  r3: {leader: r1, rho: 7.0, phi_deg: -90}}
  # Chains (convoys): each robot follows the one ahead; a follower of a follower builds
  # its reference as its virtual_robot's chain_reference says (docs/method.md, Chains)
  chain:          {r2: {leader: r1, rho: 5.0, phi_deg: 0},   r3: {leader: r2, rho: 5.0, phi_deg: 0}}
  convoy:         {r2: {leader: r1, rho: 6.0, phi_deg: 0},   r3: {leader: r2, rho: 6.0, phi_deg: 0},
                   r4: {leader: r3, rho: 6.0, phi_deg: 0},   r5: {leader: r4, rho: 6.0, phi_deg: 0},
                   r6: {leader: r5, rho: 6.0, phi_deg: 0}}
