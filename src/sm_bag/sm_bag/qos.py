"""QoS profiles as rosbag2 stores them: the ``offered_qos_profiles`` of a topic.

rosbag2 keeps, per topic, the QoS profiles its publishers offered, as a YAML list in the MCAP
channel metadata and in metadata.yaml. Each entry has the policies history, reliability,
durability and liveliness, the depth, the durations deadline, lifespan and
liveliness_lease_duration as ``{sec, nsec}``, and avoid_ros_namespace_conventions. A policy is
written as its rmw enum value up to metadata version 8 and as its lower-case name from version 9
(Jazzy, ``rosbag2_storage/qos.cpp``); both are read.

:data:`POLICY_VALUES` is the one table between the two forms. The same values are rclpy's policy
enums (``ReliabilityPolicy.BEST_EFFORT == 2``), so rclpy QoS profiles convert without rclpy
being imported here.
"""

from typing import Dict, Iterable, List, NamedTuple, Optional, Sequence

import yaml

from .errors import QosError
from .layout import METADATA_VERSION, dump_yaml, load_yaml

#: rmw enum value -> rosbag2 name, per policy (rmw/types.h). Liveliness 2 is rmw's deprecated
#: MANUAL_BY_NODE, which Jazzy's rmw has no name for; 'manual_by_node' is rosbags' name.
POLICY_VALUES: Dict[str, Dict[int, str]] = {
    'history': {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'},
    'reliability': {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                    4: 'best_available'},
    'durability': {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
                   4: 'best_available'},
    'liveliness': {0: 'system_default', 1: 'automatic', 2: 'manual_by_node',
                   3: 'manual_by_topic', 4: 'unknown', 5: 'best_available'},
}
POLICIES = tuple(POLICY_VALUES)
#: name -> rmw enum value, per policy (the inverse of POLICY_VALUES).
POLICY_NAMES: Dict[str, Dict[str, int]] = {
    kind: {name: value for value, name in table.items()} for kind, table in POLICY_VALUES.items()}
DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')
#: Keys of one profile, in the order rosbag2 writes them.
PROFILE_KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
                'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions')
#: rmw's RMW_DURATION_INFINITE, the value discovered endpoints report, in ns.
DURATION_INFINITE_NS = 2 ** 63 - 1
_NS = 1_000_000_000

#: Policy values a publisher can be created with (rclpy rejects the others, e.g. 'unknown').
CONCRETE = {
    'history': ('keep_last', 'keep_all'),
    'reliability': ('reliable', 'best_effort'),
    'durability': ('volatile', 'transient_local'),
}
#: keep_last depth for playback when no recorded offer has a valid one (discovery reports 0).
DEFAULT_PLAYBACK_DEPTH = 100


def policy_name(kind: str, value) -> str:
    """A policy value -> its rosbag2 name ('best_effort').

    :param kind: 'history', 'reliability', 'durability' or 'liveliness'
    :param value: the rmw enum value (int, a digit string, or an rclpy policy enum) or a name in
        any case
    :raises QosError: not a value of this policy
    """
    table = POLICY_VALUES.get(kind)
    if table is None:
        raise QosError(f'{kind!r} is not a QoS policy (one of {", ".join(POLICIES)})')
    if isinstance(value, str):
        text = value.strip().lower()
        if text.isdigit():
            value = int(text)
        elif text in POLICY_NAMES[kind]:
            return text
    if isinstance(value, int) and not isinstance(value, bool) and int(value) in table:
        return table[int(value)]
    raise QosError(f'{value!r} is not a {kind} QoS policy value '
                   f'(one of {", ".join(table.values())} or 0-{max(table)})')


def policy_value(kind: str, value) -> int:
    """A policy value (name or rmw enum value) -> the rmw enum value, as metadata v8 writes it.

    :raises QosError: not a value of this policy
    """
    return POLICY_NAMES[kind][policy_name(kind, value)]


def concrete_policy(kind: str, value) -> Optional[str]:
    """The policy's name if a publisher can use it ('reliable', 'keep_last', ...), else None
    ('system_default', 'unknown', 'best_available', or not a value of the policy at all)."""
    try:
        name = policy_name(kind, value)
    except QosError:
        return None
    return name if name in CONCRETE.get(kind, ()) else None


def duration_dict(value) -> Dict[str, int]:
    """A duration -> ``{sec, nsec}``.

    :param value: ns (int), an rclpy Duration (``.nanoseconds``) or a dict with sec and nsec
    :raises QosError: none of these
    """
    try:
        if isinstance(value, dict):
            return {'sec': int(value['sec']), 'nsec': int(value['nsec'])}
        ns = int(getattr(value, 'nanoseconds', value))
    except (KeyError, TypeError, ValueError) as exc:
        raise QosError(f'{value!r} is not a duration (ns or {{sec, nsec}}): {exc}') from None
    return {'sec': ns // _NS, 'nsec': ns % _NS}


def duration_ns(value) -> int:
    """``{sec, nsec}`` (or ns, or an rclpy Duration) -> ns."""
    d = duration_dict(value)
    return d['sec'] * _NS + d['nsec']


def qos_dict(profile, version: int = METADATA_VERSION) -> dict:
    """One QoS profile as rosbag2 writes it: policy names (version >= 9) or values (<= 8).

    :param profile: an rclpy ``QoSProfile`` (e.g. ``TopicEndpointInfo.qos_profile``) or a dict
        with the keys of :data:`PROFILE_KEYS`; policies as names, values or rclpy enums;
        durations as rclpy Durations, ns, or {sec, nsec}
    :param version: rosbag2 metadata version of the form to write
    :raises QosError: a missing key or a value that is not rosbag2's
    """
    if isinstance(profile, dict):
        missing = [k for k in PROFILE_KEYS if k not in profile]
        if missing:
            raise QosError(f'QoS profile without {", ".join(missing)}: {profile!r}')
        get = profile.get
    else:
        def get(key):
            return getattr(profile, key)
    policy = policy_name if version >= 9 else policy_value
    return {key: _field(key, get(key), policy) for key in PROFILE_KEYS}


def _field(key, value, policy):
    """One profile field in the form written: a policy through ``policy``, durations, depth, booleans."""
    if key in POLICY_VALUES:
        return policy(key, value)
    if key in DURATIONS:
        return duration_dict(value)
    if key == 'depth':
        return _depth(value)
    return bool(value)


def _depth(value) -> int:
    if isinstance(value, bool):
        raise QosError(f'QoS depth {value!r} is not an integer')
    try:
        depth = int(value)
    except (TypeError, ValueError):
        raise QosError(f'QoS depth {value!r} is not an integer') from None
    if depth < 0:
        raise QosError(f'QoS depth {value!r} is negative')
    return depth


def qos_profiles_yaml(profiles: Iterable, version: int = METADATA_VERSION) -> str:
    """The ``offered_qos_profiles`` text: a YAML list of :func:`qos_dict` entries.

    :param profiles: rclpy ``QoSProfile`` objects or dicts (one per offering publisher)
    :param version: metadata version of the form (9: names, 8: enum values)
    """
    return dump_yaml([qos_dict(p, version) for p in profiles])


def parse_qos_profiles(text) -> List[dict]:
    """``offered_qos_profiles`` text (either form) -> profiles in the version-9 form.

    Inverse of :func:`qos_profiles_yaml`. The policies of each entry present become names, the
    durations ``{sec, nsec}``; keys are kept in rosbag2's order, missing ones stay missing (a
    caller that needs one decides what its absence means). An empty text (or None) is an empty
    list; an already loaded list is accepted too.

    :raises QosError: not YAML, not a list of mappings, or a value that is not rosbag2's
    """
    if text is None or (isinstance(text, str) and not text.strip()):
        return []
    try:
        loaded = load_yaml(text) if isinstance(text, str) else text
    except yaml.YAMLError as exc:
        raise QosError(f'offered_qos_profiles is not YAML: {" ".join(str(exc).split())}') \
            from None
    if loaded is None:
        return []
    if not isinstance(loaded, list) or not all(isinstance(p, dict) for p in loaded):
        raise QosError(f'offered_qos_profiles is not a YAML list of profiles: {text!r}')
    return [_normalized(p) for p in loaded]


def _normalized(entry: dict) -> dict:
    out = {key: _field(key, entry[key], policy_name) for key in PROFILE_KEYS if key in entry}
    out.update((k, v) for k, v in entry.items() if k not in out and k not in PROFILE_KEYS)
    return out


class PlaybackQos(NamedTuple):
    """The QoS of a publisher that replays a recorded topic."""
    history: str        #: 'keep_last' | 'keep_all'
    depth: int
    reliability: str    #: 'reliable' | 'best_effort'
    durability: str     #: 'volatile' | 'transient_local'


def playback_qos(offers: Sequence[dict], reliability: Optional[str] = None,
                 durability: Optional[str] = None, history: Optional[str] = None,
                 depth: Optional[int] = None,
                 default_depth: int = DEFAULT_PLAYBACK_DEPTH) -> PlaybackQos:
    """A valid publisher QoS from a topic's recorded offers and overrides (None: from the offers).

    Reliability and durability: the value every offer agrees on, else reliable / volatile.
    History: keep_all only if every offer says so. Depth: the largest offered depth > 0, else
    ``default_depth`` (a discovered endpoint reports history 'unknown' and depth 0, which rclpy
    rejects). Deadline, lifespan and liveliness are left at their defaults.

    :param offers: profiles as :func:`parse_qos_profiles` gives them (keys may be missing)
    """
    def agreed(kind, fallback):
        names = {concrete_policy(kind, o.get(kind)) for o in offers}
        names.discard(None)
        return names.pop() if len(names) == 1 else fallback

    histories = [concrete_policy('history', o.get('history')) for o in offers]
    offered_history = 'keep_all' if histories and all(h == 'keep_all' for h in histories) \
        else 'keep_last'
    depths = []
    for o in offers:
        try:
            depths.append(int(o.get('depth', 0)))
        except (TypeError, ValueError):
            pass
    offered_depth = max([d for d in depths if d > 0], default=default_depth)
    return PlaybackQos(history=history or offered_history,
                       depth=int(depth) if depth is not None else offered_depth,
                       reliability=reliability or agreed('reliability', 'reliable'),
                       durability=durability or agreed('durability', 'volatile'))
