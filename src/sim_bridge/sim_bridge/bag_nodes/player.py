"""Player node: publishes a bag's messages, as recorded bytes, with their recorded timing.

Message k is published at wall time start + (t_k - t_0 - start_offset) / rate, t_k its
log time. ``clock:=true`` publishes /clock from the bag timeline at ``clock_frequency``,
unless a played topic already is /clock (then the recorded clock is played as is and no
second /clock is generated).
"""
import signal
import sys
import threading
import time

import rclpy
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from sim_bridge.bag import qos as bag_qos
from sim_bridge.bag.errors import BagError
from sim_bridge.bag.reader import message_class, open_bag
from sim_bridge.bag.select import parse_remaps


def _float(desc, low, high):
    return ParameterDescriptor(description=desc, floating_point_range=[
        FloatingPointRange(from_value=low, to_value=high)])


def play_schedule_s(log_time_ns, origin_ns, rate):
    """Wall-clock offset [s] from playback start at which a message is due."""
    return (log_time_ns - origin_ns) / 1e9 / rate


class PlayerNode(Node):
    """Opens the bag, creates one publisher per played topic; ``play`` does the rest."""

    def __init__(self, stop):
        super().__init__('player')
        self._stop = stop
        self._started = False
        self.add_on_set_parameters_callback(self._on_set_parameters)
        d = ParameterDescriptor
        self.declare_parameter('bag', '', d(description='bag directory or .mcap file to play'))
        self.declare_parameter('rate', 1.0, _float('playback speed factor', 0.001, 1000.0))
        self.declare_parameter('start_offset', 0.0, _float(
            'skip this much of the bag from its start [s]', 0.0, 1e9))
        topics = self.declare_parameter('topics', Parameter.Type.STRING_ARRAY, d(
            description='topics to play (empty: all)'))
        remap = self.declare_parameter('remap', Parameter.Type.STRING_ARRAY, d(
            description="topic remaps, each '/from:=/to'"))
        self.declare_parameter('loop', False, d(description='restart at the end, forever'))
        self.declare_parameter('clock', False, d(
            description='publish /clock from the bag time (not if the bag plays its own /clock)'))
        self.declare_parameter('clock_frequency', 100.0, _float(
            'rate of the generated /clock [Hz]', 1.0, 10000.0))
        self.declare_parameter('wait_for_subscribers', 0, d(
            description='before playing, wait until each topic has this many subscribers',
            integer_range=[IntegerRange(from_value=0, to_value=1000)]))
        self.declare_parameter('wait_timeout', 10.0, _float(
            'longest wait for subscribers [s]', 0.0, 3600.0))
        self.declare_parameter('start_delay', 0.0, _float(
            'wall-clock delay before the first message [s]', 0.0, 3600.0))
        p = lambda name: self.get_parameter(name).value  # noqa: E731
        if not p('bag'):
            raise ValueError('bag: parameter is required (a bag directory or .mcap file)')
        self.reader = open_bag(p('bag'))
        self.rate = p('rate')
        self.loop = p('loop')
        self.remaps = parse_remaps(remap.value or [])
        wanted = list(topics.value or []) or list(self.reader.topics)
        missing = [t for t in wanted if t not in self.reader.topics]
        if missing:
            raise ValueError(f'topics: {missing} not in bag {self.reader.path} '
                             f'(it has {sorted(self.reader.topics)})')
        self.played = wanted
        self.publishers_by_topic = {}
        for topic in wanted:
            info = self.reader.topics[topic]
            profile = bag_qos.to_rclpy(bag_qos.playback_profile(info.qos))
            self.publishers_by_topic[topic] = self.create_publisher(
                message_class(info.type), self.remaps.get(topic, topic), profile)
        outputs = {self.remaps.get(t, t) for t in wanted}
        self.clock_pub = None
        if p('clock'):
            if '/clock' in outputs:
                self.get_logger().info('bag plays its own /clock: not generating one')
            else:
                self.clock_pub = self.create_publisher(
                    Clock, '/clock', QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self.clock_period = 1.0 / p('clock_frequency')
        self.origin_ns = self.reader.start_ns + int(round(p('start_offset') * 1e9))
        self._wait_subscribers = p('wait_for_subscribers')
        self._wait_timeout = p('wait_timeout')
        self._start_delay = p('start_delay')
        self._started = True

    def _on_set_parameters(self, params):
        for param in params:
            if self._started and param.name != 'use_sim_time':
                return SetParametersResult(successful=False, reason=(
                    f'{param.name}: player parameters are fixed while playing '
                    f'(restart the player to change them)'))
            if param.name == 'remap':
                try:
                    parse_remaps(param.value or [])
                except ValueError as exc:
                    return SetParametersResult(successful=False, reason=f'remap: {exc}')
        return SetParametersResult(successful=True)

    def _wait_for_subscribers(self):
        if self._wait_subscribers == 0:
            return
        deadline = time.monotonic() + self._wait_timeout
        while not self._stop.is_set():
            short = [t for t, pub in self.publishers_by_topic.items()
                     if pub.get_subscription_count() < self._wait_subscribers]
            if not short:
                return
            if time.monotonic() > deadline:
                self.get_logger().warning(
                    f'wait_for_subscribers: {short} still below {self._wait_subscribers} '
                    f'after {self._wait_timeout} s; playing anyway')
                return
            self._stop.wait(0.05)

    def _publish_clock(self, bag_ns):
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(bag_ns, 1_000_000_000)
        self.clock_pub.publish(msg)

    def play(self):
        """Publish everything once (or forever with loop); returns the count published."""
        self._wait_for_subscribers()
        if self._start_delay:
            self._stop.wait(self._start_delay)
        published = 0
        while not self._stop.is_set():
            published += self._play_once()
            if not self.loop:
                break
        for pub in self.publishers_by_topic.values():
            pub.wait_for_all_acked(Duration(seconds=5))
        return published

    def _play_once(self):
        start = time.monotonic()
        next_clock = start
        count = 0
        for message in self.reader.messages(self.played):
            if message.log_time_ns < self.origin_ns:
                continue
            due = start + play_schedule_s(message.log_time_ns, self.origin_ns, self.rate)
            while True:
                now = time.monotonic()
                if self.clock_pub is not None and now >= next_clock:
                    elapsed_ns = int((now - start) * self.rate * 1e9)
                    self._publish_clock(min(self.origin_ns + elapsed_ns, message.log_time_ns))
                    next_clock += self.clock_period
                wake = due if self.clock_pub is None else min(due, next_clock)
                if now >= due or self._stop.is_set():
                    break
                self._stop.wait(wake - now)
            if self._stop.is_set():
                break
            self.publishers_by_topic[message.topic].publish(message.data)
            count += 1
        return count


def main(args=None):
    """Play the bag; exit 0 when done, on SIGINT/SIGTERM or external shutdown."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        node = PlayerNode(stop)
    except (BagError, ValueError, ParameterException) as exc:
        print(f'player: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 1
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=_spin, args=(executor, stop), daemon=True)
    spinner.start()
    try:
        count = node.play()
        node.get_logger().info(f'played {count} messages from {node.reader.path}')
    finally:
        stop.set()
        spinner.join(timeout=2.0)
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _spin(executor, stop):
    try:
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except ExternalShutdownException:
        pass
    stop.set()


if __name__ == '__main__':
    sys.exit(main())
