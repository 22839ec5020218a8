"""What ``sm_replay`` plays: the topics selected, their QoS, the bag's messages in playback order."""

import re
from typing import Dict, Iterator, List, NamedTuple, Optional, Sequence, Tuple

import sm_bag as bag

from .options import DEFAULT_DEPTH, ORDERS, ReplayError, normalize_topic



# --------------------------------------------------------------------------------------------
# QoS and messages of the bag (read with sm_bag)
# --------------------------------------------------------------------------------------------

def rclpy_qos(qos: bag.PlaybackQos):
    """:class:`bag.PlaybackQos` -> rclpy QoSProfile (the policy names are rclpy's, lower case)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy[qos.history.upper()], depth=qos.depth,
                      reliability=ReliabilityPolicy[qos.reliability.upper()],
                      durability=DurabilityPolicy[qos.durability.upper()])


def topic_qos(topic: bag.TopicInfo, args) -> bag.PlaybackQos:
    """The publisher QoS of a replayed topic: its recorded offers and the --qos-* overrides.

    :raises bag.QosError: the recorded offered_qos_profiles are not rosbag2's
    """
    return bag.playback_qos(topic.offers, args.qos_reliability, args.qos_durability,
                            args.qos_history, args.qos_depth, default_depth=DEFAULT_DEPTH)


class PlaybackMessage(NamedTuple):
    topic: str
    time_ns: int        #: on the playback time axis: log time, or publish time with --order publish
    data: bytes



class MessageSource:
    """The messages to replay on the playback time axis, from ``start_ns`` (+ an offset) on.

    ``order='log'``: streamed in log-time order (as ``ros2 bag play``), the bag's time range.
    ``order='publish'``: publish-time order and time axis, loaded into memory (the recorder's
    receive order can differ from the order the messages were sent in across topics; the publish
    time keeps the sender's order).
    """

    def __init__(self, info: bag.BagInfo, topics: Sequence[str], order: str = 'log',
                 check_crcs: bool = True):
        if order not in ORDERS:
            raise ReplayError(f'order must be one of {ORDERS}, got {order!r}')
        self.path, self.topics, self.order = info.path, list(topics), order
        self.check_crcs = check_crcs
        self._messages = None
        #: topic -> messages of the whole bag, as counted before the start (None: not counted)
        self.held: Optional[Dict[str, int]] = None
        if order == 'publish':
            self._messages = [PlaybackMessage(m.topic, m.publish_time_ns, m.data) for m in
                              bag.read(self.path, self.topics, decode=False, order='publish',
                                       check_crcs=check_crcs)]
            self.start_ns = self._messages[0].time_ns if self._messages else None
            self.end_ns = self._messages[-1].time_ns if self._messages else None
        else:
            self.start_ns, self.end_ns = info.start_ns, info.end_ns
            if self.start_ns is None:   # no statistics in the summary
                times = [m.time_ns for m in self._logged()]
                self.start_ns = min(times, default=None)
                self.end_ns = max(times, default=None)

    def _logged(self, start_ns: Optional[int] = None) -> Iterator[PlaybackMessage]:
        for m in bag.read(self.path, self.topics, decode=False, start_ns=start_ns,
                          check_crcs=self.check_crcs):
            yield PlaybackMessage(m.topic, m.log_time_ns, m.data)

    def per_pass(self, offset_ns: int = 0) -> Dict[str, int]:
        """topic -> messages one pass from ``offset_ns`` on plays (every replayed topic a key)."""
        if not offset_ns and self.held is not None:
            return {t: self.held.get(t, 0) for t in self.topics}
        counts = {t: 0 for t in self.topics}
        for m in self.iter(offset_ns):
            counts[m.topic] += 1
        return counts

    def iter(self, offset_ns: int = 0) -> Iterator[PlaybackMessage]:
        first = self.start_ns + offset_ns
        if self._messages is not None:
            return (m for m in self._messages if m.time_ns >= first)
        return self._logged(first if offset_ns else None)


class Selection(NamedTuple):
    outputs: Dict[str, str]     #: bag topic -> published topic, in bag order
    excluded: List[str]         #: bag topics left out (by --exclude, or /clock with --clock)
    notes: List[str]            #: things worth one line on stderr


def _exclude_matcher(patterns: Sequence[str]):
    compiled = []
    for pattern in patterns:
        name = pattern if pattern.startswith('/') else '/' + pattern
        try:
            regex = re.compile(pattern)
        except re.error as exc:
            raise ReplayError(f'--exclude {pattern!r} is neither a topic name nor a regular expression: {exc}') from None
        compiled.append((pattern, name, regex))

    def excludes(topic: str) -> Optional[str]:
        for pattern, name, regex in compiled:
            if normalize_topic(topic) == name or regex.fullmatch(topic):
                return pattern
        return None
    return excludes, [c[0] for c in compiled]


def select_topics(bag_topics: Sequence[str], topics: Optional[Sequence[str]] = None,
                  exclude: Sequence[str] = (), remaps: Sequence[Tuple[str, str]] = (),
                  clock: bool = False) -> Selection:
    """Which bag topics to replay, under which names.

    :param topics: exact (absolute) names; None: all
    :param exclude: exact names or regular expressions matched against the whole name
    :param remaps: (old, new) absolute names
    :param clock: --clock is on: the bag's own /clock is not replayed
    :raises ReplayError: unknown topic in ``topics`` or ``remaps``, two topics onto one name,
        nothing left to replay
    """
    available = list(bag_topics)
    listing = ', '.join(available) or '(none)'
    notes = []
    if topics is not None:
        unknown = [t for t in topics if bag.resolve_topic(t, available) is None]
        if unknown:
            raise ReplayError(f'topic(s) not in the bag: {", ".join(unknown)}; the bag has: {listing}')
        wanted = {bag.resolve_topic(t, available) for t in topics}
        chosen = [t for t in available if t in wanted]
    else:
        chosen = list(available)
    excludes, patterns = _exclude_matcher(exclude)
    used = set()
    kept, excluded = [], []
    for t in chosen:
        pattern = excludes(t)
        if pattern is not None:
            used.add(pattern)
            excluded.append(t)
        elif clock and normalize_topic(t) == '/clock':
            excluded.append(t)
            notes.append('the bag\'s /clock is not replayed: --clock publishes the bag time instead')
        else:
            kept.append(t)
    for pattern in patterns:
        if pattern not in used:
            notes.append(f'--exclude {pattern!r} matches no selected topic')
    mapping = {}
    for old, new in remaps:
        spelled = bag.resolve_topic(old, available)
        if spelled is None:
            raise ReplayError(f'--remap {old}:={new}: {old} is not in the bag; the bag has: {listing}')
        old = spelled
        if old in mapping and mapping[old] != new:
            raise ReplayError(f'--remap {old} given twice ({mapping[old]} and {new})')
        mapping[old] = new
    outputs = {t: mapping.get(t, t) for t in kept}
    seen = {}
    for t, out in outputs.items():
        if out in seen:
            raise ReplayError(f'{seen[out]} and {t} would both be published as {out}')
        seen[out] = t
    if clock and '/clock' in seen:
        raise ReplayError(f'{seen["/clock"]} would be published as /clock, which --clock publishes')
    if not outputs:
        raise ReplayError(f'nothing to replay: every topic is excluded; the bag has: {listing}')
    return Selection(outputs, excluded, notes)


def skip_uninstalled_empty(info: bag.BagInfo, selection: Selection) -> Selection:
    """Leave out topics without messages whose type is not installed, with one note.

    ``ros2 bag record -a`` records such topics (e.g. /events/write_split, rosbag2_interfaces):
    nothing would be published on them, so they are no reason to refuse the bag.
    """
    skipped = []
    for topic in selection.outputs:
        t = info.topics[topic]
        if t.message_count == 0:
            try:
                bag.message_class(t.type_name)
            except bag.BagError:
                skipped.append(topic)
    if not skipped:
        return selection
    labels = ', '.join(f'{t} ({info.topics[t].type_name})' for t in skipped)
    outputs = {t: out for t, out in selection.outputs.items() if t not in skipped}
    if not outputs:
        raise ReplayError(f'nothing to replay: the selected topics have no messages and types that '
                          f'are not installed: {labels}')
    note = f'{len(skipped)} topic(s) without messages skipped, their types are not installed: {labels}'
    return Selection(outputs, selection.excluded + skipped, selection.notes + [note])


def check_types(info: bag.BagInfo, topics: Sequence[str]) -> None:
    """Every replayed topic must be CDR with a ROS 2 schema (or none) whose Python type is installed.

    :raises ReplayError: one line naming every topic that cannot be replayed
    """
    problems = []
    for topic in topics:
        t = info.topics[topic]
        if t.message_encoding != bag.SERIALIZATION_FORMAT:
            problems.append(f'{topic}: message encoding {t.message_encoding!r}, not cdr')
            continue
        if t.schema_encoding not in bag.SCHEMA_ENCODINGS:
            problems.append(f'{topic}: schema encoding {t.schema_encoding!r}, not one of '
                            f'{", ".join(e for e in bag.SCHEMA_ENCODINGS if e)}')
            continue
        try:
            bag.message_class(t.type_name)
        except bag.BagError as exc:
            problems.append(f'{topic} ({t.type_name}): {exc}')
    if problems:
        raise ReplayError(f'cannot replay {len(problems)} topic(s) (exclude them with --exclude, or install '
                          f'their message package): ' + '; '.join(problems))
