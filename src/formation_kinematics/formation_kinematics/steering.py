"""Yaw rate <-> front steering angle of a car-like robot (bicycle model of eq. 2).

The kinematic controller works in yaw-rate form; ``steering_angle_from_yaw_rate`` is the
one place where a yaw rate becomes a steering angle (used by the inner loop).
"""
from __future__ import annotations

import math

import numpy as np

from formation_base.checks import clamp, finite_array, finite_float, positive_float


def _check_max_steering_angle(value) -> float:
    value = finite_float('max_steering_angle', value)
    if not 0.0 < value < math.pi / 2.0:
        raise ValueError(f'max_steering_angle must be in (0, pi/2) rad, got {value!r}')
    return value


def _scalar_or_array(name, value):
    if np.ndim(value) == 0:
        return finite_float(name, value)
    return finite_array(name, value)


def steering_angle_from_yaw_rate(v, omega, wheelbase, max_steering_angle, min_speed=0.3):
    """Steering angle phi [rad] = atan(l omega / v) that gives yaw rate omega at speed v.

    Eq. 2 solved for phi (theta_dot = v tan(phi) / l). v [m/s] and omega [rad/s] may be
    arrays. Below ``min_speed`` [m/s] the speed magnitude ``min_speed`` is used, keeping
    the sign of v (v = 0 counts as forward), so phi stays finite and continuous on each
    side of v = 0 instead of blowing up; the result is clipped to +-max_steering_angle.
    """
    v = _scalar_or_array('v', v)
    omega = _scalar_or_array('omega', omega)
    wheelbase = positive_float('wheelbase', wheelbase)
    max_steering_angle = _check_max_steering_angle(max_steering_angle)
    min_speed = positive_float('min_speed', min_speed)
    if isinstance(v, float) and isinstance(omega, float):
        # The inner loop's call every period: the same operations in plain floats (with
        # numpy on scalars the call took 30 us, now 7)
        direction = 1.0 if v >= 0.0 else -1.0
        speed = max(abs(v), min_speed)
        return clamp(math.atan(wheelbase * omega / (direction * speed)),
                     -max_steering_angle, max_steering_angle)
    direction = np.where(np.asarray(v) >= 0.0, 1.0, -1.0)
    speed = np.maximum(np.abs(v), min_speed)
    phi = np.clip(np.arctan(wheelbase * np.asarray(omega) / (direction * speed)),
                  -max_steering_angle, max_steering_angle)
    return float(phi) if np.ndim(phi) == 0 else phi


def yaw_rate_from_steering_angle(v, phi, wheelbase):
    """Yaw rate [rad/s] = v tan(phi) / l of eq. 2, for speed v [m/s] and steering phi [rad]."""
    v = _scalar_or_array('v', v)
    phi = _scalar_or_array('phi', phi)
    wheelbase = positive_float('wheelbase', wheelbase)
    if np.any(np.abs(phi) >= math.pi / 2.0):
        raise ValueError(f'phi must be in (-pi/2, pi/2) rad, got {phi!r}')
    omega = np.asarray(v) * np.tan(phi) / wheelbase
    return float(omega) if np.ndim(omega) == 0 else omega
