"""FormationNode hands DDS formation_base.cdr's bytes and reads them back (no bus: one node
per process, as the default launch); plain rclpy nodes on the other side."""
import time

import pytest
import rclpy
from nav_msgs.msg import Odometry
from geometry_msgs.msg import TwistStamped
from rclpy.serialization import serialize_message

from formation_base import cdr, in_process
from formation_base.in_process import FAST_CDR_ENV, FormationNode
from formation_base.node_main import make_executor
from formation_base.qos import OUTPUT_QOS, STATE_QOS

pytestmark = pytest.mark.integration


def _odometry(x: float) -> Odometry:
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = 'map', 'r1/base_link'
    msg.header.stamp.sec, msg.header.stamp.nanosec = 3, 25_000_000
    msg.pose.pose.position.x, msg.pose.pose.orientation.w = x, 1.0
    msg.twist.twist.angular.z = -0.25
    msg.pose.covariance[7] = 0.5
    return msg


@pytest.fixture
def graph(request):
    """Nodes on the executor the nodes use, or on ``request.param`` ('single')."""
    in_process.disable()
    rclpy.init()
    nodes = []
    executor = make_executor(kind=getattr(request, 'param', None))

    def make(name, plain=False):
        node = rclpy.create_node(name) if plain else FormationNode(name)
        nodes.append(node)
        executor.add_node(node)
        return node

    def spin_until(predicate, timeout=10.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not predicate():
            executor.spin_once(timeout_sec=0.02)
        return predicate()

    graph = type('Graph', (), {})()
    graph.make, graph.spin_until = make, spin_until
    yield graph
    for node in nodes:
        executor.remove_node(node)
        node.destroy_node()
    executor.shutdown()
    rclpy.try_shutdown()


def _send(graph, pub, messages, received, count):
    assert graph.spin_until(lambda: pub.get_subscription_count() >= 1)
    for msg in messages:
        pub.publish(msg)
    assert graph.spin_until(lambda: len(received) >= count), len(received)


def test_its_messages_reach_rclpy_subscribers_as_rclpy_would_send_them(graph):
    pub = graph.make('talker').create_publisher(Odometry, '/x', OUTPUT_QOS)
    typed, raw = [], []
    listener = graph.make('listener', plain=True)
    listener.create_subscription(Odometry, '/x', typed.append, STATE_QOS)
    listener.create_subscription(Odometry, '/x', raw.append, STATE_QOS, raw=True)
    sent = [_odometry(float(i)) for i in range(5)]
    assert graph.spin_until(lambda: pub.get_subscription_count() >= 2)
    _send(graph, pub, sent, raw, 5)
    assert graph.spin_until(lambda: len(typed) >= 5)
    assert typed == sent
    assert raw == [cdr.encode(m) for m in sent]         # the padding zeroed: the same bytes
    assert [len(b) for b in raw] == [len(serialize_message(m)) for m in sent]


def test_it_reads_rclpys_messages_into_the_same_objects(graph):
    pub = graph.make('talker', plain=True).create_publisher(TwistStamped, '/cmd', OUTPUT_QOS)
    got = []
    sub = graph.make('listener').create_subscription(TwistStamped, '/cmd', got.append,
                                                     STATE_QOS)
    assert sub.raw                                      # bytes from DDS, decoded here
    sent = []
    for i in range(4):
        msg = TwistStamped()
        msg.header.frame_id, msg.twist.linear.x = 'r2/base_link', 0.5 * i
        sent.append(msg)
    _send(graph, pub, sent, got, 4)
    assert got == sent and all(type(m) is TwistStamped for m in got)


@pytest.mark.parametrize('graph', ['single'], indirect=True)   # events: no info at all
def test_a_callback_with_message_info_keeps_rclpys_conversion_and_gets_its_info(graph):
    pub = graph.make('talker').create_publisher(Odometry, '/x', OUTPUT_QOS)
    got = []
    sub = graph.make('listener').create_subscription(
        Odometry, '/x', lambda msg, info: got.append((msg, info)), STATE_QOS)
    assert not sub.raw
    _send(graph, pub, [_odometry(1.0)], got, 1)
    msg, info = got[0]
    assert msg == _odometry(1.0) and info['source_timestamp'] > 0


def test_bytes_the_codec_does_not_read_are_left_to_rclpy(graph):
    """Extra bytes after the message: rclpy reads them, the codec does not."""
    pub = graph.make('talker', plain=True).create_publisher(Odometry, '/x', OUTPUT_QOS)
    got = []
    graph.make('listener').create_subscription(Odometry, '/x', got.append, STATE_QOS)
    data = serialize_message(_odometry(2.0)) + bytes(8)
    assert cdr.decode(data, Odometry) is None
    _send(graph, pub, [data], got, 1)
    assert got == [_odometry(2.0)]


def test_bytes_nobody_reads_are_dropped_and_the_node_goes_on(graph):
    pub = graph.make('talker', plain=True).create_publisher(Odometry, '/x', OUTPUT_QOS)
    got = []
    graph.make('listener').create_subscription(Odometry, '/x', got.append, STATE_QOS)
    good = serialize_message(_odometry(4.0))
    _send(graph, pub, [good[:100], good], got, 1)   # spin_until raises if a callback does
    assert got == [_odometry(4.0)]


def test_it_can_be_switched_off(graph, monkeypatch):
    monkeypatch.setenv(FAST_CDR_ENV, '0')
    talker, listener = graph.make('talker'), graph.make('listener')
    pub = talker.create_publisher(Odometry, '/x', OUTPUT_QOS)
    got = []
    sub = listener.create_subscription(Odometry, '/x', got.append, STATE_QOS)
    assert not sub.raw
    _send(graph, pub, [_odometry(3.0)], got, 1)
    assert got == [_odometry(3.0)]
