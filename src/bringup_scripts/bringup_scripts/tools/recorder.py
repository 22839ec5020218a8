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

Spinning: a loop of ``spin_once(timeout_sec=0.1)``. With ``--publish-time source`` (the default, as
Jazzy's rosbag2) a SingleThreadedExecutor: rclpy 7.1.6's EventsExecutor raises ``SystemError: null
argument to internal routine`` for any subscription callback that takes the MessageInfo, which holds
the source timestamp. ``--publish-time receive`` needs no MessageInfo and spins an EventsExecutor,
about half the CPU per message (bench/bench_recorder.py). Every message goes through the executor
(public rclpy API only): the graph engine gives the recorder a deep queue per topic, so it may fall
behind a lock-step run and catch up.
"""

import argparse
import os
import shutil
import signal
import sys
import threading
import time

import rclpy
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import InvalidTopicNameException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSCompatibility, QoSProfile, ReliabilityPolicy,
                       qos_check_compatible)
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from bringup_scripts import bag
from sm_speed_supervisor.dds_profile import use_fastdds_profile

#: Seconds between flushes (chunk closed, written, fdatasync requested) while recording, wall
#: time: what a SIGKILL can lose. Half a second keeps "at most the last second" with margin for a
#: loaded machine; the CPU cost is not measurable (bench/bench_recorder.py).
FLUSH_PERIOD = 0.5
#: After a stop request, while publishers are left: how long to keep delivering messages already received.
DRAIN_TIMEOUT = 2.0
#: Seconds rclpy may take to shut down once the bag is closed; then the process just exits.
SHUTDOWN_TIMEOUT = 5.0
SPIN_TIMEOUT = 0.1
DEFAULT_DEPTH = 1000
#: ms between graph queries for topics to discover (rosbag2's --polling-interval default).
POLLING_INTERVAL_MS = 100
#: What publish_time holds: the publisher's source timestamp, or the wall clock when the recorder takes it.
PUBLISH_TIMES = ('source', 'receive')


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


def topic_is_hidden(name: str) -> bool:
    """rclpy's and rosbag2's rule: a part of the name starts with '_'."""
    return any(part.startswith('_') for part in name.split('/'))


class TopicFilter:
    """Which discovered topics to record: rosbag2's rules, minus services.

    :param names: resolved names given without type (recorded once they appear)
    :param record_all: --all
    :param regexes: --regex, searched in the name (re.search, as rosbag2's std::regex_search)
    :param excludes: --exclude, searched in the name; exact names of --exclude-topics
    """

    def __init__(self, names=(), record_all=False, regexes=(), excludes=(), exclude_names=(),
                 include_hidden=False):
        self.names = set(names)
        self.record_all = record_all
        self.regexes = list(regexes)
        self.excludes = list(excludes)
        self.exclude_names = set(exclude_names)
        self.include_hidden = include_hidden

    @property
    def discovers(self) -> bool:
        return bool(self.names or self.record_all or self.regexes)

    def wants(self, name: str) -> bool:
        if name in self.names:
            return True
        if not (self.record_all or any(r.search(name) for r in self.regexes)):
            return False
        if name in self.exclude_names or any(r.search(name) for r in self.excludes):
            return False
        return self.include_hidden or not topic_is_hidden(name)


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


def subscription_qos(depth: int):
    """The recorder's request: reliable, volatile, keep_last(depth).

    Built here because a discovered publisher's QoS has history UNKNOWN and depth 0, which
    create_subscription rejects.
    """
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


class Recorder(Node):
    """Subscribes raw to every topic and writes the CDR bytes to a :class:`bag.BagWriter`.

    :param writer: an open :class:`bag.BagWriter`
    :param topics: [(name, type_name)]; relative names resolve in the node's namespace
    :param depth: keep_last depth of every subscription
    """

    def __init__(self, writer, topics, depth=DEFAULT_DEPTH, use_sim_time=False, context=None,
                 topic_filter=None, include_unpublished=False, wall_clock_origin=False, publish_time='source'):
        overrides = [Parameter('use_sim_time', Parameter.Type.BOOL, True)] if use_sim_time \
            else []
        # No parameter services: fewer entities in every wait of the executor (each message pays for them).
        super().__init__('sm_record', context=context, parameter_overrides=overrides, start_parameter_services=False)
        self.writer = writer
        # --use-sim-time or the use_sim_time parameter (params file, launch file) as for any node
        self.use_sim_time = bool(self.get_parameter('use_sim_time').value)
        # Sim time of a lock-step run starts at 0 (1970 on a timeline): shift it to the wall clock at start.
        # --wall-clock-origin or the wall_clock_origin parameter (a launch file sets it for lock-step only).
        wall_clock_origin = bool(self.declare_parameter('wall_clock_origin', bool(wall_clock_origin)).value)
        self.log_offset_ns = time.time_ns() if wall_clock_origin and self.use_sim_time else 0
        if wall_clock_origin and not self.use_sim_time:
            self.get_logger().warning('--wall-clock-origin has no effect without sim time (--use-sim-time)')
        # --publish-time or the publish_time parameter (a launch file's choice)
        self.publish_time = self.declare_parameter('publish_time', publish_time).value
        if self.publish_time not in PUBLISH_TIMES:
            raise ValueError(f"parameter publish_time must be one of {', '.join(PUBLISH_TIMES)}, "
                             f'got {self.publish_time!r}')
        self.qos = subscription_qos(depth)
        self.topics = {}          # resolved name -> type name
        self.received = 0
        self._subscriptions_by_topic = {}
        self._left_out = set()    # discovered topics warned about once and not recorded
        self._qos_checked = set()  # (topic, publisher gid) whose offered QoS was checked
        self.include_unpublished = include_unpublished
        untyped = []
        for name, type_name in topics:
            resolved = self.resolve_topic_name(name)
            if resolved in self.topics or resolved in untyped:
                raise bag.BagError(f'topic {resolved} given twice')
            if type_name is None:
                untyped.append(resolved)
            else:
                self.subscribe(resolved, type_name)
        self.topic_filter = topic_filter or TopicFilter()
        self.topic_filter.names |= set(untyped)

    def subscribe(self, resolved, type_name):
        """Record topic ``resolved`` (absolute) of ``type_name`` from now on."""
        msg_type = bag.message_class(type_name)
        self.topics[resolved] = type_name
        # No event handlers (rclpy adds two per subscription by default): each joins every wait of the
        # executor, i.e. every message pays for all of them (check_offered_qos reports QoS mismatches).
        self._subscriptions_by_topic[resolved] = self.create_subscription(
            msg_type, resolved, self._callback(resolved), self.qos, raw=True,
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))

    def publishers_left(self) -> bool:
        """Any recorded topic still has a publisher in the graph."""
        return any(self.count_publishers(topic) for topic in self.topics)

    def discover(self):
        """Subscribe to the topics of the graph the filter wants; returns the names added.

        Left out with one warning each: several types on one topic, a type that is not
        installed (no Python class, definition or type hash in the ament index).
        """
        added = []
        for name, types in self.get_topic_names_and_types():
            if name in self.topics or name in self._left_out or not self.topic_filter.wants(name):
                continue
            if not self.include_unpublished and self.count_publishers(name) == 0 \
                    and name not in self.topic_filter.names:
                continue
            if name in self.topic_filter.names and self.count_publishers(name) == 0:
                continue    # a named topic: wait for a publisher, its type comes from it
            if len(types) != 1:
                self._leave_out(name, f'publishers of several types ({", ".join(types)})')
                continue
            type_name = types[0]
            try:
                bag.message_class(type_name)
                bag.message_definition(type_name)
                bag.type_description_hash(type_name)
            except bag.BagError as exc:
                self._leave_out(name, f'type {type_name} is not installed: {exc}')
                continue
            self.subscribe(name, type_name)
            added.append(name)
        return added

    def _leave_out(self, name, why):
        self._left_out.add(name)
        self.get_logger().warning(f'{name} is not recorded: {why}')

    def make_executor(self):
        """EventsExecutor for receive times; source timestamps need the MessageInfo (see the module doc)."""
        if self.publish_time == 'receive':
            from rclpy.experimental import EventsExecutor
            return EventsExecutor(context=self.context)
        return SingleThreadedExecutor(context=self.context)

    def _callback(self, topic):
        clock = self.get_clock()

        def record(data, source_ns):
            log_time = clock.now().nanoseconds + self.log_offset_ns
            if not self.writer.has_topic(topic):
                self.add_topic(topic)
            self.writer.write(topic, data, log_time, time.time_ns() if source_ns is None else source_ns)
            self.received += 1

        # rclpy passes the MessageInfo to a callback that takes two arguments.
        if self.publish_time == 'receive':
            return lambda data: record(data, None)
        return lambda data, info: record(data, info['source_timestamp'])

    def check_offered_qos(self):
        """Warn once per publisher whose offered QoS the recorder's subscription cannot match (graph cache).

        Returns the topics warned about by this call.
        """
        warned = []
        for topic in list(self.topics):
            for info in self.get_publishers_info_by_topic(topic):
                key = (topic, tuple(info.endpoint_gid))
                if key in self._qos_checked:
                    continue
                self._qos_checked.add(key)
                compatibility, reason = qos_check_compatible(info.qos_profile, self.qos)
                if compatibility == QoSCompatibility.ERROR:
                    self.get_logger().warning(
                        f'{topic}: a publisher ({info.node_namespace.rstrip("/")}/{info.node_name}) offers a QoS '
                        f'incompatible with the recorder\'s (reliable, volatile): {reason}; its messages are not '
                        'recorded')
                    warned.append(topic)
        return warned

    def add_topic(self, topic):
        """Register the topic's channel with the offered QoS and type hash of its publishers.

        Fallbacks with no publisher discovered: the subscription's QoS, and the hash from the
        installed type description.
        """
        type_name = self.topics[topic]
        infos = [i for i in self.get_publishers_info_by_topic(topic)
                 if i.topic_type == type_name]
        type_hash = ''
        for info in infos:
            text = str(info.topic_type_hash)    # 'RIHS01_<64 hex>' or 'INVALID'
            if text.startswith('RIHS'):
                type_hash = text
                break
        if not type_hash:
            type_hash = bag.type_description_hash(type_name)
        profiles = [i.qos_profile for i in infos] or [self.qos]
        self.writer.add_topic(topic, type_name, bag.qos_profiles_yaml(profiles), type_hash)

    def finish(self):
        """Register the topics that got no message and close the bag; returns its metadata."""
        for topic in self.topics:
            if not self.writer.has_topic(topic):
                self.add_topic(topic)
        return self.writer.close()


def _summary(writer):
    counts = writer.message_counts
    total = sum(counts.values())
    per_topic = ', '.join(f'{t}: {n}' for t, n in counts.items())
    files = f' in {len(writer.files)} files' if len(writer.files) > 1 else ''
    return f'sm_record: wrote {total} messages to {writer.bag_dir}{files} ({per_topic})'


def main(argv=None):
    """Entry point of ``sm_record``; returns the exit code (0 after SIGINT/SIGTERM/SIGHUP)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    try:
        own_args = remove_ros_args(['sm_record'] + argv)[1:]
    except RuntimeError as exc:    # rclpy's RCLInvalidROSArgsError is one (its own class is not public)
        parser.error(' '.join(str(exc).split()))
    args = parser.parse_args(own_args)
    if args.depth < 1:
        parser.error('--depth must be at least 1')
    if not args.flush_period > 0:
        parser.error('--flush-period must be positive')
    if args.chunk_size < 1:
        parser.error('--chunk-size must be at least 1')
    if not (args.topics or args.record_all or args.regex):
        parser.error('nothing to record: give --topic NAME[:TYPE], --all or --regex REGEX')

    stop = []

    def request_stop(signum, _frame):
        stop.append(signum)

    # Our own handlers: the flag is polled between spin_once calls, the bag is closed before
    # rclpy shuts down (a rare hang in shutdown then costs nothing).
    previous = {s: signal.signal(s, request_stop)
                for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    context = rclpy.Context()
    node = writer = executor = None
    created = recording = False
    code = 0
    try:
        use_fastdds_profile()  # prompt repairs and acknowledgements (sm_speed_supervisor.dds_profile)
        rclpy.init(args=['sm_record'] + argv, context=context,
                   signal_handler_options=SignalHandlerOptions.NO)
        # Fail before creating the bag directory and announcing anything: the class to subscribe
        # with, and the definition and hash every channel needs from the ament index.
        for _name, type_name in args.topics:
            if type_name is None:
                continue
            bag.message_class(type_name)
            bag.message_definition(type_name)
            bag.type_description_hash(type_name)
        created = not os.path.exists(args.output)
        writer = bag.BagWriter(args.output, chunk_size=args.chunk_size, fsync=args.fsync,
                               max_bag_size=args.max_bag_size,
                               max_bag_duration_ns=int(args.max_bag_duration * 1e9))
        for name, values in args.metadata:
            writer.add_metadata(name, values)
        topic_filter = TopicFilter(record_all=args.record_all, regexes=args.regex,
                                   excludes=args.exclude, exclude_names=args.exclude_topics,
                                   include_hidden=args.include_hidden_topics)
        node = Recorder(writer, args.topics, args.depth, args.use_sim_time, context,
                        topic_filter, args.include_unpublished_topics, args.wall_clock_origin,
                        args.publish_time)
        executor = node.make_executor()
        executor.add_node(node)
        discovering = node.topic_filter.discovers
        print(f'sm_record: recording {len(node.topics)} topics to {args.output}'
              + (' (and the topics it discovers)' if discovering else ''),
              file=sys.stderr, flush=True)
        recording = True
        period = args.flush_period
        started = time.monotonic()
        next_flush = started + period
        polling = args.polling_interval / 1000.0
        next_poll = started
        try:
            while not stop:
                now = time.monotonic()
                if discovering and now >= next_poll:
                    for name in node.discover():
                        print(f'sm_record: subscribed to {name} ({node.topics[name]})',
                              file=sys.stderr, flush=True)
                    next_poll = time.monotonic() + polling
                # Wake up for the flush even when no message comes (low rates, silence).
                wake = min(next_flush, next_poll) if discovering else next_flush
                executor.spin_once(
                    timeout_sec=min(SPIN_TIMEOUT, max(0.0, wake - time.monotonic())))
                now = time.monotonic()
                if now >= next_flush:
                    writer.flush()
                    node.check_offered_qos()
                    next_flush = now + period
                if args.max_duration and now - started >= args.max_duration:
                    break
            # Deliver what already arrived: spin until two timeouts pass with no message. While a
            # publisher is left (a live graph) at most DRAIN_TIMEOUT; once every one has gone (a
            # lock-step graph stopped in order, the recorder last) every queued message, however long
            # a starved recorder takes.
            deadline = time.monotonic() + DRAIN_TIMEOUT
            idle = 0
            while idle < 2 and (time.monotonic() < deadline or not node.publishers_left()):
                before = node.received
                executor.spin_once(timeout_sec=0.05)
                idle = idle + 1 if node.received == before else 0
        except ExternalShutdownException:
            pass
        node.finish()
        print(_summary(writer), file=sys.stderr, flush=True)
    except bag.BagError as exc:
        print(f'sm_record: error: {exc}', file=sys.stderr, flush=True)
        code = 1
    except ValueError as exc:        # a bad parameter value (params file, -p): misconfiguration
        print(f'sm_record: error: {exc}', file=sys.stderr, flush=True)
        code = 2
    except OSError as exc:           # e.g. the disk is full: keep what is written, say so
        print(f'sm_record: error: writing {args.output}: {exc.strerror or exc}',
              file=sys.stderr, flush=True)
        code = 1
    except (RuntimeError, InvalidTopicNameException) as exc:    # e.g. a bad topic name (rclpy's RCLError)
        print(f'sm_record: error: {" ".join(str(exc).split())}', file=sys.stderr, flush=True)
        code = 1
    finally:
        if writer is not None and not writer.closed:
            try:
                writer.close()
            except (OSError, bag.BagError) as exc:
                print(f'sm_record: error: closing {args.output}: {exc}', file=sys.stderr,
                      flush=True)
                code = 1
        if writer is not None and created and not recording:
            shutil.rmtree(writer.bag_dir, ignore_errors=True)   # ours, empty: do not leave it
        # The bag is complete; rclpy's shutdown rarely hangs (~1 in 170 runs): do not wait.
        watchdog = threading.Timer(SHUTDOWN_TIMEOUT, os._exit, args=(code,))
        watchdog.daemon = True
        watchdog.start()
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
        watchdog.cancel()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return code


if __name__ == '__main__':
    sys.exit(main())
