"""leader_planner as a real process: one virtual_odom per odom stamp, parameter checks, exit."""
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from formation_base.qos import CLOCK_QOS
from formation_base.stamps import ns_to_stamp
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from leader_planner.config import make_trajectory

QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
EXE = str(Path(sys.executable).with_name('leader_planner'))
ARGS = ['--ros-args', '-r', '__ns:=/r1', '-p', 'use_sim_time:=true',
        '-p', 'trajectory.type:=circle', '-p', 'trajectory.center:=[0.0, 0.0]',
        '-p', 'trajectory.radius:=20.0', '-p', 'trajectory.speed:=2.0',
        '-p', 'trajectory.start_angle:=0.0', '-p', 'trajectory.max_accel:=1.0',
        '-p', 'start_time:=0.5']
CONFIG = {'type': 'circle', 'center': [0.0, 0.0], 'radius': 20.0, 'speed': 2.0,
          'direction': 1, 'start_angle': 0.0, 'max_accel': 1.0, 'max_decel': 0.5,
          'start_time': 0.5}


def spin_until(node, predicate, timeout=10.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        if predicate():
            return True
    return False


@pytest.fixture
def planner():
    proc = subprocess.Popen([EXE, *ARGS], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=os.environ.copy())
    yield proc
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture
def probe():
    rclpy.init()
    node = Node('lp_probe')
    received = []
    node.create_subscription(Odometry, '/r1/virtual_odom', received.append, QOS)
    pub = node.create_publisher(Odometry, '/r1/odom', QOS)
    # the planner runs on sim time and refuses stamps far ahead of its clock
    node.clock_pub = node.create_publisher(Clock, '/clock', CLOCK_QOS)
    node.clock_ns = 0
    yield node, pub, received
    node.destroy_node()
    rclpy.shutdown()


def odom(stamp_ns):
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.frame_id = 'map'
    msg.child_frame_id = 'r1/base_link'
    msg.pose.pose.orientation.w = 1.0
    return msg


def stamp_ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def exchange(node, pub, received, stamps):
    """Publish odom per stamp, waiting for each answer (lockstep style)."""
    for s in stamps:
        before = len(received)
        if s > node.clock_ns:   # the plant publishes /clock for t before the state for t
            node.clock_ns = s
            node.clock_pub.publish(Clock(clock=ns_to_stamp(s)))
            spin_until(node, lambda: False, timeout=0.1)
        pub.publish(odom(s))
        spin_until(node, lambda: len(received) > before, timeout=3.0)
    spin_until(node, lambda: False, timeout=0.3)   # catch any extra answers


def test_one_reference_per_stamp_and_parameter_checks(planner, probe):
    node, pub, received = probe
    assert spin_until(node, lambda: pub.get_subscription_count() > 0
                      and node.count_publishers('/r1/virtual_odom') > 0, timeout=20.0), \
        'leader_planner did not come up'
    stamps = [0, 25_000_000, 3_000_000_001, 3_000_000_001, 2_000_000_000, 12_345_678_901]
    exchange(node, pub, received, stamps)
    # the repeated last stamp gets the very same answer again, the older one none
    assert [stamp_ns(m) for m in received] == [0, 25_000_000, 3_000_000_001, 3_000_000_001,
                                               12_345_678_901]
    assert received[2] == received[3]
    expected = make_trajectory(CONFIG)
    for msg in received:
        ref = expected.state(stamp_ns(msg) * 1e-9)
        pose, twist = msg.pose.pose, msg.twist.twist
        assert msg.header.frame_id == 'map' and msg.child_frame_id == 'r1/virtual'
        assert (pose.position.x, pose.position.y) == pytest.approx((ref.x, ref.y), abs=1e-9)
        assert 2 * math.atan2(pose.orientation.z, pose.orientation.w) == \
            pytest.approx(ref.theta, abs=1e-9)
        assert (twist.linear.x, twist.angular.z) == pytest.approx((ref.v, ref.omega), abs=1e-12)
    assert received[0].pose.pose.position.x == pytest.approx(20.0)   # standing at start
    assert received[-1].twist.twist.linear.x == pytest.approx(2.0)

    client = AsyncParameterClient(node, '/r1/leader_planner')
    assert client.wait_for_services(timeout_sec=10.0)

    def set_params(params):
        future = client.set_parameters(params)
        assert spin_until(node, future.done, timeout=10.0)
        return future.result().results

    (bad,) = set_params([Parameter('trajectory.radius', value=1.0)])
    assert not bad.successful
    assert bad.reason.startswith('trajectory.radius: must be >= 3.4')
    (moving,) = set_params([Parameter('trajectory.radius', value=30.0)])
    assert not moving.successful
    assert moving.reason.startswith(
        'trajectory.radius: cannot change while the reference is moving')
    (bad_speed,) = set_params([Parameter('trajectory.speed', value=float('nan'))])
    assert not bad_speed.successful   # rclpy's range check answers first, naming the range
    assert bad_speed.reason.startswith(
        'Parameter trajectory.speed out of range Min: 0.0, Max: 20.0')
    (bad_type,) = set_params([Parameter('trajectory.speed', value='fast')])
    assert not bad_type.successful
    assert bad_type.reason == "trajectory.speed: must be a number, got 'fast' (str)"
    (bad_pauses,) = set_params([Parameter('pauses', value=[20.0])])
    assert not bad_pauses.successful
    assert 'pauses: flat list must have an even length' in bad_pauses.reason
    (other_type,) = set_params([Parameter('trajectory.waypoints', value=[0.0, 0.0, 0.0, 0.0])])
    assert not other_type.successful
    assert other_type.reason.startswith('trajectory.waypoints: points 0 and 1 coincide')
    (ok,) = set_params([Parameter('trajectory.speed', value=3)])   # an integer, as users type
    assert ok.successful, ok.reason

    received.clear()
    exchange(node, pub, received, [20_000_000_000])
    (after,) = received
    continued = make_trajectory(CONFIG)
    from leader_planner.config import rebuild_trajectory
    continued = rebuild_trajectory(continued, CONFIG, dict(CONFIG, speed=3), 12.345678901)
    assert after.twist.twist.linear.x == pytest.approx(continued.state(20.0).v, abs=1e-12)
    assert after.twist.twist.linear.x == pytest.approx(3.0)
    assert after.pose.pose.position.x == pytest.approx(continued.state(20.0).x, abs=1e-9)


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_exits_cleanly_on_signal(sig):
    proc = subprocess.Popen([EXE, *ARGS], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    try:
        deadline = time.monotonic() + 20.0
        line = ''
        while 'reference ready' not in line and time.monotonic() < deadline:
            line = proc.stdout.readline()
        assert 'reference ready' in line
        proc.send_signal(sig)
        code = proc.wait(timeout=10)
        assert code == 0, proc.stdout.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_invalid_start_parameters_exit_with_reason():
    result = subprocess.run([EXE, '--ros-args', '-r', '__ns:=/r1', '-p',
                             'trajectory.radius:=1.0'], capture_output=True, text=True, timeout=30)
    assert result.returncode == 2
    assert 'invalid configuration' in result.stderr
    assert 'trajectory.radius: must be >= 3.4' in result.stderr
