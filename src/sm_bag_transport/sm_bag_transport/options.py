"""``sm_replay``'s command line: its options, their parsing and the errors of its input."""

import argparse
import math
from typing import Sequence, Tuple

import sm_bag as bag
from sm_bag.cli import checks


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
#: Longest single sleep, s: keys, signals and clock ticks are looked at least this often.
MAX_IDLE = 0.1
#: Progress refresh on a TTY, and line period when stderr is not a TTY, s.
PROGRESS_PERIOD_TTY = 0.1
PROGRESS_PERIOD_LOG = 5.0
_NS = 1_000_000_000
#: Message orders of playback: by log time (as recorded) or by the senders' publish time.
ORDERS = ('log', 'publish')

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


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    """Parse ``sm_replay`` arguments (without ROS arguments); exits 2 on bad syntax."""
    return build_parser().parse_args(list(argv))
