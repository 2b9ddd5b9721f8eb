"""inner_loop as a real process: stamps, outputs per mode, bad input, bad parameters."""
import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from formation_base.qos import STATE_QOS
from formation_base.stamps import ns_to_stamp, stamp_to_ns
from formation_kinematics.steering import steering_angle_from_yaw_rate

pytestmark = pytest.mark.integration
T_NS = 25_000_000


def _inputs(node, spin_until, output_topic, output_type):
    out, states = [], []
    node.create_subscription(output_type, output_topic, out.append, STATE_QOS)
    node.create_subscription(DiagnosticArray, '/r2/cm_state', states.append, STATE_QOS)
    pubs = {'cmd_vel': node.create_publisher(TwistStamped, '/r2/cmd_vel', STATE_QOS),
            'joint_states': node.create_publisher(JointState, '/r2/joint_states', STATE_QOS),
            'odom': node.create_publisher(Odometry, '/r2/odom', STATE_QOS)}
    assert spin_until(node, lambda: all(p.get_subscription_count() >= 1 for p in pubs.values())
                      and node.count_publishers(output_topic) >= 1, 20.0)
    return pubs, out, states


def _publish_step(pubs, k, v_cmd, omega_cmd, wheel_speed, angle, v_odom, names=None,
                  cmd_frame='r2/base_link'):
    stamp = ns_to_stamp(k * T_NS)
    cmd = TwistStamped()
    cmd.header.stamp = stamp
    cmd.header.frame_id = cmd_frame
    cmd.twist.linear.x, cmd.twist.angular.z = v_cmd, omega_cmd
    js = JointState(name=names or ['rear_wheel', 'steering'], position=[0.0, angle],
                    velocity=[wheel_speed, 0.0], effort=[0.0, 0.0])
    js.header.stamp = stamp
    odom = Odometry()
    odom.header.stamp = stamp
    odom.header.frame_id, odom.child_frame_id = 'map', 'r2/base_link'
    odom.twist.twist.linear.x = v_odom
    pubs['cmd_vel'].publish(cmd)
    pubs['joint_states'].publish(js)
    pubs['odom'].publish(odom)


def test_passthrough_forms_the_steering_angle_once_per_stamp(start_node, ros_node, spin_until):
    start_node('cm_dynamics.inner_loop_node', '-r', '__ns:=/r2', '-p', 'mode:=passthrough')
    pubs, out, states = _inputs(ros_node, spin_until, '/r2/cmd_drive', TwistStamped)
    for k in (1, 2):
        _publish_step(pubs, k, 2.0, 0.1, 5.0, 0.05, 2.0)
        assert spin_until(ros_node, lambda: len(out) == k and len(states) == k, 10.0)
    # The inputs of the last answered stamp again (a state the plant publishes again):
    # the same answer again, once per repeated input (3); an older stamp gets nothing.
    _publish_step(pubs, 1, 2.0, 0.1, 5.0, 0.05, 2.0)
    _publish_step(pubs, 2, 2.0, 0.1, 5.0, 0.05, 2.0)
    assert spin_until(ros_node, lambda: len(out) == 5 and len(states) == 5, 10.0)
    _publish_step(pubs, 3, 2.0, 0.1, 5.0, 0.05, 2.0)
    assert spin_until(ros_node, lambda: len(out) == 6 and len(states) == 6, 10.0)
    spin_until(ros_node, lambda: False, 0.3)
    assert [stamp_to_ns(m.header.stamp) for m in out] == [T_NS] + [2 * T_NS] * 4 + [3 * T_NS]
    assert all(m == out[1] for m in out[2:5]) and all(s == states[1] for s in states[2:5])
    assert out[-1].twist.linear.x == 2.0
    assert out[-1].twist.angular.z == pytest.approx(
        steering_angle_from_yaw_rate(2.0, 0.1, 1.9, 0.6), abs=1e-12)   # atan(l w / v)
    assert states[-1].status[0].name == 'r2/speed'


@pytest.mark.parametrize('mode', ['cm_dynamics', 'pid'])
def test_torque_modes_push_towards_the_reference(start_node, ros_node, spin_until, mode):
    start_node('cm_dynamics.inner_loop_node', '-r', '__ns:=/r2', '-p', f'mode:={mode}')
    pubs, out, states = _inputs(ros_node, spin_until, '/r2/cmd_effort', JointState)
    # robot at rest, 2 m/s and a left turn asked: positive drive torque, positive
    # steering torque (REP 103: positive angle turns left)
    _publish_step(pubs, 1, 2.0, 0.2, 0.0, 0.0, 0.0)
    assert spin_until(ros_node, lambda: len(out) == 1 and len(states) == 1, 10.0)
    assert list(out[0].name) == ['rear_wheel', 'steering']
    drive, steer = out[0].effort
    assert drive > 0.0 and steer > 0.0
    assert math.isfinite(drive) and abs(drive) <= 2500.0 and abs(steer) <= 400.0
    values = {kv.key: kv.value for kv in states[-1].status[0].values}
    assert float(values['reference']) == 2.0 and float(values['measured']) == 0.0


def test_bad_joint_states_are_skipped_and_nothing_is_sent(start_node, ros_node, spin_until):
    proc = start_node('cm_dynamics.inner_loop_node', '-r', '__ns:=/r2',
                      '-p', 'mode:=cm_dynamics')
    pubs, out, _ = _inputs(ros_node, spin_until, '/r2/cmd_effort', JointState)
    _publish_step(pubs, 1, 2.0, 0.0, 0.0, 0.0, 0.0, names=['left', 'right'])
    _publish_step(pubs, 2, 2.0, 0.0, float('nan'), 0.0, 0.0)
    _publish_step(pubs, 3, 2.0, 0.0, 0.0, 0.0, float('inf'))
    spin_until(ros_node, lambda: False, 1.0)
    assert out == []
    _publish_step(pubs, 4, 2.0, 0.0, 0.0, 0.0, 0.0)
    assert spin_until(ros_node, lambda: len(out) == 1, 10.0)
    assert stamp_to_ns(out[0].header.stamp) == 4 * T_NS
    text = proc.output()
    assert "refused /r2/joint_states: name must be ['rear_wheel', 'steering']" in text
    assert 'refused /r2/joint_states: velocity[rear_wheel] = nan is not finite' in text
    assert 'refused /r2/odom: twist.linear.x = inf is not finite' in text


def test_wrong_frames_and_far_future_stamps_are_refused(start_node, ros_node, spin_until):
    """A far-future stamp answered would make the node ignore every real stamp up to it
    (and stall a lockstep run): it is refused against the node's sim clock."""
    from rosgraph_msgs.msg import Clock
    from formation_base.qos import CLOCK_QOS
    proc = start_node('cm_dynamics.inner_loop_node', '-r', '__ns:=/r2',
                      '-p', 'mode:=cm_dynamics', '-p', 'use_sim_time:=true')
    pubs, out, _ = _inputs(ros_node, spin_until, '/r2/cmd_effort', JointState)
    clock = ros_node.create_publisher(Clock, '/clock', CLOCK_QOS)

    def at(k):
        clock.publish(Clock(clock=ns_to_stamp(k * T_NS)))
        spin_until(ros_node, lambda: False, 0.2)

    at(1)
    _publish_step(pubs, 1, 2.0, 0.0, 0.0, 0.0, 0.0)
    assert spin_until(ros_node, lambda: len(out) == 1, 10.0)
    at(2)
    _publish_step(pubs, 10 ** 6, 2.0, 0.0, 0.0, 0.0, 0.0)       # 25000 s ahead
    _publish_step(pubs, 2, 2.0, 0.0, 0.0, 0.0, 0.0, cmd_frame='world')
    spin_until(ros_node, lambda: False, 1.0)
    assert len(out) == 1
    for k in (2, 3):   # the real stamps are still answered (step 2's odom and
        at(k)             # joint_states come twice: its answer is sent again for them)
        _publish_step(pubs, k, 2.0, 0.0, 0.0, 0.0, 0.0)
        assert spin_until(ros_node, lambda: {stamp_to_ns(m.header.stamp) for m in out}
                          == {j * T_NS for j in range(1, k + 1)}, 10.0), proc.output()
    text = proc.output()
    assert 'is more than 1 s ahead of this node\'s clock' in text
    assert "refused /r2/cmd_vel: header.frame_id must be 'r2/base_link', got 'world'" in text
    # throttled: the three inputs of the future step, one line each (per topic and rule)
    assert text.count('[future stamp; 1 so far]') == 3


@pytest.mark.parametrize('args, message', [
    (['-p', 'mode:=turbo'], 'mode: must be one of'),
    (['-p', 'mode:=cm_dynamics', '-p', 'speed.q:=-4.0'], 'q'),
    (['-p', 'mode:=pid', '-p', 'speed.u_min:=10.0', '-p', 'speed.u_max:=-10.0'], 'u_min'),
])
def test_bad_parameters_fail_fast(start_node, args, message):
    proc = start_node('cm_dynamics.inner_loop_node', '-r', '__ns:=/r2', *args)
    assert proc.wait(timeout=20.0) == 2
    assert 'invalid configuration' in proc.output() and message in proc.output()
