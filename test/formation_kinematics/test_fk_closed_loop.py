"""Closed-loop behaviour of eq. 5 with a kinematic car-like follower (eq. 2)."""
import math

import numpy as np
import pytest

from support.closed_loop import circle_leader, simulate_formation, straight_leader
from formation_kinematics.controller import KinematicGains
from formation_base.planar import PlanarState
from formation_kinematics.steady_state import paper_virtual_robot_steady_error
from formation_kinematics.virtual_robot import (PaperVirtualRobot, make_virtual_robot,
                                                paper_virtual_robot)

GAINS = KinematicGains(1.0, 0.5, 1.0)
V, R, RHO = 2.0, 20.0, 5.0
CM, TENTH_DEG = 0.01, math.radians(0.1)


def _start_offset(leader, phi, dx, dy, dtheta):
    s = paper_virtual_robot(leader(0.0), RHO, phi)
    return PlanarState(s.x + dx, s.y + dy, s.theta + dtheta)


def _position_error(result):
    return np.hypot(result.error[:, 0], result.error[:, 1])


@pytest.mark.parametrize('path', ['line', 'circle'])
@pytest.mark.parametrize('phi', [0.0, -math.pi / 2])
def test_exact_virtual_robot_converges(path, phi):
    leader = straight_leader(V) if path == 'line' else circle_leader(R, V)
    result = simulate_formation(leader, make_virtual_robot('exact', RHO, phi),
                                _start_offset(leader, phi, -3.0, 3.0, 0.5), GAINS, 40.0,
                                wheelbase=1.9, max_steering_angle=0.6)
    late = result.t >= 30.0
    assert np.max(_position_error(result)[late]) < CM
    assert np.max(np.abs(result.error[late, 2])) < TENTH_DEG
    assert np.max(np.abs(result.command[:, 2])) == pytest.approx(0.6)  # steering saturated
    assert _position_error(result)[0] > 4.0


@pytest.mark.parametrize('phi', [0.0, -math.pi / 2, math.pi / 2])
def test_paper_virtual_robot_steady_error_matches_prediction(phi):
    leader = circle_leader(R, V)
    result = simulate_formation(leader, PaperVirtualRobot(RHO, phi),
                                _start_offset(leader, phi, 0.0, 0.0, 0.0), GAINS, 60.0)
    predicted = paper_virtual_robot_steady_error(R, V, RHO, phi, GAINS)
    final = np.mean(result.error[result.t >= 50.0], axis=0)
    assert np.ptp(result.error[result.t >= 50.0], axis=0) == pytest.approx(0.0, abs=1e-4)
    np.testing.assert_allclose(final, predicted, rtol=0.10)
    assert np.max(np.abs(predicted)) > 0.03  # a real, non-zero steady error


def test_prediction_agrees_with_notes():
    # NOTES.md: R = 20 m, rho = 5, phi = -90 deg, v = 2, gains (1, 0.5, 1):
    # about (-0.50 m, 0.03 m, -1.9 deg)
    x_e, y_e, theta_e = paper_virtual_robot_steady_error(R, V, RHO, -math.pi / 2, GAINS)
    assert x_e == pytest.approx(-0.50, abs=0.005)
    assert y_e == pytest.approx(0.03, abs=0.005)
    assert math.degrees(theta_e) == pytest.approx(-1.9, abs=0.05)


def test_prediction_heading_lag_behind_is_about_atan_rho_over_r():
    theta_e = paper_virtual_robot_steady_error(R, V, RHO, 0.0, GAINS)[2]
    assert theta_e == pytest.approx(math.atan(RHO / R), rel=0.05)
    # a right turn mirrors it
    mirrored = paper_virtual_robot_steady_error(-R, V, RHO, 0.0, GAINS)
    np.testing.assert_allclose(mirrored, [1, -1, -1] * paper_virtual_robot_steady_error(
        R, V, RHO, 0.0, GAINS), atol=1e-12)


def test_prediction_straight_line_is_zero():
    np.testing.assert_array_equal(
        paper_virtual_robot_steady_error(math.inf, V, RHO, 0.7, GAINS), [0.0, 0.0, 0.0])


@pytest.mark.parametrize('kwargs, error, message', [
    (dict(R=0.0), ValueError, r'R must be a non-zero number \(\+-inf for a straight line\)'),
    (dict(R=math.nan), ValueError, 'R must be a non-zero number'),
    (dict(R='20'), TypeError, 'R must be a real number, got str'),
    (dict(v=0.0), ValueError, 'v must be a finite number > 0, got 0.0'),
    (dict(rho=-1.0), ValueError, 'rho must be a finite number > 0, got -1.0'),
    (dict(phi=math.inf), ValueError, 'angle must be a finite number'),
    (dict(gains=(1, 0.5, 1)), TypeError, 'gains must be a KinematicGains'),
])
def test_prediction_validation(kwargs, error, message):
    args = dict(R=R, v=V, rho=RHO, phi=0.0, gains=GAINS)
    args.update(kwargs)
    with pytest.raises(error, match=message):
        paper_virtual_robot_steady_error(**args)


def test_prediction_without_steady_state_raises():
    # the offset point sits at the circle's centre: it does not move at all
    with pytest.raises(RuntimeError, match='no steady formation error found'):
        paper_virtual_robot_steady_error(5.0, V, 5.0, -math.pi / 2, GAINS)


def _switch_run(variant):
    leader = circle_leader(R, V)
    return simulate_formation(leader, make_virtual_robot(variant, RHO, 0.0),
                              _start_offset(leader, 0.0, -5.0, -5.0, 0.0), GAINS, 80.0,
                              switches=[(40.0, RHO, -math.pi / 2)])


def test_exact_switch_is_smooth_and_follower_reconverges():
    result = _switch_run('exact')
    t, pos = result.t, _position_error(result)
    assert np.max(pos[(t > 30) & (t < 40)]) < CM  # settled before the switch
    step = np.hypot(*np.diff(result.virtual[:, :2], axis=0).T)
    assert np.max(step[t[1:] > 40]) < 3.0 * 0.025  # virtual robot never jumps
    assert np.max(pos[t >= 40]) < 0.05  # the follower stays in formation during the glide
    late = t >= 70.0
    assert np.max(pos[late]) < CM and np.max(np.abs(result.error[late, 2])) < TENTH_DEG
    # it ended in the new formation: 5 m to the leader's left
    leader = circle_leader(R, V)(t[-1])
    left = np.array([-math.sin(leader.theta), math.cos(leader.theta)])
    assert np.dot(result.follower[-1, :2] - (leader.x, leader.y), left) == pytest.approx(
        RHO, abs=0.02)


def test_paper_switch_jumps():
    result = _switch_run('paper')
    t, pos = result.t, _position_error(result)
    step = np.hypot(*np.diff(result.virtual[:, :2], axis=0).T)
    jump = int(np.argmax(step))
    assert t[jump + 1] == pytest.approx(40.0)
    assert step[jump] == pytest.approx(RHO * math.sqrt(2), rel=0.02)
    assert np.max(pos[t >= 40]) > 5.0
    # and it settles to the paper's steady error for the new formation
    predicted = paper_virtual_robot_steady_error(R, V, RHO, -math.pi / 2, GAINS)
    np.testing.assert_allclose(np.mean(result.error[t >= 70], axis=0), predicted, rtol=0.10)


def test_simulation_validation():
    leader = straight_leader(V)
    with pytest.raises(ValueError, match='duration must be a finite number > 0, got 0.0'):
        simulate_formation(leader, PaperVirtualRobot(RHO, 0.0), PlanarState(0, 0, 0), GAINS, 0.0)
    with pytest.raises(ValueError, match='substeps must be an integer >= 1, got 0'):
        simulate_formation(leader, PaperVirtualRobot(RHO, 0.0), PlanarState(0, 0, 0), GAINS,
                           1.0, substeps=0)
    with pytest.raises(ValueError, match='control_period must be a finite number > 0'):
        simulate_formation(leader, PaperVirtualRobot(RHO, 0.0), PlanarState(0, 0, 0), GAINS,
                           1.0, control_period=-0.1)
    with pytest.raises(ValueError, match='radius must be a finite non-zero number'):
        circle_leader(0.0, V)
    with pytest.raises(ValueError, match='radius must be a finite number, got inf'):
        circle_leader(math.inf, V)
    with pytest.raises(ValueError, match='speed must be a finite number, got nan'):
        straight_leader(math.nan)
