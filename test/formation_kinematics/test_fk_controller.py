import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from support.closed_loop import rk4_step
from formation_kinematics.controller import (KinematicGains, error_dynamics, formation_error,
                                             kinematic_control, lyapunov_function,
                                             lyapunov_rate)
from formation_base.planar import PlanarState

GAINS = KinematicGains(1.0, 0.5, 1.0)


@pytest.mark.parametrize('name', ['k1', 'k2', 'k3'])
@pytest.mark.parametrize('bad', [-1.0, 0.0, math.nan, math.inf])
def test_gains_validation(name, bad):
    values = dict(k1=1.0, k2=0.5, k3=1.0)
    values[name] = bad
    with pytest.raises(ValueError, match=f'{name} must be a finite number > 0, got {bad!r}'):
        KinematicGains(**values)


def test_gains_wrong_type():
    with pytest.raises(TypeError, match='k2 must be a real number, got str'):
        KinematicGains(1.0, '0.5', 1.0)
    with pytest.raises(TypeError, match='gains must be a KinematicGains'):
        kinematic_control([0, 0, 0], 1.0, 0.0, (1.0, 0.5, 1.0))


def test_formation_error_in_follower_frame():
    # follower at (1, 1) facing +y; virtual robot 2 m ahead and 1 m to its right
    follower = PlanarState(1.0, 1.0, math.pi / 2)
    virtual = PlanarState(2.0, 3.0, math.pi / 2 + 0.3)
    np.testing.assert_allclose(formation_error(follower, virtual), [2.0, -1.0, 0.3],
                               atol=1e-12)
    np.testing.assert_allclose(formation_error((1.0, 1.0, math.pi / 2), (2.0, 3.0, 2.0)),
                               [2.0, -1.0, 2.0 - math.pi / 2], atol=1e-12)


def test_formation_error_wraps_heading():
    e = formation_error((0.0, 0.0, 3.0), (0.0, 0.0, -3.0))
    assert e[2] == pytest.approx(2 * math.pi - 6.0)


def test_formation_error_validation():
    with pytest.raises(ValueError, match=r'follower must have shape \(3,\)'):
        formation_error((0.0, 0.0), (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match='virtual must be finite'):
        formation_error((0.0, 0.0, 0.0), (0.0, math.nan, 0.0))


def test_kinematic_control_known_values():
    e = np.array([0.5, -0.2, 0.1])
    v, omega = kinematic_control(e, 2.0, 0.1, GAINS)
    assert v == pytest.approx(2.0 * math.cos(0.1) + 0.5)
    assert omega == pytest.approx(0.1 + 0.5 * 2.0 * -0.2 * math.sin(0.1) / 0.1 + 0.1)
    assert kinematic_control([0.0, 0.0, 0.0], 2.0, 0.1, GAINS) == (2.0, 0.1)


def test_kinematic_control_is_eq5_times_v_over_l():
    # eq. 5 as printed: phi = atan((v_v/v) tan(phi_v) + k2 l v_v y_e sinc/v + k3 l th/v)
    l, v_v, phi_v, e = 1.9, 1.7, 0.2, np.array([0.4, 0.3, -0.25])
    v, omega = kinematic_control(e, v_v, v_v * math.tan(phi_v) / l, GAINS)
    phi = math.atan((v_v / v) * math.tan(phi_v)
                    + GAINS.k2 * l * v_v * e[1] * (math.sin(e[2]) / e[2]) / v
                    + GAINS.k3 * l * e[2] / v)
    assert omega == pytest.approx(v * math.tan(phi) / l, rel=1e-12)


def test_control_validation():
    with pytest.raises(ValueError, match='v_v must be a finite number, got nan'):
        kinematic_control([0, 0, 0], math.nan, 0.0, GAINS)
    with pytest.raises(ValueError, match='omega_v must be a finite number, got inf'):
        kinematic_control([0, 0, 0], 1.0, math.inf, GAINS)
    with pytest.raises(ValueError, match='error must be finite'):
        kinematic_control([0, math.nan, 0], 1.0, 0.0, GAINS)
    with pytest.raises(ValueError, match=r'error must have shape \(3,\), got shape \(2,\)'):
        lyapunov_function([0, 0], GAINS)
    with pytest.raises(ValueError, match='omega must be a finite number'):
        error_dynamics([0, 0, 0], 1.0, math.nan, 1.0, 0.0)


def test_error_dynamics_matches_differentiated_eq3():
    """Eq. 4 is the time derivative of eq. 3 for two car-like robots (any inputs)."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        p = rng.uniform(-5, 5, 3)
        pv = rng.uniform(-5, 5, 3)
        v, omega, v_v, omega_v = rng.uniform(-2, 2, 4)
        h = 1e-6

        def moved(pose, speed, rate, dt):
            return pose + dt * np.array([speed * math.cos(pose[2]),
                                         speed * math.sin(pose[2]), rate])
        ahead = formation_error(moved(p, v, omega, h), moved(pv, v_v, omega_v, h))
        behind = formation_error(moved(p, v, omega, -h), moved(pv, v_v, omega_v, -h))
        numeric = (ahead - behind) / (2 * h)
        analytic = error_dynamics(formation_error(p, pv), v, omega, v_v, omega_v)
        np.testing.assert_allclose(numeric, analytic, atol=1e-6)


def test_lyapunov_values():
    e = [1.0, 2.0, 0.5]
    assert lyapunov_function(e, GAINS) == pytest.approx(0.5 + 2.0 + 0.25 / 1.0)
    assert lyapunov_rate(e, GAINS) == pytest.approx(-1.0 - 2.0 * 0.25)


def test_lyapunov_rate_is_derivative_along_eq4():
    """V' computed from eq. 4 with eq. 5 applied equals eq. 8 at random errors."""
    rng = np.random.default_rng(7)
    for _ in range(50):
        e = rng.uniform([-5, -5, -1.2], [5, 5, 1.2])
        v_v, omega_v = rng.uniform(0.5, 3.0), rng.uniform(-0.3, 0.3)
        v, omega = kinematic_control(e, v_v, omega_v, GAINS)
        de = error_dynamics(e, v, omega, v_v, omega_v)
        dv = e[0] * de[0] + e[1] * de[1] + e[2] * de[2] / GAINS.k2
        assert dv == pytest.approx(lyapunov_rate(e, GAINS), abs=1e-9)


def _closed_loop(pose, virtual_at, v_v, gains):
    def derivative(t, y):
        error = formation_error(y, virtual_at(t))
        v, omega = kinematic_control(error, v_v, 0.0, gains)
        return np.array([v * math.cos(y[2]), v * math.sin(y[2]), omega])  # eq. 2
    return derivative


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(x_e=st.floats(-5, 5), y_e=st.floats(-5, 5), theta_e=st.floats(-1.2, 1.2),
       v_v=st.floats(0.5, 3.0), heading=st.floats(-math.pi, math.pi),
       k1=st.floats(0.3, 2.0), k2=st.floats(0.2, 1.0), k3=st.floats(0.3, 2.0))
def test_lyapunov_decreases_in_closed_loop(x_e, y_e, theta_e, v_v, heading, k1, k2, k3):
    """Eq. 2 under eq. 5, straight-line virtual robot: V never rises, V' follows eq. 8."""
    gains = KinematicGains(k1, k2, k3)

    def virtual_at(t):
        return (v_v * t * math.cos(heading), v_v * t * math.sin(heading), heading)

    # follower pose that has error (x_e, y_e, theta_e) to the virtual robot at t = 0
    theta = heading - theta_e
    c, s = math.cos(theta), math.sin(theta)
    pose = np.array([-(c * x_e - s * y_e), -(s * x_e + c * y_e), theta])
    np.testing.assert_allclose(formation_error(pose, virtual_at(0.0)), [x_e, y_e, theta_e],
                               atol=1e-9)

    h, steps = 0.01, 600
    derivative = _closed_loop(pose, virtual_at, v_v, gains)
    errors = [formation_error(pose, virtual_at(0.0))]
    for k in range(steps):
        pose = rk4_step(derivative, k * h, pose, h)
        errors.append(formation_error(pose, virtual_at((k + 1) * h)))
    V = np.array([lyapunov_function(e, gains) for e in errors])
    rate = np.array([lyapunov_rate(e, gains) for e in errors])
    scale = max(V[0], 1e-3)
    assert np.all(np.diff(V) <= 1e-9 * scale)
    # V(t+h) - V(t-h) against Simpson's rule on eq. 8 (error O(h^4))
    smooth = np.abs(np.array(errors)[:, 2]) < 3.0  # a wrap of theta_e is a kink of V
    ok = smooth[:-2] & smooth[1:-1] & smooth[2:]
    numeric = (V[2:] - V[:-2]) / (2 * h)
    simpson = (rate[:-2] + 4 * rate[1:-1] + rate[2:]) / 6
    np.testing.assert_allclose(numeric[ok], simpson[ok], atol=1e-4 * (1 + np.abs(rate).max()))
    trapezoid = 0.5 * (rate[:-1] + rate[1:])
    # and the energy actually drains: V over 6 s falls by the integral of eq. 8
    assert V[-1] == pytest.approx(V[0] + np.sum(trapezoid) * h, abs=1e-3 * scale)


@pytest.mark.parametrize('index, name', [(0, 'v'), (1, 'omega'), (2, 'v_v'), (3, 'omega_v')])
def test_error_dynamics_validation(index, name):
    args = [1.0, 0.1, 1.0, 0.1]
    args[index] = -math.inf
    with pytest.raises(ValueError, match=f'{name} must be a finite number, got -inf'):
        error_dynamics([0.0, 0.0, 0.0], *args)
    with pytest.raises(TypeError, match='gains must be a KinematicGains'):
        lyapunov_rate([0.0, 0.0, 0.0], None)
