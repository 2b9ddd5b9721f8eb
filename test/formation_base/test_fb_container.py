"""formation_base.container: several nodes in one process, each a full ROS 2 citizen."""
import math
import signal
import subprocess
import sys

import pytest
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry

from formation_base.messages import odometry_from_planar_state
from formation_base.planar import PlanarState
from formation_base.qos import STATE_QOS
from formation_base.stamps import ns_to_stamp
from formation_kinematics.formation_cli import FormationClient

pytestmark = pytest.mark.integration
CONTAINER = [sys.executable, '-m', 'formation_base.container']   # run directly, for exit codes
FOLLOWER = ['--node', '/r2', 'formation_kinematics.virtual_robot_node:VirtualRobotNode',
            '--node', '/r2',
            'formation_kinematics.kinematic_controller_node:KinematicControllerNode']


@pytest.fixture
def container(start_process):
    return lambda *argv: start_process('formation_base.container', *argv)


def test_hosted_nodes_have_their_namespace_parameters_and_topics(container, ros_node,
                                                                 spin_until):
    proc = container(*FOLLOWER, '--ros-args', '-p', 'robots:=[r1, r2]', '-p', 'rho:=5.0',
                     '-p', 'k1:=2.0')
    client = FormationClient(ros_node, timeout=20.0)
    # The parameter services of each node, by its own name; -p reached both nodes.
    assert client.get('r2') == {'leader': 'r1', 'rho': 5.0, 'phi': 0.0}
    ok = client.switch('r2', {'rho': 7.0})
    assert ok.ok, ok.reason
    assert not client.switch('r2', {'rho': -1.0}).ok
    # Both nodes in the graph (under load the graph may lag behind the services).
    assert spin_until(ros_node, lambda: {('virtual_robot', '/r2'), ('kinematic_controller',
                                                                     '/r2')}
                      <= set(ros_node.get_node_names_and_namespaces()), 20.0), \
        ros_node.get_node_names_and_namespaces()
    # The two nodes talk to each other inside the process: a state in, a command out.
    cmds = []
    ros_node.create_subscription(TwistStamped, '/r2/cmd_vel', cmds.append, STATE_QOS)
    leader_pub = ros_node.create_publisher(Odometry, '/r1/odom', STATE_QOS)
    robot_pub = ros_node.create_publisher(Odometry, '/r2/odom', STATE_QOS)
    assert spin_until(ros_node, lambda: leader_pub.get_subscription_count() >= 1
                      and robot_pub.get_subscription_count() >= 1
                      and ros_node.count_publishers('/r2/cmd_vel') >= 1, 20.0)
    spin_until(ros_node, lambda: False, 0.5)   # the graph is seen before the match completes
    stamp = ns_to_stamp(25_000_000)
    leader_pub.publish(odometry_from_planar_state(
        PlanarState(x=20.0, y=0.0, theta=math.pi / 2, v=2.0, omega=0.1), stamp,
        child_frame_id='r1/base_link'))
    robot_pub.publish(odometry_from_planar_state(
        PlanarState(x=25.0, y=-10.0, theta=math.pi / 2), stamp, child_frame_id='r2/base_link'))
    assert spin_until(ros_node, lambda: len(cmds) == 1, 10.0), proc.output()
    assert proc.alive()
    assert proc.stop(signal.SIGINT) == 0, proc.output()


@pytest.mark.parametrize('argv, reason', [
    (['--node', '/r2', 'formation_kinematics.kinematic_controller_node'], 'MODULE:CLASS'),
    (['--node', 'r2', 'formation_kinematics.kinematic_controller_node:KinematicControllerNode'],
     'must start with /'),
    (['--node', '/r2', 'no_such_module:Node'], "No module named 'no_such_module'"),
])
def test_a_bad_node_is_refused_before_anything_starts(argv, reason):
    result = subprocess.run(CONTAINER + argv, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and reason in result.stderr, result.stderr


def test_a_bad_parameter_of_one_node_ends_the_process_with_exit_2(container):
    proc = container(*FOLLOWER, '--ros-args', '-p', 'robots:=[r1, r2]', '-p', 'k1:=-3.0')
    assert proc.wait(timeout=60) == 2
    assert 'k1' in proc.output()
