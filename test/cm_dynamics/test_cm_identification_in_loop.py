"""The inner loop's own identification, in closed loop with its sliding-mode law, on
plants whose parameters drift, with measurement noise: the median relative error of ĝ0
against the true g0 stays within the study's target (10 %) outside 3 s after the start.

Truth: the speed axis in torque mode is an integrator, g0 = T / (r M(t))
(sim_bridge.physics.model_truth.speed_torque_model); the steering rack's g0 is its ZOH
coefficient (steering_torque_model).

Measured 2026-12-21 (seeds as below): speed, mass drifting -10 kg/s, no noise: 6.9 %
(17 % before the speed axis' increments were scaled by 10: the loop tracks so well that the
prediction errors stay inside the dead zone and g0 kept its initial value); with 0.01 m/s
of noise the plain RLS ends at 250 % (+15 kg/s: 430 %): noise-driven updates in closed loop
(the input reacts to the noise that is also in the output increments) push g0 to its upper
bound. With the prefilter (0.5 Hz) 7.6 % and 7.9 %; steering with 0.001 rad of noise 99 %
plain, 6.8 % prefiltered. The prefilter is an option, off by default (the paper's RLS): it
costs the sliding law its accuracy at high frequency (test_cm_sliding_mode fails with it).
"""
import math

import numpy as np
import pytest

from cm_dynamics.axis_controller import make_axis_controller
from cm_dynamics.defaults import NOMINAL_MASS, WHEEL_RADIUS
from sim_bridge.physics.model_truth import steering_torque_model
from support.plants import SteeringRackPlant, VelocityPlant, linear_mass_schedule

T = 0.025
TARGET = 0.10      # median relative error of g0 (issue: the studies' identification target)


def _median_error(estimates, truths, t, after_s=3.0):
    keep = np.asarray(t) > after_s
    rel = np.abs(np.asarray(estimates) - np.asarray(truths)) / np.abs(np.asarray(truths))
    return float(np.median(rel[keep]))


PREFILTERED = {'prefilter_cutoff_hz': 0.5}


def _speed_g0_error(mass_rate, noise, config, duration=100.0):
    """M from the nominal 3010 kg drifting at mass_rate [kg/s]; reference a 2 m/s cruise
    with gentle speed changes; odometry noise [m/s]. Median relative error of g0."""
    mass = linear_mass_schedule(NOMINAL_MASS, mass_rate, 900.0)
    plant = VelocityPlant(T, mass=mass, initial_speed=2.0)
    axis = make_axis_controller('cm', 'speed', {'mode': 'torque', **config})
    rng = np.random.default_rng(11)
    t_log, est, true = [], [], []
    for k in range(int(duration / T)):
        t = k * T
        reference = 2.0 + 0.3 * math.sin(2 * math.pi * t / 15.0)
        measured = plant.x + noise * rng.standard_normal()
        plant.step(axis.update(reference, measured))
        t_log.append(t)
        est.append(axis.state.g0)
        true.append(T / (WHEEL_RADIUS * mass(t)))
    return _median_error(est, true, t_log)


# +15 kg/s for 60 s only: the mass then stays inside the speed axis' g0 bounds (up to
# 4010 kg); beyond them no estimate can follow.
@pytest.mark.parametrize('mass_rate, noise, config, duration', [
    (-10.0, 0.0, {}, 100.0), (-10.0, 0.01, PREFILTERED, 100.0),
    (+15.0, 0.01, PREFILTERED, 60.0)])
def test_speed_g0_follows_a_drifting_mass_in_closed_loop(mass_rate, noise, config, duration):
    assert _speed_g0_error(mass_rate, noise, config, duration) <= TARGET


def test_speed_g0_without_the_prefilter_is_lost_in_noise():
    """The reason for the prefilter: the plain RLS with 0.01 m/s of noise (measured 250 %)."""
    assert _speed_g0_error(-10.0, 0.01, {}) > 1.0


def _steering_g0_error(config):
    plant = SteeringRackPlant(T, inertia=4.0, damping=40.0)
    axis = make_axis_controller('cm', 'steering', {'mode': 'torque', **config})
    truth = steering_torque_model(4.0, 40.0, T).g0
    rng = np.random.default_rng(5)
    t_log, est = [], []
    for k in range(int(60.0 / T)):
        t = k * T
        reference = 0.2 * math.sin(2 * math.pi * t / 8.0)
        plant.step(axis.update(reference, plant.x + 0.001 * rng.standard_normal()))
        t_log.append(t)
        est.append(axis.state.g0)
    return _median_error(est, [truth] * len(est), t_log)


def test_steering_g0_is_identified_in_closed_loop_with_noise():
    assert _steering_g0_error(PREFILTERED) <= TARGET
    assert _steering_g0_error({}) > 0.5     # plain RLS, measured 99 %
