"""MCAP records read by hand: opcodes, record bodies and chunks, each field checked (CRC, sizes,
compression) before it is trusted. The building blocks of :func:`.scan.scan_mcap`."""

import struct
import zlib
from typing import NamedTuple, Optional

from .errors import CorruptBagError, one_line

CHUNK = 0x06
FOOTER = 0x02
FOOTER_BODY = 20
#: The opcodes the MCAP specification defines (0x01-0x0F); 0x80-0xFF are user records (skipped).
KNOWN_OPCODES = frozenset(range(0x01, 0x10))
_COMPRESSIONS = ('', 'zstd', 'lz4')


def record_name(opcode: int) -> str:
    from mcap.opcode import Opcode
    try:
        return Opcode(opcode).name.lower()
    except ValueError:
        return f'opcode 0x{opcode:02x}'


def parse_record(opcode: int, body: bytes):
    """One MCAP record from its body bytes (None: a record we do not need)."""
    from io import BytesIO

    from mcap.data_stream import ReadDataStream
    from mcap.opcode import Opcode
    from mcap import records as r
    stream = ReadDataStream(BytesIO(body))
    if opcode == Opcode.MESSAGE:
        record = r.Message.read(stream, len(body))
    else:
        kinds = {Opcode.HEADER: r.Header, Opcode.FOOTER: r.Footer, Opcode.SCHEMA: r.Schema,
                 Opcode.CHANNEL: r.Channel, Opcode.METADATA: r.Metadata,
                 Opcode.ATTACHMENT: r.Attachment, Opcode.DATA_END: r.DataEnd,
                 Opcode.MESSAGE_INDEX: r.MessageIndex, Opcode.CHUNK_INDEX: r.ChunkIndex}
        kind = kinds.get(opcode)
        if kind is None:
            return None
        record = kind.read(stream)
    if stream.count > len(body):
        raise CorruptBagError('record longer than its length field')
    return record


class Chunk(NamedTuple):
    """A chunk record as laid out in the file (the fields the summary's chunk index repeats)."""
    offset: int
    end: int                    #: offset after the record, from its fields (not its length field)
    length_field: int
    message_start_time: int
    message_end_time: int
    uncompressed_size: int
    uncompressed_crc: int
    compression: str
    records_length: int
    data_offset: int


def chunk_fields(mm, offset: int, size: int) -> Optional[Chunk]:
    """The chunk fields at ``offset`` (its opcode byte) if they fit in the file, else None.

    The end comes from the fields themselves, so a damaged opcode or length field leaves it right.
    """
    body = offset + 9
    if body + 40 > size:
        return None
    start, end, uncompressed, crc, name_length = struct.unpack_from('<QQQII', mm, body)
    if name_length > 8 or body + 40 + name_length > size:
        return None
    try:
        compression = bytes(mm[body + 32:body + 32 + name_length]).decode('ascii')
    except UnicodeDecodeError:
        return None
    records_length, = struct.unpack_from('<Q', mm, body + 32 + name_length)
    data = body + 40 + name_length
    if records_length > size - data:
        return None
    length_field, = struct.unpack_from('<Q', mm, offset + 1)
    return Chunk(offset, data + records_length, length_field, start, end, uncompressed, crc,
                  compression, records_length, data)


def chunk_content(mm, chunk: Chunk) -> bytes:
    """The chunk's records, decompressed and checked; raises CorruptBagError on any mismatch."""
    if chunk.compression not in _COMPRESSIONS:
        raise CorruptBagError(f'unknown compression {chunk.compression!r}')
    raw = bytes(mm[chunk.data_offset:chunk.end])
    if chunk.compression:
        from mcap.records import Chunk
        from mcap.stream_reader import get_chunk_data_stream
        # The size field only bounds zstd's output (0: the frame's own content size).
        bound = chunk.uncompressed_size if chunk.uncompressed_size <= 1 << 32 else 0
        record = Chunk(compression=chunk.compression, data=raw, message_start_time=0,
                       message_end_time=0, uncompressed_crc=0, uncompressed_size=bound)
        try:
            stream, length = get_chunk_data_stream(record)
            data = stream.read(length)
        except Exception as exc:    # the decompressors raise their own types
            raise CorruptBagError(f'cannot decompress ({chunk.compression}): {one_line(exc)}') from None
    else:
        data = raw
    if chunk.uncompressed_crc:
        crc = zlib.crc32(data)
        if crc != chunk.uncompressed_crc:
            raise CorruptBagError(f'CRC mismatch (stored 0x{chunk.uncompressed_crc:08x}, '
                                  f'computed 0x{crc:08x})')
    if len(data) != chunk.uncompressed_size:
        mismatch = SizeMismatch(f'holds {len(data)} bytes, its uncompressed_size field says '
                                 f'{chunk.uncompressed_size}')
        mismatch.size = len(data)
        raise mismatch
    return data


class SizeMismatch(CorruptBagError):
    """A chunk's content checks out (CRC) but its uncompressed_size field does not."""


def intact_chunk(mm, offset: int, size: int) -> Optional[Chunk]:
    """The chunk at ``offset`` if its fields fit and its content matches a stored CRC, else None."""
    chunk = chunk_fields(mm, offset, size)
    if chunk is None or not chunk.uncompressed_crc:
        return None
    try:
        chunk_content(mm, chunk)
    except SizeMismatch:
        return chunk
    except CorruptBagError:
        return None
    return chunk


def indexed_chunk(mm, index, size: int) -> Optional[Chunk]:
    """The chunk a summary's chunk index describes, laid out by the index's fields (a chunk whose
    own compression or size fields are damaged), if its content matches its stored CRC."""
    offset = index.chunk_start_offset
    name = index.compression.encode('ascii', errors='replace')
    data = offset + 9 + 40 + len(name)
    if offset + 9 + 40 > size or data + index.compressed_size > size:
        return None
    crc, = struct.unpack_from('<I', mm, offset + 9 + 24)
    chunk = Chunk(offset, data + index.compressed_size, index.chunk_length - 9,
                   index.message_start_time, index.message_end_time, index.uncompressed_size,
                   crc, index.compression, index.compressed_size, data)
    if not crc:
        return None
    try:
        chunk_content(mm, chunk)
    except CorruptBagError:
        return None
    return chunk


def inner_records(data: bytes, strict: bool = True, kinds=None) -> list:
    """The schemas, channels and messages in a chunk's content; raises on a damaged record
    unless ``strict`` is False (then it returns what it read up to the damage).
    ``kinds``: only records of these opcodes (None: schemas, channels, messages)."""
    from mcap.opcode import Opcode
    if kinds is None:
        kinds = (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE)
    elif not kinds:
        return []
    out, pos, length = [], 0, len(data)
    try:
        while pos < length:
            if pos + 9 > length:
                raise CorruptBagError('chunk ends inside a record header')
            opcode, size = struct.unpack_from('<BQ', data, pos)
            if pos + 9 + size > length:
                raise CorruptBagError(f'{record_name(opcode)} record runs past the end of its chunk')
            if opcode in kinds:
                out.append(parse_record(opcode, data[pos + 9:pos + 9 + size]))
            pos += 9 + size
    except Exception as exc:
        if strict:
            raise CorruptBagError(one_line(exc)) from None
    return out


def channels_in(data: bytes) -> set:
    """Channel ids of the messages in damaged chunk content, as far as it reads."""
    from mcap import records as r
    return {m.channel_id for m in inner_records(data, strict=False) if isinstance(m, r.Message)}


def next_chunk(mm, start: int, limit: int) -> Optional[Chunk]:
    """The first intact chunk (opcode 0x06, content matching its CRC) at or after ``start``."""
    pos = start
    while True:
        pos = mm.find(b'\x06', pos, limit)
        if pos < 0:
            return None
        chunk = intact_chunk(mm, pos, limit)
        if chunk is not None:
            return chunk
        pos += 1
