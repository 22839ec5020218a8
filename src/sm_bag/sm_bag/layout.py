"""The on-disk layout of a rosbag2 bag: constants, the files of a bag and its storage, file checks,
and YAML written the way rosbag2's yaml-cpp writes it."""

import os
from pathlib import Path
from typing import List, NamedTuple, Optional

import yaml

from .errors import (BagNotFoundError, CorruptBagError, NotMcapError, NotRos2BagError,
                     TruncatedBagError, one_line, os_error)

#: Version of the metadata format written (rosbag2 Jazzy's ``BagMetadata::version``).
METADATA_VERSION = 9
METADATA_FILENAME = 'metadata.yaml'
STORAGE_IDENTIFIER = 'mcap'
SERIALIZATION_FORMAT = 'cdr'
SCHEMA_ENCODING = 'ros2msg'
#: MCAP schema encodings of ROS 2 bags: rosbag2 writes 'ros2idl' for types defined in .idl and
#: 'unknown' (empty schema) when it found no definition; '' is an MCAP channel without schema.
SCHEMA_ENCODINGS = ('ros2msg', 'ros2idl', 'unknown', '')
PROFILE = 'ros2'
LIBRARY = 'sm_bag (sm-speed-supervisor)'
#: Name of the metadata records that announce each channel (id, topic, type, hash, QoS) outside the chunks.
CHANNEL_METADATA = 'sm_record.channel'
ROS_DISTRO = 'jazzy'
MCAP_MAGIC = b'\x89MCAP0\r\n'
SQLITE_MAGIC = b'SQLite format 3\x00'
ZSTD_MAGIC = b'\x28\xb5\x2f\xfd'
#: Storage of a bag read by mcap (:mod:`.reader`) or by rosbags (:mod:`.rosbags_io`).
MCAP_STORAGE, ROSBAGS_STORAGE = 'mcap', 'rosbags'


class BagSource(NamedTuple):
    """Where a bag's messages are and how they are stored (from metadata.yaml, else the files)."""
    path: Path
    files: List[Path]
    storage_identifier: str         #: 'mcap' or 'sqlite3'
    compression_mode: str           #: '', 'file' or 'message'
    compression_format: str         #: '' or 'zstd'
    version: Optional[int]          #: metadata version; None without metadata.yaml
    metadata: Optional[dict]        #: rosbag2_bagfile_information; None without metadata.yaml

    @property
    def reader(self) -> str:
        """Which reader: MCAP_STORAGE (mcap, also for truncated files) or ROSBAGS_STORAGE."""
        if self.storage_identifier == 'mcap' and not self.compression_mode:
            return MCAP_STORAGE
        return ROSBAGS_STORAGE


#: Largest YAML text the bag library parses (metadata.yaml, QoS profiles), bytes: rosbag2's are a few kB.
MAX_YAML_BYTES = 1 << 20


class _NoAliasLoader(yaml.SafeLoader):
    """SafeLoader without aliases: rosbag2 never writes them, and a few nested ones make a 1 kB file
    expand to gigabytes (a "billion laughs")."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.composer.ComposerError(None, None, 'YAML aliases are not accepted in bag metadata',
                                              event.start_mark)
        return super().compose_node(parent, index)


def load_yaml(text: str):
    """``yaml.safe_load`` for bag metadata, bounded: at most :data:`MAX_YAML_BYTES`, no aliases; raises yaml.YAMLError."""
    if len(text) > MAX_YAML_BYTES:
        raise yaml.YAMLError(f'{len(text)} characters, more than the {MAX_YAML_BYTES} a bag\'s metadata may have')
    return yaml.load(text, Loader=_NoAliasLoader)


def _load_metadata(meta_path: Path) -> dict:
    try:
        info = load_yaml(meta_path.read_text(encoding='utf-8'))['rosbag2_bagfile_information']
        if not isinstance(info, dict):
            raise TypeError('rosbag2_bagfile_information is not a mapping')
        return info
    except (yaml.YAMLError, UnicodeDecodeError, KeyError, TypeError) as exc:
        raise CorruptBagError(f'{meta_path} is not rosbag2 metadata: '
                              f'{type(exc).__name__}: {one_line(exc)}') from None


def _compression(info: dict) -> tuple:
    mode = str(info.get('compression_mode') or '').strip().lower()
    return ('' if mode == 'none' else mode), str(info.get('compression_format') or '').strip()


def bag_source(path) -> BagSource:
    """The files and storage of a bag directory (metadata.yaml, else ``*.mcap``) or a single file.

    :raises BagError: missing path, bad metadata.yaml, missing files, a storage or compression
        the tools cannot read (one line naming it and what to do)
    """
    path = Path(path)
    try:
        if not path.exists():
            raise BagNotFoundError(f'bag {path} does not exist')
        if path.is_file():
            storage = _file_storage(path)
            return BagSource(path, [path], storage, '', '', None, None)
        if not path.is_dir():
            raise BagNotFoundError(f'bag {path} is neither a file nor a directory')
        meta_path = path / METADATA_FILENAME
        if not meta_path.is_file():
            return BagSource(path, _glob_mcap(path), 'mcap', '', '', None, None)
        info = _load_metadata(meta_path)
        try:
            files = [path / Path(str(p)).name for p in info['relative_file_paths']]
        except (KeyError, TypeError) as exc:
            raise CorruptBagError(f'{meta_path} is not rosbag2 metadata: no relative_file_paths '
                                  f'({type(exc).__name__}: {one_line(exc)})') from None
        if not files:
            raise CorruptBagError(f'{meta_path} lists no bag file')
        missing = [f for f in files if not f.is_file()]
        if missing:
            raise BagNotFoundError(f'bag {path}: files listed in metadata.yaml are missing: '
                                   + ', '.join(_missing_text(f, info) for f in missing))
        storage = str(info.get('storage_identifier') or 'sqlite3').strip()
        mode, fmt = _compression(info)
        if storage not in ('mcap', 'sqlite3'):
            raise NotRos2BagError(f'bag {path}: storage {storage!r} (metadata.yaml '
                                  'storage_identifier) cannot be read; the tools read mcap and '
                                  'sqlite3 bags: convert it with ros2 bag convert')
        if mode not in ('', 'file', 'message'):
            raise NotRos2BagError(f'bag {path}: compression mode {mode!r} is not rosbag2\'s '
                                  '(file or message)')
        if mode and fmt != 'zstd':
            raise NotRos2BagError(f'bag {path}: compression format {fmt!r} cannot be read (only '
                                  'zstd): decompress it with ros2 bag convert')
        version = info.get('version')
        return BagSource(path, files, storage, mode, fmt,
                         int(version) if isinstance(version, int) else None, info)
    except OSError as exc:
        raise os_error(path, exc) from None


def _missing_text(file: Path, info: dict) -> str:
    """'x_1.mcap (5 messages, says metadata.yaml)': the file's count where metadata.yaml (version 5+) has one."""
    for entry in info.get('files') or []:
        try:
            if Path(str(entry['path'])).name == file.name:
                count = int(entry['message_count'])
                return f'{file.name} ({count} message{"" if count == 1 else "s"}, says metadata.yaml)'
        except (KeyError, TypeError, ValueError):
            continue
    return file.name


def _file_storage(path: Path) -> str:
    """The storage of a single bag file: 'mcap', or 'sqlite3' for a .db3 file."""
    with open(path, 'rb') as f:
        head = f.read(len(SQLITE_MAGIC))
    if head == SQLITE_MAGIC:
        return 'sqlite3'
    if head.startswith(ZSTD_MAGIC):
        raise NotRos2BagError(f'{path} is zstd-compressed (a file-compressed bag): open its bag '
                              'directory (with metadata.yaml), or decompress it with zstd -d')
    return 'mcap'


def mcap_files(path) -> List[Path]:
    """The .mcap file(s) of a bag directory (from metadata.yaml, else *.mcap) or a .mcap file.

    :raises BagError: missing path, not a file or directory, bad metadata.yaml, no .mcap file,
        a bag mcap cannot read (sqlite3 storage, compression: :func:`bag_source` tells)
    """
    source = bag_source(path)
    if source.reader != MCAP_STORAGE:
        how = f'{source.compression_mode}-compressed ' if source.compression_mode else ''
        raise NotMcapError(f'bag {source.path} is a {how}{source.storage_identifier} bag, not '
                           'plain MCAP files: read it with bag.read')
    return source.files


def _glob_mcap(path: Path) -> List[Path]:
    files = sorted(f for f in path.glob('*.mcap') if f.is_file())
    if not files:
        raise BagNotFoundError(f'bag directory {path} has no metadata.yaml and no .mcap file'
                               + (' (it is empty)' if not any(path.iterdir()) else ''))
    return files


def check_mcap_file(path) -> bool:
    """Raise BagError unless ``path`` is an MCAP file; True if it is complete (closing magic).

    :raises BagError: empty, not MCAP (opening magic), unreadable
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        if size == 0:
            raise NotMcapError(f'{path} is empty (0 bytes)')
        with open(path, 'rb') as f:
            head = f.read(len(MCAP_MAGIC))
            if head != MCAP_MAGIC:
                if head.startswith(ZSTD_MAGIC):
                    raise NotMcapError(f'{path} is zstd-compressed, not an MCAP file: open its '
                                       'bag directory (metadata.yaml says compression_mode '
                                       'file), or decompress it with zstd -d')
                if SQLITE_MAGIC.startswith(head):
                    raise NotMcapError(f'{path} is a sqlite3 (.db3) file, not an MCAP file: '
                                       'open its bag directory (metadata.yaml) or the .db3 file')
                raise NotMcapError(f'{path} is not an MCAP file (starts with {head[:8]!r})')
            tail = b''
            if size >= 2 * len(MCAP_MAGIC):
                f.seek(-len(MCAP_MAGIC), os.SEEK_END)
                tail = f.read(len(MCAP_MAGIC))
    except OSError as exc:
        raise os_error(path, exc) from None
    return tail == MCAP_MAGIC


def check_complete(path) -> None:
    """Raise :class:`TruncatedBagError` if the MCAP file ``path`` was not closed."""
    if not check_mcap_file(path):
        raise TruncatedBagError(
            f'{path} is truncated (no closing MCAP magic: the recorder was killed or crashed '
            'before closing it); sm_bag_recover rewrites what survived into a complete bag')


def check_ros2_channel(file, schema, channel) -> None:
    """Raise :class:`NotRos2BagError` unless the MCAP channel is CDR with a ROS 2 schema
    (:data:`SCHEMA_ENCODINGS`; a channel without schema must say its type elsewhere)."""
    if channel.message_encoding != SERIALIZATION_FORMAT:
        raise NotRos2BagError(f'{file}: topic {channel.topic} has message encoding '
                              f'{channel.message_encoding!r}, not {SERIALIZATION_FORMAT!r}: '
                              'not a ROS 2 bag')
    if schema is None:
        raise NotRos2BagError(f'{file}: topic {channel.topic} has no schema, so no type name: '
                              'not a ROS 2 bag')
    if schema.encoding not in SCHEMA_ENCODINGS:
        raise NotRos2BagError(f'{file}: topic {channel.topic} has schema encoding '
                              f'{schema.encoding!r}, not one of ROS 2\'s '
                              f'({", ".join(e for e in SCHEMA_ENCODINGS if e)}): not a ROS 2 bag')


def alternate_topic_name(name: str) -> str:
    """The other spelling of a topic name: '/a' <-> 'a' (rosbag2 and rosbags keep both)."""
    return name[1:] if name.startswith('/') else '/' + name


def resolve_topic(name: str, available) -> Optional[str]:
    """The bag's spelling of topic ``name`` (exact, else with/without the leading '/'), or None."""
    if name in available:
        return name
    other = alternate_topic_name(name)
    return other if other in available else None


# YAML close to yaml-cpp's output (what rosbag2 writes): block style, key order kept, sequences
# indented inside mappings, "" for empty strings, ~ for null, no trailing newline.
class _Dumper(yaml.SafeDumper):
    def increase_indent(self, flow=False, indentless=False):
        return super().increase_indent(flow, False)


def _represent_str(dumper, value):
    style = None if value else '"'
    return dumper.represent_scalar('tag:yaml.org,2002:str', value, style=style)


def _represent_none(dumper, _value):
    return dumper.represent_scalar('tag:yaml.org,2002:null', '~')


_Dumper.add_representer(str, _represent_str)
_Dumper.add_representer(type(None), _represent_none)


def dump_yaml(data) -> str:
    """``data`` as YAML the way rosbag2 (yaml-cpp) writes it, without a trailing newline."""
    return yaml.dump(data, Dumper=_Dumper, sort_keys=False, default_flow_style=False,
                     allow_unicode=True, width=1 << 16).rstrip('\n')
