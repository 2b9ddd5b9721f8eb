# Study (c): a load sweep. The follower r2 of simulation 1 (circle, formation switch at
# 60 s) carries the nominal 2000 kg, then from t = 20 s its load changes linearly to
# ratio x 2000 kg at 50 kg/s (ten times the paper's rate); two variants at the paper's
# rate (5 kg/s, over 60 s). The PID is tuned at the nominal load; the adaptive loop's g0
# bounds allow up to 3000 kg of load (beyond it the estimate sits on its bound).
# Where does the adaptive loop start to win?
study:
  description: Load sweep, final load 0.3x to 3x nominal, cm_dynamics against pid
  scenario: sim1_circle
  duration: 100.0
  seeds: 10
  modes: [cm_dynamics, pid]
  followers: [r2]
  x_label: final load / nominal load
  noise:
    odom_position_sigma: 0.01
    odom_speed_sigma: 0.01
    wheel_speed_sigma: 0.02
    steering_sigma: 0.001
    initial_position_sigma: 0.3
  variants:
    - name: x0.3
      x: 0.3
      label: '0.3x at 50 kg/s'
      params:
        plant:
          r2.load.schedule: piecewise
          r2.load.times: [0.0, 20.0, 48]
          r2.load.masses: [2000.0, 2000.0, 600]
          r2.load.interpolation: linear
    - name: x0.5
      x: 0.5
      label: '0.5x at 50 kg/s'
      params:
        plant:
          r2.load.schedule: piecewise
          r2.load.times: [0.0, 20.0, 40]
          r2.load.masses: [2000.0, 2000.0, 1000]
          r2.load.interpolation: linear
    - name: x1
      x: 1.0
      label: '1x at 50 kg/s'
      params:
        plant:
          r2.load.schedule: piecewise
          r2.load.times: [0.0, 20.0, 60.0]       # no change: the nominal load throughout
          r2.load.masses: [2000.0, 2000.0, 2000.0]
          r2.load.interpolation: linear
    - name: x1.5
      x: 1.5
      label: '1.5x at 50 kg/s'
      params:
        plant:
          r2.load.schedule: piecewise
          r2.load.times: [0.0, 20.0, 40]
          r2.load.masses: [2000.0, 2000.0, 3000]
          r2.load.interpolation: linear
    - name: x2
      x: 2.0
      label: '2x at 50 kg/s'
      params:
        plant:
          r2.load.schedule: piecewise
          r2.load.times: [0.0, 20.0, 60]
          r2.load.masses: [2000.0, 2000.0, 4000]
          r2.load.interpolation: linear
    - name: x3
      x: 3.0
      label: '3x at 50 kg/s'
      params:
        plant:
          r2.load.schedule: piecewise
          r2.load.times: [0.0, 20.0, 100]
          r2.load.masses: [2000.0, 2000.0, 6000]
          r2.load.interpolation: linear
    - name: paper_down
      x: 0.85
      label: '0.85x at 5 kg/s (paper rate)'
      params:
        plant:
          r2.load.schedule: piecewise
          r2.load.times: [0.0, 20.0, 80]
          r2.load.masses: [2000.0, 2000.0, 1700]
          r2.load.interpolation: linear
    - name: paper_up
      x: 1.15
      label: '1.15x at 5 kg/s (paper rate)'
      params:
        plant:
          r2.load.schedule: piecewise
          r2.load.times: [0.0, 20.0, 80]
          r2.load.masses: [2000.0, 2000.0, 2300]
          r2.load.interpolation: linear
  claims:
    - {name: 'the adaptive loop settles faster after the switch', metric: r2.seg1.settling_s,
       better: cm_dynamics, than: pid}
    - {name: 'the adaptive loop tracks the speed tighter', metric: r2.speed.tracking_rms,
       better: cm_dynamics, than: pid}
    - {name: 'smaller integrated error after the switch', metric: r2.seg1.iae_position_m_s,
       better: cm_dynamics, than: pid}
