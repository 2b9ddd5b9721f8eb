"""Lyapunov kinematic controller of the paper: error (eq. 3), error dynamics (eq. 4),
control law (eq. 5), Lyapunov function (eq. 6) and its rate (eq. 8).

Everything is in yaw-rate form: the follower's input is (v [m/s], omega [rad/s]) with
omega = v tan(phi) / l (eq. 2); the steering angle is formed elsewhere (steering.py).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple, Union

import numpy as np
import numpy.typing as npt

from formation_base.checks import finite_array, finite_float, positive_float
from formation_base.planar import PlanarState, wrap_angle
from formation_kinematics.geometry import sin_over_x

PoseLike = Union[PlanarState, npt.ArrayLike]


@dataclass(frozen=True)
class KinematicGains:
    """Gains k1 [1/s], k2 [1/m^2], k3 [1/s] of eq. 5; all must be finite and > 0."""

    k1: float
    k2: float
    k3: float

    def __post_init__(self):
        for name in ('k1', 'k2', 'k3'):
            object.__setattr__(self, name, positive_float(name, getattr(self, name)))


def _pose(name: str, value) -> np.ndarray:
    if isinstance(value, PlanarState):
        return value.pose
    return finite_array(name, value, shape=(3,))


def _error(value) -> np.ndarray:
    return finite_array('error', value, shape=(3,))


def _gains(value) -> KinematicGains:
    if not isinstance(value, KinematicGains):
        raise TypeError(f'gains must be a KinematicGains, got {type(value).__name__}')
    return value


def formation_error(follower: PoseLike, virtual: PoseLike) -> np.ndarray:
    """[x_e [m], y_e [m], theta_e [rad]] = T(theta) (p_v - p), eq. 3.

    The virtual robot's position expressed in the follower's frame, and the heading
    difference wrapped to (-pi, pi]. Poses are PlanarState or (x, y, theta).
    """
    x, y, theta = _pose('follower', follower)
    x_v, y_v, theta_v = _pose('virtual', virtual)
    dx, dy = x_v - x, y_v - y
    c, s = np.cos(theta), np.sin(theta)
    return np.array([c * dx + s * dy, -s * dx + c * dy, wrap_angle(theta_v - theta)])


def kinematic_control(error, v_v, omega_v, gains: KinematicGains) -> Tuple[float, float]:
    """Follower speed v [m/s] and yaw rate omega [rad/s] of eq. 5 (yaw-rate form).

        v     = v_v cos(theta_e) + k1 x_e
        omega = omega_v + k2 v_v y_e sin(theta_e)/theta_e + k3 theta_e

    The second line is eq. 5's steering law multiplied through by v/l: eq. 5 says
    tan(phi) = (v_v/v) tan(phi_v) + k2 l v_v y_e (sin theta_e/theta_e)/v + k3 l theta_e/v,
    and v tan(phi)/l = omega, v_v tan(phi_v)/l = omega_v (eq. 2), so the division by v
    disappears. v_v [m/s] and omega_v [rad/s] are the virtual robot's speed and yaw rate.
    """
    x_e, y_e, theta_e = _error(error)
    v_v = finite_float('v_v', v_v)
    omega_v = finite_float('omega_v', omega_v)
    g = _gains(gains)
    v = v_v * np.cos(theta_e) + g.k1 * x_e
    omega = omega_v + g.k2 * v_v * y_e * sin_over_x(theta_e) + g.k3 * theta_e
    return float(v), float(omega)


def error_dynamics(error, v, omega, v_v, omega_v) -> np.ndarray:
    """d/dt [x_e, y_e, theta_e] of eq. 4 in yaw-rate form (v tan(phi)/l = omega).

        x_e' = v_v cos(theta_e) + y_e omega - v
        y_e' = v_v sin(theta_e) - x_e omega
        theta_e' = omega_v - omega

    Valid when the virtual robot itself moves like a car-like robot with speed v_v and
    yaw rate omega_v (true for the exact virtual robot, not for eq. 1 on a curve).
    """
    x_e, y_e, theta_e = _error(error)
    v = finite_float('v', v)
    omega = finite_float('omega', omega)
    v_v = finite_float('v_v', v_v)
    omega_v = finite_float('omega_v', omega_v)
    return np.array([v_v * np.cos(theta_e) + y_e * omega - v,
                     v_v * np.sin(theta_e) - x_e * omega,
                     omega_v - omega])


def lyapunov_function(error, gains: KinematicGains) -> float:
    """V = x_e^2/2 + y_e^2/2 + theta_e^2/(2 k2), eq. 6 [m^2]."""
    x_e, y_e, theta_e = _error(error)
    g = _gains(gains)
    return float(0.5 * x_e ** 2 + 0.5 * y_e ** 2 + theta_e ** 2 / (2.0 * g.k2))


def lyapunov_rate(error, gains: KinematicGains) -> float:
    """dV/dt = -k1 x_e^2 - (k3/k2) theta_e^2 <= 0, eq. 8 [m^2/s].

    Holds along eq. 4 when the follower applies exactly the (v, omega) of eq. 5.
    """
    x_e, _, theta_e = _error(error)
    g = _gains(gains)
    return float(-g.k1 * x_e ** 2 - (g.k3 / g.k2) * theta_e ** 2)
