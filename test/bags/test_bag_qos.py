"""QoS <-> rosbag2 YAML dicts: round trips, old integer spelling, infinite durations, errors."""
import pytest
from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)

from sim_bridge.bag import qos

from bag_helpers import RELIABLE


def test_rclpy_round_trip_keeps_every_policy():
    profile = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=7,
                         reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         deadline=Duration(seconds=1, nanoseconds=5),
                         lifespan=Duration(nanoseconds=qos.INFINITE_NS),
                         liveliness=LivelinessPolicy.MANUAL_BY_TOPIC,
                         liveliness_lease_duration=Duration(seconds=3))
    d = qos.from_rclpy(profile)
    assert d == {'history': 'keep_last', 'depth': 7, 'reliability': 'best_effort',
                 'durability': 'transient_local', 'deadline': {'sec': 1, 'nsec': 5},
                 'lifespan': {'sec': 9223372036, 'nsec': 854775807},
                 'liveliness': 'manual_by_topic',
                 'liveliness_lease_duration': {'sec': 3, 'nsec': 0},
                 'avoid_ros_namespace_conventions': False}
    back = qos.to_rclpy(d)
    assert back == profile


def test_integer_spelling_of_older_bags_and_dds_infinite():
    old = dict(RELIABLE, history=1, reliability=2, durability=1, liveliness=1,
               deadline={'sec': 2147483647, 'nsec': 4294967295})
    d = qos.normalize(old)
    assert (d['history'], d['reliability'], d['durability'], d['liveliness']) == (
        'keep_last', 'best_effort', 'transient_local', 'automatic')
    assert d['deadline'] == {'sec': 9223372036, 'nsec': 854775807}


def test_yaml_string_round_trip():
    text = qos.profiles_to_yaml([RELIABLE, dict(RELIABLE, reliability='best_effort')])
    assert qos.profiles_from_yaml(text)[1]['reliability'] == 'best_effort'
    assert qos.profiles_from_yaml('') == []


@pytest.mark.parametrize('key,value', [('reliability', 'sometimes'), ('history', 9),
                                       ('depth', -1), ('depth', 1.5), ('deadline', {'sec': 1}),
                                       ('deadline', {'sec': -1, 'nsec': 0}),
                                       ('durability', True)])
def test_bad_values_name_the_policy(key, value):
    with pytest.raises(ValueError) as err:
        qos.normalize(dict(RELIABLE, **{key: value}))
    assert key in str(err.value) or 'duration' in str(err.value)


def test_missing_key_rejected():
    bad = dict(RELIABLE)
    del bad['durability']
    with pytest.raises(ValueError, match='durability'):
        qos.normalize(bad)


def test_subscription_adapts_to_publishers():
    be = dict(RELIABLE, reliability='best_effort')
    tl = dict(RELIABLE, durability='transient_local')
    assert qos.subscription_profile([RELIABLE, RELIABLE], 100)['reliability'] == 'reliable'
    assert qos.subscription_profile([RELIABLE, be], 100)['reliability'] == 'best_effort'
    assert qos.subscription_profile([tl, tl], 100)['durability'] == 'transient_local'
    assert qos.subscription_profile([tl, RELIABLE], 100)['durability'] == 'volatile'
    assert qos.subscription_profile([], 5)['depth'] == 5


def test_playback_profile_replaces_discovery_unknowns():
    discovered = dict(RELIABLE, history='unknown', depth=0)
    p = qos.playback_profile([discovered], default_depth=321)
    assert (p['history'], p['depth'], p['reliability']) == ('keep_last', 321, 'reliable')
