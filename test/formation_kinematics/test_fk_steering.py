import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from formation_kinematics.steering import (steering_angle_from_yaw_rate,
                                           yaw_rate_from_steering_angle)

L = 1.9
MAX = 0.6


@given(v=st.floats(0.3, 10.0) | st.floats(-10.0, -0.3), phi=st.floats(-0.59, 0.59))
def test_inverse_consistency(v, phi):
    omega = yaw_rate_from_steering_angle(v, phi, L)
    assert steering_angle_from_yaw_rate(v, omega, L, MAX) == pytest.approx(phi, abs=1e-12)


def test_known_value():
    # l omega / v = 1.9 * 0.1 / 2 -> atan(0.095)
    assert steering_angle_from_yaw_rate(2.0, 0.1, L, MAX) == pytest.approx(math.atan(0.095))
    assert yaw_rate_from_steering_angle(2.0, math.atan(0.095), L) == pytest.approx(0.1)


def test_clipped_to_limit():
    assert steering_angle_from_yaw_rate(1.0, 5.0, L, MAX) == MAX
    assert steering_angle_from_yaw_rate(1.0, -5.0, L, MAX) == -MAX


def test_low_speed_uses_min_speed_keeping_sign():
    omega = 0.05
    at_min = math.atan(L * omega / 0.3)
    for v in (0.0, 1e-9, 0.1, 0.3):
        assert steering_angle_from_yaw_rate(v, omega, L, MAX) == pytest.approx(at_min)
    for v in (-1e-9, -0.1, -0.3):
        assert steering_angle_from_yaw_rate(v, omega, L, MAX) == pytest.approx(-at_min)
    assert steering_angle_from_yaw_rate(-0.0, omega, L, MAX) == pytest.approx(at_min)


def test_continuous_through_min_speed():
    v = np.linspace(0.25, 0.35, 101)
    phi = steering_angle_from_yaw_rate(v, 0.05, L, MAX)
    assert np.max(np.abs(np.diff(phi))) < 1e-3
    assert np.all(np.isfinite(phi))


def test_negative_speed_reverses_steering():
    # reversing with a positive yaw rate needs a negative steering angle
    phi = steering_angle_from_yaw_rate(-2.0, 0.1, L, MAX)
    assert phi == pytest.approx(-math.atan(0.095))
    assert yaw_rate_from_steering_angle(-2.0, phi, L) == pytest.approx(0.1)


def test_arrays():
    phi = steering_angle_from_yaw_rate(np.array([1.0, -1.0, 0.0]), np.array([0.1, 0.1, 0.0]),
                                       L, MAX)
    np.testing.assert_allclose(phi, [math.atan(0.19), -math.atan(0.19), 0.0])


@pytest.mark.parametrize('kwargs, message', [
    (dict(wheelbase=0.0), 'wheelbase must be a finite number > 0, got 0.0'),
    (dict(wheelbase=-1.9), 'wheelbase must be a finite number > 0, got -1.9'),
    (dict(wheelbase=math.inf), 'wheelbase must be a finite number > 0, got inf'),
    (dict(max_steering_angle=0.0), r'max_steering_angle must be in \(0, pi/2\) rad, got 0.0'),
    (dict(max_steering_angle=math.pi / 2), r'max_steering_angle must be in \(0, pi/2\)'),
    (dict(max_steering_angle=math.nan), 'max_steering_angle must be a finite number'),
    (dict(min_speed=0.0), 'min_speed must be a finite number > 0, got 0.0'),
    (dict(v=math.nan), 'v must be a finite number, got nan'),
    (dict(omega=math.inf), 'omega must be a finite number, got inf'),
])
def test_steering_validation(kwargs, message):
    args = dict(v=1.0, omega=0.1, wheelbase=L, max_steering_angle=MAX, min_speed=0.3)
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        steering_angle_from_yaw_rate(**args)


def test_yaw_rate_validation():
    with pytest.raises(ValueError, match=r'phi must be in \(-pi/2, pi/2\) rad'):
        yaw_rate_from_steering_angle(1.0, math.pi / 2, L)
    with pytest.raises(ValueError, match='wheelbase must be a finite number > 0, got -1.0'):
        yaw_rate_from_steering_angle(1.0, 0.1, -1.0)
    with pytest.raises(TypeError, match='v must be a real number'):
        yaw_rate_from_steering_angle('fast', 0.1, L)
