"""Fuzz the running system's surface: every subscribed topic and every parameter service.

    python -m sim_bridge.tools.fuzz_surface --robots r1,r2 --seed 1 --count 600 --time-limit 30

Started next to a running formation (scripts/launch_formation.sh), it waits for the
nodes of ``formation_base.interfaces``' node graph (the plant and each robot's chain),
then sends inputs every one of which a node must refuse:

- topics (the chain nodes' subscriptions, the plant's command topics, every robot's
  ``formation_leader``): NaN, inf, +-1e308 in each field, wrong frame_ids, unknown or
  missing joint names, empty or wrong-length JointState arrays, and valid content with a
  stamp that is zero, in the past or far in the future. ``/clock`` is left out: it is the
  time source, and a node cannot tell a wrong clock from a right one.
- parameter services (plant, leader_planner, virtual_robot, kinematic_controller,
  inner_loop): values of the wrong type, NaN, inf, out of range, unknown names, read-only
  parameters, batches of bad values (``set_parameters``) and atomic sets of good values
  (the current ones) with one bad value among them (``set_parameters_atomically``).

Content faults carry the current stamp (racing the real input) or a stamp between two
steps; every output of the chain is watched, so an answer to a stamp only the fuzzer
used is seen ("accepted"). A bad input with the current stamp cannot be told apart from
the real one by watching: the run's results, compared with a clean run's, are the test of
those (test/system/test_sys_fuzz.py). The table at the end counts per target the inputs
tried, refused, accepted, not observable, and the nodes that died (crashes).
"""
from __future__ import annotations

import argparse
import math
import random
import sys
import time
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Set, Tuple

import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import (DescribeParameters, GetParameters, ListParameters,
                                SetParameters, SetParametersAtomically)
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from diagnostic_msgs.msg import DiagnosticArray

from formation_base import interfaces as itf
from formation_base.qos import CLOCK_QOS, LATCHED_QOS, STATE_QOS
from formation_base.stamps import NS_PER_S, ns_to_stamp, stamp_to_ns

PLANT_NODE = '/plant'
DEFAULT_PERIOD_NS = 25_000_000      # used only to place "between steps" stamps [ns]
PAST_NS = 500_000_000               # a past stamp is this long before /clock [ns]
FAR_FUTURE_NS = 10_000 * NS_PER_S   # [ns] ahead of /clock
BAD_NUMBERS = (math.nan, math.inf, -math.inf, 1e308, -1e308)
MESSAGE_TYPES = {'nav_msgs/msg/Odometry': Odometry, 'sensor_msgs/msg/JointState': JointState,
                 'geometry_msgs/msg/TwistStamped': TwistStamped, 'std_msgs/msg/String': String}
# One output per chain node is enough to see what it answered (formation_error goes with
# cmd_vel, the command with cm_state).
OUTPUT_TYPES = {itf.VIRTUAL_ODOM: Odometry, itf.FORMATION_ERROR: Vector3Stamped,
                itf.CM_STATE: DiagnosticArray}
# Our own Odometry carries this in pose.covariance[35] (no node reads covariances), so
# that what we send on virtual_odom is not taken for a node's answer when heard back.
FUZZ_MARK = 4242.0


@dataclass
class Tally:
    """One target's counts."""

    tried: int = 0
    refused: int = 0
    accepted: int = 0
    unobserved: int = 0
    details: List[str] = field(default_factory=list)


# ---- what the system reads (from the node graph, not a hand copy) ------------------------
def subscribed_topics(robots: List[str]) -> Dict[str, str]:
    """Absolute topic -> message type of every topic a node of the system reads, /clock
    left out (the time source: a node cannot tell a wrong clock from a right one)."""
    topics = {}
    for robot in robots:
        for role in itf.ROLES:
            for node in itf.chain_nodes(role):
                for name in node.subscribes:
                    if name in (itf.LEADER_ODOM, itf.LEADER_VIRTUAL_ODOM):
                        continue        # a robot's odom, virtual_odom: listed for every robot
                    topics[itf.robot_topic(robot, name)] = itf.TOPIC_TYPES[name]
        for name in itf.PLANT_SUBSCRIBES:
            topics[itf.robot_topic(robot, name)] = itf.TOPIC_TYPES[name]
        # read by every other robot's virtual_robot (leader-cycle check)
        topics[itf.robot_topic(robot, itf.FORMATION_LEADER)] = \
            itf.TOPIC_TYPES[itf.FORMATION_LEADER]
    topics.pop(itf.CLOCK, None)
    return topics


def observed_outputs(robots: List[str]) -> Dict[str, type]:
    """Every chain output topic (both command topics) -> its type."""
    out = {}
    for robot in robots:
        for role in itf.ROLES:
            for node in itf.chain_nodes(role):
                for name in node.publishes:
                    if name in OUTPUT_TYPES:
                        out[itf.robot_topic(robot, name)] = OUTPUT_TYPES[name]
    return out


def robot_of(topic: str) -> str:
    return topic.split('/')[1]


# ---- messages: a valid base, then one fault --------------------------------------------
def base_message(topic: str, type_name: str):
    robot, name = robot_of(topic), topic.rsplit('/', 1)[1]
    if type_name == 'nav_msgs/msg/Odometry':
        msg = Odometry()
        msg.header.frame_id = itf.WORLD_FRAME
        msg.child_frame_id = (itf.virtual_frame(robot) if name == itf.VIRTUAL_ODOM
                              else itf.base_frame(robot))
        msg.pose.pose.orientation.w = 1.0
        msg.twist.twist.linear.x = 1.0
        msg.pose.covariance[35] = FUZZ_MARK
        return msg
    if type_name == 'sensor_msgs/msg/JointState':
        return JointState(name=list(itf.JOINT_NAMES), position=[0.0, 0.0],
                          velocity=[0.0, 0.0], effort=[0.0, 0.0])
    if type_name == 'geometry_msgs/msg/TwistStamped':
        msg = TwistStamped()
        msg.header.frame_id = itf.base_frame(robot)
        msg.twist.linear.x = 1.0
        return msg
    return String(data=robot)


def _set_path(msg, path: str, value) -> None:
    *head, last = path.split('.')
    obj = msg
    for part in head:
        obj = getattr(obj, part)
    setattr(obj, last, value)


def content_faults(topic: str, type_name: str, robots: List[str]) -> List[Tuple[str, object]]:
    """(description, fault) pairs; a fault is a function that spoils a base message."""
    faults = []
    robot = robot_of(topic)
    other = next((r for r in robots if r != robot), 'r9')
    vectors = []
    if type_name == 'nav_msgs/msg/Odometry':
        vectors = [f'pose.pose.position.{a}' for a in 'xyz'] + \
                  [f'pose.pose.orientation.{a}' for a in 'xyzw'] + \
                  [f'twist.twist.{k}.{a}' for k in ('linear', 'angular') for a in 'xyz']
        for frame in ('', 'world', 'odom', f'{robot}/base_link'):
            faults.append((f'header.frame_id={frame!r}',
                           lambda m, f=frame: _set_path(m, 'header.frame_id', f)))
        for frame in ('', itf.WORLD_FRAME, f'{other}/base_link', f'{robot}/base_link ',
                      f'{robot}/virtual' if not topic.endswith('virtual_odom')
                      else f'{robot}/base_link'):
            faults.append((f'child_frame_id={frame!r}',
                           lambda m, f=frame: _set_path(m, 'child_frame_id', f)))
        faults.append(('orientation not a unit quaternion',
                       lambda m: _set_path(m, 'pose.pose.orientation.w', 3.0)))
    elif type_name == 'geometry_msgs/msg/TwistStamped':
        vectors = [f'twist.{k}.{a}' for k in ('linear', 'angular') for a in 'xyz']
        for frame in ('world', itf.WORLD_FRAME, f'{other}/base_link') + \
                (('',) if topic.endswith(itf.CMD_VEL) else ()):
            faults.append((f'header.frame_id={frame!r}',
                           lambda m, f=frame: _set_path(m, 'header.frame_id', f)))
    elif type_name == 'sensor_msgs/msg/JointState':
        for names in ([], ['rear_wheel'], ['steering', 'steering'], ['left', 'right'],
                      ['rear_wheel', 'steering', 'front_wheel']):
            faults.append((f'name={names}', lambda m, n=names: setattr(m, 'name', n)))
        for arr in ('position', 'velocity', 'effort'):
            for length in (1, 3):
                faults.append((f'{arr} of {length}',
                               lambda m, a=arr, n=length: setattr(m, a, [0.0] * n)))
            for i in (0, 1):
                for v in BAD_NUMBERS:
                    def spoil(m, a=arr, i=i, v=v):
                        values = list(getattr(m, a))
                        values[i] = v
                        setattr(m, a, values)
                    faults.append((f'{arr}[{i}]={v!r}', spoil))
        needed = ('effort',) if topic.endswith(itf.CMD_EFFORT) else ('position', 'velocity')
        for arr in needed:
            faults.append((f'{arr} empty', lambda m, a=arr: setattr(m, a, [])))
    else:   # std_msgs/String formation_leader: only a robot name, never the publisher
        for data in ('', 'r9', robot, 'x' * 300, f'{other} '):
            faults.append((f'data={data[:12]!r}', lambda m, d=data: setattr(m, 'data', d)))
    for path in vectors:
        for v in BAD_NUMBERS:
            faults.append((f'{path}={v!r}', lambda m, p=path, v=v: _set_path(m, p, v)))
    return faults


# ---- parameters ------------------------------------------------------------------------
PARAMETER_ATTEMPTS = 3      # asks per node for its parameters (10 s each at most)

def _pv(kind: int, value) -> ParameterValue:
    v = ParameterValue(type=kind)
    attr = {ParameterType.PARAMETER_BOOL: 'bool_value',
            ParameterType.PARAMETER_INTEGER: 'integer_value',
            ParameterType.PARAMETER_DOUBLE: 'double_value',
            ParameterType.PARAMETER_STRING: 'string_value',
            ParameterType.PARAMETER_BYTE_ARRAY: 'byte_array_value',
            ParameterType.PARAMETER_BOOL_ARRAY: 'bool_array_value',
            ParameterType.PARAMETER_INTEGER_ARRAY: 'integer_array_value',
            ParameterType.PARAMETER_DOUBLE_ARRAY: 'double_array_value',
            ParameterType.PARAMETER_STRING_ARRAY: 'string_array_value'}.get(kind)
    if attr:
        setattr(v, attr, value)
    return v


WRONG_TYPES = [(ParameterType.PARAMETER_STRING, 'fuzz'), (ParameterType.PARAMETER_BOOL, True),
               (ParameterType.PARAMETER_INTEGER_ARRAY, [1, 2]),
               (ParameterType.PARAMETER_STRING_ARRAY, ['a']),
               (ParameterType.PARAMETER_BYTE_ARRAY, [b'\x00']),
               (ParameterType.PARAMETER_NOT_SET, None),
               (ParameterType.PARAMETER_DOUBLE, 0.5)]


def bad_values(descriptor, current: ParameterValue, rng: random.Random) -> List[Tuple[str, ParameterValue]]:
    """Values this parameter must refuse: read-only ones anything (their current value
    even), others wrong types, non-finite and out-of-range numbers, unknown choices."""
    if descriptor.read_only:
        return [('read-only, its current value', current)]
    kind = current.type
    out = []
    for wrong, value in WRONG_TYPES:
        if wrong == kind or (kind == ParameterType.PARAMETER_DOUBLE
                             and wrong == ParameterType.PARAMETER_INTEGER):
            continue
        if descriptor.dynamic_typing and wrong in (ParameterType.PARAMETER_DOUBLE,
                                                   ParameterType.PARAMETER_INTEGER):
            continue   # a dynamically typed number may be given either way
        if (descriptor.dynamic_typing and kind == ParameterType.PARAMETER_DOUBLE_ARRAY
                and wrong == ParameterType.PARAMETER_INTEGER_ARRAY):
            continue   # and so may a list of numbers ([1, 2] is a point as [1.0, 2.0] is)
        out.append((f'type {wrong}', _pv(wrong, value)))
    numeric = kind in (ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_INTEGER) \
        or descriptor.dynamic_typing and kind in (ParameterType.PARAMETER_DOUBLE,
                                                  ParameterType.PARAMETER_INTEGER)
    if kind == ParameterType.PARAMETER_DOUBLE or (descriptor.dynamic_typing and numeric):
        for v in (math.nan, math.inf, -math.inf):
            out.append((f'{v!r}', _pv(ParameterType.PARAMETER_DOUBLE, v)))
    if kind == ParameterType.PARAMETER_DOUBLE_ARRAY:
        out.append(('array with nan', _pv(kind, [math.nan] * max(1, len(current.double_array_value)))))
        out.append(('array with inf', _pv(kind, [math.inf] * max(1, len(current.double_array_value)))))
    for r in descriptor.floating_point_range:
        for v in (r.to_value + abs(r.to_value) + 1.0, r.from_value - abs(r.from_value) - 1.0,
                  1e308, -1e308):
            out.append((f'{v:g} out of [{r.from_value:g}, {r.to_value:g}]',
                        _pv(ParameterType.PARAMETER_DOUBLE, v)))
    for r in descriptor.integer_range:
        for v in (r.to_value + 1 + rng.randrange(1000), r.from_value - 1):
            out.append((f'{v} out of [{r.from_value}, {r.to_value}]',
                        _pv(ParameterType.PARAMETER_INTEGER, v)))
    if kind == ParameterType.PARAMETER_STRING and ' one of ' in descriptor.additional_constraints:
        out.append(('unknown choice', _pv(kind, f'bogus-{rng.randrange(10**6)}')))
    return out


class Fuzzer(Node):

    def __init__(self, robots: List[str], seed: int):
        super().__init__('fuzz_surface')
        self.robots = robots
        self.rng = random.Random(seed)
        self.tallies: Dict[str, Tally] = defaultdict(Tally)
        self.clock_ns: Optional[int] = None
        self.create_subscription(Clock, itf.CLOCK, self._on_clock, CLOCK_QOS)
        self.topics = subscribed_topics(robots)
        self.pubs = {}
        self.faults = {t: content_faults(t, ty, robots) for t, ty in self.topics.items()}
        self.received: Dict[int, int] = defaultdict(int)   # stamp [ns] -> node outputs
        self.observed = observed_outputs(robots)
        for topic, kind in self.observed.items():
            self.create_subscription(kind, topic, lambda m, t=topic: self._on_output(t, m),
                                     STATE_QOS)
        # watched: (target, stamp_ns, sent at [s wall], needs an output later than that)
        self.watched: List[Tuple[str, int, float]] = []
        self.crashed: Set[str] = set()
        self.seen_nodes: Set[str] = set()
        self.pending_params: List[tuple] = []   # (target, future, expected, request)
        self._clients_by_name: Dict[Tuple[str, str], object] = {}

    # -- observation -------------------------------------------------------------------
    def _on_clock(self, msg: Clock) -> None:
        self.clock_ns = stamp_to_ns(msg.clock)

    def _on_output(self, topic: str, msg) -> None:
        if isinstance(msg, Odometry) and msg.pose.covariance[35] == FUZZ_MARK:
            return   # our own, heard back
        self.received[stamp_to_ns(msg.header.stamp)] += 1

    def answers(self, stamp_ns: int) -> int:
        """Outputs stamped ``stamp_ns`` the nodes published (so far)."""
        return self.received.get(stamp_ns, 0)

    def node_names(self) -> Set[str]:
        return {(ns.rstrip('/') + '/' + name) for name, ns in
                self.get_node_names_and_namespaces()}

    def expected_nodes(self) -> Set[str]:
        return {PLANT_NODE} | {f'/{r}/{n.name}' for r in self.robots
                               for n in itf.CONTROLLER_NODES}

    def chain_nodes_up(self) -> Optional[Set[str]]:
        """The target nodes once the plant and every robot's chain are in the graph."""
        names = self.node_names()
        if not self.expected_nodes() <= names:
            return None
        targets = set(self.expected_nodes())
        for r in self.robots:
            refs = [f'/{r}/{n.name}' for n in itf.REFERENCE_NODES.values()
                    if f'/{r}/{n.name}' in names]
            if not refs:
                return None
            targets |= set(refs)
        return targets

    def check_alive(self, targets: Set[str]) -> bool:
        """Note target nodes gone while the plant runs (crashes); False once the plant is
        gone (the run ended)."""
        names = self.node_names()
        if PLANT_NODE not in names:
            return False
        self.crashed |= targets - names
        return True

    # -- topics --------------------------------------------------------------------------
    def open_publishers(self) -> None:
        """Publishers on every read topic, made only once the nodes are up: the plant's
        start-up waits for a publisher on each command topic, which must be the inner
        loop's, not ours."""
        self.pubs = {t: self.create_publisher(MESSAGE_TYPES[ty], t,
                                              LATCHED_QOS if t.endswith(itf.FORMATION_LEADER)
                                              else STATE_QOS)
                     for t, ty in self.topics.items()}

    def send_topic_input(self, topic: str) -> None:
        now = self.clock_ns
        tally = self.tallies[topic]
        msg = base_message(topic, self.topics[topic])
        faults = self.faults[topic]
        stamped = hasattr(msg, 'header')
        choice = self.rng.random()
        observable_stamp = None
        if stamped and choice < 0.25:
            # valid content, a stamp no real input has now: zero, past or far ahead
            kind = self.rng.choice(('zero', 'past', 'future', 'max'))
            stamp = {'zero': 0, 'past': now - PAST_NS,
                     'future': now + FAR_FUTURE_NS,
                     'max': (2 ** 31 - 1) * NS_PER_S}[kind]
            if stamp < 0:
                stamp = now + FAR_FUTURE_NS
            observable_stamp = stamp
            what = f'stamp {kind}'
        else:
            what, fault = faults[self.rng.randrange(len(faults))]
            fault(msg)
            stamp = now
            if stamped and self.rng.random() < 0.5:
                stamp = now + DEFAULT_PERIOD_NS // 2 + self.rng.randrange(1, 1000)  # between steps
                observable_stamp = stamp
        if stamped:
            msg.header.stamp = ns_to_stamp(stamp)
        self.pubs[topic].publish(msg)
        tally.tried += 1
        if observable_stamp is None or topic.endswith((itf.CMD_EFFORT, itf.CMD_DRIVE)):
            tally.unobserved += 1   # the plant's outputs carry its own stamps
        else:   # answers to that stamp so far (a past or zero stamp had real ones)
            self.watched.append((topic, observable_stamp, self.answers(observable_stamp)))

    def settle_topics(self) -> None:
        for topic, stamp, before in self.watched:
            tally = self.tallies[topic]
            if self.answers(stamp) > before:
                tally.accepted += 1
                tally.details.append(f'stamp {stamp} answered')
            else:
                tally.refused += 1
        self.watched = []

    # -- parameters ------------------------------------------------------------------------
    def _client(self, node: str, srv_type, name: str):
        client = self.create_client(srv_type, f'{node}/{name}')
        return client

    def call(self, client, request, timeout: float = 10.0):
        if not client.wait_for_service(timeout_sec=timeout):
            return None
        future = client.call_async(request)
        rclpy.spin_until_future_complete(self, future, timeout_sec=timeout)
        return future.result()

    def parameter_surface(self, node: str):
        """(names, descriptors, current values) of a node's parameters."""
        listed = self.call(self._client(node, ListParameters, 'list_parameters'),
                           ListParameters.Request())
        if listed is None:
            return None
        names = list(listed.result.names)
        described = self.call(self._client(node, DescribeParameters, 'describe_parameters'),
                              DescribeParameters.Request(names=names))
        values = self.call(self._client(node, GetParameters, 'get_parameters'),
                           GetParameters.Request(names=names))
        if described is None or values is None:
            return None
        return names, list(described.descriptors), list(values.values)

    def parameter_requests(self, node: str) -> List[Tuple[object, object, int]]:
        """(service type, request, number of results) for one node, shuffled."""
        surface = self.parameter_surface(node)
        if surface is None:
            return []
        names, descriptors, values = surface
        single = []
        writable_now = []
        for name, d, v in zip(names, descriptors, values):
            for _what, value in bad_values(d, v, self.rng):
                single.append(ParameterMsg(name=name, value=value))
            if not d.read_only and name != 'use_sim_time':
                writable_now.append(ParameterMsg(name=name, value=v))
        for i in range(6):   # unknown names
            name = self.rng.choice(('fuzz_', 'K1', 'speed.', 'trajectory.', '')) + \
                (f'{self.rng.randrange(10**6)}' if i else '')
            single.append(ParameterMsg(name=name, value=_pv(ParameterType.PARAMETER_DOUBLE,
                                                            1.0)))
        self.rng.shuffle(single)
        requests = []
        for i in range(0, len(single), 8):   # batches of up to 8 bad values
            batch = single[i:i + 8]
            requests.append((SetParameters, SetParameters.Request(parameters=batch), len(batch)))
        for bad in single[:max(3, len(single) // 4)]:   # atomic: good ones, one bad
            others = [p for p in writable_now if p.name != bad.name]   # else the good wins
            good = self.rng.sample(others, min(len(others), 4))
            params = good + [bad]
            self.rng.shuffle(params)
            requests.append((SetParametersAtomically,
                             SetParametersAtomically.Request(parameters=params), 1))
        self.rng.shuffle(requests)
        return requests

    def send_parameter_request(self, node: str, srv_type, request, expected: int) -> None:
        name = 'set_parameters' if srv_type is SetParameters else 'set_parameters_atomically'
        client = self._clients_by_name.setdefault(
            (node, name), self._client(node, srv_type, name))
        future = client.call_async(request)
        self.pending_params.append((f'{node} parameters', future, expected, request))
        self.tallies[f'{node} parameters'].tried += expected

    def settle_parameters(self, deadline: float) -> None:
        while self.pending_params and time.monotonic() < deadline:
            if all(f.done() for _t, f, _n, _r in self.pending_params):
                break
            rclpy.spin_once(self, timeout_sec=0.05)
        for target, future, expected, request in self.pending_params:
            tally = self.tallies[target]
            if not future.done() or future.result() is None:
                tally.unobserved += expected
                continue
            response = future.result()
            results = response.results if hasattr(response, 'results') else [response.result]
            for i, r in enumerate(results):
                if r.successful:
                    tally.accepted += 1
                    sent = request.parameters if len(results) == 1 else [request.parameters[i]]
                    tally.details.append(', '.join(
                        f'{p.name}={Parameter.from_parameter_msg(p).value!r}' for p in sent))
                else:
                    tally.refused += 1
        self.pending_params = []


def table(fuzzer: Fuzzer, targets: Set[str]) -> str:
    rows = ['| target | tried | refused | accepted | not observable | crashes |',
            '|---|---:|---:|---:|---:|---:|']
    for name in sorted(fuzzer.tallies):
        t = fuzzer.tallies[name]
        node = name.split(' ')[0] if name.endswith('parameters') else None
        crashes = int(node in fuzzer.crashed) if node else 0
        rows.append(f'| {name} | {t.tried} | {t.refused} | {t.accepted} | {t.unobserved} | '
                    f'{crashes} |')
    total = [sum(getattr(t, k) for t in fuzzer.tallies.values())
             for k in ('tried', 'refused', 'accepted', 'unobserved')]
    rows.append(f'| **all** | {total[0]} | {total[1]} | {total[2]} | {total[3]} | '
                f'{len(fuzzer.crashed)} |')
    return '\n'.join(rows)


def round_robin(per_node: Dict[str, list]) -> list:
    """Every node's requests (each list already shuffled) taken in turn, so that a run
    that ends before all are sent has still reached every node; popped from the end."""
    turns = []
    for i in range(max((len(r) for r in per_node.values()), default=0)):
        turns += [reqs[i] for _node, reqs in sorted(per_node.items()) if i < len(reqs)]
    return turns[::-1]


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--count', type=int, default=600,
                   help='topic inputs to send (parameter requests come on top)')
    p.add_argument('--time-limit', type=float, default=60.0, help='[s wall], all included')
    p.add_argument('--robots', default='r1,r2', help='comma-separated robot names')
    p.add_argument('--rate', type=float, default=300.0, help='topic inputs per second [1/s]')
    p.add_argument('--no-parameters', action='store_true')
    return p.parse_args(argv)


def run(argv=None) -> int:
    opts = parse_args(argv)
    robots = [r for r in opts.robots.split(',') if r]
    start = time.monotonic()
    deadline = start + opts.time_limit
    rclpy.init()
    fuzzer = Fuzzer(robots, opts.seed)
    try:
        targets = None
        while targets is None and time.monotonic() < deadline:
            rclpy.spin_once(fuzzer, timeout_sec=0.1)
            targets = fuzzer.chain_nodes_up()
        if targets is None:
            print(f'fuzz_surface: the nodes of {robots} did not come up', file=sys.stderr)
            return 2
        print(f'fuzz_surface: {len(targets)} nodes, {len(fuzzer.topics)} topics '
              f'(/clock left out), seed {opts.seed}', flush=True)
        fuzzer.open_publishers()
        requests = []
        if not opts.no_parameters:
            # A node may not answer its parameter services yet (the plant builds its world
            # before it spins): ask again, a few times, within the time limit.
            unanswered = sorted(targets)
            per_node = {}
            for _attempt in range(PARAMETER_ATTEMPTS):
                if not unanswered or time.monotonic() > deadline:
                    break
                later = []
                for node in unanswered:
                    surface = fuzzer.parameter_requests(node)
                    if surface:
                        per_node[node] = [(node, *r) for r in surface]
                    else:
                        later.append(node)
                unanswered = later
            if unanswered:
                print(f'fuzz_surface: no parameter services answered on {unanswered}',
                      flush=True)
            requests = round_robin(per_node)
        topics = sorted(fuzzer.topics)
        sent, last_check, running = 0, 0.0, True
        period = 1.0 / opts.rate
        next_send = time.monotonic()
        while running and time.monotonic() < deadline and (sent < opts.count or requests):
            for _ in range(20):   # take what has come in (outputs, /clock) before sending
                rclpy.spin_once(fuzzer, timeout_sec=0.0)
            now = time.monotonic()
            if now - last_check > 0.2:
                last_check = now
                running = fuzzer.check_alive(targets)
            if now < next_send:
                time.sleep(min(period, next_send - now))
                continue
            next_send += period
            if requests and fuzzer.rng.random() < 0.3:
                fuzzer.send_parameter_request(*requests.pop())
            # topics only once the run is some steps in (a past stamp must exist)
            if sent < opts.count and fuzzer.clock_ns is not None \
                    and fuzzer.clock_ns >= PAST_NS:
                fuzzer.send_topic_input(topics[sent % len(topics)])
                sent += 1
        settle = time.monotonic() + 1.0
        while time.monotonic() < settle:
            rclpy.spin_once(fuzzer, timeout_sec=0.05)
        fuzzer.check_alive(targets)
        fuzzer.settle_parameters(min(deadline + 5.0, time.monotonic() + 10.0))
        fuzzer.settle_topics()
        print(table(fuzzer, targets), flush=True)
        accepted = [f'{n}: {t.details[:3]}' for n, t in fuzzer.tallies.items() if t.accepted]
        if accepted:
            print('fuzz_surface: ACCEPTED bad input: ' + '; '.join(accepted), flush=True)
        if fuzzer.crashed:
            print(f'fuzz_surface: nodes died: {sorted(fuzzer.crashed)}', flush=True)
        return 1 if accepted or fuzzer.crashed else 0
    finally:
        fuzzer.destroy_node()
        rclpy.try_shutdown()


def main(argv=None):
    sys.exit(run(argv))


if __name__ == '__main__':
    main()
