"""Recorder node: writes the selected topics, as received (serialized), into a rosbag2 bag.

Topics are discovered by polling the graph; each is subscribed raw with a QoS compatible
with all its publishers and a deep queue; every message is written from its callback
(receive time from the node's clock) and the open chunk is flushed every
``flush_period`` so a SIGKILL loses at most that much. SIGINT/SIGTERM finalize the bag.

Executor: in real time a message's publish time is the publisher's source timestamp,
which only the SingleThreadedExecutor passes to a raw callback (with the message info);
under sim time both times are the receive time, so the recorder runs on the
EventsExecutor, whose cost per message is a fraction of the wait set the other rebuilds
at every wake-up (that was 72 % of the recorder's time in a lockstep run of sim 1,
where the recorder took as much CPU as the whole simulation).
"""
import re
import sys
import time

import rclpy
from rclpy.clock import Clock, ClockType
from formation_base.in_process import FormationNode

from formation_base.node_main import run_node
from formation_base.parameters import ParameterSpec
from formation_base.ros_parameters import DeclaredParameters
from sim_bridge.bag import qos as bag_qos
from sim_bridge.bag.errors import BagError, UnknownMessageTypeError
from sim_bridge.bag.reader import message_class
from sim_bridge.bag.select import compile_regex, topic_selected
from sim_bridge.bag.writer import COMPRESSIONS, BagWriter, duration_to_ns

INT64_MAX = 2 ** 63 - 1
DRAIN_TIMEOUT_S = 2.0   # after a stop, take queued messages for at most this long [s wall]
DRAIN_IDLE_S = 0.3      # ... and stop once nothing arrived for this long [s wall]


def regex_problem(pattern):
    """None if ``pattern`` compiles (or is empty), else why not."""
    try:
        re.compile(pattern)
    except re.error as exc:
        return f'{pattern!r} is not a valid regular expression: {exc}'
    return None


def absolute_topics_problem(topics):
    relative = [t for t in topics if not t.startswith('/')]
    return f'topics must be absolute names, got {relative}' if relative else None


# Every parameter is fixed while recording (the writer and subscriptions are set up once).
SPECS = (
    ParameterSpec('output', '', 'bag directory to create (default rosbag2_<date>-<time>)',
                  read_only=True),
    ParameterSpec('topics', [], 'topics to record (empty: all, or those matching '
                  'include_regex)', kind='string_array', read_only=True,
                  check=absolute_topics_problem),
    ParameterSpec('include_regex', '', 'record topics whose name matches this regex '
                  '(re.search)', read_only=True, check=regex_problem),
    ParameterSpec('exclude_regex', '', 'never record topics whose name matches this regex',
                  read_only=True, check=regex_problem),
    ParameterSpec('compression', 'zstd', 'MCAP chunk compression',
                  choices=tuple(COMPRESSIONS), read_only=True),
    ParameterSpec('max_bag_size', 0, 'split into a new .mcap file beyond this size '
                  '[bytes], 0 = never', range=(0, INT64_MAX), read_only=True),
    ParameterSpec('max_bag_duration', 0.0, 'split into a new .mcap file beyond this '
                  'duration [s], 0 = never', range=(0.0, 1e9), read_only=True),
    ParameterSpec('overwrite', False, 'replace an existing bag directory at output',
                  read_only=True),
    ParameterSpec('discovery_period', 0.5, 'graph polling period for new topics [s]',
                  range=(0.01, 60.0), read_only=True),
    ParameterSpec('queue_depth', 1000, 'keep-last depth of each subscription (messages)',
                  range=(1, 1_000_000), read_only=True),
    ParameterSpec('flush_period', 0.5, 'finish the open chunk and write it out this often '
                  '[s] (bounds SIGKILL loss)', range=(0.01, 3600.0), read_only=True),
    ParameterSpec('chunk_size', 256 * 1024, 'MCAP chunk size [bytes]',
                  range=(1024, 1 << 30), read_only=True),
)


class RecorderNode(FormationNode):
    """Subscribes to selected topics as bytes and writes them to a BagWriter."""

    DRAIN_BURST = 500   # messages taken per callback at most, so timers and others run

    def __init__(self, **node_kwargs):
        super().__init__('recorder', **node_kwargs)
        self.writer = None
        self._finalized = False
        self.params = DeclaredParameters(self, SPECS)
        p = self.params
        self._topics = list(p['topics'])
        self._include = compile_regex('include_regex', p['include_regex'])
        self._exclude = compile_regex('exclude_regex', p['exclude_regex'])
        self._depth = p['queue_depth']
        self._use_sim_time = self.get_parameter('use_sim_time').value
        # the message info (source timestamps) only matters, and is only taken, in real time
        self.with_message_info = not self._use_sim_time
        output = p['output'] or time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
        self.writer = BagWriter(
            output, compression=p['compression'], chunk_size=p['chunk_size'],
            max_bag_size=p['max_bag_size'],
            max_bag_duration_ns=duration_to_ns(p['max_bag_duration']),
            overwrite=p['overwrite'])
        self._subscriptions_by_topic = {}
        self._skipped = set()
        self._pending = []
        # Wall-clock timers: under use_sim_time a sim-time timer would not fire before
        # the first /clock, and nothing would be discovered.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p['discovery_period'], self.discover, clock=steady)
        self.create_timer(p['flush_period'], self.writer.flush, clock=steady)
        self.get_logger().info(f'recording into {self.writer.path}')
        self.discover()

    def discover(self):
        """Subscribe to selected topics that have appeared since the last poll."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subscriptions_by_topic or topic in self._skipped:
                continue
            if not topic_selected(topic, self._topics, self._include, self._exclude):
                continue
            if len(types) != 1:
                self._skip(topic, f'it has {len(types)} types {types}')
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            try:
                msg_type = message_class(types[0])
            except UnknownMessageTypeError as exc:
                self._skip(topic, str(exc))
                continue
            offered = [bag_qos.from_rclpy(info.qos_profile) for info in publishers]
            self.writer.add_topic(topic, types[0], offered)
            sub_qos = bag_qos.to_rclpy(bag_qos.subscription_profile(offered, self._depth))
            self._subscriptions_by_topic[topic] = self.create_subscription(
                msg_type, topic, self._callback_for(topic), sub_qos, raw=True)
            self.get_logger().info(f'recording {topic} [{types[0]}]')

    def _skip(self, topic, why):
        self._skipped.add(topic)
        self.get_logger().warning(f'not recording {topic}: {why}')

    def _callback_for(self, topic):
        if not self.with_message_info:
            return lambda data: self.store(topic, data, 0)

        def on_message(data, info):
            self.store(topic, data, info.get('source_timestamp', 0))
            self._drain(topic)
        return on_message

    def _drain(self, topic):
        """Take the messages already queued on this subscription without going back
        through the executor (one executor round trip per message loses messages above
        ~5 kHz here). Uses the handle's take_message, as rclpy's executor does."""
        sub = self._subscriptions_by_topic.get(topic)
        if sub is None:
            return
        for _ in range(self.DRAIN_BURST):
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, True)
            if taken is None:
                return
            data, info = taken
            self.store(topic, data, info.get('source_timestamp', 0))

    def store(self, topic, data, source_ns):
        """Write one message with the node clock's receive time.

        Under sim time, messages that arrive before the first /clock (time 0) are held
        and stamped with the first valid clock time.
        """
        now = self.get_clock().now().nanoseconds
        if self._use_sim_time:
            if now == 0:
                self._pending.append((topic, data))
                return
            self._write_pending(now)
            self.writer.write(topic, data, now, now)
        else:
            self.writer.write(topic, data, now, source_ns or now)

    def _write_pending(self, stamp):
        for topic, data in self._pending:
            self.writer.write(topic, data, stamp, stamp)
        self._pending.clear()

    def on_stop(self, reason):
        """Take what is still queued (messages published just before the stop), then
        finalize the bag."""
        deadline = time.monotonic() + DRAIN_TIMEOUT_S
        idle_since = time.monotonic()
        while rclpy.ok() and time.monotonic() < deadline \
                and time.monotonic() - idle_since < DRAIN_IDLE_S:
            before = self.writer.message_count
            self.executor.spin_once(timeout_sec=0.05)
            if self.writer.message_count != before:
                idle_since = time.monotonic()
        self.finish()

    def close(self):
        """Finalize the bag if on_stop did not (external shutdown, an error)."""
        self.finish()

    def finish(self):
        """Write what is held and finalize the bag (metadata.yaml, summary); idempotent."""
        if self.writer is None or self._finalized:
            return
        self._finalized = True
        if self._pending:
            self.get_logger().warning(
                f'{len(self._pending)} messages arrived before any /clock: stamped 0')
            self._write_pending(0)
        self.writer.close()
        self.get_logger().info(
            f'bag {self.writer.path}: {self.writer.message_count} messages')


def main(args=None):
    """Record until SIGINT/SIGTERM or external shutdown, drain the queues, close the bag.
    Exit 0; 2 on an invalid configuration (a parameter, or an existing output bag)."""
    return run_node(RecorderNode, args, config_errors=(BagError, ValueError),
                    executor=_executor_for)


def _executor_for(nodes):
    """'single' where the recorder takes message info (real time), else the default."""
    return 'single' if any(node.with_message_info for node in nodes) else None


if __name__ == '__main__':
    sys.exit(main())
