"""Lock-step delivery: when may a node send a message of its loop outputs (no rclpy).

Lock-step streams are reliable and volatile: a reader receives what a writer sends after the writer
has matched it, and nothing before. So each node holds the **first** message on each loop output
until, judged from the ROS graph:

(i)  every subscriber the graph lists for the topic is matched by our writer (matched count >=
     listed count): a matched reliable writer delivers the message even if the reader's side of
     the match completes later, and an observer that is already discovered gets it too;
(ii) each required peer role is among those subscribers. A role is recognised by a topic that
     node publishes (e.g. the controller is the node that publishes the simulator's command topic),
     so an observer (a recorder, ``ros2 topic echo``) is never taken for a peer;
(iii) our writer has matched at least the ``expected`` number of readers (the node's
     ``start_barrier`` entry for the topic): the one rule that does not depend on how far discovery
     has come, so a launcher that knows the graph (``sm_paper``, ``paper.launch.yaml``) states it.

and the gates stayed open, with the same subscribers, for ``settle_ns``, and every other node the
graph names has subscriptions known (at most ``DISCOVERY_TIMEOUT_NS``). Those two waits only give
an observer that nobody declared a better chance of being discovered; no result depends on them.

After the first messages, **acknowledgement** paces the outputs: once any output has sent
``window`` messages since every matched reader last acknowledged everything, what follows is held
until they have (``acked``). A writer keeps ``LOCKSTEP_WRITER_DEPTH`` > ``window`` messages, so a
reader that falls behind (a recorder starved of CPU or stopped) holds the loop back instead of
losing what the writer's history no longer has. No wait gives up: a hold that makes no progress
for ``report_ns`` is logged, once, and lifts when the readers acknowledge (or leave the graph).
Nothing here changes a number the loop computes, only when it is sent. See docs/startup.md.
"""

from dataclasses import dataclass, field
from typing import Callable, Dict, Hashable, Optional, Sequence, Tuple

#: How long the gates must stay open, with the same subscribers, before the first messages go, ns.
SETTLE_NS = 300_000_000
#: How long the first messages wait, at most, for the subscriptions of nodes the graph already names.
DISCOVERY_TIMEOUT_NS = 5_000_000_000
#: Messages an output may send past the last time every matched reader acknowledged everything.
ACK_WINDOW = 400
#: History a lock-step writer keeps: more than ACK_WINDOW, so nothing unacknowledged is ever dropped.
LOCKSTEP_WRITER_DEPTH = 1000
#: A hold without progress for this long is logged (once per hold), ns.
REPORT_NS = 5_000_000_000


@dataclass(frozen=True)
class Role:
    """A peer recognised by a topic it publishes: ``name`` (for the log line) and ``publishes`` (resolved)."""

    name: str
    publishes: str


@dataclass(frozen=True)
class GateView:
    """What the graph shows for one output topic.

    :param matched: subscriptions our writer has matched
    :param subscribers: fully qualified names of the nodes with a (QoS-compatible) reader on the topic,
        one entry per reader
    :param role_publishers: for each required role, the fully qualified names of the nodes that publish
        the role's topic
    """

    matched: int
    subscribers: Sequence[str]
    role_publishers: Sequence[Sequence[str]] = ()


@dataclass(frozen=True)
class OutputGate:
    """One loop output: its resolved ``topic``, the peer ``roles`` that must subscribe to it and the
    number of readers our writer must have ``expected`` (``start_barrier``) before its first message."""

    topic: str
    roles: Tuple[Role, ...] = ()
    #: None: wait for the roles for ever; else go on without them after this long (ns) of holding
    role_timeout_ns: Optional[int] = None
    expected: int = 0

    def waiting_for(self, view: GateView, waive_roles: bool = False) -> str:
        """'' if the first message may go out, else what is missing (one clause)."""
        if len(view.role_publishers) != len(self.roles):
            raise ValueError(f'{self.topic}: {len(self.roles)} roles, {len(view.role_publishers)} publisher lists')
        subscribers = set(view.subscribers)
        missing = [] if waive_roles else [role for role, publishers in zip(self.roles, view.role_publishers)
                                          if not subscribers.intersection(publishers)]
        if missing:
            return f'{self.topic} waits for ' + ' and '.join(
                f'the {r.name} (a subscriber that publishes {r.publishes})' for r in missing)
        if view.matched < self.expected:
            return f'{self.topic} waits for {self.expected} matched subscribers ({view.matched}/{self.expected}, start_barrier)'
        if view.matched < len(view.subscribers):
            return f'{self.topic} waits for its subscribers to match ({view.matched}/{len(view.subscribers)})'
        return ''


@dataclass
class StartHold:
    """A node's lock-step outputs: the first messages held until every gate is open, the rest paced by
    acknowledgement.

    ``offer(send, key)``: call ``send()`` now if it may go, else keep it (in order); ``key`` names the
    output (its writer). ``poll()`` (from a timer) moves the hold on. Stages: *holding* (the first
    messages are kept until every gate is open and stayed so, with the same subscribers, for
    ``settle_ns``; then they are sent: ``released``), then *flowing*: an output that has sent ``window``
    messages since the last acknowledgement holds what follows until ``acked(keys, wait_ns)`` (every
    matched reader of those outputs acknowledged everything; it may block up to ``wait_ns``) says so. ``log``
    gets one line when the node starts waiting for a peer and one when it goes on, and one when an
    acknowledgement is ``report_ns`` late. ``observe(gate)`` returns the :class:`GateView` of a gate
    (the node's graph queries).
    """

    gates: Sequence[OutputGate]
    observe: Callable[[OutputGate], GateView]
    log: Callable[[str], None] = print
    acked: Callable[[Sequence[Hashable], int], bool] = lambda keys, wait_ns: True
    now_ns: Callable[[], int] = lambda: 0
    settle_ns: int = 0
    #: the other nodes of the graph none of whose subscriptions is known yet (their discovery is under way)
    undiscovered: Callable[[], Sequence[str]] = lambda: ()
    discovery_timeout_ns: int = DISCOVERY_TIMEOUT_NS
    window: int = ACK_WINDOW
    report_ns: int = REPORT_NS
    #: how long one ``poll`` may block in ``acked`` while the outputs are held for acknowledgement, ns
    ack_wait_ns: int = 20_000_000
    #: called when messages start to be held (the node's poll timer resumes)
    wake: Callable[[], None] = lambda: None
    released: bool = False         # the first messages were sent
    held: list = field(default_factory=list)
    reason: Optional[str] = None   # what the hold waits for, once it said so
    open_since: Optional[Tuple[int, tuple]] = None  # (ns, subscribers) when the gates last opened
    held_since: Optional[int] = None                # ns of the first offer, then of the acknowledgement hold
    waived: tuple = ()                              # gates that went on without their roles
    unacked: Dict[Hashable, int] = field(default_factory=dict)  # messages per output since the last acknowledgement
    reported: bool = False                          # the current acknowledgement hold was logged
    ack_holds: int = 0                              # acknowledgement holds so far
    ack_held_ns: int = 0                            # how long they held the outputs in all

    @property
    def open(self) -> bool:
        """The first messages went out (the start handshake is over)."""
        return self.released

    def waiting_for(self) -> str:
        """'' when every gate is open, else the clauses of those that are not, joined by '; '."""
        return self._look()[0]

    def _look(self):
        views = [self.observe(g) for g in self.gates]
        now = self.now_ns()
        held = 0 if self.held_since is None else now - self.held_since
        waive = [g.role_timeout_ns is not None and held >= g.role_timeout_ns for g in self.gates]
        for gate, view, w in zip(self.gates, views, waive):
            if w and gate not in self.waived and gate.waiting_for(view):
                self.waived += (gate,)
                self.log(f'start: {gate.topic}: no ' + ' or '.join(r.name for r in gate.roles) + ' subscribes after '
                         f'{gate.role_timeout_ns / 1e9} s: the first message goes to the subscribers there are')
        reason = '; '.join(w for w in (g.waiting_for(v, x) for g, v, x in zip(self.gates, views, waive)) if w)
        return reason, tuple((v.matched, tuple(sorted(v.subscribers))) for v in views)

    def offer(self, send: Callable[[], None], key: Hashable = None) -> bool:
        """Send now (True) or keep ``send`` until the hold lets it go (False)."""
        if self.released and not self.held:
            count = self.unacked.get(key, 0)
            if count < self.window:
                self.unacked[key] = count + 1
                send()
                return True
            self.held_since, self.reported = self.now_ns(), False
            self.ack_holds += 1
        self.held.append((key, send))
        if not self.poll():
            self.wake()
        return not self.held

    def poll(self) -> bool:
        """Move the hold on (sending what was kept, in order, when it may go); True if nothing is held."""
        if not self.held:
            return self.released
        if not self.released:
            return self._start()
        if not self.acked(list(self.unacked), self.ack_wait_ns):
            if not self.reported and self.now_ns() - self.held_since >= self.report_ns:
                self.reported = True
                self.log(f'holding the loop: a matched reader has not acknowledged for {self.report_ns / 1e9:g} s '
                         '(a stopped or starved subscriber; it goes on when the reader catches up or leaves)')
            return False
        if self.reported:
            self.log('acknowledged: going on')
        self.ack_held_ns += self.now_ns() - self.held_since
        self.unacked = {}
        self._send_held()
        return True

    def _start(self) -> bool:
        if self.held_since is None:
            self.held_since = self.now_ns()
        reason, seen = self._look()
        if reason:
            if self.reason is None:
                self.log(f'start: holding the first message: {reason}')
            self.reason, self.open_since = reason, None
            return False
        now = self.now_ns()
        if self.open_since is None or self.open_since[1] != seen:
            self.open_since = (now, seen)
        if now - self.open_since[0] < self.settle_ns:
            return False
        if self.undiscovered() and now - self.open_since[0] < self.discovery_timeout_ns:
            return False  # a node whose readers are not known yet may be an observer of our topics
        self.released = True
        if self.reason is not None:
            self.log('start: peers matched, first message sent: ' + ', '.join(g.topic for g in self.gates))
        self._send_held()
        return True

    def _send_held(self):
        held, self.held = self.held, []
        for key, send in held:
            self.unacked[key] = self.unacked.get(key, 0) + 1
            send()


def fully_qualified(namespace: str, name: str) -> str:
    """'/ns' + 'node' -> '/ns/node' (the root namespace gives '/node')."""
    return namespace.rstrip('/') + '/' + name


def parse_barrier(entries: Sequence[str]):
    """``['topic:N', ...]`` -> ``[(topic, N)]`` ('' entries ignored); raises ValueError on a malformed entry."""
    out = []
    for entry in entries:
        if not entry:
            continue
        topic, sep, count = entry.rpartition(':')
        if not sep or not topic or not count.isdigit():
            raise ValueError(f"start_barrier entry {entry!r} is not 'topic:N'")
        out.append((topic, int(count)))
    return out
