"""Reading bags: one message iterator (:func:`read`) for decoded messages or raw CDR bytes.

A bag is a rosbag2 bag directory (metadata.yaml and its .mcap or .db3 files, or just .mcap
files) or a single .mcap or .db3 file. Plain MCAP bags, complete or truncated, are read with
mcap; sqlite3 and compressed bags with rosbags (:mod:`.rosbags_io` says why both). Decoding
uses the definitions the bag carries (:mod:`.decode`), so a bag reads back without the message
packages installed; only a topic recorded without definition needs its type installed.
Topic names are accepted with or without the leading '/' (:func:`.layout.resolve_topic`).

Every function raises :class:`.BagError` (never another exception) for a bag it cannot read:
missing path, empty or non-MCAP file, truncated file, directory without a bag, undecodable data.
"""

from typing import Dict, Iterable, Iterator, List, Optional, Tuple

from .errors import BagError, CorruptBagError, one_line, os_error
from .layout import (MCAP_STORAGE, alternate_topic_name, bag_source, check_complete,
                     check_mcap_file, check_ros2_channel, resolve_topic)
from .decode import decoder_for
from . import rosbags_io
from .model import BagInfo, BagMessage, TopicInfo  # noqa: F401 (re-exported)
from .scan import scan_mcap

#: Message orders of :func:`read`.
ORDERS = ('log', 'file', 'publish')


def topic_info(schema, channel, message_count: Optional[int] = None) -> TopicInfo:
    """A :class:`TopicInfo` from mcap ``Schema`` and ``Channel`` records."""
    metadata = channel.metadata
    return TopicInfo(
        name=channel.topic,
        type_name=schema.name if schema is not None else '',
        message_encoding=channel.message_encoding,
        schema_encoding=schema.encoding if schema is not None else '',
        definition=schema.data.decode('utf-8', errors='replace') if schema is not None else '',
        offered_qos_profiles=metadata.get('offered_qos_profiles', ''),
        type_hash=metadata.get('topic_type_hash', ''),
        message_count=message_count)


def _read_error(file, exc) -> BagError:
    return CorruptBagError(f'cannot read {file}: {type(exc).__name__}: {one_line(exc)}')


def _open(file):
    try:
        return open(file, 'rb')
    except OSError as exc:
        raise os_error(file, exc) from None


def bag_info(path) -> BagInfo:
    """Topics (types, QoS offers, counts) and time range of a complete bag, from its summaries.

    :raises BagError: as :func:`read` without ``allow_truncated``; a file without summary
    """
    from mcap.reader import make_reader

    source = bag_source(path)
    if source.reader != MCAP_STORAGE:
        return rosbags_io.bag_info(source)
    files = source.files
    topics: Dict[str, TopicInfo] = {}
    start = end = None
    for file in files:
        check_complete(file)
        with _open(file) as stream:
            try:
                summary = make_reader(stream).get_summary()
            except Exception as exc:    # damaged files make mcap raise almost anything
                raise _read_error(file, exc) from exc
        if summary is None:
            raise CorruptBagError(f'{file} has no summary section')
        stats = summary.statistics
        counts = dict(stats.channel_message_counts) if stats is not None else {}
        if stats is not None and stats.message_count:
            start = stats.message_start_time if start is None else min(start, stats.message_start_time)
            end = stats.message_end_time if end is None else max(end, stats.message_end_time)
        for channel_id, channel in sorted(summary.channels.items()):
            schema = summary.schemas.get(channel.schema_id)
            check_ros2_channel(file, schema, channel)
            count = counts.get(channel_id, 0) if stats is not None else None
            known = topics.get(channel.topic)
            if known is None:
                topics[channel.topic] = topic_info(schema, channel, count)
            else:
                total = None if known.message_count is None or count is None \
                    else known.message_count + count
                topics[channel.topic] = known._replace(message_count=total)
    meta = source.metadata or {}
    return BagInfo(str(path), [str(f) for f in files], topics, start, end,
                   version=source.version, ros_distro=str(meta.get('ros_distro') or ''))


def bag_topics(path) -> Dict[str, str]:
    """topic -> type name of every channel in a complete bag (from the summaries).

    :raises BagError: as :func:`bag_info`
    """
    return {name: t.type_name for name, t in bag_info(path).topics.items()}


def read(path, topics: Optional[Iterable[str]] = None, *, decode: bool = True,
         allow_truncated: bool = False, start_ns: Optional[int] = None,
         order: str = 'log', check_crcs: bool = True) -> Iterator[BagMessage]:
    """Yield the messages of a bag (directory or .mcap) as :class:`BagMessage`.

    :param topics: only these topics (names with or without the leading '/'; names the bag
        does not have select nothing); None: all
    :param decode: decode each message from the embedded schema (``msg``); False: only the CDR
        bytes (``data``, always there), which is much faster
    :param allow_truncated: read a file that was not closed (crash) up to its break, in file
        order, instead of raising
    :param start_ns: skip messages logged before this time
    :param order: 'log': per file in log-time order (a truncated file in file order); 'file': as
        written; 'publish': all files sorted by publish time (ties in file order), in memory
    :param check_crcs: check the CRC of every chunk read (a mismatch raises); False reads a
        damaged chunk as stored (``--ignore-crc``). :func:`.scan.check_integrity` checks the
        whole bag, also the chunks of topics not read.
    :raises BagError: missing path, not MCAP, empty or truncated file, not a ROS 2 bag (encodings),
        undecodable message, unknown ``order``
    """
    if order not in ORDERS:
        raise BagError(f'order must be one of {", ".join(ORDERS)}, got {order!r}')
    source = bag_source(path)
    wanted = None
    if topics is not None:
        names = list(topics)
        if allow_truncated and source.reader == MCAP_STORAGE:   # no summary to ask: both forms
            wanted = set(names) | {alternate_topic_name(n) for n in names}
        else:
            available = bag_info(path).topics
            wanted = {r for r in (resolve_topic(n, available) for n in names) if r is not None}
    if source.reader != MCAP_STORAGE:
        messages = rosbags_io.messages(source, wanted, decode, start_ns)
        if order == 'publish':  # no publish time: log time, files in order
            messages = sorted(messages, key=lambda m: m.publish_time_ns)
        yield from messages
        return
    files = source.files
    if order == 'publish':
        messages = [m for file in files
                    for m in _read_file(file, wanted, decode, allow_truncated, start_ns, False, check_crcs)]
        messages.sort(key=lambda m: m.publish_time_ns)      # stable: ties keep file order
        yield from messages
        return
    for file in files:
        yield from _read_file(file, wanted, decode, allow_truncated, start_ns, order == 'log',
                              check_crcs)


def _read_file(file, wanted, decode, allow_truncated, start_ns, log_time_order, check_crcs=True):
    """The messages of one file: (schema, channel, message) from mcap's reader or a scan."""
    complete = check_mcap_file(file)
    if not complete and not allow_truncated:
        check_complete(file)    # raises TruncatedBagError
    records = _indexed_records(file, wanted, start_ns, log_time_order, check_crcs) if complete \
        else _scanned_records(file, wanted, start_ns)
    decoders = {}
    try:
        for schema, channel, message in records:
            decode_one = decoders.get(channel.id)
            if decode_one is None:
                check_ros2_channel(file, schema, channel)
                decode_one = decoders[channel.id] = decoder_for(
                    channel.topic, schema.name, schema.encoding,
                    schema.data.decode('utf-8', errors='replace')) if decode else _no_decoding
            yield BagMessage(channel.topic, schema.name, message.log_time, message.publish_time,
                             bytes(message.data), decode_one(message.data))
    except BagError:
        raise
    except Exception as exc:    # damaged files make mcap and the CDR decoder raise almost anything
        raise _read_error(file, exc) from exc


def _no_decoding(_data):
    return None


def _indexed_records(file, wanted, start_ns, log_time_order, check_crcs=True):
    from mcap.reader import make_reader
    with _open(file) as stream:
        # Chunk CRCs are checked: a flipped bit is an error naming the file, never an altered message.
        reader = make_reader(stream, validate_crcs=check_crcs)
        yield from reader.iter_messages(topics=None if wanted is None else sorted(wanted),
                                        starting_at=start_ns, log_time_order=log_time_order)


def _scanned_records(file, wanted, start_ns):
    """(schema, channel, message) of a file that was not closed, in file order, up to its break."""
    from mcap import records as r

    schemas, channels = {}, {}
    for record in scan_mcap(file):
        if isinstance(record, r.Schema):
            schemas.setdefault(record.id, record)
        elif isinstance(record, r.Channel):
            channels.setdefault(record.id, record)
        elif isinstance(record, r.Message):
            channel = channels.get(record.channel_id)
            if channel is None:
                raise CorruptBagError(f'{file}: message on channel {record.channel_id}, '
                                      'which has no channel record')
            if wanted is not None and channel.topic not in wanted:
                continue
            if start_ns is not None and record.log_time < start_ns:
                continue
            yield schemas.get(channel.schema_id), channel, record


def iter_bag(path, topics: Optional[Iterable[str]] = None, *,
             allow_truncated: bool = False) -> Iterator[BagMessage]:
    """The decoded messages of a bag: ``read(path, topics, allow_truncated=...)``."""
    return read(path, topics, allow_truncated=allow_truncated)


def read_bag(path, topics: Optional[Iterable[str]] = None, *,
             allow_truncated: bool = False) -> Dict[str, List[Tuple[int, int, object]]]:
    """A whole bag, decoded: topic -> [(log_time_ns, publish_time_ns, msg), ...].

    Every topic in the bag (or every one of ``topics``) has a key, also with no messages.
    See :func:`read` for the arguments and errors.
    """
    wanted = None if topics is None else list(topics)
    out: Dict[str, List[Tuple[int, int, object]]] = {}
    if wanted is not None:
        out.update((t, []) for t in wanted)
    elif not allow_truncated:
        out.update((t, []) for t in bag_topics(path))
    # Keys as asked for: a name asked without (with) the '/' gets the bag's messages of the other form.
    asked = {alternate_topic_name(n): n for n in wanted or () if alternate_topic_name(n) not in out}
    for m in read(path, wanted, allow_truncated=allow_truncated):
        key = m.topic if m.topic in out or wanted is None else asked.get(m.topic, m.topic)
        out.setdefault(key, []).append((m.log_time_ns, m.publish_time_ns, m.msg))
    return out


def iter_metadata(path, *, allow_truncated: bool = False) -> Iterator[Tuple[str, Dict[str, str]]]:
    """(name, {key: value}) of every MCAP metadata record in the bag's file(s), in file order.

    :raises BagError: as :func:`read`
    """
    from mcap.reader import make_reader
    from mcap.records import Metadata

    source = bag_source(path)
    if source.reader != MCAP_STORAGE:
        return      # sqlite3 has no metadata records; rosbags does not open compressed MCAP's
    for file in source.files:
        if not check_mcap_file(file):
            if not allow_truncated:
                check_complete(file)
            records = [m for m in scan_mcap(file) if isinstance(m, Metadata)]
        else:
            try:
                with _open(file) as stream:
                    records = list(make_reader(stream).iter_metadata())
            except BagError:
                raise
            except Exception as exc:
                raise _read_error(file, exc) from exc
        for record in records:
            yield record.name, dict(record.metadata)
