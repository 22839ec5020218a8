"""Decoding CDR messages from the definition a bag carries (or, lacking one, the installed one).

``ros2msg`` schemas decode with ``mcap_ros2`` (what our own bags use). ``ros2idl`` schemas, which
mcap_ros2 cannot parse, decode with rosbags' type system. A topic without definition (rosbag2's
``unknown`` encoding, sqlite3 bags of metadata version < 9, an MCAP channel without schema)
decodes with the installed ``.msg`` definition found through the ament index.
"""

from typing import Callable, List

from .errors import MessageTypeError, one_line
from .schema import message_definition

_DELIMITER = '=' * 80


def _ros2msg_decoder(type_name: str, text: str) -> Callable[[bytes], object]:
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory
    schema = Schema(id=1, name=type_name, encoding='ros2msg', data=text.encode('utf-8'))
    return DecoderFactory().decoder_for('cdr', schema)


def idl_sections(text: str) -> List[str]:
    """The IDL texts of a ros2idl schema: rosbag2 puts each type after a line of 80 '=' and an
    ``IDL: pkg/msg/Type`` line (the first one too)."""
    sections, current = [], []
    for line in text.splitlines():
        if line.strip() == _DELIMITER:
            continue
        if line.startswith('IDL: '):
            if any(s.strip() for s in current):
                sections.append('\n'.join(current))
            current = []
            continue
        current.append(line)
    if any(s.strip() for s in current):
        sections.append('\n'.join(current))
    return sections


def _ros2idl_decoder(type_name: str, text: str) -> Callable[[bytes], object]:
    from rosbags.typesys import Stores, get_types_from_idl, get_typestore
    store = get_typestore(Stores.EMPTY)
    try:
        types = {}
        for section in idl_sections(text):
            types.update(get_types_from_idl(section))
        store.register(types)
    except Exception as exc:    # rosbags' IDL parser raises its own and stdlib errors
        raise MessageTypeError(f'the ros2idl definition of {type_name} does not parse: '
                               f'{type(exc).__name__}: {one_line(exc)}') from None

    def decode(data: bytes):
        return store.deserialize_cdr(bytes(data), type_name)
    return decode


def decoder_for(topic: str, type_name: str, schema_encoding: str,
                definition: str) -> Callable[[bytes], object]:
    """A function CDR bytes -> message for one topic.

    :param schema_encoding: 'ros2msg', 'ros2idl', or anything else for "no definition"
    :param definition: the schema text ('' if none)
    :raises MessageTypeError: no definition in the bag and the type is not installed
    """
    if definition.strip() and schema_encoding == 'ros2msg':
        return _ros2msg_decoder(type_name, definition)
    if definition.strip() and schema_encoding == 'ros2idl':
        return _ros2idl_decoder(type_name, definition)
    try:
        text = message_definition(type_name)
    except MessageTypeError as exc:
        raise MessageTypeError(
            f'topic {topic}: the bag has no message definition of {type_name} (schema encoding '
            f'{schema_encoding or "none"!r}) and it is not installed ({exc}); read with '
            'decode=False or install its package') from None
    return _ros2msg_decoder(type_name, text)


_JAZZY_TYPES = []


def is_exactly(type_name: str, data: bytes):
    """True if CDR ``data`` is one whole message of ``type_name``, False if not, None if the type is
    not among Jazzy's standard ones (rosbags' typestore; it checks the size, so e.g. a JointState's
    bytes are no PoseStamped even though its first fields would read as one)."""
    if not _JAZZY_TYPES:
        from rosbags.typesys import Stores, get_typestore
        _JAZZY_TYPES.append(get_typestore(Stores.ROS2_JAZZY))
    store = _JAZZY_TYPES[0]
    if type_name not in store.fielddefs:
        return None
    try:
        store.deserialize_cdr(bytes(data), type_name)
    except Exception:    # rosbags raises its SerdeError and stdlib errors on bytes of another type
        return False
    return True
