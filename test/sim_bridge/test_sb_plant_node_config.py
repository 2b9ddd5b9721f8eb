"""Unit tests of plant_config (pure): the parameter schema, checks and the configs built."""
import math

import pytest
import yaml

from sim_bridge.plant import config as pc
from formation_base.robot import RobotParams


def flatten(tree, prefix=''):
    """A params-file mapping -> dotted names, as rclpy presents them."""
    out = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            out.update(flatten(value, f'{prefix}{key}.'))
        else:
            out[prefix + key] = value
    return out


def test_example_params_file_builds(repo_root):
    tree = yaml.safe_load((repo_root / 'config' / 'plant_example.yaml').read_text())
    cfg = pc.build_config(flatten(tree['plant']['ros__parameters']))
    assert [r.name for r in cfg.robots] == ['r1', 'r2']
    r2 = cfg.robots[1]
    assert r2.initial_pose == (-5.0, -5.0, 0.0)
    assert r2.load.kind == 'ramp' and r2.load.mass_at(10.0) == pytest.approx(1950.0)
    assert r2.load.mass_at(1000.0) == 0.0                      # floor
    assert cfg.robots[0].load.mass_at(50.0) == 2000.0
    assert cfg.world.terrain == 'flat' and cfg.world.canyon is None
    (patch,) = cfg.world.friction_patches
    assert patch.centre_xy == (20.0, 0.0) and patch.size_xy == (4.0, 4.0)
    assert patch.friction == 0.4 and patch.yaw_rad == 0.0
    assert cfg.settings.period_ns == 25_000_000 and cfg.settings.mode == 'lockstep'


def test_defaults_match_robot_params_and_interfaces():
    cfg = pc.build_config({'robots': ['r1', 'r2']})
    assert cfg.robot_params == RobotParams()
    s = cfg.settings
    assert (s.control_period, s.physics_substeps, s.mode) == (0.025, 6, 'lockstep')
    assert s.missing_command_policy == 'wait' and s.duration == 0.0
    assert s.stall_timeout == 30.0 and s.pause_timeout == 0.0      # lockstep never gives up
    assert [r.actuator for r in cfg.robots] == ['effort', 'effort']
    assert cfg.robots[0].initial_pose != cfg.robots[1].initial_pose   # not on top of each other
    names = pc.all_param_specs(['r1'])
    for shared in ('wheelbase', 'wheel_radius', 'max_steering_angle'):   # interfaces.md
        assert shared in names
    assert names['wheelbase'].default == 1.9 and names['max_steering_angle'].default == 0.6


def test_geometry_parameters_reach_robot_params_and_bounds():
    cfg = pc.build_config({'robots': ['a'], 'wheelbase': 2.5, 'max_drive_torque': 1000.0,
                           'command_reject_factor': 3.0})
    assert cfg.robot_params.wheelbase_m == 2.5 and cfg.robots[0].params.wheelbase_m == 2.5
    assert cfg.bounds.max_drive_torque == 3000.0
    assert cfg.bounds.max_steering_torque == 3.0 * 400.0
    assert cfg.bounds.max_steering_angle == pytest.approx(1.8 if 1.8 < math.pi / 2 else math.pi / 2)


def test_world_parameters():
    cfg = pc.build_config({'world.terrain': 'rough', 'world.rough.seed': 7,
                           'world.rough.amplitude': 0.3, 'world.canyon.enabled': True,
                           'world.canyon.width': 8.0, 'world.canyon.centre_xy': [40.0, 1.0]})
    assert cfg.world.terrain == 'rough'
    assert cfg.world.rough.seed == 7 and cfg.world.rough.amplitude_m == 0.3
    assert cfg.world.canyon.width_m == 8.0 and cfg.world.canyon.centre_xy == (40.0, 1.0)


def test_piecewise_load():
    cfg = pc.build_config({'robots': ['r1'], 'r1.load.schedule': 'piecewise',
                           'r1.load.times': [0.0, 10.0], 'r1.load.masses': [2000.0, 1000.0],
                           'r1.load.interpolation': 'step'})
    load = cfg.robots[0].load
    assert load.mass_at(5.0) == 2000.0 and load.mass_at(10.0) == 1000.0


@pytest.mark.parametrize('values, param, text', [
    ({'control_period': -0.025}, 'control_period', 'must be in [0.0001, 1]'),
    ({'control_period': math.nan}, 'control_period', 'finite'),
    ({'control_period': 0.0250000004}, 'control_period', 'whole number of nanoseconds'),
    ({'control_period': '0.025'}, 'control_period', 'must be a number'),
    ({'physics_substeps': 2.0}, 'physics_substeps', 'must be an integer'),
    ({'physics_substeps': 0}, 'physics_substeps', 'must be in [1, 1000]'),
    ({'mode': 'fast'}, 'mode', 'one of lockstep, realtime'),
    ({'missing_command_policy': 'coast'}, 'missing_command_policy', 'one of wait, hold, stop'),
    ({'r1.actuator': 'jet'}, 'r1.actuator', 'one of effort, drive'),
    ({'r1.initial_pose': [0.0, 1.0]}, 'r1.initial_pose', '3 elements'),
    ({'r1.initial_pose': [0.0, math.inf, 0.0]}, 'r1.initial_pose', 'finite'),
    ({'r1.load.initial': -1.0}, 'r1.load.initial', 'must be in [0, 1e+06]'),
    ({'r1.load.schedule': 'piecewise', 'r1.load.times': [0.0, 1.0],
      'r1.load.masses': [1.0]}, 'r1.load.times', 'equal length'),
    ({'r1.load.schedule': 'ramp', 'r1.load.floor': 1e7}, 'r1.load.floor', 'must be in [0, 1e+06]'),
    ({'wheelbase': 0.0}, 'wheelbase', 'wheelbase_m must be > 0'),
    ({'max_steering_angle': 1.3}, 'max_steering_angle', '< 1.2 rad'),
    ({'world.terrain': 'moon'}, 'world.terrain', 'one of flat, rough'),
    ({'world.rough.resolution': 0.0}, 'world.rough.resolution', 'rough.resolution_m'),
    ({'world.canyon.enabled': True, 'world.canyon.width': -1.0}, 'world.canyon.width',
     'canyon.width_m must be a finite number > 0'),
    ({'world.friction_patches.friction': [0.5], 'world.friction_patches.centres': [1.0]},
     'world.friction_patches.friction', '2 numbers per patch'),
    ({'r2.actuator': 'drive'}, 'r2.actuator', 'unknown parameter'),
    ({'wheel_base': 1.9}, 'wheel_base', 'unknown parameter'),
])
def test_bad_values_name_the_parameter(values, param, text):
    with pytest.raises(pc.ConfigError) as info:
        pc.build_config(dict({'robots': ['r1']}, **values))
    assert info.value.param == param
    assert param in str(info.value) and text in str(info.value)


@pytest.mark.parametrize('robots, text', [
    ([], 'at least one'), (['r1', 'r1'], "duplicated: ['r1']"), (['r/1'], 'letters, digits'),
    (['1r'], 'start with a letter'), (['world'], 'reserved'), ('r1', 'list of names')])
def test_bad_robot_lists(robots, text):
    with pytest.raises(pc.ConfigError, match='robots') as info:
        pc.check_robot_names(robots)
    assert text in str(info.value) and info.value.param == 'robots'


def test_runtime_changes_only_where_safe():
    specs = pc.all_param_specs(['r1'])
    assert pc.runtime_change_error(specs, 'lockstep_timeout', 0.2) is None
    assert pc.runtime_change_error(specs, 'missing_command_policy', 'stop') is None
    assert pc.runtime_change_error(specs, 'command_timeout', 1.0) is None
    assert 'lockstep_timeout: must be in [0.001, 3600]' in pc.runtime_change_error(
        specs, 'lockstep_timeout', -1.0)
    assert 'one of wait, hold, stop' in pc.runtime_change_error(
        specs, 'missing_command_policy', 'coast')
    assert pc.runtime_change_error(specs, 'stall_timeout', 3.0) is None
    for bad, rule in ((0.0, 'must be in [0.1, 86400]'), (-1.0, 'must be in [0.1, 86400]'),
                      (float('inf'), 'finite'), (1e9, 'must be in [0.1, 86400]')):
        assert rule in pc.runtime_change_error(specs, 'stall_timeout', bad), bad
    assert 'must be a number' in pc.runtime_change_error(specs, 'stall_timeout', 'long')
    for name, value in (('control_period', 0.01), ('r1.actuator', 'drive'), ('wheelbase', 2.0),
                        ('mode', 'realtime')):
        assert 'cannot change while the plant runs' in pc.runtime_change_error(specs, name, value)
    assert 'use_sim_time must stay false' in pc.runtime_change_error(specs, 'use_sim_time', True)
    assert pc.runtime_change_error(specs, 'use_sim_time', False) is None


def test_every_spec_has_a_description_and_numeric_ranges():
    for spec in pc.all_param_specs(['r1']).values():
        assert spec.description
        if spec.kind in ('double', 'integer'):
            assert spec.range is not None and spec.range[0] < spec.range[1]
        if spec.kind != 'double_array' or spec.default:
            assert pc.check_value(spec, spec.default) == spec.default


def test_param_names_drop_units():
    assert pc.param_name_of_field('wheelbase_m') == 'wheelbase'
    assert pc.param_name_of_field('steering_inertia_kg_m2') == 'steering_inertia'
    assert pc.param_name_of_field('steering_damping_nms_per_rad') == 'steering_damping'
    assert pc.param_name_of_field('rolling_resistance_speed_m_s') == 'rolling_resistance_speed'
    assert pc.param_name_of_field('tyre_friction') == 'tyre_friction'
    names = [pc.param_name_of_field(f) for f in RobotParams.__dataclass_fields__]
    assert len(set(names)) == len(names)
