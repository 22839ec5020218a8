"""Bags the mcap library cannot read, read through ``rosbags``: sqlite3 (.db3) storage and
file- or message-compressed (zstd) bags, metadata versions 4-9.

Why two readers: rosbags reads every rosbag2 storage and compression, but not an MCAP file that
was never closed (it needs the summary or a clean end) nor rosbag2's ``unknown`` schema encoding
(its MCAP reader has no mapping for it), and it has no publish time. Plain MCAP bags, our own
included, therefore stay with mcap (:mod:`.reader`, :mod:`.scan`); this module serves the rest
through the same :class:`.reader.BagMessage` and :class:`.reader.BagInfo`.

Each storage file is opened on its own (rosbags' ``Reader`` on the ``.db3`` / ``.mcap`` file), as
rosbag2 reads a bag: the topics come from the file's own topics table or channels, and the
messages are matched to them by topic name. rosbags' directory reader instead takes the topics
from metadata.yaml and finds a file's messages only through a topic whose offered QoS equals the
file's: in bags of rosbag2 Foxy and Galactic the two differ (the topics table keeps Fast DDS's
infinite durations, {2147483647, 4294967295}; metadata.yaml may hold 0), and it then yields no
message at all. metadata.yaml is only compared with what the files hold (:mod:`.counts`). The
decompression of file- and message-compressed bags uses zstandard, as mcap does.
"""

import contextlib
import shutil
import tempfile
from pathlib import Path
from typing import Dict, Iterator, List, Optional

from .errors import BagError, CorruptBagError, NotRos2BagError, QosError, one_line
from .layout import SERIALIZATION_FORMAT, BagSource
from .model import BagInfo, BagMessage, TopicInfo
from .qos import parse_qos_profiles, qos_profiles_yaml

#: rosbags' MessageDefinitionFormat names -> MCAP schema encodings.
_SCHEMA_ENCODINGS = {'MSG': 'ros2msg', 'IDL': 'ros2idl', 'NONE': ''}


def _zstd():
    """zstd through ``zstandard``, the library mcap decompresses its chunks with."""
    import zstandard
    return zstandard


def _storage_text(source: BagSource) -> str:
    if source.compression_mode:
        return f'{source.compression_mode} compression {source.compression_format}'
    return 'uncompressed'


def _read_error(source: BagSource, file, exc) -> CorruptBagError:
    return CorruptBagError(f'cannot read {source.storage_identifier} bag {source.path} '
                           f'({_storage_text(source)}), file {Path(file).name}: '
                           f'{type(exc).__name__}: {one_line(exc)}')


@contextlib.contextmanager
def _storages(source: BagSource):
    """One open rosbags Reader per storage file of the bag, in metadata.yaml's order (a
    file-compressed bag's files decompressed into a temporary directory first)."""
    try:
        from rosbags.rosbag2 import Reader
    except ImportError:
        raise BagError(f'bag {source.path} is a {source.storage_identifier} bag; reading it '
                       'needs the rosbags package (pip install rosbags)') from None
    with contextlib.ExitStack() as stack:
        files: List[Path] = list(source.files)
        if source.compression_mode == 'file':
            tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix='bag-')))
            zstd = _zstd()
            plain = []
            for file in files:
                target = tmp / file.stem        # 'x_0.db3.zstd' -> 'x_0.db3'
                try:
                    with open(file, 'rb') as raw, zstd.ZstdDecompressor().stream_reader(raw) as src, \
                            open(target, 'wb') as dst:
                        shutil.copyfileobj(src, dst)
                except Exception as exc:    # OSError, the zstd module's own errors
                    raise _read_error(source, file, exc) from None
                plain.append(target)
            files = plain
        readers = []
        for file in files:
            try:
                reader = Reader(file)
                reader.open()
            except Exception as exc:    # ReaderError, the sqlite3 and mcap parsers' own errors
                raise _read_error(source, file, exc) from None
            stack.callback(reader.close)
            readers.append(reader)
        yield readers


def _definitions(readers) -> Dict[str, object]:
    """type name -> the first message definition a file has for it (sqlite3 bags before schema
    version 4 have none)."""
    found = {}
    for reader in readers:
        for conn in reader.connections:
            if conn.msgdef.format.name != 'NONE':
                found.setdefault(conn.msgtype, conn.msgdef)
    return found


def _metadata_topics(source: BagSource) -> Dict[str, dict]:
    """topic -> its metadata.yaml topic_metadata ({} without metadata.yaml)."""
    out = {}
    for entry in (source.metadata or {}).get('topics_with_message_count') or []:
        meta = (entry or {}).get('topic_metadata') or {}
        if meta.get('name'):
            out.setdefault(str(meta['name']), meta)
    return out


def _qos_text(offered) -> str:
    """offered_qos_profiles in the version-9 form (either form in; '' if not rosbag2's)."""
    try:
        return qos_profiles_yaml(parse_qos_profiles(offered))
    except QosError:
        return ''


def bag_info(source: BagSource):
    """:class:`.reader.BagInfo` of a bag rosbags reads: the topics, counts and times its files
    hold; topics only metadata.yaml lists have count 0 (:mod:`.counts` compares the two)."""

    listed = _metadata_topics(source)
    topics: Dict[str, TopicInfo] = {}
    start = end = None
    with _storages(source) as readers:
        definitions = _definitions(readers)
        for file, reader in zip(source.files, readers):
            for conn in reader.connections:
                encoding = getattr(conn.ext, 'serialization_format', SERIALIZATION_FORMAT)
                if encoding != SERIALIZATION_FORMAT:
                    raise NotRos2BagError(f'bag {source.path}: topic {conn.topic} has serialization '
                                          f'format {encoding!r}, not cdr: not a ROS 2 bag')
                known = topics.get(conn.topic)
                if known is not None:
                    if known.type_name != conn.msgtype:
                        raise CorruptBagError(f'bag {source.path}: topic {conn.topic} has type '
                                              f'{known.type_name} and {conn.msgtype} in different files')
                    topics[conn.topic] = known._replace(message_count=known.message_count + conn.msgcount)
                    continue
                msgdef = definitions.get(conn.msgtype, conn.msgdef)
                meta = listed.get(conn.topic) or {}
                if meta.get('type') and str(meta['type']) != conn.msgtype:
                    raise CorruptBagError(f'bag {source.path}: topic {conn.topic} is '
                                          f'{conn.msgtype} in {file.name} but {meta["type"]} in '
                                          'metadata.yaml')
                topics[conn.topic] = TopicInfo(
                    name=conn.topic, type_name=conn.msgtype, message_encoding=encoding,
                    schema_encoding=_SCHEMA_ENCODINGS.get(msgdef.format.name, ''),
                    definition=msgdef.data or '',
                    offered_qos_profiles=_qos_text(meta.get('offered_qos_profiles')) if meta else '',
                    type_hash=conn.digest or str(meta.get('type_description_hash') or ''),
                    message_count=conn.msgcount)
            if reader.message_count:
                start = reader.start_time if start is None else min(start, reader.start_time)
                last = reader.end_time - 1      # rosbags' end_time is one past the last message
                end = last if end is None else max(end, last)
    for name, meta in listed.items():     # listed, but in no file: nothing held
        if name not in topics:
            topics[name] = TopicInfo(
                name=name, type_name=str(meta.get('type') or ''),
                message_encoding=str(meta.get('serialization_format') or SERIALIZATION_FORMAT),
                schema_encoding='', definition='',
                offered_qos_profiles=_qos_text(meta.get('offered_qos_profiles')),
                type_hash=str(meta.get('type_description_hash') or ''), message_count=0)
    order = list(listed) + [t for t in topics if t not in listed]
    meta = source.metadata or {}
    return BagInfo(str(source.path), [str(f) for f in source.files], {t: topics[t] for t in order},
                   start, end, storage_identifier=source.storage_identifier,
                   compression_mode=source.compression_mode,
                   compression_format=source.compression_format,
                   version=source.version, ros_distro=str(meta.get('ros_distro') or ''))


def messages(source: BagSource, wanted: Optional[set], decode: bool,
             start_ns: Optional[int]) -> Iterator:
    """(topic, type, log_time, data, decoder-or-None) per message, per file in storage order.

    rosbags has no publish time (rosbag2's sqlite3 storage keeps none before Kilted): the
    caller uses the log time for it.
    """
    from .decode import decoder_for

    # A frame may not state its content size: decompressobj reads it whole either way.
    decompress = (lambda data: _zstd().ZstdDecompressor().decompressobj().decompress(data)) \
        if source.compression_mode == 'message' else None
    with _storages(source) as readers:
        definitions = _definitions(readers)
        decoders = {}
        for file, reader in zip(source.files, readers):
            connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
            if not connections:
                continue
            try:
                for conn, log_time, data in reader.messages(connections=connections, start=start_ns):
                    data = bytes(decompress(data) if decompress else data)
                    msg = None
                    if decode:
                        decode_one = decoders.get(conn.topic)
                        if decode_one is None:
                            msgdef = definitions.get(conn.msgtype, conn.msgdef)
                            decode_one = decoders[conn.topic] = decoder_for(
                                conn.topic, conn.msgtype, _SCHEMA_ENCODINGS.get(msgdef.format.name, ''),
                                msgdef.data or '')
                        msg = decode_one(data)
                    yield BagMessage(conn.topic, conn.msgtype, log_time, log_time, data, msg)
            except BagError:
                raise
            except Exception as exc:    # damaged databases and frames make rosbags raise almost anything
                raise _read_error(source, file, exc) from exc
