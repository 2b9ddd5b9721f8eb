"""Circle and straight references: car kinematics, limits, start time, pauses, checks."""
import math

import numpy as np
import pytest

from leader_planner.trajectories import (
    CarLimits, CircleTrajectory, ConfigError, StraightTrajectory, continue_at_speed)

DT = 0.005


def sample(trajectory, t_end, t0=0.0):
    t = np.arange(t0, t_end, DT)
    states = np.array([trajectory.state(float(ti)) for ti in t])
    return t, states


def assert_kinematic(t, states, tol=5e-3):
    """Numerical derivatives of x, y, theta match v cos, v sin, omega (eq. 2); the
    tolerance covers the central-difference error at acceleration kinks (a * DT / 2)."""
    x, y, theta, v, omega = states.T
    theta = np.unwrap(theta)
    dx, dy, dth = (np.gradient(q, t) for q in (x, y, theta))
    inner = slice(2, -2)
    np.testing.assert_allclose(dx[inner], (v * np.cos(theta))[inner], atol=tol)
    np.testing.assert_allclose(dy[inner], (v * np.sin(theta))[inner], atol=tol)
    np.testing.assert_allclose(dth[inner], omega[inner], atol=tol)


def test_circle_is_car_kinematic_and_on_the_circle():
    traj = CircleTrajectory((0.0, 20.0), 20.0, 2.0, max_accel=1.0)
    t, st = sample(traj, 40.0)
    assert_kinematic(t, st)
    np.testing.assert_allclose(np.hypot(st[:, 0], st[:, 1] - 20.0), 20.0, atol=1e-9)
    cruising = t > 2.5
    np.testing.assert_allclose(st[cruising, 3], 2.0, atol=1e-12)
    np.testing.assert_allclose(st[cruising, 4], 0.1, atol=1e-12)   # v / R, counter-clockwise
    assert st[0, :3] == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_circle_clockwise_and_from_start_pose():
    traj = CircleTrajectory.from_start_pose((5.0, 1.0, math.pi / 2), 10.0, 1.5, direction=-1,
                                            max_accel=2.0)
    assert traj.path.center == pytest.approx((15.0, 1.0))
    st = traj.state(0.0)
    assert (st.x, st.y, st.theta) == pytest.approx((5.0, 1.0, math.pi / 2))
    t, states = sample(traj, 20.0)
    assert_kinematic(t, states)
    assert np.all(states[t > 1.0, 4] < 0)          # turning right
    np.testing.assert_allclose(np.hypot(states[:, 0] - 15.0, states[:, 1] - 1.0), 10.0, atol=1e-9)


def test_start_ramp_respects_max_accel():
    traj = StraightTrajectory((1.0, 2.0), 0.3, 3.0, max_accel=0.75)
    t, st = sample(traj, 8.0)
    accel = np.gradient(st[:, 3], t)
    assert accel.max() <= 0.75 + 1e-6
    assert traj.state(4.0).v == pytest.approx(3.0)
    assert traj.state(2.0).v == pytest.approx(1.5)
    assert_kinematic(t, st)
    assert np.allclose(st[:, 2], 0.3) and np.allclose(st[:, 4], 0.0)


def test_start_time_holds_the_start_pose():
    traj = StraightTrajectory((0.0, 0.0), 0.0, 2.0, start_time=5.0, max_accel=1.0)
    for t in (0.0, 2.0, 5.0):
        assert traj.state(t) == (0.0, 0.0, 0.0, 0.0, 0.0)
    assert traj.state(6.0).x == pytest.approx(0.5)
    assert traj.state(6.0).v == pytest.approx(1.0)


def test_pause_stops_smoothly_and_keeps_arc_length():
    plain = CircleTrajectory((0.0, 20.0), 20.0, 2.0, max_accel=1.0, max_decel=1.0)
    paused = CircleTrajectory((0.0, 20.0), 20.0, 2.0, max_accel=1.0, max_decel=1.0,
                              pauses=[(20.0, 10.0)])
    ramp = paused.warp.pauses[0].ramp_s
    assert ramp == pytest.approx(3.0)              # 1.5 v / max_decel
    t, st = sample(paused, 50.0)
    assert_kinematic(t, st)
    accel = np.gradient(st[:, 3], t)
    assert np.abs(accel[t > 5.0]).max() <= 1.0 + 1e-3      # braking within max_decel
    still = (t > 20.0 + ramp + 1e-6) & (t < 20.0 + ramp + 10.0 - 1e-6)
    assert np.all(st[still, 3] == 0.0)
    assert np.ptp(st[still, 0]) == 0.0 and np.ptp(st[still, 1]) == 0.0
    # The paused reference is the plain one delayed by duration + ramp (ramps lose r/2 each).
    for t_late in (40.0, 47.3):
        assert paused.arc_length(t_late) == \
            pytest.approx(plain.arc_length(t_late - 13.0), abs=1e-9)
        assert paused.state(t_late)[:3] == pytest.approx(plain.state(t_late - 13.0)[:3], abs=1e-9)
    assert np.all(np.diff([paused.arc_length(ti) for ti in t]) >= -1e-12)


def test_speed_change_continues_from_current_point():
    traj = CircleTrajectory((0.0, 20.0), 20.0, 2.0, max_accel=1.0, max_decel=0.5)
    faster = continue_at_speed(traj, 10.0, 1.0, 1.0, 0.5)
    for t in (0.0, 5.0, 10.0):
        assert faster.state(t) == pytest.approx(traj.state(t), abs=1e-12)
    assert faster.state(11.0).v == pytest.approx(1.5)
    assert faster.state(20.0).v == pytest.approx(1.0)
    t, st = sample(faster, 30.0, t0=5.0)
    assert_kinematic(t, st)


def test_time_at_arc_length_inverts_the_profile():
    traj = StraightTrajectory((0.0, 0.0), 0.0, 2.0, start_time=3.0, max_accel=1.0,
                              pauses=[(10.0, 4.0)])
    for s in (0.5, 10.0, 40.0):
        t = traj.time_at_arc_length(s)
        assert traj.arc_length(t) == pytest.approx(s, abs=1e-6)
        assert traj.arc_length(t - 0.01) < s


def test_curvature_limit_uses_car_geometry():
    limits = CarLimits(1.9, 0.6, 0.8)
    assert limits.max_curvature == pytest.approx(0.8 * math.tan(0.6) / 1.9)
    with pytest.raises(ConfigError, match=r'radius: must be >= 3\.4\d+ m'):
        CircleTrajectory((0.0, 0.0), 3.0, 1.0)
    CircleTrajectory((0.0, 0.0), 3.5, 1.0)


@pytest.mark.parametrize('kwargs, message', [
    (dict(speed=float('nan')), 'speed: must be finite, got nan'),
    (dict(speed=-1.0), r'speed: must be in \(0, 20\], got -1'),
    (dict(speed='fast'), "speed: must be a number, got 'fast'"),
    (dict(direction=0), 'direction: must be \\+1'),
    (dict(center=(1.0,)), 'center: must have 2 numbers, got 1'),
    (dict(center=(1.0, float('inf'))), r'center\[1\]: must be finite'),
    (dict(max_accel=0.0), r'max_accel: must be in \(0, 50\]'),
    (dict(pauses=[(10.0, -1.0)]), 'pauses: pause 0 duration must be > 0 s'),
    (dict(pauses=[(10.0, 1.0), (11.0, 1.0)]), 'pauses: pause 1 starts at 11 s'),
    (dict(start_time=5.0, pauses=[(1.0, 1.0)]),
     'pauses: pause 0 starts at 1 s, before start_time'),
    (dict(start_time=-1.0), r'start_time: must be in \[0, inf\]'),
])
def test_bad_values_are_named(kwargs, message):
    args = dict(center=(0.0, 0.0), radius=10.0, speed=1.0)
    args.update(kwargs)
    with pytest.raises(ConfigError, match=message):
        CircleTrajectory(**args)


def test_bad_time_is_rejected():
    traj = StraightTrajectory((0.0, 0.0), 0.0, 1.0)
    with pytest.raises(ValueError, match='t: must be finite'):
        traj.state(float('nan'))
