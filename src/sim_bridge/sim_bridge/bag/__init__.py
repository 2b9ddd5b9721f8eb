"""rosbag2-compatible MCAP bags: write, read, recover (no rclpy needed except ``decode``).

Bags written here have the layout ``ros2 bag record -s mcap`` (Jazzy) produces: a
directory with ``metadata.yaml`` (version 9) and ``<dir>_<i>.mcap`` files, profile
``ros2``, schemas ``ros2msg``, messages ``cdr``.
"""
from sim_bridge.bag.errors import (
    BagError, BagExistsError, BagFormatError, BagNotFoundError, BagProfileError,
    BagTruncatedError, UnknownMessageTypeError)
from sim_bridge.bag.reader import BagReader, TopicInfo, decode, open_bag
from sim_bridge.bag.recover import recover_bag
from sim_bridge.bag.writer import BagWriter

__all__ = [
    'BagError', 'BagExistsError', 'BagFormatError', 'BagNotFoundError', 'BagProfileError',
    'BagTruncatedError', 'UnknownMessageTypeError', 'BagReader', 'TopicInfo', 'decode',
    'open_bag', 'recover_bag', 'BagWriter',
]
