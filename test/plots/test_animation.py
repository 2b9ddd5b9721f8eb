"""The pure part of the animation: frame times, interpolation, car outline geometry,
formation label (no bag, no matplotlib)."""
import ast
import math
from pathlib import Path

import numpy as np
import pytest

from formation_base.robot import RobotParams
from sim_bridge.analysis import animation as anim
from sim_bridge.physics.robot_model import ackermann_wheel_angles

P = RobotParams()   # wheelbase 1.9, track 1.6, chassis 3.0 x 1.8, wheel r 0.4, width 0.3 [m]


def test_the_module_is_pure():
    tree = ast.parse(Path(anim.__file__).read_text())
    names = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    names |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert not {m for m in names if m.split('.')[0] in ('rclpy', 'matplotlib')}


@pytest.mark.parametrize('duration, speed, fps, expected', [
    (0.0, 4.0, 15, 1),          # one frame: the start
    (4.0, 4.0, 15, 16),         # exactly 15 steps of 4/15 s, plus the start
    (5.975, 4.0, 15, 24),       # 22.4 steps -> 23, plus the start
    (4.0, 4.0, 5, 6),
    (120.0, 4.0, 15, 451),
])
def test_frame_count(duration, speed, fps, expected):
    assert anim.frame_count(duration, speed, fps) == expected


def test_frame_times_start_step_and_end_at_the_last_sample():
    times = anim.frame_times(1.0, 5.5, speed=4.0, fps=5)      # step 0.8 s
    assert len(times) == anim.frame_count(4.5, 4.0, 5) == 7
    np.testing.assert_allclose(times, [1.0, 1.8, 2.6, 3.4, 4.2, 5.0, 5.5])


@pytest.mark.parametrize('speed, fps', [(0.0, 15), (4.0, 0), (-1.0, 15), (math.nan, 15),
                                        (4.0, math.inf)])
def test_bad_speed_or_fps_is_refused(speed, fps):
    with pytest.raises(ValueError, match='speed and fps'):
        anim.frame_count(1.0, speed, fps)


def test_interpolation_is_nan_before_the_first_sample_and_holds_after_the_last():
    out = anim.interpolate([1.0, 2.0], [10.0, 20.0], [0.5, 1.0, 1.25, 2.0, 3.0])
    assert math.isnan(out[0])
    np.testing.assert_allclose(out[1:], [10.0, 12.5, 20.0, 20.0])
    assert np.isnan(anim.interpolate([], [], [1.0])).all()


def test_heading_interpolation_takes_the_short_way_across_pi():
    t, x, y = [0.0, 1.0], [0.0, 1.0], [0.0, 0.0]
    theta = [math.pi - 0.1, -math.pi + 0.1]              # 0.2 rad apart, across +-pi
    _, _, mid = anim.interpolate_poses(t, x, y, theta, [0.5])
    assert abs(abs(mid[0]) - math.pi) < 1e-9


def test_car_body_corners_for_a_known_pose():
    """The odom pose is the rear-axle centre: the 3.0 x 1.8 m box is centred 0.95 m
    (half the wheelbase) ahead of it."""
    car = anim.car_outline(0.0, 0.0, 0.0, 0.0, P)
    np.testing.assert_allclose(car.body, [[-0.55, -0.9], [2.45, -0.9], [2.45, 0.9],
                                          [-0.55, 0.9]], atol=1e-12)
    car = anim.car_outline(1.0, 2.0, math.pi / 2, 0.0, P)   # facing +y
    np.testing.assert_allclose(car.body, [[1.9, 1.45], [1.9, 4.45], [0.1, 4.45],
                                          [0.1, 1.45]], atol=1e-12)
    np.testing.assert_allclose(car.heading, [[1.0, 2.0], [1.0, 4.45]], atol=1e-12)


def test_wheels_sit_on_the_axles_at_half_the_track():
    car = anim.car_outline(0.0, 0.0, 0.0, 0.0, P)
    centres = {name: corners.mean(axis=0) for name, corners in car.wheels.items()}
    np.testing.assert_allclose(centres['rear_left'], [0.0, 0.8], atol=1e-12)
    np.testing.assert_allclose(centres['rear_right'], [0.0, -0.8], atol=1e-12)
    np.testing.assert_allclose(centres['front_left'], [1.9, 0.8], atol=1e-12)
    np.testing.assert_allclose(centres['front_right'], [1.9, -0.8], atol=1e-12)
    # a wheel seen from above: 2 r = 0.8 m long, 0.3 m wide, along the heading
    np.testing.assert_allclose(car.wheels['rear_left'], [[-0.4, 0.65], [0.4, 0.65],
                                                         [0.4, 0.95], [-0.4, 0.95]],
                               atol=1e-12)


def _direction(corners):
    """Angle [rad] of a rectangle's long side (corner 0 -> corner 1)."""
    d = corners[1] - corners[0]
    return math.atan2(d[1], d[0])


@pytest.mark.parametrize('theta', [0.0, 0.7, -2.5])
@pytest.mark.parametrize('steering', [0.3, -0.45])
def test_steering_turns_only_the_front_wheels_by_their_ackermann_angles(theta, steering):
    straight = anim.car_outline(3.0, -1.0, theta, 0.0, P)
    turned = anim.car_outline(3.0, -1.0, theta, steering, P)
    left, right = ackermann_wheel_angles(steering, P.wheelbase_m, P.track_m)
    assert math.isclose(anim.wrap_angle(_direction(turned.wheels['front_left']) - theta),
                        left, abs_tol=1e-12)
    assert math.isclose(anim.wrap_angle(_direction(turned.wheels['front_right']) - theta),
                        right, abs_tol=1e-12)
    assert abs(left) > abs(right) if steering > 0 else abs(right) > abs(left)  # inner more
    for name in ('rear_left', 'rear_right'):
        np.testing.assert_allclose(turned.wheels[name], straight.wheels[name], atol=1e-12)
    for name in ('front_left', 'front_right'):   # turned about their own centres
        np.testing.assert_allclose(turned.wheels[name].mean(axis=0),
                                   straight.wheels[name].mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(turned.body, straight.body, atol=1e-12)


def test_the_outline_follows_the_robot_model():
    big = RobotParams(chassis_length_m=4.0, chassis_width_m=2.0, wheelbase_m=2.5)
    car = anim.car_outline(0.0, 0.0, 0.0, 0.0, big)
    np.testing.assert_allclose(car.body[2], [1.25 + 2.0, 1.0], atol=1e-12)


def test_a_nan_steering_angle_draws_straight_wheels():
    car = anim.car_outline(0.0, 0.0, 0.0, math.nan, P)
    assert np.isfinite(car.wheels['front_left']).all()
    assert math.isclose(_direction(car.wheels['front_left']), 0.0, abs_tol=1e-12)


@pytest.mark.parametrize('rho, phi', [(5.0, 0.0), (5.0, -math.pi / 2), (7.0, math.radians(30))])
def test_formation_geometry_inverts_eq_1(rho, phi):
    x_l, y_l, theta_l = 3.0, -2.0, 0.8
    x_v = x_l - rho * math.cos(theta_l + phi)
    y_v = y_l - rho * math.sin(theta_l + phi)
    got_rho, got_phi = anim.formation_geometry((x_l, y_l, theta_l), (x_v, y_v))
    assert math.isclose(got_rho, rho) and math.isclose(got_phi, phi, abs_tol=1e-12)


def test_formation_label_counts_the_switches():
    switches = [10.0, 20.0]
    followers = {'r3': None, 'r2': ('r1', 5.0, -math.pi / 2)}
    assert anim.formation_label(0.0, switches, followers) == (
        'formation 1\nr2 -> r1: rho 5.0 m, phi -90 deg\nr3 -> ?')
    assert anim.formation_label(10.0, switches, {}) == 'formation 2'
    assert anim.formation_label(25.0, switches, {}) == 'formation 3'
    assert anim.formation_label(1.0, [], {'r2': ('r1', 5.0, -1e-4)}) == (
        'formation 1\nr2 -> r1: rho 5.0 m, phi +0 deg')
    assert anim.formation_label(1.0, [], {'r2': ('r1', math.nan, math.nan)}) == (
        'formation 1\nr2 -> r1')


def test_latest_event_value():
    times, values = [1.0, 5.0], ['r1', 'r3']
    assert anim.latest(times, values, 0.0) == 'r1'     # latched: known from the start
    assert anim.latest(times, values, 5.0) == 'r3'
    assert anim.latest([], [], 5.0, default='none') == 'none'


def test_view_limits_hold_the_points_at_the_axes_aspect():
    (x0, x1), (y0, y1) = anim.view_limits([np.array([[0.0, 0.0], [10.0, 2.0]]),
                                           np.array([[np.nan, np.nan]])], 1.0, 2.0)
    assert (x0, x1) == (-1.0, 11.0)
    assert math.isclose((x1 - x0) / (y1 - y0), 2.0) and y0 < -1.0 and y1 > 3.0
    with pytest.raises(ValueError):
        anim.view_limits([np.array([[np.nan, 1.0]])], 1.0, 1.0)


def test_size_and_progress_text():
    assert anim.parse_size('800x600') == (800, 600)
    for bad in ('800', 'axb', '10x10', '800x600x2'):
        with pytest.raises(ValueError):
            anim.parse_size(bad)
    assert anim.progress_line(12, 90, 3.21) == 'frame 12/90 (13%), 3.2 s elapsed'
