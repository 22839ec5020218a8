"""The player node of ``sm_replay``: publishes a bag's raw messages on schedule, with flow control."""

import errno
import os
import select
import sys
import time

import sm_bag as bag

from .options import FINAL_ACK_TIMEOUT, MATCH_SETTLE, MAX_IDLE, PROG, PROGRESS_PERIOD_LOG, PROGRESS_PERIOD_TTY, ReplayError, ReplayTimeout, _NS
from .playback_clock import PlaybackClock, QUIT, STEP, TOGGLE, progress_text
from .playback_source import MessageSource, Selection, rclpy_qos, topic_qos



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
    :param stop: a :class:`sm_runtime.process.StopSignals` with a wakeup pipe (``fileno``)
    """

    def __init__(self, args, info: bag.BagInfo, source: MessageSource, selection: Selection, context, stop,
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
        self.stop_fd = stop.fileno      # None outside the main thread: then no signal can come
        self.quit_requested = False     # the 'q' key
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

    @property
    def stopped(self):
        """A signal or the 'q' key asked to stop."""
        return bool(self.stop) or self.quit_requested

    def _on_reply_matched(self, status):
        self.reply_matched = status.current_count

    # -- waiting -----------------------------------------------------------------------------
    def _poll(self, now):
        """Signals, keys, /clock and the progress line."""
        if self.stopped:
            raise _Stopped()
        for command in self.controls.read():
            if command == QUIT:
                self.quit_requested = True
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
        fds = [fd for fd in (self.stop_fd, self.controls.fd) if fd is not None]
        try:
            select.select(fds, [], [], timeout)
        except InterruptedError:
            pass
        except OSError as exc:
            if exc.errno != errno.EINTR:
                raise
        if self.stop_fd is not None:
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
            how = 'stopped' if self.stopped else 'done'
            loops = f', {passes} passes' if self.args.loop else ''
            sys.stderr.write(f'{PROG}: {how}: published {self.sent} of {self.total * passes} messages{loops} '
                             f'({per_topic})\n')
            sys.stderr.flush()
        if not self.stopped and not self.failed and \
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
