"""Seeded uncertainty: off by default, a pure function of (seed, robot, step), with the
statistics it promises."""
import dataclasses
import math

import numpy as np
import pytest

from sim_bridge.physics.load_schedule import constant, piecewise, ramp
from sim_bridge.physics.uncertainty import (UncertaintyConfig, load_factor, measured_state,
                                            perturbed_pose)


@dataclasses.dataclass(frozen=True)
class State:          # the fields of physics.plant_sim.RobotState the noise touches
    x: float = 1.0
    y: float = 2.0
    yaw: float = 3.1
    v: float = 2.0
    yaw_rate: float = 0.1
    wheel_speed: float = 5.0
    steering_angle: float = 0.05


NOISY = UncertaintyConfig(seed=4, odom_position_sigma_m=0.05, odom_yaw_sigma_rad=0.01,
                          odom_speed_sigma_m_s=0.02, odom_yaw_rate_sigma_rad_s=0.01,
                          wheel_speed_sigma_rad_s=0.1, steering_sigma_rad=0.002)


def test_off_by_default_changes_nothing():
    off = UncertaintyConfig()
    state = State()
    assert measured_state(off, 0, 10, state) is state
    assert load_factor(off, 1) == 1.0
    assert perturbed_pose(off, 0, (1.0, 2.0, 0.5)) == (1.0, 2.0, 0.5)


def test_the_same_seed_robot_and_step_give_the_same_noise_and_others_differ():
    a = measured_state(NOISY, 1, 7, State())
    assert a == measured_state(NOISY, 1, 7, State())          # a state published again
    assert a != measured_state(NOISY, 1, 8, State())          # the next step
    assert a != measured_state(NOISY, 0, 7, State())          # another robot
    assert a != measured_state(dataclasses.replace(NOISY, seed=5), 1, 7, State())


def test_the_noise_has_the_stated_sigma_per_channel_and_no_bias():
    rows = np.array([[getattr(measured_state(NOISY, 0, k, State()), f) - getattr(State(), f)
                      for f in ('x', 'v', 'wheel_speed', 'steering_angle')]
                     for k in range(4000)])
    sigmas = (0.05, 0.02, 0.1, 0.002)
    for column, sigma in zip(rows.T, sigmas):
        assert np.std(column) == pytest.approx(sigma, rel=0.06)
        assert abs(np.mean(column)) < 4 * sigma / math.sqrt(len(column))


def test_two_seeds_give_different_draws_with_the_same_statistics():
    def xs(seed):
        cfg = dataclasses.replace(NOISY, seed=seed)
        return np.array([measured_state(cfg, 0, k, State()).x for k in range(3000)])
    a, b = xs(1), xs(2)
    assert not np.array_equal(a, b)
    assert np.std(a) == pytest.approx(np.std(b), rel=0.08)


def test_the_yaw_stays_wrapped():
    cfg = UncertaintyConfig(seed=1, odom_yaw_sigma_rad=0.5)
    yaws = [measured_state(cfg, 0, k, State(yaw=math.pi - 1e-3)).yaw for k in range(200)]
    assert all(-math.pi < y <= math.pi for y in yaws)


def test_the_load_factor_is_in_its_band_fixed_per_robot_and_scales_every_schedule():
    cfg = UncertaintyConfig(seed=9, load_uncertainty=0.3)
    factors = [load_factor(cfg, i) for i in range(200)]
    assert all(0.7 <= f <= 1.3 for f in factors)
    assert np.std(factors) == pytest.approx(0.6 / math.sqrt(12), rel=0.15)  # uniform
    assert load_factor(cfg, 3) == load_factor(cfg, 3)
    f = factors[0]
    assert ramp(2000.0, -5.0, floor_kg=100.0).scaled(f).mass_at(50.0) == \
        pytest.approx(f * 1750.0)
    assert constant(1000.0).scaled(f).mass_at(3.0) == pytest.approx(f * 1000.0)
    assert piecewise([0.0, 10.0], [0.0, 500.0]).scaled(f).mass_at(5.0) == \
        pytest.approx(f * 250.0)


@pytest.mark.parametrize('field, value, rule', [
    ('seed', -1, 'seed'), ('seed', 1.5, 'seed'), ('odom_position_sigma_m', -0.1, '>= 0'),
    ('steering_sigma_rad', math.nan, 'finite'), ('load_uncertainty', 0.95, r'\[0, 0.9\]'),
    ('wheel_speed_sigma_rad_s', True, 'finite')])
def test_bad_values_are_refused_naming_the_field(field, value, rule):
    with pytest.raises(ValueError, match=rule):
        UncertaintyConfig(**{field: value})
