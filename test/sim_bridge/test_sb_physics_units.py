"""Unit tests of the plant's pure parts: load schedules, robot geometry and URDF, steering
rack, drive modules, terrain generation and world validation (no physics stepping)."""
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_bridge.physics.drive_modules import DriveGains, SpeedController, SteeringServo, tuned_gains
from sim_bridge.physics.load_schedule import LoadSchedule, constant, piecewise, ramp
from sim_bridge.physics.robot_model import (FRONT_AXLE_JOINT, FRONT_STEER_JOINTS, FRONT_WHEEL_JOINTS,
                                    REAR_WHEEL_JOINTS, RobotParams, SteeringRack,
                                    ackermann_wheel_angles, box_inertia_diagonal,
                                    chassis_inertia_diagonal, robot_urdf,
                                    rolling_resistance_torques)
from sim_bridge.physics.terrain import (CanyonConfig, FrictionPatch, RoughTerrainConfig, WorldConfig,
                                friction_at, grid_height, rough_height_grid)


# ------------------------------------------------------------------ load schedules
def test_constant_schedule_holds_its_mass():
    schedule = constant(1234.5)
    assert [schedule.mass_at(t) for t in (0.0, 10.0, 1e6)] == [1234.5] * 3
    assert schedule.mass_range() == (1234.5, 1234.5)


def test_ramp_of_simulation_1_removes_5_kg_per_second_down_to_its_floor():
    schedule = ramp(2000.0, -5.0, floor_kg=1500.0)
    assert schedule.mass_at(0.0) == 2000.0
    assert schedule.mass_at(60.0) == pytest.approx(1700.0)
    assert schedule.mass_at(120.0) == pytest.approx(1500.0)
    assert schedule.mass_at(1000.0) == 1500.0
    assert schedule.mass_range() == (1500.0, 2000.0)
    assert ramp(2000.0, -5.0).mass_at(1000.0) == 0.0   # default floor: never negative


def test_ramp_start_time_and_ceiling():
    schedule = ramp(100.0, 50.0, start_s=2.0, ceiling_kg=300.0)
    assert schedule.mass_at(1.0) == 100.0
    assert schedule.mass_at(3.0) == pytest.approx(150.0)
    assert schedule.mass_at(100.0) == 300.0
    assert schedule.mass_range() == (100.0, 300.0)


def test_piecewise_linear_and_step_interpolation_hold_at_the_ends():
    linear = piecewise([0.0, 10.0, 20.0], [2000.0, 1000.0, 1500.0])
    assert linear.mass_at(-5.0) == 2000.0
    assert linear.mass_at(5.0) == pytest.approx(1500.0)
    assert linear.mass_at(15.0) == pytest.approx(1250.0)
    assert linear.mass_at(25.0) == 1500.0
    step = piecewise([0.0, 10.0, 20.0], [2000.0, 1000.0, 1500.0], interpolation='step')
    assert step.mass_at(9.999) == 2000.0
    assert step.mass_at(10.0) == 1000.0
    assert step.mass_at(19.0) == 1000.0
    assert step.mass_range() == (1000.0, 2000.0)


def test_schedule_from_params_mapping():
    schedule = LoadSchedule.from_dict({'schedule': 'ramp', 'initial': 2000.0, 'rate': -5.0,
                                       'floor': 100.0})
    assert schedule == ramp(2000.0, -5.0, floor_kg=100.0)
    assert LoadSchedule.from_dict({'schedule': 'piecewise', 'times': [0, 1], 'masses': [1, 2]}) \
        .mass_at(0.5) == pytest.approx(1.5)
    with pytest.raises(ValueError, match='unknown key.*masss'):
        LoadSchedule.from_dict({'schedule': 'piecewise', 'masss': [1.0]})
    with pytest.raises(ValueError, match='load.schedule'):
        LoadSchedule.from_dict({'schedule': 'sine'})


@pytest.mark.parametrize('build, field_name', [
    (lambda: constant(-1.0), 'load.initial_kg'),
    (lambda: constant(float('nan')), 'load.initial_kg'),
    (lambda: constant('2000'), 'load.initial_kg'),
    (lambda: ramp(2000.0, float('inf')), 'load.rate_kg_per_s'),
    (lambda: ramp(2000.0, -5.0, floor_kg=-1.0), 'load.floor_kg'),
    (lambda: ramp(2000.0, 5.0, floor_kg=10.0, ceiling_kg=5.0), 'load.ceiling_kg'),
    (lambda: piecewise([0.0, 0.0], [1.0, 2.0]), 'load.times_s'),
    (lambda: piecewise([0.0, 1.0], [1.0]), 'load.times_s'),
    (lambda: piecewise([], []), 'load.times_s'),
    (lambda: piecewise([0.0, 1.0], [1.0, -2.0]), r'load.masses_kg\[1\]'),
    (lambda: piecewise([0.0, 1.0], [1.0, 2.0], interpolation='cubic'), 'load.interpolation'),
    (lambda: LoadSchedule(kind='sine'), 'load.kind'),
])
def test_schedule_validation_names_the_field(build, field_name):
    with pytest.raises(ValueError, match=field_name):
        build()


def test_schedule_rejects_non_finite_time():
    with pytest.raises(ValueError, match='time'):
        constant(1.0).mass_at(float('nan'))


@settings(max_examples=60, deadline=None)
@given(initial=st.floats(0.0, 5000.0), rate=st.floats(-100.0, 100.0), floor=st.floats(0.0, 1000.0),
       t=st.floats(0.0, 1000.0))
def test_ramp_never_goes_below_its_floor(initial, rate, floor, t):
    assert ramp(initial, rate, floor_kg=floor).mass_at(t) >= floor


# ------------------------------------------------------------------ robot geometry
def test_ackermann_split_puts_both_wheel_axes_through_one_turn_centre():
    l, w = 1.9, 1.6
    for phi in (0.05, 0.2, 0.4, 0.6, -0.1, -0.35, -0.6):
        left, right = ackermann_wheel_angles(phi, l, w)
        radius = l / math.tan(phi)        # signed turn radius of the rear-axle centre
        assert l / math.tan(left) == pytest.approx(radius - w / 2, rel=1e-12)
        assert l / math.tan(right) == pytest.approx(radius + w / 2, rel=1e-12)
        # Classic Ackermann condition: cot(outer) - cot(inner) = w / l.
        inner, outer = (left, right) if phi > 0 else (right, left)
        assert abs(1 / math.tan(outer) - 1 / math.tan(inner)) == pytest.approx(w / l, rel=1e-12)
        assert abs(inner) > abs(phi) > abs(outer)
        assert ackermann_wheel_angles(-phi, l, w) == pytest.approx((-right, -left), abs=1e-15)
    assert ackermann_wheel_angles(0.0, l, w) == (0.0, 0.0)


def test_robot_params_defaults_and_masses():
    prm = RobotParams()
    assert (prm.wheelbase_m, prm.track_m, prm.wheel_radius_m) == (1.9, 1.6, 0.4)
    assert prm.unloaded_mass_kg() == 800.0 + 4 * 30.0 + 2 * 5.0 + 20.0
    assert prm.total_mass_kg(2000.0) == prm.unloaded_mass_kg() + 2000.0
    spin = 0.5 * 30.0 * 0.4 ** 2
    assert prm.wheel_spin_inertia_kg_m2() == pytest.approx(spin)
    assert prm.effective_translational_mass_kg(2000.0) == pytest.approx(
        prm.total_mass_kg(2000.0) + 4 * spin / 0.4 ** 2)


@pytest.mark.parametrize('changes, field_name', [
    ({'wheelbase_m': -1.0}, 'params.wheelbase_m'),
    ({'chassis_mass_kg': float('nan')}, 'params.chassis_mass_kg'),
    ({'max_drive_torque_nm': float('inf')}, 'params.max_drive_torque_nm'),
    ({'rolling_resistance_coeff': -0.01}, 'params.rolling_resistance_coeff'),
    ({'max_steering_angle_rad': 1.3}, 'params.max_steering_angle_rad'),
    ({'track_m': 6.0}, 'params.max_steering_angle_rad'),
    ({'wheel_mass_kg': 'heavy'}, 'params.wheel_mass_kg'),
])
def test_robot_params_validation_names_the_field(changes, field_name):
    with pytest.raises(ValueError, match=field_name):
        RobotParams(**changes)


def test_rolling_resistance_opposes_each_wheel_and_saturates_at_c_rr_n_r():
    prm = RobotParams()
    r, c_rr = prm.wheel_radius_m, prm.rolling_resistance_coeff
    normals = [7000.0, 7000.0, 3500.0, 0.0]            # [N]
    fast = 10.0 * prm.rolling_resistance_speed_m_s / r  # [rad/s]: tanh(10) ~ 1
    torques = rolling_resistance_torques(prm, normals, [fast, -fast, fast, fast])
    assert torques[0] == pytest.approx(-c_rr * 7000.0 * r, rel=1e-6)
    assert torques[1] == pytest.approx(+c_rr * 7000.0 * r, rel=1e-6)
    assert torques[2] == pytest.approx(0.5 * torques[0])   # proportional to the load
    assert torques[3] == 0.0                                # a wheel in the air
    assert rolling_resistance_torques(prm, normals, [0.0] * 4) == [0.0] * 4
    slow = rolling_resistance_torques(prm, normals, [0.1 * fast] * 4)[0]
    assert torques[0] < slow < 0.0                          # smoothed near standstill


def test_box_and_loaded_chassis_inertia():
    assert box_inertia_diagonal(12.0, 3.0, 2.0, 1.0) == pytest.approx((5.0, 10.0, 13.0))
    prm = RobotParams()
    ixx, iyy, izz = chassis_inertia_diagonal(prm, 2000.0)
    m = 2800.0 / 12.0
    assert (ixx, iyy, izz) == pytest.approx((m * (1.8 ** 2 + 0.8 ** 2), m * (3.0 ** 2 + 0.8 ** 2),
                                             m * (3.0 ** 2 + 1.8 ** 2)))


def test_urdf_is_valid_xml_with_all_joints_and_the_unloaded_mass():
    prm = RobotParams(wheelbase_m=2.5)
    root = ET.fromstring(robot_urdf(prm, 'r7'))
    assert root.get('name') == 'r7'
    joints = {j.get('name'): j for j in root.findall('joint')}
    assert set(joints) == set(REAR_WHEEL_JOINTS + FRONT_STEER_JOINTS + FRONT_WHEEL_JOINTS
                              + (FRONT_AXLE_JOINT,))
    masses = [float(link.find('inertial/mass').get('value')) for link in root.findall('link')]
    assert sum(masses) == pytest.approx(prm.unloaded_mass_kg())
    rear_x = float(joints[REAR_WHEEL_JOINTS[0]].find('origin').get('xyz').split()[0])
    front_x = float(joints[FRONT_AXLE_JOINT].find('origin').get('xyz').split()[0])
    assert front_x - rear_x == pytest.approx(2.5)
    for j in joints.values():
        dyn = j.find('dynamics')
        assert float(dyn.get('damping')) == 0.0 and float(dyn.get('friction')) == 0.0


# ------------------------------------------------------------------ steering rack
def test_rack_reaches_torque_over_damping_rate_and_matches_the_analytic_solution():
    rack = SteeringRack(4.0, 40.0, max_angle_rad=10.0)
    dt, tau = 1.0 / 240.0, 20.0
    for _ in range(240):
        rack.advance(tau, dt)
    a, w_ss = 40.0 / 4.0, tau / 40.0
    assert rack.rate_rad_s == pytest.approx(w_ss * (1 - math.exp(-a)), rel=1e-12)
    assert rack.angle_rad == pytest.approx(w_ss * (1.0 - (1 - math.exp(-a)) / a), rel=1e-12)


def test_rack_agrees_with_fine_euler_integration_and_without_damping():
    coarse = SteeringRack(4.0, 40.0, 10.0, rate_rad_s=0.3)
    x, v, h = 0.0, 0.3, 1e-5
    for _ in range(100000):            # 1 s
        v += h * (100.0 - 40.0 * v) / 4.0
        x += h * v
    for _ in range(40):
        coarse.advance(100.0, 0.025)
    assert coarse.angle_rad == pytest.approx(x, rel=1e-3)
    free = SteeringRack(2.0, 0.0, 10.0)
    free.advance(4.0, 1.0)
    assert (free.angle_rad, free.rate_rad_s) == pytest.approx((1.0, 2.0))


def test_rack_stops_at_its_limits_with_zero_rate():
    rack = SteeringRack(4.0, 40.0, 0.6)
    for _ in range(480):
        rack.advance(400.0, 1.0 / 240.0)
    assert (rack.angle_rad, rack.rate_rad_s) == (0.6, 0.0)
    for _ in range(960):
        rack.advance(-400.0, 1.0 / 240.0)
    assert (rack.angle_rad, rack.rate_rad_s) == (-0.6, 0.0)


@settings(max_examples=40, deadline=None)
@given(torques=st.lists(st.floats(-400.0, 400.0), min_size=1, max_size=200))
def test_rack_never_leaves_its_limits(torques):
    rack = SteeringRack(4.0, 40.0, 0.6)
    for tau in torques:
        rack.advance(tau, 1.0 / 240.0)
        assert -0.6 <= rack.angle_rad <= 0.6
        assert abs(rack.rate_rad_s) <= 400.0 / 40.0 + 1e-9    # never faster than tau_max / b


# ------------------------------------------------------------------ drive modules
def test_tuned_gains_place_a_critically_damped_double_pole():
    gains = tuned_gains(3000.0, 0.4, 4.0, 40.0, speed_bandwidth_rad_s=2.0, steering_bandwidth_rad_s=12.0)
    rm = 1200.0
    assert (gains.speed_kp, gains.speed_ki) == pytest.approx((4 * rm, 4 * rm))
    assert gains.steer_kp == pytest.approx(4.0 * 144.0)
    assert 40.0 + gains.steer_kd == pytest.approx(2 * 4.0 * 12.0)
    with pytest.raises(ValueError, match='drive_gains.speed_ki'):
        DriveGains(1.0, float('nan'), 1.0, 1.0).validate()


def test_speed_pi_tracks_on_a_point_mass_and_saturates_without_windup():
    r, m, dt = 0.4, 3000.0, 1.0 / 240.0
    gains = tuned_gains(m, r, 4.0, 40.0)
    pi = SpeedController(gains.speed_kp, gains.speed_ki, 4000.0)
    v, resist = 0.0, 400.0      # constant resisting force [N]
    peak = 0.0
    for _ in range(240 * 12):
        tau = pi.update(3.0, v, dt)
        assert abs(tau) <= 4000.0
        peak = max(peak, v)
        v += dt * (tau / r - resist) / m
    assert v == pytest.approx(3.0, abs=1e-3)              # integral action removes the offset
    assert peak < 3.0 * 1.05   # anti-windup: small overshoot after saturation (4.0 m/s without)
    assert pi.integral_m * gains.speed_ki == pytest.approx(resist * r, rel=1e-2)


def test_steering_servo_clips_its_setpoint_and_torque():
    servo = SteeringServo(600.0, 60.0, 400.0, 0.6)
    assert servo.update(2.0, 0.6, 0.0) == 0.0              # setpoint clipped to the limit
    assert servo.update(0.6, -0.6, 0.0) == 400.0
    assert servo.update(0.0, 0.1, 0.0) == pytest.approx(-60.0)


# ------------------------------------------------------------------ terrain
def test_rough_grid_is_bitwise_reproducible_from_its_seed_and_bounded():
    cfg = RoughTerrainConfig(amplitude_m=0.2, wavelength_m=3.0, extent_m=40.0, resolution_m=0.5, seed=7)
    a, b = rough_height_grid(cfg), rough_height_grid(cfg)
    assert a.shape == (81, 81)
    assert a.tobytes() == b.tobytes()
    assert np.max(np.abs(a)) == pytest.approx(0.2, rel=1e-12)
    other = rough_height_grid(RoughTerrainConfig(amplitude_m=0.2, wavelength_m=3.0, extent_m=40.0,
                                                 resolution_m=0.5, seed=8))
    assert np.max(np.abs(a - other)) > 0.05
    assert a.std() > 0.02                        # genuinely rough, not almost flat


def test_grid_height_interpolates_between_grid_points():
    cfg = RoughTerrainConfig(amplitude_m=0.2, extent_m=10.0, resolution_m=0.5, seed=2, centre_xy=(3.0, -1.0))
    grid = rough_height_grid(cfg)
    x0, y0 = 3.0 - 5.0, -1.0 - 5.0                   # grid point [0, 0]
    assert grid_height(cfg, grid, x0 + 0.5 * 4, y0 + 0.5 * 7) == pytest.approx(grid[4, 7], abs=1e-12)
    mid = grid_height(cfg, grid, x0 + 0.5 * 4.5, y0 + 0.5 * 7)
    assert mid == pytest.approx(0.5 * (grid[4, 7] + grid[5, 7]), abs=1e-12)
    assert grid_height(cfg, grid, 100.0, 100.0) == pytest.approx(grid[-1, -1], abs=1e-12)


def test_rough_grid_has_the_requested_wavelength():
    cfg = RoughTerrainConfig(amplitude_m=0.1, wavelength_m=4.0, extent_m=80.0, resolution_m=0.25, seed=1)
    h = rough_height_grid(cfg)
    spectrum = np.abs(np.fft.rfft2(h - h.mean())) ** 2
    kx = np.fft.fftfreq(h.shape[0], d=0.25)[:, None]
    ky = np.fft.rfftfreq(h.shape[1], d=0.25)[None, :]
    k = np.hypot(kx, ky)
    mean_wavelength = 1.0 / (np.sum(spectrum * k) / np.sum(spectrum))
    assert 2.8 < mean_wavelength < 5.6


def test_canyon_walls_leave_the_passage_width_between_their_inner_faces():
    for heading in (0.0, math.pi / 2, 0.7):
        canyon = CanyonConfig(centre_xy=(10.0, -2.0), heading_rad=heading, length_m=20.0, width_m=5.0,
                              wall_height_m=2.0, wall_thickness_m=1.0)
        (c1, h1, yaw1), (c2, h2, yaw2) = canyon.wall_boxes(ground_depth_m=1.0)
        normal = np.array([-math.sin(heading), math.cos(heading)])
        d1 = np.dot(np.array(c1[:2]) - (10.0, -2.0), normal)
        d2 = np.dot(np.array(c2[:2]) - (10.0, -2.0), normal)
        assert (d1 - h1[1]) - (d2 + h2[1]) == pytest.approx(5.0)
        assert h1 == (10.0, 0.5, 1.5) and yaw1 == yaw2 == heading
        assert c1[2] + h1[2] == pytest.approx(2.0) and c1[2] - h1[2] == pytest.approx(-1.0)


def test_friction_patches_contain_points_and_the_last_one_wins():
    ice = FrictionPatch(centre_xy=(5.0, 0.0), size_xy=(4.0, 2.0), friction=0.1)
    turned = FrictionPatch(centre_xy=(5.0, 0.0), size_xy=(4.0, 2.0), friction=0.3, yaw_rad=math.pi / 2)
    assert ice.contains(6.9, 0.9) and not ice.contains(5.0, 1.5)
    assert turned.contains(5.0, 1.9) and not turned.contains(6.5, 0.0)
    assert friction_at([ice, turned], 5.0, 0.0, 0.9) == 0.3
    assert friction_at([ice, turned], 6.5, 0.0, 0.9) == 0.1
    assert friction_at([ice], 20.0, 0.0, 0.9) == 0.9


@pytest.mark.parametrize('world, field_name', [
    (WorldConfig(terrain='mud'), 'world.terrain'),
    (WorldConfig(gravity=0.0), 'world.gravity'),
    (WorldConfig(settle_time_s=-1.0), 'world.settle_time_s'),
    (WorldConfig(rough=RoughTerrainConfig(amplitude_m=float('nan'))), 'rough.amplitude_m'),
    (WorldConfig(rough=RoughTerrainConfig(seed=-3)), 'rough.seed'),
    (WorldConfig(rough=RoughTerrainConfig(resolution_m=0.001)), 'rough.extent_m / rough.resolution_m'),
    (WorldConfig(canyon=CanyonConfig(width_m=0.0)), 'canyon.width_m'),
    (WorldConfig(canyon=CanyonConfig(centre_xy=(1.0,))), 'canyon.centre_xy'),
    (WorldConfig(friction_patches=[FrictionPatch((0, 0), (1, 1), -0.2)]), r'friction_patches\[0\].friction'),
    (WorldConfig(friction_patches=[(0, 0, 1)]), r'world.friction_patches\[0\]'),
])
def test_world_validation_names_the_field(world, field_name):
    with pytest.raises(ValueError, match=field_name):
        world.validate()
