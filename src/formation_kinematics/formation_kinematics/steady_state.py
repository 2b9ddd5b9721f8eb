"""Steady formation error left by the paper's virtual robot (eq. 1) on a circle.

On a circle of radius R the eq. 1 point, rigidly offset from the leader, moves with the
velocity (a, b) in the leader's frame,
    a = v + omega_L rho sin(phi),   b = -omega_L rho cos(phi),   omega_L = v / R,
not with the leader's (v, 0) that eq. 1 hands to the controller. Writing eq. 4 with the
point's true velocity (rotated into the follower's frame by theta_e, since
theta_v = theta_L) and the control of eq. 5 fed with v_v = v, omega_v = omega_L gives
    x_e' = a cos(theta_e) - b sin(theta_e) + omega y_e - v
    y_e' = a sin(theta_e) + b cos(theta_e) - omega x_e
    theta_e' = omega_L - omega
with v = v cos(theta_e) + k1 x_e and omega = omega_L + k2 v y_e sinc(theta_e) + k3 theta_e.
The steady error is the zero of these three equations (follower and virtual robot then
circle the same centre at the same rate), found here by Newton's method.
"""
from __future__ import annotations

import math

import numpy as np

from formation_base.checks import positive_float, real_float
from formation_kinematics.controller import KinematicGains
from formation_base.planar import wrap_angle
from formation_kinematics.geometry import sin_over_x


def _sinc_derivative(x: float) -> float:
    """d/dx sin(x)/x, with its series near 0."""
    if abs(x) < 1e-4:
        return -x / 3.0
    return (x * math.cos(x) - math.sin(x)) / x ** 2


def _steady_residual(e, v, omega_l, a, b, g):
    x_e, y_e, th = e
    return np.array([
        a * math.cos(th) - b * math.sin(th) + omega_l * y_e - v * math.cos(th) - g.k1 * x_e,
        a * math.sin(th) + b * math.cos(th) - omega_l * x_e,
        g.k2 * v * y_e * sin_over_x(th) + g.k3 * th])


def _steady_jacobian(e, v, omega_l, a, b, g):
    x_e, y_e, th = e
    return np.array([
        [-g.k1, omega_l, -a * math.sin(th) - b * math.cos(th) + v * math.sin(th)],
        [-omega_l, 0.0, a * math.cos(th) - b * math.sin(th)],
        [0.0, g.k2 * v * sin_over_x(th), g.k2 * v * y_e * _sinc_derivative(th) + g.k3]])


def paper_virtual_robot_steady_error(R: float, v: float, rho: float, phi: float,
                                     gains: KinematicGains, tol: float = 1e-12,
                                     max_iterations: int = 50) -> np.ndarray:
    """Steady [x_e [m], y_e [m], theta_e [rad]] with eq. 1's virtual robot on a circle.

    R [m]: the leader's turning radius, > 0 turning left (counter-clockwise), < 0 right,
    +-inf a straight line (no error). v [m/s] > 0: the leader's speed. rho [m], phi [rad]:
    the formation. Raises RuntimeError if Newton's method does not converge (no steady
    state near zero error, e.g. when the offset point is near the circle's centre).
    """
    R = real_float('R', R)
    if R == 0.0 or math.isnan(R):
        raise ValueError(f'R must be a non-zero number (+-inf for a straight line), got {R!r}')
    v = positive_float('v', v)
    rho = positive_float('rho', rho)
    phi = wrap_angle(phi)
    if not isinstance(gains, KinematicGains):
        raise TypeError(f'gains must be a KinematicGains, got {type(gains).__name__}')
    omega_l = v / R
    a = v + omega_l * rho * math.sin(phi)
    b = -omega_l * rho * math.cos(phi)
    e = np.zeros(3)
    for _ in range(max_iterations):
        residual = _steady_residual(e, v, omega_l, a, b, gains)
        if np.max(np.abs(residual)) < tol:
            return e
        try:
            step = np.linalg.solve(_steady_jacobian(e, v, omega_l, a, b, gains), residual)
        except np.linalg.LinAlgError:
            break
        e = e - step
        if not np.all(np.isfinite(e)) or abs(e[2]) > math.pi:
            break
    raise RuntimeError(f'no steady formation error found for R={R}, v={v}, rho={rho}, '
                       f'phi={phi} (Newton did not converge)')
