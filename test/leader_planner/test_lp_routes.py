"""Waypoint routes: followable by the car, near the waypoints, limits, end at rest, canyon."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies

from leader_planner.routes import WaypointRoute, canyon_route, corner_shape
from leader_planner.trajectories import CarLimits, ConfigError

from test_lp_trajectories import assert_kinematic, sample

SQUARE = [(0.0, 0.0), (40.0, 0.0), (40.0, 30.0), (0.0, 30.0), (10.0, 10.0)]


@pytest.fixture(scope='module')
def route():
    return WaypointRoute(SQUARE, 3.0, max_accel=0.6, max_decel=0.8, max_lateral_accel=0.5,
                         corner_radius=6.0, transition_length=3.0)


@pytest.fixture(scope='module')
def samples(route):
    return sample(route, route.duration + 5.0)


def test_route_is_car_kinematic(samples):
    assert_kinematic(*samples)


def test_curvature_continuous_and_below_car_limit(route):
    s = np.linspace(0.0, route.path.length, 20001)
    kappa = np.array([route.path.curvature(si) for si in s])
    assert np.abs(kappa).max() <= CarLimits().max_curvature
    assert np.abs(kappa).max() == pytest.approx(1 / 6.0)   # the corner arcs
    # continuous: the jump between neighbours is bounded by the clothoid slope * ds
    assert np.abs(np.diff(kappa)).max() <= (1 / 6.0) / 3.0 * (s[1] - s[0]) * 1.01


def test_speed_profile_respects_limits(route, samples):
    t, st = samples
    v, omega = st[:, 3], st[:, 4]
    accel = np.gradient(v, t)
    assert v.max() <= 3.0 + 1e-9 and v.min() >= 0.0
    assert accel.max() <= 0.6 + 1e-3
    assert accel.min() >= -0.8 - 1e-3
    assert (np.abs(v * omega)).max() <= 0.5 + 1e-6       # lateral accel v^2 kappa
    assert np.abs(omega / np.maximum(v, 1e-9))[v > 0.05].max() <= CarLimits().max_curvature
    assert v.max() == pytest.approx(3.0)                 # does reach cruise on long legs


def test_route_passes_near_waypoints_and_stays_at_the_end(route, samples):
    t, st = samples
    xy = st[:, :2]
    assert st[0, :3] == pytest.approx((0.0, 0.0, 0.0))
    end = route.state(route.duration + 100.0)
    assert (end.x, end.y, end.v, end.omega) == pytest.approx((10.0, 10.0, 0.0, 0.0), abs=1e-9)
    assert end.theta == pytest.approx(math.atan2(-20.0, 10.0))
    # Corners are cut, not skipped: 90 deg corners by < 3.5 m, the 117 deg one by < 6 m.
    for (wx, wy), cut in zip(SQUARE[1:-1], (3.5, 3.5, 6.0)):
        gap = np.hypot(xy[:, 0] - wx, xy[:, 1] - wy).min()
        assert 0.5 < gap < cut
    # Straight parts lie exactly on the polyline legs.
    straight = np.abs(st[:, 4]) < 1e-12
    on_first_leg = straight & (xy[:, 0] < 30.0) & (xy[:, 1] < 1.0)
    assert on_first_leg.sum() > 100 and np.abs(xy[on_first_leg, 1]).max() < 1e-9


def test_segment_speeds_cap_each_leg():
    route = WaypointRoute([(0.0, 0.0), (60.0, 0.0), (60.0, 60.0)], 4.0, max_accel=1.0,
                          max_decel=1.0, max_lateral_accel=1.0, segment_speeds=[1.0, 4.0])
    t, st = sample(route, route.duration)
    first_leg = st[:, 0] < 50.0
    assert st[first_leg, 3].max() == pytest.approx(1.0)
    assert st[:, 3].max() == pytest.approx(4.0)


def test_short_legs_shrink_corners_or_fail_clearly():
    tight = WaypointRoute([(0.0, 0.0), (10.0, 0.0), (10.0, 8.0)], 1.0, corner_radius=8.0)
    kappa = max(abs(p.kappa1) for p in tight.path.pieces)
    assert 1 / 8.0 < kappa <= CarLimits().max_curvature     # shrunk to fit, still followable
    with pytest.raises(ConfigError, match=r'waypoints: corner at waypoint 1 \(4, 0\) needs'):
        WaypointRoute([(0.0, 0.0), (4.0, 0.0), (4.0, 3.0)], 1.0)


def test_corner_tangent_length_of_plain_arc():
    # No transition to speak of: the tangent length of an arc is R tan(turn/2).
    kappa, _, arc, tangent = corner_shape(math.pi / 2, 10.0, 1e-6)
    assert tangent == pytest.approx(10.0, rel=1e-6)
    assert arc == pytest.approx(10.0 * math.pi / 2, rel=1e-6)


@pytest.mark.parametrize('waypoints, message', [
    ([(0.0, 0.0)], 'waypoints: needs at least 2 points, got 1'),
    ([(0.0, 0.0), (0.0, 0.0), (5.0, 0.0)], 'waypoints: points 0 and 1 coincide'),
    ([(0.0, 0.0), (50.0, 0.0), (0.0, 0.1)], 'waypoints: turn at waypoint 1 is 179'),
    ([(0.0, 0.0), (1.0, float('nan'))], r'waypoints\[1\]\[1\]: must be finite'),
    ('abc', 'waypoints: must be a list'),
])
def test_bad_waypoints(waypoints, message):
    with pytest.raises(ConfigError, match=message):
        WaypointRoute(waypoints, 1.0)


def test_bad_route_fields():
    with pytest.raises(ConfigError, match=r'segment_speeds: needs one speed per segment \(1\)'):
        WaypointRoute([(0.0, 0.0), (5.0, 0.0)], 1.0, segment_speeds=[1.0, 2.0])
    with pytest.raises(ConfigError, match=r'corner_radius: must be >= 3\.4'):
        WaypointRoute([(0.0, 0.0), (5.0, 0.0)], 1.0, corner_radius=2.0)
    with pytest.raises(ConfigError, match=r'max_lateral_accel: must be in \(0, 50\]'):
        WaypointRoute([(0.0, 0.0), (5.0, 0.0)], 1.0, max_lateral_accel=-1.0)


def test_speed_change_on_a_route_continues_from_current_point(route):
    slower = route.continue_with(12.0, 1.5, 0.6, 0.8, 0.5)
    for t in (0.0, 6.0, 12.0):
        assert slower.state(t) == pytest.approx(route.state(t), abs=1e-9)
    t, st = sample(slower, slower.duration + 1.0, t0=8.0)
    assert_kinematic(t, st)
    assert np.gradient(st[:, 3], t).min() >= -0.8 - 1e-3
    assert st[t > 20.0, 3].max() <= 1.5 + 1e-9
    end = slower.state(slower.duration + 1.0)
    assert (end.x, end.y, end.v) == pytest.approx((10.0, 10.0, 0.0), abs=1e-9)


def test_canyon_route_runs_along_the_axis():
    canyon = canyon_route((50.0, 10.0), math.radians(30.0), 40.0, approach=25.0, exit=20.0)
    axis = np.array([math.cos(math.radians(30.0)), math.sin(math.radians(30.0))])
    pts = np.array(canyon.waypoints)
    np.testing.assert_allclose(pts[1], np.array([50.0, 10.0]) - 20.0 * axis)
    np.testing.assert_allclose(pts[2], np.array([50.0, 10.0]) + 20.0 * axis)
    assert (canyon.entry_s, canyon.exit_s) == (25.0, 65.0)
    traj = WaypointRoute(canyon.waypoints, 2.0)
    assert traj.path.length == pytest.approx(85.0)
    t_in, t_out = (traj.time_at_arc_length(s) for s in (canyon.entry_s, canyon.exit_s))
    assert (traj.state(t_in).x, traj.state(t_in).y) == pytest.approx(tuple(pts[1]), abs=1e-6)
    mid = traj.state(0.5 * (t_in + t_out))
    assert mid.theta == pytest.approx(math.radians(30.0)) and mid.omega == 0.0


def test_zigzag_with_right_turns_is_followable():
    zigzag = [(0.0, 0.0), (30.0, 0.0), (45.0, -20.0), (70.0, -5.0), (70.0, 30.0)]
    route = WaypointRoute(zigzag, 2.5, max_accel=0.5, max_decel=0.5, max_lateral_accel=0.6)
    turns = [p.kappa1 for p in route.path.pieces if p.kappa0 == 0.0 and p.kappa1 != 0.0]
    assert [math.copysign(1, k) for k in turns] == [-1, 1, 1]
    t, st = sample(route, route.duration + 1.0)
    assert_kinematic(t, st)
    assert np.abs(st[:, 3] * st[:, 4]).max() <= 0.6 + 1e-6
    assert st[-1, :2] == pytest.approx((70.0, 30.0), abs=1e-9)


point = strategies.tuples(strategies.floats(-50.0, 50.0), strategies.floats(-50.0, 50.0))


@settings(max_examples=40, deadline=None)
@given(strategies.lists(point, min_size=2, max_size=5))
def test_random_routes_are_followable_or_refused(waypoints):
    try:
        route = WaypointRoute(waypoints, 2.0)
    except ConfigError as error:
        assert error.param == 'waypoints'
        return
    path = route.path
    limit = CarLimits().max_curvature
    for a, b in zip(path.pieces[:-1], path.pieces[1:]):
        end = path.pose(b.s0 - 1e-12)
        assert (end[0], end[1]) == pytest.approx((b.x0, b.y0), abs=1e-6)   # pieces connect
        assert a.kappa1 == pytest.approx(b.kappa0, abs=1e-12)             # curvature continuous
        assert max(abs(a.kappa0), abs(a.kappa1)) <= limit * (1 + 1e-9)
    x, y, _ = path.pose(path.length)
    assert (x, y) == pytest.approx(waypoints[-1], abs=1e-6)
    assert route.state(route.duration + 1.0).v == 0.0
