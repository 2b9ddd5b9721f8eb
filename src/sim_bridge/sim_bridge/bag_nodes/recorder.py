"""Recorder node: writes the selected topics, as received (serialized), into a rosbag2 bag.

Topics are discovered by polling the graph; each is subscribed raw with a QoS compatible
with all its publishers and a deep queue; every message is written from its callback
(receive time from the node's clock) and the open chunk is flushed every
``flush_period`` so a SIGKILL loses at most that much. SIGINT/SIGTERM finalize the bag.
"""
import signal
import sys
import threading
import time

import rclpy
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from sim_bridge.bag import qos as bag_qos
from sim_bridge.bag.errors import BagError, UnknownMessageTypeError
from sim_bridge.bag.reader import message_class
from sim_bridge.bag.select import compile_regex, topic_selected
from sim_bridge.bag.writer import COMPRESSIONS, BagWriter, duration_to_ns

INT64_MAX = 2 ** 63 - 1


def _float(desc, low, high):
    return ParameterDescriptor(description=desc, floating_point_range=[
        FloatingPointRange(from_value=low, to_value=high)])


def _int(desc, low, high):
    return ParameterDescriptor(description=desc, integer_range=[
        IntegerRange(from_value=low, to_value=high)])


class RecorderNode(Node):
    """Subscribes to selected topics as bytes and writes them to a BagWriter."""

    DRAIN_BURST = 500   # messages taken per callback at most, so timers and others run

    def __init__(self):
        super().__init__('recorder')
        self._started = False
        self.add_on_set_parameters_callback(self._on_set_parameters)
        d = ParameterDescriptor
        self.declare_parameter('output', '', d(
            description='bag directory to create (default rosbag2_<date>-<time>)'))
        topics = self.declare_parameter('topics', Parameter.Type.STRING_ARRAY, d(
            description='topics to record (empty: all, or those matching include_regex)'))
        self.declare_parameter('include_regex', '', d(
            description='record topics whose name matches this regex (re.search)'))
        self.declare_parameter('exclude_regex', '', d(
            description='never record topics whose name matches this regex'))
        self.declare_parameter('compression', 'zstd', d(
            description='MCAP chunk compression: none, zstd or lz4'))
        self.declare_parameter('max_bag_size', 0, _int(
            'split into a new .mcap file beyond this size [bytes], 0 = never', 0, INT64_MAX))
        self.declare_parameter('max_bag_duration', 0.0, _float(
            'split into a new .mcap file beyond this duration [s], 0 = never', 0.0, 1e9))
        self.declare_parameter('overwrite', False, d(
            description='replace an existing bag directory at output'))
        self.declare_parameter('discovery_period', 0.5, _float(
            'graph polling period for new topics [s]', 0.01, 60.0))
        self.declare_parameter('queue_depth', 1000, _int(
            'keep-last depth of each subscription (messages)', 1, 1_000_000))
        self.declare_parameter('flush_period', 0.5, _float(
            'finish the open chunk and write it out this often [s] (bounds SIGKILL loss)',
            0.01, 3600.0))
        self.declare_parameter('chunk_size', 256 * 1024, _int(
            'MCAP chunk size [bytes]', 1024, 1 << 30))
        p = self.get_parameter
        self._topics = list(topics.value or [])
        self._include = compile_regex('include_regex', p('include_regex').value)
        self._exclude = compile_regex('exclude_regex', p('exclude_regex').value)
        self._depth = p('queue_depth').value
        self._use_sim_time = p('use_sim_time').value
        output = p('output').value or time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
        self.writer = BagWriter(
            output, compression=p('compression').value, chunk_size=p('chunk_size').value,
            max_bag_size=p('max_bag_size').value,
            max_bag_duration_ns=duration_to_ns(p('max_bag_duration').value),
            overwrite=p('overwrite').value)
        self._subscriptions_by_topic = {}
        self._skipped = set()
        self._pending = []
        self._started = True
        # Wall-clock timers: under use_sim_time a sim-time timer would not fire before
        # the first /clock, and nothing would be discovered.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p('discovery_period').value, self.discover, clock=steady)
        self.create_timer(p('flush_period').value, self.writer.flush, clock=steady)
        self.get_logger().info(f'recording into {self.writer.path}')
        self.discover()

    def _on_set_parameters(self, params):
        for param in params:
            if self._started and param.name != 'use_sim_time':
                return SetParametersResult(successful=False, reason=(
                    f'{param.name}: recorder parameters are fixed while recording '
                    f'(restart the recorder to change them)'))
            try:
                if param.name == 'compression' and param.value not in COMPRESSIONS:
                    raise ValueError(f'compression must be one of {sorted(COMPRESSIONS)}, '
                                     f'got {param.value!r}')
                if param.name in ('include_regex', 'exclude_regex'):
                    compile_regex(param.name, param.value)
                if param.name == 'topics' and any(
                        not t.startswith('/') for t in (param.value or [])):
                    raise ValueError(f'topics must be absolute names, got {param.value!r}')
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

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

    def finish(self):
        """Write what is held and finalize the bag (metadata.yaml, summary)."""
        if self._pending:
            self.get_logger().warning(
                f'{len(self._pending)} messages arrived before any /clock: stamped 0')
            self._write_pending(0)
        self.writer.close()
        self.get_logger().info(
            f'bag {self.writer.path}: {self.writer.message_count} messages')


def main(args=None):
    """Run until SIGINT/SIGTERM or external shutdown, drain the queues, close the bag."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        node = RecorderNode()
    except (BagError, ValueError, ParameterException) as exc:
        print(f'recorder: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 1
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        deadline = time.monotonic() + 2.0
        idle_since = time.monotonic()
        while rclpy.ok() and time.monotonic() < deadline \
                and time.monotonic() - idle_since < 0.3:
            before = node.writer.message_count
            executor.spin_once(timeout_sec=0.05)
            if node.writer.message_count != before:
                idle_since = time.monotonic()
    except ExternalShutdownException:
        pass
    finally:
        node.finish()
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
