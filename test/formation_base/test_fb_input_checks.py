"""The pure input checks and the throttled refusal log (no ROS graph)."""
import math

import pytest
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from formation_base.input_checks import (MAX_STAMP_LEAD_NS, Refusal, RefusalLog,
                                         joint_state_problem, odometry_problem,
                                         robot_name_problem, stamp_problem,
                                         twist_stamped_problem)

T = 25_000_000


def odom(**fields):
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = 'map', 'r1/base_link'
    msg.pose.pose.orientation.w = 1.0
    for path, value in fields.items():
        obj = msg
        *head, last = path.split('__')
        for part in head:
            obj = getattr(obj, part)
        setattr(obj, last, value)
    return msg


def test_a_plant_like_odometry_passes():
    assert odometry_problem(odom(), 'map', 'r1/base_link') is None
    q = odom(pose__pose__orientation__z=math.sin(0.3), pose__pose__orientation__w=math.cos(0.3))
    assert odometry_problem(q, 'map', 'r1/base_link') is None


@pytest.mark.parametrize('fields, rule', [
    ({'header__frame_id': 'world'}, 'header.frame_id'),
    ({'child_frame_id': ''}, 'child_frame_id'),
    ({'child_frame_id': 'r2/base_link'}, 'child_frame_id'),
    ({'pose__pose__position__x': math.nan}, 'non-finite'),
    ({'pose__pose__position__z': 1e308}, 'out of range'),
    ({'pose__pose__orientation__w': -math.inf}, 'non-finite'),
    ({'pose__pose__orientation__w': 3.0}, 'out of range'),
    ({'pose__pose__orientation__w': 1.5}, 'orientation'),
    ({'twist__twist__linear__y': math.inf}, 'non-finite'),
    ({'twist__twist__angular__x': -1e308}, 'out of range'),
])
def test_bad_odometry_is_refused_naming_the_rule(fields, rule):
    problem = odometry_problem(odom(**fields), 'map', 'r1/base_link')
    assert problem is not None and problem.rule == rule, problem


def test_twist_stamped():
    msg = TwistStamped()
    msg.header.frame_id = 'r1/base_link'
    msg.twist.linear.x = 2.0
    assert twist_stamped_problem(msg, 'r1/base_link') is None
    assert twist_stamped_problem(msg, 'r2/base_link').rule == 'header.frame_id'
    msg.twist.angular.z = math.nan
    assert 'twist.angular.z = nan' in twist_stamped_problem(msg, 'r1/base_link').detail


def joints(**arrays):
    fields = dict(name=['rear_wheel', 'steering'], position=[0.0, 0.1],
                  velocity=[5.0, 0.0], effort=[100.0, 1.0])
    fields.update(arrays)
    return JointState(**fields)


def test_joint_states():
    assert joint_state_problem(joints(), ('position', 'velocity')) is None
    assert joint_state_problem(joints(name=['steering', 'rear_wheel']), ()) is None
    assert joint_state_problem(joints(effort=[]), ('position', 'velocity')) is None
    for names in ([], ['rear_wheel'], ['steering', 'steering'], ['a', 'b'],
                  ['rear_wheel', 'steering', 'x']):
        assert joint_state_problem(joints(name=names), ()).rule == 'joint names'
    assert joint_state_problem(joints(position=[]), ('position',)).rule == 'array length'
    assert joint_state_problem(joints(velocity=[1.0]), ()).rule == 'array length'
    assert joint_state_problem(joints(effort=[1.0] * 3), ()).rule == 'array length'
    assert joint_state_problem(joints(velocity=[math.nan, 0.0]), ()).rule == 'non-finite'
    assert joint_state_problem(joints(effort=[0.0, -1e308]), ()).rule == 'out of range'


def test_stamps_past_and_far_future():
    now = 40 * T
    assert stamp_problem(now, now, now - T) is None                 # the next step
    assert stamp_problem(now - T, now, now - T) is None             # a repeat: answered again
    assert stamp_problem(now + T, now, now) is None                 # /clock still on its way
    assert stamp_problem(now + MAX_STAMP_LEAD_NS, now, None) is None
    assert stamp_problem(now - 2 * T, now, now - T).rule == 'stale stamp'
    assert stamp_problem(0, now, now - T).rule == 'stale stamp'
    assert stamp_problem(now + MAX_STAMP_LEAD_NS + 1, now, None).rule == 'future stamp'
    assert stamp_problem((2 ** 31 - 1) * 10 ** 9, now, now).rule == 'future stamp'


def test_robot_names():
    assert robot_name_problem('r1', ['r1', 'r2'], 'r2') is None
    for bad in ('', 'r9', 'r2', 'r1 '):
        assert robot_name_problem(bad, ['r1', 'r2'], 'r2').rule == 'robot name'


def test_refusal_log_throttles_per_source_and_rule():
    lines, now = [], [0.0]
    log = RefusalLog(lines.append, period_s=5.0, clock=lambda: now[0])
    nan = Refusal('non-finite', 'x = nan is not finite')
    assert log.refuse('/r1/odom', nan)
    for _ in range(100):
        assert not log.refuse('/r1/odom', nan)
    assert log.refuse('/r1/odom', Refusal('header.frame_id', 'frame'))   # another rule
    assert log.refuse('/r2/odom', nan)                                   # another source
    now[0] = 5.0
    assert log.refuse('/r1/odom', nan)
    assert len(lines) == 4
    assert lines[0] == 'refused /r1/odom: x = nan is not finite [non-finite; 1 so far]'
    assert lines[-1].endswith('[non-finite; 102 so far]')
    assert log.counts[('/r1/odom', 'non-finite')] == 102
