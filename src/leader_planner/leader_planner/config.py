"""Trajectories from configuration dicts, and consistent run-time changes.

``make_trajectory`` validates a whole config (ConfigError naming the field and the rule).
``rebuild_trajectory`` applies a changed config at time t_now without a jump in the
reference: before the start anything may change; once moving, speed-type fields continue
from the current point and speed, pauses may be added/removed only in the future, and the
geometry is fixed.
"""
from __future__ import annotations

import copy
import math

from formation_base.parameters import ConfigError

from leader_planner.routes import WaypointRoute
from leader_planner.trajectories import (
    DEFAULT_CURVATURE_MARGIN, DEFAULT_MAX_ACCEL, DEFAULT_MAX_DECEL, DEFAULT_MAX_STEERING_RAD,
    DEFAULT_WHEELBASE_M, CarLimits, CircleTrajectory, StraightTrajectory,
    TimeWarp, Trajectory, check_number, check_pauses, continue_at_speed, pause_ramp_s)

TYPES = ('circle', 'straight', 'route')
COMMON_FIELDS = ('type', 'start_time', 'pauses', 'max_accel', 'max_decel', 'wheelbase',
                 'max_steering_angle', 'curvature_margin')
TYPE_FIELDS = {
    'circle': ('center', 'radius', 'speed', 'direction', 'start_angle', 'start_pose'),
    'straight': ('start', 'heading', 'speed'),
    'route': ('waypoints', 'cruise_speed', 'max_lateral_accel', 'segment_speeds',
              'corner_radius', 'transition_length'),
}
REQUIRED = {
    'circle': ('radius', 'speed'),
    'straight': ('start', 'heading', 'speed'),
    'route': ('waypoints', 'cruise_speed'),
}
# Fields that may change while the reference is moving (the rest fixes the geometry).
SPEED_FIELDS = ('speed', 'cruise_speed', 'max_accel', 'max_decel', 'max_lateral_accel',
                'segment_speeds')


def pairs(name: str, values):
    """[(a, b), ...] from pairs or from a flat list [a0, b0, a1, b1, ...]."""
    if isinstance(values, (str, bytes)) or not hasattr(values, '__len__'):
        raise ConfigError(name, f'must be a list of pairs or a flat list, got {values!r}')
    values = list(values)
    if values and all(not hasattr(v, '__len__') for v in values):
        if len(values) % 2:
            raise ConfigError(name, f'flat list must have an even length, got {len(values)}')
        return [tuple(values[i:i + 2]) for i in range(0, len(values), 2)]
    return [tuple(v) if hasattr(v, '__len__') else v for v in values]


def normalized(config: dict) -> dict:
    """Checked field names, defaults filled in, pairs as tuples (comparable)."""
    if not isinstance(config, dict):
        raise ConfigError('config', f'must be a dict, got {type(config).__name__}')
    kind = config.get('type')
    if kind not in TYPES:
        raise ConfigError('type', f'must be one of {", ".join(TYPES)}, got {kind!r}')
    allowed = COMMON_FIELDS + TYPE_FIELDS[kind]
    for key in config:
        if key not in allowed:
            raise ConfigError(key, f'is not a field of a {kind} trajectory '
                              f'(allowed: {", ".join(allowed)})')
    for key in REQUIRED[kind]:
        if key not in config:
            raise ConfigError(key, f'is required for a {kind} trajectory')
    out = {'start_time': 0.0, 'pauses': (), 'max_accel': DEFAULT_MAX_ACCEL,
           'max_decel': DEFAULT_MAX_DECEL, 'wheelbase': DEFAULT_WHEELBASE_M,
           'max_steering_angle': DEFAULT_MAX_STEERING_RAD,
           'curvature_margin': DEFAULT_CURVATURE_MARGIN}
    out.update(config)
    out['pauses'] = tuple(pairs('pauses', out['pauses']))
    if kind == 'route':
        out['waypoints'] = tuple(pairs('waypoints', out['waypoints']))
        out['segment_speeds'] = tuple(out.get('segment_speeds', ()))
    if kind == 'circle':
        if 'start_pose' in out and ('center' in out or 'start_angle' in out):
            raise ConfigError('start_pose',
                              'give either start_pose or center/start_angle, not both')
        if 'start_pose' not in out and 'center' not in out:
            raise ConfigError('center', 'is required for a circle (or give start_pose)')
    return out


def make_trajectory(config: dict) -> Trajectory:
    """Build the trajectory a config describes; ConfigError (a ValueError) if invalid."""
    cfg = normalized(config)
    limits = CarLimits(cfg['wheelbase'], cfg['max_steering_angle'], cfg['curvature_margin'])
    common = dict(start_time=cfg['start_time'], pauses=cfg['pauses'],
                  max_accel=cfg['max_accel'], max_decel=cfg['max_decel'], limits=limits)
    kind = cfg['type']
    if kind == 'circle':
        direction = cfg.get('direction', 1)
        if 'start_pose' in cfg:
            return CircleTrajectory.from_start_pose(cfg['start_pose'], cfg['radius'],
                                                    cfg['speed'], direction, **common)
        return CircleTrajectory(cfg['center'], cfg['radius'], cfg['speed'], direction,
                                cfg.get('start_angle', -math.pi / 2), **common)
    if kind == 'straight':
        return StraightTrajectory(cfg['start'], cfg['heading'], cfg['speed'], **common)
    route_fields = {k: cfg[k] for k in ('max_lateral_accel', 'segment_speeds', 'corner_radius',
                                        'transition_length') if k in cfg}
    return WaypointRoute(cfg['waypoints'], cfg['cruise_speed'], **route_fields, **common)


def rebuild_trajectory(current: Trajectory, old_config: dict, new_config: dict,
                       t_now) -> Trajectory:
    """The trajectory for ``new_config`` that agrees with ``current`` up to t_now [s].

    t_now None means no reference has been served yet: build afresh. ConfigError names
    the field that cannot change now and why; ``current`` is never modified.
    """
    fresh = make_trajectory(new_config)
    if t_now is None:
        return fresh
    t_now = check_number('t_now', t_now)
    old, new = normalized(old_config), normalized(new_config)
    if t_now <= old['start_time']:
        if new['start_time'] < t_now:
            raise ConfigError('start_time', f'cannot be set to {new["start_time"]:g} s, before '
                              f'the current time {t_now:g} s (the reference would jump)')
        return fresh
    changed = [k for k in set(old) | set(new) if old.get(k) != new.get(k)]
    for key in sorted(changed):
        if key not in SPEED_FIELDS and key != 'pauses':
            raise ConfigError(key, f'cannot change while the reference is moving (t = {t_now:g} s'
                              f' > start_time {old["start_time"]:g} s); only speeds, accel '
                              'limits and future pauses can')
    trajectory = current
    if any(k in SPEED_FIELDS for k in changed):
        if new['type'] == 'route':
            trajectory = trajectory.continue_with(
                t_now, new['cruise_speed'], new['max_accel'], new['max_decel'],
                new.get('max_lateral_accel', trajectory.max_lateral_accel),
                new.get('segment_speeds', ()))
        else:
            trajectory = continue_at_speed(trajectory, t_now, new['speed'], new['max_accel'],
                                           new['max_decel'])
    past = [p for p in current.warp.pauses if p.t_start <= t_now]
    past_pairs = [(p.t_start, p.duration_s) for p in past]
    new_pairs = [tuple(float(v) for v in p) for p in new['pauses']]
    new_past = [p for p in new_pairs if p[0] <= t_now]
    if new_past != past_pairs:
        raise ConfigError('pauses', f'pauses that started by t = {t_now:g} s cannot be added, '
                          f'removed or changed (had {past_pairs}, got {new_past})')
    future = [p for p in new_pairs if p[0] > t_now]
    ramp = pause_ramp_s(trajectory.profile.peak_speed, trajectory.max_decel)
    warp_pauses = check_pauses(past + future, current.warp.start_time, ramp)
    result = copy.copy(trajectory)
    result.warp = TimeWarp(current.warp.start_time, warp_pauses)
    return result
