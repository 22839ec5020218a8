"""Reading an MCAP file record by record, checking every byte it can (a crash, a power loss, a bad disk).

mcap's ``make_reader`` needs the summary at the end of the file and trusts every field it reads; a
file the writer never closed has no summary. :func:`scan_mcap` reads from the start instead:

- every chunk's CRC, sizes and compression are checked; a bad chunk whose framing is intact is
  skipped and the scan goes on;
- a chunk whose opcode or record length is damaged but whose content checks out (its CRC) is read
  as the chunk it is;
- a record that cannot be read (damaged framing) is stepped over to the next intact chunk;
- in a closed file, every chunk is compared with the summary's chunk index (offsets, lengths,
  times, sizes; a chunk the walk missed is read at its indexed offset), and the summary CRC and
  the data section CRC (when the writer stored them) are checked.

A :class:`ScanReport` lists every :class:`ScanProblem` and where the first damage is.
:func:`.integrity.check_integrity` is the check the tools run before they read a bag.
"""

import mmap
import os
import struct
import zlib
from pathlib import Path
from typing import Dict, FrozenSet, Iterator, List, NamedTuple, Optional

from .errors import CorruptBagError, one_line, os_error
from .layout import MCAP_MAGIC, check_mcap_file
from .mcap_records import (CHUNK, FOOTER, FOOTER_BODY, KNOWN_OPCODES, Chunk, SizeMismatch, channels_in,
                           chunk_content, chunk_fields, indexed_chunk, inner_records, intact_chunk, next_chunk,
                           parse_record, record_name)

class ScanProblem(NamedTuple):
    """One thing in a file that is not as its writer wrote it."""
    offset: int                 #: byte offset of the record (for a chunk: its opcode byte)
    what: str                   #: one line, e.g. 'chunk at byte 812: CRC mismatch (...)'
    channel_ids: FrozenSet[int]  #: channels with messages in it, as far as the file tells
    lost: bool                  #: its messages are not read (False: damage outside the content)
    crash: bool = False         #: the file's tail, as a crash or a power loss leaves it
    messages: Optional[int] = None  #: messages in it, from the message indexes (None: unknown)
    unverified: int = 0         #: messages read from it although its CRC fails (``salvage``)


class ScanReport:
    """What :func:`scan_mcap` found besides the records: is the file complete, what is damaged.

    ``damage_offset`` is the byte offset of the first damage (None: none); ``problems`` lists every
    damaged record, also those the scan read around (a damaged opcode) or stepped over.
    """

    def __init__(self, path):
        self.path = Path(path)
        self.size = 0
        self.complete = False        # footer and closing magic read
        self.damage_offset: Optional[int] = None
        self.damage = ''
        self.bad_chunks = 0          # chunks whose content could not be used
        self.chunks = 0
        self.end_offset = 0          # end of the last good record before the first damage
        self.problems: List[ScanProblem] = []
        self.topics: Dict[int, str] = {}    # channel id -> topic, of every channel record read

    def damaged(self, offset: int, what: str) -> None:
        if self.damage_offset is None:
            self.damage_offset, self.damage = offset, what

    def problem(self, offset: int, what: str, channel_ids=(), lost=True, crash=False) -> None:
        self.damaged(offset, what)
        self.problems.append(ScanProblem(offset, what, frozenset(channel_ids), lost, crash))

    @property
    def corrupt(self) -> List[ScanProblem]:
        """The problems a crash does not explain (a flipped bit, a bad disk)."""
        return [p for p in self.problems if not p.crash]

    def topics_of(self, problem: ScanProblem) -> List[str]:
        return sorted({self.topics.get(c, f'channel {c}') for c in problem.channel_ids})

    def describe(self, problem: ScanProblem) -> str:
        """``file: what; topics in it: /a, /b; N messages in it`` on one line."""
        topics = self.topics_of(problem)
        where = f'; topics in it: {", ".join(topics)}' if topics else ''
        where += f'; {problem.messages} messages in it' if problem.messages is not None else ''
        return f'{self.path}: {problem.what}{where}'


def scan_mcap(path, report: Optional[ScanReport] = None, records: bool = True,
              salvage: bool = False) -> Iterator[object]:
    """Yield the records of an MCAP file in file order, reading around any damage.

    Yields mcap ``Header``, ``Schema``, ``Channel``, ``Message``, ``Metadata`` and ``Attachment``
    records (a chunk's content in place of the chunk; schemas and channels again from the
    summary, if any: dedupe by id; a chunk the walk missed but the summary indexes comes last).
    Unlike mcap's readers it never raises on damage: ``report`` lists what it found.

    :param records: False: check only (chunks are CRC-checked, not broken into records; nothing
        but the problems is reported)
    :param salvage: also yield the messages of a chunk that fails its CRC, as far as its records'
        framing is intact (their bytes may be wrong: the problem counts them as ``unverified``)
    :raises BagError: missing, empty, unreadable or not MCAP (opening magic)
    """
    path = Path(path)
    report = ScanReport(path) if report is None else report
    check_mcap_file(path)
    try:
        f = open(path, 'rb')
    except OSError as exc:
        raise os_error(path, exc) from None
    with f:
        size = report.size = os.fstat(f.fileno()).st_size
        with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            yield from _walk(mm, size, report, records, salvage)


def _salvaged(mm, chunk: Chunk) -> list:
    """The messages of a chunk whose CRC fails, up to the first record whose framing breaks."""
    from mcap import records as r
    try:
        data = chunk_content(mm, chunk._replace(uncompressed_crc=0))
    except SizeMismatch as exc:
        data = chunk_content(mm, chunk._replace(uncompressed_crc=0, uncompressed_size=exc.size))
    except CorruptBagError:
        return []
    return [m for m in inner_records(data, strict=False) if isinstance(m, r.Message)]


def _walk(mm, size: int, report: ScanReport, records: bool, salvage: bool = False):
    from mcap import records as r

    report.end_offset = len(MCAP_MAGIC)
    seen: Dict[int, Chunk] = {}        # offset -> chunk whose content was read (or skipped)
    index_channels: Dict[int, set] = {}  # chunk offset -> channels of the message indexes after it
    index_counts: Dict[int, int] = {}   # chunk offset -> messages its message indexes list
    chunk_indexes: list = []
    state = {'last_chunk': None, 'data_end': None, 'good_end': len(MCAP_MAGIC)}

    # A closed file: the footer is at a fixed place and says where the summary starts.
    footer_at, footer = None, None
    if size >= 2 * len(MCAP_MAGIC) + 9 + FOOTER_BODY and mm[size - 8:] == MCAP_MAGIC:
        at = size - 8 - 9 - FOOTER_BODY
        if mm[at] == FOOTER and struct.unpack_from('<Q', mm, at + 1)[0] == FOOTER_BODY:
            footer_at = at
            footer = parse_record(FOOTER, bytes(mm[at + 9:at + 9 + FOOTER_BODY]))
    summary_start = None
    if footer is not None and len(MCAP_MAGIC) < footer.summary_start <= footer_at:
        summary_start = footer.summary_start
    data_limit = summary_start or footer_at or size
    # Channel records inside chunks: a closed file repeats them in its summary.
    parse_kinds = None if records else (() if footer is not None else (0x03, 0x04))

    def use_chunk(chunk: Chunk, note: str = ''):
        """Check and hand on one chunk's records; a bad one is a problem, skipped."""
        report.chunks += 1
        seen[chunk.offset] = chunk
        state['last_chunk'] = chunk.offset
        try:
            try:
                data = chunk_content(mm, chunk)
            except SizeMismatch as exc:
                if not chunk.uncompressed_crc:
                    raise
                note = f'{exc} (a damaged field)'
                data = chunk_content(mm, chunk._replace(uncompressed_size=exc.size))
            inner = inner_records(data, kinds=parse_kinds)
        except CorruptBagError as exc:
            report.bad_chunks += 1
            raw = bytes(mm[chunk.data_offset:chunk.end]) if chunk.compression == '' else b''
            index_channels.setdefault(chunk.offset, set()).update(channels_in(raw))
            kept = _salvaged(mm, chunk) if salvage and records else []
            what = f'chunk at byte {chunk.offset}: {exc}'
            if kept:
                what += f'; {len(kept)} messages with intact framing kept unverified (--keep-unverified)'
            report.problem(chunk.offset, what, lost=True)
            report.problems[-1] = report.problems[-1]._replace(unverified=len(kept))
            return kept
        state['good_end'] = chunk.end
        if note:
            report.problem(chunk.offset, f'chunk at byte {chunk.offset}: {note}; its content '
                                         'checks out (CRC) and is read', lost=False)
        for record in inner:
            if isinstance(record, r.Channel):
                report.topics.setdefault(record.id, record.topic)
        return inner if records else []

    def step_over(start: int, limit: int, what: str, summary: bool) -> Optional[int]:
        """Damaged framing at ``start``: the offset of the next intact chunk, or None (the end)."""
        chunk = None if summary else next_chunk(mm, start + 1, limit)
        if chunk is None:
            report.problem(start, f'{what}; nothing after it up to byte {limit} could be read',
                           lost=not summary)
            return None
        report.problem(start, f'{what}; {chunk.offset - start} bytes stepped over to the next '
                              f'intact chunk, at byte {chunk.offset}')
        return chunk.offset

    def section(pos: int, limit: int, summary: bool):
        """The records from ``pos`` to ``limit`` (the data section, or the summary section)."""
        while pos is not None and pos < limit:
            if pos + 9 > limit:
                report.problem(pos, f'the file ends inside a record header ({limit - pos} of 9 '
                                    'bytes)', lost=not summary)
                return
            opcode, length = struct.unpack_from('<BQ', mm, pos)
            name = record_name(opcode)
            if opcode == 0 and length == 0:
                zeros = not mm[pos:min(limit, pos + 4096)].strip(b'\0')
                pos = step_over(pos, limit, f'zero bytes instead of a record at byte {pos} (a '
                                'power loss?)' if zeros else f'record at byte {pos} with invalid '
                                'opcode 0x00', summary)
                continue
            fits = length <= limit - pos - 9
            if not summary:
                if opcode == CHUNK:
                    chunk = chunk_fields(mm, pos, limit)
                    if chunk is not None and chunk.end == pos + 9 + length:
                        yield from use_chunk(chunk)
                        if report.damage_offset is None:
                            report.end_offset = chunk.end
                        pos = chunk.end
                        continue
                # Not a well-framed chunk: one whose opcode or length field alone is damaged
                # still reads by its fields.
                chunk = intact_chunk(mm, pos, limit)
                if chunk is not None:
                    if opcode != CHUNK:
                        note = f'opcode 0x{opcode:02x} instead of a chunk\'s 0x06 (a damaged byte)'
                    else:
                        note = (f'record length {length}, its fields say {chunk.end - pos - 9} '
                                '(a damaged length field)')
                    yield from use_chunk(chunk, note)
                    pos = chunk.end
                    continue
                if opcode == CHUNK and fits:
                    pos = step_over(pos, limit, f'chunk at byte {pos}: its fields do not fit its '
                                    f'record length {length}', summary)
                    continue
            if not fits:
                if footer is None and next_chunk(mm, pos + 1, limit) is None:
                    report.problem(pos, f'the file ends inside a {name} record ({limit - pos - 9} '
                                        f'of {length} bytes)')
                    return
                pos = step_over(pos, limit, f'{name} record at byte {pos}: {length} bytes, past '
                                'the end of its section', summary)
                continue
            if opcode not in KNOWN_OPCODES:
                if opcode < 0x80:   # not a user record (0x80-0xFF): damaged framing
                    pos = step_over(pos, limit, f'record at byte {pos} with unknown opcode '
                                    f'0x{opcode:02x}', summary)
                    continue
                report.problem(pos, f'user record (opcode 0x{opcode:02x}, {length} bytes) at '
                                    f'byte {pos} skipped', lost=False)
                pos += 9 + length
                continue
            try:
                record = parse_record(opcode, bytes(mm[pos + 9:pos + 9 + length]))
            except Exception as exc:    # damaged framing: nothing but an intact chunk can be trusted
                pos = step_over(pos, limit, f'{name} record at byte {pos} unreadable '
                                f'({type(exc).__name__}: {one_line(exc)})', summary)
                continue
            start, pos = pos, pos + 9 + length
            if isinstance(record, (r.Footer, r.Header)) and start != len(MCAP_MAGIC):
                report.problem(start, f'a {name} record at byte {start}', lost=False)
                continue
            if not isinstance(record, r.MessageIndex):     # a chunk's index is part of it
                state['good_end'] = pos
            if report.damage_offset is None and not summary:
                report.end_offset = pos
            if isinstance(record, r.MessageIndex):
                if state['last_chunk'] is not None:
                    index_channels.setdefault(state['last_chunk'], set()).add(record.channel_id)
                    index_counts[state['last_chunk']] = index_counts.get(state['last_chunk'], 0) + len(record.records)
            elif isinstance(record, r.ChunkIndex):
                if summary:
                    chunk_indexes.append(record)
            elif isinstance(record, r.DataEnd):
                state['data_end'] = (start, record.data_section_crc)
                if not summary and footer is None:
                    # Summary records follow in a file cut before its footer: read them as such.
                    summary = True
            elif record is not None:
                if isinstance(record, r.Channel):
                    report.topics.setdefault(record.id, record.topic)
                if records:
                    yield record

    yield from section(len(MCAP_MAGIC), data_limit, summary=False)
    if footer is None:
        if not report.problems or report.problems[-1].offset < state['good_end']:
            report.problem(size, 'the file ends without a footer (not closed)')
        # What a crash leaves: the damage at the file's end, with nothing intact after it.
        report.problems[:] = [p._replace(crash=True) if p.offset >= state['good_end'] or
                              p.what.startswith('the file ends') else p for p in report.problems]
    else:
        report.complete = True
        if report.damage_offset is None:
            report.end_offset = size
        if summary_start is not None:
            yield from section(summary_start, footer_at, summary=True)
        elif footer.summary_start:
            report.problem(footer_at, f'the footer\'s summary_start {footer.summary_start} is '
                                      'not in the file', lost=False)

    # The summary's chunk index says where every chunk is: check each against the file.
    for index in chunk_indexes:
        index_channels.setdefault(index.chunk_start_offset, set()).update(index.message_index_offsets)
    for index in chunk_indexes:
        chunk = seen.get(index.chunk_start_offset)
        if chunk is None:
            chunk = intact_chunk(mm, index.chunk_start_offset, data_limit) or \
                indexed_chunk(mm, index, data_limit)
            if chunk is None:
                if not any(p.lost and p.offset == index.chunk_start_offset for p in report.problems):
                    report.problem(index.chunk_start_offset, f'chunk at byte '
                                   f'{index.chunk_start_offset} (in the summary\'s chunk index) '
                                   'cannot be read', index.message_index_offsets)
                continue
            for i, p in enumerate(report.problems):     # its content is read after all
                if p.lost and p.offset == index.chunk_start_offset:
                    report.problems[i] = p._replace(lost=False)
                    report.bad_chunks -= 1
            yield from use_chunk(chunk, 'read at the offset the summary\'s chunk index gives')
            continue
        found = (chunk.end - chunk.offset, chunk.message_start_time, chunk.message_end_time,
                 chunk.uncompressed_size, chunk.compression, chunk.records_length)
        indexed = (index.chunk_length, index.message_start_time, index.message_end_time,
                   index.uncompressed_size, index.compression, index.compressed_size)
        if found != indexed:
            fields = ('length', 'message_start_time', 'message_end_time', 'uncompressed_size',
                      'compression', 'compressed_size')
            diff = ', '.join(f'{n} {a!r} (index: {b!r})' for n, a, b in zip(fields, found, indexed)
                             if a != b)
            report.problem(chunk.offset, f'chunk at byte {chunk.offset} disagrees with the '
                                         f'summary\'s chunk index: {diff}', lost=False)
    if chunk_indexes:
        indexed_offsets = {i.chunk_start_offset for i in chunk_indexes}
        for offset in sorted(set(seen) - indexed_offsets):
            report.problem(offset, f'chunk at byte {offset} is not in the summary\'s chunk index',
                           lost=False)
    if footer is not None and footer.summary_crc and summary_start is not None:
        computed = zlib.crc32(mm[summary_start:footer_at + 9 + 16])
        if computed != footer.summary_crc:
            report.problem(summary_start, f'summary section at byte {summary_start}: CRC mismatch '
                           f'(stored 0x{footer.summary_crc:08x}, computed 0x{computed:08x})',
                           lost=False)
    data_end = state['data_end']
    # The data section CRC locates nothing: it matters when no other damage was found there.
    if data_end is not None and data_end[1] and not any(p.offset < data_end[0] for p in report.problems):
        computed = zlib.crc32(mm[:data_end[0]])
        if computed != data_end[1]:
            report.problem(data_end[0], f'data section: CRC mismatch (stored 0x{data_end[1]:08x}, '
                                        f'computed 0x{computed:08x}): a record outside the chunks '
                                        '(metadata, message index) is damaged', lost=False)
    # Channels of each damaged chunk, from the message indexes and the summary.
    for i, p in enumerate(report.problems):
        channels = index_channels.get(p.offset)
        if channels:
            p = report.problems[i] = p._replace(channel_ids=frozenset(p.channel_ids | channels))
        if p.lost and p.offset in index_counts:
            report.problems[i] = p._replace(messages=index_counts[p.offset])
