"""Chains: the string-stability metric, the path-following virtual robot, the
feasibility of a formation (pure functions)."""
import math

import numpy as np
import pytest

from formation_base.planar import PlanarState
from formation_kinematics.chain import (LeaderPath, PathFollowingVirtualRobot,
                                        path_following_virtual_robot, smoothed_path_point)
from formation_kinematics.feasibility import (REVERSING, SPEED, STEERING, CarLimits,
                                              offset_turn_radius, steady_turn_feasibility,
                                              virtual_robot_feasibility)
from formation_kinematics.metrics import chain_positions, string_stability
from formation_kinematics.virtual_robot import ExactVirtualRobot, exact_virtual_robot


# ---- the metric ------------------------------------------------------------------------
def _series(peak, n=101):
    t = np.linspace(0.0, 10.0, n)
    bump = peak * np.exp(-((t - 5.0) ** 2))
    return t, bump * 0.6, bump * 0.8, np.zeros(n)


def test_chain_positions_count_hops_to_the_head():
    assert chain_positions({'r2': 'r1', 'r3': 'r2', 'r4': 'r3', 'r5': 'r1'}) == \
        {'r2': 1, 'r3': 2, 'r4': 3, 'r5': 1}
    with pytest.raises(ValueError, match='cycle'):
        chain_positions({'r2': 'r3', 'r3': 'r2'})


def test_amplification_ratio_is_the_peak_of_a_follower_over_its_leaders():
    leaders = {'r2': 'r1', 'r3': 'r2', 'r4': 'r3'}
    result = string_stability({'r2': _series(0.1), 'r3': _series(0.2), 'r4': _series(0.1)},
                              leaders)
    assert [r.robot for r in result.robots] == ['r2', 'r3', 'r4']
    assert [r.position for r in result.robots] == [1, 2, 3]
    assert result.robots[0].peak_position_error_m == pytest.approx(0.1)
    ratios = {(a.leader, a.follower): a.peak_ratio for a in result.ratios}
    assert ratios == {('r2', 'r3'): pytest.approx(2.0), ('r3', 'r4'): pytest.approx(0.5)}
    assert result.max_peak_ratio == pytest.approx(2.0)    # the chain amplifies
    rms = {a.follower: a.rms_ratio for a in result.ratios}
    assert rms['r3'] == pytest.approx(2.0)


def test_a_follower_of_the_head_has_no_ratio_and_after_s_drops_the_start():
    t, x, y, th = _series(0.1)
    x = x.copy()
    x[0] = 5.0                          # a start-up error, left out with after_s
    result = string_stability({'r2': (t, x, y, th), 'r3': _series(0.05)},
                              {'r2': 'r1', 'r3': 'r2'}, after_s=1.0)
    assert result.robots[0].peak_position_error_m == pytest.approx(0.1, rel=1e-6)
    assert len(result.ratios) == 1 and result.ratios[0].peak_ratio == pytest.approx(0.5)
    no_chain = string_stability({'r2': _series(0.1)}, {'r2': 'r1'})
    assert no_chain.ratios == () and math.isnan(no_chain.max_peak_ratio)


# ---- the path-following virtual robot -----------------------------------------------------
def _drive_circle(robot, radius=15.0, speed=2.0, duration=40.0, dt=0.025, straight_s=10.0):
    """A leader that drives straight, then a left circle; returns the last output and
    the leader's path as samples."""
    x, y, th, t = 0.0, 0.0, 0.0, 0.0
    out, path = None, []
    while t <= duration + 1e-9:
        omega = speed / radius if t >= straight_s else 0.0
        leader = PlanarState(x, y, th, speed, omega)
        out = robot.update(leader, t)
        path.append((x, y))
        x += speed * math.cos(th) * dt
        y += speed * math.sin(th) * dt
        th += omega * dt
        t += dt
    return out, np.array(path)


def test_path_following_point_lies_on_the_leaders_path_at_the_arc_length_delay():
    robot = PathFollowingVirtualRobot(6.0, 0.0)
    out, path = _drive_circle(robot)
    gaps = np.hypot(path[:, 0] - out.x, path[:, 1] - out.y)
    assert gaps.min() < 0.01                       # on the path (not inside the turn)
    # 6 m of arc behind the leader's newest pose, at the path's heading and curvature
    assert out.v == pytest.approx(2.0, abs=1e-9)
    assert out.omega == pytest.approx(2.0 / 15.0, rel=1e-3)
    arc = 6.0 / 15.0
    assert out.theta % (2 * math.pi) == pytest.approx(
        (2.0 / 15.0 * 30.0 - arc) % (2 * math.pi), abs=2e-3)


def test_rigid_offset_point_cuts_outside_the_path_the_path_follower_does_not():
    rigid = ExactVirtualRobot(6.0, 0.0)
    out, path = _drive_circle(rigid)
    assert np.hypot(out.x - 20.0, out.y - 15.0) == pytest.approx(math.hypot(15.0, 6.0), abs=0.05)
    follower = PathFollowingVirtualRobot(6.0, 0.0)
    out, _ = _drive_circle(follower)
    assert np.hypot(out.x - 20.0, out.y - 15.0) == pytest.approx(15.0, abs=0.02)


def test_before_the_leader_has_moved_rho_the_point_is_behind_its_first_pose():
    robot = PathFollowingVirtualRobot(6.0, 0.0)
    out = robot.update(PlanarState(10.0, 5.0, math.pi / 2, 0.0, 0.0), 0.0)
    assert (out.x, out.y, out.theta) == pytest.approx((10.0, -1.0, math.pi / 2))
    out = robot.update(PlanarState(10.0, 7.0, math.pi / 2, 1.0, 0.0), 1.0)
    assert (out.x, out.y, out.v) == pytest.approx((10.0, 1.0, 1.0))


def test_lateral_offset_on_the_path_and_an_infeasible_inner_offset_reverses():
    # a robot 5 m to the left of a leader on a 15 m left circle: radius 10, slower
    robot = PathFollowingVirtualRobot(5.0, -math.pi / 2)
    out, _ = _drive_circle(robot)
    assert np.hypot(out.x - 20.0, out.y - 15.0) == pytest.approx(10.0, abs=0.02)
    assert out.v == pytest.approx(2.0 * 10.0 / 15.0, rel=1e-3)
    inner = PathFollowingVirtualRobot(20.0, -math.pi / 2)      # offset beyond the radius
    out, _ = _drive_circle(inner)
    assert out.v < 0.0


def test_leader_path_interpolates_and_keeps_the_heading_at_rest():
    path = LeaderPath()
    path.add(PlanarState(0.0, 0.0, 0.0, 0.0, 0.0))
    path.add(PlanarState(0.0, 0.0, 0.3, 0.0, 0.0))     # at rest: nothing new
    assert len(path) == 1
    path.add(PlanarState(1.0, 0.0, 0.2, 0.01, 0.0))    # slow: the heading is kept
    path.add(PlanarState(2.0, 0.0, 0.0, 1.0, 0.5))
    assert path.length == pytest.approx(2.0)
    x, y, th, k = path.at(1.5)
    assert (x, y, th, k) == pytest.approx((1.5, 0.0, 0.0, 0.25))
    assert path.at(-1.0)[:2] == pytest.approx((-1.0, 0.0))


def _circle_path(radius=15.0, length=60.0, step=0.05):
    path = LeaderPath()
    for k in range(int(length / step) + 1):
        a = k * step / radius
        path.add(PlanarState(radius * math.sin(a), radius * (1.0 - math.cos(a)), a, 2.0,
                             2.0 / radius))
    return path


def test_smoothed_path_point_without_a_window_is_the_path():
    path = _circle_path()
    assert smoothed_path_point(path, 20.0, 0.0) == path.at(20.0) + (1.0,)
    with pytest.raises(ValueError):
        smoothed_path_point(path, 20.0, -1.0)


def test_smoothed_circle_lies_inside_by_w2_over_24r_with_the_circles_curvature():
    path = _circle_path()
    x, y, th, kappa, g = smoothed_path_point(path, 30.0, 4.0)
    assert math.hypot(x, y - 15.0) == pytest.approx(15.0 - 16.0 / (24 * 15.0), abs=1e-3)
    assert th == pytest.approx(30.0 / 15.0, abs=1e-5)
    g_circle = math.sin(2.0 / 15.0) / (2.0 / 15.0)
    assert g == pytest.approx(g_circle, rel=1e-5)
    assert kappa == pytest.approx(1.0 / (15.0 * g_circle), rel=1e-5)   # the inner circle's
    # a straight is its own mean, also beyond the path's ends
    line = LeaderPath()
    for k in range(101):
        line.add(PlanarState(0.1 * k, 0.0, 0.0, 1.0, 0.0))
    for s in (-3.0, 5.0, 12.0):
        assert smoothed_path_point(line, s, 4.0) == pytest.approx((s, 0.0, 0.0, 0.0, 1.0))


def _column_yaw_accelerations(window_m, robots=4, dt=0.025, speed=2.0, ramp_m=3.0,
                              radius=15.0):
    """A head reference at 2 m/s entering a 15 m left turn through a 3 m clothoid, and a
    column of path followers 6 m apart, each fed the reference of the one ahead (as
    chain_reference does): the peak |d omega / dt| of each reference along the column."""
    column = [PathFollowingVirtualRobot(6.0, 0.0, smoothing_m=window_m)
              for _ in range(robots)]
    x = y = th = s = 0.0
    omegas = [[] for _ in range(robots + 1)]
    for k in range(int(60.0 / dt)):
        kappa = min(max(s - 30.0, 0.0) / ramp_m, 1.0) / radius
        state = PlanarState(x, y, th, speed, speed * kappa)
        t = k * dt
        omegas[0].append(state.omega)
        for i, robot in enumerate(column):
            state = robot.update(state, t)
            omegas[i + 1].append(state.omega)
        x += speed * math.cos(th) * dt
        y += speed * math.sin(th) * dt
        th += speed * kappa * dt
        s += speed * dt
    return [float(np.max(np.abs(np.diff(w)))) / dt for w in omegas]


def test_a_column_on_the_raw_path_repeats_the_yaw_acceleration_a_smoothed_one_lowers_it():
    raw = _column_yaw_accelerations(0.0)
    # path: every robot of the column gets the head's yaw acceleration again
    assert raw[1:] == pytest.approx([raw[0]] * 4, rel=0.02)
    smooth = _column_yaw_accelerations(4.0)
    assert smooth[0] == pytest.approx(raw[0])
    # smooth_path: strictly lower robot by robot (the 3 m ramp spread over 3 + 4 m, ...)
    assert all(b < 0.95 * a for a, b in zip(smooth, smooth[1:])), smooth
    assert smooth[1] == pytest.approx(raw[0] * 3.0 / 4.0, rel=0.05)


def test_smoothed_path_following_keeps_speed_and_heading_consistent():
    path = _circle_path()
    state, delta = path_following_virtual_robot(path, 2.0, 6.0, 0.0, window_m=4.0)
    g = math.sin(2.0 / 15.0) / (2.0 / 15.0)
    assert delta == 0.0
    assert state.v == pytest.approx(2.0 * g, rel=1e-5)
    assert state.omega / state.v == pytest.approx(1.0 / (15.0 * g), rel=1e-5)
    raw, _ = path_following_virtual_robot(path, 2.0, 6.0, 0.0)
    assert (raw.v, raw.omega) == pytest.approx((2.0, 2.0 / 15.0), rel=1e-3)


def test_exact_virtual_robot_at_rest_keeps_the_leaders_heading():
    # a leader standing still with a yaw-rate noise: the point's direction is noise
    out = exact_virtual_robot(PlanarState(0.0, 0.0, 0.0, 1e-5, 1e-6), 6.0, 0.0)
    assert out.theta == 0.0 and out.omega == 1e-6
    moving = exact_virtual_robot(PlanarState(0.0, 0.0, 0.0, 2.0, 0.1), 6.0, 0.0)
    assert moving.theta == pytest.approx(math.atan2(-0.6, 2.0))


# ---- feasibility ------------------------------------------------------------------------
LIMITS = CarLimits(wheelbase=1.9, max_steering_angle=0.6, max_speed=6.0)


def test_offset_turn_radius():
    assert offset_turn_radius(15.0, 6.0, 0.0) == pytest.approx(math.hypot(15.0, 6.0))
    assert offset_turn_radius(15.0, 5.0, -math.pi / 2) == pytest.approx(10.0)   # inner
    assert offset_turn_radius(15.0, 5.0, math.pi / 2) == pytest.approx(20.0)    # outer
    assert offset_turn_radius(math.inf, 5.0, 0.3) == math.inf


def test_a_column_and_moderate_flanks_are_feasible():
    assert steady_turn_feasibility(15.0, 2.0, 6.0, 0.0, LIMITS).feasible
    assert steady_turn_feasibility(20.0, 2.0, 5.0, -math.pi / 2, LIMITS).feasible
    assert steady_turn_feasibility(math.inf, 2.0, 50.0, 1.0, LIMITS).feasible


def test_an_inner_robot_in_a_turn_tighter_than_its_offset_would_need_reversing():
    result = steady_turn_feasibility(4.0, 2.0, 5.0, -math.pi / 2, LIMITS)   # left turn
    assert not result.feasible and REVERSING in result.codes
    assert 'inner robot' in result.reason and '4.00 m' in result.reason
    # the same offset on the outside of the turn is fine, on a right turn too
    assert steady_turn_feasibility(-4.0, 2.0, 5.0, -math.pi / 2, LIMITS).feasible


def test_steering_and_speed_limits():
    # inner robot 1 m inside a 3.5 m turn: radius 2.5 m < l / tan(0.6) = 2.78 m
    result = steady_turn_feasibility(3.5, 1.0, 1.0, -math.pi / 2, LIMITS)
    assert result.codes == (STEERING,)
    # outer robot 30 m outside a 10 m turn at 2 m/s: 8 m/s > 6 m/s
    result = steady_turn_feasibility(10.0, 2.0, 30.0, -math.pi / 2 + math.pi, LIMITS)
    assert result.codes == (SPEED,)
    assert LIMITS.min_turn_radius == pytest.approx(1.9 / math.tan(0.6))


def test_virtual_robot_feasibility_on_states():
    leader = PlanarState(0.0, 0.0, 0.0, 2.0, 0.5)          # 4 m radius, left
    ok = exact_virtual_robot(PlanarState(0.0, 0.0, 0.0, 2.0, 0.0), 5.0, -math.pi / 2)
    assert virtual_robot_feasibility(ok, leader, LIMITS).feasible
    inner = exact_virtual_robot(leader, 5.0, -math.pi / 2)
    assert inner.v < 0.0
    result = virtual_robot_feasibility(inner, leader, LIMITS, 5.0, -math.pi / 2)
    assert not result.feasible and result.codes[0] == REVERSING
    assert 'inner robot' in result.reason
    too_tight = PlanarState(0.0, 0.0, 0.0, 1.0, 1.0)       # 1 m radius
    assert virtual_robot_feasibility(too_tight, leader, LIMITS).codes == (STEERING,)
    too_fast = PlanarState(0.0, 0.0, 0.0, 7.0, 0.0)
    assert virtual_robot_feasibility(too_fast, leader, LIMITS).codes == (SPEED,)
    with pytest.raises(ValueError):
        CarLimits(max_steering_angle=2.0)
