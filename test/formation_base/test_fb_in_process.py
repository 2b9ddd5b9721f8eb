"""formation_base.in_process: direct delivery between nodes of one process, DDS for the rest.

Real rclpy nodes in this test process, on the executor the nodes use (node_main)."""
import time

import pytest
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64, String

from formation_base import in_process
from formation_base.in_process import FormationNode
from formation_base.node_main import make_executor
from formation_base.qos import LATCHED_QOS, OUTPUT_QOS, STATE_QOS

pytestmark = pytest.mark.integration
DEEP = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)   # holds every message


@pytest.fixture
def bus():
    rclpy.init()
    bus = in_process.enable()
    nodes, executor = [], []

    def make(name, plain=False):
        node = (rclpy.create_node(name) if plain else FormationNode(name))
        nodes.append(node)
        return node

    def spin_until(predicate, timeout=10.0):
        if not executor:
            executor.append(make_executor())
            for node in nodes:
                executor[0].add_node(node)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not predicate():
            executor[0].spin_once(timeout_sec=0.02)
        return predicate()

    bus.make, bus.spin_until = make, spin_until
    yield bus
    if executor:
        for node in nodes:
            executor[0].remove_node(node)
        executor[0].shutdown()
    for node in nodes:
        node.destroy_node()
    in_process.disable()
    rclpy.try_shutdown()


def _wait_matched(bus, publisher, count):
    assert bus.spin_until(lambda: publisher.get_subscription_count() >= count), \
        publisher.get_subscription_count()


def _talker_and_listener(bus, sub_qos):
    """A publisher on /x (outputs' QoS) and a subscription of another node; (pub, received)."""
    talker, listener = bus.make('talker'), bus.make('listener')
    got = []
    pub = talker.create_publisher(Float64, '/x', OUTPUT_QOS)
    listener.create_subscription(Float64, '/x', got.append, sub_qos)
    _wait_matched(bus, pub, 1)
    return pub, got


def test_without_outside_listeners_messages_go_directly_in_order_and_never_inside_publish(bus):
    pub, got = _talker_and_listener(bus, DEEP)
    in_process.start_direct_delivery()
    sent = [Float64(data=float(i)) for i in range(50)]
    for msg in sent:
        pub.publish(msg)
        assert got == [] or got[-1] is not msg     # queued, not delivered inside publish
    assert bus.spin_until(lambda: len(got) == 50)
    assert all(a is b for a, b in zip(got, sent))    # the objects themselves, in order
    assert '/x' not in bus.dds_topics and bus.delivered == 50
    bus.spin_until(lambda: False, timeout=0.3)
    assert len(got) == 50                            # and each exactly once


def test_before_the_run_starts_everything_goes_by_dds(bus):
    pub, got = _talker_and_listener(bus, STATE_QOS)
    msg = Float64(data=3.0)
    pub.publish(msg)
    assert bus.spin_until(lambda: len(got) == 1)
    assert got[0] == msg and got[0] is not msg       # deserialized from DDS
    assert bus.dds_topics['/x'] == 1 and bus.delivered == 0


@pytest.mark.parametrize('without_plant', [True, False])
def test_a_process_without_the_plant_starts_at_the_first_clock_after_t0(bus, without_plant):
    """A chain node on sim time; /clock from a node off the bus (as from the plant's
    process): with start_on_clock (no plant here), the bus goes direct at t > 0, not at
    t = 0; without it (the plant would say when) /clock starts nothing."""
    from builtin_interfaces.msg import Time
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    chain = FormationNode('chain', parameter_overrides=[Parameter('use_sim_time', value=True)])
    plant = bus.make('plant_stand_in', plain=True)    # destroyed by the fixture
    if without_plant:
        in_process.start_on_clock()
    pub = plant.create_publisher(Clock, '/clock', LATCHED_QOS)
    ticks = []
    chain.create_subscription(Clock, '/clock', ticks.append, LATCHED_QOS)
    executor = make_executor()
    for node in (chain, plant):
        executor.add_node(node)

    def spin_until(predicate, timeout=10.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not predicate():
            executor.spin_once(timeout_sec=0.02)
        return predicate()

    try:
        assert spin_until(lambda: pub.get_subscription_count() >= 2)
        pub.publish(Clock(clock=Time(sec=0, nanosec=0)))
        assert spin_until(lambda: len(ticks) == 1)
        assert not bus.direct                         # t = 0: the run has not begun
        pub.publish(Clock(clock=Time(sec=0, nanosec=25_000_000)))
        assert spin_until(lambda: len(ticks) == 2)
        assert spin_until(lambda: chain.get_clock().now().nanoseconds == 25_000_000)
        assert bus.direct is without_plant
    finally:
        for node in (chain, plant):
            executor.remove_node(node)
        executor.shutdown()
        chain.destroy_node()


def test_a_listener_outside_the_bus_gets_every_message_once_and_so_do_the_local_ones(bus):
    talker, listener = bus.make('talker'), bus.make('listener')
    outsider = bus.make('outsider', plain=True)       # a plain rclpy node: not on the bus
    local, outside = [], []
    pub = talker.create_publisher(Float64, '/x', OUTPUT_QOS)
    listener.create_subscription(Float64, '/x', local.append, DEEP)
    outsider.create_subscription(Float64, '/x', outside.append, DEEP)
    _wait_matched(bus, pub, 2)
    in_process.start_direct_delivery()
    for i in range(20):
        pub.publish(Float64(data=float(i)))
    assert bus.spin_until(lambda: len(local) == 20 and len(outside) == 20)
    bus.spin_until(lambda: False, timeout=0.3)
    assert [m.data for m in local] == [m.data for m in outside] == [float(i) for i in range(20)]
    assert bus.dds_topics['/x'] == 20 and bus.delivered == 0


def test_a_subscription_keeps_only_its_depth_of_undelivered_messages_as_dds_does(bus):
    talker, listener = bus.make('talker'), bus.make('listener')
    got = []
    pub = talker.create_publisher(Float64, '/x', OUTPUT_QOS)
    listener.create_subscription(Float64, '/x', got.append, STATE_QOS)     # keep-last 10
    _wait_matched(bus, pub, 1)
    in_process.start_direct_delivery()
    for i in range(25):
        pub.publish(Float64(data=float(i)))
    bus.spin_until(lambda: False, timeout=0.3)
    assert [m.data for m in got] == [float(i) for i in range(15, 25)]


def test_a_raw_subscription_gets_the_cdr_bytes(bus):
    talker, listener = bus.make('talker'), bus.make('listener')
    got = []
    pub = talker.create_publisher(String, '/s', OUTPUT_QOS)
    listener.create_subscription(String, '/s', got.append, STATE_QOS, raw=True)
    _wait_matched(bus, pub, 1)
    in_process.start_direct_delivery()
    pub.publish(String(data='hello'))
    assert bus.spin_until(lambda: len(got) == 1)
    assert isinstance(got[0], bytes)
    assert deserialize_message(got[0], String).data == 'hello'


def test_a_late_local_subscriber_gets_the_transient_local_history(bus):
    talker, early = bus.make('talker'), bus.make('early')
    pub = talker.create_publisher(String, '/latched', LATCHED_QOS)
    early.create_subscription(String, '/latched', lambda m: None, LATCHED_QOS)
    _wait_matched(bus, pub, 1)
    in_process.start_direct_delivery()
    pub.publish(String(data='first'))
    pub.publish(String(data='last'))
    bus.spin_until(lambda: bus.delivered == 2)
    late = []
    early.create_subscription(String, '/latched', late.append, LATCHED_QOS)
    assert bus.spin_until(lambda: late)
    bus.spin_until(lambda: False, timeout=0.3)
    assert [m.data for m in late] == ['last']        # depth 1: what DDS would keep


def test_incompatible_qos_or_type_is_not_delivered_as_dds_would_not(bus):
    talker, listener = bus.make('talker'), bus.make('listener')
    got = []
    best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.VOLATILE)
    pub = talker.create_publisher(Float64, '/y', best_effort)
    listener.create_subscription(Float64, '/y', got.append, STATE_QOS)   # wants reliable
    in_process.start_direct_delivery()
    pub.publish(Float64(data=1.0))
    bus.spin_until(lambda: False, timeout=0.3)
    assert got == []
    with pytest.raises(TypeError):
        pub.publish(String(data='wrong type'))


def _two_chains(bus, after_a=None):
    """A source node publishing /a then /b; node 'hop' answers /a on /a2 (then calls
    after_a(value, log) if given); the log records who got what, in delivery order.
    (source pub /a, pub /b, log)"""
    source, hop, sink = bus.make('source'), bus.make('hop'), bus.make('sink')
    log = []
    pub_a = source.create_publisher(Float64, '/a', OUTPUT_QOS)
    pub_b = source.create_publisher(Float64, '/b', OUTPUT_QOS)
    pub_a2 = hop.create_publisher(Float64, '/a2', OUTPUT_QOS)

    def on_a(msg):
        log.append(('a', msg.data))
        pub_a2.publish(Float64(data=msg.data))
        if after_a is not None:
            after_a(msg.data, log)
    hop.create_subscription(Float64, '/a', on_a, DEEP)
    sink.create_subscription(Float64, '/a2', lambda m: log.append(('a2', m.data)), DEEP)
    sink.create_subscription(Float64, '/b', lambda m: log.append(('b', m.data)), DEEP)
    for pub in (pub_a, pub_b, pub_a2):
        _wait_matched(bus, pub, 1)
    return pub_a, pub_b, log


@pytest.mark.parametrize('chains_first', [False, True])
def test_chains_first_runs_each_chain_to_its_end_before_the_next_message(bus, chains_first):
    pub_a, pub_b, log = _two_chains(bus)
    in_process.start_direct_delivery(chains_first=chains_first)
    for i in range(3):
        pub_a.publish(Float64(data=float(i)))
        pub_b.publish(Float64(data=float(i)))
    assert bus.spin_until(lambda: len(log) == 9)
    if chains_first:     # each /a's answer before the next message, which waited
        assert log == [e for i in range(3) for e in (('a', i), ('a2', i), ('b', i))]
    else:                # rounds: the answers after everything published before them
        assert log == ([e for i in range(3) for e in (('a', i), ('b', i))]
                       + [('a2', i) for i in range(3)])


@pytest.mark.parametrize('chains_first', [False, True])
def test_after_chains_runs_its_job_once_every_chain_is_through_in_real_time(bus, chains_first):
    """What a chain builds for bags only (after_chains) waits, chains first, until every
    queued chain has run to its end, then runs in order, its own messages delivered at
    once; delivered by rounds (lockstep) it runs in the callback, as without a bus."""
    reporter = bus.make('reporter')       # (every node before the first spin)
    pub_c = reporter.create_publisher(Float64, '/c', OUTPUT_QOS)

    def later(value, log):
        log.append(('later', value))
        pub_c.publish(Float64(data=value))
    pub_a, _, log = _two_chains(bus, after_a=lambda value, log: in_process.after_chains(
        lambda: later(value, log)))
    reporter.create_subscription(Float64, '/c', lambda m: log.append(('c', m.data)), DEEP)
    _wait_matched(bus, pub_c, 1)
    in_process.start_direct_delivery(chains_first=chains_first)
    for i in range(3):
        pub_a.publish(Float64(data=float(i)))
    assert bus.spin_until(lambda: len(log) == 12)
    if chains_first:
        assert log == ([e for i in range(3) for e in (('a', i), ('a2', i))]
                       + [e for i in range(3) for e in (('later', i), ('c', i))])
    else:
        assert log == ([e for i in range(3) for e in (('a', i), ('later', i))]
                       + [e for i in range(3) for e in (('a2', i), ('c', i))])
    in_process.after_chains(lambda: log.append('now'))   # no delivery under way: at once
    assert log[-1] == 'now'


def test_chains_first_sends_what_goes_to_other_processes_after_the_chains(bus):
    """A message for a subscriber of another process only, published inside a chain,
    goes by DDS once the local deliveries are through, in the order published, once."""
    outsider = bus.make('outsider', plain=True)      # (every node before the first spin)
    outside = []
    pub_out = bus.make('reporter').create_publisher(Float64, '/out', OUTPUT_QOS)
    outsider.create_subscription(Float64, '/out', outside.append, DEEP)
    pub_a, pub_b, log = _two_chains(bus)
    _wait_matched(bus, pub_out, 1)
    route = bus._routes['/out'][0]
    dds_write = route.publish_dds
    route.publish_dds = lambda msg: (log.append(('out', msg.data)), dds_write(msg))
    in_process.start_direct_delivery(chains_first=True)
    pub_a.publish(Float64(data=0.0))       # a chain under way: /out is held back ...
    pub_out.publish(Float64(data=1.0))
    pub_out.publish(Float64(data=2.0))
    pub_b.publish(Float64(data=0.0))
    assert ('out', 1.0) not in log
    assert bus.spin_until(lambda: len(outside) == 2)
    assert log == [('a', 0.0), ('a2', 0.0), ('b', 0.0), ('out', 1.0), ('out', 2.0)]
    assert [m.data for m in outside] == [1.0, 2.0]
    pub_out.publish(Float64(data=3.0))     # ... and with nothing to deliver, sent at once
    assert log[-1] == ('out', 3.0)
    pub_a.publish(Float64(data=1.0))
    pub_out.publish(Float64(data=4.0))
    in_process.flush()                     # the way out (node_main) sends what is held
    assert log[-1] == ('out', 4.0)
    bus.spin_until(lambda: False, timeout=0.3)
    assert [m.data for m in outside] == [1.0, 2.0, 3.0, 4.0]


def test_a_lazy_output_builds_nothing_unheard_then_hands_its_history_to_a_local_joiner(bus):
    # formation_base.lazy_output on a real publisher: the matched count it reads counts a
    # subscription of this very process, and the joiner gets the kept history, once each
    from formation_base.lazy_output import LazyOutput
    talker, listener = bus.make('talker'), bus.make('listener')
    built = []

    def build(value):
        built.append(value)
        return Float64(data=value)
    pub = talker.create_publisher(Float64, '/lazy', OUTPUT_QOS)
    out = LazyOutput(pub, build, depth=3)
    in_process.start_direct_delivery()
    for k in range(5):
        out.publish(float(k))
    assert built == [] and out.pending == 3
    got = []
    listener.create_subscription(Float64, '/lazy', lambda m: got.append(m.data), DEEP)
    _wait_matched(bus, pub, 1)
    out.publish(5.0)
    assert bus.spin_until(lambda: len(got) == 4)
    assert got == [2.0, 3.0, 4.0, 5.0] and built == [2.0, 3.0, 4.0, 5.0]
