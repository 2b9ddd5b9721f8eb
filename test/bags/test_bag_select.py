"""Topic selection (rosbag2's union of list and regex, minus exclude) and remap parsing."""
import pytest

from sim_bridge.bag.select import compile_regex, parse_remaps, topic_selected


def test_all_topics_when_nothing_given_but_not_hidden():
    assert topic_selected('/r1/odom')
    assert not topic_selected('/_hidden/x')


def test_list_and_include_are_a_union_then_exclude():
    inc, exc = compile_regex('include_regex', '^/r2/'), compile_regex('exclude_regex', 'cmd')
    topics = ['/clock', '/r1/cmd_vel']
    assert topic_selected('/clock', topics, inc, exc)
    assert topic_selected('/r2/odom', topics, inc, exc)
    assert not topic_selected('/r1/odom', topics, inc, exc)
    assert not topic_selected('/r2/cmd_vel', topics, inc, exc)
    assert not topic_selected('/r1/cmd_vel', topics, inc, exc)


def test_bad_regex_names_parameter():
    with pytest.raises(ValueError, match='include_regex'):
        compile_regex('include_regex', '([')


def test_remaps():
    assert parse_remaps(['/a:=/b', '/r1/odom:=/x/odom']) == {'/a': '/b', '/r1/odom': '/x/odom'}
    for bad in ['/a=/b', 'a:=/b', '/a:=/b:=/c', '/a:=', 5]:
        with pytest.raises(ValueError, match='remap rule'):
            parse_remaps([bad])
