import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from formation_base.planar import PlanarState, wrap_angle
from formation_kinematics.geometry import sin_over_x


@pytest.mark.parametrize('angle, expected', [
    (0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi, math.pi),
    (-3 * math.pi, math.pi), (2 * math.pi, 0.0), (1.5 * math.pi, -0.5 * math.pi),
    (-1.5 * math.pi, 0.5 * math.pi), (7.0, 7.0 - 2 * math.pi)])
def test_wrap_angle_known_values(angle, expected):
    assert wrap_angle(angle) == pytest.approx(expected, abs=1e-12)
    assert isinstance(wrap_angle(angle), float)


@given(st.floats(-1e4, 1e4))
def test_wrap_angle_range_and_equivalence(angle):
    w = wrap_angle(angle)
    assert -math.pi < w <= math.pi
    turns = (angle - w) / (2 * math.pi)
    assert turns == pytest.approx(round(turns), abs=1e-9)


def test_wrap_angle_array_matches_scalar():
    angles = np.array([-10.0, -math.pi, -1.0, 0.0, 1.0, math.pi, 10.0])
    wrapped = wrap_angle(angles)
    assert isinstance(wrapped, np.ndarray)
    np.testing.assert_allclose(wrapped, [wrap_angle(a) for a in angles], atol=1e-12)


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_wrap_angle_rejects_non_finite(bad):
    with pytest.raises(ValueError, match='angle must be a finite number'):
        wrap_angle(bad)
    with pytest.raises(ValueError, match='angle must be finite'):
        wrap_angle(np.array([0.0, bad]))


def test_wrap_angle_accepts_numpy_scalars():
    assert wrap_angle(np.float32(4.0)) == pytest.approx(4.0 - 2 * math.pi, abs=1e-6)
    assert wrap_angle(np.array(4.0)) == pytest.approx(4.0 - 2 * math.pi)


def test_wrap_angle_rejects_wrong_type():
    with pytest.raises(TypeError, match='angle must be a real number'):
        wrap_angle('1.0')


def test_sin_over_x_values():
    assert sin_over_x(0.0) == 1.0
    assert sin_over_x(math.pi / 2) == pytest.approx(2 / math.pi, rel=1e-12)
    assert sin_over_x(1e-9) == pytest.approx(1.0, abs=1e-15)
    xs = np.array([-2.0, -0.5, 0.5, 2.0])
    np.testing.assert_allclose(sin_over_x(xs), np.sin(xs) / xs, rtol=1e-12)
    with pytest.raises(ValueError, match='x must be a finite number'):
        sin_over_x(math.nan)


def test_planar_state_defaults_and_pose():
    s = PlanarState(1, 2, 3)
    assert (s.v, s.omega) == (0.0, 0.0)
    assert isinstance(s.x, float)
    np.testing.assert_array_equal(s.pose, [1.0, 2.0, 3.0])
    with pytest.raises(AttributeError):
        s.x = 5.0


@pytest.mark.parametrize('field', ['x', 'y', 'theta', 'v', 'omega'])
def test_planar_state_rejects_non_finite(field):
    values = dict(x=0.0, y=0.0, theta=0.0, v=0.0, omega=0.0)
    values[field] = math.nan
    with pytest.raises(ValueError, match=f'{field} must be a finite number, got nan'):
        PlanarState(**values)
    values[field] = None
    with pytest.raises(TypeError, match=f'{field} must be a real number, got NoneType'):
        PlanarState(**values)


def test_planar_state_rejects_bool():
    with pytest.raises(TypeError, match='x must be a real number, got bool'):
        PlanarState(True, 0.0, 0.0)
