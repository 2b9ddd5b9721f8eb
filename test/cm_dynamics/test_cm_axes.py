"""Both axes in closed loop: CM and PID on the same plants, mass drift, compensation mode.

Measured numbers are in the comments; the asserted bounds leave a margin of 2-10x.
"""
import math

import numpy as np
import pytest

from cm_dynamics.axis_controller import (AxisState, CharacteristicModelAxis, PidAxis,
                                         default_axis_config, make_axis_controller)
from cm_dynamics.defaults import factory_pid_config
from cm_dynamics.pid import PID
from support.plants import (FactoryLoop, SteeringRackPlant, VelocityPlant,
                                linear_mass_schedule, run_closed_loop)

T = 0.025


def _rms(values):
    return float(np.sqrt(np.mean(np.square(values))))


def _steering_disturbance(t):
    """A centring-spring-like offset torque with a slow ripple [N m]."""
    return 20.0 + 10.0 * math.sin(t)


@pytest.mark.parametrize('kind', ['cm', 'pid'])
def test_steering_step_converges(kind):
    plant = SteeringRackPlant(T, stiffness=100.0, disturbance_torque=_steering_disturbance)
    log = run_closed_loop(make_axis_controller(kind, 'steering'), plant,
                          lambda t: 0.3 if t > 0.5 else 0.0, int(5 / T), T)
    after = log['t'] > 2.0
    assert np.abs(log['error'][after]).max() < 0.005   # cm 5.6e-5, pid 3.3e-3
    assert log['measured'].max() < 0.3 * 1.15           # overshoot: cm 0.02 %, pid 12 %
    assert np.abs(log['u']).max() <= 400.0


def test_steering_tracks_slow_sine():
    plant = SteeringRackPlant(T, stiffness=100.0, disturbance_torque=_steering_disturbance)
    log = run_closed_loop(make_axis_controller('cm', 'steering'), plant,
                          lambda t: 0.3 * math.sin(2 * math.pi * 0.2 * t), int(20 / T), T)
    after = log['t'] > 3.0
    assert np.abs(log['error'][after]).max() < 0.005  # measured 5e-4 rad (pid: 0.022)


@pytest.mark.parametrize('kind', ['cm', 'pid'])
def test_speed_step_converges_on_the_mass_varying_plant(kind):
    plant = VelocityPlant(T, mass=linear_mass_schedule(2920.0, -5.0, 2320.0))
    log = run_closed_loop(make_axis_controller(kind, 'speed'), plant,
                          lambda t: 3.0 if t > 0.5 else 0.0, int(20 / T), T)
    after = log['t'] > 8.0
    assert np.abs(log['error'][after]).max() < 0.01
    assert log['measured'].max() < 3.0 * 1.2
    assert np.abs(log['u']).max() <= 4000.0


def _sim1_speed_run(kind, reference_prediction='linear'):
    """Simulation-1 load (2920 -> 2320 kg at 5 kg/s over 120 s) on a slope, smooth speed
    profile with steps at 5 s and 60 s; error measured outside 2 s after each step."""
    plant = VelocityPlant(T, mass=linear_mass_schedule(2920.0, -5.0, 2320.0),
                          slope=lambda t: 0.05 * math.sin(0.2 * t), initial_speed=3.0)
    # A 4000 N m actuator, so the 1 m/s steps are not limited by saturation (with the
    # project's traction-safe 2500 N m both loops saturate after the step at 60 s and
    # settling is set by the torque limit: measured cm 0.60 s, pid 0.475 s).
    config = dict(u_min=-4000.0, u_max=4000.0)
    if kind != 'pid':
        config['reference_prediction'] = reference_prediction
    controller = make_axis_controller(kind, 'speed', config)
    log = run_closed_loop(controller, plant,
                          lambda t: 3.0 + (t > 5) - (t > 60) + 0.5 * math.sin(0.3 * t),
                          int(120 / T), T)
    t = log['t']
    smooth = ((t > 7) & (t < 60)) | (t > 62)
    after_switch = t >= 60.0
    outside = np.abs(log['error'][after_switch]) > 0.1
    settling_time = t[after_switch][outside].max() - 60.0 + T
    return _rms(log['error'][smooth]), settling_time


def test_cm_tracks_better_than_fixed_gain_pid_under_mass_drift():
    cm_smooth, cm_settling = _sim1_speed_run('cm')
    pid_smooth, pid_settling = _sim1_speed_run('pid')
    cm_hold_smooth, _ = _sim1_speed_run('cm', reference_prediction='hold')
    # measured rms between steps: cm 7.8e-5, cm(hold) 0.016, pid 0.017 [m/s];
    # settling to 0.1 m/s after the -1 m/s step at 60 s: cm 0.55 s, pid 1.48 s
    assert cm_smooth < 0.1 * pid_smooth
    assert cm_hold_smooth < 0.03
    assert cm_settling < 0.7 * pid_settling


SUBSTEPS = 6  # the drive modules run every physics step, as in sim_bridge


def _compensation_speed_run(mass, correct):
    plant = FactoryLoop(VelocityPlant(T / SUBSTEPS, mass=mass, substeps=1, initial_speed=3.0,
                                      slope=lambda t: 0.05 * math.sin(0.2 * t)),
                        PID(**factory_pid_config('speed', T / SUBSTEPS)), SUBSTEPS)
    controller = make_axis_controller('cm', 'speed', dict(mode='compensation')) if correct \
        else None
    log = run_closed_loop(controller, plant,
                          lambda t: 3.0 + (t > 5) - (t > 25) + 0.5 * math.sin(0.3 * t),
                          int(40 / T), T, correction=True)
    t = log['t']
    smooth = ((t > 7) & (t < 25)) | (t > 27)
    return _rms(log['error'][smooth]), np.abs(log['u']).max()


@pytest.mark.parametrize('mass', [2920.0, 4000.0, 1500.0])
def test_speed_compensation_reduces_tracking_error(mass):
    without, _ = _compensation_speed_run(mass, False)
    with_cm, largest_correction = _compensation_speed_run(mass, True)
    # measured without: 0.018 / 0.026 / 0.0087; with: 3.6e-5 / 3.6e-5 / 0.0022 [m/s rms]
    # (the light load is the hard case: g0 doubles and the model drifts; 4x only)
    assert with_cm < 0.5 * without
    assert largest_correction <= 1.0


@pytest.mark.parametrize('inertia, stiffness, offset', [(4.0, 0.0, 0.0), (6.0, 100.0, 20.0),
                                                        (3.0, 50.0, -20.0)])
def test_steering_compensation_reduces_tracking_error(inertia, stiffness, offset):
    def run(correct):
        plant = FactoryLoop(SteeringRackPlant(T / SUBSTEPS, inertia=inertia, substeps=2,
                                              stiffness=stiffness,
                                              disturbance_torque=lambda t: offset
                                              + 10.0 * math.sin(t)),
                            PID(**factory_pid_config('steering', T / SUBSTEPS)), SUBSTEPS)
        controller = make_axis_controller('cm', 'steering', dict(mode='compensation')) \
            if correct else None
        log = run_closed_loop(controller, plant,
                              lambda t: 0.2 * math.sin(2 * math.pi * 0.2 * t) + 0.1 * (t > 10),
                              int(40 / T), T, correction=True)
        return _rms(log['error'][log['t'] > 2.0]), np.abs(log['u']).max()

    without, _ = run(False)
    with_cm, largest_correction = run(True)
    # measured without: 0.033-0.052 rad rms; with: 0.0042-0.0048 (the step at 10 s
    # dominates; 2.2e-4 outside it)
    assert with_cm < 0.3 * without
    assert largest_correction <= 0.15


def test_state_reports_estimate_and_saturation():
    axis = make_axis_controller('cm', 'speed')
    assert axis.state is None
    u = axis.update(5.0, 0.0)
    state = axis.state
    assert isinstance(state, AxisState)
    assert state.u == u == default_axis_config('torque', 'speed')['u_max'] and state.saturated
    assert state.e == -5.0 and state.s == state.e
    assert state.g0 == pytest.approx(default_axis_config('torque', 'speed')['g0_init'])
    assert state.mode == 'cm-practical-torque'
    pid = make_axis_controller('pid', 'speed')
    pid.update(1.0, 0.0)
    assert pid.state.mode == 'pid' and math.isnan(pid.state.g0)


def test_reset_restores_initial_behaviour():
    axis = make_axis_controller('cm', 'steering')
    plant = SteeringRackPlant(T)
    first = [axis.update(0.2, plant.step(axis.state.u if axis.state else 0.0))
             for _ in range(50)]
    axis.reset()
    plant = SteeringRackPlant(T)
    second = [axis.update(0.2, plant.step(axis.state.u if axis.state else 0.0))
              for _ in range(50)]
    assert first == second


def test_factory_builds_each_kind_and_applies_overrides():
    assert isinstance(make_axis_controller('pid', 'steering', {'kp': 500.0}), PidAxis)
    axis = make_axis_controller('cm', 'speed', dict(mode='compensation', q=2.0))
    assert isinstance(axis, CharacteristicModelAxis)
    assert axis.q == 2.0 and axis.compensation and axis.u_max == 1.0
    paper = make_axis_controller('cm', 'steering', dict(law='paper'))
    assert paper.boundary_layer is None and paper.law == 'paper'
    assert paper.identifier.estimate.d == 0.0


def test_compensation_starts_without_a_kick():
    """At rest on the reference, the first correction is zero (no history yet)."""
    axis = make_axis_controller('cm', 'speed', dict(mode='compensation'))
    assert axis.update(3.0, 3.0) == pytest.approx(0.0, abs=1e-9)


def test_freeze_when_saturated_skips_identification_on_clipped_samples():
    frozen = make_axis_controller('cm', 'speed', dict(freeze_when_saturated=True))
    free = make_axis_controller('cm', 'speed')
    for axis in (frozen, free):
        plant = VelocityPlant(T, mass=2920.0)
        for _ in range(40):  # a 5 m/s step: saturated for the whole second
            axis.update(5.0, plant.x)
            plant.step(axis.state.u)
    assert frozen.identifier.n_updates + frozen.identifier.n_skipped == 0
    assert free.identifier.n_updates + free.identifier.n_skipped > 30


@pytest.mark.parametrize('noise', [0.001, 0.02])
def test_speed_loop_with_measurement_noise_stays_better_than_pid(noise):
    """White noise [m/s] on the measured speed; the plant's true speed is scored."""
    def run(kind):
        rng = np.random.default_rng(0)
        plant = VelocityPlant(T, mass=linear_mass_schedule(2920.0, -5.0, 2320.0),
                              slope=lambda t: 0.05 * math.sin(0.2 * t), initial_speed=3.0)
        controller = make_axis_controller(kind, 'speed')
        errors, torques = [], []
        for k in range(int(60 / T)):
            reference = 3.0 + (k * T > 5) + 0.5 * math.sin(0.3 * k * T)
            u = controller.update(reference, plant.x + noise * rng.standard_normal())
            errors.append(plant.x - reference)
            torques.append(u)
            plant.step(u)
        steady = slice(int(7 / T), None)
        return _rms(errors[steady]), _rms(np.diff(torques[steady]))

    cm_error, cm_jitter = run('cm')
    pid_error, pid_jitter = run('pid')
    # measured (1 mm/s): cm 0.0011 m/s, 95 N m/step; pid 0.018, 7
    #          (20 mm/s): cm 0.011, 490;            pid 0.020, 142
    assert cm_error < 0.8 * pid_error
    assert cm_jitter < 1000.0  # the price: one-step inversion amplifies noise ~3 / g0
