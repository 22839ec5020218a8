"""The recorder node of ``sm_record`` (:mod:`.record`) and its recording loop.

Spinning: a loop of ``spin_once(timeout_sec=0.1)``. With ``--publish-time source`` (the default, as
Jazzy's rosbag2) a SingleThreadedExecutor: rclpy 7.1.6's EventsExecutor raises ``SystemError: null
argument to internal routine`` for any subscription callback that takes the MessageInfo, which holds
the source timestamp. ``--publish-time receive`` needs no MessageInfo and spins an EventsExecutor,
about half the CPU per message (bench/bench_recorder.py). Every message goes through the executor
(public rclpy API only): the graph engine gives the recorder a deep queue per topic, so it may fall
behind a lock-step run and catch up.
"""

import os
import shutil
import sys
import time

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import InvalidTopicNameException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSCompatibility, QoSProfile, ReliabilityPolicy,
                       qos_check_compatible)

import sm_bag as bag
from sm_runtime.process import error_line, ros_context

#: Seconds between flushes (chunk closed, written, fdatasync requested) while recording, wall
#: time: what a SIGKILL can lose. Half a second keeps "at most the last second" with margin for a
#: loaded machine; the CPU cost is not measurable (bench/bench_recorder.py).
FLUSH_PERIOD = 0.5
#: After a stop request, while publishers are left: how long to keep delivering messages already received.
DRAIN_TIMEOUT = 2.0
SPIN_TIMEOUT = 0.1
DEFAULT_DEPTH = 1000
#: ms between graph queries for topics to discover (rosbag2's --polling-interval default).
POLLING_INTERVAL_MS = 100
#: What publish_time holds: the publisher's source timestamp, or the wall clock when the recorder takes it.
PUBLISH_TIMES = ('source', 'receive')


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


def record(args, ros_args, stop):
    """Record what ``args`` (``sm_record``'s parsed options) select until ``stop`` (a :class:`StopSignals`)
    or ``--max-duration``; returns the exit code. ``ros_args``: the command line's ROS arguments. The bag is closed before rclpy shuts down: a rare hang there costs nothing."""
    outcome = {'code': 0}
    cleanups = []
    try:
        with ros_context('sm_record', ros_args, cleanups, exit_code=lambda: outcome['code']) as context:
            outcome['code'] = _record(args, context, stop, cleanups)
    except RuntimeError as exc:     # rclpy.init refused the ROS arguments (rclpy's RCLError)
        _error(exc)
        outcome['code'] = 1
    return outcome['code']


def _error(message):
    error_line('sm_record', message)


def _record(args, context, stop, cleanups):
    node = writer = None
    created = recording = False
    code = 0
    try:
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
        cleanups.append(node.destroy_node)
        executor = node.make_executor()
        cleanups.append(lambda: executor.shutdown(timeout_sec=1.0))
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
        _error(exc)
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
    return code

