"""Player node: publishes a bag's messages, as recorded bytes, with their recorded timing.

Message k is published at wall time start + (t_k - t_0 - start_offset) / rate, t_k its
log time. ``clock:=true`` publishes /clock from the bag timeline at ``clock_frequency``,
unless a played topic already is /clock (then the recorded clock is played as is and no
second /clock is generated).
"""
import sys
import time

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from formation_base.node_main import run_node
from formation_base.parameters import ConfigError, ParameterSpec
from formation_base.ros_parameters import DeclaredParameters
from sim_bridge.bag import qos as bag_qos
from sim_bridge.bag.errors import BagError
from sim_bridge.bag.reader import message_class, open_bag
from sim_bridge.bag.select import parse_remaps


def play_schedule_s(log_time_ns, origin_ns, rate):
    """Wall-clock offset [s] from playback start at which a message is due."""
    return (log_time_ns - origin_ns) / 1e9 / rate


def _required(value):
    return None if value else 'parameter is required (a bag directory or .mcap file)'


def _absolute(topics):
    relative = [t for t in topics if not t.startswith('/')]
    return f'topics must be absolute names, got {relative}' if relative else None


def _remap_problem(rules):
    try:
        parse_remaps(rules)
    except ValueError as exc:
        return str(exc)
    return None


# Every parameter is fixed while playing (bag, publishers and schedule are set up once).
SPECS = (
    ParameterSpec('bag', '', 'bag directory or .mcap file to play', read_only=True,
                  check=_required),
    ParameterSpec('rate', 1.0, 'playback speed factor', range=(0.001, 1000.0),
                  read_only=True),
    ParameterSpec('start_offset', 0.0, 'skip this much of the bag from its start [s]',
                  range=(0.0, 1e9), read_only=True),
    ParameterSpec('topics', [], 'topics to play (empty: all)', kind='string_array',
                  read_only=True, check=_absolute),
    ParameterSpec('remap', [], "topic remaps, each '/from:=/to'", kind='string_array',
                  read_only=True, check=_remap_problem),
    ParameterSpec('loop', False, 'restart at the end, forever', read_only=True),
    ParameterSpec('clock', False, 'publish /clock from the bag time (not if the bag plays '
                  'its own /clock)', read_only=True),
    ParameterSpec('clock_frequency', 100.0, 'rate of the generated /clock [Hz]',
                  range=(1.0, 10000.0), read_only=True),
    ParameterSpec('wait_for_subscribers', 0, 'before playing, wait until each topic has '
                  'this many subscribers (the generated /clock too)', range=(0, 1000),
                  read_only=True),
    ParameterSpec('wait_timeout', 10.0, 'longest wait for subscribers [s]',
                  range=(0.0, 3600.0), read_only=True),
    ParameterSpec('start_delay', 0.0, 'wall-clock delay before the first message [s]',
                  range=(0.0, 3600.0), read_only=True),
)


class PlayerNode(Node):
    """Opens the bag, creates one publisher per played topic; ``play`` does the rest."""

    def __init__(self):
        super().__init__('player')
        self._stop = None   # the run's stop event, given by run_in_foreground
        self.params = DeclaredParameters(self, SPECS)
        p = self.params
        self.reader = open_bag(p['bag'])
        for warning in self.reader.warnings:     # e.g. a metadata.yaml that disagrees
            self.get_logger().warning(warning)
        self.rate = p['rate']
        self.loop = p['loop']
        self.remaps = parse_remaps(p['remap'])
        wanted = list(p['topics']) or list(self.reader.topics)
        missing = [t for t in wanted if t not in self.reader.topics]
        if missing:
            raise ConfigError('topics', f'{missing} not in bag {self.reader.path} '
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
        if p['clock']:
            if '/clock' in outputs:
                self.get_logger().info('bag plays its own /clock: not generating one')
            else:
                self.clock_pub = self.create_publisher(
                    Clock, '/clock', QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self.clock_period = 1.0 / p['clock_frequency']
        self.origin_ns = self.reader.start_ns + int(round(p['start_offset'] * 1e9))
        self._wait_subscribers = p['wait_for_subscribers']
        self._wait_timeout = p['wait_timeout']
        self._start_delay = p['start_delay']

    def run_in_foreground(self, stop):
        """Play while the executor spins in a helper thread; ``stop`` is set by
        SIGINT/SIGTERM or external shutdown and ends playback early."""
        self._stop = stop
        count = self.play()
        self.get_logger().info(f'played {count} messages from {self.reader.path}')

    def _wait_for_subscribers(self):
        if self._wait_subscribers == 0:
            return
        deadline = time.monotonic() + self._wait_timeout
        publishers = dict(self.publishers_by_topic)
        if self.clock_pub is not None:      # a listener of the clock we generate counts too
            publishers['/clock'] = self.clock_pub
        while not self._stop.is_set():
            short = [t for t, pub in publishers.items()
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
    """Play the bag; exit 0 when done, on SIGINT/SIGTERM or external shutdown; 2 on an
    invalid configuration (a parameter, or a missing, corrupt or unplayable bag)."""
    return run_node(PlayerNode, args, config_errors=(BagError, ValueError),
                    executor='single')


if __name__ == '__main__':
    sys.exit(main())
