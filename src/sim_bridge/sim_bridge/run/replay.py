"""Replay a recorded run's plant topics into fresh controller nodes; compare their commands.

    python -m sim_bridge.run.replay BAG [--robots r1,r2] [--scenario quick]
        [--params-file FILE ...] [--no-run-overrides] [--mode M] [--set NODE:NAME=VALUE ...]
        [--leader R] [--topics cmd_vel,formation_error,...] [--until S]
        [--step-timeout S] [--log-dir DIR] [--max-report N]

A regression check: the bag of a lockstep run (``sim_bridge.run.launcher``) holds, per control
step t_k, what the plant published (``/clock``, ``/ri/odom``, ``/ri/joint_states``) and what
the controllers answered (``/ri/virtual_odom``, ``/ri/cmd_vel``, ``/ri/formation_error``,
``/ri/cmd_effort`` or ``/ri/cmd_drive``, ``/ri/cm_state``). This starts, per robot, a fresh
reference node (leader_planner for the leader, virtual_robot for a follower), a
kinematic_controller and an inner_loop, with the run's parameters (the scenario's params
file, then the run's ``launch_overrides.yaml`` found next to the bag, then any
``--params-file``/``--set``, later files winning), and feeds them the plant's recorded
messages, as the recorded bytes, step by step: the inputs stamped t_k are published, then
the harness waits until every node has answered t_k before it publishes t_{k+1} (what
lockstep guarantees the nodes in the real run). Nothing depends on wall-clock timing.

The answers are compared with the recorded ones per topic and stamp: one answer per stamp,
and either the serialized CDR bytes are identical, or, decoded, every field is identical
(stamps, frame ids, strings, array lengths, every float by its IEEE bits: a tolerance of
zero). The second case exists because the CDR serializer does not clear the alignment
padding after a string or a byte field (e.g. after an empty ``header.frame_id`` or
``DiagnosticStatus.level`` in ``cm_state``): those 1-7 bytes carry whatever the buffer held
before, so byte equality of a message with padding is luck, not a property of the nodes.
A difference is reported with the differing fields decoded; the exit code is 0 when
everything is equal, 1 on any mismatch (different, missing or unexpected output), 2 when
the replay cannot be set up (bad arguments, nodes that do not start or die).

Why it is deterministic: every node of the chain is event-driven and computes from the
stamps and contents of its inputs only (no wall clock, no "now"); each answers a stamp
once, and answers a repeat of the stamp it answered last with the very same messages, so the
harness may re-send a step's inputs (a message lost to a discovery match completed just
too late) and the repeat travels down the chain to the node that missed it, without
changing anything; equal repeated answers count as one. Before the first step the harness
waits until the graph shows every link of the chain; if step 0 is still not answered in
full, the nodes are restarted fresh and step 0 replayed.

Gaps in the recording (see ``recording_gaps``): answers after a topic's last recorded one
(the plant does not wait for the answers to its final state) and answers the recorder
lost while the chain demonstrably answered that step are not compared ("unrecorded");
a step the recorded chain did not answer at all (a fault of that run) is reported, and
the replay's answers there count as mismatches. Not replayed: parameter changes made
during the run (scenario events such as formation switches); the report says so when the
run's launch_overrides.yaml lists event times.
"""
from __future__ import annotations

import argparse
import math
import os
import struct
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

import yaml

from formation_base.stamps import stamp_to_ns
from sim_bridge.bag.errors import BagError
from sim_bridge.bag.reader import decode, message_class, open_bag
from formation_base.interfaces import (CMD_DRIVE, CMD_EFFORT, COMMAND, CONTROLLER_NODES,
                                       REFERENCE_NODES)
from sim_bridge.run.launcher import Supervisor, robot_node_specs

PLANT_INPUTS = ('odom', 'joint_states')           # per robot, plus /clock
COMPARED = ('virtual_odom', 'cmd_vel', 'formation_error', 'cmd_effort', 'cmd_drive',
            'cm_state')                          # per robot, those present in the bag
# The QoS of docs/interfaces.md: state topics reliable keep-last 10, /clock keep-last 1.
STATE_DEPTH = 10
RECEIVE_DEPTH = 1000     # the harness's own subscriptions: never drop an answer


class ReplaySetupError(RuntimeError):
    """The replay could not be set up or run (the message says why): exit code 2."""


# ------------------------------------------------------------------ bag contents
def stamp_ns_of(type_name: str, data: bytes) -> Optional[int]:
    """Header stamp (or Clock.clock) of a serialized message in integer ns, None if none."""
    msg = decode(type_name, data)
    stamp = msg.clock if type_name == 'rosgraph_msgs/msg/Clock' else \
        getattr(getattr(msg, 'header', None), 'stamp', None)
    return None if stamp is None else stamp_to_ns(stamp)


@dataclass
class Step:
    """The plant's messages stamped t_k, in recorded order: [(topic, bytes)]."""
    stamp_ns: int
    inputs: List[Tuple[str, bytes]] = field(default_factory=list)


@dataclass
class RecordedRun:
    steps: List[Step]
    types: Dict[str, str]                          # topic -> type name
    outputs: Dict[str, Dict[int, List[bytes]]]     # compared topic -> stamp -> [bytes]
    input_topics: List[str]
    robots_in_bag: List[str]
    followers_in_bag: List[str]                    # robots with /<r>/formation_leader
    # Compared topic -> step stamps with no recorded answer (not after the last one):
    dropped: Dict[str, set] = field(default_factory=dict)   # the chain answered, the
    #   recorder lost it (another answer of the same or a downstream node is recorded)
    skipped: Dict[str, set] = field(default_factory=dict)   # the recorded chain did not
    #   answer this step at all (its state then differs from a chain that did)


# Which node publishes what, and which nodes consume its answers (per robot): an answer
# of a node at t_k proves that every node upstream of it answered t_k too.
NODE_OUTPUTS = {
    'reference': REFERENCE_NODES['leader'].publishes,
    CONTROLLER_NODES[0].name: CONTROLLER_NODES[0].publishes,
    CONTROLLER_NODES[1].name: tuple(t for t in CONTROLLER_NODES[1].publishes if t != COMMAND)
    + (CMD_EFFORT, CMD_DRIVE)}
DOWNSTREAM = {'reference': tuple(n.name for n in CONTROLLER_NODES),
              CONTROLLER_NODES[0].name: (CONTROLLER_NODES[1].name,),
              CONTROLLER_NODES[1].name: ()}


def _classify_gaps(run: RecordedRun, answered: Dict[str, set]) -> None:
    stamps = [s.stamp_ns for s in run.steps]
    node_of = {name: node for node, names in NODE_OUTPUTS.items() for name in names}
    for topic, recorded in run.outputs.items():
        if not recorded:
            continue
        robot, name = topic.split('/')[1:]
        node = node_of.get(name)
        evidence = [f'/{robot}/{n}' for g in ((node,) + DOWNSTREAM[node] if node else ())
                    for n in NODE_OUTPUTS[g]]
        last = max(recorded)
        for stamp in stamps:
            if stamp > last or stamp in recorded:
                continue
            proven = any(stamp in answered.get(t, ()) for t in evidence)
            (run.dropped if proven else run.skipped).setdefault(topic, set()).add(stamp)


def robots_of_bag(topics: Iterable[str]) -> List[str]:
    """Robots whose plant topics (/<r>/odom and /<r>/joint_states) the bag holds, sorted."""
    topics = set(topics)
    names = {t.split('/')[1] for t in topics if t.count('/') == 2 and t.endswith('/odom')}
    return sorted(r for r in names if f'/{r}/joint_states' in topics)


def load_recorded_run(bag, robots: Sequence[str], compared: Sequence[str] = COMPARED,
                      until_s: Optional[float] = None) -> RecordedRun:
    """Read the plant inputs (grouped per stamp) and the recorded answers to compare."""
    reader = open_bag(bag)
    topics = reader.topics
    in_bag = robots_of_bag(topics)
    unknown = [r for r in robots if r not in in_bag]
    if unknown:
        raise ReplaySetupError(f'robots {unknown} have no /<r>/odom and /<r>/joint_states in '
                               f'{bag} (it has plant topics for {in_bag or "no robot"})')
    if '/clock' not in topics:
        raise ReplaySetupError(f'{bag} has no /clock: not a recording of the plant')
    # Every robot's plant topics are played (a follower's virtual robot needs its
    # leader's odometry even when only the follower is checked).
    inputs = ['/clock'] + [f'/{r}/{name}' for r in in_bag for name in PLANT_INPUTS]
    outputs = [f'/{r}/{name}' for r in robots for name in compared if f'/{r}/{name}' in topics]
    # Every answer of the chain is read (compared or not): evidence of which steps it
    # answered, to tell a message the recorder lost from a step the chain skipped.
    chain = outputs + [f'/{r}/{name}' for r in robots for name in COMPARED
                       if f'/{r}/{name}' in topics and f'/{r}/{name}' not in outputs]
    types = {t: topics[t].type for t in inputs + chain}
    steps: Dict[int, Step] = {}
    recorded: Dict[str, Dict[int, List[bytes]]] = {t: {} for t in outputs}
    answered: Dict[str, set] = {t: set() for t in chain}
    for topic, type_name, _log_ns, _pub_ns, data in reader.messages(inputs + chain):
        stamp = stamp_ns_of(type_name, data)
        if stamp is None:
            raise ReplaySetupError(f'{topic}: {type_name} has no header stamp')
        if topic in answered:
            answered[topic].add(stamp)
            if topic in recorded:
                recorded[topic].setdefault(stamp, []).append(bytes(data))
        else:
            steps.setdefault(stamp, Step(stamp)).inputs.append((topic, bytes(data)))
    ordered = [steps[s] for s in sorted(steps)]
    if not ordered:
        raise ReplaySetupError(f'{bag}: no plant messages to replay')
    if until_s is not None:
        last = ordered[0].stamp_ns + int(round(until_s * 1e9))
        ordered = [s for s in ordered if s.stamp_ns <= last]
        recorded = {t: {s: v for s, v in by.items() if s <= last} for t, by in recorded.items()}
    followers = [r for r in in_bag if f'/{r}/formation_leader' in topics]
    run = RecordedRun(ordered, types, recorded, inputs, in_bag, followers)
    _classify_gaps(run, answered)
    return run


# ------------------------------------------------------------------ field diffs
def _leaves(value, path=''):
    """(path, leaf value) of a ROS message, recursively (arrays element by element)."""
    if hasattr(value, 'get_fields_and_field_types'):
        for name in value.get_fields_and_field_types():
            yield from _leaves(getattr(value, name), f'{path}.{name}' if path else name)
    elif isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
        yield path, value
    else:
        items = list(value)
        yield f'{path}.len', len(items)
        for i, item in enumerate(items):
            yield from _leaves(item, f'{path}[{i}]')


def _same(a, b) -> bool:
    """Equal to the last bit (floats compared by their IEEE bits: -0.0 != 0.0)."""
    if isinstance(a, float) and isinstance(b, float):
        return struct.pack('<d', a) == struct.pack('<d', b)
    return a == b


def field_differences(type_name: str, recorded: bytes, replayed: bytes) -> List[str]:
    """Lines 'field: recorded -> replayed (diff)' for the fields that differ (empty: none)."""
    a = dict(_leaves(decode(type_name, recorded)))
    b = dict(_leaves(decode(type_name, replayed)))
    lines = []
    for key in list(a) + [k for k in b if k not in a]:
        va, vb = a.get(key, '<absent>'), b.get(key, '<absent>')
        if _same(va, vb):
            continue
        extra = ''
        if isinstance(va, float) and isinstance(vb, float) and math.isfinite(va - vb):
            extra = f' (diff {vb - va:+.3e})'
        lines.append(f'{key}: {va!r} -> {vb!r}{extra}')
    return lines


# ------------------------------------------------------------------ the report
@dataclass
class Mismatch:
    topic: str
    stamp_ns: int
    kind: str            # 'different', 'missing', 'unexpected', 'count'
    details: List[str] = field(default_factory=list)

    def describe(self) -> str:
        head = f'{self.topic} @ t={self.stamp_ns * 1e-9:.3f} s ({self.stamp_ns} ns): {self.kind}'
        return '\n'.join([head] + [f'    {d}' for d in self.details])


@dataclass
class TopicResult:
    topic: str
    recorded: int = 0      # stamps with a recorded answer
    replayed: int = 0      # stamps with a replayed answer
    identical: int = 0     # stamps whose answers are byte-identical
    equal: int = 0         # ... or differ in padding bytes only (every field bit-identical)
    mismatches: int = 0
    unrecorded: int = 0    # answers the bag lacks: after its last one, or lost by the recorder


@dataclass
class ReplayReport:
    bag: str
    robots: List[str]
    steps: int
    wall_s: float
    topics: Dict[str, TopicResult]
    mismatches: List[Mismatch]
    log_dir: str
    params_files: List[str]
    notes: List[str] = field(default_factory=list)
    restarts: int = 0      # fresh node sets needed before step 0 was answered in full
    # The raw material, for callers that check further: topic -> stamp -> [CDR bytes].
    recorded: Dict[str, Dict[int, List[bytes]]] = field(default_factory=dict, repr=False)
    produced: Dict[str, Dict[int, List[bytes]]] = field(default_factory=dict, repr=False)
    types: Dict[str, str] = field(default_factory=dict, repr=False)

    @property
    def ok(self) -> bool:
        return not self.mismatches and all(r.recorded > 0 for r in self.topics.values())

    def format(self, max_report: int = 10) -> str:
        lines = [f'replay of {self.bag}: {self.steps} steps into fresh nodes for '
                 f"{', '.join(self.robots)} in {self.wall_s:.1f} s wall",
                 'parameters: ' + ' then '.join(self.params_files),
                 f'{"topic":<24} {"recorded":>8} {"replayed":>8} {"same bytes":>10} '
                 f'{"same fields":>11} {"mismatch":>8} {"unrecorded":>10}']
        for r in self.topics.values():
            lines.append(f'{r.topic:<24} {r.recorded:>8} {r.replayed:>8} {r.identical:>10} '
                         f'{r.equal:>11} {r.mismatches:>8} {r.unrecorded:>10}')
        lines.append('(same fields: every decoded field bit-identical, the serialized bytes '
                     'differ in CDR padding only; unrecorded: answers with nothing to compare '
                     "to, after the topic's last recorded answer or lost by the recorder)")
        lines += self.notes
        if self.mismatches:
            first: Dict[str, Mismatch] = {}
            for m in self.mismatches:
                first.setdefault(m.topic, m)
            lines.append(f'MISMATCH: {len(self.mismatches)} (topic, stamp) pairs differ; first '
                         'per topic: ' + ', '.join(f'{t} at t={m.stamp_ns * 1e-9:.3f} s'
                                                   for t, m in first.items()))
            for m in self.mismatches[:max_report]:
                lines.append(m.describe())
            if len(self.mismatches) > max_report:
                lines.append(f'... and {len(self.mismatches) - max_report} more')
            lines.append(f'node logs: {self.log_dir}')
        elif self.ok:
            lines.append('OK: every replayed answer equals the recorded one (same stamp, every '
                         'field to the last bit)')
        else:
            lines.append('FAILED: a compared topic has no recorded answers')
        return '\n'.join(lines)


def _distinct(type_name: str, answers: List[bytes]) -> List[bytes]:
    """The answers at one stamp with repeats of an equal one dropped: a node sends its
    answer again, unchanged, when its input is repeated (formation_base LastAnswer)."""
    kept: List[bytes] = []
    for data in answers:
        if not any(data == k or not field_differences(type_name, k, data) for k in kept):
            kept.append(data)
    return kept


def compare(run: RecordedRun, produced: Dict[str, Dict[int, List[bytes]]]) -> Tuple[
        Dict[str, TopicResult], List[Mismatch]]:
    """Per topic and stamp: identical bytes, identical fields, different, missing, unexpected."""
    results: Dict[str, TopicResult] = {}
    mismatches: List[Mismatch] = []
    for topic, recorded in run.outputs.items():
        mine = produced.get(topic, {})
        result = results[topic] = TopicResult(topic, len(recorded), len(mine))
        type_name = run.types[topic]
        last_recorded = max(recorded, default=None)
        for stamp in sorted(set(recorded) | set(mine)):
            rec = _distinct(type_name, recorded.get(stamp, []))
            rep = _distinct(type_name, mine.get(stamp, []))
            if not rec and (last_recorded is None or stamp > last_recorded
                            or stamp in run.dropped.get(topic, ())):
                # After the topic's last recorded answer: the plant does not wait for the
                # answers to the last state it publishes and the launcher then stops the
                # nodes and the recorder, so the bag may end before them. Or the chain
                # demonstrably answered this step and the recorder lost the message.
                # Nothing to compare with; counted, not a mismatch.
                result.unrecorded += 1
                continue
            if len(rec) == 1 and len(rep) == 1:
                if rec[0] == rep[0]:
                    result.identical += 1
                    continue
                diffs = field_differences(type_name, rec[0], rep[0])
                if not diffs:
                    result.equal += 1
                    continue
                problem = Mismatch(topic, stamp, 'different', diffs)
            elif not rep:
                problem = Mismatch(topic, stamp, 'missing', ['recorded, not answered'])
            elif not rec:
                problem = Mismatch(topic, stamp, 'unexpected', [
                    'answered, but the recorded chain did not answer this step (see the '
                    'note on skipped steps)' if stamp in run.skipped.get(topic, ())
                    else 'answered, but no recorded answer at this stamp'])
            else:
                problem = Mismatch(topic, stamp, 'count', [
                    f'{len(rec)} recorded answers, {len(rep)} replayed (one per stamp expected)'])
            result.mismatches += 1
            mismatches.append(problem)
    mismatches.sort(key=lambda m: (m.stamp_ns, m.topic))
    return results, mismatches


def recording_gaps(run: RecordedRun) -> List[str]:
    """Notes on the steps the bag has no answer for (before the topic's last answer).

    Two causes, told apart by the other answers of the same step (an answer of a node at
    t_k proves that the nodes upstream of it answered t_k):

    * skipped: the recorded chain did not answer the step. In lockstep every step is
      answered, so this is a fault of the recorded run (e.g. t = 0 published before a link
      between two nodes had matched; the plant's log then says 'no command stamped').
      The nodes' internal state (PID integrators, identification) then differs from a
      chain that saw every step: such a recording cannot be reproduced step for step.
    * dropped: the chain answered and the recorder lost the message (e.g. a recorder that
      fell more than a publisher's keep-last depth behind). Harmless for the replay: that
      stamp has nothing to compare with.
    """
    notes = []
    for label, gaps_of, consequence in (
            ('the recorded controllers skipped steps (no answer of the node or of any node '
             'after it)', run.skipped, 'see the run\'s plant.log ("no command stamped"); a '
             'run with skipped steps cannot be reproduced step for step'),
            ('the recorder lost answers (the chain answered those steps)', run.dropped,
             'not compared')):
        by_gaps: Dict[Tuple[int, ...], List[str]] = {}
        for topic, gaps in gaps_of.items():
            by_gaps.setdefault(tuple(sorted(gaps)), []).append(topic)
        if not by_gaps:
            continue
        parts = []
        for gaps, topics in by_gaps.items():
            shown = ', '.join(f'{g * 1e-9:.3f}' for g in gaps[:5])
            parts.append(f"{', '.join(topics)} at t = {shown}{' ...' if len(gaps) > 5 else ''} s")
        notes.append(f'note: {label}: ' + '; '.join(parts) + f'; {consequence}.')
    return notes


# ------------------------------------------------------------------ nodes
def node_specs(robots: Dict[str, str], params_files: Sequence[Path]):
    """ProcessSpec per node: reference, kinematic_controller, inner_loop for each robot."""
    params = []
    for path in params_files:
        params += ['--params-file', str(path)]
    return [spec for robot, role in robots.items()
            for spec in robot_node_specs(robot, role, params)]


def _settings_file(path: Path, settings: Sequence[str], mode: Optional[str],
                   robots: Iterable[str]) -> Optional[Path]:
    """A params file from --mode and --set NODE:NAME=VALUE (NODE like r2/inner_loop)."""
    entries: Dict[str, dict] = {}
    if mode is not None:
        for robot in robots:
            entries.setdefault(f'/{robot}/inner_loop', {})['mode'] = mode
    for item in settings:
        node, sep, assignment = item.partition(':')
        name, eq, value = assignment.partition('=')
        if not sep or not eq or not node or not name:
            raise ReplaySetupError(f'--set {item!r}: expected NODE:NAME=VALUE, '
                                   'e.g. r2/inner_loop:speed.kp=5000.0')
        entries.setdefault('/' + node.strip('/'), {})[name] = yaml.safe_load(value)
    if not entries:
        return None
    path.write_text(yaml.safe_dump({n: {'ros__parameters': p} for n, p in entries.items()},
                                   sort_keys=False))
    return path


# ------------------------------------------------------------------ the harness
class _Harness:
    """An rclpy node in its own context: publishes the plant, collects the answers raw."""

    def __init__(self, run: RecordedRun, expected: Sequence[str]):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(f'bag_replay_{os.getpid()}', context=self.context,
                                      start_parameter_services=False)
        self.name = self.node.get_fully_qualified_name()
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        reliable = dict(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        self.pubs = {}
        for topic in run.input_topics:
            depth = 1 if topic == '/clock' else STATE_DEPTH
            self.pubs[topic] = self.node.create_publisher(
                message_class(run.types[topic]), topic, QoSProfile(depth=depth, **reliable))
        self.types = run.types
        self.produced: Dict[str, Dict[int, List[bytes]]] = {t: {} for t in expected}
        self.subs = []
        for topic in expected:
            self.subs.append(self.node.create_subscription(
                message_class(run.types[topic]), topic,
                lambda data, t=topic: self._on_answer(t, data),
                QoSProfile(depth=RECEIVE_DEPTH, **reliable), raw=True))

    def _on_answer(self, topic: str, data: bytes) -> None:
        stamp = stamp_ns_of(self.types[topic], data)
        self.produced[topic].setdefault(stamp, []).append(bytes(data))

    def spin(self, seconds: float) -> None:
        self.executor.spin_once(timeout_sec=seconds)

    def publish(self, step: Step) -> None:
        for topic, data in step.inputs:
            self.pubs[topic].publish(data)

    def answered(self, stamp_ns: int) -> List[str]:
        """Expected topics that have not answered stamp_ns yet."""
        return [t for t, by in self.produced.items() if stamp_ns not in by]

    def reset(self) -> None:
        """Forget every answer (the nodes were restarted); late ones are spun off first."""
        end = time.monotonic() + 0.2
        while time.monotonic() < end:
            self.spin(0.02)
        for by in self.produced.values():
            by.clear()

    def _endpoints(self, topic: str, kind: str) -> set:
        infos = (self.node.get_subscriptions_info_by_topic(topic) if kind == 'sub'
                 else self.node.get_publishers_info_by_topic(topic))
        return {(i.node_namespace.rstrip('/') + '/' + i.node_name) for i in infos}

    def connected(self, chain: Dict[str, str]) -> List[str]:
        """What discovery has not connected yet (empty when ready).

        Every node's inputs and outputs must be in the graph (the links between the
        nodes included, e.g. virtual_robot -> kinematic_controller), and each of the
        harness's publishers matched with every subscriber the graph shows.
        """
        waiting = []
        odom_topics = [t for t in self.pubs if t.endswith('/odom')]
        for robot, role in chain.items():
            ns = f'/{robot}'
            reference = f"{ns}/{REFERENCE_NODES[role].name}"
            links = [(f'{ns}/odom', 'sub', f'{ns}/kinematic_controller'),
                     (f'{ns}/virtual_odom', 'sub', f'{ns}/kinematic_controller'),
                     (f'{ns}/virtual_odom', 'pub', reference),
                     (f'{ns}/cmd_vel', 'pub', f'{ns}/kinematic_controller'),
                     (f'{ns}/cmd_vel', 'sub', f'{ns}/inner_loop'),
                     (f'{ns}/joint_states', 'sub', f'{ns}/inner_loop')]
            if role == 'leader':
                links.append((f'{ns}/odom', 'sub', reference))
            elif not any(reference in self._endpoints(t, 'sub') for t in odom_topics):
                waiting.append(f'{reference} (not subscribed to a leader odom yet)')
            waiting += [f'{topic} ({node} not {"subscribed" if kind == "sub" else "publishing"})'
                        for topic, kind, node in links
                        if node not in self._endpoints(topic, kind)]
        for topic, pub in self.pubs.items():
            # Every subscriber the graph shows must be matched; the chain's own plant
            # topics and /clock must have one at least (another robot's may have none).
            others = len(self._endpoints(topic, 'sub') - {self.name})
            needed = topic == '/clock' or topic.split('/')[1] in chain
            if pub.get_subscription_count() < max(others, int(needed)):
                waiting.append(f'{topic} (harness publisher not matched yet)')
        waiting += [f'{s.topic_name} (no publisher)' for s in self.subs
                    if self.node.count_publishers(s.topic_name) == 0]
        return waiting

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


@dataclass
class _ReplayPlan:
    """What a replay needs before any node starts: the recording and the run's setup."""
    bag: Path
    run: RecordedRun
    robots: List[str]
    chain: Dict[str, str]             # robot -> 'leader' or 'follower'
    files: List[Path]                 # params files, in the order the nodes read them
    overrides: Optional[Path]         # the run's launch_overrides.yaml, if it is used
    log_dir: Path
    expected: List[str]               # the answers to collect and compare


def _plan_replay(bag: Path, robots: Optional[Sequence[str]], roles: Optional[Dict[str, str]],
                 params_files: Sequence[Path], run_overrides: bool, compared: Sequence[str],
                 until_s: Optional[float], log_dir: Optional[Path]) -> _ReplayPlan:
    """Load the recorded run and settle roles, params files and log dir, so that every
    argument problem is refused (ReplaySetupError) before a node is started."""
    topics_in_bag = open_bag(bag).topics
    robots = list(robots) if robots else robots_of_bag(topics_in_bag)
    run = load_recorded_run(bag, robots, compared, until_s)
    if roles is None:
        roles = {r: 'follower' if r in run.followers_in_bag else 'leader' for r in robots}
    missing_roles = [r for r in robots if roles.get(r) not in REFERENCE_NODES]
    if missing_roles:
        raise ReplaySetupError(f'no role (leader/follower) for {missing_roles}')
    files = [Path(p) for p in params_files]
    overrides = bag.parent / 'launch_overrides.yaml'
    if not (run_overrides and overrides.is_file()):
        overrides = None
    if overrides is not None:
        # The scenario's file first, the launch's choices after it (as the launcher does);
        # extra files given by the caller come from params_files in their own order.
        files = files[:1] + [overrides] + files[1:]
    for f in files:
        if not f.is_file():
            raise ReplaySetupError(f'params file {f} does not exist')
    log_dir = Path(log_dir) if log_dir else Path(tempfile.mkdtemp(prefix='bag-replay-'))
    (log_dir / 'logs').mkdir(parents=True, exist_ok=True)
    expected = [t for t in run.outputs]
    if not expected:
        raise ReplaySetupError(f'{bag} holds none of {list(compared)} for {robots}')
    return _ReplayPlan(bag, run, robots, {r: roles[r] for r in robots}, files, overrides,
                       log_dir, expected)


class _ReplaySession:
    """The live part of a replay: the harness, the nodes under a Supervisor, the notes.

    Lockstep by hand: each step's inputs are published and the next step waits until
    every expected answer to it is in, so nothing depends on wall-clock timing.
    """

    def __init__(self, plan: _ReplayPlan, step_timeout: float, resend_period: float,
                 startup_timeout: float, first_step_timeout: float, settle_time: float,
                 start_attempts: int, quiet: bool):
        self.plan = plan
        self.step_timeout = step_timeout
        self.resend_period = resend_period
        self.startup_timeout = startup_timeout
        self.first_step_timeout = first_step_timeout
        self.settle_time = settle_time
        self.start_attempts = start_attempts
        self.quiet = quiet
        self.env = dict(os.environ, ROS_LOG_DIR=str(plan.log_dir / 'ros_logs'),
                        PYTHONUNBUFFERED='1')
        self.env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        self.harness: Optional[_Harness] = None
        self.supervisor = None
        self.notes: List[str] = []
        self.restarts = 0

    def say(self, text: str) -> None:
        if not self.quiet:
            print(f'[replay] {text}', flush=True)

    def open_harness(self) -> None:
        """The harness node: publishes the recorded inputs, collects the answers."""
        self.harness = _Harness(self.plan.run, self.plan.expected)

    def check_alive(self) -> None:
        """A node that died makes the replay meaningless: say which, with its log."""
        exited = self.supervisor.exited()
        if exited:
            name, code = next(iter(exited.items()))
            raise ReplaySetupError(f'{name} exited with code {code}; last lines of '
                                   f'{self.supervisor.log_path(name)}:\n'
                                   f'{self.supervisor.tail(name)}')

    def run_step(self, step: Step, timeout: float) -> List[str]:
        """Publish a step, re-send it each resend_period; the topics still unanswered."""
        harness = self.harness
        harness.publish(step)
        start = last_sent = time.monotonic()
        while harness.answered(step.stamp_ns):
            now = time.monotonic()
            if now - start > timeout:
                break
            if now - last_sent > self.resend_period:
                # A node answers a repeat with the same messages: nothing changes.
                harness.publish(step)
                last_sent = now
            harness.spin(0.02)
        return harness.answered(step.stamp_ns)

    def start_nodes_and_play_first_step(self) -> None:
        """Start the nodes and play step 0, with fresh nodes again if it is not answered.

        A repeated step 0 is answered again down the chain (LastAnswer); should it still
        go unanswered, all nodes are restarted, fresh, and step 0 replayed."""
        for attempt in range(1, self.start_attempts + 1):
            self._start_nodes(attempt)
            self._wait_until_connected()
            late = self.run_step(self.plan.run.steps[0], self.first_step_timeout)
            if not late:
                self.restarts = attempt - 1
                return
            self.check_alive()
            self.notes.append(f'attempt {attempt}: step 0 not answered within '
                              f'{self.first_step_timeout:g} s on {late}; nodes restarted')
            self.supervisor.stop_all()
            self.supervisor = None
            self.harness.reset()
        raise ReplaySetupError(f'step 0 not answered in {self.start_attempts} attempts: '
                               + '; '.join(self.notes))

    def _start_nodes(self, attempt: int) -> None:
        """A fresh set of nodes, logging into logs/ (logs-attemptN/ for a restart)."""
        log_dir = self.plan.log_dir
        logs = log_dir / ('logs' if attempt == 1 else f'logs-attempt{attempt}')
        logs.mkdir(parents=True, exist_ok=True)
        self.supervisor = Supervisor(logs)
        for spec in node_specs(self.plan.chain, self.plan.files):
            self.supervisor.start(spec, self.env)
        self.say(f'started {len(self.supervisor.procs)} nodes; logs in {logs}')

    def _wait_until_connected(self) -> None:
        """Until the graph shows every link of the chain, then a settle time for the
        matches between the nodes themselves, which the harness cannot see finish."""
        harness, chain = self.harness, self.plan.chain
        deadline = time.monotonic() + self.startup_timeout
        while harness.connected(chain):
            self.check_alive()
            if time.monotonic() > deadline:
                raise ReplaySetupError(f'not connected after {self.startup_timeout:g} s: '
                                       f'{harness.connected(chain)}')
            harness.spin(0.05)
        settle = time.monotonic() + self.settle_time
        while time.monotonic() < settle:
            harness.spin(0.02)

    def play_remaining_steps(self) -> None:
        """Steps 1.. in order; a step without its answers is noted, three in a row end
        the replay (the chain is not answering: a wrong mode or parameters)."""
        timeouts = 0
        for index, step in enumerate(self.plan.run.steps[1:], start=1):
            late = self.run_step(step, self.step_timeout)
            if late:
                self.check_alive()
                timeouts += 1
                self.notes.append(f'step {index} (t={step.stamp_ns * 1e-9:.3f} s): no answer '
                                  f'within {self.step_timeout:g} s on {late}')
                if timeouts >= 3:
                    self.notes.append('stopped after 3 steps without answers (wrong mode or '
                                      'parameters? see the node logs)')
                    break
            else:
                timeouts = 0

    def collect_late_answers(self) -> None:
        """Spin a moment after the last step: a duplicate answer would show up here."""
        end = time.monotonic() + 0.2
        while time.monotonic() < end:
            self.harness.spin(0.02)
        self.check_alive()

    def close(self) -> None:
        """Always: the harness's context, then every node."""
        if self.harness is not None:
            self.harness.close()
        if self.supervisor is not None:
            self.supervisor.stop_all()


def _event_notes(overrides: Optional[Path]) -> List[str]:
    """Scenario events of the run (its pause_at times): the replay does not carry out
    their parameter changes, so the report warns that answers after them differ."""
    if overrides is None:
        return []
    events = (yaml.safe_load(overrides.read_text()) or {}).get('/plant', {}).get(
        'ros__parameters', {}).get('pause_at') or []
    if not events:
        return []
    return [f"note: the run had events at t = {', '.join(f'{e:g}' for e in events)}"
            ' s (parameter changes) that the replay does not carry out: answers '
            'from the first of them on are expected to differ']


def replay(bag, robots: Optional[Sequence[str]] = None,
           roles: Optional[Dict[str, str]] = None,
           params_files: Sequence[Path] = (), run_overrides: bool = True,
           compared: Sequence[str] = COMPARED, until_s: Optional[float] = None,
           step_timeout: float = 10.0, resend_period: float = 0.5,
           startup_timeout: float = 60.0, first_step_timeout: float = 4.0,
           settle_time: float = 1.0, start_attempts: int = 3,
           log_dir: Optional[Path] = None,
           quiet: bool = True) -> ReplayReport:
    """Replay ``bag``'s plant topics into fresh nodes for ``robots`` and compare.

    ``roles`` maps robot -> 'leader' or 'follower' (default: a robot whose bag has
    ``/<r>/formation_leader``, published by virtual_robot, is a follower, else the
    leader). ``params_files`` go to every node in order (later files win), the first
    being the scenario's; the bag's run directory's ``launch_overrides.yaml`` is put
    right after that first file (where the launcher has it) unless run_overrides is
    False. Raises ReplaySetupError when the replay cannot be carried out.
    """
    wall_start = time.monotonic()
    plan = _plan_replay(Path(bag), robots, roles, params_files, run_overrides, compared,
                        until_s, log_dir)
    session = _ReplaySession(plan, step_timeout, resend_period, startup_timeout,
                             first_step_timeout, settle_time, start_attempts, quiet)
    try:
        session.open_harness()
        session.start_nodes_and_play_first_step()
        session.play_remaining_steps()
        session.collect_late_answers()
    finally:
        session.close()
    run, produced = plan.run, session.harness.produced
    results, mismatches = compare(run, produced)
    notes = session.notes + recording_gaps(run) + _event_notes(plan.overrides)
    return ReplayReport(str(plan.bag), plan.robots, len(run.steps),
                        time.monotonic() - wall_start, results, mismatches,
                        str(plan.log_dir), [str(f) for f in plan.files], notes,
                        restarts=session.restarts, recorded=run.outputs, produced=produced,
                        types=run.types)


# ------------------------------------------------------------------ CLI
def parse_args(argv):
    p = argparse.ArgumentParser(prog='python -m sim_bridge.run.replay',
                                description=__doc__.split('\n')[0])
    p.add_argument('bag', type=Path, help='bag directory of a lockstep run (e.g. RUN/bag)')
    p.add_argument('--robots', help='comma-separated robots to check (default: all in the bag)')
    p.add_argument('--scenario', help='scenario name/dir/file: its params file comes first '
                   'and it gives the robots\' roles')
    p.add_argument('--params-file', type=Path, action='append', default=[],
                   help='more params files, after the scenario\'s and the run\'s overrides '
                   '(repeatable; later wins); without --scenario the first one stands for '
                   'the scenario\'s (the run\'s overrides come right after it)')
    p.add_argument('--no-run-overrides', action='store_true', help='do not read '
                   'launch_overrides.yaml next to the bag')
    p.add_argument('--mode', help='inner-loop mode for every robot (a params-file entry '
                   'after all others)')
    p.add_argument('--set', action='append', default=[], metavar='NODE:NAME=VALUE',
                   help='a parameter for one node, e.g. r2/inner_loop:speed.kp=5000.0 '
                   '(repeatable; applied last)')
    p.add_argument('--leader', help='the leader robot (default: from --scenario, else the '
                   'robot without /<r>/formation_leader in the bag)')
    p.add_argument('--topics', default=','.join(COMPARED),
                   help=f'answers to compare per robot (default: {",".join(COMPARED)})')
    p.add_argument('--until', type=float, metavar='S', help='replay only the first S seconds')
    p.add_argument('--step-timeout', type=float, default=10.0, help='longest wait for the '
                   'answers of one step [s wall] (default 10)')
    p.add_argument('--log-dir', type=Path, help='node logs (default: a new temp directory)')
    p.add_argument('--max-report', type=int, default=10, help='mismatches printed in full')
    p.add_argument('--quiet', action='store_true')
    return p.parse_args(argv)


def main(argv: Optional[List[str]] = None) -> int:
    args = parse_args(argv)
    try:
        for warning in open_bag(args.bag).warnings:      # e.g. a metadata.yaml that disagrees
            print(f'replay: warning: {warning}', file=sys.stderr)
        robots = [r for r in (args.robots or '').split(',') if r] or None
        files: List[Path] = []
        roles = None
        if args.scenario:
            from sim_bridge.run.scenario import ScenarioError, load_scenario, resolve_scenario_path
            root = Path(os.environ.get('REPO_ROOT', Path.cwd()))
            try:
                scenario = load_scenario(resolve_scenario_path(args.scenario, root / 'config'))
            except ScenarioError as exc:
                raise ReplaySetupError(str(exc)) from None
            files.append(scenario.params_file)
            roles = dict(scenario.robots)
        if args.leader:
            names = robots or robots_of_bag(open_bag(args.bag).topics)
            roles = {r: 'leader' if r == args.leader else 'follower' for r in names}
        if not files and not args.params_file:
            raise ReplaySetupError('give --scenario or --params-file: the nodes need the '
                                   "run's parameters (the scenario's params.yaml)")
        files += args.params_file
        log_dir = args.log_dir or Path(tempfile.mkdtemp(prefix='bag-replay-'))
        log_dir.mkdir(parents=True, exist_ok=True)
        names = robots or robots_of_bag(open_bag(args.bag).topics)
        extra = _settings_file(log_dir / 'replay_overrides.yaml', args.set, args.mode, names)
        if extra is not None:
            files.append(extra)
        report = replay(args.bag, robots, roles, files, run_overrides=not args.no_run_overrides,
                        compared=[t for t in args.topics.split(',') if t], until_s=args.until,
                        step_timeout=args.step_timeout, log_dir=log_dir, quiet=args.quiet)
    except (ReplaySetupError, BagError, OSError) as exc:
        print(f'replay: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('replay: interrupted', file=sys.stderr)
        return 130
    print(report.format(args.max_report))
    return 0 if report.ok else 1


if __name__ == '__main__':
    sys.exit(main())
