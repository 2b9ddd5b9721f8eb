"""The inner loop's own identification, in closed loop with its sliding-mode law, on
plants whose parameters drift, with measurement noise: the median relative error of ĝ0
against the true g0 stays within the study's target (10 %) outside 3 s after the start.

Truth: the speed axis in torque mode is an integrator, g0 = T / (r M(t))
(sim_bridge.physics.model_truth.speed_torque_model); the steering rack's g0 is its ZOH
coefficient (steering_torque_model).

Not met yet (issue 11's estimator work is open); measured 2026-12-15 with the defaults:
speed, mass drifting -10 kg/s, no noise: 17 % (the dead zone skips every sample: the
loop tracks so well that the model's prediction error stays below 1e-5 m/s, so g0 keeps
its initial value while the mass drifts); with 0.01 m/s of noise: 250 % and 430 %
(+15 kg/s): noise-driven updates in closed loop (the input reacts to the noise that is
also in the output increments) push g0 to its upper bound; steering with 0.001 rad of
noise: 86 %. Strict xfail: the day they pass, the marks must go.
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


NOT_YET = pytest.mark.xfail(strict=True, reason='the identification does not meet the 10 % '
                            'target in closed loop yet (module docstring: measured values)')


@NOT_YET
@pytest.mark.parametrize('mass_rate, noise', [(-10.0, 0.0), (-10.0, 0.01), (+15.0, 0.01)])
def test_speed_g0_follows_a_drifting_mass_in_closed_loop(mass_rate, noise):
    """M from the nominal 3010 kg drifting at mass_rate [kg/s] for 100 s; reference a
    2 m/s cruise with gentle speed changes; odometry noise [m/s]."""
    mass = linear_mass_schedule(NOMINAL_MASS, mass_rate, 900.0)
    plant = VelocityPlant(T, mass=mass, initial_speed=2.0)
    axis = make_axis_controller('cm', 'speed', {'mode': 'torque'})
    rng = np.random.default_rng(11)
    t_log, est, true = [], [], []
    for k in range(int(100.0 / T)):
        t = k * T
        reference = 2.0 + 0.3 * math.sin(2 * math.pi * t / 15.0)
        measured = plant.x + noise * rng.standard_normal()
        plant.step(axis.update(reference, measured))
        t_log.append(t)
        est.append(axis.state.g0)
        true.append(T / (WHEEL_RADIUS * mass(t)))
    assert _median_error(est, true, t_log) <= TARGET


@NOT_YET
def test_steering_g0_is_identified_in_closed_loop_with_noise():
    plant = SteeringRackPlant(T, inertia=4.0, damping=40.0)
    axis = make_axis_controller('cm', 'steering', {'mode': 'torque'})
    truth = steering_torque_model(4.0, 40.0, T).g0
    rng = np.random.default_rng(5)
    t_log, est = [], []
    for k in range(int(60.0 / T)):
        t = k * T
        reference = 0.2 * math.sin(2 * math.pi * t / 8.0)
        plant.step(axis.update(reference, plant.x + 0.001 * rng.standard_normal()))
        t_log.append(t)
        est.append(axis.state.g0)
    assert _median_error(est, [truth] * len(est), t_log) <= TARGET
