"""Exceptions of the bag tooling; every message names the file and the problem."""


class BagError(Exception):
    """Base class: anything wrong with a bag path, file or content."""


class BagNotFoundError(BagError, FileNotFoundError):
    """The path does not exist or holds no .mcap file."""


class BagExistsError(BagError, FileExistsError):
    """Refusing to write into an existing bag directory without ``overwrite``."""


class BagFormatError(BagError):
    """Not an MCAP file, or corrupt bytes (bad magic, CRC mismatch, undecodable record)."""


class BagTruncatedError(BagFormatError):
    """The file ends before its footer (e.g. the recorder was killed with SIGKILL)."""


class BagProfileError(BagError):
    """An MCAP file that is not a ROS 2 bag (profile or encodings not ros2/ros2msg/cdr)."""


class UnknownMessageTypeError(BagError, LookupError):
    """A message type with no installed definition (.msg / Python module)."""
