"""PlantSim in PyBullet: kinematics, dynamics against F = m a, load schedules, determinism,
terrain, canyon walls, friction patches, braking and bad inputs."""
import dataclasses
import math

import numpy as np
import pybullet as p
import pytest

from sim_bridge.physics.load_schedule import constant, ramp
from sim_bridge.physics.plant_sim import (CanyonConfig, FrictionPatch, PlantSim, RobotParams, RobotSpec,
                              RoughTerrainConfig, WorldConfig)
from sim_bridge.physics.robot_model import chassis_inertia_diagonal
from sim_bridge.physics.terrain import grid_height, rough_height_grid, surface_heights

G = 9.81
SMALL_ROUGH = RoughTerrainConfig(amplitude_m=0.15, wavelength_m=4.0, extent_m=40.0,
                                 resolution_m=0.25, seed=11)


def run_steps(sim, n):
    for _ in range(n):
        sim.step()


def predicted_acceleration(params, load_kg, drive_torque_nm):
    """F = m a with the wheels' spin inertia and the rolling resistance c_rr m g."""
    mass = params.total_mass_kg(load_kg)
    force = drive_torque_nm / params.wheel_radius_m - params.rolling_resistance_coeff * mass * G
    return force / params.effective_translational_mass_kg(load_kg)


def test_rough_ground_of_amplitude_zero_is_the_flat_ground():
    """A robot driving on it moves exactly as on flat ground (no heightfield in the plane,
    whose wheels would touch both surfaces)."""
    spec = [RobotSpec('r1', (0.0, 0.0, 0.0), 'drive')]
    states = {}
    for name, world in (('flat', WorldConfig(terrain='flat')),
                        ('rough 0', WorldConfig(terrain='rough', rough=RoughTerrainConfig(
                            amplitude_m=0.0, wavelength_m=4.0, extent_m=40.0, seed=3)))):
        with PlantSim(world, spec) as sim:
            sim.set_drive('r1', 1.5, 0.2)
            run_steps(sim, 80)
            states[name] = sim.state('r1')
    assert states['rough 0'] == states['flat']


def _wheel_collision_shapes(sim, name):
    robot = sim._robots[name]
    return {p.getCollisionShapeData(robot.body, link, physicsClientId=sim.client_id)[0][2]
            for link in robot.wheels}


@pytest.mark.parametrize('world, shape', [
    (WorldConfig(terrain='flat'), p.GEOM_CYLINDER),
    (WorldConfig(terrain='rough', rough=SMALL_ROUGH), p.GEOM_CYLINDER),
    (WorldConfig(terrain='rough', rough=dataclasses.replace(SMALL_ROUGH, sphere_wheels=True)),
     p.GEOM_SPHERE),
    (WorldConfig(terrain='flat', rough=dataclasses.replace(SMALL_ROUGH, sphere_wheels=True)),
     p.GEOM_CYLINDER),
])
def test_wheels_are_cylinders_unless_rough_ground_asks_for_spheres(world, shape):
    with PlantSim(world, [RobotSpec('r1', (0.0, 0.0, 0.0), 'drive')]) as sim:
        assert _wheel_collision_shapes(sim, 'r1') == {shape}
        sim.set_drive('r1', 1.0, 0.0)
        run_steps(sim, 120)
        st = sim.state('r1')
        # four wheels on the ground, whichever shape: it drives as commanded
        assert st.v == pytest.approx(1.0, rel=0.05)
        assert len({c[3] for c in p.getContactPoints(bodyA=sim._robots['r1'].body,
                                                     physicsClientId=sim.client_id)
                    if c[3] in sim._robots['r1'].wheels and c[8] <= 1e-3}) == 4


@pytest.mark.parametrize('field, value', [('sphere_wheels', 1), ('solver_iterations', 0),
                                          ('solver_iterations', 2.0), ('solver_iterations', True),
                                          ('cone_friction', 0), ('solver_residual', 0.0),
                                          ('solver_residual', float('nan')),
                                          ('solver_residual', 0.5)])
def test_rough_contact_settings_are_checked(field, value):
    with pytest.raises(ValueError, match=f'rough.{field}'):
        dataclasses.replace(SMALL_ROUGH, **{field: value}).validate()


# ------------------------------------------------------------------ kinematics
@pytest.mark.parametrize('terrain, tolerance', [('flat', 0.03), ('rough', 0.10)])
def test_yaw_rate_matches_the_bicycle_model_under_the_drive_modules(terrain, tolerance):
    angles = (0.1, 0.3, 0.5, -0.1, -0.3, -0.5)
    # Side by side, 10 m apart: in 4 s at 1.5 m/s no two paths come close.
    specs = [RobotSpec(f'r{i}', (10.0 * i - 25.0, 0.0, 0.0), 'drive') for i in range(len(angles))]
    rough = RoughTerrainConfig(amplitude_m=0.15, wavelength_m=4.0, extent_m=70.0, seed=2)
    with PlantSim(WorldConfig(terrain=terrain, rough=rough), specs) as sim:
        for spec, phi in zip(specs, angles):
            sim.set_drive(spec.name, 1.5, phi)
        run_steps(sim, 120)                       # 3 s: speed and steering settle
        yaw_rates = {s.name: [] for s in specs}
        expected = {s.name: [] for s in specs}
        for _ in range(40):
            sim.step()
            for spec, phi in zip(specs, angles):
                st = sim.state(spec.name)
                yaw_rates[spec.name].append(st.yaw_rate)
                expected[spec.name].append(st.v * math.tan(phi) / 1.9)
        for spec, phi in zip(specs, angles):
            st = sim.state(spec.name)
            assert st.steering_angle == pytest.approx(phi, abs=1e-6)
            assert np.mean(expected[spec.name]) * 1.9 / math.tan(phi) == pytest.approx(1.5, rel=0.05)
            # 10 % as asked; flat ground gives well under 1 %, so there it is held to 3 %.
            assert np.mean(yaw_rates[spec.name]) == pytest.approx(np.mean(expected[spec.name]),
                                                                  rel=tolerance)
            if terrain == 'flat':
                # The reported point is the rear-axle centre: it has no sideways velocity
                # (the chassis COM, 0.95 m ahead, would slide at 0.95 * yaw rate).
                assert abs(st.lateral_speed) < 0.02 * abs(st.v)


def test_pose_is_the_rear_axle_centre_at_the_requested_spawn_pose():
    with PlantSim(WorldConfig(), [RobotSpec('r1', (3.0, -4.0, 2.5), 'effort')]) as sim:
        st = sim.state('r1')
        assert (st.x, st.y, st.yaw) == pytest.approx((3.0, -4.0, 2.5), abs=2e-3)
        assert st.z == pytest.approx(0.4, abs=2e-3)            # axle height = wheel radius
        assert sim.time == 0.0
        run_steps(sim, 3)
        assert sim.time == pytest.approx(0.075, abs=1e-15)


# ------------------------------------------------------------------ dynamics
def test_constant_torque_accelerates_as_f_equals_m_a_for_two_loads():
    params = RobotParams()
    # Tolerance 1 %: leaving out the wheels' spin inertia would be 6 % off for the empty robot.
    specs = [RobotSpec('empty', (0.0, -10.0, 0.0), 'effort', load=constant(0.0)),
             RobotSpec('light', (0.0, 0.0, 0.0), 'effort', load=constant(500.0)),
             RobotSpec('heavy', (0.0, 10.0, 0.0), 'effort', load=constant(3500.0))]
    with PlantSim(WorldConfig(), specs) as sim:
        for spec in specs:
            sim.set_effort(spec.name, 1500.0, 0.0)
        run_steps(sim, 20)
        v1 = {s.name: sim.state(s.name).v for s in specs}
        run_steps(sim, 60)                           # 1.5 s window
        measured = {s.name: (sim.state(s.name).v - v1[s.name]) / 1.5 for s in specs}
        for spec in specs:
            expected = predicted_acceleration(params, spec.load.initial_kg, 1500.0)
            assert measured[spec.name] == pytest.approx(expected, rel=0.01)
            st = sim.state(spec.name)
            assert st.drive_torque == 1500.0
            assert st.total_mass == params.total_mass_kg(spec.load.initial_kg)
            # No wheel spin: the rear wheels roll at the ground speed.
            assert st.wheel_speed * params.wheel_radius_m == pytest.approx(st.v, rel=0.01)
        assert measured['light'] / measured['heavy'] > 2.0


def test_acceleration_follows_a_ramping_load():
    params = RobotParams()
    schedule = ramp(3000.0, -1000.0, floor_kg=500.0, start_s=1.0)   # 3000 kg -> 500 kg in 1..3.5 s
    with PlantSim(WorldConfig(), [RobotSpec('r1', (0.0, 0.0, 0.0), 'effort', load=schedule)]) as sim:
        sim.set_effort('r1', 1500.0, 0.0)
        samples = []
        for _ in range(180):                         # 4.5 s
            before = sim.state('r1')
            sim.step()
            samples.append((sim.time - 0.5 * sim.control_period,
                            (sim.state('r1').v - before.v) / sim.control_period))
            assert sim.state('r1').load_mass == pytest.approx(
                schedule.mass_at(sim.time - sim.control_period / 6), abs=1e-6)
        # PyBullet really carries the scheduled mass and the matching inertia.
        info = p.getDynamicsInfo(sim.body_id('r1'), -1, physicsClientId=sim.client_id)
        assert info[0] == pytest.approx(params.chassis_mass_kg + 500.0)
        assert info[2] == pytest.approx(chassis_inertia_diagonal(params, 500.0))
    t = np.array([s[0] for s in samples])
    a = np.array([s[1] for s in samples])
    for lo, hi in ((0.2, 0.9), (2.1, 2.4), (3.7, 4.4)):
        window = (t > lo) & (t < hi)
        expected = np.mean([predicted_acceleration(params, schedule.mass_at(x), 1500.0) for x in t[window]])
        assert np.mean(a[window]) == pytest.approx(expected, rel=0.02), (lo, hi)
    early, late = np.mean(a[(t > 0.2) & (t < 0.9)]), np.mean(a[t > 3.7])
    assert late / early == pytest.approx(predicted_acceleration(params, 500.0, 1500.0)
                                         / predicted_acceleration(params, 3000.0, 1500.0), rel=0.02)


def test_rolling_resistance_decelerates_a_coasting_robot():
    params = RobotParams()
    with PlantSim(WorldConfig(), [RobotSpec('r1', (0.0, 0.0, 0.0), 'effort')]) as sim:
        sim.set_effort('r1', 3000.0, 0.0)
        run_steps(sim, 80)
        sim.set_effort('r1', 0.0, 0.0)
        sim.step()
        v0 = sim.state('r1').v
        run_steps(sim, 80)                           # 2 s of coasting
        decel = (v0 - sim.state('r1').v) / 2.0
    expected = params.rolling_resistance_coeff * params.total_mass_kg(2000.0) * G \
        / params.effective_translational_mass_kg(2000.0)
    assert v0 > 2.0
    assert decel == pytest.approx(expected, rel=0.02)


def test_drive_modules_keep_their_gains_whatever_the_load():
    specs = [RobotSpec('light', (0.0, 0.0, 0.0), 'drive', load=constant(0.0)),
             RobotSpec('nominal', (0.0, 10.0, 0.0), 'drive'),
             RobotSpec('heavy', (0.0, 20.0, 0.0), 'drive', load=constant(6000.0))]
    with PlantSim(WorldConfig(), specs) as sim:
        for spec in specs:
            sim.set_drive(spec.name, 1.0, 0.0)
        run_steps(sim, 20)                           # 0.5 s into a 1 m/s step
        v = {spec.name: sim.state(spec.name).v for spec in specs}
        run_steps(sim, 400)
        final = {spec.name: sim.state(spec.name).v for spec in specs}
    assert v['light'] > v['nominal'] > v['heavy']   # the same gains, a slower heavy robot
    assert final == pytest.approx({name: 1.0 for name in final}, rel=0.01)


def test_actuator_limits_saturate_the_applied_torques():
    with PlantSim(WorldConfig(), [RobotSpec('r1', (0.0, 0.0, 0.0), 'effort')]) as sim:
        sim.set_effort('r1', 1e6, -1e6)
        sim.step()
        st = sim.state('r1')
        limits = RobotParams()
        assert (st.drive_torque, st.steering_torque) == (limits.max_drive_torque_nm,
                                                         -limits.max_steering_torque_nm)
        run_steps(sim, 40)
        assert sim.state('r1').steering_angle == -0.6          # rack at its end stop


def test_brake_stops_a_moving_robot_and_drive_resumes():
    with PlantSim(WorldConfig(), [RobotSpec('r1', (0.0, 0.0, 0.0), 'drive')]) as sim:
        sim.set_drive('r1', 3.0, 0.2)
        run_steps(sim, 160)
        assert sim.state('r1').v == pytest.approx(3.0, rel=0.05)
        before = sim.state('r1')
        sim.brake('r1')
        run_steps(sim, 80)
        st = sim.state('r1')
        assert st.actuator == 'brake'
        assert abs(st.v) < 0.01 and st.steering_angle == pytest.approx(0.2, abs=1e-3)
        # 8000 N m over four wheels: about 6.8 m/s^2, under the tyres' grip (0.9 g).
        assert math.hypot(st.x - before.x, st.y - before.y) < 1.2
        sim.set_drive('r1', 1.0, 0.0)
        run_steps(sim, 120)
        assert sim.state('r1').actuator == 'drive'
        assert sim.state('r1').v == pytest.approx(1.0, rel=0.05)


def test_brakes_hold_a_robot_still_on_rough_ground():
    rough = RoughTerrainConfig(amplitude_m=0.3, wavelength_m=6.0, extent_m=40.0, resolution_m=0.25, seed=5)
    with PlantSim(WorldConfig(terrain='rough', rough=rough),
                  [RobotSpec('r1', (4.0, 3.0, 1.0), 'effort')]) as sim:
        sim.set_effort('r1', 2500.0, 0.0)
        run_steps(sim, 60)
        sim.brake('r1')
        run_steps(sim, 40)
        held = sim.state('r1')
        run_steps(sim, 120)
        st = sim.state('r1')
        assert abs(held.pitch) + abs(held.roll) > 0.01          # it stands on a slope
        assert math.hypot(st.x - held.x, st.y - held.y) < 0.005
        assert abs(st.v) < 1e-3


# ------------------------------------------------------------------ determinism
def _scripted_run(world):
    out = []
    specs = [RobotSpec('a', (0.0, 0.0, 0.0), 'drive'),
             RobotSpec('b', (0.0, 6.0, 0.3), 'effort', load=ramp(2500.0, -400.0, floor_kg=300.0))]
    with PlantSim(world, specs) as sim:
        for k in range(80):
            sim.set_drive('a', 2.0, 0.4 * math.sin(k / 10.0))
            sim.set_effort('b', 1500.0, 150.0 * math.cos(k / 7.0))
            sim.step()
            out.append((sim.state('a'), sim.state('b')))
    return out


@pytest.mark.parametrize('world', [WorldConfig(), WorldConfig(terrain='rough', rough=SMALL_ROUGH)],
                         ids=['flat', 'rough'])
def test_two_fresh_runs_are_bit_identical(world):
    first, second = _scripted_run(world), _scripted_run(world)
    assert first == second
    assert first[-1][0].x > 1.0 and first[-1][1].x > 1.0     # they did move


# ------------------------------------------------------------------ terrain and world
def test_rough_terrain_matches_its_grid_and_robots_stand_on_four_wheels():
    specs = [RobotSpec('r1', (0.0, 0.0, 0.0), 'drive'), RobotSpec('r2', (-6.0, 5.0, 2.0), 'drive')]
    with PlantSim(WorldConfig(terrain='rough', rough=SMALL_ROUGH), specs) as sim:
        grid = rough_height_grid(SMALL_ROUGH)
        n = grid.shape[0]
        idx = [(3, 7), (n // 2, n // 3), (n - 5, 20), (100, n - 9)]
        pts = [((i - (n - 1) / 2) * 0.25, (j - (n - 1) / 2) * 0.25) for i, j in idx]
        heights = surface_heights(sim.client_id, pts)
        assert heights == pytest.approx([grid[i, j] for i, j in idx], abs=1e-6)
        params = RobotParams()
        for spec in specs:
            forces = sim.wheel_normal_forces(spec.name)
            assert min(forces) > 0.0
            assert sum(forces) == pytest.approx(params.total_mass_kg(2000.0) * G, rel=0.10)
            st = sim.state(spec.name)
            c, s = math.cos(st.yaw), math.sin(st.yaw)
            wheel_ground = [grid_height(SMALL_ROUGH, grid, st.x - s * 0.8, st.y + c * 0.8),
                            grid_height(SMALL_ROUGH, grid, st.x + s * 0.8, st.y - c * 0.8)]
            assert st.z == pytest.approx(np.mean(wheel_ground) + 0.4, abs=0.06)
            sim.set_drive(spec.name, 2.0, 0.0)
        start = {s.name: sim.state(s.name) for s in specs}
        run_steps(sim, 200)
        for spec in specs:
            st = sim.state(spec.name)
            assert math.hypot(st.x - start[spec.name].x, st.y - start[spec.name].y) > 7.0


def test_canyon_wall_stops_a_robot_driven_into_it():
    canyon = CanyonConfig(centre_xy=(0.0, 0.0), heading_rad=math.pi / 2, length_m=20.0, width_m=6.0)
    specs = [RobotSpec('r1', (-1.0, 0.0, 0.0), 'effort')]
    with PlantSim(WorldConfig(canyon=canyon), specs) as sim:
        sim.set_effort('r1', 4000.0, 0.0)
        front = []
        for _ in range(120):
            sim.step()
            front.append(p.getAABB(sim.body_id('r1'), -1, physicsClientId=sim.client_id)[1][0])
        assert max(front) < 3.0 + 0.03               # the wall's inner face is at x = 3 m
        assert abs(sim.state('r1').v) < 0.05
    with PlantSim(WorldConfig(), specs) as free:      # without the canyon it would be far away
        free.set_effort('r1', 4000.0, 0.0)
        run_steps(free, 120)
        assert free.state("r1").x > 6.0          # well past the wall face at x = 3 m


def test_a_robot_drives_through_the_canyon_without_touching_the_walls():
    canyon = CanyonConfig(centre_xy=(12.0, 0.0), heading_rad=0.0, length_m=16.0, width_m=4.0)
    with PlantSim(WorldConfig(canyon=canyon), [RobotSpec('r1', (0.0, 0.0, 0.0), 'drive')]) as sim:
        sim.set_drive('r1', 3.0, 0.0)
        touched = 0
        for _ in range(360):
            sim.step()
            touched += len(p.getContactPoints(bodyA=sim.body_id('r1'), bodyB=sim._bodies.walls[0],
                                              physicsClientId=sim.client_id))
            touched += len(p.getContactPoints(bodyA=sim.body_id('r1'), bodyB=sim._bodies.walls[1],
                                              physicsClientId=sim.client_id))
        assert touched == 0
        assert sim.state('r1').x > 22.0


def test_friction_patch_makes_the_wheels_slip():
    ice = FrictionPatch(centre_xy=(10.0, 10.0), size_xy=(40.0, 6.0), friction=0.1)
    specs = [RobotSpec('dry', (0.0, 0.0, 0.0), 'effort'), RobotSpec('icy', (0.0, 10.0, 0.0), 'effort')]
    with PlantSim(WorldConfig(friction_patches=[ice]), specs) as sim:
        for spec in specs:
            sim.set_effort(spec.name, 4000.0, 0.0)
        run_steps(sim, 40)
        dry, icy = sim.state('dry'), sim.state('icy')
    assert dry.wheel_speed * 0.4 == pytest.approx(dry.v, rel=0.02)
    assert icy.wheel_speed * 0.4 > 3.0 * icy.v
    assert icy.v < 0.1 * G * 1.0 * 1.2                   # traction at most mu g (all of the weight)
    assert dry.v > 3.0 * icy.v


# ------------------------------------------------------------------ bad inputs
def test_bad_commands_raise_and_change_nothing():
    specs = [RobotSpec('r1', (0.0, 0.0, 0.0), 'effort'), RobotSpec('r2', (0.0, 8.0, 0.0), 'drive')]
    with PlantSim(WorldConfig(), specs) as sim, PlantSim(WorldConfig(), specs) as twin:
        for s in (sim, twin):
            s.set_effort('r1', 1000.0, 50.0)
            s.set_drive('r2', 1.0, 0.2)
            run_steps(s, 10)
        before = (sim.state('r1'), sim.state('r2'))
        for bad, match in (((float('nan'), 0.0), 'drive_torque'), ((0.0, float('inf')), 'steering_torque'),
                           (('1000', 0.0), 'drive_torque'), ((None, 0.0), 'drive_torque')):
            with pytest.raises(ValueError, match=match):
                sim.set_effort('r1', *bad)
        with pytest.raises(ValueError, match='speed'):
            sim.set_drive('r2', float('nan'), 0.0)
        with pytest.raises(ValueError, match='steering_angle'):
            sim.set_drive('r2', 1.0, -float('inf'))
        with pytest.raises(ValueError, match="actuator 'effort'"):
            sim.set_drive('r1', 1.0, 0.0)
        with pytest.raises(ValueError, match="actuator 'drive'"):
            sim.set_effort('r2', 1.0, 0.0)
        for call in (lambda: sim.set_effort('r9', 0.0, 0.0), lambda: sim.set_drive('r9', 0.0, 0.0),
                     lambda: sim.brake('r9'), lambda: sim.state('r9')):
            with pytest.raises(ValueError, match="unknown robot 'r9'"):
                call()
        assert (sim.state('r1'), sim.state('r2')) == before
        run_steps(sim, 10)
        run_steps(twin, 10)
        assert (sim.state('r1'), sim.state('r2')) == (twin.state('r1'), twin.state('r2'))


@pytest.mark.parametrize('kwargs, match', [
    ({'control_period': 0.0}, 'control_period'),
    ({'control_period': float('nan')}, 'control_period'),
    ({'physics_substeps': 0}, 'physics_substeps'),
    ({'physics_substeps': 2.5}, 'physics_substeps'),
    ({'robots': []}, 'at least one'),
    ({'robots': [RobotSpec('a', (0, 0, 0)), RobotSpec('a', (5, 0, 0))]}, "repeated: \\['a'\\]"),
    ({'robots': [RobotSpec('a', (0, 0, 0), 'velocity')]}, 'actuator'),
    ({'robots': [RobotSpec('a', (0, 0, float('nan')))]}, 'initial_pose.yaw'),
    ({'robots': [RobotSpec('a', (0, 0))]}, 'initial_pose'),
    ({'robots': [RobotSpec('a/b', (0, 0, 0))]}, r'robots\[0\].name'),
    ({'robots': [RobotSpec('a', (0, 0, 0), load=2000.0)]}, 'load'),
    ({'robots': [RobotSpec('a', (0, 0, 0)), RobotSpec('b', (2.5, 1.0, 0.5))]},
     "robots 'a' and 'b' overlap"),
    ({'world': WorldConfig(canyon=CanyonConfig(centre_xy=(0.0, 0.0), width_m=3.0)),
      'robots': [RobotSpec('a', (0, 0, 1.0))]}, "robot 'a' overlaps a canyon wall"),
    ({'world': 'flat'}, 'world'),
    ({'world': WorldConfig(terrain='ice')}, 'world.terrain'),
])
def test_plantsim_construction_rejects_bad_fields(kwargs, match):
    args = {'world': WorldConfig(), 'robots': [RobotSpec('r1', (0, 0, 0))]}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        PlantSim(**args)


def test_instances_coexist_and_close_is_idempotent():
    a = PlantSim(WorldConfig(), [RobotSpec('r1', (0.0, 0.0, 0.0), 'effort')])
    b = PlantSim(WorldConfig(), [RobotSpec('r1', (0.0, 0.0, 0.0), 'effort')])
    assert a.client_id != b.client_id
    a.set_effort('r1', 2000.0, 0.0)
    run_steps(a, 20)
    run_steps(b, 20)
    assert a.state('r1').x > 0.1 and abs(b.state('r1').x) < 1e-3
    a.close()
    a.close()
    with pytest.raises(ValueError, match='closed'):
        a.step()
    run_steps(b, 1)
    b.close()
