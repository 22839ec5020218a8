"""Recovery: rewrite what survived of a damaged bag into a complete one (``sm_bag_recover``).

A recorder killed with SIGKILL (or a power loss) leaves an MCAP file without summary and footer,
and no metadata.yaml; ``rosbags`` and mcap's ``make_reader`` refuse it. :func:`recover` reads the
file record by record, reading around damage (:func:`.scan.scan_mcap`), in two passes: the first
collects every schema and channel that survived (any chunk, the summary) and counts the messages,
the second writes them with :class:`.writer.BagWriter`: the same schemas, channels (offered QoS,
type hash), metadata records (the run's configuration included) and messages, with summary,
footer, the ``rosbag2`` metadata record and metadata.yaml. It adds a ``sm_bag_recover`` metadata
record saying what was damaged. The source is only read.

It works on records, not on decoded messages: it copies the messages' bytes as they are and must
step over a bad chunk, which mcap's indexed reader cannot. Every message of every intact chunk is
written; a chunk that fails its CRC is reported (byte offset, topics, messages lost) and left out,
since the new bag's CRCs would make altered data look intact. With ``keep_unverified`` its
messages are kept as far as each record's framing is intact, and the ``sm_bag_recover`` metadata
record lists them under ``unverified``.
"""

import contextlib
from pathlib import Path
from typing import Dict, List, Optional


from .decode import is_exactly
from .errors import BagWriteError, CorruptBagError, MessageTypeError, NotRos2BagError, QosError
from .layout import (CHANNEL_METADATA, MCAP_MAGIC, MCAP_STORAGE, METADATA_FILENAME, PROFILE, ROS_DISTRO,
                     BagSource, bag_source, check_ros2_channel, load_yaml)
from .qos import parse_qos_profiles, qos_profiles_yaml
from .reader import TopicInfo, bag_info, read, topic_info
from .scan import ScanReport, scan_mcap
from .schema import message_definition
from .writer import BagWriter

#: Name of the metadata record the recovered bag gets.
RECOVER_METADATA = 'sm_bag_recover'
#: Files of a bag directory that --force may remove from an existing output (nothing else).
_BAG_FILE_PATTERNS = ('*.mcap', METADATA_FILENAME, METADATA_FILENAME + '.tmp')


class FileResult:
    """What was found in one source file."""

    def __init__(self, report: ScanReport):
        self.report = report
        self.messages = 0
        self.first_log_ns: Optional[int] = None
        self.last_log_ns: Optional[int] = None


class Recovery:
    """Outcome of :func:`recover`: per-topic counts, the damage of each source file."""

    def __init__(self, source: Path, output: Path):
        self.source = source
        self.output = output
        self.files: List[FileResult] = []
        self.counts: Dict[str, int] = {}      # topic -> messages recovered (also 0)
        self.metadata_names: List[str] = []
        self.skipped_attachments = 0
        self.keep_unverified = False  #: messages of chunks failing their CRC kept where framed
        self.converted_from = ''      #: storage of a source rewritten as MCAP ('' for MCAP)
        self.notes: List[str] = []      #: what was read around (metadata.yaml, lost channels)
        self.warnings: List[str] = []   #: what was lost, one line (empty: nothing)

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    @property
    def damaged(self) -> bool:
        return any(f.report.damage_offset is not None or f.report.problems for f in self.files)

    def lines(self) -> List[str]:
        """The report sm_bag_recover prints."""
        out = []
        if self.converted_from:
            out.append(f'{self.source}: a complete {self.converted_from} bag (read by rosbags), '
                       'rewritten as MCAP')
        out += self.notes
        for f in self.files:
            r = f.report
            if not r.problems and r.damage_offset is None:
                out.append(f'{r.path}: no damage found (complete file, {r.size} bytes)')
            else:
                for p in r.problems:
                    if p.crash and p.offset >= r.end_offset:
                        lost = r.size - p.offset
                        out.append(f'{r.path}: damage starts at byte {p.offset} of {r.size}: '
                                   f'{p.what}' + (f'; the {lost} bytes from there on are not '
                                                  'recovered' if lost else ''))
                    else:
                        kept = 'its messages are not recovered' if p.lost else 'nothing lost'
                        out.append(f'{r.describe(p)} ({kept})')
            if f.messages:
                out.append(f'{r.path}: {f.messages} messages recovered, log time '
                           f'{f.first_log_ns / 1e9:.3f} s .. {f.last_log_ns / 1e9:.3f} s')
        out.append(f'recovered {self.message_count} messages on {len(self.counts)} topics '
                   f'into {self.output}')
        out += [f'  {topic}: {n}' for topic, n in self.counts.items()]
        if self.metadata_names:
            out.append('metadata records kept: ' + ', '.join(self.metadata_names))
        if self.skipped_attachments:
            out.append(f'{self.skipped_attachments} attachment(s) not copied')
        return out


def default_output(source) -> Path:
    source = Path(source)
    if source.is_file():
        return source.with_name(f'{source.stem}_recovered')
    return source.with_name(f'{source.resolve().name}_recovered')


def _source_info(source: Path) -> dict:
    """custom_data and ros_distro of the source's metadata.yaml, when there is a readable one."""
    meta = source / METADATA_FILENAME if source.is_dir() else None
    if meta is None or not meta.is_file():
        return {}
    try:
        info = load_yaml(meta.read_text(encoding='utf-8'))['rosbag2_bagfile_information']
        return {'custom_data': info.get('custom_data') or None,
                'ros_distro': str(info.get('ros_distro') or ROS_DISTRO)}
    except Exception:   # a damaged metadata.yaml is no reason not to recover the data
        return {}


def _prepare_output(output: Path, sources: List[Path], force: bool) -> None:
    resolved = output.resolve()
    for src in sources:
        if resolved == src.resolve() or resolved in src.resolve().parents:
            raise BagWriteError(f'output {output} would overwrite the source {src}')
    if not output.exists():
        return
    if not output.is_dir():
        raise BagWriteError(f'output {output} exists and is not a directory')
    if not any(output.iterdir()):
        return
    if not force:
        raise BagWriteError(f'output {output} exists (use --force to replace it)')
    for pattern in _BAG_FILE_PATTERNS:
        for path in output.glob(pattern):
            if path.is_file():
                path.unlink()
    others = sorted(p.name for p in output.iterdir())
    if others:
        raise BagWriteError(f'output {output} holds files that are not a bag '
                            f'({", ".join(others)}); not removing them')


class _Channels:
    """Schemas and channels of one file, from every record the scan read (any chunk, the summary)."""

    def __init__(self):
        self.schemas: Dict[int, object] = {}
        self.channels: Dict[int, object] = {}
        self.messages: Dict[int, int] = {}      # channel id -> messages seen
        self.from_metadata: Dict[int, str] = {}  # channel id -> topic, matched via metadata.yaml
        self.first_data: Dict[int, bytes] = {}  # channel id -> its first message's bytes (to match an orphan's type)
        self.announced: Dict[int, dict] = {}    # channel id -> its sm_record.channel metadata record


def _collect(file: Path, result: FileResult, known: _Channels, salvage: bool = False):
    """Pass 1: every record of ``file``; checks it is a ROS 2 bag, counts the messages."""
    from mcap import records as r

    for record in scan_mcap(file, result.report, salvage=salvage):
        if isinstance(record, r.Header):
            if record.profile != PROFILE:
                raise NotRos2BagError(f'{file} has MCAP profile {record.profile!r}, not '
                                      f'{PROFILE!r}: not a ROS 2 bag')
        elif isinstance(record, r.Schema):
            known.schemas.setdefault(record.id, record)
        elif isinstance(record, r.Channel):
            known.channels.setdefault(record.id, record)
        elif isinstance(record, r.Metadata) and record.name == CHANNEL_METADATA:
            try:
                known.announced.setdefault(int(record.metadata['channel_id']), dict(record.metadata))
            except (KeyError, ValueError):
                pass    # not one of ours: the other ways of matching remain
        elif isinstance(record, r.Message):
            known.messages[record.channel_id] = known.messages.get(record.channel_id, 0) + 1
            known.first_data.setdefault(record.channel_id, record.data)
            result.messages += 1


def _metadata_types(metadata: Optional[dict]) -> Dict[str, str]:
    """topic -> type name, as metadata.yaml lists them ({} without a readable one)."""
    types = {}
    for entry in (metadata or {}).get('topics_with_message_count') or []:
        try:
            types[str(entry['topic_metadata']['name'])] = str(entry['topic_metadata']['type'])
        except (KeyError, TypeError):
            continue
    return types


def _add_topics(file: Path, known: _Channels, topics: dict, metadata: Optional[dict], notes: List[str]) -> None:
    """``topics`` (topic -> :class:`.reader.TopicInfo`) from the channels of one file.

    A channel whose schema record was in a lost chunk (a writer that writes each schema once, as
    rosbag2 does) takes its type from metadata.yaml; the definition is then the installed type's.
    """
    listed = _metadata_types(metadata)
    for record in known.channels.values():
        schema = known.schemas.get(record.schema_id)
        if schema is None and record.topic in listed and record.message_encoding == 'cdr':
            entry = topic_info(None, record)._replace(type_name=listed[record.topic])
            notes.append(f'{file}: the schema record of {record.topic} is lost; its type is taken from '
                         f'metadata.yaml, {entry.type_name}')
        else:
            check_ros2_channel(file, schema, record)
            entry = topic_info(schema, record)
        try:    # the form of the version written (9: policy names), whatever the source's
            entry = entry._replace(offered_qos_profiles=qos_profiles_yaml(
                parse_qos_profiles(entry.offered_qos_profiles)))
        except QosError:    # not rosbag2's: the recovered bag says nothing about the QoS
            entry = entry._replace(offered_qos_profiles='')
        known_entry = topics.setdefault(record.topic, entry)
        if known_entry.type_name != entry.type_name:
            raise CorruptBagError(f'topic {record.topic} has type {known_entry.type_name} and '
                                  f'{entry.type_name} in different files')


def _match_orphans(known: _Channels, topics: dict, metadata: Optional[dict], notes: List[str],
                   file: Path, report: ScanReport) -> None:
    """Channels with messages but no channel record left (it was in a lost chunk): named by their
    ``sm_record.channel`` announcement (:mod:`.writer`) if it survived; else matched to a topic
    of metadata.yaml with no channel. A topic is a candidate if it has at least as many messages and
    the orphan's first message is one whole message of its type (:func:`.decode.is_exactly`; a type
    rosbags does not know stays a candidate); an orphan with one candidate left, or with one of the
    same message count, is matched, and that topic is no candidate for the others; the last orphan
    and the last topic left are matched whatever metadata.yaml counted."""
    orphans = sorted(c for c in known.messages if c not in known.channels)
    if not orphans:
        return
    listed = {}
    for entry in (metadata or {}).get('topics_with_message_count') or []:
        try:
            meta = entry['topic_metadata']
            listed[str(meta['name'])] = (str(meta['type']), str(meta.get('offered_qos_profiles') or ''),
                                         str(meta.get('type_description_hash') or ''),
                                         int(entry.get('message_count') or 0))
        except (KeyError, TypeError, ValueError):
            continue
    free = {name: v for name, v in listed.items() if name not in topics}
    matched = {}
    for channel in orphans:
        note = known.announced.get(channel)
        if note and note.get('topic') and note.get('type') and note['topic'] not in topics:
            matched[channel] = (note['topic'], (note['type'], note.get('offered_qos_profiles', ''),
                                                note.get('type_hash', ''), 0))
            free.pop(note['topic'], None)
    progress = True
    while progress:
        progress = False
        for channel in orphans:
            if channel in matched:
                continue
            seen = known.messages[channel]
            fits = [n for n, v in free.items() if v[3] >= seen
                    and is_exactly(v[0], known.first_data[channel]) is not False]
            same = [n for n in fits if free[n][3] == seen]
            name = fits[0] if len(fits) == 1 else same[0] if len(same) == 1 else None
            if name is not None:
                matched[channel] = (name, free.pop(name))
                progress = True
    rest = [c for c in orphans if c not in matched]
    if len(rest) == 1 and len(free) == 1:   # the last of both, whatever metadata.yaml counted
        matched[rest[0]] = free.popitem()
    for channel in orphans:
        if channel not in matched:
            notes.append(f'{file}: {known.messages[channel]} message(s) on channel {channel}, whose '
                         'channel record is lost and which metadata.yaml does not identify: not '
                         'recovered')
            continue
        name, (type_name, qos, type_hash, _count) = matched[channel]
        try:
            qos = qos_profiles_yaml(parse_qos_profiles(qos))
        except QosError:
            qos = ''
        topics[name] = TopicInfo(name, type_name, 'cdr', '', '', qos, type_hash, None)
        known.from_metadata[channel] = name
        report.topics.setdefault(channel, name)
        source = 'its announcement' if channel in known.announced else 'metadata.yaml'
        notes.append(f'{file}: the channel record of {name} is lost; its '
                     f'{known.messages[channel]} message(s) (channel {channel}) are recovered '
                     f'with the type {source} gives, ' + type_name)


def _write_messages(file: Path, known: _Channels, limit: int, on_message, on_other, salvage: bool = False):
    """Pass 2: hand on the messages (at most ``limit``: the count of pass 1) and other records."""
    from mcap import records as r

    written = 0
    for record in scan_mcap(file, ScanReport(file), salvage=salvage):
        if isinstance(record, r.Message):
            if written >= limit:
                return
            written += 1
            channel = known.channels.get(record.channel_id)
            topic = channel.topic if channel is not None else known.from_metadata.get(record.channel_id)
            if topic is not None:
                on_message(record, topic)
        elif not isinstance(record, (r.Header, r.Schema, r.Channel)):
            on_other(record)


def _bag_files(source: Path, notes: List[str]) -> BagSource:
    """The bag's storage; a directory whose metadata.yaml is unreadable is read from its .mcap files."""
    try:
        return bag_source(source)
    except CorruptBagError as exc:
        meta = source / METADATA_FILENAME
        if not (source.is_dir() and meta.is_file()) or not sorted(source.glob('*.mcap')):
            raise
        notes.append(f'{meta} is unreadable ({exc}); recovering from the .mcap files')
        return BagSource(source, sorted(source.glob('*.mcap')), MCAP_STORAGE, '', '', None, None)


def lost_line(recovery: Recovery) -> str:
    """One line: what the damaged chunks cost (empty if no message was lost)."""
    lost = [(f.report, p) for f in recovery.files for p in f.report.corrupt if p.lost]
    if not lost:
        return ''
    dropped = [p for _, p in lost if not p.unverified]
    known = sum(p.messages for p in dropped if p.messages is not None)
    total = f'{known}{"+" if any(p.messages is None for p in dropped) else ""}'
    unverified = sum(p.unverified for _, p in lost)
    parts = []
    for report, p in lost:
        topics = ', '.join(report.topics_of(p)) or 'topics unknown'
        n = (f'{p.unverified} messages kept unverified' if p.unverified else
             f'{p.messages} messages lost' if p.messages is not None else 'its messages lost')
        parts.append(f'byte {p.offset} ({topics}; {n})')
    kept = f', {unverified} kept unverified' if unverified else ''
    return (f'{len(lost)} damaged chunk(s), {total} messages lost{kept}: ' + '; '.join(parts)
            + ('' if unverified or recovery.keep_unverified else ' (--keep-unverified keeps the records whose '
               'framing is intact)'))


def recover(source, output=None, force: bool = False, ignore_crc: bool = False,
            keep_unverified: bool = False) -> Recovery:
    """Write the readable part of bag ``source`` as a complete bag ``output``.

    :param source: bag directory or .mcap file (a damaged one, typically)
    :param output: bag directory to create; default :func:`default_output`
    :param force: replace an existing output bag (only its .mcap files and metadata.yaml)
    :param ignore_crc: accepted for the other tools' sake; a chunk failing its CRC never stops recovery
    :param keep_unverified: keep the messages of a chunk that fails its CRC where each record's framing
        is intact (marked in the output's ``sm_bag_recover`` metadata record)
    :raises BagError: nothing recoverable (missing, empty, not MCAP, not a ROS 2 bag), or the output
        cannot be written
    """
    from mcap import records as r

    source = Path(source)
    notes: List[str] = []
    bag = _bag_files(source, notes)
    output = Path(output) if output is not None else default_output(source)
    if bag.reader != MCAP_STORAGE:
        return _convert(bag, output, force)
    files = bag.files
    recovery = Recovery(source, output)
    recovery.notes = notes
    recovery.keep_unverified = keep_unverified

    # Pass 1: read everything, check it is a ROS 2 bag, before touching the output.
    topics: Dict[str, TopicInfo] = {}
    channels: List[_Channels] = []
    for file in files:
        result = FileResult(ScanReport(file))
        known = _Channels()
        _collect(file, result, known, keep_unverified)
        if result.report.end_offset <= len(MCAP_MAGIC) and not result.messages:
            raise CorruptBagError(f'{file}: nothing to recover '
                                  f'({result.report.damage or "no record"} '
                                  f'at byte {result.report.damage_offset})')
        _add_topics(file, known, topics, bag.metadata, notes)
        recovery.files.append(result)
        channels.append(known)
    for file, known, result in zip(files, channels, recovery.files):
        _match_orphans(known, topics, bag.metadata, notes, file, result.report)
    line = lost_line(recovery)
    if line:
        recovery.warnings.append(line)

    _prepare_output(output, files, force)
    info = _source_info(source)
    writer = BagWriter(output, custom_data=info.get('custom_data'),
                       ros_distro=info.get('ros_distro', ROS_DISTRO), fsync=False)
    with _closed_on_error(writer):
        def add(topic):
            t = topics[topic]
            writer.add_topic(topic, t.type_name, t.offered_qos_profiles, t.type_hash,
                             *_definition(t))
            recovery.counts.setdefault(topic, 0)

        def on_message(record, topic):
            if not writer.has_topic(topic):
                add(topic)
            writer.write(topic, record.data, record.log_time, record.publish_time)
            recovery.counts[topic] += 1
            result = recovery.files[index]
            if result.first_log_ns is None:
                result.first_log_ns = result.last_log_ns = record.log_time
            result.first_log_ns = min(result.first_log_ns, record.log_time)
            result.last_log_ns = max(result.last_log_ns, record.log_time)

        def on_other(record):
            if isinstance(record, r.Metadata):
                if record.name not in ('rosbag2', RECOVER_METADATA, CHANNEL_METADATA) and \
                        record.name not in recovery.metadata_names:
                    writer.add_metadata(record.name, dict(record.metadata))
                    recovery.metadata_names.append(record.name)
            elif isinstance(record, r.Attachment):
                recovery.skipped_attachments += 1

        # Pass 2: write what pass 1 counted (a file still growing is cut at the same place).
        for index, (file, first, known) in enumerate(zip(files, recovery.files, channels)):
            before = recovery.message_count
            _write_messages(file, known, first.messages, on_message, on_other, keep_unverified)
            first.messages = recovery.message_count - before
        for topic in topics:
            if not writer.has_topic(topic):
                add(topic)
        writer.add_metadata(RECOVER_METADATA, {
            'source': str(source),
            'complete': str(not recovery.damaged).lower(),
            'damage': '; '.join(f.report.describe(p) for f in recovery.files
                                for p in f.report.problems),
            'messages': str(recovery.message_count),
            'lost': line,
            'unverified': '; '.join(f'{f.report.path}: chunk at byte {p.offset}: {p.unverified} messages kept '
                                    'although its CRC fails' for f in recovery.files for p in f.report.problems
                                    if p.unverified),
        })
        writer.close()
    return recovery


@contextlib.contextmanager
def _closed_on_error(writer: BagWriter):
    """Close ``writer`` if the block fails (what it holds is then a complete bag), and re-raise."""
    try:
        yield writer
    except BaseException:
        if not writer.closed:
            try:
                writer.close()
            except Exception:   # the block's error is the one to report
                pass
        raise


def _definition(topic: TopicInfo):
    """(definition, schema encoding) to write: the bag's, else the installed type's (ros2msg),
    else rosbag2's 'unknown' with no text (mcap and rosbag2 read that, rosbags does not)."""
    if topic.definition.strip() and topic.schema_encoding in ('ros2msg', 'ros2idl'):
        return topic.definition, topic.schema_encoding
    try:
        return message_definition(topic.type_name), 'ros2msg'
    except MessageTypeError:
        return '', 'unknown'


def _convert(source: BagSource, output: Path, force: bool) -> Recovery:
    """A bag only rosbags reads (sqlite3, compressed): rosbags checks it as a whole as it opens
    it, so nothing is partly readable; it is rewritten through :func:`.reader.read` as MCAP."""
    info = bag_info(source.path)
    recovery = Recovery(source.path, output)
    _prepare_output(output, source.files, force)
    meta = source.metadata or {}
    writer = BagWriter(output, custom_data=meta.get('custom_data') or None,
                       ros_distro=str(meta.get('ros_distro') or ROS_DISTRO), fsync=False)
    with _closed_on_error(writer):
        for name, t in info.topics.items():
            try:
                qos = qos_profiles_yaml(parse_qos_profiles(t.offered_qos_profiles))
            except QosError:
                qos = ''
            writer.add_topic(name, t.type_name, qos, t.type_hash or '', *_definition(t))
            recovery.counts[name] = 0
        for m in read(source.path, decode=False):
            writer.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
            recovery.counts[m.topic] += 1
        writer.add_metadata(RECOVER_METADATA, {
            'source': str(source.path), 'complete': 'true', 'damage': '',
            'messages': str(recovery.message_count)})
        writer.close()
    recovery.converted_from = f'{source.storage_identifier}' + (
        f' ({source.compression_mode}-compressed)' if source.compression_mode else '')
    return recovery
