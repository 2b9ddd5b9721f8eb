"""make_trajectory validation and consistent run-time rebuilds."""
import math

import pytest

from leader_planner.config import make_trajectory, rebuild_trajectory
from leader_planner.routes import WaypointRoute
from leader_planner.trajectories import CircleTrajectory, ConfigError, StraightTrajectory

CIRCLE = {'type': 'circle', 'center': [0, 20], 'radius': 20, 'speed': 2, 'direction': 1,
          'start_time': 1.0, 'pauses': [30.0, 5.0]}
ROUTE = {'type': 'route', 'waypoints': [0, 0, 40, 0, 40, 30], 'cruise_speed': 2.0,
         'max_accel': 0.5, 'max_decel': 0.5, 'max_lateral_accel': 0.5}


def test_types_and_flat_lists():
    circle = make_trajectory(CIRCLE)
    assert isinstance(circle, CircleTrajectory)
    assert [(p.t_start, p.duration_s) for p in circle.warp.pauses] == [(30.0, 5.0)]
    assert circle.state(0.5) == pytest.approx((0.0, 0.0, 0.0, 0.0, 0.0), abs=1e-12)
    route = make_trajectory(ROUTE)
    assert isinstance(route, WaypointRoute)
    assert route.path.waypoints.tolist() == [[0, 0], [40, 0], [40, 30]]
    line = make_trajectory({'type': 'straight', 'start': [1, 2], 'heading': 0.5, 'speed': 1})
    assert isinstance(line, StraightTrajectory)
    posed = make_trajectory({'type': 'circle', 'start_pose': [1, 1, 0], 'radius': 5,
                             'speed': 1, 'direction': -1.0})
    assert posed.path.center == pytest.approx((1.0, -4.0))


@pytest.mark.parametrize('change, message', [
    ({'type': 'spiral'}, "type: must be one of circle, straight, route, got 'spiral'"),
    ({'radius': 1.0}, 'radius: must be >= 3.4'),
    ({'speed': None}, 'speed: must be a number, got None'),
    ({'colour': 'red'}, "colour: is not a field of a circle trajectory"),
    ({'pauses': [1.0, 2.0, 3.0]}, 'pauses: flat list must have an even length, got 3'),
    ({'wheelbase': 0.0}, r'wheelbase: must be in \(0, 100\]'),
    ({'start_pose': [0, 0, 0]}, 'start_pose: give either start_pose or center'),
])
def test_bad_config_is_named(change, message):
    config = dict(CIRCLE, **change)
    with pytest.raises(ConfigError, match=message):
        make_trajectory(config)


def test_missing_field():
    with pytest.raises(ConfigError, match='cruise_speed: is required for a route'):
        make_trajectory({'type': 'route', 'waypoints': [0, 0, 1, 0]})


def test_before_start_anything_may_change():
    old = make_trajectory(CIRCLE)
    new_config = dict(CIRCLE, radius=30, start_time=2.0)
    new = rebuild_trajectory(old, CIRCLE, new_config, t_now=0.5)
    assert new.path.radius == 30.0
    with pytest.raises(ConfigError, match='start_time: cannot be set to 0.2 s, before'):
        rebuild_trajectory(old, CIRCLE, dict(CIRCLE, start_time=0.2), t_now=0.5)


def test_moving_speed_change_is_continuous_and_geometry_is_fixed():
    old = make_trajectory(CIRCLE)
    new = rebuild_trajectory(old, CIRCLE, dict(CIRCLE, speed=3.0), t_now=10.0)
    assert new.state(10.0) == pytest.approx(old.state(10.0), abs=1e-12)
    assert new.state(9.0) == pytest.approx(old.state(9.0), abs=1e-12)
    assert new.state(20.0).v == pytest.approx(3.0)
    # The future pause keeps its time and length; its ramp grows with the new speed.
    (pause,) = new.warp.pauses
    assert (pause.t_start, pause.duration_s, pause.ramp_s) == (30.0, 5.0, 9.0)
    with pytest.raises(ConfigError, match=r'radius: cannot change while the reference is moving'):
        rebuild_trajectory(old, CIRCLE, dict(CIRCLE, radius=30), t_now=10.0)


def test_moving_pause_changes_only_in_the_future():
    old = make_trajectory(CIRCLE)
    added = rebuild_trajectory(old, CIRCLE, dict(CIRCLE, pauses=[30, 5, 60, 2]), t_now=31.0)
    assert added.state(31.0) == pytest.approx(old.state(31.0), abs=1e-12)
    assert [p.t_start for p in added.warp.pauses] == [30.0, 60.0]
    with pytest.raises(ConfigError, match='pauses: pauses that started by t = 31 s'):
        rebuild_trajectory(old, CIRCLE, dict(CIRCLE, pauses=[]), t_now=31.0)
    removed = rebuild_trajectory(old, CIRCLE, dict(CIRCLE, pauses=[]), t_now=20.0)
    assert removed.warp.pauses == ()


def test_route_rebuild_twice_stays_a_route():
    old = make_trajectory(ROUTE)
    cfg1 = dict(ROUTE, cruise_speed=1.0)
    first = rebuild_trajectory(old, ROUTE, cfg1, t_now=10.0)
    cfg2 = dict(cfg1, cruise_speed=2.5, pauses=[40.0, 3.0])
    second = rebuild_trajectory(first, cfg1, cfg2, t_now=20.0)
    assert second.state(20.0) == pytest.approx(first.state(20.0), abs=1e-12)
    assert second.state(10.0) == pytest.approx(old.state(10.0), abs=1e-12)
    end = second.state(second.duration + 1.0)
    assert (end.x, end.y, end.v) == pytest.approx((40.0, 30.0, 0.0), abs=1e-9)
    assert math.isfinite(second.duration)
