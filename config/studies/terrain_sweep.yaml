# Study (d): simulation 2 over rougher and rougher ground (the bumps' peak height), the
# compensation loop against none. amplitude 0.15 m is the paper scenario's; amplitude 0 is
# flat ground (the plant builds no heightfield for it).
study:
  description: Terrain roughness sweep of simulation 2, cm_compensation against passthrough
  scenario: sim2_canyon
  duration: 100.0
  seeds: 10
  modes: [cm_compensation, passthrough]
  followers: [r2, r3]
  terrain_seed: true
  x_label: bump amplitude [m]
  noise:
    odom_position_sigma: 0.01
    odom_speed_sigma: 0.01
    wheel_speed_sigma: 0.02
    steering_sigma: 0.001
    initial_position_sigma: 0.3
  variants:
    - {name: a0.0, x: 0.0, label: 'amplitude 0 m', params: {plant: {world.rough.amplitude: 0.0}}}
    - {name: a0.08, x: 0.08, label: 'amplitude 0.08 m', params: {plant: {world.rough.amplitude: 0.08}}}
    - {name: a0.15, x: 0.15, label: 'amplitude 0.15 m (paper)', params: {plant: {world.rough.amplitude: 0.15}}}
    - {name: a0.25, x: 0.25, label: 'amplitude 0.25 m', params: {plant: {world.rough.amplitude: 0.25}}}
  claims:
    - {name: 'compensation converges faster into the column (r3)', metric: r3.seg1.settling_s,
       better: cm_compensation, than: passthrough}
    - {name: 'compensation converges faster into the line (r3)', metric: r3.seg2.settling_s,
       better: cm_compensation, than: passthrough}
