"""What a bag holds, as the readers return it: its topics, its summary, its messages."""

from typing import Dict, List, NamedTuple, Optional

from .errors import QosError
from .layout import resolve_topic
from .qos import parse_qos_profiles


class BagMessage(NamedTuple):
    """One message of a bag, as :func:`read` yields it."""
    topic: str
    type_name: str          #: e.g. 'sensor_msgs/msg/JointState'
    log_time_ns: int        #: when the recorder received it
    publish_time_ns: int    #: the sender's timestamp
    data: bytes             #: the CDR bytes as recorded
    msg: object             #: the decoded message (None when read with ``decode=False``)


class TopicInfo(NamedTuple):
    """One topic of a bag, from the channel and schema records."""
    name: str
    type_name: str
    message_encoding: str
    schema_encoding: str
    definition: str                 #: the schema text (ros2msg)
    offered_qos_profiles: str       #: the channel's YAML text, as recorded
    type_hash: str                  #: 'RIHS01_...' ('' if the channel has none)
    message_count: Optional[int]    #: from the summary statistics; None if unknown

    @property
    def offers(self) -> List[dict]:
        """The offered QoS profiles, parsed (:func:`.qos.parse_qos_profiles`).

        :raises QosError: the recorded text is not rosbag2's
        """
        try:
            return parse_qos_profiles(self.offered_qos_profiles)
        except QosError as exc:
            raise QosError(f'topic {self.name}: {exc}') from None


class BagInfo(NamedTuple):
    """What the summaries of a complete bag say (``ros2 bag info``)."""
    path: str                       #: the bag as given (directory or .mcap file)
    files: List[str]
    topics: Dict[str, TopicInfo]    #: in channel order
    start_ns: Optional[int]         #: first log time (all topics); None if the bag says nothing
    end_ns: Optional[int]           #: last log time
    storage_identifier: str = 'mcap'
    compression_mode: str = ''      #: '', 'file' or 'message'
    compression_format: str = ''
    version: Optional[int] = None   #: metadata.yaml version; None without metadata.yaml
    ros_distro: str = ''

    def resolve(self, name: str) -> Optional[str]:
        """The bag's spelling of topic ``name`` (with or without the leading '/'), or None."""
        return resolve_topic(name, self.topics)
