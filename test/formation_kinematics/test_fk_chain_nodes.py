"""virtual_robot as a real process: the feasibility flag and warning, and a chain's
reference (chain_reference)."""
import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry

from formation_base.messages import odometry_from_planar_state, planar_state_from_odometry
from formation_base.planar import PlanarState
from formation_base.qos import LATCHED_QOS, STATE_QOS
from formation_base.stamps import ns_to_stamp, stamp_to_ns

pytestmark = pytest.mark.integration
T_NS = 25_000_000  # 0.025 s


def _values(msg):
    status = msg.status[0]
    return status, {kv.key: kv.value for kv in status.values}


def _wait_matched(ros_node, spin_until, publishers, out_topic):
    assert spin_until(ros_node, lambda: all(p.get_subscription_count() >= 1 for p in publishers)
                      and ros_node.count_publishers(out_topic) >= 1, 20.0)
    spin_until(ros_node, lambda: False, 0.5)


def test_an_infeasible_formation_is_flagged_and_warned(start_node, ros_node, spin_until):
    # r2 5 m to the left of r1 while r1 turns left on a 4 m circle: the inner robot's
    # point would have to reverse (docs/method.md, the feasible region)
    vr = start_node('formation_kinematics.virtual_robot_node', '-r', '__ns:=/r2',
                    '-p', 'robots:=[r1, r2]', '-p', 'rho:=5.0', '-p', f'phi:={-math.pi / 2}')
    flags, refs = [], []
    ros_node.create_subscription(DiagnosticArray, '/r2/formation_feasibility', flags.append,
                                 LATCHED_QOS)
    ros_node.create_subscription(Odometry, '/r2/virtual_odom', refs.append, STATE_QOS)
    leader_pub = ros_node.create_publisher(Odometry, '/r1/odom', STATE_QOS)
    _wait_matched(ros_node, spin_until, [leader_pub], '/r2/virtual_odom')
    turning = PlanarState(0.0, 0.0, 0.0, 2.0, 0.5)
    straight = PlanarState(0.0, 0.0, 0.0, 2.0, 0.0)
    for k, leader in enumerate([straight] * 3 + [turning] * 3 + [straight] * 3):
        leader_pub.publish(odometry_from_planar_state(
            leader, ns_to_stamp((k + 1) * T_NS), child_frame_id='r1/base_link'))
        assert spin_until(ros_node, lambda: len(refs) == k + 1, 10.0)
    assert spin_until(ros_node, lambda: len(flags) == 3, 10.0), len(flags)
    feasible, infeasible, again = (_values(m) for m in flags)
    assert feasible[1]['feasible'] == 'true' and feasible[0].level == DiagnosticStatus.OK
    status, values = infeasible
    assert values['feasible'] == 'false' and status.level == DiagnosticStatus.WARN
    assert 'reversing' in values['reasons'].split(',')
    assert float(values['t']) == pytest.approx(4 * 0.025)
    assert values['leader'] == 'r1' and 'inner robot' in status.message
    assert again[1]['feasible'] == 'true'
    assert planar_state_from_odometry(refs[4]).v < 0.0
    spin_until(ros_node, lambda: False, 0.3)
    log = vr.output()
    assert 'r2 at t = 0.10 s: formation infeasible (reversing)' in log, log[-2000:]
    assert log.count('formation infeasible (reversing)') == 1   # throttled per reason
    assert 'feasible again' in log


@pytest.mark.parametrize('option', ['path', 'smooth_path', 'odom'])
def test_a_follower_of_a_follower_builds_on_the_option(start_node, ros_node, spin_until,
                                                      option):
    start_node('formation_kinematics.virtual_robot_node', '-r', '__ns:=/r3',
               '-p', 'robots:=[r1, r2, r3]', '-p', 'followers:=[r2, r3]', '-p', 'leader:=r2',
               '-p', 'rho:=6.0', '-p', 'phi:=0.0', '-p', f'chain_reference:={option}')
    refs = []
    ros_node.create_subscription(Odometry, '/r3/virtual_odom', refs.append, STATE_QOS)
    odom_pub = ros_node.create_publisher(Odometry, '/r2/odom', STATE_QOS)
    ref_pub = ros_node.create_publisher(Odometry, '/r2/virtual_odom', STATE_QOS)
    pubs = [odom_pub] + ([ref_pub] if option != 'odom' else [])
    _wait_matched(ros_node, spin_until, pubs, '/r3/virtual_odom')
    # r2 itself 1 m to the left of its reference: only "odom" passes that on
    odom = PlanarState(0.0, 1.0, 0.0, 0.0, 0.0)
    reference = PlanarState(0.0, 0.0, 0.0, 0.0, 0.0)
    stamp = ns_to_stamp(T_NS)
    odom_pub.publish(odometry_from_planar_state(odom, stamp, child_frame_id='r2/base_link'))
    ref_pub.publish(odometry_from_planar_state(reference, stamp, child_frame_id='r2/virtual'))
    assert spin_until(ros_node, lambda: len(refs) >= 1, 10.0)
    spin_until(ros_node, lambda: False, 0.3)
    assert len(refs) == 1 and stamp_to_ns(refs[0].header.stamp) == T_NS
    got = planar_state_from_odometry(refs[0])
    assert (got.x, got.y) == pytest.approx((-6.0, 1.0 if option == 'odom' else 0.0))


def test_switching_to_a_chain_at_run_time_reads_the_new_leaders_reference(
        start_node, ros_node, spin_until):
    """The named formation `chain` (r3 follows r2) applied at run time, as
    scripts/set_formation.sh --formation chain does it."""
    from formation_kinematics.formation_cli import FormationClient, load_named_formations
    from pathlib import Path
    chain = load_named_formations(
        Path(__file__).resolve().parents[2] / 'config' / 'formations.yaml')['chain']
    assert chain['r3'] == {'leader': 'r2', 'rho': 5.0, 'phi': 0.0}
    start_node('formation_kinematics.virtual_robot_node', '-r', '__ns:=/r3',
               '-p', 'robots:=[r1, r2, r3]', '-p', 'followers:=[r2, r3]', '-p', 'leader:=r1',
               '-p', 'rho:=10.0', '-p', 'phi:=0.0')
    refs = []
    ros_node.create_subscription(Odometry, '/r3/virtual_odom', refs.append, STATE_QOS)
    client = FormationClient(ros_node, timeout=15.0)
    result = client.switch('r3', chain['r3'])
    assert result.ok, result.reason
    odom_pub = ros_node.create_publisher(Odometry, '/r2/odom', STATE_QOS)
    ref_pub = ros_node.create_publisher(Odometry, '/r2/virtual_odom', STATE_QOS)
    _wait_matched(ros_node, spin_until, [odom_pub, ref_pub], '/r3/virtual_odom')
    stamp = ns_to_stamp(T_NS)
    odom_pub.publish(odometry_from_planar_state(PlanarState(0.0, 1.0, 0.0, 0.0, 0.0), stamp,
                                                child_frame_id='r2/base_link'))
    ref_pub.publish(odometry_from_planar_state(PlanarState(0.0, 0.0, 0.0, 0.0, 0.0), stamp,
                                               child_frame_id='r2/virtual'))
    assert spin_until(ros_node, lambda: len(refs) >= 1, 10.0)
    got = planar_state_from_odometry(refs[0])
    assert (got.x, got.y) == pytest.approx((-5.0, 0.0))      # on r2's reference, 5 m back


@pytest.mark.parametrize('head_reference', ['odom', 'path'])
def test_a_follower_of_the_head_uses_its_odometry_unless_head_reference_says(
        start_node, ros_node, spin_until, head_reference):
    start_node('formation_kinematics.virtual_robot_node', '-r', '__ns:=/r2',
               '-p', 'robots:=[r1, r2]', '-p', 'followers:=[r2]', '-p', 'rho:=6.0',
               '-p', f'head_reference:={head_reference}')
    refs = []
    ros_node.create_subscription(Odometry, '/r2/virtual_odom', refs.append, STATE_QOS)
    odom_pub = ros_node.create_publisher(Odometry, '/r1/odom', STATE_QOS)
    ref_pub = ros_node.create_publisher(Odometry, '/r1/virtual_odom', STATE_QOS)
    pubs = [odom_pub] + ([ref_pub] if head_reference == 'path' else [])
    _wait_matched(ros_node, spin_until, pubs, '/r2/virtual_odom')
    stamp = ns_to_stamp(T_NS)
    odom_pub.publish(odometry_from_planar_state(PlanarState(0.0, 1.0, 0.0, 0.0, 0.0), stamp,
                                                child_frame_id='r1/base_link'))
    ref_pub.publish(odometry_from_planar_state(PlanarState(0.0, 0.0, 0.0, 0.0, 0.0), stamp,
                                               child_frame_id='r1/virtual'))
    assert spin_until(ros_node, lambda: len(refs) >= 1, 10.0)
    got = planar_state_from_odometry(refs[0])
    assert (got.x, got.y) == pytest.approx((-6.0, 1.0 if head_reference == 'odom' else 0.0))
