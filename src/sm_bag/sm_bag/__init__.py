"""rosbag2 bags: MCAP written as Jazzy's rosbag2 (``rosbag2_storage_mcap``) writes it; MCAP and
sqlite3 bags of any rosbag2 version, compressed or not, read; recovery of damaged files.

Pure: no rclpy import, so everything here runs and is tested without a ROS context. Messages go
in and out as CDR bytes; decoding uses only the schemas embedded in the file (``mcap_ros2``).
Timestamps are integer nanoseconds throughout (mcap's convention).

Modules (everything public is also importable from here, see ``__all__``):

- :mod:`.errors`: :class:`BagError`, the root of every exception raised here, and its subclasses.
- :mod:`.qos`: the QoS policy table and ``offered_qos_profiles`` in both of rosbag2's forms.
- :mod:`.schema`: message definitions (schema texts), type hashes, message classes.
- :mod:`.writer`: :class:`BagWriter`.
- :mod:`.model`: :class:`BagInfo`, :class:`TopicInfo`, :class:`BagMessage`, what the readers return.
- :mod:`.reader`: :func:`read` (decoded messages or raw CDR), :func:`bag_info`, metadata records.
- :mod:`.rosbags_io`: sqlite3 and compressed bags, read by rosbags for :mod:`.reader`.
- :mod:`.decode`: message decoding from the bag's ros2msg/ros2idl definitions.
- :mod:`.mcap_records`: MCAP records and chunks read by hand, every field checked.
- :mod:`.scan`: :func:`scan_mcap`, a record-by-record read of damaged files.
- :mod:`.integrity`: :func:`check_integrity`, the whole-bag check the tools run first.
- :mod:`.recovery`: :func:`recover`, what ``sm_bag_recover`` does.
- :mod:`.counts`: :func:`check_counts`, what a bag says it holds against what was read.
- :mod:`.progress`: :class:`BagProgress`, the latest stamp of a topic in a bag being written.
- :mod:`.layout`: constants of the on-disk layout, the files of a bag.

A file left by a crash reads with ``read(..., allow_truncated=True)``; :func:`recover` rewrites
it into a complete bag.
"""

from .errors import (BagError, BagNotFoundError, BagWriteError, CorruptBagError,
                     MessageTypeError, NotMcapError, NotRos2BagError, QosError,
                     TruncatedBagError)
from .counts import (CountCheck, CountMismatch, check_counts, claimed_counts, count_messages,
                     unlisted_files)
from .decode import decoder_for
from .layout import (CHANNEL_METADATA, LIBRARY, METADATA_FILENAME, METADATA_VERSION, PROFILE, ROS_DISTRO,
                     SCHEMA_ENCODING, SCHEMA_ENCODINGS, SERIALIZATION_FORMAT, STORAGE_IDENTIFIER,
                     BagSource, alternate_topic_name, bag_source, check_mcap_file, mcap_files,
                     resolve_topic)
from .qos import (DURATION_INFINITE_NS, PlaybackQos, parse_qos_profiles, playback_qos,
                  policy_name, policy_value, qos_dict, qos_profiles_yaml)
from .reader import (BagInfo, BagMessage, TopicInfo, bag_info, bag_topics, iter_bag,
                     iter_metadata, read, read_bag)
from .progress import BagProgress, header_stamp_ns
from .recovery import RECOVER_METADATA, Recovery, default_output, recover
from .integrity import IntegrityProblem, check_integrity, integrity_line
from .scan import ScanProblem, ScanReport, scan_mcap
from .schema import message_class, message_definition, split_type_name, type_description_hash
from .writer import DEFAULT_CHUNK_SIZE, BagWriter

__all__ = [
    # errors
    'BagError', 'BagNotFoundError', 'BagWriteError', 'CorruptBagError', 'MessageTypeError',
    'NotMcapError', 'NotRos2BagError', 'QosError', 'TruncatedBagError',
    # reading
    'read', 'BagMessage', 'bag_info', 'BagInfo', 'TopicInfo', 'bag_topics', 'read_bag',
    'iter_bag', 'iter_metadata', 'mcap_files', 'check_mcap_file', 'bag_source', 'BagSource',
    'resolve_topic', 'alternate_topic_name', 'decoder_for',
    # writing
    'BagWriter', 'DEFAULT_CHUNK_SIZE', 'BagProgress', 'header_stamp_ns',
    # QoS
    'qos_dict', 'qos_profiles_yaml', 'parse_qos_profiles', 'policy_name', 'policy_value',
    'playback_qos', 'PlaybackQos', 'DURATION_INFINITE_NS',
    # message types
    'message_definition', 'type_description_hash', 'message_class', 'split_type_name',
    # counts: stated against read
    'check_counts', 'CountCheck', 'CountMismatch', 'claimed_counts', 'count_messages', 'unlisted_files',
    # damaged bags
    'check_integrity', 'IntegrityProblem', 'integrity_line', 'ScanProblem',
    'scan_mcap', 'ScanReport', 'recover', 'Recovery', 'default_output', 'RECOVER_METADATA', 'CHANNEL_METADATA',
    # layout
    'METADATA_VERSION', 'METADATA_FILENAME', 'STORAGE_IDENTIFIER', 'SERIALIZATION_FORMAT',
    'SCHEMA_ENCODING', 'SCHEMA_ENCODINGS', 'PROFILE', 'LIBRARY', 'ROS_DISTRO',
]
