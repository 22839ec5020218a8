"""The lock-step start handshake's rules (sm_runtime.start_gate), without rclpy."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sm_runtime.start_gate import GateView, OutputGate, Role, StartHold, fully_qualified

CONTROLLER = Role('controller', '/joint_speed_saturated')
GATE = OutputGate('/joint_states', (CONTROLLER,))


def test_waits_for_the_peer_role_not_for_an_observer():
    # Only the recorder subscribes: it is matched, but it does not publish the command topic.
    view = GateView(1, ['/sm_record'], [['/kinematic_controller']])
    assert GATE.waiting_for(view) == ('/joint_states waits for the controller '
                                      '(a subscriber that publishes /joint_speed_saturated)')
    # The controller publishes the command topic, but does not subscribe yet.
    assert GATE.waiting_for(GateView(0, [], [['/kinematic_controller']]))
    assert GATE.waiting_for(GateView(2, ['/sm_record', '/kinematic_controller'], [['/kinematic_controller']])) == ''


def test_waits_until_every_listed_subscriber_is_matched():
    view = GateView(1, ['/sm_record', '/kinematic_controller'], [['/kinematic_controller']])
    assert GATE.waiting_for(view) == '/joint_states waits for its subscribers to match (1/2)'
    # More matched than listed (the graph cache lags the match): ready.
    assert GATE.waiting_for(GateView(3, ['/kinematic_controller'], [['/kinematic_controller']])) == ''


def test_no_roles_needs_only_the_listed_subscribers_matched():
    gate = OutputGate('/clock')
    assert gate.waiting_for(GateView(0, [])) == ''
    assert gate.waiting_for(GateView(0, ['/sm_record']))
    with pytest.raises(ValueError):
        gate.waiting_for(GateView(0, [], [['/x']]))


def test_two_roles_name_what_is_missing():
    gate = OutputGate('/joint_speed_saturated', (Role('simulator', '/joint_states'), Role('supervisor', '/path_speed')))
    text = gate.waiting_for(GateView(1, ['/puma_sim'], [['/puma_sim'], ['/sm_speed_supervisor']]))
    assert 'supervisor' in text and 'simulator' not in text
    assert gate.waiting_for(GateView(2, ['/puma_sim', '/sm_speed_supervisor'],
                                     [['/puma_sim'], ['/sm_speed_supervisor']])) == ''


def test_namespaces_are_part_of_the_node_name():
    assert fully_qualified('/', 'puma_sim') == '/puma_sim'
    assert fully_qualified('/robot7', 'ctrl') == '/robot7/ctrl'
    gate = OutputGate('/robot7/speed', (Role('controller', '/robot7/qd_cmd'),))
    # A node of the same name in another namespace is not the peer.
    assert gate.waiting_for(GateView(1, ['/robot8/ctrl'], [['/robot7/ctrl']]))


class Graph:
    """A graph the test changes step by step."""

    def __init__(self):
        self.views = {}

    def observe(self, gate):
        return self.views[gate.topic]


def test_hold_keeps_messages_in_order_logs_once_waiting_and_once_going_on():
    graph = Graph()
    gates = [GATE, OutputGate('/clock')]
    graph.views = {'/joint_states': GateView(0, [], [[]]), '/clock': GateView(0, [])}
    lines, sent = [], []
    hold = StartHold(gates, graph.observe, lines.append)
    assert not hold.poll()  # nothing offered yet: nothing to say
    assert lines == []
    assert not hold.offer(lambda: sent.append('clock 0'))
    assert not hold.offer(lambda: sent.append('joint_states 0'))
    for _ in range(5):
        assert not hold.poll()
    graph.views['/joint_states'] = GateView(0, ['/kinematic_controller'], [['/kinematic_controller']])
    assert not hold.poll()  # listed, not matched yet
    assert sent == [] and len(lines) == 1 and 'waits for the controller' in lines[0]
    graph.views['/joint_states'] = GateView(1, ['/kinematic_controller'], [['/kinematic_controller']])
    assert hold.poll() and hold.released  # the first messages go
    assert sent == ['clock 0', 'joint_states 0']
    assert len(lines) == 2 and lines[1].startswith('start: peers matched')
    assert hold.offer(lambda: sent.append('clock 1'))  # released: sent at once
    graph.views['/joint_states'] = GateView(0, [], [[]])  # the peer left: the hold stays released
    assert hold.poll() and hold.offer(lambda: sent.append('clock 2'))
    assert sent == ['clock 0', 'joint_states 0', 'clock 1', 'clock 2'] and len(lines) == 2


def test_hold_ready_at_once_sends_without_a_line():
    graph = Graph()
    graph.views = {'/joint_states': GateView(1, ['/c'], [['/c']])}
    lines, sent = [], []
    hold = StartHold([GATE], graph.observe, lines.append)
    assert hold.offer(lambda: sent.append(1))
    assert sent == [1] and lines == [] and hold.released and hold.open
    assert hold.offer(lambda: sent.append(2))
    assert sent == [1, 2]


def test_the_first_messages_wait_until_the_gates_stayed_open_with_the_same_subscribers():
    graph = Graph()
    graph.views = {'/joint_states': GateView(1, ['/c'], [['/c']])}
    now, sent = [0], []
    hold = StartHold([GATE], graph.observe, lambda line: None, now_ns=lambda: now[0], settle_ns=100)
    assert not hold.offer(lambda: sent.append(0))
    now[0] = 60
    graph.views['/joint_states'] = GateView(2, ['/c', '/sm_record'], [['/c']])  # a reader more: settle afresh
    assert not hold.poll()
    now[0] = 120
    assert not hold.poll() and sent == []
    now[0] = 160
    hold.poll()
    assert sent == [0] and hold.released


def test_the_first_message_waits_for_the_barriers_readers_whatever_the_graph_lists():
    # The recorder's reader is not listed yet (discovery lags) but the barrier says two readers.
    gate = OutputGate('/joint_states', (CONTROLLER,), expected=2)
    graph = Graph()
    graph.views = {'/joint_states': GateView(1, ['/c'], [['/c']])}
    lines, sent = [], []
    hold = StartHold([gate], graph.observe, lines.append)
    assert not hold.offer(lambda: sent.append(0))
    assert sent == [] and 'waits for 2 matched subscribers (1/2, start_barrier)' in lines[0]
    graph.views['/joint_states'] = GateView(2, ['/c'], [['/c']])  # matched by our writer: enough
    assert hold.poll() and sent == [0]


class Acks:
    """Writers whose readers acknowledge when the test says so; records which outputs were asked."""

    def __init__(self):
        self.ready, self.asked = False, []

    def __call__(self, keys, wait_ns):
        self.asked.append(sorted(keys))
        return self.ready


def test_an_output_a_window_ahead_of_its_readers_holds_until_they_acknowledge():
    graph = Graph()
    graph.views = {'/joint_states': GateView(1, ['/c'], [['/c']])}
    acks, now, lines, sent = Acks(), [0], [], []
    hold = StartHold([GATE], graph.observe, lines.append, acked=acks, now_ns=lambda: now[0], window=3,
                     report_ns=1000)
    for k in range(3):
        assert hold.offer(lambda k=k: sent.append(('a', k)), 'a')
    assert hold.offer(lambda: sent.append(('b', 0)), 'b')  # another output has its own count
    assert acks.asked == []  # within the window nothing is asked
    assert not hold.offer(lambda: sent.append(('a', 3)), 'a')  # the fourth: held
    assert not hold.offer(lambda: sent.append(('b', 1)), 'b')  # held behind it, in order
    assert acks.asked and all(keys == ['a', 'b'] for keys in acks.asked)  # every output it sent on
    now[0] = 999
    assert not hold.poll() and lines == []
    now[0] = 1000
    assert not hold.poll() and len(lines) == 1 and 'holding the loop' in lines[0]
    now[0] = 10 ** 12
    assert not hold.poll() and len(lines) == 1  # never gives up, says it once
    acks.ready = True
    assert hold.poll() and sent[-2:] == [('a', 3), ('b', 1)] and lines[-1] == 'acknowledged: going on'
    assert hold.ack_holds == 1
    # The window starts afresh at the acknowledgement (what was held counts in it).
    acks.ready = False
    assert hold.offer(lambda: sent.append(('a', 4)), 'a') and hold.offer(lambda: sent.append(('a', 5)), 'a')
    assert not hold.offer(lambda: sent.append(('a', 6)), 'a')


def test_a_prompt_acknowledgement_holds_nothing_and_logs_nothing():
    graph = Graph()
    graph.views = {'/joint_states': GateView(1, ['/c'], [['/c']])}
    acks, lines, sent, woken = Acks(), [], [], []
    acks.ready = True
    hold = StartHold([GATE], graph.observe, lines.append, acked=acks, window=2, wake=lambda: woken.append(1))
    for k in range(10):
        assert hold.offer(lambda k=k: sent.append(k), 'a')
    assert sent == list(range(10)) and lines == [] and woken == [] and hold.ack_holds == 4


nodes = st.sampled_from(['/puma_sim', '/kinematic_controller', '/sm_speed_supervisor', '/sm_record', '/echo',
                         '/ns/kinematic_controller'])


@settings(max_examples=300, deadline=None)
@given(st.lists(nodes, max_size=6), st.integers(0, 8), st.lists(st.lists(nodes, max_size=4), min_size=1, max_size=3))
def test_ready_exactly_when_all_matched_and_every_role_subscribes(subscribers, matched, role_publishers):
    gate = OutputGate('/t', tuple(Role(f'r{i}', f'/p{i}') for i in range(len(role_publishers))))
    view = GateView(matched, subscribers, role_publishers)
    ready = gate.waiting_for(view) == ''
    assert ready == (matched >= len(subscribers) and all(set(p) & set(subscribers) for p in role_publishers))
    # An observer that publishes none of the role topics never opens a gate by itself ...
    with_observer = GateView(matched + 1, subscribers + ['/observer'], role_publishers)
    if not all(set(p) & set(subscribers) for p in role_publishers):
        assert gate.waiting_for(with_observer) != ''
    # ... and, once matched, never closes one.
    if ready:
        assert gate.waiting_for(with_observer) == ''


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.booleans(), st.booleans()), max_size=30))
def test_hold_sends_everything_offered_once_and_in_order(steps):
    """Whatever the graph does, every offered message is sent exactly once, in order, after the gate opened."""
    graph = Graph()
    graph.views = {'/joint_states': GateView(0, [], [[]])}
    sent, lines = [], []
    hold = StartHold([GATE], graph.observe, lines.append)
    offered = 0
    opened = False
    for offer, open_now in steps:
        if open_now:
            graph.views['/joint_states'] = GateView(1, ['/c'], [['/c']])
        if offer:
            hold.offer(lambda k=offered: sent.append(k))
            offered += 1
        hold.poll()
        opened = opened or open_now
        assert sent == (list(range(offered)) if opened else [])
    assert len(lines) <= 2


def test_a_gate_with_a_role_timeout_goes_on_without_the_role_and_says_so():
    graph = Graph()
    gate = OutputGate('/path_speed', (Role('controller', '/joint_speed_desired'),), role_timeout_ns=1000)
    graph.views = {'/path_speed': GateView(1, ['/listener'], [['/sm_replay']])}
    now, lines, sent = [0], [], []
    hold = StartHold([gate], graph.observe, lines.append, now_ns=lambda: now[0])
    assert not hold.offer(lambda: sent.append(0))
    now[0] = 999
    assert not hold.poll() and sent == []
    now[0] = 1000
    hold.poll()
    assert sent == [0] and any('no controller subscribes after' in line for line in lines)


def test_the_first_messages_wait_for_nodes_whose_readers_are_not_known_yet_at_most_the_timeout():
    graph = Graph()
    graph.views = {'/joint_states': GateView(1, ['/c'], [['/c']])}
    now, sent, unknown = [0], [], ['/sm_record']
    hold = StartHold([GATE], graph.observe, lambda line: None, now_ns=lambda: now[0],
                     undiscovered=lambda: unknown, discovery_timeout_ns=500)
    assert not hold.offer(lambda: sent.append(0))
    now[0] = 100
    assert not hold.poll() and sent == []
    unknown.clear()  # the recorder's readers are known now (and, here, not on our topic)
    hold.poll()
    assert sent == [0]
    hold = StartHold([GATE], graph.observe, lambda line: None, now_ns=lambda: now[0],
                     undiscovered=lambda: ['/publisher_only'], discovery_timeout_ns=500)
    sent.clear()
    now[0] = 0
    hold.offer(lambda: sent.append(0))
    now[0] = 499
    hold.poll()
    assert sent == []
    now[0] = 500
    hold.poll()
    assert sent == [0]
