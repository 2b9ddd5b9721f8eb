"""In-process delivery for nodes hosted together in lockstep (formation_base.container).

rclpy has no intra-process transport: between two nodes of one process a message is
serialized, written to FastDDS, taken and deserialized into a new Python object, and in
a composed run that is over half of the time a step costs (docs/design.md, Hosting).
With the bus on, a message published by a node of this process to a topic that only
nodes of this process subscribe to is handed to their callbacks directly: queued, and
delivered by the executor as a task of its own, in the order published, never inside the
publisher's own call (the EventsExecutor of these wheels has no guard conditions). A
subscription declared ``raw`` gets the message's CDR bytes (serialized once, whoever
else listens; formation_base.container zeroes the padding).

Every subscription still has its DDS reader, so it shows in the graph and hears
publishers of other processes. A publisher uses DDS as before, for every message, while
a subscriber outside this process is matched to it (a recorder or monitor of its own,
``ros2 topic echo``; counted from the graph by node name, re-counted whenever the
publisher's matched count changes, and DDS too while the two counts disagree). So each
subscriber receives each message exactly once, by one way or the other. Messages are
shared, not copied: a callback must not change a message it receives (none here does).

Direct delivery starts only when the run does: until then every message goes by DDS,
so the writers' transient-local histories hold what a listener joining during start-up
expects. A process hosting the plant starts when the plant says so
(``start_direct_delivery``: in lockstep as it publishes the state of t = 0, once the
launcher has connected every listener; in real time once every robot has answered). A
process without the plant (a robot's chain) starts at the first /clock after t = 0
(``start_on_clock``): in lockstep that is after the launcher's check too. What differs
from DDS after that: a transient-local publisher's history is kept here for
subscriptions of this process that join later, but a subscriber from another process
that joins mid-run gets only what is published after it matched, not the messages that
went by the bus before (so the launcher starts a restarted process without the bus, and
a real-time run that records a bag without it: the recorder must have every message).

In lockstep delivery goes by rounds (what a round's callbacks publish waits for the next
round), unless the plant steps robots ahead (its physics_ahead: a robot's command should
come as soon as its own chain is through). In real time the plant's process delivers
chains first (``start_direct_delivery``'s ``chains_first``): depth first, each state's
chain through to its command before the next message, and what goes only to other
processes after the chains (``flush`` at the way out sends what is still held);
``after_chains`` runs a node's job for bags and tools once the chains are through.
"""
from __future__ import annotations

import inspect
import os
import time
from collections import deque
from typing import Any, Callable, Deque, Dict, List, Optional, Set, Tuple

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSCompatibility, qos_check_compatible
from rclpy.serialization import deserialize_message, serialize_message

from formation_base import cdr

FAST_CDR_ENV = 'FORMATION_FAST_CDR'   # '0': rclpy converts every message (A/B, escape hatch)
RECOUNT_PERIOD_S = 0.2   # [s wall] how often a route whose counts disagree is counted again
CHAIN_FIRST_BUDGET = 200  # chains first: deliveries a task makes before others get a turn

_bus: Optional['InProcessBus'] = None


def enable() -> 'InProcessBus':
    """Turn the bus on for the nodes built from now on in this process."""
    global _bus
    if _bus is None:
        _bus = InProcessBus()
    return _bus


def disable() -> None:
    global _bus
    _bus = None


def current() -> Optional['InProcessBus']:
    return _bus


def start_direct_delivery(chains_first: bool = False) -> None:
    """From now on deliver directly where nobody outside listens (no-op without a bus).

    ``chains_first`` (real time): what a callback publishes is delivered before older
    messages, so each state's chain runs through to its command before the next chain
    starts, and messages that go only to other processes wait until the deliveries are
    through (still in the order published): a command is not held up by another robot's
    chain or by outputs for bags and monitors. Lockstep delivers by rounds, except in a
    plant that steps robots ahead (physics_ahead)."""
    if _bus is not None:
        _bus.direct = True
        _bus.chains_first = chains_first


def flush() -> None:
    """Publish what chains-first delivery holds back for other processes (the way out)."""
    if _bus is not None:
        _bus.flush_outbound()


def after_chains(job: Callable[[], None]) -> None:
    """Run ``job`` (it builds and publishes what only bags and tools read) once the
    deliveries in progress are through, when this process delivers chains first (real
    time): the commands it would delay go first. At once otherwise (no bus, lockstep)."""
    if _bus is None:
        job()
    else:
        _bus.defer(job)


def start_on_clock() -> None:
    """This process has no plant: start direct delivery at the first /clock after t = 0
    (no-op without a bus)."""
    if _bus is not None:
        _bus.start_on_clock = True


def _keeps_history(qos) -> bool:
    return qos.durability == DurabilityPolicy.TRANSIENT_LOCAL


def _depth(qos) -> Optional[int]:
    """How many undelivered messages a subscription keeps (None: all)."""
    return None if qos.history == HistoryPolicy.KEEP_ALL else max(1, qos.depth)


def _takes_message_info(callback) -> bool:
    """True for a callback(msg, info): the rule rclpy's Subscription applies."""
    try:
        inspect.signature(callback).bind(object())
        return False
    except TypeError:
        pass
    try:
        inspect.signature(callback).bind(object(), object())
        return True
    except TypeError:
        return False


class _LocalSubscription:
    __slots__ = ('subscription', 'callback', 'raw', 'qos', 'msg_type', 'queue', 'alive')

    def __init__(self, subscription, callback, raw: bool):
        self.subscription = subscription
        if _takes_message_info(callback):   # the info DDS would give: publication time
            self.callback = lambda item: callback(item, {
                'source_timestamp': time.time_ns(), 'received_timestamp': time.time_ns()})
        else:
            self.callback = callback
        self.raw = raw
        self.qos = subscription.qos_profile
        self.msg_type = subscription.msg_type
        self.queue: Deque[Any] = deque(maxlen=_depth(self.qos))
        self.alive = True


class _Route:
    """One publisher of this process: its local subscribers and whether others listen."""
    __slots__ = ('publisher', 'node', 'publish_dds', 'topic', 'msg_type', 'matched',
                 'external', 'settled', 'counted_at', 'history', 'compatible')

    def __init__(self, node, publisher):
        self.publisher = publisher
        self.node = node
        self.publish_dds = publisher.publish        # rclpy's own, bound
        self.topic = publisher.topic_name
        self.msg_type = publisher.msg_type
        self.matched = -1                            # the matched count last counted at
        self.external = 0
        self.settled = False
        self.counted_at = 0.0
        qos = publisher.qos_profile
        self.history: Optional[Deque[Any]] = (deque(maxlen=_depth(qos))
                                              if _keeps_history(qos) else None)
        self.compatible: Dict[int, bool] = {}        # id(_LocalSubscription) -> matches


class InProcessBus:
    """The topics, publishers and subscriptions of the nodes of this process."""

    def __init__(self):
        self._subscriptions: Dict[str, List[_LocalSubscription]] = {}
        self._routes: Dict[str, List[_Route]] = {}
        self._nodes: Set[Tuple[str, str]] = set()
        self._ready: Deque[_LocalSubscription] = deque()
        self._executor_node: Optional[Node] = None   # whose executor runs the deliveries
        self.direct = False         # False: everything by DDS (start-up)
        self.start_on_clock = False  # True: go direct at the first /clock after t = 0
        self.chains_first = False   # True: depth-first delivery, outbound messages after
        self._outbound: Deque[Tuple[_Route, Any]] = deque()   # chains first: held back
        self._published: Optional[List[_LocalSubscription]] = None  # during a delivery
        self._after_chains: Deque[Callable[[], None]] = deque()     # after_chains' jobs
        self._drain_pending = False
        self.delivered = 0          # messages handed to a local callback
        self.published_dds = 0      # messages that went by DDS instead
        self.unheard = 0            # volatile messages nobody anywhere subscribed to
        self.dds_topics: Dict[str, int] = {}   # topic -> messages that went by DDS

    def summary(self) -> str:
        """One line for the log: what went which way."""
        top = sorted(self.dds_topics.items(), key=lambda kv: -kv[1])[:6]
        return (f'in-process delivery: {self.delivered} deliveries, {self.published_dds} '
                f'messages by DDS (most: '
                f'{", ".join(f"{t} {n}" for t, n in top) or "none"}), '
                f'{self.unheard} unheard')

    # -- registration (FormationNode calls these) ------------------------------------
    def add_node(self, node: Node) -> None:
        self._nodes.add((node.get_namespace(), node.get_name()))

    def add_publisher(self, node: Node, publisher) -> None:
        route = _Route(node, publisher)
        self._routes.setdefault(route.topic, []).append(route)
        publisher.publish = lambda msg, route=route: self._publish(route, msg)
        if self._executor_node is None:
            self._executor_node = node

    def remove_publisher(self, publisher) -> None:
        for routes in self._routes.values():
            routes[:] = [r for r in routes if r.publisher is not publisher]

    def add_subscription(self, subscription, callback: Callable, raw: bool) -> None:
        local = _LocalSubscription(subscription, callback, raw)
        self._subscriptions.setdefault(subscription.topic_name, []).append(local)
        if _keeps_history(local.qos):      # a late joiner gets what DDS would have kept
            for route in self._routes.get(subscription.topic_name, ()):
                if route.history and self._matches(route, local):
                    for msg in route.history:
                        self._enqueue(local, serialize_message(msg) if raw else msg)

    def remove_subscription(self, subscription) -> None:
        subs = self._subscriptions.get(subscription.topic_name, [])
        for local in subs:
            if local.subscription is subscription:
                local.alive = False
        subs[:] = [s for s in subs if s.alive]

    def watch_clock(self, callback: Callable) -> Callable:
        """A /clock callback that first starts direct delivery if start_on_clock is set
        and the clock is past t = 0."""
        def on_clock(msg):
            if self.start_on_clock and not self.direct and (msg.clock.sec or msg.clock.nanosec):
                self.direct = True
            callback(msg)
        return on_clock

    # -- delivery ----------------------------------------------------------------------
    def _matches(self, route: _Route, local: _LocalSubscription) -> bool:
        known = route.compatible.get(id(local))
        if known is None:
            known = (local.msg_type is route.msg_type and qos_check_compatible(
                route.publisher.qos_profile, local.qos)[0] != QoSCompatibility.ERROR)
            route.compatible[id(local)] = known
        return known

    def _outsiders_listen(self, route: _Route) -> bool:
        """True while a subscriber outside this process may be matched to ``route``."""
        matched = route.publisher.get_subscription_count()
        now = time.monotonic()
        if matched != route.matched or (not route.settled
                                        and now - route.counted_at > RECOUNT_PERIOD_S):
            infos = route.node.get_subscriptions_info_by_topic(route.topic)
            route.external = sum((i.node_namespace, i.node_name) not in self._nodes
                                 for i in infos)
            route.settled = len(infos) == matched
            route.matched = matched
            route.counted_at = now
        return route.external > 0 or not route.settled

    def _publish(self, route: _Route, msg) -> None:
        if not self.direct or not isinstance(msg, route.msg_type):
            route.publish_dds(msg)          # bytes go to DDS; anything else: rclpy's error
            self._count_dds(route)
            return
        local = [s for s in self._subscriptions.get(route.topic, ())
                 if self._matches(route, s)]
        if not local or self._outsiders_listen(route):
            if route.history is None and not local \
                    and route.publisher.get_subscription_count() == 0:
                self.unheard += 1          # volatile and unheard: DDS would drop it too
                return
            self._count_dds(route)
            if route.history:
                route.history.clear()      # DDS keeps the history from now on
            if not local and self.chains_first and (self._drain_pending or self._outbound):
                self._outbound.append((route, msg))   # for other processes: after the chains
            else:
                route.publish_dds(msg)
            return
        if route.history is not None:
            route.history.append(msg)
        data = None
        for sub in local:
            if sub.raw:
                data = data if data is not None else serialize_message(msg)
                self._enqueue(sub, data)
            else:
                self._enqueue(sub, msg)

    def _count_dds(self, route: _Route) -> None:
        self.published_dds += 1
        self.dds_topics[route.topic] = self.dds_topics.get(route.topic, 0) + 1

    def _enqueue(self, sub: _LocalSubscription, item) -> None:
        sub.queue.append(item)
        if self._published is not None:    # chains first, inside a delivery: next
            self._published.append(sub)
            return
        if not self._drain_pending:
            self._drain_pending = True
            self._executor_node.executor.create_task(self._drain)
        self._ready.append(sub)

    def defer(self, job: Callable[[], None]) -> None:
        """after_chains: inside a chains-first delivery, after what is queued; else now."""
        if self._published is None:
            job()
        else:
            self._after_chains.append(job)

    def _drain(self) -> None:
        """Deliver what is queued: by rounds (what the callbacks publish waits for the
        next round, so timers, services and DDS messages get their turn) or, chains
        first, depth first up to CHAIN_FIRST_BUDGET deliveries a task."""
        try:
            if self.chains_first:
                self._drain_depth_first()
            else:
                for _ in range(len(self._ready)):
                    self._deliver(self._ready.popleft())
        finally:
            self._drain_pending = bool(self._ready or self._after_chains)
            if self._drain_pending:
                self._executor_node.executor.create_task(self._drain)
            else:
                self.flush_outbound()

    def _drain_depth_first(self) -> None:
        for _ in range(CHAIN_FIRST_BUDGET):
            if self._ready:
                sub, job = self._ready.popleft(), None
            elif self._after_chains:        # the chains are through: after_chains' jobs
                sub, job = None, self._after_chains.popleft()
            else:
                return
            self._published = []
            try:
                if job is None:
                    self._deliver(sub)
                else:
                    job()
            finally:   # first published, first delivered; before what was queued
                self._ready.extendleft(reversed(self._published))
                self._published = None
        self.flush_outbound()        # a long backlog: the other processes get theirs now

    def _deliver(self, sub: _LocalSubscription) -> None:
        if sub.alive and sub.queue:    # empty: dropped by its depth, as DDS would
            self.delivered += 1
            sub.callback(sub.queue.popleft())

    def flush_outbound(self) -> None:
        """Publish by DDS what chains-first delivery held back, in the order published."""
        while self._outbound:
            route, msg = self._outbound.popleft()
            route.publish_dds(msg)


class FormationNode(Node):
    """An rclpy Node whose publishers and subscriptions join the bus when it is on
    (several nodes hosted in one lockstep process); otherwise exactly a Node.

    Messages of the types formation_base.cdr reads and writes (odometry, twists, the
    formation error) go to and come from DDS as CDR bytes converted by that codec, not by
    rclpy: the callbacks get the same message objects, subscribers elsewhere the same
    bytes (padding zeroed), at a fraction of the cost."""

    def __init__(self, *args, **kwargs):
        bus = current()
        self._bus = bus
        self._fast_cdr = os.environ.get(FAST_CDR_ENV, '1') != '0'
        super().__init__(*args, **kwargs)
        if bus is not None:
            bus.add_node(self)

    def create_publisher(self, msg_type, topic, qos_profile, **kwargs):
        publisher = super().create_publisher(msg_type, topic, qos_profile, **kwargs)
        if getattr(self, '_fast_cdr', False) and cdr.has_codec(msg_type):
            publisher.publish = _encoding_publish(publisher.publish, msg_type)
        if getattr(self, '_bus', None) is not None:
            self._bus.add_publisher(self, publisher)
        return publisher

    def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
        if getattr(self, '_bus', None) is not None and topic == '/clock':
            callback = self._bus.watch_clock(callback)   # the TimeSource's, from Node.__init__
        raw = bool(kwargs.get('raw', False))
        dds_callback = callback
        if (getattr(self, '_fast_cdr', False) and not raw and cdr.has_codec(msg_type)
                and not _takes_message_info(callback)):   # (msg, info): left to rclpy
            dds_callback = _decoding_callback(self, self.resolve_topic_name(topic),
                                              callback, msg_type)
            kwargs['raw'] = True
        subscription = super().create_subscription(msg_type, topic, dds_callback, qos_profile,
                                                   **kwargs)
        if getattr(self, '_bus', None) is not None:   # set before Node.__init__ (its /clock)
            self._bus.add_subscription(subscription, callback, raw)
        return subscription

    def destroy_publisher(self, publisher) -> bool:
        if getattr(self, '_bus', None) is not None:
            self._bus.remove_publisher(publisher)
        return super().destroy_publisher(publisher)

    def destroy_subscription(self, subscription) -> bool:
        if getattr(self, '_bus', None) is not None:
            self._bus.remove_subscription(subscription)
        return super().destroy_subscription(subscription)


def _encoding_publish(publish: Callable[[Any], None], msg_type) -> Callable[[Any], None]:
    """Publisher.publish that hands DDS formation_base.cdr's bytes of a ``msg_type``
    message; anything else (bytes, a wrong type) goes to rclpy as it is."""
    def encoded(msg) -> None:
        publish(cdr.encode(msg) if type(msg) is msg_type else msg)
    return encoded


def _decoding_callback(node: Node, topic: str, callback: Callable, msg_type) -> Callable:
    """The callback of a raw subscription: formation_base.cdr's message of the bytes, or
    rclpy's where the codec does not read them; bytes neither reads are dropped with a
    warning (a typed subscription's take drops them without one)."""
    def on_bytes(data) -> None:
        msg = cdr.decode(data, msg_type)
        if msg is None:
            try:
                msg = deserialize_message(data, msg_type)
            except Exception as error:   # rclpy's RMWError: not a message of this type
                node.get_logger().warning(
                    f'dropped a message on {topic}: {len(data)} bytes that do not read as '
                    f'{msg_type.__name__} ({str(error)[:80]})', throttle_duration_sec=5.0)
                return
        callback(msg)
    return on_bytes
