"""Writing bags as Jazzy's rosbag2 (``rosbag2_storage_mcap``) writes them.

Layout written by :class:`BagWriter` (rosbag2 Jazzy, metadata version 9)::

    bag_dir/
        metadata.yaml          rosbag2_bagfile_information (written on close)
        <bag_dir name>_0.mcap  profile 'ros2'; schemas 'ros2msg'; channels 'cdr' with
                               metadata offered_qos_profiles and topic_type_hash;
                               a 'rosbag2' metadata record with key 'serialized_metadata'
        <bag_dir name>_1.mcap  the next file after a split (``max_bag_size``, :meth:`split`),
        ...                    every schema and channel registered again, as rosbag2 does

Every channel is also announced in a metadata record of its own, ``sm_record.channel`` (channel id,
topic, type, type hash, offered QoS), written outside the chunks when the channel is registered: a
file that lost the chunk holding a channel record (its only copy, with no summary after a crash)
still names the channel's messages (:func:`.recovery.recover`). ``announce_channels=False`` writes
without them, as other writers do.

Crash safety: messages go into small uncompressed chunks; :meth:`BagWriter.flush` (the recorder
calls it every ``FLUSH_PERIOD``) ends the chunk in progress, hands it to the OS and asks a
background thread to fdatasync it, so a SIGKILL loses only what arrived since the last flush and a
power loss at most that plus one fdatasync.
"""

import os
import threading
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from .errors import BagWriteError
from .layout import (CHANNEL_METADATA, LIBRARY, METADATA_FILENAME, METADATA_VERSION, PROFILE, ROS_DISTRO,
                     SCHEMA_ENCODING, SERIALIZATION_FORMAT, STORAGE_IDENTIFIER, dump_yaml)
from .qos import DURATION_INFINITE_NS, parse_qos_profiles
from .schema import message_definition, type_description_hash

#: Bytes of uncompressed messages per chunk. A chunk also ends at every flush(), so a crash loses
#: at most the messages since the last flush (bench/bench_recorder.py: size hardly matters for CPU).
DEFAULT_CHUNK_SIZE = 64 * 1024


class _Topic:
    __slots__ = ('name', 'type_name', 'qos_yaml', 'type_hash', 'channel_id', 'count',
                 'schema_encoding', 'definition')

    def __init__(self, name, type_name, qos_yaml, type_hash, schema_encoding, definition):
        self.name = name
        self.type_name = type_name
        self.qos_yaml = qos_yaml
        self.type_hash = type_hash
        self.schema_encoding = schema_encoding
        self.definition = definition
        self.channel_id = None
        self.count = 0


class _File:
    """One .mcap file of the bag: its name and what was written to it."""
    __slots__ = ('relative_path', 'start_ns', 'end_ns', 'count')

    def __init__(self, relative_path):
        self.relative_path = relative_path
        self.start_ns = self.end_ns = None
        self.count = 0

    def entry(self) -> dict:
        start = self.start_ns if self.start_ns is not None else DURATION_INFINITE_NS
        duration = (self.end_ns - self.start_ns) if self.start_ns is not None else 0
        return {'path': self.relative_path,
                'starting_time': {'nanoseconds_since_epoch': start},
                'duration': {'nanoseconds': duration},
                'message_count': self.count}


class _Syncer(threading.Thread):
    """fdatasync()s a file descriptor on request, off the recording thread (a slow disk's sync
    must not stall the executor). Requests coalesce: one sync covers everything written before it
    started."""

    def __init__(self, fd: int):
        super().__init__(name='bag-fdatasync', daemon=True)
        self._fd = fd
        self._wake = threading.Event()
        self._quit = False
        self.syncs = 0
        self.sync_seconds = 0.0
        self.error: Optional[OSError] = None

    def request(self) -> None:
        self._wake.set()

    def run(self) -> None:
        import time
        while True:
            self._wake.wait()
            self._wake.clear()
            if self._quit:
                return
            start = time.perf_counter()
            try:
                os.fdatasync(self._fd)
            except OSError as exc:      # reported by close(); recording goes on
                self.error = exc
            self.sync_seconds += time.perf_counter() - start
            self.syncs += 1

    def stop(self) -> None:
        self._quit = True
        self._wake.set()
        self.join()


class BagWriter:
    """Write a rosbag2-compatible bag: ``bag_dir/<name>_0.mcap`` and ``bag_dir/metadata.yaml``.

    Messages are CDR bytes written as received. Chunks are small and uncompressed; :meth:`flush`
    ends the chunk in progress, so a crash loses at most what arrived since the last flush (and a
    partial chunk of ``chunk_size`` bytes at most). Use :meth:`close` (or ``with``) to write the
    summary, the ``rosbag2`` metadata record and metadata.yaml.

    :param bag_dir: directory to create (an existing one must be empty)
    :param name: base name of the .mcap file (default: the directory's name)
    :param chunk_size: bytes of messages per MCAP chunk
    :param custom_data: str -> str stored as the bag's custom_data
    :param fsync: after each :meth:`flush`, fdatasync the file in a background thread (survives a
        power loss, not only a crash of the process)
    :param max_bag_size: start the next file ``<name>_<n+1>.mcap`` once a file has grown to
        this many bytes (rosbag2's ``--max-bag-size``); 0: no limit
    :param max_bag_duration_ns: the same once a file's messages span this much log time
        (rosbag2's ``--max-bag-duration``); 0: no limit
    :param announce_channels: write each channel's ``sm_record.channel`` metadata record (see the
        module doc); False writes only what rosbag2 writes
    """

    def __init__(self, bag_dir, *, name: Optional[str] = None,
                 chunk_size: int = DEFAULT_CHUNK_SIZE, custom_data: Optional[dict] = None,
                 ros_distro: str = ROS_DISTRO, library: str = LIBRARY, fsync: bool = True,
                 max_bag_size: int = 0, max_bag_duration_ns: int = 0, announce_channels: bool = True):
        if max_bag_size < 0 or max_bag_duration_ns < 0:
            raise BagWriteError(f'max bag size and duration must not be negative, got '
                                f'{max_bag_size} B and {max_bag_duration_ns} ns')
        if chunk_size < 1:
            raise BagWriteError(f'chunk size must be at least 1 byte, got {chunk_size}')
        self.bag_dir = Path(bag_dir)
        if self.bag_dir.exists() and (not self.bag_dir.is_dir() or any(self.bag_dir.iterdir())):
            raise BagWriteError(f'output {self.bag_dir} exists and is not an empty directory')
        try:
            self.bag_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BagWriteError(f'cannot create {self.bag_dir}: {exc.strerror or exc}') from None
        self._base = name or self.bag_dir.resolve().name
        self.custom_data = dict(custom_data or {})
        self.ros_distro = ros_distro
        self.chunk_size = int(chunk_size)
        self.max_bag_size = int(max_bag_size)
        self.max_bag_duration_ns = int(max_bag_duration_ns)
        self._library = library
        self._fsync = fsync
        self._announce = announce_channels
        self._topics: Dict[str, _Topic] = {}
        self._start_ns: Optional[int] = None
        self._end_ns: Optional[int] = None
        self._closed = False
        self.flushes = 0
        self._files: List[_File] = []
        self._open_file()

    def _open_file(self) -> None:
        """Start file ``<name>_<n>.mcap``: header, then every known schema and channel."""
        from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

        entry = _File(f'{self._base}_{len(self._files)}.{STORAGE_IDENTIFIER}')
        self.relative_path = entry.relative_path
        self.path = self.bag_dir / entry.relative_path
        self._stream = open(self.path, 'wb')
        self._files.append(entry)
        self._schemas: Dict[str, tuple] = {}   # type name -> (schema id, chunked bytes when written)
        self._unchunked = 0                     # bytes of the records written outside chunks (metadata)
        self._synced_size = 0
        self._syncer = _Syncer(self._stream.fileno()) if self._fsync else None
        if self._syncer is not None:
            self._syncer.start()
        # The data section CRC also covers the records outside chunks (the run's metadata).
        self._writer = Writer(self._stream, chunk_size=self.chunk_size,
                              compression=CompressionType.NONE, enable_data_crcs=True)
        self._writer.start(profile=PROFILE, library=f'{self._library}; {LIBRARY_IDENTIFIER}')
        for topic in self._topics.values():
            self._register(topic)
        self._stream.flush()

    def _close_file(self, meta: dict) -> None:
        """Finish the current file (rosbag2 metadata record, summary, footer) and sync it."""
        try:
            self._writer.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(meta)})
            self._writer.finish()
            self._stream.flush()
        finally:
            if self._syncer is not None:
                self._syncer.stop()         # before the descriptor goes away
            try:
                os.fsync(self._stream.fileno())
            finally:
                self._stream.close()

    def _register(self, topic: _Topic) -> None:
        # A channel's schema record goes into the same chunk as the channel record: if the chunk
        # that holds the type's schema was written out since (the file grew), the schema is written
        # again (a new id, the same text). Every chunk then describes its own channels, so a bag that
        # lost one chunk still knows the types of the channels announced in the others.
        position = self._stream.tell() - self._unchunked    # moves only when a chunk is written
        schema_id, written_at = self._schemas.get(topic.type_name, (None, None))
        if schema_id is None or written_at != position:
            schema_id = self._writer.register_schema(
                name=topic.type_name, encoding=topic.schema_encoding,
                data=topic.definition.encode('utf-8'))
            self._schemas[topic.type_name] = (schema_id, position)
        topic.channel_id = self._writer.register_channel(
            topic=topic.name, message_encoding=SERIALIZATION_FORMAT, schema_id=schema_id,
            metadata={'offered_qos_profiles': topic.qos_yaml, 'topic_type_hash': topic.type_hash})
        if self._announce:
            self._write_metadata(CHANNEL_METADATA, {
                'channel_id': str(topic.channel_id), 'topic': topic.name, 'type': topic.type_name,
                'type_hash': topic.type_hash, 'offered_qos_profiles': topic.qos_yaml})

    def _write_metadata(self, name: str, values: Dict[str, str]) -> None:
        """A metadata record, written at once outside the chunk in progress."""
        before = self._stream.tell()
        self._writer.add_metadata(name, values)
        self._unchunked += self._stream.tell() - before

    def split(self) -> None:
        """Close the current file and go on in the next one (``<name>_<n+1>.mcap``)."""
        self._check_open()
        self._close_file(self.metadata())
        self._open_file()

    @property
    def files(self) -> List[str]:
        """The bag's file names so far, relative to its directory."""
        return [f.relative_path for f in self._files]

    # -- topics and messages -----------------------------------------------------------------
    def add_metadata(self, name: str, values: Dict[str, str]) -> None:
        """An MCAP metadata record (e.g. the run's configuration), written now so a crash keeps it."""
        self._check_open()
        self._write_metadata(name, dict(values))
        self._stream.flush()
        self._request_sync()

    def has_topic(self, name: str) -> bool:
        return name in self._topics

    def add_topic(self, name: str, type_name: str, qos_yaml: str = '',
                  type_hash: Optional[str] = None, definition: Optional[str] = None,
                  schema_encoding: str = SCHEMA_ENCODING) -> int:
        """Register a topic (MCAP channel; its schema once per type). Returns the channel id.

        :param name: fully qualified topic name, e.g. '/joint_states'
        :param type_name: e.g. 'sensor_msgs/msg/JointState'
        :param qos_yaml: offered_qos_profiles, see :func:`.qos.qos_profiles_yaml`
            (raises :class:`.QosError` if it is not rosbag2's)
        :param type_hash: 'RIHS01_...'; default: :func:`type_description_hash`
        :param definition: schema text; default: :func:`message_definition`
        :param schema_encoding: of ``definition``: 'ros2msg', 'ros2idl' or 'unknown' (none)
        """
        self._check_open()
        if name in self._topics:
            raise BagWriteError(f'topic {name!r} already added')
        parse_qos_profiles(qos_yaml)    # a bad text fails here, not at close()
        if type_hash is None:
            type_hash = type_description_hash(type_name)
        if definition is None:
            definition, schema_encoding = message_definition(type_name), SCHEMA_ENCODING
        known = next((t for t in self._topics.values() if t.type_name == type_name), None)
        if known is not None:   # one schema per type and file
            definition, schema_encoding = known.definition, known.schema_encoding
        topic = _Topic(name, type_name, qos_yaml, type_hash, schema_encoding, definition)
        self._register(topic)
        self._topics[name] = topic
        return topic.channel_id

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """Append one message (CDR bytes) of an added topic."""
        self._check_open()
        info = self._topics.get(topic)
        if info is None:
            raise BagWriteError(f'topic {topic!r} was not added')
        log_time_ns = int(log_time_ns)
        self._writer.add_message(channel_id=info.channel_id, log_time=log_time_ns,
                                 data=bytes(data), publish_time=int(publish_time_ns))
        info.count += 1
        if self._start_ns is None:
            self._start_ns = self._end_ns = log_time_ns
        else:
            self._start_ns = min(self._start_ns, log_time_ns)
            self._end_ns = max(self._end_ns, log_time_ns)
        file = self._files[-1]
        file.count += 1
        if file.start_ns is None:
            file.start_ns = file.end_ns = log_time_ns
        else:
            file.start_ns = min(file.start_ns, log_time_ns)
            file.end_ns = max(file.end_ns, log_time_ns)
        if (self.max_bag_size and self._stream.tell() >= self.max_bag_size) or \
                (self.max_bag_duration_ns and file.end_ns - file.start_ns >= self.max_bag_duration_ns):
            self.split()

    def flush(self) -> None:
        """End the chunk in progress, push everything to the OS, and (``fsync``) have it synced.

        Cheap when nothing was written since the last call.
        """
        if self._closed:
            return
        self._writer.flush()
        self.flushes += 1
        self._request_sync()

    def _request_sync(self) -> None:
        if self._syncer is not None:
            size = self._stream.tell()
            if size != self._synced_size:
                self._synced_size = size
                self._syncer.request()

    @property
    def sync_stats(self) -> Tuple[int, float]:
        """(fdatasync calls so far, seconds they took in total); (0, 0.0) without ``fsync``."""
        if self._syncer is None:
            return 0, 0.0
        return self._syncer.syncs, self._syncer.sync_seconds

    # -- summary -------------------------------------------------------------------------------
    @property
    def message_counts(self) -> Dict[str, int]:
        """topic -> messages written so far."""
        return {name: t.count for name, t in self._topics.items()}

    def metadata(self) -> dict:
        """The bag's metadata (BagMetadata, version 9) as a dict, without the root key."""
        count = sum(t.count for t in self._topics.values())
        start = self._start_ns if self._start_ns is not None else DURATION_INFINITE_NS
        duration = (self._end_ns - self._start_ns) if self._start_ns is not None else 0
        topics = [
            {'topic_metadata': {
                'name': t.name,
                'type': t.type_name,
                'serialization_format': SERIALIZATION_FORMAT,
                'offered_qos_profiles': parse_qos_profiles(t.qos_yaml),
                'type_description_hash': t.type_hash,
            }, 'message_count': t.count}
            for t in self._topics.values()
        ]
        return {
            'version': METADATA_VERSION,
            'storage_identifier': STORAGE_IDENTIFIER,
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': topics,
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [f.relative_path for f in self._files],
            'files': [f.entry() for f in self._files],
            'custom_data': dict(self.custom_data) or None,
            'ros_distro': self.ros_distro,
        }

    def close(self) -> dict:
        """Finish the MCAP (rosbag2 metadata record, summary, footer) and write metadata.yaml.

        Idempotent. Returns the metadata dict.
        """
        if self._closed:
            return self.metadata()
        meta = self.metadata()
        self._closed = True
        self._close_file(meta)
        tmp = self.bag_dir / (METADATA_FILENAME + '.tmp')
        with open(tmp, 'w', encoding='utf-8') as f:
            f.write(dump_yaml({'rosbag2_bagfile_information': meta}) + '\n')
            f.flush()
            os.fsync(f.fileno())
        tmp.replace(self.bag_dir / METADATA_FILENAME)
        return meta

    @property
    def closed(self) -> bool:
        return self._closed

    def _check_open(self):
        if self._closed:
            raise BagWriteError(f'bag {self.bag_dir} is closed')

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

