"""virtual_robot and kinematic_controller as real processes: stamps, outputs, switching."""
import math

import pytest
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry

from formation_kinematics.controller import KinematicGains, formation_error, kinematic_control
from formation_kinematics.formation_cli import FormationClient
from formation_base.planar import PlanarState
from formation_base.messages import odometry_from_planar_state, planar_state_from_odometry
from formation_base.qos import OUTPUT_QOS, STATE_QOS
from formation_base.stamps import ns_to_stamp, stamp_to_ns
from formation_kinematics.virtual_robot import paper_virtual_robot

pytestmark = pytest.mark.integration
T_NS = 25_000_000  # 0.025 s
LATCHED_PROBE = OUTPUT_QOS      # reliable, transient-local, deep


def _follower_nodes(start_node, variant='paper'):
    common = ['-r', '__ns:=/r2', '-p', 'robots:=[r1, r2, r3]']
    vr = start_node('formation_kinematics.virtual_robot_node', *common,
                    '-p', f'variant:={variant}', '-p', 'rho:=5.0', '-p', 'phi:=0.0')
    kc = start_node('formation_kinematics.kinematic_controller_node', *common)
    return vr, kc


def _collect(node, topic, kind):
    """Every message of a node's output (transient-local: an output published before this
    reader matched still arrives; CI once lost the first virtual_odom that way)."""
    got = []
    node.create_subscription(kind, topic, got.append, LATCHED_PROBE)
    return got


def _without_repeats(messages):
    """The messages with each run of equal consecutive ones counted once."""
    return [m for i, m in enumerate(messages) if i == 0 or m != messages[i - 1]]


def test_one_output_per_stamp_matching_the_math(start_node, ros_node, spin_until):
    _follower_nodes(start_node)
    virtual_out = _collect(ros_node, '/r2/virtual_odom', Odometry)
    cmd_out = _collect(ros_node, '/r2/cmd_vel', TwistStamped)
    err_out = _collect(ros_node, '/r2/formation_error', Vector3Stamped)
    leader_pub = ros_node.create_publisher(Odometry, '/r1/odom', STATE_QOS)
    robot_pub = ros_node.create_publisher(Odometry, '/r2/odom', STATE_QOS)
    assert spin_until(ros_node, lambda: leader_pub.get_subscription_count() >= 1
                      and robot_pub.get_subscription_count() >= 1
                      and ros_node.count_publishers('/r2/virtual_odom') >= 1
                      and ros_node.count_subscribers('/r2/virtual_odom') >= 2, 20.0)
    spin_until(ros_node, lambda: False, 0.5)   # the graph is seen before the match completes

    leader = PlanarState(x=20.0, y=0.0, theta=math.pi / 2, v=2.0, omega=0.1)
    robot = PlanarState(x=25.0, y=-10.0, theta=math.pi / 2, v=0.0, omega=0.0)
    stamps = [k * T_NS for k in range(1, 6)]
    repeats = 0
    for k, ns in enumerate(stamps):
        stamp = ns_to_stamp(ns)
        leader_pub.publish(odometry_from_planar_state(leader, stamp, child_frame_id='r1/base_link'))
        robot_pub.publish(odometry_from_planar_state(robot, stamp, child_frame_id='r2/base_link'))
        assert spin_until(ros_node, lambda: len(cmd_out) == k + 1 + repeats, 10.0)
        if k == 2:
            # The plant publishing that state again (it waits for a lost answer): each
            # node sends its answer again, once per repeated input; an older stamp
            # gets nothing.
            for old in (stamps[1], ns):
                leader_pub.publish(odometry_from_planar_state(leader, ns_to_stamp(old),
                                                           child_frame_id='r1/base_link'))
                robot_pub.publish(odometry_from_planar_state(robot, ns_to_stamp(old),
                                                          child_frame_id='r2/base_link'))
            repeats = 2   # the kinematic controller: one per repeated input
            assert spin_until(ros_node, lambda: len(cmd_out) == k + 1 + repeats, 10.0)
    spin_until(ros_node, lambda: False, 0.5)   # nothing more may come

    def stamps_of(messages):
        return [stamp_to_ns(m.header.stamp) for m in messages]
    assert stamps_of(virtual_out) == stamps[:3] + [stamps[2]] + stamps[3:]
    assert stamps_of(cmd_out) == stamps[:3] + [stamps[2]] * 2 + stamps[3:]
    assert stamps_of(err_out) == stamps[:3] + [stamps[2]] * 2 + stamps[3:]
    # ... and the repeats are the very same messages
    for out in (virtual_out, cmd_out, err_out):
        assert stamps_of(_without_repeats(out)) == stamps
    virtual = paper_virtual_robot(leader, 5.0, 0.0)
    got_virtual = planar_state_from_odometry(virtual_out[-1])
    assert got_virtual.x == pytest.approx(virtual.x, abs=1e-9)
    assert got_virtual.y == pytest.approx(virtual.y, abs=1e-9)
    error = formation_error(robot, virtual)
    assert error == pytest.approx([5.0, 5.0, 0.0], abs=1e-9)   # sim 1's initial error
    v, omega = kinematic_control(error, virtual.v, virtual.omega, KinematicGains(1.0, 0.5, 1.0))
    assert cmd_out[-1].twist.linear.x == pytest.approx(min(v, 6.0))
    assert cmd_out[-1].twist.angular.z == pytest.approx(omega)
    e = err_out[-1].vector
    assert (e.x, e.y, e.z) == pytest.approx(tuple(error), abs=1e-9)


def test_formation_switch_through_parameter_service(start_node, ros_node, spin_until):
    vr, _ = _follower_nodes(start_node)
    client = FormationClient(ros_node, timeout=15.0)

    ok = client.switch('r2', {'rho': 7.0, 'phi': -math.pi / 2})
    assert ok.ok, ok.reason
    assert client.get('r2') == {'leader': 'r1', 'rho': 7.0, 'phi': pytest.approx(-math.pi / 2)}

    refused = {
        'negative rho': ({'rho': -1.0}, 'rho'),
        'NaN rho': ({'rho': float('nan')}, 'rho'),
        'infinite phi': ({'phi': float('inf')}, 'phi'),
        'unknown leader': ({'leader': 'r9'}, 'unknown robot'),
        'self as leader': ({'leader': 'r2'}, 'cannot follow itself'),
        'atomic: good rho, bad phi': ({'rho': 3.0, 'phi': float('nan')}, 'phi'),
    }
    for what, (changes, reason) in refused.items():
        result = client.switch('r2', changes)
        assert not result.ok, what
        assert reason in result.reason, (what, result.reason)
        assert client.get('r2') == {'leader': 'r1', 'rho': 7.0,
                                    'phi': pytest.approx(-math.pi / 2)}, what

    # What a person typing `5` sends: an INTEGER for a double parameter.
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    cli = ros_node.create_client(SetParameters, '/r2/virtual_robot/set_parameters')
    assert cli.wait_for_service(timeout_sec=10.0)
    req = SetParameters.Request(parameters=[Parameter(name='rho', value=ParameterValue(
        type=ParameterType.PARAMETER_INTEGER, integer_value=5))])
    future = cli.call_async(req)
    assert spin_until(ros_node, future.done, 10.0)
    assert future.result().results[0].successful, future.result().results[0].reason
    assert client.get('r2')['rho'] == 5.0
    req = SetParameters.Request(parameters=[Parameter(name='rho', value=ParameterValue(
        type=ParameterType.PARAMETER_STRING, string_value='five'))])
    future = cli.call_async(req)
    assert spin_until(ros_node, future.done, 10.0)
    assert not future.result().results[0].successful
    assert client.get('r2')['rho'] == 5.0
    assert vr.alive()


def test_leader_cycle_is_refused(start_node, ros_node, spin_until):
    common = ['-p', 'robots:=[r1, r2, r3]']
    start_node('formation_kinematics.virtual_robot_node', '-r', '__ns:=/r2', *common,
               '-p', 'leader:=r3', name='vr2')
    start_node('formation_kinematics.virtual_robot_node', '-r', '__ns:=/r3', *common,
               '-p', 'leader:=r1', name='vr3')
    client = FormationClient(ros_node, timeout=15.0)
    client.get('r2')
    client.get('r3')
    # r2 follows r3; r3 following r2 would close a loop (r3 -> r2 -> r3).
    result = None
    for _ in range(50):   # the latched leader topics need a moment to be discovered
        result = client.switch('r3', {'leader': 'r2'})
        if not result.ok:
            break
        client.switch('r3', {'leader': 'r1'})
        spin_until(ros_node, lambda: False, 0.1)
    assert not result.ok
    assert 'cycle' in result.reason and 'r3 -> r2 -> r3' in result.reason
    assert client.get('r3')['leader'] == 'r1'


def test_bad_start_parameter_fails_fast_with_reason(start_node):
    proc = start_node('formation_kinematics.virtual_robot_node', '-r', '__ns:=/r2',
                      '-p', 'rho:=-1.0')
    assert proc.wait(timeout=20.0) == 2
    assert 'rho' in proc.output() and 'invalid configuration' in proc.output()
    proc = start_node('formation_kinematics.virtual_robot_node', '-r', '__ns:=/r2',
                      '-p', 'leader:=r2')
    assert proc.wait(timeout=20.0) == 2
    assert 'cannot follow itself' in proc.output()


@pytest.mark.parametrize('sig', ['SIGINT', 'SIGTERM'])
def test_clean_exit_on_signals(start_node, ros_node, spin_until, sig):
    import signal
    vr, kc = _follower_nodes(start_node)
    assert spin_until(ros_node, lambda: ros_node.count_publishers('/r2/cmd_vel') >= 1
                      and ros_node.count_publishers('/r2/virtual_odom') >= 1, 20.0)
    assert vr.stop(getattr(signal, sig)) == 0, vr.output()
    assert kc.stop(getattr(signal, sig)) == 0, kc.output()


def test_exact_switch_naming_the_same_leader_stays_smooth(start_node, ros_node, spin_until):
    _follower_nodes(start_node, variant='exact')
    virtual_out = _collect(ros_node, '/r2/virtual_odom', Odometry)
    leader_pub = ros_node.create_publisher(Odometry, '/r1/odom', STATE_QOS)
    assert spin_until(ros_node, lambda: leader_pub.get_subscription_count() >= 1, 20.0)
    client = FormationClient(ros_node, timeout=15.0)

    def step(k):
        leader = PlanarState(x=2.0 * k * 0.025, y=0.0, theta=0.0, v=2.0, omega=0.0)
        leader_pub.publish(odometry_from_planar_state(leader, ns_to_stamp(k * T_NS),
                                                      child_frame_id='r1/base_link'))
        assert spin_until(ros_node, lambda: len(virtual_out) == k, 10.0)

    for k in range(1, 5):
        step(k)
    # a named formation names the leader too: that must not turn the switch into a step
    assert client.switch('r2', {'leader': 'r1', 'rho': 7.0, 'phi': 0.0}).ok
    for k in range(5, 9):
        step(k)
    xs = [planar_state_from_odometry(m).x for m in virtual_out]
    jumps = [b - a for a, b in zip(xs, xs[1:])]
    assert xs[3] == pytest.approx(0.2 - 5.0)                 # 5 m behind before the switch
    assert max(abs(j - 0.05) for j in jumps) < 0.01          # 2 m/s x 25 ms, no 2 m step


def test_an_answer_lost_on_the_way_arrives_when_the_state_is_repeated(start_node, ros_node,
                                                                      spin_until):
    """The lockstep start-up fault seen in CI: the virtual robot answered t_0 before the
    kinematic controller read virtual_odom, so the controller never answered t_0. The
    plant, waiting, publishes t_0 again; the virtual robot sends its answer again and
    the controller answers, once."""
    common = ['-r', '__ns:=/r2', '-p', 'robots:=[r1, r2, r3]']
    start_node('formation_kinematics.virtual_robot_node', *common, '-p', 'rho:=5.0',
               '-p', 'phi:=0.0')
    virtual_out = _collect(ros_node, '/r2/virtual_odom', Odometry)
    # Transient-local: this probe gets the controller's answer even if its own reader
    # matches the controller (started below) late; the loss under test is elsewhere.
    cmd_out = []
    ros_node.create_subscription(TwistStamped, '/r2/cmd_vel', cmd_out.append, LATCHED_PROBE)
    leader_pub = ros_node.create_publisher(Odometry, '/r1/odom', STATE_QOS)
    robot_pub = ros_node.create_publisher(Odometry, '/r2/odom', STATE_QOS)
    assert spin_until(ros_node, lambda: leader_pub.get_subscription_count() >= 1
                      and ros_node.count_publishers('/r2/virtual_odom') >= 1, 20.0)
    spin_until(ros_node, lambda: False, 0.5)   # the graph is seen before the match completes
    leader = PlanarState(x=20.0, y=0.0, theta=math.pi / 2, v=2.0, omega=0.1)
    robot = PlanarState(x=25.0, y=-10.0, theta=math.pi / 2, v=0.0, omega=0.0)
    t0 = ns_to_stamp(0)
    leader_pub.publish(odometry_from_planar_state(leader, t0, child_frame_id='r1/base_link'))
    assert spin_until(ros_node, lambda: len(virtual_out) == 1, 10.0)   # answered, unheard

    start_node('formation_kinematics.kinematic_controller_node', *common)
    assert spin_until(ros_node, lambda: robot_pub.get_subscription_count() >= 1
                      and ros_node.count_subscribers('/r2/virtual_odom') >= 2
                      and ros_node.count_publishers('/r2/cmd_vel') >= 1, 20.0)
    spin_until(ros_node, lambda: False, 0.5)   # the graph is seen before the match completes
    robot_pub.publish(odometry_from_planar_state(robot, t0, child_frame_id='r2/base_link'))
    spin_until(ros_node, lambda: False, 0.5)
    assert cmd_out == []                       # virtual_odom of t_0 was lost to it

    # The plant's repeat, every second until answered (as the plant does, every
    # lockstep_timeout): a repeat can itself meet a link still matching.
    for _ in range(15):
        leader_pub.publish(odometry_from_planar_state(leader, t0, child_frame_id='r1/base_link'))
        if spin_until(ros_node, lambda: len(cmd_out) >= 1, 1.0):
            break
    spin_until(ros_node, lambda: False, 0.3)
    assert cmd_out, 'the repeated state did not reach the kinematic controller'
    # One answer, for t_0 (repeats of it are the very same message).
    assert stamp_to_ns(cmd_out[0].header.stamp) == 0
    assert all(m == cmd_out[0] for m in cmd_out)
    assert len(virtual_out) >= 2 and all(m == virtual_out[0] for m in virtual_out)
