"""CDR (XCDR1, the encoding rmw_fastrtps publishes) of sensor_msgs/JointState and std_msgs/Float64.

Layout after the 4-byte encapsulation header (alignment counted from the byte after it):
``header.stamp`` (int32 sec, uint32 nanosec), ``header.frame_id`` (uint32 length with the NUL,
UTF-8 bytes, NUL), ``name`` (uint32 count, then each string as frame_id, 4-aligned), then
``position``, ``velocity``, ``effort``: each a 4-aligned uint32 count and, if not empty, the
float64 values 8-aligned. Encoding is little endian; decoding takes either byte order.

The name strings are the costly part of a JointState for rclpy; here they are encoded once per
stream (:class:`JointStateEncoder`) and decoded once per stream (:class:`JointStateDecoder`) while
the message's layout does not change; the float64 arrays go in and out as one buffer each.
"""

import struct

import numpy as np

#: Encapsulation headers (RTPS representation identifier, options 0).
CDR_BE = b'\x00\x00\x00\x00'
CDR_LE = b'\x00\x01\x00\x00'
_HEADER_LEN = 4
_NS_PER_S = 1_000_000_000
_INT32 = (-2 ** 31, 2 ** 31 - 1)
_STAMP_LE = struct.Struct('<iI')
_STAMP = {'<': _STAMP_LE, '>': struct.Struct('>iI')}
_UINT32 = {'<': struct.Struct('<I'), '>': struct.Struct('>I')}
#: Array fields of JointState after ``name``, in wire order.
ARRAY_FIELDS = ('position', 'velocity', 'effort')


class CdrError(ValueError):
    """Bytes that are not a valid CDR message of the expected type (truncated, garbage, bad encoding)."""


def _pad(offset, alignment):
    """Padding bytes that bring ``offset`` (counted after the encapsulation header) to ``alignment``."""
    return -offset % alignment


def _stamp_parts(stamp_ns):
    sec, nanosec = divmod(int(stamp_ns), _NS_PER_S)
    if not _INT32[0] <= sec <= _INT32[1]:
        raise ValueError(f'stamp {stamp_ns} ns does not fit builtin_interfaces/Time (int32 seconds)')
    return sec, nanosec


def _string(text):
    """CDR string: uint32 length (with the NUL), UTF-8 bytes, NUL (little endian)."""
    data = str(text).encode('utf-8') + b'\x00'
    return struct.pack('<I', len(data)) + data


def _name_section(frame_id, names):
    """frame_id and the name sequence: bytes from offset 8 (after the stamp), each string 4-aligned."""
    out = bytearray(_string(frame_id))
    out += b'\x00' * _pad(8 + len(out), 4)
    out += struct.pack('<I', len(names))
    for name in names:
        out += b'\x00' * _pad(8 + len(out), 4)
        out += _string(name)
    return bytes(out)


class JointStateEncoder:
    """Encode JointState messages of one stream; the names and frame_id are encoded once and reused.

    :param names: joint names (any strings, any number)
    :param frame_id: header.frame_id
    """

    def __init__(self, names=(), frame_id=''):
        self._names = None
        self._frame_id = None
        self.set_names(names, frame_id)

    @property
    def names(self):
        return list(self._names)

    def set_names(self, names, frame_id=None):
        """Change the stream's names (and frame_id); the next messages carry them."""
        frame_id = self._frame_id if frame_id is None else str(frame_id)
        names = [str(n) for n in names]
        if names == self._names and frame_id == self._frame_id:
            return
        self._names, self._frame_id = names, frame_id
        # The template: encapsulation, a stamp placeholder, frame_id and names; offset of its end after the header.
        self._template = CDR_LE + b'\x00' * 8 + _name_section(frame_id, names)
        self._end = len(self._template) - _HEADER_LEN
        self._layouts = {}  # array sizes -> (whole message with zero values, byte offset of each array)

    def _layout(self, sizes):
        """The message for these array sizes with every value 0 (counts and padding in place), and where
        each array's float64 values start in it."""
        out = bytearray(self._template)
        offset = self._end
        starts = []
        for size in sizes:
            pad = _pad(offset, 4)
            out += b'\x00' * pad + struct.pack('<I', size)
            offset += pad + 4
            if size:
                pad = _pad(offset, 8)
                offset += pad
            starts.append(_HEADER_LEN + offset)
            out += b'\x00' * (pad if size else 0) + b'\x00' * (8 * size)
            offset += 8 * size
        layout = self._layouts[sizes] = (bytes(out), tuple(starts))
        return layout

    def encode(self, stamp_ns, position=(), velocity=(), effort=(), names=None):
        """CDR bytes of a JointState stamped ``stamp_ns`` (integer ns) with the stream's names.

        :param position: shape (n,) or empty, any float-convertible values (likewise velocity, effort)
        :param names: if given and different from the stream's, they become the stream's names
        """
        if names is not None and names is not self._names:
            self.set_names(names)
        sec, nanosec = _stamp_parts(stamp_ns)
        arrays = [np.asarray(values, dtype='<f8').reshape(-1) for values in (position, velocity, effort)]
        sizes = (arrays[0].size, arrays[1].size, arrays[2].size)
        template, starts = self._layouts.get(sizes) or self._layout(sizes)
        out = bytearray(template)
        _STAMP_LE.pack_into(out, _HEADER_LEN, sec, nanosec)
        for array, start in zip(arrays, starts):
            if array.size:
                out[start:start + 8 * array.size] = array.tobytes()
        return bytes(out)


def encode_joint_state(stamp_ns, names=(), position=(), velocity=(), effort=(), frame_id=''):
    """CDR bytes of one JointState (no caching; :class:`JointStateEncoder` reuses the names)."""
    return JointStateEncoder(names, frame_id).encode(stamp_ns, position, velocity, effort)


class JointStateData:
    """A decoded JointState: ``stamp_ns`` (int), ``frame_id``, ``name`` (list of str), ``position``,
    ``velocity``, ``effort`` (float64 arrays, shape (n,) each, possibly empty)."""

    __slots__ = ('stamp_ns', 'frame_id', 'name', 'position', 'velocity', 'effort')

    def __init__(self, stamp_ns, frame_id, name, position, velocity, effort):
        self.stamp_ns, self.frame_id, self.name = stamp_ns, frame_id, name
        self.position, self.velocity, self.effort = position, velocity, effort

    def __repr__(self):
        return (f'JointStateData(stamp_ns={self.stamp_ns}, frame_id={self.frame_id!r}, name={self.name!r}, '
                f'position={self.position.tolist()}, velocity={self.velocity.tolist()}, effort={self.effort.tolist()})')


def _byte_order(data, what):
    if len(data) < _HEADER_LEN:
        raise CdrError(f'{what}: {len(data)} bytes, shorter than the 4-byte CDR encapsulation header')
    head = bytes(data[:2])
    if head == CDR_LE[:2]:
        return '<'
    if head == CDR_BE[:2]:
        return '>'
    raise CdrError(f'{what}: encapsulation {head.hex()} is not plain CDR (0000 big or 0001 little endian)')


class _Reader:
    """Bounds-checked CDR reads; offsets are counted after the encapsulation header."""

    def __init__(self, data, order, what):
        self.data, self.order, self.what = data, order, what
        self.size = len(data) - _HEADER_LEN
        self.offset = 0
        self.u32 = _UINT32[order]

    def need(self, count, field):
        if self.offset + count > self.size:
            raise CdrError(f'{self.what}: truncated in {field} (needs {count} bytes at offset {self.offset}, '
                           f'{self.size - self.offset} left)')

    def align(self, alignment):
        self.offset += _pad(self.offset, alignment)

    def uint32(self, field):
        self.align(4)
        self.need(4, field)
        value = self.u32.unpack_from(self.data, _HEADER_LEN + self.offset)[0]
        self.offset += 4
        return value

    def string(self, field):
        length = self.uint32(field)
        if length == 0:
            raise CdrError(f'{self.what}: {field} has length 0 (a CDR string holds at least its NUL)')
        self.need(length, field)
        start = _HEADER_LEN + self.offset
        raw = bytes(self.data[start:start + length])
        self.offset += length
        if raw[-1] != 0:
            raise CdrError(f'{self.what}: {field} is not NUL-terminated')
        try:
            return raw[:-1].decode('utf-8')
        except UnicodeDecodeError as exc:
            raise CdrError(f'{self.what}: {field} is not UTF-8 ({exc.reason} at byte {exc.start})') from None

    def float64s(self, field):
        """(values, byte offset of the count, byte offset of the values) of a float64 sequence."""
        count = self.uint32(field + ' length')
        count_at = _HEADER_LEN + self.offset - 4
        if count == 0:
            return np.zeros(0), count_at, None
        self.align(8)
        self.need(8 * count, field)
        start = _HEADER_LEN + self.offset
        array = np.frombuffer(self.data, dtype=self.order + 'f8', count=count, offset=start)
        self.offset += 8 * count
        return array.astype(np.float64), count_at, start  # a native, writable copy


class _Layout:
    """Where the last decoded message of a stream had its parts: a message of the same length, head,
    frame_id/name bytes and array counts has them in the same places."""

    def __init__(self, data, order, frame_id, names, names_end, arrays):
        self.length, self.head, self.order = len(data), bytes(data[:2]), order
        self.frame_id, self.names = frame_id, names
        self.names_bytes = bytes(data[_HEADER_LEN + 8:_HEADER_LEN + names_end])
        self.names_stop = _HEADER_LEN + names_end
        (_, first, _), (_, second, _), (_, third, _) = arrays
        self.counts_at = first
        self.counts_struct = struct.Struct(f'{order}I{second - first - 4}xI{third - second - 4}xI')
        self.counts = tuple(a[0].size for a in arrays)
        self.starts = tuple(start for _, _, start in arrays)
        self.dtype = np.dtype(order + 'f8')

    def matches(self, data):
        return (len(data) == self.length and data[:2] == self.head
                and data[_HEADER_LEN + 8:self.names_stop] == self.names_bytes
                and self.counts_struct.unpack_from(data, self.counts_at) == self.counts)

    def arrays(self, data):
        return [np.frombuffer(data, self.dtype, n, start).astype(np.float64) if n else np.zeros(0)
                for n, start in zip(self.counts, self.starts)]


class JointStateDecoder:
    """Decode JointState bytes of one stream: while a message has the last one's length, frame_id and
    name bytes and array counts (:class:`_Layout`), its strings are reused and only the stamp and the
    arrays are read."""

    def __init__(self):
        self._layout = None      # _Layout of the last message

    def decode(self, data):
        """:param data: CDR bytes (bytes, bytearray or memoryview)
        :returns: :class:`JointStateData`
        :raises CdrError: (a ValueError) on truncated or malformed bytes"""
        layout = self._layout
        if layout is not None and layout.matches(data):
            sec, nanosec = _STAMP[layout.order].unpack_from(data, _HEADER_LEN)
            if nanosec < _NS_PER_S:
                return JointStateData(sec * _NS_PER_S + nanosec, layout.frame_id, list(layout.names),
                                      *layout.arrays(data))
        order = _byte_order(data, 'JointState')
        reader = _Reader(data, order, 'JointState')
        reader.need(8, 'header.stamp')
        sec, nanosec = _STAMP[order].unpack_from(data, _HEADER_LEN)
        reader.offset = 8
        frame_id = reader.string('header.frame_id')
        count = reader.uint32('name length')
        reader.need(4 * count, 'name')  # each string takes at least 4 + 1 bytes: a garbage count fails here
        names = [reader.string(f'name[{i}]') for i in range(count)]
        names_end = reader.offset
        arrays = [reader.float64s(field) for field in ARRAY_FIELDS]
        if nanosec >= _NS_PER_S:
            raise CdrError(f'JointState: header.stamp.nanosec {nanosec} is not below 1e9')
        self._layout = _Layout(data, order, frame_id, names, names_end, arrays)
        return JointStateData(sec * _NS_PER_S + nanosec, frame_id, list(names), *(a[0] for a in arrays))


def decode_joint_state(data):
    """One JointState from CDR bytes (no caching; :class:`JointStateDecoder` reuses the names)."""
    return JointStateDecoder().decode(data)


def encode_float64(value):
    """CDR bytes of a std_msgs/Float64."""
    return CDR_LE + struct.pack('<d', value)


def decode_float64(data):
    """std_msgs/Float64 ``data`` from CDR bytes; CdrError (a ValueError) if they are not one."""
    order = _byte_order(data, 'Float64')
    if len(data) < _HEADER_LEN + 8:
        raise CdrError(f'Float64: truncated ({len(data)} bytes, 12 needed)')
    return struct.unpack_from(order + 'd', data, _HEADER_LEN)[0]
