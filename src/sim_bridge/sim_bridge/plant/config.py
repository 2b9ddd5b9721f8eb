"""The plant node's parameters: their schema, their checks, and the configs they build.

Pure (no rclpy): the node declares what ``global_param_specs()`` and
``robot_param_specs(name)`` list, reads the values into a flat dict of dotted names, and
calls ``build_config(values)``, which returns a ``PlantConfig`` (node settings, WorldConfig,
RobotSpecs) or raises ``ConfigError`` naming the parameter and the rule it breaks.

Robot geometry parameters are the fields of ``RobotParams`` with the unit suffix dropped
(``wheelbase_m`` -> ``wheelbase``), so that the names shared with other nodes
(``wheelbase``, ``wheel_radius``, ``max_steering_angle``, interfaces.md) match.
"""
from dataclasses import dataclass, fields, MISSING
import math

from formation_base.interfaces import ACTUATORS
from formation_base.parameters import ConfigError, ParameterSpec
from sim_bridge.physics import load_schedule, terrain
from sim_bridge.physics.uncertainty import UncertaintyConfig, load_factor, perturbed_pose
from formation_base.robot import RobotParams
from formation_base.stamps import period_to_ns
from sim_bridge.plant.lockstep import (DEFAULT_POLICY, DEFAULT_STALL_TIMEOUT_S,
                                      MAX_REAL_TIME_FACTOR, POLICIES)

MODES = ('lockstep', 'realtime')
SCHEDULES = load_schedule.KINDS
INTERPOLATIONS = load_schedule.INTERPOLATIONS
# Longest first: the suffix stripped from a RobotParams field to name its parameter.
UNIT_SUFFIXES = ('_nms_per_rad', '_kg_m2', '_m_s', '_rad_s', '_rad', '_nm', '_kg', '_m')
RESERVED_ROBOT_NAMES = ('world', 'gui', 'noise', 'plant', 'robots', 'use_sim_time')


@dataclass(frozen=True)
class CommandBounds:
    """Plausibility bounds: a command beyond these is refused, not saturated.

    Values inside them go to the plant, which saturates at the actuator limits; these
    catch garbage (units mixed up, uninitialised memory), not a controller pushing hard.
    """
    max_drive_torque: float      # [N m]
    max_steering_torque: float   # [N m]
    max_speed: float             # [m/s]
    max_steering_angle: float    # [rad]


def ParamSpec(name, kind, default, description, low=None, high=None, choices=None,
              length=None, runtime=False):
    """Shorthand for the plant's table: a ParameterSpec with its kind spelled out, a
    (low, high) range and ``runtime`` (may change while the plant runs) instead of
    read_only."""
    return ParameterSpec(name, default, description,
                         range=None if low is None else (low, high), choices=choices,
                         length=length, read_only=not runtime, kind=kind)


@dataclass(frozen=True)
class NodeSettings:
    control_period: float        # [s]
    period_ns: int               # the same, exact [ns]
    physics_substeps: int
    mode: str
    lockstep_timeout: float      # [s wall]
    missing_command_policy: str
    command_timeout: float       # [s wall]
    stall_timeout: float         # [s wall]
    startup_timeout: float       # [s wall]
    duration: float              # [s sim], 0 = until stopped
    progress_period: float       # [s wall], 0 = off
    marker_period: float         # [s sim], 0 = off
    start_paused: bool = False   # lockstep: hold t_0 until /plant/resume
    pause_at: tuple = ()         # [s sim] lockstep: hold before publishing these states
    pause_timeout: float = 0.0   # [s wall] a pause nobody resumes ends by itself; 0 = never
    gui: bool = False            # PyBullet's GUI window instead of DIRECT (it only draws)
    gui_follow: str = 'centroid'  # the window's camera follows: centroid or leader
    gui_leader: str = ''         # the robot the camera follows in 'leader' ('' = the first)
    physics_workers: int = 0     # processes stepping a share of the robots (SplitPlantSim)
    physics_ahead: int = 0       # the first robots, each in a world of its own in a worker
    max_real_time_factor: float = 0.0   # lockstep: at most this fast against the wall; 0 = off
    hold_gc: bool = True         # real time: Python's cyclic collector off while stepping


@dataclass(frozen=True)
class PlantConfig:
    settings: NodeSettings
    robot_params: RobotParams
    robots: list                 # [RobotSpec]
    world: terrain.WorldConfig
    bounds: CommandBounds        # commands beyond these are refused
    uncertainty: UncertaintyConfig = UncertaintyConfig()   # noise.*: off by default
    model_truth_period: float = 0.1   # [s sim] between /<robot>/model_truth; 0 = off


def param_name_of_field(field_name):
    """RobotParams field -> parameter name: the unit suffix dropped."""
    for suffix in UNIT_SUFFIXES:
        if field_name.endswith(suffix):
            return field_name[: -len(suffix)]
    return field_name


def _field_default(f):
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:
        return f.default_factory()
    return None


def geometry_param_specs():
    """One double per RobotParams field, shared by all robots; checked by RobotParams."""
    specs = []
    for f in fields(RobotParams):
        unit = f.name[len(param_name_of_field(f.name)) + 1:] or '-'
        specs.append(ParamSpec(param_name_of_field(f.name), 'double', float(_field_default(f)),
                               f'robot {f.name.replace("_", " ")} [{unit}] (all robots)',
                               low=0.0, high=1e9))
    return specs


def global_param_specs():
    """Parameters of the plant itself (not per robot)."""
    specs = [
        ParamSpec('control_period', 'double', 0.025,
                  'control period T [s]: one state/command exchange per T', 1e-4, 1.0),
        ParamSpec('physics_substeps', 'integer', 6,
                  'physics steps per control period (physics step = T / substeps)', 1, 1000),
        ParamSpec('physics_workers', 'integer', 0,
                  'extra processes that each step a share of the robots in a copy of the '
                  'world, in parallel with the plant (fewer than the robots); robots of '
                  'different copies cannot touch: the plant warns when two come within '
                  'reach. 0 = one world, every contact simulated', 0, 15),
        ParamSpec('physics_ahead', 'integer', 0,
                  'the first N robots each in a world of its own in one worker process, the '
                  'others in the plant\'s world; in lockstep a robot\'s period starts in the '
                  'worker as soon as its command is in, while the plant computes the others. '
                  'Robots of different worlds cannot touch. 0 = off; not with physics_workers',
                  0, 64),
        ParamSpec('max_real_time_factor', 'double', 0.0,
                  'lockstep: step at most this many times faster than real time (1 = real '
                  'time), to watch a run live or to give tools time to reach its nodes; '
                  'the results are the same at any pace. 0 = as fast as the commands come',
                  0.0, MAX_REAL_TIME_FACTOR, runtime=True),
        ParamSpec('mode', 'string', 'lockstep',
                  'lockstep: step when every command for t_k is in; realtime: wall clock',
                  choices=MODES),
        ParamSpec('lockstep_timeout', 'double', 1.0,
                  'policies hold and stop: wall time [s] to wait for a robot\'s command '
                  'before applying the policy; policy wait: after this long the plant logs '
                  'whom it is waiting for',
                  1e-3, 3600.0, runtime=True),
        ParamSpec('missing_command_policy', 'string', DEFAULT_POLICY,
                  'lockstep, a robot\'s command for t_k is late: wait for it (never step '
                  'without it; the run is fully lockstep), or after lockstep_timeout hold '
                  'its last command or stop (brake) it and step (the run is reported as '
                  'not fully lockstep)',
                  choices=POLICIES, runtime=True),
        ParamSpec('stall_timeout', 'double', DEFAULT_STALL_TIMEOUT_S,
                  'lockstep, policy wait: wall time [s] without every robot\'s command for '
                  'the current step after which the run ends with an error naming the '
                  'robots (exit code 3)',
                  0.1, 86400.0, runtime=True),
        ParamSpec('command_timeout', 'double', 0.15,
                  'realtime watchdog: brake a robot silent for longer than this [s wall] '
                  '(6 control periods at 25 ms: a dead node\'s robot is braked within 0.2 s)',
                  1e-3, 3600.0, runtime=True),
        ParamSpec('startup_timeout', 'double', 10.0,
                  'wall time [s] to wait for every robot\'s command publisher and state '
                  'reader before publishing t = 0 (the first step still waits for every '
                  'command under policy wait)',
                  0.0, 3600.0),
        ParamSpec('duration', 'double', 0.0,
                  'simulated time [s] after which the plant logs a summary and exits; '
                  '0 = run until stopped',
                  0.0, 1e7),
        ParamSpec('progress_period', 'double', 5.0,
                  'wall time [s] between progress log lines; 0 = off', 0.0, 3600.0),
        ParamSpec('marker_period', 'double', 0.25,
                  'simulated time [s] between /plant/markers messages; 0 = off', 0.0, 3600.0),
        ParamSpec('command_reject_factor', 'double', 10.0,
                  'torque commands beyond this multiple of the actuator limit are refused '
                  '(smaller ones are saturated by the plant)', 1.0, 1e6),
        ParamSpec('command_max_speed', 'double', 50.0,
                  'cmd_drive speeds beyond this [m/s] are refused', 0.1, 1e4),
        ParamSpec('realtime_hold_gc', 'bool', True,
                  'realtime: Python\'s cyclic garbage collector is off while the plant '
                  'steps and runs once at the end (its collections took 8-15 ms inside a '
                  '25 ms step with 10 robots in one process); false: Python\'s default'),
        ParamSpec('start_paused', 'bool', False,
                  'lockstep: hold the state of t = 0 until /plant/resume is called '
                  '(lets recorders and monitors connect first)'),
        ParamSpec('pause_at', 'double_array', [],
                  'lockstep: simulation times [s] before which the plant holds until '
                  '/plant/resume (deterministic scenario events)', 0.0, 1e7),
        ParamSpec('pause_timeout', 'double', 0.0,
                  'wall time [s] after which a pause nobody resumes ends by itself; '
                  '0 = never (a scenario event then always lands on its step)',
                  0.0, 1e6),
        ParamSpec('world.terrain', 'string', 'flat', 'ground: flat or rough',
                  choices=('flat', 'rough')),
        ParamSpec('model_truth_period', 'double', 0.1,
                  'simulated time [s] between /<robot>/model_truth messages (the true eq. 12 '
                  'coefficients of each axis at the current load); 0 = off', 0.0, 3600.0),
        ParamSpec('gui.enabled', 'bool', False,
                  'open PyBullet\'s own 3-D window (needs a display) instead of running '
                  'headless; it only draws: the physics is the same'),
        ParamSpec('gui.follow', 'string', 'centroid',
                  'the window\'s camera follows the robots\' centroid or the leader (keys '
                  'c and l switch)', choices=('centroid', 'leader')),
        ParamSpec('gui.leader', 'string', '',
                  'the robot the camera follows in gui.follow leader (empty: the first of '
                  'robots)'),
    ]
    return specs + geometry_param_specs() + world_param_specs() + noise_param_specs()


def noise_param_specs():
    """noise.*: seeded measurement noise, load uncertainty, start perturbation (studies;
    physics.uncertainty). All 0 by default: no noise."""
    return _dataclass_param_specs(UncertaintyConfig, 'noise.',
                                  'seeded uncertainty (0 = off)')


def _dataclass_param_specs(cls, prefix, what, skip=()):
    """One parameter per numeric / pair field of a config dataclass, unit suffix dropped.

    Ranges are wide: the dataclass's own validate() applies the real rules and
    build_config turns its message into a ConfigError naming the parameter.
    """
    specs = []
    for f in fields(cls):
        if f.name in skip:
            continue
        default = _field_default(f)
        name = prefix + param_name_of_field(f.name)
        text = f'{what}: {f.name.replace("_", " ")}'
        if isinstance(default, bool):
            specs.append(ParamSpec(name, 'bool', default, text))
        elif isinstance(default, int):
            specs.append(ParamSpec(name, 'integer', default, text, 0, 2**31 - 1))
        elif isinstance(default, float):
            specs.append(ParamSpec(name, 'double', default, text, -1e9, 1e9))
        elif isinstance(default, tuple) and len(default) == 2:
            specs.append(ParamSpec(name, 'double_array', [float(v) for v in default],
                                   text + ' [m]', -1e9, 1e9, length=2))
    return specs


def _world_default(field_name):
    return next(_field_default(f) for f in fields(terrain.WorldConfig) if f.name == field_name)


def world_param_specs():
    """world.*: terrain, rough.*, canyon.*, friction patches (flat arrays), gravity."""
    specs = [
        ParamSpec('world.gravity', 'double', _world_default('gravity'),
                  'gravity [m/s^2], downwards', 0.0, 1e3),
        ParamSpec('world.settle_time', 'double', _world_default('settle_time_s'),
                  'time [s] the robots rest (braked) on the ground before t = 0', 0.0, 60.0),
        ParamSpec('world.canyon.enabled', 'bool', False,
                  'build the canyon (two walls forming a narrow passage, simulation 2)'),
        ParamSpec('world.friction_patches.centres', 'double_array', [],
                  'friction patches: centres x0, y0, x1, y1, ... [m]', -1e9, 1e9),
        ParamSpec('world.friction_patches.sizes', 'double_array', [],
                  'friction patches: sizes along their axes sx0, sy0, sx1, sy1, ... [m]',
                  0.0, 1e9),
        ParamSpec('world.friction_patches.friction', 'double_array', [],
                  'friction patches: tyre-ground friction coefficient of each', 0.0, 100.0),
        ParamSpec('world.friction_patches.yaw', 'double_array', [],
                  'friction patches: yaw [rad] of each (empty = all 0)', -1e3, 1e3),
    ]
    specs += _dataclass_param_specs(terrain.RoughTerrainConfig, 'world.rough.', 'rough terrain')
    specs += _dataclass_param_specs(terrain.CanyonConfig, 'world.canyon.', 'canyon')
    return specs


def robot_param_specs(robot, index=0):
    """Per-robot parameters under ``<robot>.``; index places the default pose."""
    p = f'{robot}.'
    return [
        ParamSpec(p + 'initial_pose', 'double_array', [float(-5 * index), 0.0, 0.0],
                  f'{robot} start: rear-axle centre x [m], y [m], yaw [rad]',
                  -1e6, 1e6, length=3),
        ParamSpec(p + 'actuator', 'string', 'effort',
                  f'{robot} input: effort (cmd_effort torques) or drive (cmd_drive setpoints)',
                  choices=ACTUATORS),
        ParamSpec(p + 'load.schedule', 'string', 'constant',
                  f'{robot} load mass over time: constant, ramp or piecewise', choices=SCHEDULES),
        ParamSpec(p + 'load.initial', 'double', 2000.0,
                  f'{robot} load [kg] at t = 0 (constant, ramp)', 0.0, 1e6),
        ParamSpec(p + 'load.rate', 'double', 0.0,
                  f'{robot} load change [kg/s] (ramp; negative = unloading)', -1e6, 1e6),
        ParamSpec(p + 'load.floor', 'double', 0.0,
                  f'{robot} lowest load [kg] (ramp)', 0.0, 1e6),
        ParamSpec(p + 'load.start', 'double', 0.0,
                  f'{robot} time [s] the ramp starts', 0.0, 1e7),
        ParamSpec(p + 'load.times', 'double_array', [0.0],
                  f'{robot} piecewise load: times [s], strictly increasing', 0.0, 1e7),
        ParamSpec(p + 'load.masses', 'double_array', [2000.0],
                  f'{robot} piecewise load: masses [kg], one per time', 0.0, 1e6),
        ParamSpec(p + 'load.interpolation', 'string', 'linear',
                  f'{robot} piecewise load: linear or step', choices=INTERPOLATIONS),
    ]


def check_robot_names(names):
    """The `robots` parameter: distinct names usable as ROS namespaces."""
    if isinstance(names, str) or not isinstance(names, (list, tuple)):
        raise ConfigError('robots', f'must be a list of names, got {names!r}')
    if not names:
        raise ConfigError('robots', 'must name at least one robot')
    for name in names:
        ok = (isinstance(name, str) and name and (name[0].isalpha())
              and all(c.isalnum() or c == '_' for c in name))
        if not ok:
            raise ConfigError('robots', 'each name must start with a letter and hold only '
                              f'letters, digits and _, got {name!r}')
        if name in RESERVED_ROBOT_NAMES:
            raise ConfigError('robots', f'{name!r} is reserved (clashes with a parameter)')
    duplicates = sorted({n for n in names if list(names).count(n) > 1})
    if duplicates:
        raise ConfigError('robots', f'must be distinct, duplicated: {duplicates}')
    return list(names)


def check_value(spec, value):
    """One parameter value against its spec; returns it normalised, or ConfigError."""
    return spec.normalized(value)


def _robot_params(values):
    kwargs = {}
    for f in fields(RobotParams):
        pname = param_name_of_field(f.name)
        if pname in values:
            kwargs[f.name] = values[pname]
    try:
        return RobotParams(**kwargs)
    except ValueError as err:
        text = str(err)
        for f in fields(RobotParams):
            if f'params.{f.name}' in text:
                pname = param_name_of_field(f.name)
                raise ConfigError(pname, f'{text}') from None
        raise ConfigError('robot geometry', text) from None


def _load_schedule(robot, values):
    p = f'{robot}.load.'
    kind = values.get(p + 'schedule', 'constant')
    keys = {'constant': ('initial',), 'ramp': ('initial', 'rate', 'floor', 'start'),
            'piecewise': ('times', 'masses', 'interpolation')}[kind]
    config = {'schedule': kind}
    for key in keys:
        if p + key in values:
            config[key] = values[p + key]
    try:
        return load_schedule.LoadSchedule.from_dict(config)
    except ValueError as err:
        text = str(err)
        fields_to_keys = (('times_s', 'times'), ('masses_kg', 'masses'), ('initial_kg', 'initial'),
                          ('rate_kg_per_s', 'rate'), ('floor_kg', 'floor'), ('start_s', 'start'),
                          ('interpolation', 'interpolation'))
        key = next((k for f, k in fields_to_keys if f'load.{f}' in text), 'schedule')
        raise ConfigError(p + key, f'({kind} schedule) {text}') from None


def _settings(values, specs):
    v = {spec.name: values.get(spec.name, spec.default) for spec in specs}
    try:
        period_ns = period_to_ns(v['control_period'])
    except ValueError as err:
        raise ConfigError('control_period', str(err)) from None
    if v['physics_ahead'] and v['physics_workers']:
        raise ConfigError('physics_ahead', f'brings its own worker process: set '
                          f'physics_workers to 0 (got {v["physics_workers"]})')
    return NodeSettings(
        control_period=v['control_period'], period_ns=period_ns,
        physics_substeps=v['physics_substeps'], mode=v['mode'],
        lockstep_timeout=v['lockstep_timeout'],
        missing_command_policy=v['missing_command_policy'],
        command_timeout=v['command_timeout'], stall_timeout=v['stall_timeout'],
        startup_timeout=v['startup_timeout'],
        duration=v['duration'], progress_period=v['progress_period'],
        marker_period=v['marker_period'], start_paused=v['start_paused'],
        pause_at=tuple(sorted(v['pause_at'])), pause_timeout=v['pause_timeout'],
        gui=v['gui.enabled'], gui_follow=v['gui.follow'], gui_leader=v['gui.leader'],
        physics_workers=v['physics_workers'], physics_ahead=v['physics_ahead'],
        max_real_time_factor=v['max_real_time_factor'], hold_gc=v['realtime_hold_gc'])


def _bounds(values, params):
    factor = values.get('command_reject_factor', 10.0)
    return CommandBounds(
        max_drive_torque=factor * params.max_drive_torque_nm,
        max_steering_torque=factor * params.max_steering_torque_nm,
        max_speed=values.get('command_max_speed', 50.0),
        max_steering_angle=min(factor * params.max_steering_angle_rad, 0.5 * math.pi))


def _dataclass_from_values(cls, prefix, values):
    kwargs = {}
    for f in fields(cls):
        name = prefix + param_name_of_field(f.name)
        if name in values:
            value = values[name]
            kwargs[f.name] = tuple(value) if isinstance(value, list) else value
    return cls(**kwargs)


def _friction_patches(values):
    p = 'world.friction_patches.'
    centres = values.get(p + 'centres', [])
    sizes = values.get(p + 'sizes', [])
    friction = values.get(p + 'friction', [])
    yaw = values.get(p + 'yaw', []) or [0.0] * len(friction)
    n = len(friction)
    if len(centres) != 2 * n or len(sizes) != 2 * n or len(yaw) != n:
        raise ConfigError(p + 'friction',
                          f'{p}centres and {p}sizes must hold 2 numbers per patch and {p}yaw '
                          f'one (or none), for the {n} patch(es) of {p}friction; got '
                          f'{len(centres)}, {len(sizes)} and {len(yaw)}')
    return [terrain.FrictionPatch(centre_xy=(centres[2 * i], centres[2 * i + 1]),
                                  size_xy=(sizes[2 * i], sizes[2 * i + 1]),
                                  friction=friction[i], yaw_rad=yaw[i]) for i in range(n)]


def _world_error_param(text):
    """The parameter a WorldConfig.validate() message is about."""
    for cls, prefix in ((terrain.RoughTerrainConfig, 'rough.'), (terrain.CanyonConfig, 'canyon.')):
        for f in fields(cls):
            if f'{prefix}{f.name}' in text:
                return f'world.{prefix}{param_name_of_field(f.name)}'
    if 'friction_patches' in text:
        return 'world.friction_patches.friction'
    for name in ('gravity', 'settle_time', 'terrain'):
        if f'world.{name}' in text:
            return f'world.{name}'
    return 'world'


def build_world(values):
    """WorldConfig from the world.* values, validated; ConfigError names the parameter."""
    try:
        canyon = (_dataclass_from_values(terrain.CanyonConfig, 'world.canyon.', values)
                  if values.get('world.canyon.enabled', False) else None)
        kwargs = {}
        if 'world.gravity' in values:
            kwargs['gravity'] = values['world.gravity']
        if 'world.settle_time' in values:
            kwargs['settle_time_s'] = values['world.settle_time']
        world = terrain.WorldConfig(
            terrain=values.get('world.terrain', 'flat'),
            rough=_dataclass_from_values(terrain.RoughTerrainConfig, 'world.rough.', values),
            canyon=canyon, friction_patches=_friction_patches(values), **kwargs)
        world.validate()
    except ConfigError:
        raise
    except ValueError as err:
        param = _world_error_param(str(err))
        raise ConfigError(param, f'{err}') from None
    return world


def build_uncertainty(values):
    """UncertaintyConfig from the noise.* values; ConfigError names the parameter."""
    try:
        return _dataclass_from_values(UncertaintyConfig, 'noise.', values)
    except ValueError as err:
        text = str(err)
        name = next((param_name_of_field(f.name) for f in fields(UncertaintyConfig)
                     if f'noise.{f.name} ' in text), 'seed')
        raise ConfigError(f'noise.{name}', text) from None


def build_robot_specs(names, values, params, uncertainty=UncertaintyConfig()):
    """RobotSpec per robot, validated; ConfigError names the robot's parameter. With
    ``uncertainty`` the start is perturbed and the load scaled by the robot's seeded
    factor (the truth differs from the scenario's nominal)."""
    from sim_bridge.physics.plant_sim import RobotSpec   # pybullet import deferred to here
    specs = []
    for index, name in enumerate(names):
        pose = values.get(f'{name}.initial_pose', [float(-5 * index), 0.0, 0.0])
        pose = perturbed_pose(uncertainty, index, pose)
        load = _load_schedule(name, values).scaled(load_factor(uncertainty, index))
        try:
            spec = RobotSpec(name=name, initial_pose=tuple(pose),
                             actuator=values.get(f'{name}.actuator', 'effort'), params=params,
                             load=load)
            spec.validate(index)
        except ValueError as err:
            param = f'{name}.initial_pose' if 'initial_pose' in str(err) else f'{name}.actuator'
            raise ConfigError(param, f'{err}') from None
        specs.append(spec)
    return specs


def all_param_specs(names):
    """Every parameter the plant declares for these robots, by name."""
    specs = list(global_param_specs())
    for index, name in enumerate(names):
        specs.extend(robot_param_specs(name, index))
    return {spec.name: spec for spec in specs}


def build_config(values):
    """Flat dict of dotted parameter names -> PlantConfig; ConfigError on the first bad one.

    Missing names take their defaults; names the schema does not know are refused.
    """
    names = check_robot_names(values.get('robots', ['r1']))
    specs = all_param_specs(names)
    unknown = sorted(set(values) - set(specs) - {'robots'})
    if unknown:
        raise ConfigError(unknown[0], f'unknown parameter(s) {unknown}')
    checked = {name: check_value(specs[name], value) for name, value in values.items()
               if name != 'robots'}
    settings = _settings(checked, global_param_specs())
    params = _robot_params(checked)
    uncertainty = build_uncertainty(checked)
    return PlantConfig(settings=settings, robot_params=params,
                       robots=build_robot_specs(names, checked, params, uncertainty),
                       world=build_world(checked), bounds=_bounds(checked, params),
                       uncertainty=uncertainty,
                       model_truth_period=checked.get('model_truth_period', 0.1))


def runtime_change_error(specs, name, value):
    """None if `name` may take `value` while the plant runs, else the reason it may not."""
    if name == 'use_sim_time':
        return None if value is False else \
            'use_sim_time must stay false: the plant owns /clock and runs on the wall clock'
    spec = specs.get(name)
    if spec is None:
        return f'{name} is not a parameter of the plant'
    if spec.read_only:
        return f'{name} cannot change while the plant runs (restart the plant to change it)'
    try:
        check_value(spec, value)
    except ConfigError as err:
        return str(err)
    return None
