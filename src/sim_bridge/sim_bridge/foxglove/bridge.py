"""Pure helpers of the Foxglove bridge (no rclpy, no foxglove import).

The bridge serves every topic it finds as a Foxglove channel with message encoding
``cdr`` (the serialized bytes as received) and a ``ros2msg`` schema: the same schema text
the bag writer puts into rosbag2 MCAP files (``sim_bridge.bag.schema``), so Foxglove
decodes a live channel exactly as it decodes a recorded one.
"""
from __future__ import annotations

import ipaddress
import struct
from dataclasses import dataclass
from typing import Optional, Tuple

from sim_bridge.bag.schema import schema_name, schema_text

MESSAGE_ENCODING = 'cdr'
SCHEMA_ENCODING = 'ros2msg'
DEFAULT_PORT = 8765
DEFAULT_ADDRESS = '127.0.0.1'
SUBPROTOCOL = 'foxglove.sdk.v1'   # what foxglove-sdk 0.30 accepts (the app offers it)
# Binary opcodes, server to client (Foxglove WebSocket protocol v1)
OP_MESSAGE_DATA = 0x01
OP_TIME = 0x02


@dataclass(frozen=True)
class ChannelSpec:
    """What a topic is advertised as."""
    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes


def channel_spec(topic: str, type_name: str) -> ChannelSpec:
    """The channel of a ROS topic: cdr messages, the type's ros2msg schema (as in bags).
    Raises sim_bridge.bag.errors.UnknownMessageTypeError for a type not installed."""
    return ChannelSpec(topic, MESSAGE_ENCODING, schema_name(type_name), SCHEMA_ENCODING,
                       schema_text(type_name).encode('utf-8'))


def address_problem(address: str) -> Optional[str]:
    """None if ``address`` is an IP address (v4 or v6) or ``localhost``, else why not."""
    if address == 'localhost':
        return None
    try:
        ipaddress.ip_address(address)
    except ValueError:
        return (f'{address!r} is not an IP address (e.g. 127.0.0.1, the default, or 0.0.0.0 '
                'for every interface)')
    return None


def is_loopback(address: str) -> bool:
    """Whether a server bound to ``address`` can be reached from this computer only."""
    if address == 'localhost':
        return True
    try:
        return ipaddress.ip_address(address).is_loopback
    except ValueError:
        return False


def log_time_ns(use_sim_time: bool, clock_ns: int, wall_ns: int) -> int:
    """The log time of a message received now: the node's clock, i.e. simulation time
    under use_sim_time (0 before the first /clock), else the wall clock."""
    return int(clock_ns) if use_sim_time else int(wall_ns)


def clock_ns_from_cdr(data: bytes) -> int:
    """Simulation time [ns] of a serialized rosgraph_msgs/Clock (CDR: a 4-byte
    encapsulation header, then int32 sec, uint32 nanosec)."""
    if len(data) < 12 or data[1] not in (0, 1):
        raise ValueError('not a CDR rosgraph_msgs/Clock')
    sec, nanosec = struct.unpack_from('<iI' if data[1] == 1 else '>iI', data, 4)
    return sec * 1_000_000_000 + nanosec


def parse_server_binary(frame: bytes) -> Tuple[str, tuple]:
    """A binary frame from a Foxglove server: ('message', (subscription id, log time
    [ns], payload)), ('time', (timestamp [ns],)) or ('other', (opcode,))."""
    if not frame:
        raise ValueError('empty frame')
    op = frame[0]
    if op == OP_MESSAGE_DATA:
        if len(frame) < 13:
            raise ValueError(f'message data frame of {len(frame)} bytes (needs 13 or more)')
        sub_id, log_time = struct.unpack_from('<IQ', frame, 1)
        return 'message', (sub_id, log_time, bytes(frame[13:]))
    if op == OP_TIME:
        if len(frame) < 9:
            raise ValueError(f'time frame of {len(frame)} bytes (needs 9)')
        return 'time', (struct.unpack_from('<Q', frame, 1)[0],)
    return 'other', (op,)
