"""``sm_replay``: republish a recorded MCAP bag (rosbag2 layout) into a live ROS 2 graph.

Our stand-in for ``ros2 bag play`` (not on PyPI). It plays our own bags (``sm_record``,
``sm_paper --engine graph``) and any rosbag2 MCAP bag whose channels are CDR with ``ros2msg``
schemas: a bag directory or a bare ``.mcap`` file.

Messages go out as the recorded CDR bytes (``Publisher.publish(bytes)``), so any type whose Python
package is installed replays without being decoded. The QoS of each topic is rebuilt from the
channel's ``offered_qos_profiles``: the reliability and durability the recorded publishers agreed
on (reliable / volatile when they disagree or the bag says nothing), keep_last with the largest
valid offered depth (discovered endpoints report history 'unknown' and depth 0: then
``DEFAULT_DEPTH``); :func:`sm_bag.playback_qos` does it. Deadline, lifespan and
liveliness are not replayed. ``--qos-*`` override.

Timing: message i goes out at ``wall_start + (t_i - t_start) / rate``, t the log time; pausing
freezes the bag clock, a step jumps it to the stepped message. Flow control for lock-step
consumers: ``--wait-for-subscribers``, ``--wait-acked`` and ``--wait-reply TOPIC:REPLY`` (one
REPLY message per TOPIC message, e.g. the supervisor's path_speed per joint_speed_saturated).

Pure helpers (argument and remap parsing, topic selection, the playback clock, key parsing,
progress text) import no rclpy; :class:`Player` is the ROS part. The bag's topics, QoS and raw
messages come from :mod:`sm_bag` (``bag_info``, ``playback_qos``,
``read(..., decode=False)``).
"""

import argparse
import errno
import math
import os
import re
import select
import signal
import sys
import threading
import time
from typing import Dict, Iterator, List, NamedTuple, Optional, Sequence, Tuple

import sm_bag as bag
from sm_bag.cli import checks
from sm_runtime.dds_profile import use_fastdds_profile

PROG = 'sm_replay'
#: keep_last depth when the bag offers none that is valid (discovery reports depth 0).
DEFAULT_DEPTH = bag.qos.DEFAULT_PLAYBACK_DEPTH
#: --clock without a value: /clock messages per second of wall time (ros2 bag play's default).
DEFAULT_CLOCK_HZ = 40.0
#: Default for every wait of the flow control (subscribers, acknowledgements, replies), s.
DEFAULT_TIMEOUT = 30.0
#: After a wait for a match: let the other side match us too (DDS matching is one-sided: our
#: writer seeing their reader does not mean their reader sees our writer, and a volatile reader
#: drops what arrives before it does).
MATCH_SETTLE = 0.3
#: At the end or on a stop: how long reliable subscribers get to acknowledge what was sent, s.
FINAL_ACK_TIMEOUT = 2.0
#: Seconds rclpy may take to shut down; then the process just exits (rare hang, see notes).
SHUTDOWN_TIMEOUT = 5.0
#: Longest single sleep, s: keys, signals and clock ticks are looked at least this often.
MAX_IDLE = 0.1
#: Progress refresh on a TTY, and line period when stderr is not a TTY, s.
PROGRESS_PERIOD_TTY = 0.1
PROGRESS_PERIOD_LOG = 5.0
_NS = 1_000_000_000

EXIT_OK, EXIT_FAILURE, EXIT_USAGE = 0, 1, 2


class ReplayError(ValueError):
    """Bad input: options that do not fit the bag, unknown types or topics. Exit code 2."""


class ReplayTimeout(RuntimeError):
    """A flow-control wait (subscribers, acknowledgements, replies) ran out. Exit code 1."""


# --------------------------------------------------------------------------------------------
# Arguments
# --------------------------------------------------------------------------------------------

def normalize_topic(name: str) -> str:
    """Bag and player topic names are absolute: 'joint_states' -> '/joint_states'."""
    name = name.strip()
    if not name or name == '/':
        raise argparse.ArgumentTypeError(f'empty topic name {name!r}')
    return name if name.startswith('/') else '/' + name


def parse_remap(spec: str) -> Tuple[str, str]:
    """'old:=new' -> ('/old', '/new') (both made absolute)."""
    old, sep, new = spec.partition(':=')
    if not sep or not old.strip() or not new.strip():
        raise argparse.ArgumentTypeError(f'expected OLD:=NEW, got {spec!r}')
    return normalize_topic(old), normalize_topic(new)


def parse_wait_reply(spec: str) -> Tuple[str, str]:
    """'TOPIC:REPLY' -> ('/TOPIC', '/REPLY')."""
    topic, sep, reply = spec.rpartition(':')
    if not sep or not topic.strip() or not reply.strip() or reply.startswith('='):
        raise argparse.ArgumentTypeError(f'expected TOPIC:REPLY, got {spec!r}')
    return normalize_topic(topic), normalize_topic(reply)


def _finite_float(text: str, *, allow_zero: bool) -> float:
    """argparse type: a finite number > 0 (or >= 0 with ``allow_zero``)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not math.isfinite(value) or value < 0.0 or (value == 0.0 and not allow_zero):
        wanted = 'a finite number >= 0' if allow_zero else 'a positive finite number'
        raise argparse.ArgumentTypeError(f'must be {wanted}, got {text!r}')
    return value


def _positive_float(text: str) -> float:
    return _finite_float(text, allow_zero=False)


def _non_negative_float(text: str) -> float:
    return _finite_float(text, allow_zero=True)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not an integer: {text!r}') from None
    if value < 1:
        raise argparse.ArgumentTypeError(f'must be at least 1, got {text!r}')
    return value


CONTROL_HELP = ('keys (one per byte, no Enter needed on a TTY): space or Enter pause/resume, '
                's step one message while paused, q stop')

DESCRIPTION = """\
Republish a recorded rosbag2 bag (a bag directory: MCAP or sqlite3, chunk-, file- or
message-compressed, metadata version 4-9; or a bare .mcap or .db3 file) into the live ROS 2 graph, each message as its recorded CDR bytes, with the QoS it was recorded with.
Stop with Ctrl-C or SIGTERM: the message in progress is sent whole, nothing after it; exit 0.
"""

EPILOG = f"""\
topic selection:
  --topics, --remap, --wait-reply and --exclude names match the bag's topics with or without the
  leading / (bags written by other tools may store 'joint_states'); a name the bag does not have
  is an error. Topics without messages whose type is not installed (e.g. /events/write_split
  of ros2 bag record -a) are skipped with one note. --exclude takes exact names or Python regular expressions matched against
  the WHOLE name (re.fullmatch): --exclude /clock --exclude '/joint_.*'. --remap renames a bag
  topic on the way out: --remap /joint_states:=/robot1/joint_states (repeatable).

timing:
  Message i is sent at start + (t_i - t_first) / rate, t the bag's log time. --start-offset skips
  the first SECONDS of the bag (also on every --loop pass). With --clock, /clock carries the bag
  time (paused with the playback, jumping on steps and back at each loop) and a /clock topic in
  the bag is not replayed.

QoS:
  Per topic, from the recorded offered_qos_profiles: reliability and durability as the recorded
  publishers agreed (else reliable / volatile), keep_last with the largest valid recorded depth
  (else {DEFAULT_DEPTH}); keep_all if every offer was keep_all. Deadline, lifespan and liveliness
  are not replayed. --qos-* override for every topic.

flow control (lock-step consumers that must not miss a message):
  --wait-for-subscribers N   start only when every replayed topic has N matched subscribers
                             (then {MATCH_SETTLE:g} s more, for their side of the match)
  --wait-acked               after each message, wait until every reliable subscriber acked it
  --wait-reply TOPIC:REPLY   one REPLY per TOPIC message: before each TOPIC message after the
                             first (and at the end) wait until REPLY got one message per TOPIC
                             message sent. REPLY's type comes from the bag or from its publisher
                             in the graph. Example (supervisor): --wait-reply
                             /joint_speed_saturated:/path_speed
  Every wait ends after --timeout seconds with an error (exit 1).

controls (--control):
  auto (default): stdin if it is a TTY; stdin: read stdin even if it is a pipe; none; or the
  path of a FIFO (mkfifo), opened read-write so writers may come and go. {CONTROL_HELP}.
  --start-paused needs a control input.

counts:
  Before the start, the messages of every replayed topic are counted as read and compared with
  what the bag says it holds (metadata.yaml, the MCAP summary statistics): a topic short of its
  count is one error line naming the topic, both counts and the storage (exit 1); --allow-short
  plays what is there with one warning line. The last line says how many of how many messages
  were published.

exit codes: 0 done or stopped by a signal or 'q'; 1 a flow-control wait timed out, or the bag
  holds fewer messages than it says (without --allow-short); 2 bad arguments or a bad bag
  (missing, not MCAP, truncated, unknown topic or type).
ROS arguments go after --ros-args (e.g. --ros-args --log-level warn).
"""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG, description=DESCRIPTION, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('bag', metavar='BAG', help='bag directory (with metadata.yaml or *.mcap) or a .mcap file')
    checks.add_ignore_crc(parser)
    parser.add_argument('--allow-short', action='store_true', help=checks.ALLOW_SHORT_HELP)
    sel = parser.add_argument_group('topics')
    sel.add_argument('--topics', nargs='+', type=normalize_topic, metavar='TOPIC',
                     help='replay only these topics (exact names; default: all)')
    sel.add_argument('--exclude', action='append', default=[], metavar='NAME_OR_REGEX',
                     help='do not replay topics with this exact name or whose whole name matches '
                          'this regular expression (repeatable)')
    sel.add_argument('--remap', action='append', type=parse_remap, default=[], metavar='OLD:=NEW',
                     help='publish bag topic OLD as NEW (repeatable)')
    timing = parser.add_argument_group('timing')
    timing.add_argument('--rate', '-r', type=_positive_float, default=1.0, metavar='FACTOR',
                        help='playback speed factor, > 0 (default 1.0; 2 = twice as fast)')
    timing.add_argument('--loop', '-l', action='store_true',
                        help='play the bag again and again until stopped')
    timing.add_argument('--start-offset', type=_non_negative_float, default=0.0, metavar='SECONDS',
                        help='start this many seconds (bag time) after the first message')
    timing.add_argument('--clock', nargs='?', const=DEFAULT_CLOCK_HZ, default=None, type=_positive_float,
                        metavar='HZ', help='publish /clock with the bag time, HZ times per wall-clock second '
                                           f'(default {DEFAULT_CLOCK_HZ:g} when given without a value)')
    timing.add_argument('--order', choices=ORDERS, default='log',
                        help="'log' (default, as ros2 bag play): the recorder's receive order and log time; "
                             "'publish': the senders' order and publish time (use it for lock-step data, "
                             'whose receive order across topics can differ from the send order)')
    timing.add_argument('--start-paused', action='store_true',
                        help='start paused (needs a control input, see --control)')
    qos = parser.add_argument_group('QoS overrides (all replayed topics)')
    qos.add_argument('--qos-reliability', choices=('reliable', 'best_effort'),
                     help='instead of the recorded reliability')
    qos.add_argument('--qos-durability', choices=('volatile', 'transient_local'),
                     help='instead of the recorded durability')
    qos.add_argument('--qos-history', choices=('keep_last', 'keep_all'),
                     help='instead of the recorded history')
    qos.add_argument('--qos-depth', type=_positive_int, metavar='N',
                     help=f'keep_last depth instead of the recorded one (default {DEFAULT_DEPTH} if none)')
    flow = parser.add_argument_group('flow control')
    flow.add_argument('--wait-for-subscribers', type=_positive_int, default=0, metavar='N',
                      help='before the first message, wait until every replayed topic has N matched subscribers')
    flow.add_argument('--wait-acked', action='store_true',
                      help='after each message, wait until its reliable subscribers acknowledged it')
    flow.add_argument('--wait-reply', type=parse_wait_reply, metavar='TOPIC:REPLY',
                      help='lock-step: one message on REPLY (a live topic) per TOPIC message replayed')
    flow.add_argument('--timeout', type=_positive_float, default=DEFAULT_TIMEOUT, metavar='SECONDS',
                      help=f'limit of every flow-control wait (default {DEFAULT_TIMEOUT:g})')
    ui = parser.add_argument_group('terminal')
    ui.add_argument('--control', default='auto', metavar='auto|stdin|none|FIFO',
                    help='where pause/step keys come from (default auto: stdin if a TTY). ' + CONTROL_HELP)
    ui.add_argument('--quiet', '-q', action='store_true', help='no progress line and no summary')
    return parser


def split_ros_args(argv: Sequence[str]) -> Tuple[List[str], List[str]]:
    """(our arguments, ROS arguments): the ROS ones are each ``--ros-args ... [--]`` block.

    Only those go to rclpy: rcl would read a bare ``old:=new`` (our --remap value) as a remap rule.
    """
    ours, ros, inside = [], [], False
    for arg in argv:
        if arg == '--ros-args':
            inside = True
            ros.append(arg)
        elif inside and arg == '--':
            inside = False
        else:
            (ros if inside else ours).append(arg)
    return ours, ros


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    """Parse ``sm_replay`` arguments (without ROS arguments); exits 2 on bad syntax."""
    return build_parser().parse_args(list(argv))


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


ORDERS = ('log', 'publish')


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


# --------------------------------------------------------------------------------------------
# Playback clock, keys, progress (pure: wall time is passed in)
# --------------------------------------------------------------------------------------------

def schedule(log_times_ns: Sequence[int], rate: float, start_ns: int) -> List[float]:
    """Wall-clock offsets (s after the start) at which each message is due: (t - start) / rate."""
    return [(t - start_ns) / _NS / rate for t in log_times_ns]


class PlaybackClock:
    """Maps bag time (ns) to wall time (s, monotonic) and back; pause, hold, resume and jumps.

    Running: ``bag(w) = anchor_bag + (w - anchor_wall) * rate``. Frozen while paused (by the
    user) or held (a flow-control wait): the bag time stands still and resumes from there.
    """

    def __init__(self, start_ns: int, rate: float, wall: float, paused: bool = False):
        self.rate = float(rate)
        self.anchor_bag = int(start_ns)
        self.anchor_wall = float(wall)
        self.paused = bool(paused)
        self.held = False

    @property
    def frozen(self) -> bool:
        return self.paused or self.held

    def bag_time(self, wall: float) -> int:
        """Bag time (ns) at wall time ``wall``."""
        if self.frozen:
            return self.anchor_bag
        return self.anchor_bag + int(round((wall - self.anchor_wall) * self.rate * _NS))

    def due(self, t_ns: int) -> float:
        """Wall time at which bag time ``t_ns`` is reached (inf while frozen)."""
        if self.frozen:
            return float('inf')
        return self.anchor_wall + (t_ns - self.anchor_bag) / _NS / self.rate

    def _set(self, wall: float, paused: bool, held: bool) -> None:
        if not self.frozen and (paused or held):
            self.anchor_bag = self.bag_time(wall)
        if self.frozen and not (paused or held):
            self.anchor_wall = wall
        self.paused, self.held = paused, held

    def pause(self, wall: float) -> None:
        self._set(wall, True, self.held)

    def resume(self, wall: float) -> None:
        self._set(wall, False, self.held)

    def toggle(self, wall: float) -> None:
        self._set(wall, not self.paused, self.held)

    def hold(self, wall: float) -> None:
        self._set(wall, self.paused, True)

    def release(self, wall: float) -> None:
        self._set(wall, self.paused, False)

    def jump(self, t_ns: int, wall: float) -> None:
        """Bag time is ``t_ns`` now (a step while paused, a new loop)."""
        self.anchor_bag = int(t_ns)
        self.anchor_wall = wall


TOGGLE, STEP, QUIT = 'toggle', 'step', 'quit'
_KEYS = {b' ': TOGGLE, b'\n': TOGGLE, b'\r': TOGGLE, b'p': TOGGLE, b's': STEP, b'S': STEP,
         b'q': QUIT, b'Q': QUIT}


def parse_keys(data: bytes) -> List[str]:
    """Control bytes -> commands (TOGGLE, STEP, QUIT); other bytes are ignored."""
    return [_KEYS[data[i:i + 1]] for i in range(len(data)) if data[i:i + 1] in _KEYS]


def progress_text(state: str, t_ns: int, start_ns: int, end_ns: Optional[int], sent: int,
                  total: Optional[int], rate: float, loop: int = 0) -> str:
    """One progress line: state, bag time since start / duration, messages sent / total, rate."""
    elapsed = max(0, t_ns - start_ns) / _NS
    parts = [f'[{state:<7}]']
    if end_ns is not None and end_ns > start_ns:
        duration = (end_ns - start_ns) / _NS
        parts.append(f'bag time {elapsed:9.3f} / {duration:.3f} s ({min(100.0, 100.0 * elapsed / duration):5.1f} %)')
    else:
        parts.append(f'bag time {elapsed:9.3f} s')
    parts.append(f'msgs {sent}' + (f' / {total}' if total is not None else ''))
    parts.append(f'rate {rate:g}x')
    if loop:
        parts.append(f'loop {loop + 1}')
    return '  '.join(parts)


# --------------------------------------------------------------------------------------------
# Control input
# --------------------------------------------------------------------------------------------

class ControlInput:
    """Keys from stdin (a TTY in cbreak mode, or a pipe) or a FIFO; ``fd`` None: no controls."""

    def __init__(self, spec: str):
        self.fd = None
        self._restore = None
        self._own_fd = False
        self.source = None
        if spec == 'none':
            return
        if spec in ('auto', 'stdin'):
            try:
                fd = sys.stdin.fileno()
            except (AttributeError, ValueError, OSError):
                if spec == 'stdin':
                    raise ReplayError('--control stdin: there is no stdin') from None
                return
            tty_in = os.isatty(fd)
            if spec == 'auto' and not tty_in:
                return
            self.fd = fd
            self.source = 'terminal' if tty_in else 'stdin'
            if tty_in:
                import termios
                import tty
                try:
                    self._restore = termios.tcgetattr(fd)
                    tty.setcbreak(fd)
                except termios.error:
                    self._restore = None
            return
        import stat
        try:
            if not stat.S_ISFIFO(os.stat(spec).st_mode):
                raise ReplayError(f'--control {spec}: not a FIFO (create one with mkfifo), nor auto|stdin|none')
            # Read-write: the FIFO always has a writer (us), so a writer closing is no EOF.
            self.fd = os.open(spec, os.O_RDWR | os.O_NONBLOCK)
        except OSError as exc:
            raise ReplayError(f'--control {spec}: {exc.strerror}') from None
        self._own_fd = True
        self.source = f'FIFO {spec}'

    def read(self) -> List[str]:
        """Commands available now (never blocks)."""
        if self.fd is None:
            return []
        commands = []
        while True:
            try:
                ready, _, _ = select.select([self.fd], [], [], 0)
            except (OSError, ValueError):
                self.fd = None
                return commands
            if not ready:
                return commands
            try:
                data = os.read(self.fd, 256)
            except BlockingIOError:
                return commands
            except OSError:
                data = b''
            if not data:   # EOF of a pipe: no more controls, playback goes on
                self.close()
                return commands
            commands += parse_keys(data)

    def close(self):
        if self._restore is not None:
            import termios
            try:
                termios.tcsetattr(self.fd, termios.TCSADRAIN, self._restore)
            except termios.error:
                pass
            self._restore = None
        if self._own_fd and self.fd is not None:
            os.close(self.fd)
        self.fd = None


# --------------------------------------------------------------------------------------------
# The player (rclpy)
# --------------------------------------------------------------------------------------------

class _Stopped(Exception):
    """A signal or 'q' asked to stop: leave the loop, no error."""


class Player:
    """Publishes a bag's raw messages on schedule. All waits poll signals, keys and /clock.

    :param args: the parsed arguments
    :param info: :func:`bag.bag_info`'s result
    :param selection: :func:`select_topics`' result
    :param stop_fd: read end of the signal wakeup pipe
    """

    def __init__(self, args, info: bag.BagInfo, source: MessageSource, selection: Selection, context, stop, stop_fd,
                 controls):
        from rclpy.event_handler import SubscriptionEventCallbacks
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        self.args = args
        self.info = info
        self.source = source
        self.selection = selection
        self.stop = stop
        self.stop_fd = stop_fd
        self.controls = controls
        self.node = Node('sm_replay', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.publishers = {}
        self.qos = {}
        for topic, out in selection.outputs.items():
            t = info.topics[topic]
            self.qos[topic] = topic_qos(t, args)
            msg_type = bag.message_class(t.type_name)
            self.publishers[topic] = self.node.create_publisher(msg_type, out, rclpy_qos(self.qos[topic]))
        self.clock_pub = None
        if args.clock:
            from rosgraph_msgs.msg import Clock
            self._clock_cls = Clock
            self.clock_pub = self.node.create_publisher(
                Clock, '/clock', QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                                            reliability=ReliabilityPolicy.RELIABLE,
                                            durability=DurabilityPolicy.VOLATILE))
        self.reply_trigger = self.reply_sub = None
        self.replies = 0
        self.reply_matched = 0
        self.triggers_sent = 0
        if args.wait_reply:
            self.reply_trigger, reply_topic = args.wait_reply
            reply_type = self._reply_type(reply_topic)
            events = SubscriptionEventCallbacks(matched=self._on_reply_matched)
            self.reply_sub = self.node.create_subscription(
                bag.message_class(reply_type), reply_topic, self._on_reply,
                QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.VOLATILE), raw=True, event_callbacks=events)
        self.sent = 0
        self.last_time_ns = None
        self._clock_limit = source.start_ns + int(round(args.start_offset * _NS))
        self.sent_by_topic = {t: 0 for t in self.publishers}
        offset_ns = int(round(args.start_offset * _NS))
        #: topic -> messages of one pass, counted as read (what "N of M" in the last line compares with)
        self.expected = source.per_pass(offset_ns)
        self.total = sum(self.expected.values())
        self.loop_index = 0
        self.start_ns = source.start_ns
        self.clock = PlaybackClock(self.start_ns, args.rate, time.monotonic(), paused=args.start_paused)
        self.step_requests = 0
        self.tty = sys.stderr.isatty()
        self._progress_period = PROGRESS_PERIOD_TTY if self.tty else PROGRESS_PERIOD_LOG
        self._next_progress = 0.0
        self._next_clock = 0.0
        self._progress_shown = False
        self.state = 'paused' if args.start_paused else 'playing'
        self.failed = False
        self.short = False

    # -- replies ---------------------------------------------------------------------------
    def _reply_type(self, topic):
        known = self.info.topics.get(self.info.resolve(topic) or topic)
        if known is not None and known.type_name:
            return known.type_name
        deadline = time.monotonic() + self.args.timeout
        self.state = 'waiting'
        while True:
            types = {i.topic_type for i in self.node.get_publishers_info_by_topic(topic)}
            if len(types) == 1:
                return types.pop()
            if len(types) > 1:
                raise ReplayError(f'--wait-reply: {topic} has publishers of several types: {sorted(types)}')
            if time.monotonic() > deadline:
                raise ReplayTimeout(f'--wait-reply: no publisher of {topic} appeared within {self.args.timeout:g} s '
                                    '(its type is taken from it)')
            self._idle(time.monotonic() + 0.05, spin=True)

    def _on_reply(self, _data):
        self.replies += 1

    def _on_reply_matched(self, status):
        self.reply_matched = status.current_count

    # -- waiting -----------------------------------------------------------------------------
    def _poll(self, now):
        """Signals, keys, /clock and the progress line."""
        if self.stop:
            raise _Stopped()
        for command in self.controls.read():
            if command == QUIT:
                self.stop.append('q')
                raise _Stopped()
            if command == TOGGLE:
                self.clock.toggle(now)
                self.state = 'paused' if self.clock.paused else 'playing'
            elif command == STEP:
                if self.clock.paused:
                    self.step_requests += 1
        if self.clock_pub is not None and now >= self._next_clock:
            # Never ahead of the message not yet sent: a sim-time node sees no time it has no data for.
            self.publish_clock(min(self.clock.bag_time(now), self._clock_limit))
            self._next_clock = now + 1.0 / self.args.clock
        if now >= self._next_progress:
            self.show_progress(now)
            self._next_progress = now + self._progress_period

    def _idle(self, until, spin=False):
        """Sleep until ``until`` (wall), at most MAX_IDLE, waking for signals, keys and /clock."""
        now = time.monotonic()
        wake = min(until, now + MAX_IDLE)
        if self.clock_pub is not None:
            wake = min(wake, self._next_clock)
        timeout = max(0.0, wake - now)
        if spin:
            self.executor.spin_once(timeout_sec=min(timeout, 0.005))
            return
        fds = [self.stop_fd] + ([self.controls.fd] if self.controls.fd is not None else [])
        try:
            select.select(fds, [], [], timeout)
        except InterruptedError:
            pass
        except OSError as exc:
            if exc.errno != errno.EINTR:
                raise
        _drain(self.stop_fd)

    def wait_for(self, condition, what, spin=True):
        """Wait (spinning) until ``condition()``; the bag clock stands still meanwhile."""
        if condition():
            return
        deadline = time.monotonic() + self.args.timeout
        self.state = 'waiting'
        self.clock.hold(time.monotonic())
        try:
            while not condition():
                now = time.monotonic()
                self._poll(now)
                if now > deadline:
                    raise ReplayTimeout(f'{what} within {self.args.timeout:g} s (--timeout)')
                self._idle(now + 0.005, spin=spin)
        finally:
            self.clock.release(time.monotonic())
            self.state = 'paused' if self.clock.paused else 'playing'

    def wait_until_due(self, t_ns):
        """Return when message time ``t_ns`` is due (or a step releases it while paused)."""
        self._clock_limit = t_ns
        while True:
            now = time.monotonic()
            self._poll(now)
            if self.clock.paused:
                if self.step_requests:
                    self.step_requests -= 1
                    self.clock.jump(t_ns, now)
                    if self.clock_pub is not None:
                        self.publish_clock(t_ns)
                    return
                self._idle(now + MAX_IDLE, spin=self.reply_sub is not None)
                continue
            due = self.clock.due(t_ns)
            if now >= due:
                return
            self._idle(due, spin=self.reply_sub is not None)

    # -- output ------------------------------------------------------------------------------
    def publish_clock(self, t_ns):
        msg = self._clock_cls()
        msg.clock.sec, msg.clock.nanosec = divmod(int(t_ns), _NS)
        self.clock_pub.publish(msg)

    def show_progress(self, now):
        if self.args.quiet:
            return
        t_ns = self.clock.bag_time(now)
        if self.source.end_ns is not None:
            t_ns = min(t_ns, self.source.end_ns)
        text = progress_text(self.state, t_ns, self.start_ns, self.source.end_ns,
                             self.sent, self.total, self.args.rate, self.loop_index)
        if self.tty:
            sys.stderr.write('\r' + text + '\x1b[K')
        else:
            sys.stderr.write(text + '\n')
        sys.stderr.flush()
        self._progress_shown = True

    def wait_for_start(self):
        n = self.args.wait_for_subscribers
        if n:
            # Only topics with messages: nobody need listen to an empty one (/parameter_events).
            waited = [p for t, p in self.publishers.items() if self.info.topics[t].message_count != 0]

            def matched():
                return all(p.get_subscription_count() >= n for p in waited)
            self.wait_for(matched, f'not every replayed topic had {n} subscriber(s) '
                                   f'({", ".join(f"{p.topic_name}: {p.get_subscription_count()}" for p in waited)})')
        if self.reply_sub is not None:
            topic = self.reply_sub.topic_name
            self.wait_for(lambda: self.reply_matched >= 1, f'--wait-reply: no publisher of {topic} matched')
        if n or self.reply_sub is not None:
            settle = time.monotonic() + MATCH_SETTLE
            self.wait_for(lambda: time.monotonic() >= settle, 'settling')

    def play_once(self):
        offset_ns = int(round(self.args.start_offset * _NS))
        for m in self.source.iter(offset_ns):
            self.wait_until_due(m.time_ns)
            if m.topic == self.reply_trigger:
                if self.triggers_sent:
                    sent = self.triggers_sent
                    self.wait_for(lambda: self.replies >= sent,
                                  f'--wait-reply: {self.replies} replies for {sent} messages on {m.topic}')
                self.triggers_sent += 1
            publisher = self.publishers[m.topic]
            publisher.publish(m.data)
            self.last_time_ns = m.time_ns
            self.sent += 1
            self.sent_by_topic[m.topic] += 1
            if self.args.wait_acked:
                self._wait_acked(publisher, self.args.timeout)

    def _wait_acked(self, publisher, timeout):
        from rclpy.duration import Duration
        if self.qos_of(publisher).reliability != 'reliable':
            return
        if not publisher.wait_for_all_acked(Duration(nanoseconds=int(timeout * _NS))):
            raise ReplayTimeout(f'--wait-acked: subscribers of {publisher.topic_name} did not acknowledge '
                                f'within {timeout:g} s (--timeout)')

    def qos_of(self, publisher):
        for topic, p in self.publishers.items():
            if p is publisher:
                return self.qos[topic]
        raise KeyError(publisher)

    def run(self):
        """Play (and loop); returns normally at the end or on a stop request."""
        offset_ns = int(round(self.args.start_offset * _NS))
        try:
            self.wait_for_start()
            self.clock.jump(self.start_ns + offset_ns, time.monotonic())
            if self.clock_pub is not None:
                self.publish_clock(self.start_ns + offset_ns)
            while True:
                self.play_once()
                if not self.args.loop:
                    break
                self.loop_index += 1
                self.clock.jump(self.start_ns + offset_ns, time.monotonic())
            if self.reply_sub is not None and self.triggers_sent:
                sent = self.triggers_sent
                self.wait_for(lambda: self.replies >= sent,
                              f'--wait-reply: {self.replies} replies for {sent} messages on {self.reply_trigger}')
        except _Stopped:
            pass
        except ReplayTimeout:
            self.failed = True      # the error line says what happened, no "done" line
            raise
        finally:
            self.finish()

    def finish(self):
        """Give reliable subscribers a moment to acknowledge what was sent, end the progress line."""
        from rclpy.duration import Duration
        if self.clock_pub is not None and self.last_time_ns is not None:
            self.publish_clock(self.last_time_ns)   # sim time ends at the last message
        deadline = time.monotonic() + FINAL_ACK_TIMEOUT
        unacked = []
        for topic, publisher in self.publishers.items():
            if self.qos[topic].reliability == 'reliable' and self.sent_by_topic[topic]:
                left = max(0.0, deadline - time.monotonic())
                if not publisher.wait_for_all_acked(Duration(nanoseconds=int(left * _NS))):
                    unacked.append(publisher.topic_name)
        if unacked:  # reported, never silent: a subscriber may not have everything
            sys.stderr.write(f'{PROG}: warning: subscribers of {", ".join(unacked)} had not acknowledged the last '
                             f'messages {FINAL_ACK_TIMEOUT:g} s after the end\n')
        if not self.args.quiet and not self.failed:
            if self._progress_shown and self.tty:
                self.show_progress(time.monotonic())
                sys.stderr.write('\n')
            passes = self.loop_index + 1
            per_topic = ', '.join(f'{self.selection.outputs[t]}: {n} of {self.expected[t] * passes}'
                                  for t, n in self.sent_by_topic.items())
            how = 'stopped' if self.stop else 'done'
            loops = f', {passes} passes' if self.args.loop else ''
            sys.stderr.write(f'{PROG}: {how}: published {self.sent} of {self.total * passes} messages{loops} '
                             f'({per_topic})\n')
            sys.stderr.flush()
        if not self.stop and not self.failed and \
                any(n != self.expected[t] * (self.loop_index + 1) for t, n in self.sent_by_topic.items()):
            self.short = True   # read fewer (or more) than counted before the start: never silent
            short = ', '.join(f'{t}: {n} of {self.expected[t] * (self.loop_index + 1)}'
                              for t, n in self.sent_by_topic.items())
            sys.stderr.write(f'{PROG}: error: bag {self.info.path}: the messages read while playing differ '
                             f'from those counted before the start ({short})\n')

    def close(self):
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


def _drain(fd):
    try:
        while os.read(fd, 512):
            pass
    except (BlockingIOError, OSError):
        pass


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


def main(argv=None) -> int:
    """Entry point of ``sm_replay``; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ours, ros_args = split_ros_args(argv)
    args = parse_args(ours)

    def fail(message, code):
        print(f'{PROG}: error: {message}', file=sys.stderr, flush=True)
        return code

    controls = None
    try:
        # Every chunk, also of topics not replayed: a damaged bag is refused before anything is sent.
        if not checks.check(PROG, args.bag, args.ignore_crc):
            return EXIT_USAGE
        info = bag.bag_info(args.bag)
        selection = select_topics(list(info.topics), args.topics, args.exclude, args.remap, bool(args.clock))
        selection = skip_uninstalled_empty(info, selection)
        check_types(info, list(selection.outputs))
        for topic in selection.outputs:
            topic_qos(info.topics[topic], args)     # a recorded QoS text that is not rosbag2's
        if args.wait_reply:
            trigger = bag.resolve_topic(args.wait_reply[0], selection.outputs)
            if trigger is None:
                raise ReplayError(f'--wait-reply: {args.wait_reply[0]} is not a replayed topic '
                                  f'(replayed: {", ".join(selection.outputs)})')
            args.wait_reply = (trigger, args.wait_reply[1])
        source = MessageSource(info, list(selection.outputs), args.order,
                               check_crcs=not args.ignore_crc)
        if source.start_ns is None:
            raise ReplayError(f'bag {args.bag} has no message on the replayed topics')
        # What the bag holds against what it says it holds: a shortfall is refused (exit 1) unless --allow-short.
        held = bag.count_messages(args.bag, list(selection.outputs), check_crcs=not args.ignore_crc)
        if not checks.check_counts(PROG, args.bag, held, list(selection.outputs), args.allow_short):
            return EXIT_FAILURE
        source.held = held
        if source.end_ns is not None and args.start_offset and \
                source.start_ns + args.start_offset * _NS > source.end_ns:
            raise ReplayError(f'--start-offset {args.start_offset:g} s is past the end of the bag '
                              f'({(source.end_ns - source.start_ns) / _NS:.3f} s long)')
        controls = ControlInput(args.control)
        if args.start_paused and controls.fd is None:
            raise ReplayError('--start-paused needs a control input: a TTY on stdin, --control stdin or --control FIFO')
    except (bag.BagError, ReplayError) as exc:
        if controls is not None:
            controls.close()
        return fail(exc, EXIT_USAGE)
    except OSError as exc:
        return fail(f'{args.bag}: {exc.strerror or exc}', EXIT_USAGE)
    if not args.quiet:
        for note in selection.notes:
            print(f'{PROG}: note: {note}', file=sys.stderr)
        if controls.fd is not None:
            print(f'{PROG}: controls from {controls.source}: {CONTROL_HELP}', file=sys.stderr, flush=True)
    return _run(ros_args, args, info, source, selection, controls, fail)


def _run(ros_args, args, info, source, selection, controls, fail):
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    stop = []
    read_fd, write_fd = os.pipe()
    os.set_blocking(read_fd, False)
    os.set_blocking(write_fd, False)

    def request_stop(signum, _frame):
        stop.append(signum)

    # Our own handlers: a flag polled between messages, and a wakeup pipe that ends any sleep.
    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    old_wakeup = signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
    context = rclpy.Context()
    use_fastdds_profile()  # prompt repairs and acknowledgements (sm_runtime.dds_profile)
    rclpy.init(args=[PROG] + ros_args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    player = None
    code = EXIT_OK
    try:
        player = Player(args, info, source, selection, context, stop, read_fd, controls)
        player.run()
        if player.short:
            code = EXIT_FAILURE
    except (bag.BagError, ReplayError) as exc:
        code = fail(exc, EXIT_USAGE)
    except ReplayTimeout as exc:
        code = fail(exc, EXIT_FAILURE)
    except ExternalShutdownException:
        pass
    finally:
        controls.close()
        watchdog = threading.Timer(SHUTDOWN_TIMEOUT, os._exit, args=(code,))
        watchdog.daemon = True
        watchdog.start()
        if player is not None:
            player.close()
        rclpy.try_shutdown(context=context)
        watchdog.cancel()
        signal.set_wakeup_fd(old_wakeup)
        for s, handler in previous.items():
            signal.signal(s, handler)
        os.close(read_fd)
        os.close(write_fd)
    return code


if __name__ == '__main__':
    sys.exit(main())
