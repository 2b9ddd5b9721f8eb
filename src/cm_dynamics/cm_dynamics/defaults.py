"""Default configurations of both axes, for the plants of the project at T = 0.025 s.

Nominal plant (see docs and plants.py): speed axis M = 920..2920 kg (+ margin), wheel
radius 0.4 m, drive torque +-2500 N m (the plant's traction-safe limit); steering rack
J = 4 kg m^2, b = 40 N m s/rad, torque +-400 N m, angle +-0.6 rad. The factory drive modules (compensation mode) are a
PI speed loop and a PD steering servo tuned for the nominal 2920 kg (``factory_pid_config``,
the rule of sim_bridge.physics.drive_modules.tuned_gains).

Choices, each measured on plants.py (numbers in the test suite):
* speed, torque mode: eq. 13 (first-order plant: f1 + f2 = 1, f2 ~ 0, so f1, f2 are
  bounded tightly around (1, 0) rather than by the practice ranges of a second-order
  plant; with measurement noise the increment regression drifts to its bounds, and wider
  ones (0.5..2, -1..0.5) made 20 mm/s of noise cost 5x more tracking error).
* steering, torque mode, and both axes in compensation mode: eq. 12. The rack's ZOH model
  has g1 ~ 0.9 g0; eq. 13 lumps both into g0 and the inversion then overshoots by ~30 %.
* speed, torque mode: increments scaled by 10 (``increment_scale``). Its input increments
  are tiny in closed loop and the prediction errors fell inside the dead zone, so at
  scale 1 g0 lagged a mass drifting -10 kg/s by 17 % (median); at 10, 7 %
  (test_cm_identification_in_loop.py), the tracking tests unchanged.
* ``prefilter_cutoff_hz`` is 0 (off) on every axis: at 0.5 Hz it brings g0 under 10 %
  with measurement noise (speed 250 % -> 8 %, steering 99 % -> 7 %), but it costs the
  sliding law the model's accuracy at high frequency (docs/method.md, "Prefilter"); a
  noisy setup turns it on (the studies with sensor noise: 2 Hz on every robot's speed
  axis, docs/method.md, "A faster prefilter instead").
* practical law (incremental model inversion), reference extrapolated linearly,
  boundary layer 2 x the minimum epsilon T / (1 - qT). The paper law (eq. 17) gets
  epsilon above the steady disturbance acceleration and the sgn switching, as in the
  paper.
* compensation mode: initial estimates are the exact 40 Hz models of the nominal drive
  modules (least squares on simulated data). The speed drive loop is the hard case (a
  slow zero near its double pole, light loads double g0): it gets slow forgetting
  (0.999) and a small initial covariance; faster adaptation was measured to burst.
"""
from formation_base import checks
from formation_base.interfaces import AXES, CM_LAWS
from formation_base.robot import RobotParams, factory_drive_gains
from cm_dynamics.sliding_mode import minimum_boundary_layer

DEFAULT_PERIOD = 0.025  # [s]
# The robot the defaults are for: the same parameters the plant is built from.
ROBOT = RobotParams()
MAX_LOAD = 3000.0  # [kg] heaviest load the speed axis' g0 bounds allow for
WHEEL_RADIUS = ROBOT.wheel_radius_m  # [m]
NOMINAL_MASS = ROBOT.effective_translational_mass_kg(ROBOT.nominal_load_kg)  # [kg]
# [kg]: from 30 % below the empty robot to the heaviest load
MASS_RANGE = (0.7 * ROBOT.effective_translational_mass_kg(0.0),
              ROBOT.effective_translational_mass_kg(MAX_LOAD))
MAX_DRIVE_TORQUE = ROBOT.max_drive_torque_nm  # [N m] total
MAX_STEERING_TORQUE = ROBOT.max_steering_torque_nm  # [N m]
RACK_INERTIA = ROBOT.steering_inertia_kg_m2  # [kg m^2]
RACK_DAMPING = ROBOT.steering_damping_nms_per_rad  # [N m s/rad]

MODES = ('torque', 'compensation')
KINDS = ('cm', 'pid')


def speed_g0(period, mass):
    """g0 of the speed axis [m/s per N m per step]: T / (r M)."""
    return period / (WHEEL_RADIUS * mass)


def factory_pid_config(axis, period=DEFAULT_PERIOD):
    """Gains of the robot's own drive module, tuned for the nominal load (PID kwargs).

    The factory's rule (formation_base.robot.factory_drive_gains, the one the plant's
    drive modules use): a critically damped double pole, speed PI at 2 rad/s, steering
    PD servo at 12 rad/s. ``period`` is the rate the module runs at (the plant runs it
    every physics step, T / 6).
    """
    checks.one_of('axis', axis, AXES)
    period = checks.positive_float('period', period)
    gains = factory_drive_gains(ROBOT)
    if axis == 'speed':
        return dict(kp=gains['speed_kp'], ki=gains['speed_ki'], kd=0.0, period=period,
                    u_min=-MAX_DRIVE_TORQUE, u_max=MAX_DRIVE_TORQUE, derivative_filter_tau=0.0)
    return dict(kp=gains['steer_kp'], ki=0.0, kd=gains['steer_kd'], period=period,
                u_min=-MAX_STEERING_TORQUE, u_max=MAX_STEERING_TORQUE,
                derivative_filter_tau=0.0)


def _pid_defaults(axis, period):
    """Baseline PID of simulation 1 (torque mode), tuned for the nominal load and rack."""
    if axis == 'speed':
        kp = 4.0 * WHEEL_RADIUS * NOMINAL_MASS  # crossover 4 rad/s at the nominal mass
        return dict(kp=kp, ki=kp, kd=0.0, period=period, u_min=-MAX_DRIVE_TORQUE,
                    u_max=MAX_DRIVE_TORQUE, derivative_filter_tau=0.0)
    natural_frequency, damping_ratio = 15.0, 0.8
    return dict(kp=RACK_INERTIA * natural_frequency ** 2, ki=3000.0,
                kd=2.0 * damping_ratio * natural_frequency * RACK_INERTIA - RACK_DAMPING,
                period=period, u_min=-MAX_STEERING_TORQUE, u_max=MAX_STEERING_TORQUE,
                derivative_filter_tau=0.01)


def _cm_defaults(mode, axis, law, period):
    if mode == 'torque' and axis == 'speed':
        config = dict(order=13, u_min=-MAX_DRIVE_TORQUE, u_max=MAX_DRIVE_TORQUE, input_scale=1000.0,
                      q=4.0, epsilon=0.05 if law != 'paper' else 1.0,
                      f1_bounds=(0.8, 1.2), f2_bounds=(-0.2, 0.2),
                      g0_bounds=(speed_g0(period, MASS_RANGE[1]),
                                 speed_g0(period, MASS_RANGE[0])),
                      g1_bounds=(-1.0, 1.0), d_bounds=(-0.05, 0.05),
                      f1_init=1.0, f2_init=0.0, g0_init=speed_g0(period, NOMINAL_MASS),
                      g1_init=0.0, dead_zone=1e-5, increment_scale=10.0)
    elif mode == 'torque':
        config = dict(order=12, u_min=-MAX_STEERING_TORQUE, u_max=MAX_STEERING_TORQUE,
                      input_scale=100.0,
                      q=10.0, epsilon=0.05 if law != 'paper' else 0.5,
                      f1_bounds=(1.4331, 2.0), f2_bounds=(-1.0, -0.4331),
                      g0_bounds=(2e-5, 1e-3), g1_bounds=(-1e-3, 1e-3), d_bounds=(-0.05, 0.05),
                      f1_init=1.75, f2_init=-0.75, g0_init=7e-5, g1_init=6e-5,
                      dead_zone=1e-6)
    elif axis == 'speed':
        config = dict(order=12, u_min=-1.0, u_max=1.0, input_scale=1.0,
                      q=4.0, epsilon=0.02 if law != 'paper' else 0.5,
                      f1_bounds=(1.4331, 2.0), f2_bounds=(-1.0, -0.4331),
                      g0_bounds=(1e-3, 0.5), g1_bounds=(-0.5, 0.5), d_bounds=(-0.05, 0.05),
                      f1_init=1.9017, f2_init=-0.9041, g0_init=0.0973, g1_init=-0.0949,
                      dead_zone=1e-5, initial_covariance=0.01, g1_over_g0_max=0.995,
                      forgetting_factor=0.999)
    else:
        config = dict(order=12, u_min=-0.15, u_max=0.15, input_scale=1.0,
                      q=10.0, epsilon=0.02 if law != 'paper' else 0.5,
                      f1_bounds=(1.4331, 2.0), f2_bounds=(-1.0, -0.4331),
                      g0_bounds=(1e-3, 1.0), g1_bounds=(-1.0, 1.0), d_bounds=(-0.05, 0.05),
                      f1_init=1.4617, f2_init=-0.5319, g0_init=0.0414, g1_init=0.0287,
                      dead_zone=1e-6)
    config.setdefault('initial_covariance', 1.0)
    config.setdefault('g1_over_g0_max', 0.98)
    config.setdefault('freeze_when_saturated', False)
    config.setdefault('increment_scale', 1.0)
    config.setdefault('prefilter_cutoff_hz', 0.0)
    config.setdefault('covariance_trace_max', 100.0)
    config.setdefault('forgetting_factor', 0.98)
    config.update(period=period, law=law, with_bias=law != 'paper',
                  bias_gain=0.3, covariance_trace_min=1e-6,
                  reference_prediction='linear', adapt=True)
    config['boundary_layer'] = (2.0 * minimum_boundary_layer(period, config['q'],
                                                             config['epsilon'])
                                if law != 'paper' else None)
    return config


def default_axis_config(mode, axis, kind='cm', law='practical', period=DEFAULT_PERIOD):
    """A complete flat config dict for ``make_axis_controller`` (override keys as needed).

    mode 'torque' (fig. 2) or 'compensation' (fig. 3); axis 'speed' or 'steering';
    kind 'cm' or 'pid' (PID only in torque mode); law 'practical', 'practical-bias' or
    'paper' (see axis_controller.CharacteristicModelAxis).
    """
    checks.one_of('mode', mode, MODES)
    checks.one_of('axis', axis, AXES)
    checks.one_of('kind', kind, KINDS)
    checks.one_of('law', law, CM_LAWS)
    period = checks.positive_float('period', period)
    if kind == 'pid':
        if mode != 'torque':
            raise ValueError("kind 'pid' needs mode 'torque' (compensation mode is for the "
                             f"cm kind; pass-through needs no controller), got mode {mode!r}")
        config = _pid_defaults(axis, period)
    else:
        config = _cm_defaults(mode, axis, law, period)
    config['mode'] = mode
    return config
