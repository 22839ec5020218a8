"""How far a run has got, read from the bag its recorder is writing (a watchdog's view; no ROS).

:class:`BagProgress` follows the ``.mcap`` files of a bag being written by :class:`.BagWriter`
(``sm_record``) and gives the latest header stamp of one topic found in them so far. The writer
ends a chunk at every flush (``sm_record``: every 0.5 s of wall time) and hands it to the OS, so a
completed chunk is readable here while the recorder goes on. Each poll reads only the bytes added
since the previous one; chunks the writer compressed are skipped (``BagWriter`` writes none).
"""

import struct
from pathlib import Path
from typing import Dict, Optional

from .layout import CHANNEL_METADATA, MCAP_MAGIC

_CHANNEL, _MESSAGE, _CHUNK, _METADATA = 0x04, 0x05, 0x06, 0x0C


def _string(data: bytes, at: int):
    (size,) = struct.unpack_from('<I', data, at)
    return data[at + 4:at + 4 + size].decode('utf-8', 'replace'), at + 4 + size


def _string_map(data: bytes, at: int) -> Dict[str, str]:
    (size,) = struct.unpack_from('<I', data, at)
    end, at, out = at + 4 + size, at + 4, {}
    while at < end:
        key, at = _string(data, at)
        out[key], at = _string(data, at)
    return out


def header_stamp_ns(cdr: bytes) -> Optional[int]:
    """The ``header.stamp`` of a CDR message whose first field is a std_msgs/Header, ns (None if too short)."""
    if len(cdr) < 12:
        return None
    order = '<' if cdr[1] & 1 else '>'  # encapsulation: CDR_LE (0x0001) or CDR_BE (0x0000)
    sec, nanosec = struct.unpack_from(f'{order}iI', cdr, 4)
    return sec * 1_000_000_000 + nanosec


class _File:
    __slots__ = ('path', 'offset', 'channels')

    def __init__(self, path):
        self.path = path
        self.offset = len(MCAP_MAGIC)
        self.channels: Dict[int, str] = {}


class BagProgress:
    """The latest ``header.stamp`` of ``topic`` in the bag at ``bag`` (a directory or one .mcap file).

    :param bag: the bag directory the recorder writes (it may not exist yet) or a .mcap file
    :param topic: a topic whose messages start with a std_msgs/Header, e.g. ``/controller_state``
    """

    def __init__(self, bag, topic):
        self.bag = Path(bag)
        self.topic = topic
        self.latest_ns: Optional[int] = None
        self._files: Dict[Path, _File] = {}

    def poll(self) -> Optional[int]:
        """Read what was written since the last poll; the latest stamp so far, ns (None: none yet)."""
        paths = [self.bag] if self.bag.suffix == '.mcap' else sorted(self.bag.glob('*.mcap'))
        for path in paths:
            state = self._files.setdefault(path, _File(path))
            try:
                with open(path, 'rb') as f:
                    self._read(f, state)
            except OSError:
                continue  # not there yet, or gone: nothing new from it
        return self.latest_ns

    def _read(self, f, state):
        while True:
            f.seek(state.offset)
            head = f.read(9)
            if len(head) < 9:
                return
            opcode, length = head[0], struct.unpack_from('<Q', head, 1)[0]
            if opcode in (_CHUNK, _METADATA, _CHANNEL):
                body = f.read(length)
                if len(body) < length:
                    return  # the record is still being written
                self._record(opcode, body, state)
            else:
                f.seek(0, 2)
                if f.tell() < state.offset + 9 + length:
                    return
            state.offset += 9 + length

    def _record(self, opcode, body, state):
        if opcode == _CHANNEL:
            self._channel(body, state)
        elif opcode == _METADATA:
            name, at = _string(body, 0)
            if name == CHANNEL_METADATA:  # BagWriter announces each channel outside the chunks too
                values = _string_map(body, at)
                if 'channel_id' in values and 'topic' in values:
                    state.channels[int(values['channel_id'])] = values['topic']
        else:
            compression, at = _string(body, 28)  # after start/end time, uncompressed size and CRC
            if compression:
                return
            end = at + 8 + struct.unpack_from('<Q', body, at)[0]
            at += 8
            while at + 9 <= end:
                opcode, length = body[at], struct.unpack_from('<Q', body, at + 1)[0]
                inner = body[at + 9:at + 9 + length]
                if opcode == _CHANNEL:
                    self._channel(inner, state)
                elif opcode == _MESSAGE and len(inner) >= 22:
                    (channel_id,) = struct.unpack_from('<H', inner, 0)
                    if state.channels.get(channel_id) == self.topic:
                        stamp = header_stamp_ns(inner[22:])
                        if stamp is not None and (self.latest_ns is None or stamp > self.latest_ns):
                            self.latest_ns = stamp
                at += 9 + length

    @staticmethod
    def _channel(body, state):
        channel_id, _schema_id = struct.unpack_from('<HH', body, 0)
        topic, _ = _string(body, 4)
        state.channels[channel_id] = topic
