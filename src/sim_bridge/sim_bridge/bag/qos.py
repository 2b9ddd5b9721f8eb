"""QoS profiles <-> rosbag2 YAML dicts (metadata.yaml v9 / MCAP offered_qos_profiles).

Jazzy writes policies as rmw's names ('reliable', 'keep_last', ...) and durations as
{sec, nsec}; older bags (version <= 8) use the rmw enum integers. Both are read. Pure
Python: the rclpy conversion lives in ``to_rclpy`` / ``from_rclpy``, imported lazily.
"""
import yaml

# rmw enum values (rmw/types.h), identical to rclpy's QoS*Policy values.
HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
               4: 'best_available'}
DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
              4: 'best_available'}
LIVELINESS = {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown',
              5: 'best_available'}
POLICIES = {'history': HISTORY, 'reliability': RELIABILITY, 'durability': DURABILITY,
            'liveliness': LIVELINESS}
DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')
INFINITE_NS = 9223372036854775807          # RMW_DURATION_INFINITE [ns]
_DDS_INFINITE = (2147483647, 4294967295)   # DDS infinite {sec, nsec} some rmws report
NS_PER_S = 1_000_000_000


def duration_to_dict(nanoseconds):
    """[ns] -> {'sec', 'nsec'} as rosbag2 writes rmw_time_t."""
    if not isinstance(nanoseconds, int) or isinstance(nanoseconds, bool) or nanoseconds < 0:
        raise ValueError(f'QoS duration must be a non-negative int [ns], got {nanoseconds!r}')
    return {'sec': nanoseconds // NS_PER_S, 'nsec': nanoseconds % NS_PER_S}


def duration_from_dict(value):
    """{'sec', 'nsec'} -> [ns]; the DDS 'infinite' spelling maps to RMW infinite."""
    if not isinstance(value, dict) or not {'sec', 'nsec'} <= value.keys():
        raise ValueError(f'QoS duration must be a mapping with sec and nsec, got {value!r}')
    sec, nsec = value['sec'], value['nsec']
    if (sec, nsec) == _DDS_INFINITE:
        return INFINITE_NS
    if not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in (sec, nsec)):
        raise ValueError(f'QoS duration sec/nsec must be non-negative ints, got {value!r}')
    return min(sec * NS_PER_S + nsec, INFINITE_NS)


def _policy_name(key, value):
    names = POLICIES[key]
    if isinstance(value, bool):
        raise ValueError(f'QoS {key} must be a name or rmw enum int, got {value!r}')
    if isinstance(value, int):
        if value not in names:
            raise ValueError(f'QoS {key} enum value {value} is not one of {sorted(names)}')
        return names[value]
    if isinstance(value, str) and value.lower() in names.values():
        return value.lower()
    raise ValueError(f'QoS {key} {value!r} is not one of {sorted(names.values())}')


def normalize(profile):
    """Validate a QoS dict (names or ints) and return it in Jazzy's spelling."""
    if not isinstance(profile, dict):
        raise ValueError(f'QoS profile must be a mapping, got {profile!r}')
    out = {}
    for key in ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
                'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions'):
        if key not in profile:
            raise ValueError(f'QoS profile lacks {key!r}: {profile!r}')
        value = profile[key]
        if key in POLICIES:
            out[key] = _policy_name(key, value)
        elif key in DURATIONS:
            out[key] = duration_to_dict(duration_from_dict(value))
        elif key == 'depth':
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise ValueError(f'QoS depth must be a non-negative int, got {value!r}')
            out[key] = value
        else:
            out[key] = bool(value)
    return out


def profiles_to_yaml(profiles):
    """List of QoS dicts -> the YAML string stored in MCAP channel metadata."""
    return yaml.safe_dump([normalize(p) for p in profiles], sort_keys=False)


def profiles_from_yaml(text):
    """Channel-metadata / pre-v9 metadata.yaml string -> list of QoS dicts ('' -> [])."""
    if not text:
        return []
    loaded = yaml.safe_load(text)
    if loaded is None:
        return []
    if not isinstance(loaded, list):
        raise ValueError(f'offered_qos_profiles must be a YAML list, got {text!r}')
    return [normalize(p) for p in loaded]


def from_rclpy(qos):
    """rclpy QoSProfile -> QoS dict."""
    return normalize({
        'history': int(qos.history), 'depth': int(qos.depth),
        'reliability': int(qos.reliability), 'durability': int(qos.durability),
        'deadline': duration_to_dict(qos.deadline.nanoseconds),
        'lifespan': duration_to_dict(qos.lifespan.nanoseconds),
        'liveliness': int(qos.liveliness),
        'liveliness_lease_duration': duration_to_dict(
            qos.liveliness_lease_duration.nanoseconds),
        'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions),
    })


def _enum_value(key, name):
    return next(k for k, v in POLICIES[key].items() if v == name)


def to_rclpy(profile):
    """QoS dict -> rclpy QoSProfile ('unknown' policies fall back to system default)."""
    from rclpy.duration import Duration
    from rclpy.qos import (QoSDurabilityPolicy, QoSHistoryPolicy, QoSLivelinessPolicy,
                           QoSProfile, QoSReliabilityPolicy)
    p = normalize(profile)

    def policy(enum, key):
        name = p[key]
        return enum.SYSTEM_DEFAULT if name == 'unknown' else enum(_enum_value(key, name))

    history = policy(QoSHistoryPolicy, 'history')
    depth = p['depth'] if p['depth'] > 0 else 10
    return QoSProfile(
        history=history, depth=depth,
        reliability=policy(QoSReliabilityPolicy, 'reliability'),
        durability=policy(QoSDurabilityPolicy, 'durability'),
        deadline=Duration(nanoseconds=duration_from_dict(p['deadline'])),
        lifespan=Duration(nanoseconds=duration_from_dict(p['lifespan'])),
        liveliness=policy(QoSLivelinessPolicy, 'liveliness'),
        liveliness_lease_duration=Duration(
            nanoseconds=duration_from_dict(p['liveliness_lease_duration'])),
        avoid_ros_namespace_conventions=p['avoid_ros_namespace_conventions'])


def subscription_profile(offered, depth):
    """A QoS dict compatible with every offered profile, with a deep keep-last queue.

    Reliable only if all publishers are reliable, transient_local only if all are
    (rosbag2's adaptation rule); [] (no publisher known) gives reliable, volatile.
    """
    offered = [normalize(p) for p in offered]
    reliable = all(p['reliability'] == 'reliable' for p in offered)
    transient = bool(offered) and all(p['durability'] == 'transient_local' for p in offered)
    return normalize({
        'history': 'keep_last', 'depth': depth,
        'reliability': 'reliable' if reliable else 'best_effort',
        'durability': 'transient_local' if transient else 'volatile',
        'deadline': {'sec': 0, 'nsec': 0}, 'lifespan': {'sec': 0, 'nsec': 0},
        'liveliness': 'system_default', 'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
        'avoid_ros_namespace_conventions': False})


def playback_profile(offered, default_depth=1000):
    """The publisher QoS dict for playback: the first recorded profile.

    Discovery reports history 'unknown' and depth 0 (not on the wire): those become
    keep-last ``default_depth``; no recorded profile gives reliable, volatile, ``default_depth``.
    """
    if offered:
        profile = dict(normalize(offered[0]))
        if profile['history'] in ('unknown', 'system_default'):
            profile['history'] = 'keep_last'
        if profile['history'] == 'keep_last' and profile['depth'] == 0:
            profile['depth'] = default_depth
        return profile
    return subscription_profile([], default_depth)
