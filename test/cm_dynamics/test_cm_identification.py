"""RLS identification of the characteristic model (eqs. 12, 13)."""
import math

import numpy as np
import pytest

from cm_dynamics.identification import (CharacteristicModelBounds,
                                        CharacteristicModelEstimate,
                                        CharacteristicModelIdentifier)
from support.plants import LinearCharacteristicPlant, VelocityPlant, linear_mass_schedule

T = 0.025
RADIUS = 0.4


def _identify(plant, identifier, n_steps, seed, u_amplitude):
    rng = np.random.default_rng(seed)
    x_prev, u_prev = plant.x, 0.0
    for _ in range(n_steps):
        u = u_amplitude * rng.uniform(-1.0, 1.0)
        x = plant.x
        x_next = plant.step(u)
        identifier.update(x_next, x, x_prev, u, u_prev)
        x_prev, u_prev = x, u
    return identifier.estimate


@pytest.mark.parametrize('with_bias', [False, True])
def test_recovers_eq13_coefficients_within_2_percent(with_bias):
    """Equation noise 3e-4 per step against 0.02 per step of input effect (g0 |u|)."""
    truth = dict(f1=1.6, f2=-0.65, g0=2.0e-4)  # poles 0.93, 0.70 (inside practice bounds)
    plant = LinearCharacteristicPlant(**truth, d=0.002 if with_bias else 0.0,
                                      noise_std=3e-4, seed=7)
    bounds = CharacteristicModelBounds(g0=(1e-5, 1e-2))
    identifier = CharacteristicModelIdentifier(
        bounds, CharacteristicModelEstimate(1.5, -0.5, 1e-3), order=13,
        forgetting_factor=0.999, input_scale=100.0, with_bias=with_bias)
    estimate = _identify(plant, identifier, 3000, seed=1, u_amplitude=100.0)
    for name, value in truth.items():  # measured errors <= 0.35 %
        assert getattr(estimate, name) == pytest.approx(value, rel=0.02), name
    if with_bias:  # the bias is a filtered residual: it carries the noise (measured 0.0018)
        assert estimate.d == pytest.approx(0.002, abs=3e-4)


def test_recovers_eq12_coefficients_with_g1_within_2_percent():
    """Equation noise 1e-4 per step against 0.007 per step of input effect."""
    truth = dict(f1=1.7788, f2=-0.7788, g0=7.2e-5, g1=6.6e-5)  # ZOH of the steering rack
    plant = LinearCharacteristicPlant(**truth, noise_std=1e-4, seed=8)
    bounds = CharacteristicModelBounds(g0=(1e-6, 1e-3), g1=(-1e-3, 1e-3))
    identifier = CharacteristicModelIdentifier(
        bounds, CharacteristicModelEstimate(1.6, -0.6, 2e-4, 0.0), order=12,
        forgetting_factor=0.999, input_scale=100.0)
    estimate = _identify(plant, identifier, 3000, seed=2, u_amplitude=100.0)
    for name, value in truth.items():  # measured errors <= 0.22 %
        assert getattr(estimate, name) == pytest.approx(value, rel=0.02), name


def test_g0_tracks_a_mass_drifting_from_2000_to_1400_kg():
    """g0 = T / (r M) for x = wheel speed [m/s], u = torque [N m]; tolerance 5 % after 10 s.

    Measured: worst 1.6 %, mean 1.2 % over 10-120 s (the estimate lags the drift).
    """
    mass = linear_mass_schedule(2000.0, -5.0, 1400.0)
    plant = VelocityPlant(T, mass=mass, initial_speed=4.0)
    bounds = CharacteristicModelBounds(g0=(T / (RADIUS * 4000), T / (RADIUS * 700)),
                                       f1=(0.5, 2.0), f2=(-1.0, 0.5), d=(-0.05, 0.05))
    identifier = CharacteristicModelIdentifier(
        bounds, CharacteristicModelEstimate(1.0, 0.0, T / (RADIUS * 2920)), order=13,
        forgetting_factor=0.98, input_scale=1000.0, with_bias=True, initial_covariance=1.0,
        covariance_trace_max=100.0)
    rng = np.random.default_rng(3)
    x_prev, u_prev = plant.x, 0.0
    worst = 0.0
    for k in range(int(120 / T)):
        x = plant.x
        u = 2000.0 * (4.0 - x) + 600.0 * rng.uniform(-1.0, 1.0)  # P loop + dither
        x_next = plant.step(u)
        estimate = identifier.update(x_next, x, x_prev, u, u_prev)
        x_prev, u_prev = x, u
        if k * T > 10.0:
            true_g0 = T / (RADIUS * mass(plant.t))
            worst = max(worst, abs(estimate.g0 / true_g0 - 1.0))
    assert worst < 0.05
    assert identifier.estimate.f1 + identifier.estimate.f2 == pytest.approx(1.0, abs=0.01)


def test_projection_keeps_g0_sign_and_bounds():
    plant = LinearCharacteristicPlant(f1=1.6, f2=-0.65, g0=-2e-4)  # true gain negative
    bounds = CharacteristicModelBounds(g0=(1e-4, 1e-2))
    identifier = CharacteristicModelIdentifier(bounds, order=13, input_scale=100.0)
    estimate = _identify(plant, identifier, 500, seed=4, u_amplitude=100.0)
    assert estimate.g0 == pytest.approx(1e-4)
    assert bounds.f1[0] <= estimate.f1 <= bounds.f1[1]
    assert bounds.f2[0] <= estimate.f2 <= bounds.f2[1]


def test_g1_ratio_bound_keeps_model_zero_inside_unit_circle():
    bounds = CharacteristicModelBounds(g0=(1e-3, 1.0), g1=(-1.0, 1.0), g1_over_g0_max=0.9)
    projected = bounds.project(CharacteristicModelEstimate(1.6, -0.7, 0.01, 0.5))
    assert projected.g1 == pytest.approx(0.009)


@pytest.mark.parametrize('values', [(1.9, -0.5, 0.02, -0.3, 0.4), (3.0, 0.2, -5.0, 2.0, -7.0),
                                    (np.float64(1.2), -1.5, np.float64(2e-4), 0.0, 0.0)])
def test_project_values_clips_each_coefficient_then_g1_to_its_ratio_of_g0(values):
    bounds = CharacteristicModelBounds(g0=(1e-3, 1.0), g1=(-1.0, 1.0), g1_over_g0_max=0.9)
    f1, f2, g0, g1, d = (float(np.clip(v, *getattr(bounds, n))) for v, n in
                         zip(values, ('f1', 'f2', 'g0', 'g1', 'd')))
    g1 = float(np.clip(g1, -0.9 * abs(g0), 0.9 * abs(g0)))
    projected = bounds.project_values(*values)
    assert projected == CharacteristicModelEstimate(f1, f2, g0, g1, d)
    assert projected == bounds.project(CharacteristicModelEstimate(*values))
    assert all(type(getattr(projected, n)) is float for n in ('f1', 'f2', 'g0', 'g1', 'd'))


@pytest.mark.parametrize('bad', [math.inf, -math.inf, math.nan])
@pytest.mark.parametrize('index, name', [(0, 'f1'), (2, 'g0'), (4, 'd')])
def test_project_values_refuses_a_value_that_is_not_finite_instead_of_clipping_it(
        bad, index, name):
    bounds = CharacteristicModelBounds(g0=(1e-3, 1.0))
    values = [1.6, -0.7, 0.01, 0.0, 0.0]
    values[index] = bad
    with pytest.raises(ValueError, match=f'estimate.{name} must be a finite number'):
        bounds.project_values(*values)


def test_prediction_without_bias_is_the_prediction_with_d_zero():
    estimate = CharacteristicModelEstimate(1.6, -0.65, 2e-4, 1e-4, d=0.3)
    for sample in [(1.0, 0.9, 100.0, 50.0), (-0.0, -0.0, -0.0, -0.0), (3e5, -2e5, 1e3, -1e3)]:
        expected = CharacteristicModelEstimate(1.6, -0.65, 2e-4, 1e-4, d=0.0).predict(*sample)
        got = estimate.predict_without_bias(*sample)
        assert got == expected and math.copysign(1.0, got) == math.copysign(1.0, expected)


def test_dead_zone_skips_uninformative_samples_and_trace_stays_bounded():
    """At a steady point with a correct model nothing is learned and P does not wind up."""
    estimate = CharacteristicModelEstimate(1.6, -0.65, 2e-4)
    bounds = CharacteristicModelBounds(g0=(1e-5, 1e-2))
    identifier = CharacteristicModelIdentifier(bounds, estimate, forgetting_factor=0.9,
                                               input_scale=100.0, dead_zone=1e-9)
    x = 2e-4 * 10.0 / (1 - 1.6 + 0.65)  # equilibrium for u = 10
    for _ in range(500):
        identifier.update(x, x, x, 10.0)
    assert identifier.n_skipped == 500
    assert np.trace(identifier.covariance) == pytest.approx(300.0)
    windup = CharacteristicModelIdentifier(bounds, estimate, forgetting_factor=0.9,
                                           input_scale=100.0, covariance_trace_max=1e3)
    for _ in range(500):
        windup.update(x + 1e-3, x, x, 10.0)  # constant regressor, no dead zone
    assert np.trace(windup.covariance) <= 1e3 * (1 + 1e-9)


def test_covariance_reset_when_trace_collapses():
    bounds = CharacteristicModelBounds(g0=(1e-4, 1.0))
    identifier = CharacteristicModelIdentifier(bounds, forgetting_factor=1.0,
                                               input_scale=100.0, initial_covariance=1.0,
                                               covariance_trace_min=0.5)
    plant = LinearCharacteristicPlant(f1=1.6, f2=-0.65, g0=2e-2)
    _identify(plant, identifier, 400, seed=5, u_amplitude=100.0)
    assert identifier.n_covariance_resets >= 1
    assert np.trace(identifier.covariance) >= 0.5


def test_bad_sample_raises_and_leaves_state_unchanged():
    bounds = CharacteristicModelBounds(g0=(1e-5, 1e-2))
    identifier = CharacteristicModelIdentifier(bounds, input_scale=100.0)
    identifier.update(1.0, 0.9, 0.8, 5.0)
    before, covariance = identifier.estimate, identifier.covariance
    for bad in (math.nan, math.inf, 'x', None):
        with pytest.raises(ValueError, match='x_next must be'):
            identifier.update(bad, 0.9, 0.8, 5.0)
        with pytest.raises(ValueError, match='u must be'):
            identifier.update(1.0, 0.9, 0.8, bad)
    assert identifier.estimate == before
    np.testing.assert_array_equal(identifier.covariance, covariance)


def test_predict_is_eq12():
    estimate = CharacteristicModelEstimate(f1=1.5, f2=-0.6, g0=0.1, g1=0.05, d=0.01)
    assert estimate.predict(2.0, 1.0, 3.0, 4.0) == pytest.approx(
        1.5 * 2 - 0.6 * 1 + 0.1 * 3 + 0.05 * 4 + 0.01)


def test_the_estimate_checks_every_one_of_its_fields():
    """__post_init__ validates the fields listed in _COEFFICIENTS (not dataclasses.fields,
    for speed): the list must be the dataclass's fields, and each is checked."""
    from dataclasses import fields
    from cm_dynamics.identification import _COEFFICIENTS, CharacteristicModelEstimate
    assert tuple(f.name for f in fields(CharacteristicModelEstimate)) == _COEFFICIENTS
    for name in _COEFFICIENTS:
        with pytest.raises(ValueError, match=f'estimate.{name}'):
            CharacteristicModelEstimate(**{'f1': 1.5, 'f2': -0.5, 'g0': 1.0, name: math.nan})


@pytest.mark.parametrize('with_bias', [False, True])
def test_prefiltered_rls_recovers_the_same_coefficients(with_bias):
    """x and u through the same low-pass: a linear model holds for the filtered signals
    with the same coefficients, so the estimate is unbiased (white input, alpha 0.3). The
    filtered input excites less: twice the steps of the plain test (with 3000 and a bias,
    f2 was still 3.6 % off; with 6000, 0.2 %)."""
    truth = dict(f1=1.6, f2=-0.65, g0=2.0e-4)
    plant = LinearCharacteristicPlant(**truth, d=0.002 if with_bias else 0.0,
                                      noise_std=3e-5, seed=7)
    bounds = CharacteristicModelBounds(g0=(1e-5, 1e-2))
    identifier = CharacteristicModelIdentifier(
        bounds, CharacteristicModelEstimate(1.5, -0.5, 1e-3), order=13,
        forgetting_factor=0.999, input_scale=100.0, with_bias=with_bias,
        prefilter_alpha=0.3)
    estimate = _identify(plant, identifier, 6000, seed=1, u_amplitude=100.0)
    for name, value in truth.items():
        assert getattr(estimate, name) == pytest.approx(value, rel=0.02), name


def test_prefilter_is_validated_and_reset_restarts_it():
    bounds = CharacteristicModelBounds(g0=(1e-5, 1e-2))
    for bad in (0.0, 1.5, math.nan, 'x'):
        with pytest.raises(ValueError, match='prefilter_alpha must be'):
            CharacteristicModelIdentifier(bounds, prefilter_alpha=bad)
    identifier = CharacteristicModelIdentifier(bounds, input_scale=100.0, prefilter_alpha=0.2)
    plant = LinearCharacteristicPlant(f1=1.6, f2=-0.65, g0=2e-4)
    first = _identify(plant, identifier, 200, seed=3, u_amplitude=100.0)
    identifier.reset()
    plant = LinearCharacteristicPlant(f1=1.6, f2=-0.65, g0=2e-4)
    assert _identify(plant, identifier, 200, seed=3, u_amplitude=100.0) == first
