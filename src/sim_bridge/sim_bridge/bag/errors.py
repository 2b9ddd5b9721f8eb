"""Exceptions of the bag tooling; every message names the file and the problem.

One family (``BagError``) for the whole bag domain, so that every command can catch it at
its boundary and print one line instead of a traceback. ``offset`` is the byte offset of
the damage when it is known (else None).
"""


class BagError(Exception):
    """Base class: anything wrong with a bag path, file or content."""

    def __init__(self, message='', offset=None):
        super().__init__(message)
        self.offset = offset


class BagNotFoundError(BagError, FileNotFoundError):
    """The path does not exist or holds no .mcap file."""


class BagExistsError(BagError, FileExistsError):
    """Refusing to write into an existing bag directory without ``overwrite``."""


class BagFormatError(BagError):
    """Not an MCAP file, or corrupt bytes (bad magic, CRC mismatch, undecodable record),
    or a metadata.yaml that is not a rosbag2 one."""


class BagTruncatedError(BagFormatError):
    """The file ends before its footer (e.g. the recorder was killed with SIGKILL)."""


class BagProfileError(BagError):
    """An MCAP file that is not a ROS 2 bag (profile or encodings not ros2/ros2msg/cdr)."""


class UnknownMessageTypeError(BagError, LookupError):
    """A message type with no installed definition (.msg / Python module)."""
