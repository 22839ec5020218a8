"""Message definitions, type hashes and Python classes of installed ROS 2 message types.

The definition text is what rosbag2 embeds as an MCAP schema (encoding ``ros2msg``); the hash is
the RIHS01 type hash rmw reports for an endpoint. Both come from the installed interface files
(``share/<pkg>/msg/<Type>.msg`` and ``.json``), found through the ament index.
"""

import json
import re
from pathlib import Path
from typing import List, Tuple

from . import ament
from .errors import MessageTypeError

# Dependency parsing as rosbag2's LocalMessageDefinitionSource does it: the first word of every
# line is a field type ('pkg/Type', 'Type' of the same package, or a primitive).
_TYPE_NAME_RE = re.compile(r'^([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)$')
_FIELD_TYPE_RE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVE_TYPES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string', 'wstring'))
_DELIMITER = '=' * 80


def split_type_name(type_name: str) -> Tuple[str, str]:
    """'sensor_msgs/msg/JointState' or 'sensor_msgs/JointState' -> (package, type)."""
    match = _TYPE_NAME_RE.match(type_name)
    if match is None:
        raise MessageTypeError(f'message type {type_name!r} is not of the form pkg/msg/Type')
    return match.group(1), match.group(2)


def _share_directory(package: str) -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    ament.complete_prefix_path()    # an activated venv or colcon's setup.bash leave sys.prefix off
    try:
        return Path(get_package_share_directory(package, print_warning=False))
    except (PackageNotFoundError, LookupError, ValueError, OSError):
        raise MessageTypeError(
            f'package {package!r} not found in the ament index: searched '
            f'{ament.search_prefixes() or "nothing (AMENT_PREFIX_PATH is not set)"}; source the ROS '
            f'setup.bash or export AMENT_PREFIX_PATH=<prefix holding share/{package}>'
        ) from None


def _interface_file(type_name: str, extension: str) -> Path:
    package, name = split_type_name(type_name)
    path = _share_directory(package) / 'msg' / f'{name}{extension}'
    if not path.is_file():
        raise MessageTypeError(f'no {extension} file for {type_name!r} (looked for {path})')
    return path


def _msg_dependencies(text: str, package: str) -> List[str]:
    deps = set()
    for match in _FIELD_TYPE_RE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVE_TYPES:
            continue
        deps.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(deps)


def message_definition(type_name: str) -> str:
    """Concatenated ros2msg schema text for ``type_name``, as rosbag2 embeds it in MCAP.

    The root .msg text, then every dependency depth-first (sorted at each level, each once) as
    ``"\\n" + "=" * 80 + "\\nMSG: pkg/Type\\n" + text``, the name as written in the .msg file.
    The texts are the installed ``share/<pkg>/msg/<Type>.msg`` found through the ament index.

    :param type_name: e.g. 'sensor_msgs/msg/JointState'
    """
    seen = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise MessageTypeError(f'recursion too deep resolving the definition of {type_name!r}')
        package, _ = split_type_name(name)
        text = _interface_file(name, '.msg').read_text(encoding='utf-8')
        result = text
        for dep in _msg_dependencies(text, package):
            if dep not in seen:
                seen.add(dep)
                result += f'\n{_DELIMITER}\nMSG: {dep}\n' + append(dep, depth - 1)
        return result

    return append(type_name, 50)


def type_description_hash(type_name: str) -> str:
    """RIHS01 hash of ``type_name`` from its installed type description.

    Read from ``share/<pkg>/msg/<Type>.json`` (rosidl_generator_type_description's output).

    The same value rmw reports as ``TopicEndpointInfo.topic_type_hash`` for a discovered endpoint.
    """
    path = _interface_file(type_name, '.json')
    package, name = split_type_name(type_name)
    full_name = f'{package}/msg/{name}'
    try:
        hashes = json.loads(path.read_text(encoding='utf-8'))['type_hashes']
        for entry in hashes:
            if entry['type_name'] == full_name:
                return entry['hash_string']
    except (ValueError, KeyError, TypeError) as exc:
        raise MessageTypeError(f'cannot read the type hash from {path}: {exc}') from None
    raise MessageTypeError(f'{path} has no type hash for {full_name}')


def message_class(type_name: str):
    """Python class of an installed ROS message type, e.g. 'std_msgs/msg/Float64'."""
    import importlib
    package, name = split_type_name(type_name)
    try:
        module = importlib.import_module(f'{package}.msg')
        return getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise MessageTypeError(f'message type {type_name!r} cannot be imported: {exc}') from None

