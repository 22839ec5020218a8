"""Bags the mcap library cannot read, read through ``rosbags``: sqlite3 (.db3) storage and
file- or message-compressed (zstd) bags, metadata versions 4-9.

Why two readers: rosbags reads every rosbag2 storage and compression, but not an MCAP file that
was never closed (it needs the summary or a clean end) nor rosbag2's ``unknown`` schema encoding
(its MCAP reader has no mapping for it), and it has no publish time. Plain MCAP bags, our own
included, therefore stay with mcap (:mod:`.reader`, :mod:`.scan`); this module serves the rest
through the same :class:`.reader.BagMessage` and :class:`.reader.BagInfo`.
"""

from typing import Dict, Iterator, Optional

from .errors import BagError, CorruptBagError, NotRos2BagError, QosError, one_line
from .layout import SERIALIZATION_FORMAT, BagSource
from .qos import parse_qos_profiles, qos_profiles_yaml

#: rosbags' MessageDefinitionFormat names -> MCAP schema encodings.
_SCHEMA_ENCODINGS = {'MSG': 'ros2msg', 'IDL': 'ros2idl', 'NONE': ''}


def _open(source: BagSource):
    """An open rosbags Reader on the bag directory (or the single .db3 file)."""
    try:
        from rosbags.rosbag2 import Reader
    except ImportError:
        raise BagError(f'bag {source.path} is a {source.storage_identifier} bag; reading it '
                       'needs the rosbags package (pip install rosbags)') from None
    try:
        reader = Reader(source.path)
        reader.open()
    except Exception as exc:    # ReaderError, the sqlite3 and zstd modules' own errors
        text = one_line(exc)
        raise CorruptBagError(f'cannot read {source.storage_identifier} bag {source.path} '
                              f'({_storage_text(source)}): {type(exc).__name__}: {text}') from None
    return reader


def _storage_text(source: BagSource) -> str:
    if source.compression_mode:
        return f'{source.compression_mode} compression {source.compression_format}'
    return 'uncompressed'


def _qos_text(source: BagSource, topic: str) -> str:
    """offered_qos_profiles in the version-9 form, from metadata.yaml (either form)."""
    for entry in (source.metadata or {}).get('topics_with_message_count') or []:
        meta = entry.get('topic_metadata') or {}
        if meta.get('name') == topic:
            try:
                return qos_profiles_yaml(parse_qos_profiles(meta.get('offered_qos_profiles')))
            except QosError:
                return ''
    return ''


def bag_info(source: BagSource):
    """:class:`.reader.BagInfo` of a bag rosbags reads (from its metadata)."""
    from .reader import BagInfo, TopicInfo

    reader = _open(source)
    try:
        topics: Dict[str, TopicInfo] = {}
        for conn in reader.connections:
            ext = conn.ext
            encoding = getattr(ext, 'serialization_format', SERIALIZATION_FORMAT)
            if encoding != SERIALIZATION_FORMAT:
                raise NotRos2BagError(f'bag {source.path}: topic {conn.topic} has serialization '
                                      f'format {encoding!r}, not cdr: not a ROS 2 bag')
            known = topics.get(conn.topic)
            if known is not None:
                topics[conn.topic] = known._replace(
                    message_count=(known.message_count or 0) + conn.msgcount)
                continue
            topics[conn.topic] = TopicInfo(
                name=conn.topic, type_name=conn.msgtype, message_encoding=encoding,
                schema_encoding=_SCHEMA_ENCODINGS.get(conn.msgdef.format.name, ''),
                definition=conn.msgdef.data or '',
                offered_qos_profiles=_qos_text(source, conn.topic),
                type_hash=conn.digest or '', message_count=conn.msgcount)
        count = reader.message_count
        meta = source.metadata or {}
        start = end = None
        if count:
            try:
                start = int(meta['starting_time']['nanoseconds_since_epoch'])
                end = start + int(meta['duration']['nanoseconds'])
            except (KeyError, TypeError, ValueError):
                start, end = reader.start_time, reader.end_time - 1
        return BagInfo(str(source.path), [str(f) for f in source.files], topics, start, end,
                       storage_identifier=source.storage_identifier,
                       compression_mode=source.compression_mode,
                       compression_format=source.compression_format,
                       version=source.version, ros_distro=str(meta.get('ros_distro') or ''))
    finally:
        reader.close()


def messages(source: BagSource, wanted: Optional[set], decode: bool,
             start_ns: Optional[int]) -> Iterator:
    """(topic, type, log_time, data, decoder-or-None) per message, per file in storage order.

    rosbags has no publish time (rosbag2's sqlite3 storage keeps none before Kilted): the
    caller uses the log time for it.
    """
    from .decode import decoder_for
    from .reader import BagMessage

    reader = _open(source)
    try:
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not connections:
            return
        decoders = {}
        for conn, log_time, data in reader.messages(connections=connections, start=start_ns):
            msg = None
            if decode:
                decode_one = decoders.get(conn.topic)
                if decode_one is None:
                    decode_one = decoders[conn.topic] = decoder_for(
                        conn.topic, conn.msgtype,
                        _SCHEMA_ENCODINGS.get(conn.msgdef.format.name, ''),
                        conn.msgdef.data or '')
                msg = decode_one(data)
            yield BagMessage(conn.topic, conn.msgtype, log_time, log_time, bytes(data), msg)
    except BagError:
        raise
    except Exception as exc:    # damaged databases and frames make rosbags raise almost anything
        raise CorruptBagError(f'cannot read {source.path}: {type(exc).__name__}: '
                              f'{one_line(exc)}') from exc
    finally:
        reader.close()
