"""Unit tests of ros_conversions: RobotState -> Odometry / JointState, command checks."""
import math
from types import SimpleNamespace

import pybullet
import pytest
from hypothesis import given, strategies as st
from geometry_msgs.msg import TwistStamped
from sensor_msgs.msg import JointState

from sim_bridge.plant import conversions as rc
from sim_bridge.plant.config import CommandBounds

BOUNDS = CommandBounds(max_drive_torque=40000.0, max_steering_torque=4000.0, max_speed=50.0,
                       max_steering_angle=1.5)
STATE = SimpleNamespace(x=1.5, y=-2.25, z=0.4, roll=0.01, pitch=-0.02, yaw=2.5, v=3.0,
                        yaw_rate=0.2, lateral_speed=-0.05, wheel_angle=12.0, wheel_speed=7.5,
                        steering_angle=0.1, steering_rate=-0.3, drive_torque=1500.0,
                        steering_torque=-20.0, load_mass=1995.0)
angles = st.floats(min_value=-3.0, max_value=3.0)


@given(angles, st.floats(min_value=-1.4, max_value=1.4), angles)
def test_quaternion_matches_pybullet(roll, pitch, yaw):
    ours = rc.quaternion_from_rpy(roll, pitch, yaw)
    ref = pybullet.getQuaternionFromEuler([roll, pitch, yaw])
    sign = 1.0 if sum(a * b for a, b in zip(ours, ref)) >= 0.0 else -1.0
    assert ours == pytest.approx([sign * r for r in ref], abs=1e-6)
    assert sum(q * q for q in ours) == pytest.approx(1.0)


def test_odometry_fields():
    msg = rc.odometry_from_state('r2', STATE, 1_525_000_000)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1, 525_000_000)
    assert msg.header.frame_id == 'map' and msg.child_frame_id == 'r2/base_link'
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    assert (p.x, p.y, p.z) == (1.5, -2.25, 0.4)
    yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    assert yaw == pytest.approx(2.5)
    t = msg.twist.twist
    assert (t.linear.x, t.linear.y, t.angular.z) == (3.0, -0.05, 0.2)


def test_joint_state_fields():
    msg = rc.joint_state_from_state(STATE, 25_000_000)
    assert list(msg.name) == ['rear_wheel', 'steering']
    assert list(msg.position) == [12.0, 0.1]
    assert list(msg.velocity) == [7.5, -0.3]
    assert list(msg.effort) == [1500.0, -20.0]
    assert msg.header.stamp.nanosec == 25_000_000


def effort(names, values, stamp_ns=50_000_000):
    msg = JointState(name=names, effort=values)
    msg.header.stamp = rc.ns_to_time(stamp_ns)
    return msg


def test_effort_command_by_name_any_order():
    stamp, cmd = rc.effort_command_from_joint_state(
        'r1', effort(['steering', 'rear_wheel'], [10.0, 2000.0]), BOUNDS)
    assert stamp == 50_000_000 and cmd == rc.EffortCommand(2000.0, 10.0)


@pytest.mark.parametrize('names, values, text', [
    (['rear_wheel', 'steering'], [math.nan, 0.0], 'drive torque = nan is not finite'),
    (['rear_wheel', 'steering'], [0.0, -math.inf], 'steering torque = -inf is not finite'),
    (['rear_wheel', 'steering'], [40000.1, 0.0], 'outside [-40000.0, 40000.0]'),
    (['rear_wheel', 'steering'], [1.0], 'must have 2 entries, got 1'),
    (['rear_wheel', 'steering'], [1.0, 2.0, 3.0], 'must have 2 entries, got 3'),
    (['rear_wheel'], [1.0], "name must be ['rear_wheel', 'steering']"),
    (['rear_wheel', 'rear_wheel'], [1.0, 2.0], 'name must be'),
    ([], [1.0, 2.0], 'name must be'),
])
def test_bad_effort_commands(names, values, text):
    with pytest.raises(rc.CommandError) as info:
        rc.effort_command_from_joint_state('r1', effort(names, values), BOUNDS)
    assert text in str(info.value) and str(info.value).startswith('r1: ')


def drive(speed, angle):
    msg = TwistStamped()
    msg.header.stamp = rc.ns_to_time(75_000_000)
    msg.twist.linear.x, msg.twist.angular.z = speed, angle
    return msg


def test_drive_command_and_refusals():
    assert rc.drive_command_from_twist('r2', drive(2.0, -0.3), BOUNDS) == \
        (75_000_000, rc.DriveCommand(2.0, -0.3))
    for speed, angle, text in ((math.nan, 0.0, 'speed = nan'), (0.0, math.inf, 'angle = inf'),
                               (51.0, 0.0, 'speed = 51.0 is outside'),
                               (1.0, -1.6, 'steering angle = -1.6 is outside')):
        with pytest.raises(rc.CommandError, match='r2: ') as info:
            rc.drive_command_from_twist('r2', drive(speed, angle), BOUNDS)
        assert text in str(info.value)


def test_error_keys_separate_kinds_of_fault():
    keys = set()
    for values in ([math.nan, 0.0], [1e9, 0.0], [0.0, math.nan]):
        with pytest.raises(rc.CommandError) as info:
            rc.effort_command_from_joint_state('r1', effort(['rear_wheel', 'steering'], values),
                                               BOUNDS)
        keys.add(info.value.key)
    assert keys == {('r1', 'drive torque', 'finite'), ('r1', 'drive torque', 'range'),
                    ('r1', 'steering torque', 'finite')}
