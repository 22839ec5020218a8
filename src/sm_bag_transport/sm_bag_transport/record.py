"""``sm_record``: record ROS 2 topics into an MCAP bag as Jazzy's ``ros2 bag record`` writes it.

Usage::

    sm_record --output BAG_DIR [--topic NAME[:TYPE][,NAME[:TYPE]...] ...] [--all] [--regex RE]
              [--exclude RE] [--max-bag-size BYTES] [--max-bag-duration S] [--max-duration S]
              [--use-sim-time] [--depth N] [--ros-args ...]

Topics given as ``NAME:TYPE`` are subscribed at start (before the first message can arrive: the
lock-step bringup relies on it). A topic given without ``:TYPE``, and with ``--all`` /
``--regex`` every topic that has a publisher, is found in the graph
(``get_topic_names_and_types``) every ``--polling-interval`` and subscribed when it appears, also
late, as ``ros2 bag record`` does; ``--exclude`` leaves such topics out, hidden topics (a name
part starting with '_') are left out unless ``--include-hidden-topics``. A topic of a type that is
not installed, or with publishers of several types, is left out with one warning.

Each topic is subscribed with ``raw=True`` and an explicit QoS (reliable, volatile, keep_last N)
(a publisher whose offered QoS cannot match it is reported once, from the graph cache at each
flush) and every message's CDR bytes are written exactly as received, never decoded; log_time is the node's now()
(sim time with ``--use-sim-time`` or the ``use_sim_time`` parameter, shifted to the wall clock at start with
``--wall-clock-origin``), publish_time the source
timestamp (``--publish-time receive``: the wall clock when the recorder takes it). A topic's MCAP channel is registered at its first message, with the offered QoS
profiles and the type hash of the publishers discovered then (``get_publishers_info_by_topic``); topics that never got a message
are registered at close with the subscription's QoS and the hash from the installed type
description. SIGINT, SIGTERM or SIGHUP: stop, deliver what is queued, close the bag (summary,
footer, the ``rosbag2`` metadata record, metadata.yaml), exit 0.

Crash safety: every ``--flush-period`` (default 0.5 s, wall time, also with no message at all) the
chunk in progress is closed and written to the OS, and a background thread fdatasyncs the file
(``--no-fsync`` skips that). A SIGKILL therefore loses the messages received in the last flush
period at most; a power loss at most that plus one fdatasync. ``sm_bag_recover`` turns what is
left into a complete bag.
"""

import argparse
import signal
import sys

import sm_bag as bag
from sm_runtime.process import STOP_SIGNALS, StopSignals, own_arguments, ros_arguments

from .recorder import DEFAULT_DEPTH, FLUSH_PERIOD, POLLING_INTERVAL_MS, PUBLISH_TIMES, record


def parse_topic(spec: str):
    """'NAME:TYPE' -> (name, type), the type as pkg/msg/Type; 'NAME' -> (name, None): the type
    is discovered from the graph."""
    name, sep, type_name = spec.rpartition(':')
    if not sep:
        if not spec.strip():
            raise argparse.ArgumentTypeError(f'expected NAME or NAME:TYPE, got {spec!r}')
        return spec.strip(), None
    if not name or not type_name:
        raise argparse.ArgumentTypeError(f'expected NAME or NAME:TYPE, got {spec!r}')
    try:
        package, short = bag.split_type_name(type_name)
    except bag.BagError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return name, f'{package}/msg/{short}'


def parse_topics(spec: str):
    """'NAME[:TYPE][,NAME[:TYPE]...]' -> [(name, type or None), ...] (one launch-file argument
    can carry them all)."""
    return [parse_topic(item) for item in spec.split(',')]


def parse_regex(text: str):
    import re
    try:
        return re.compile(text)
    except re.error as exc:
        raise argparse.ArgumentTypeError(f'{text!r} is not a regular expression: {exc}') from None


def _non_negative(kind):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'expected a number, got {text!r}') from None
        if not value >= 0:
            raise argparse.ArgumentTypeError(f'must not be negative, got {text!r}')
        return value
    return parse


def parse_metadata(spec: str):
    """'NAME={"key": value, ...}' -> (name, {key: str})."""
    import json
    name, sep, text = spec.partition('=')
    try:
        values = json.loads(text) if sep else None
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f'metadata {name!r}: not JSON: {exc}') from None
    if not name or not isinstance(values, dict):
        raise argparse.ArgumentTypeError(f'expected NAME=JSON-object, got {spec!r}')
    return name, {str(k): v if isinstance(v, str) else json.dumps(v) for k, v in values.items()}


def build_parser():
    parser = argparse.ArgumentParser(
        prog='sm_record',
        description='Record ROS 2 topics into an MCAP bag (rosbag2 Jazzy layout). '
                    'Stop with SIGINT (Ctrl-C) or SIGTERM; the bag is closed properly.',
        epilog='ROS arguments go after --ros-args, e.g. --ros-args -r __ns:=/robot; relative '
               'topic names are resolved in the node namespace.')
    parser.add_argument('--output', '-o', required=True, metavar='BAG_DIR',
                        help='bag directory to create (must not exist or be empty)')
    sel = parser.add_argument_group('topics (at least one of --topic, --all, --regex)')
    sel.add_argument('--topic', '-t', action='extend', type=parse_topics, default=[],
                     metavar='NAME[:TYPE]', dest='topics',
                     help='topic and type, e.g. joint_states:sensor_msgs/msg/JointState, '
                          'subscribed at start; without :TYPE the type is taken from the graph '
                          'once the topic has a publisher; repeat for more topics, or separate '
                          'them with commas')
    sel.add_argument('--all', '-a', action='store_true', dest='record_all',
                     help='record every topic with a publisher, also those appearing later')
    sel.add_argument('--regex', '-e', action='append', type=parse_regex, default=[],
                     metavar='REGEX', help='record topics whose name contains a match of REGEX '
                                           '(Python re.search), also those appearing later')
    sel.add_argument('--exclude', '--exclude-regex', '-x', action='append', type=parse_regex,
                     default=[], metavar='REGEX', dest='exclude',
                     help='leave out discovered topics whose name contains a match (--all, --regex)')
    sel.add_argument('--exclude-topics', nargs='+', default=[], metavar='NAME',
                     help='leave out these discovered topics (exact names)')
    sel.add_argument('--include-hidden-topics', action='store_true',
                     help='discover hidden topics too (a name part starting with _)')
    sel.add_argument('--include-unpublished-topics', action='store_true',
                     help='discover topics that have no publisher (only subscribers) too')
    sel.add_argument('--polling-interval', '-p', type=_non_negative(int), default=POLLING_INTERVAL_MS,
                     metavar='MS', help=f'ms between graph queries for topics to discover '
                                        f'(default {POLLING_INTERVAL_MS})')
    limits = parser.add_argument_group('splitting and stopping')
    limits.add_argument('--max-bag-size', '-b', type=_non_negative(int), default=0, metavar='BYTES',
                        help='start the next file (<bag>_1.mcap, ...) when a file reaches BYTES '
                             '(0: no limit; checked at every chunk written)')
    limits.add_argument('--max-bag-duration', '-d', type=_non_negative(float), default=0.0,
                        metavar='S', help='start the next file when a file\'s messages span S '
                                          'seconds of log time (0: no limit)')
    limits.add_argument('--max-duration', type=_non_negative(float), default=0.0, metavar='S',
                        help='stop recording after S seconds (wall time) and close the bag, as on '
                             'SIGINT (0: until a signal)')
    parser.add_argument('--use-sim-time', action='store_true',
                        help='log_time from /clock (use_sim_time parameter)')
    parser.add_argument('--wall-clock-origin', action='store_true',
                        help='with sim time: log_time = the wall clock at start + sim time, so the bag of a '
                             'simulation whose clock starts at 0 sits at its real date on a timeline '
                             '(Foxglove); header stamps stay as sent (wall_clock_origin parameter)')
    parser.add_argument('--publish-time', choices=PUBLISH_TIMES, default='source',
                        help="publish_time of each message: 'source', the publisher's timestamp (as Jazzy's "
                             "rosbag2), or 'receive', the wall clock when the recorder takes it: about half "
                             'the CPU per message (EventsExecutor) (publish_time parameter; default source)')
    parser.add_argument('--metadata', action='append', type=parse_metadata, default=[], metavar='NAME=JSON',
                        help='an MCAP metadata record written at the start of the bag: NAME and a JSON '
                             'object whose values are stored as strings (non-strings JSON-encoded)')
    parser.add_argument('--depth', type=int, default=DEFAULT_DEPTH, metavar='N',
                        help=f'subscription history depth, keep_last (default {DEFAULT_DEPTH})')
    parser.add_argument('--flush-period', type=float, default=FLUSH_PERIOD, metavar='S',
                        help='seconds between flushes of the bag to disk: what a crash can lose '
                             f'(default {FLUSH_PERIOD})')
    parser.add_argument('--chunk-size', type=int, default=bag.DEFAULT_CHUNK_SIZE, metavar='BYTES',
                        help=f'MCAP chunk size (default {bag.DEFAULT_CHUNK_SIZE})')
    parser.add_argument('--no-fsync', dest='fsync', action='store_false',
                        help='do not fdatasync after each flush (a power loss may then lose '
                             'what the OS had not yet written)')
    return parser


def main(argv=None):
    """Entry point of ``sm_record``; returns the exit code (0 after SIGINT/SIGTERM/SIGHUP)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(own_arguments('sm_record', argv, parser))
    if args.depth < 1:
        parser.error('--depth must be at least 1')
    if not args.flush_period > 0:
        parser.error('--flush-period must be positive')
    if args.chunk_size < 1:
        parser.error('--chunk-size must be at least 1')
    if not (args.topics or args.record_all or args.regex):
        parser.error('nothing to record: give --topic NAME[:TYPE], --all or --regex REGEX')
    # The stop flag is polled between spin_once calls: the bag is closed before rclpy shuts down.
    with StopSignals(STOP_SIGNALS + (signal.SIGHUP,)) as stop:
        return record(args, ros_arguments(argv), stop)


if __name__ == '__main__':
    sys.exit(main())
