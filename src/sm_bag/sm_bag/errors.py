"""The bag library's exceptions: one root, :class:`BagError`, and a subclass per kind of failure.

Callers that only report the failure catch :class:`BagError`; the subclasses let a caller react to
one kind (e.g. offer ``sm_bag_recover`` for a :class:`TruncatedBagError`). Every message is one
line, fit for ``error: ...``.
"""


class BagError(ValueError):
    """A bag could not be written or read: missing, not MCAP, truncated, empty or inconsistent."""


class BagNotFoundError(BagError):
    """No bag at the path: missing, neither file nor directory, a directory without .mcap file."""


class NotMcapError(BagError):
    """A file that is empty or does not start with the MCAP magic."""


class TruncatedBagError(BagError):
    """An MCAP file without its closing magic: the writer was killed before closing it."""


class NotRos2BagError(BagError):
    """An MCAP file that is not a ROS 2 bag: other profile, message or schema encoding."""


class CorruptBagError(BagError):
    """Damaged content: an unreadable record or message, a bad metadata.yaml, no summary."""


class QosError(BagError):
    """An ``offered_qos_profiles`` text or a QoS policy value that is not rosbag2's."""


class MessageTypeError(BagError):
    """A message type name that is malformed, not installed, or has no definition."""


class BagWriteError(BagError):
    """A bag cannot be written: the output exists, the writer is closed, a topic is unknown."""


def one_line(exc) -> str:
    """The text of ``exc`` on one line (mcap and yaml messages span several)."""
    return ' '.join(str(exc).split())


def os_error(path, exc: OSError) -> BagError:
    """A :class:`BagError` for an OS error while reading ``path``."""
    return BagError(f'cannot read {path}: {exc.strerror or exc}')
