"""foxglove_bridge: serve the running system's topics over the Foxglove WebSocket protocol.

Topics are discovered by polling the graph (as the recorder does) and subscribed raw with
a QoS compatible with all their publishers; every message is passed on as the CDR bytes
received, on a channel with the type's ros2msg schema (``bridge.channel_spec``), logged at
the node's clock: simulation time under ``use_sim_time`` (the launcher's choice), so
Foxglove's timeline is the run's. Each ``/clock`` is also broadcast as the server's time.
The server binds ``address`` (127.0.0.1 by default: this computer only) and ``port``
(8765). Every parameter is fixed while the node runs.

    python -m sim_bridge.foxglove.node --ros-args -p use_sim_time:=true -p port:=8765
"""
from __future__ import annotations

import sys
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from formation_base.node_main import run_node
from formation_base.parameters import ParameterSpec
from formation_base.ros_parameters import DeclaredParameters
from sim_bridge.bag import qos as bag_qos
from sim_bridge.bag.errors import UnknownMessageTypeError
from sim_bridge.bag.reader import message_class
from sim_bridge.bag.select import compile_regex, topic_selected
from sim_bridge.bag_nodes.recorder import absolute_topics_problem, regex_problem
from sim_bridge.foxglove import bridge


class BridgeError(Exception):
    """The server cannot be started (the port is taken, the address is not local)."""


SPECS = (
    ParameterSpec('address', bridge.DEFAULT_ADDRESS, 'address the WebSocket server binds '
                  '(127.0.0.1: this computer only)', read_only=True,
                  check=bridge.address_problem),
    ParameterSpec('port', bridge.DEFAULT_PORT, 'TCP port of the WebSocket server (0: any '
                  'free port, logged)', range=(0, 65535), read_only=True),
    ParameterSpec('topics', [], 'topics to serve (empty: all)', kind='string_array',
                  read_only=True, check=absolute_topics_problem),
    ParameterSpec('exclude_regex', '', 'never serve topics whose name matches this regex',
                  read_only=True, check=regex_problem),
    ParameterSpec('discovery_period', 0.5, 'graph polling period for new topics [s]',
                  range=(0.01, 60.0), read_only=True),
    ParameterSpec('queue_depth', 100, 'keep-last depth of each subscription (messages)',
                  range=(1, 100_000), read_only=True),
)


class FoxgloveBridgeNode(Node):
    """Raw subscriptions in, Foxglove channels out."""

    def __init__(self):
        super().__init__('foxglove_bridge')
        import foxglove            # only this node needs the SDK
        from foxglove.websocket import Capability
        self._foxglove = foxglove
        self.params = DeclaredParameters(self, SPECS)
        p = self.params
        self._topics = list(p['topics'])
        self._exclude = compile_regex('exclude_regex', p['exclude_regex'])
        self._depth = p['queue_depth']
        self._use_sim_time = self.get_parameter('use_sim_time').value
        self._fg_context = foxglove.Context()
        self._channels = {}
        self._subs = {}
        self._skipped = set()
        self.messages = 0
        try:
            self.server = foxglove.start_server(
                name='formation', host=p['address'], port=p['port'],
                capabilities=[Capability.Time], supported_encodings=[bridge.MESSAGE_ENCODING],
                context=self._fg_context)
        except Exception as exc:   # the SDK raises its own error types (port in use, ...)
            raise BridgeError(f'cannot serve on {p["address"]}:{p["port"]}: {exc}') from None
        where = f'ws://{p["address"]}:{self.server.port}'
        self.get_logger().info(
            f'serving Foxglove WebSocket on {where}'
            + ('' if bridge.is_loopback(p['address'])
               else ' (NOT loopback: reachable from other computers)'))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p['discovery_period'], self.discover, clock=steady)
        self.discover()

    def discover(self):
        """Advertise and subscribe to the topics that appeared since the last poll."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._skipped:
                continue
            if not topic_selected(topic, self._topics, None, self._exclude):
                continue
            if len(types) != 1:
                self._skip(topic, f'it has {len(types)} types {types}')
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            try:
                msg_type = message_class(types[0])
                spec = bridge.channel_spec(topic, types[0])
            except UnknownMessageTypeError as exc:
                self._skip(topic, str(exc))
                continue
            fg = self._foxglove
            self._channels[topic] = fg.Channel(
                topic, message_encoding=spec.message_encoding, context=self._fg_context,
                schema=fg.Schema(name=spec.schema_name, encoding=spec.schema_encoding,
                                 data=spec.schema_data))
            offered = [bag_qos.from_rclpy(info.qos_profile) for info in publishers]
            sub_qos = bag_qos.to_rclpy(bag_qos.subscription_profile(offered, self._depth))
            self._subs[topic] = self.create_subscription(
                msg_type, topic, self._callback_for(topic), sub_qos, raw=True)
            self.get_logger().info(f'serving {topic} [{types[0]}]')

    def _skip(self, topic, why):
        self._skipped.add(topic)
        self.get_logger().warning(f'not serving {topic}: {why}')

    def _callback_for(self, topic):
        channel = self._channels[topic]
        is_clock = topic == '/clock'

        def on_message(data, _info):
            now = bridge.log_time_ns(self._use_sim_time, self.get_clock().now().nanoseconds,
                                     time.time_ns())
            if is_clock:
                try:
                    now = bridge.clock_ns_from_cdr(data)
                except ValueError:
                    pass
                else:
                    self.server.broadcast_time(now)
            channel.log(bytes(data), log_time=now)
            self.messages += 1
        return on_message

    def on_stop(self, reason):
        self.get_logger().info(f'stopping ({reason}): {self.messages} messages served')
        self.close()

    def close(self):
        server, self.server = getattr(self, 'server', None), None
        if server is not None:
            server.stop()


def main(args=None):
    """Serve until SIGINT/SIGTERM. Exit 0; 2 on an invalid configuration (a parameter,
    a port that cannot be bound)."""
    return run_node(FoxgloveBridgeNode, args, config_errors=(BridgeError, ValueError),
                    executor='single')   # raw callbacks with message info, as the recorder


if __name__ == '__main__':
    sys.exit(main())
