import math

import numpy as np
import pytest

from support.closed_loop import circle_leader, rk4_step, straight_leader
from formation_base.planar import PlanarState, wrap_angle
from formation_kinematics.virtual_robot import (ExactVirtualRobot, PaperVirtualRobot,
                                                exact_virtual_robot, make_virtual_robot,
                                                paper_virtual_robot)

LEADER = PlanarState(10.0, 0.0, 0.0, 2.0, 0.1)


@pytest.mark.parametrize('phi, where', [(0.0, (5.0, 0.0)), (-math.pi / 2, (10.0, 5.0)),
                                        (math.pi / 2, (10.0, -5.0))])
def test_paper_virtual_robot_is_eq1(phi, where):
    s = paper_virtual_robot(LEADER, 5.0, phi)
    assert (s.x, s.y) == pytest.approx(where, abs=1e-12)
    assert (s.theta, s.v, s.omega) == (LEADER.theta, LEADER.v, LEADER.omega)


def test_paper_virtual_robot_rotated_leader():
    leader = PlanarState(1.0, 2.0, math.pi / 2, 1.0, 0.0)  # facing +y
    s = paper_virtual_robot(leader, 3.0, 0.0)
    assert (s.x, s.y) == pytest.approx((1.0, -1.0), abs=1e-12)


def test_paper_switch_is_a_step():
    vr = PaperVirtualRobot(5.0, 0.0)
    before = vr.update(LEADER, 0.0)
    vr.set_formation(5.0, -math.pi / 2)
    assert (vr.rho, vr.phi) == (5.0, pytest.approx(-math.pi / 2))
    after = vr.update(LEADER, 0.025)
    assert math.hypot(after.x - before.x, after.y - before.y) == pytest.approx(5 * math.sqrt(2))


def test_phi_is_stored_wrapped():
    assert PaperVirtualRobot(5.0, 1.5 * math.pi).phi == pytest.approx(-0.5 * math.pi)
    assert ExactVirtualRobot(5.0, -1.5 * math.pi).phi == pytest.approx(0.5 * math.pi)


def test_exact_equals_paper_on_a_straight_line():
    leader = PlanarState(3.0, 4.0, 0.7, 1.5, 0.0)
    for phi in (0.0, 0.5, -math.pi / 2, math.pi):
        e = exact_virtual_robot(leader, 5.0, phi)
        p = paper_virtual_robot(leader, 5.0, phi)
        np.testing.assert_allclose(e.pose, p.pose, atol=1e-12)
        assert (e.v, e.omega) == pytest.approx((p.v, p.omega), abs=1e-12)


def test_exact_on_circle_inner_and_outer_side():
    # circle R = 20 m left turn, v = 2: the point 5 m to the left runs on R = 15 m
    inner = exact_virtual_robot(LEADER, 5.0, -math.pi / 2)
    assert (inner.v, inner.omega, inner.theta) == pytest.approx((1.5, 0.1, 0.0))
    outer = exact_virtual_robot(LEADER, 5.0, math.pi / 2)
    assert (outer.v, outer.omega) == pytest.approx((2.5, 0.1))
    behind = exact_virtual_robot(LEADER, 5.0, 0.0)
    assert behind.v == pytest.approx(math.hypot(2.0, 0.5))
    assert behind.theta == pytest.approx(-math.atan2(0.5, 2.0))  # lags the leader
    assert behind.omega == pytest.approx(0.1)


def test_exact_reverses_when_point_moves_backwards():
    # leader turning tightly: the point on the inside moves backwards
    leader = PlanarState(0.0, 0.0, 0.3, 0.2, 0.1)
    s = exact_virtual_robot(leader, 5.0, -math.pi / 2)
    assert s.v == pytest.approx(0.2 - 0.5)
    assert s.theta == pytest.approx(0.3)


def test_exact_heading_continuity_with_previous_heading():
    # the point moves at 45 deg to the right of the leader: forward or reversing heading
    leader = PlanarState(0.0, 0.0, 0.0, 0.5, 0.1)
    free = exact_virtual_robot(leader, 5.0, 0.0)
    assert free.v > 0 and free.theta == pytest.approx(-math.atan2(0.5, 0.5))
    # a previous heading pointing backwards keeps the reversing branch
    kept = exact_virtual_robot(leader, 5.0, 0.0, previous_heading=free.theta + math.pi - 0.1)
    assert kept.v == pytest.approx(-free.v)
    assert kept.theta == pytest.approx(free.theta + math.pi)
    assert kept.omega == pytest.approx(free.omega)
    with pytest.raises(ValueError, match='previous_heading must be a finite number'):
        exact_virtual_robot(leader, 5.0, 0.0, previous_heading=math.nan)


def _leader_history(duration, h):
    """Leader with time-varying v and omega, integrated finely; analytic rates known."""
    def v(t): return 1.5 + 0.5 * math.sin(0.3 * t)
    def w(t): return 0.2 * math.sin(0.5 * t)
    pose = np.zeros(3)
    states, rates = [], []
    for k in range(int(round(duration / h)) + 1):
        t = k * h
        states.append(PlanarState(*pose, v(t), w(t)))
        rates.append((0.15 * math.cos(0.3 * t), 0.1 * math.cos(0.5 * t)))
        pose = rk4_step(lambda tt, y: np.array([v(tt) * math.cos(y[2]),
                                                v(tt) * math.sin(y[2]), w(tt)]), t, pose, h)
    return states, rates


def test_exact_twist_is_the_derivative_of_the_offset_point():
    """v_v, theta_v, omega_v agree with finite differences of the eq. 1 point, with the
    leader accelerating and rho, phi changing."""
    h = 1e-3
    states, rates = _leader_history(12.0, h)
    out = []
    for k, (leader, (dv, dw)) in enumerate(zip(states, rates)):
        t = k * h
        rho = 5 + math.sin(0.4 * t)
        drho, ddrho = 0.4 * math.cos(0.4 * t), -0.16 * math.sin(0.4 * t)
        phi, dphi, ddphi = 0.3 * t - 1.0, 0.3, 0.0
        out.append(exact_virtual_robot(leader, rho, phi, drho, dphi, ddrho, ddphi, dv, dw,
                                       previous_heading=out[-1].theta if out else None))
    xy = np.array([[s.x, s.y] for s in out])
    theta = np.array([s.theta for s in out])
    assert np.max(np.abs(np.diff(theta))) < 0.01  # continuous, no flip by pi
    velocity = (xy[2:] - xy[:-2]) / (2 * h)
    mid = out[1:-1]
    v_v = np.array([s.v for s in mid])
    np.testing.assert_allclose(np.hypot(*velocity.T), np.abs(v_v), atol=1e-5)
    theta_mid = theta[1:-1]
    np.testing.assert_allclose(velocity[:, 0], v_v * np.cos(theta_mid), atol=1e-5)
    np.testing.assert_allclose(velocity[:, 1], v_v * np.sin(theta_mid), atol=1e-5)
    omega_numeric = (theta[2:] - theta[:-2]) / (2 * h)
    np.testing.assert_allclose(omega_numeric, [s.omega for s in mid], atol=1e-4)
    assert np.ptp(v_v) > 0.5 and np.ptp([s.omega for s in mid]) > 0.3  # a real test


def test_leader_rates_estimated_from_updates():
    h = 0.025
    states, rates = _leader_history(10.0, h)
    given = ExactVirtualRobot(5.0, 0.5)
    estimated = ExactVirtualRobot(5.0, 0.5, rate_window_s=0.2)
    worst = 0.0
    for k, (leader, (dv, dw)) in enumerate(zip(states, rates)):
        a = given.update(leader, k * h, leader_accel=dv, leader_yaw_accel=dw)
        b = estimated.update(leader, k * h)
        if k * h > 1.0:
            worst = max(worst, abs(a.omega - b.omega))
            est_dv, est_dw = estimated.leader_rate_estimates
            assert est_dv == pytest.approx(dv, abs=0.01)
            assert est_dw == pytest.approx(dw, abs=0.01)
    assert worst < 0.02
    # without the rates omega_v would be off by far more
    blind = max(abs(exact_virtual_robot(leader, 5.0, 0.5, leader_accel=dv,
                                        leader_yaw_accel=dw).omega
                    - exact_virtual_robot(leader, 5.0, 0.5).omega)
                for leader, (dv, dw) in zip(states, rates))
    assert blind > 0.1


def test_leader_rate_estimates_are_clipped_and_can_be_off():
    clipped = ExactVirtualRobot(5.0, 0.0, max_leader_accel=5.0, max_leader_yaw_accel=2.0)
    off = ExactVirtualRobot(5.0, 0.0, estimate_leader_rates=False)
    for k in range(10):  # a jump in the leader's odometry (e.g. a glitch) at k = 5
        leader = PlanarState(0.0, 0.0, 0.0, 1.0 if k < 5 else 3.0, 0.0 if k < 5 else 0.5)
        clipped.update(leader, k * 0.025)
        off.update(leader, k * 0.025)
        assert off.leader_rate_estimates == (0.0, 0.0)
    dv, dw = clipped.leader_rate_estimates
    assert (dv, dw) == (5.0, 2.0)
    with pytest.raises(TypeError, match='estimate_leader_rates must be a bool, got str'):
        ExactVirtualRobot(5.0, 0.0, estimate_leader_rates='yes')


def test_exact_switch_is_smooth_and_rate_limited():
    h = 0.025
    leader = circle_leader(20.0, 2.0)
    vr = ExactVirtualRobot(5.0, 0.0, max_rho_rate=1.0, max_phi_rate=0.2)
    rows = []
    for k in range(int(30 / h)):
        t = k * h
        if k == 200:
            vr.set_formation(7.0, -math.pi / 2)
            assert vr.in_transition and vr.rho == 5.0
            assert (vr.target_rho, vr.target_phi) == (7.0, pytest.approx(-math.pi / 2))
        s = vr.update(leader(t), t)
        rows.append((t, vr.rho, vr.phi, s.x, s.y, s.v, s.omega, vr.in_transition))
    t, rho, phi, x, y, v, omega, moving = np.array(rows).T
    assert np.max(np.abs(np.diff(rho))) <= 1.0 * h * (1 + 1e-6)
    assert np.max(np.abs(np.diff(phi))) <= 0.2 * h * (1 + 1e-6)
    # duration of a rest-to-rest quintic: 15/8 * |delta| / max_rate, the slower one (phi)
    duration = 15 / 8 * (math.pi / 2) / 0.2
    assert np.sum(moving > 0) * h == pytest.approx(duration, abs=2 * h)
    assert (rho[-1], phi[-1]) == (7.0, pytest.approx(-math.pi / 2))
    # the virtual robot moves continuously: no step beyond its own speed
    step = np.hypot(np.diff(x), np.diff(y))
    assert np.max(step) < 3.0 * h
    assert np.max(np.abs(np.diff(v))) < 0.05 and np.max(np.abs(np.diff(omega))) < 0.05


def test_exact_switch_phi_takes_the_short_way():
    vr = ExactVirtualRobot(5.0, math.radians(170), max_phi_rate=0.2)
    leader = straight_leader(1.0)
    vr.update(leader(0.0), 0.0)
    vr.set_formation(5.0, math.radians(-170))
    phis = []
    for k in range(1, 400):
        vr.update(leader(k * 0.025), k * 0.025)
        phis.append(vr.phi)
    # passes through +-180 deg, never near 0
    assert min(abs(p) for p in phis) > math.radians(169)
    assert vr.phi == pytest.approx(math.radians(-170))


def test_exact_retarget_mid_switch_stays_continuous():
    h = 0.025
    leader = straight_leader(2.0)
    vr = ExactVirtualRobot(5.0, 0.0, max_rho_rate=1.0)
    rho = []
    for k in range(800):
        if k == 1:
            vr.set_formation(10.0, 0.0)
        if k == 100:  # mid-way, turn back
            vr.set_formation(4.0, 0.0)
        vr.update(leader(k * h), k * h)
        rho.append(vr.rho)
    rho = np.array(rho)
    rate = np.diff(rho) / h
    assert rho.max() < 10.0 and rho[-1] == 4.0
    assert np.max(np.abs(np.diff(rate))) < 0.05  # no rate jump at the re-target
    assert np.max(np.abs(rate)) <= 1.0 * (1 + 1e-6)


def test_first_formation_before_any_update_applies_at_once():
    vr = ExactVirtualRobot(5.0, 0.0)
    vr.set_formation(8.0, 0.5)
    vr.update(LEADER, 0.0)
    assert (vr.rho, vr.phi, vr.in_transition) == (8.0, 0.5, False)


def test_reset_completes_switch_and_forgets_time():
    vr = ExactVirtualRobot(5.0, 0.0)
    vr.update(LEADER, 10.0)
    vr.set_formation(6.0, 0.2)
    vr.update(LEADER, 10.1)
    assert vr.in_transition
    vr.reset()
    assert (vr.rho, vr.phi, vr.in_transition) == (6.0, pytest.approx(0.2), False)
    vr.update(LEADER, 0.0)  # time may restart after reset


@pytest.mark.parametrize('cls', [PaperVirtualRobot, ExactVirtualRobot])
def test_time_must_not_decrease_and_state_is_kept(cls):
    vr = cls(5.0, 0.0)
    first = vr.update(LEADER, 1.0)
    with pytest.raises(ValueError, match=r't must not decrease: got t=0.5 after t=1.0'):
        vr.update(LEADER, 0.5)
    with pytest.raises(ValueError, match='t must be a finite number, got nan'):
        vr.update(LEADER, math.nan)
    with pytest.raises(TypeError, match='leader must be a PlanarState, got tuple'):
        vr.update((0.0, 0.0, 0.0), 2.0)
    assert vr.update(LEADER, 1.0) == first


@pytest.mark.parametrize('variant', ['paper', 'exact'])
@pytest.mark.parametrize('rho, phi, message', [
    (0.0, 0.0, 'rho must be a finite number > 0, got 0.0'),
    (-5.0, 0.0, 'rho must be a finite number > 0, got -5.0'),
    (math.inf, 0.0, 'rho must be a finite number > 0, got inf'),
    (5.0, math.nan, 'phi must be a finite number, got nan'),
])
def test_formation_validation(variant, rho, phi, message):
    with pytest.raises(ValueError, match=message):
        make_virtual_robot(variant, rho, phi)
    vr = make_virtual_robot(variant, 5.0, 0.25)
    with pytest.raises(ValueError, match=message):
        vr.set_formation(rho, phi)
    vr.update(LEADER, 0.0)
    assert (vr.rho, vr.phi) == (5.0, 0.25)


@pytest.mark.parametrize('kwargs, message', [
    (dict(max_rho_rate=0.0), 'max_rho_rate must be a finite number > 0, got 0.0'),
    (dict(max_phi_rate=-0.2), 'max_phi_rate must be a finite number > 0, got -0.2'),
    (dict(max_phi_rate=math.nan), 'max_phi_rate must be a finite number > 0, got nan'),
    (dict(rate_window_s=0.0), 'rate_window_s must be a finite number > 0, got 0.0'),
    (dict(max_leader_accel=-1.0), 'max_leader_accel must be a finite number > 0, got -1.0'),
    (dict(max_leader_yaw_accel=math.inf), 'max_leader_yaw_accel must be a finite number > 0'),
    (dict(min_point_speed=0.0), 'min_point_speed must be a finite number > 0, got 0.0'),
    (dict(rest_speed=-0.01), 'rest_speed must be a finite number > 0, got -0.01'),
    (dict(rest_noise_factor=math.nan), 'rest_noise_factor must be a finite number > 0'),
])
def test_exact_option_validation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ExactVirtualRobot(5.0, 0.0, **kwargs)


def test_make_virtual_robot():
    assert isinstance(make_virtual_robot('paper', 5.0, 0.0), PaperVirtualRobot)
    exact = make_virtual_robot('exact', 5.0, 0.0, max_rho_rate=2.0)
    assert isinstance(exact, ExactVirtualRobot)
    with pytest.raises(ValueError, match="variant must be one of 'paper', 'exact', got 'magic'"):
        make_virtual_robot('magic', 5.0, 0.0)
    with pytest.raises(TypeError):
        make_virtual_robot('paper', 5.0, 0.0, max_rho_rate=2.0)  # paper has no rate limits


def test_wrap_consistency_of_exact_heading():
    s = exact_virtual_robot(PlanarState(0, 0, 3.1, 2.0, 0.1), 5.0, 0.0)
    assert wrap_angle(s.theta - 3.1) == pytest.approx(-math.atan2(0.5, 2.0))


@pytest.mark.parametrize('name', ['rho_rate', 'phi_rate', 'rho_accel', 'phi_accel',
                                  'leader_accel', 'leader_yaw_accel'])
def test_exact_function_validation(name):
    with pytest.raises(ValueError, match=f'{name} must be a finite number, got nan'):
        exact_virtual_robot(LEADER, 5.0, 0.0, **{name: math.nan})
    with pytest.raises(ValueError, match='min_point_speed must be a finite number > 0'):
        exact_virtual_robot(LEADER, 5.0, 0.0, min_point_speed=-1.0)
    with pytest.raises(TypeError, match='leader must be a PlanarState'):
        paper_virtual_robot(None, 5.0, 0.0)


@pytest.mark.parametrize('name', ['leader_accel', 'leader_yaw_accel'])
def test_exact_update_rate_validation_keeps_state(name):
    vr = ExactVirtualRobot(5.0, 0.0)
    vr.update(LEADER, 0.0)
    with pytest.raises(ValueError, match=f'{name} must be a finite number, got inf'):
        vr.update(LEADER, 1.0, **{name: math.inf})
    vr.update(LEADER, 0.5)  # time did not advance to 1.0


def _noisy_leader_start(seed, rest_s=3.0, h=0.01, sigma_v=0.01, sigma_w=0.005):
    """A leader at rest for rest_s [s], then accelerating at 1 m/s^2 to 2 m/s on a
    straight line, its measured v and omega noisy as a study's odometry [m/s, rad/s]."""
    rng = np.random.default_rng(seed)
    x = 0.0
    for k in range(int(round((rest_s + 4.0) / h))):
        t = k * h
        v = min(2.0, max(0.0, t - rest_s))
        x += v * h
        yield t, PlanarState(x, 0.0, 0.4, v + rng.normal(0, sigma_v), rng.normal(0, sigma_w))


@pytest.mark.parametrize('seed', range(8))
@pytest.mark.parametrize('rho, phi', [(5.0, 0.0), (5.0, -math.pi / 2), (8.0, math.pi)])
def test_exact_noisy_start_at_rest_drives_forward_with_the_leader(seed, rho, phi):
    """Measurement noise on a leader at rest is not motion: once the leader drives off,
    the virtual robot drives forward with it, headed as the leader is (a straight line),
    instead of reversing along a heading the noise picked."""
    vr = ExactVirtualRobot(rho, phi)
    for t, leader in _noisy_leader_start(seed):
        out = vr.update(leader, t)
        if t > 3.5:   # the leader is moving at >= 0.5 m/s
            assert out.v > 0.3, (t, out)
            assert abs(wrap_angle(out.theta - 0.4)) < 0.2, (t, out)


def test_exact_noise_threshold_leaves_a_quiet_run_alone():
    """Without noise the rest threshold stays the configured rest_speed: a leader
    creeping at 0.05 m/s is motion, with its own heading."""
    vr = ExactVirtualRobot(5.0, 0.0)
    for k in range(100):
        out = vr.update(PlanarState(0.05 * k * 0.01, 0.0, 0.0, 0.05, 0.0), k * 0.01)
    assert out.v == pytest.approx(0.05) and out.theta == pytest.approx(0.0)
