"""The pairer recovers by itself from hostile input (sm_speed_supervisor.pairing, no rclpy).

Property: no single message, and no sequence of messages a peer sends before the valid stream (real
time: also interleaved with it), leaves the pairer refusing valid pairs for longer than the gap
(the node's stale timeout).
"""

from hypothesis import given, settings
from hypothesis import strategies as st

from sm_speed_supervisor.pairing import MIN_RHYTHM as MIN_RHYTHM_PAIRS
from sm_speed_supervisor.pairing import Half, StampPairer

NAMES = ['a', 'b', 'c']
GOOD = [0.1, -0.2, 0.3]
MS = 1_000_000
GAP = 100 * MS           # the stale timeout
WINDOW = 5_000 * MS      # stamp_window
Y2038 = 2_145_000_000 * 10**9
BOUND = 1e6


def good(payload='valid'):
    return Half(NAMES, GOOD, payload)


def test_a_stamp_far_from_the_clock_is_rejected_counted_and_never_becomes_the_order():
    p = StampPairer(gap_ns=GAP, stamp_window_ns=WINDOW)
    now = 1_000 * MS
    for index in (0, 1):
        out = p.add(index, Y2038, good('bad'), BOUND, now, (now,))
        assert out.rejection.reason == 'stamp_window'
    assert p.last_input_stamp == [None, None] and not p.pending
    assert p.add(0, now, good(), BOUND, now, (now,)).pair is None
    assert p.add(1, now, good(), BOUND, now, (now,)).pair.stamp_ns == now


def test_the_stamp_is_accepted_near_any_of_the_given_clocks():
    p = StampPairer(stamp_window_ns=WINDOW)
    steady, system = 1_000 * MS, 1_700_000_000 * 10**9
    assert p.add(0, system, good(), BOUND, steady, (steady, system)).rejection is None
    assert p.add(0, system + 2 * WINDOW, good(), BOUND, steady, (steady, system)).rejection.reason == 'stamp_window'


def test_on_a_fresh_pairer_one_future_half_locks_out_valid_pairs_no_longer_than_the_gap():
    p = StampPairer(gap_ns=GAP)
    assert p.add(0, Y2038, good('bad'), BOUND, 0).rejection is None
    t = MS
    while p.add(0, t, good(), BOUND, t).rejection is not None or p.add(1, t, good(), BOUND, t).pair is None:
        t += MS
        assert t <= GAP + 2 * MS
    assert p.order_restarts == 1


def test_a_first_pair_of_another_shape_is_forgotten_after_the_gap():
    p = StampPairer(gap_ns=GAP)
    p.add(0, 1, Half(['x'], [0.0]), BOUND, 0)
    assert p.add(1, 1, Half(['x'], [0.0]), BOUND, 0).pair is not None and p.joint_names == ['x']
    t = MS
    while p.add(0, t + 1, good(), BOUND, t).rejection is not None or p.add(1, t + 1, good(), BOUND, t).pair is None:
        t += MS
        assert t <= GAP + 2 * MS
    assert p.joint_names == NAMES


def test_configured_names_are_kept_through_a_restart():
    p = StampPairer(NAMES, gap_ns=GAP)
    p.add(0, 1, good(), BOUND, 0)
    p.add(1, 1, good(), BOUND, 0)
    p.expire(2 * GAP)
    assert p.joint_names == NAMES and p.add(0, 2, Half(['x'], [0.0]), BOUND, 2 * GAP).rejection.reason == 'length'


def test_lockstep_a_2038_pair_then_the_refused_pair_is_offered_again_after_the_gap():
    p = StampPairer(gap_ns=GAP)
    assert p.add(0, Y2038, good('bad'), BOUND, 0).pair is None
    assert p.add(1, Y2038, good('bad'), BOUND, 0).pair is not None
    assert p.add(0, 5 * MS, good(), BOUND, MS).rejection.reason == 'stamp_backwards'
    assert p.add(1, 5 * MS, good(), BOUND, MS).rejection.reason == 'stamp_backwards'
    assert p.expire(GAP - MS) == []                      # before the gap: nothing
    outcomes = p.expire(GAP + 2 * MS)
    assert [o.pair.stamp_ns for o in outcomes if o.pair] == [5 * MS]


# A hostile message: (delay after the previous event, input, stamp kind, stamp offset, shape).
SHAPES = [(NAMES, GOOD), (['x'], [0.0]), ([], []), (NAMES, [float('nan')] * 3), (['a', 'b'], [0.1, 0.2]),
          (list(reversed(NAMES)), GOOD), (NAMES, [1e9] * 3)]
hostile_message = st.tuples(st.integers(0, 20 * MS), st.integers(0, 1), st.sampled_from(['near', 'far', 'zero']),
                            st.integers(-2 * WINDOW, 2 * WINDOW), st.integers(0, len(SHAPES) - 1))


def hostile_stamp(kind, offset, now):
    if kind == 'far':
        return Y2038 + offset
    if kind == 'zero':
        return max(0, offset)
    return max(0, now + offset)


@settings(max_examples=300, deadline=None)
@given(st.lists(hostile_message, max_size=40), st.integers(1, 20))
def test_realtime_valid_pairs_are_served_after_the_hostile_ones_stop_plus_the_gap(hostile, period_ms):
    """The valid stream (stamped with the clock) runs throughout; hostile messages are interleaved."""
    p = StampPairer(gap_ns=GAP, stamp_window_ns=WINDOW)
    period = period_ms * MS
    events, t = [], 10**9
    for delay, index, kind, offset, shape in hostile:
        t += delay
        events.append((t, 0, index, kind, offset, shape))
    hostile_end = t
    end = hostile_end + GAP + 20 * period + 50 * MS
    events += [(k, 1, None, None, None, None) for k in range(10**9, end, period)]
    events.sort(key=lambda e: (e[0], e[1]))
    next_tick = 10**9
    for now, valid, index, kind, offset, shape in events:
        while next_tick <= now:  # the node's watchdog / tick
            p.expire(next_tick, replay=False)  # as the real-time node does
            next_tick += GAP // 2
        if not valid:
            names, values = SHAPES[shape]
            p.add(index, hostile_stamp(kind, offset, now), Half(names, values, 'bad'), BOUND, now, (now,))
            continue
        a = p.add(0, now, good(), BOUND, now, (now,))
        b = p.add(1, now, good(), BOUND, now, (now,))
        if now > hostile_end + GAP + period:
            assert a.pair is not None or b.pair is not None, (now - hostile_end) / MS


@settings(max_examples=300, deadline=None)
@given(st.lists(hostile_message, max_size=40), st.integers(0, 10**12), st.booleans())
def test_lockstep_the_loop_runs_after_any_hostile_prefix(hostile, first_stamp, configured):
    """Lock-step: the controller sends each pair once and waits for its answer; the node's timer calls expire."""
    p = StampPairer(NAMES if configured else None, gap_ns=GAP)
    t = 0
    for delay, index, kind, offset, shape in hostile:
        t += delay
        names, values = SHAPES[shape]
        p.add(index, hostile_stamp(kind, offset, first_stamp), Half(names, values, 'bad'), BOUND, t)
    for k in range(5):
        stamp, sent = first_stamp + k * MS, t
        answered = p.add(0, stamp, good(), BOUND, t).pair or p.add(1, stamp, good(), BOUND, t).pair
        while not answered:
            t += 10 * MS  # the lock-step watchdog period
            answered = any(o.pair is not None and o.pair.stamp_ns == stamp for o in p.expire(t))
            assert t - sent <= GAP + 20 * MS, f'sample {k} waits'
        t += MS


@settings(max_examples=300, deadline=None)
@given(hostile_message, st.integers(0, 9), st.integers(0, 10**12))
def test_lockstep_one_hostile_message_mid_run_never_stops_the_loop(message, at, first_stamp):
    p = StampPairer(gap_ns=GAP)
    delay, index, kind, offset, shape = message
    t = 0
    for k in range(10):
        stamp, sent = first_stamp + k * MS, t
        if k == at:
            names, values = SHAPES[shape]
            p.add(index, hostile_stamp(kind, offset, stamp), Half(names, values, 'bad'), BOUND, t)
        answered = p.add(0, stamp, good(), BOUND, t).pair or p.add(1, stamp, good(), BOUND, t).pair
        while not answered:
            t += 10 * MS
            answered = any(o.pair is not None and o.pair.stamp_ns == stamp for o in p.expire(t))
            assert t - sent <= GAP + 20 * MS, f'sample {k} waits'
        t += MS


def stream_pairs(p, stamps, now=0):
    """Both halves of each stamp; the stamps of the pairs that completed."""
    done = []
    for stamp in stamps:
        p.add(0, stamp, good(), BOUND, now)
        out = p.add(1, stamp, good(), BOUND, now)
        if out.pair is not None:
            done.append(stamp)
    return done


@given(st.sampled_from([0, 1_700_000_000 * 10**9, 12_345 * MS]), st.integers(1, 20))
def test_any_time_base_is_answered_with_the_defaults(origin, period_ms):
    """ROS time, sim time or a sample counter from 0: the rhythm is the stream's own, no clock is asked."""
    p = StampPairer(gap_ns=GAP)
    stamps = [origin + k * period_ms * MS for k in range(50)]
    assert stream_pairs(p, stamps) == stamps


@given(st.integers(4, 20), st.sampled_from([Y2038, 10**9 * 3600]), st.integers(0, 1), st.booleans())
def test_a_far_stamp_mid_stream_is_held_then_discarded_and_counted(before, far, index, both):
    p = StampPairer(gap_ns=GAP)
    stamps = [k * MS for k in range(1, before + 1)]
    assert stream_pairs(p, stamps) == stamps
    for i in ((0, 1) if both else (index,)):
        out = p.add(i, stamps[-1] + far, good('bad'), BOUND)
        assert out.held and out.pair is None and out.rejection is None
    assert p.last_stamp_ns == stamps[-1]
    p.add(0, stamps[-1] + MS, good(), BOUND)
    out = p.add(1, stamps[-1] + MS, good(), BOUND)
    assert out.pair.stamp_ns == stamps[-1] + MS and [r.reason for r in out.discarded] == ['stamp_jump']
    assert p.jumps_discarded == 1 and not p.suspects
    more = [stamps[-1] + k * MS for k in range(2, 40)]
    assert stream_pairs(p, more) == more


def test_a_stream_that_jumps_itself_goes_on_from_the_jump():
    p = StampPairer(gap_ns=GAP)
    assert stream_pairs(p, [k * MS for k in range(1, 10)])
    assert stream_pairs(p, [3600 * 10**9]) == []                 # held
    later = [3600 * 10**9 + k * MS for k in range(1, 10)]
    assert stream_pairs(p, later) == later and p.jumps_followed == 1 and p.jumps_discarded == 0
    assert not p.suspects and p.last_stamp_ns == later[-1]


def test_lockstep_a_jump_answered_after_the_gap_is_undone_by_the_earlier_rhythm():
    p = StampPairer(gap_ns=GAP)
    assert stream_pairs(p, [k * MS for k in range(1, 6)], now=0)
    assert stream_pairs(p, [Y2038], now=0) == []                  # held: the controller waits for its answer
    assert p.expire(GAP // 2) == []
    answered = [o.pair.stamp_ns for o in p.expire(2 * GAP) if o.pair]
    assert answered == [Y2038]                                    # a jumping lock-step stream is not stuck
    first = p.add(0, 6 * MS, good(), BOUND, 2 * GAP)               # the rhythm from before: the jump is undone
    out = p.add(1, 6 * MS, good(), BOUND, 2 * GAP)
    assert out.pair.stamp_ns == 6 * MS and [r.reason for r in first.discarded + out.discarded] == ['stamp_jump']
    assert stream_pairs(p, [k * MS for k in range(7, 20)], now=2 * GAP) == [k * MS for k in range(7, 20)]


def test_a_flood_of_far_stamps_between_valid_pairs_never_keeps_one_out():
    p = StampPairer(gap_ns=GAP)
    assert stream_pairs(p, [k * MS for k in range(1, 6)])
    for k in range(6, 200):
        for j in range(3):
            p.add(j % 2, Y2038 + k * 10 + j, good('bad'), BOUND)
        assert stream_pairs(p, [k * MS]) == [k * MS]
        assert len(p.suspects) <= 8


far_or_old = st.tuples(st.integers(0, 1), st.sampled_from(['far', 'old']), st.integers(0, 2 * WINDOW),
                       st.integers(0, len(SHAPES) - 1))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.lists(far_or_old, max_size=6), min_size=1, max_size=30), st.integers(0, 10**12))
def test_lockstep_valid_pairs_between_far_or_old_hostile_ones_are_answered_at_once(bursts, first_stamp):
    """Once the stream has its rhythm, far-future and old stamps of any shape keep no valid pair waiting."""
    p = StampPairer(gap_ns=GAP)
    stamps = [first_stamp + k * MS for k in range(MIN_RHYTHM_PAIRS)]
    assert stream_pairs(p, stamps) == stamps
    k = len(stamps)
    for burst in bursts:
        for index, kind, offset, shape in burst:
            names, values = SHAPES[shape]
            stamp = Y2038 + offset if kind == 'far' else max(0, p.last_stamp_ns - offset)
            p.add(index, stamp, Half(names, values, 'bad'), BOUND)
        stamp = first_stamp + k * MS
        assert stream_pairs(p, [stamp]) == [stamp]
        k += 1


def test_on_a_fresh_pairer_a_far_first_pair_gives_way_to_a_stream_behind_it():
    """No rhythm yet to judge the first pair by: pairs with a rhythm of their own behind it restart the order."""
    p = StampPairer(gap_ns=GAP)
    assert stream_pairs(p, [Y2038]) == [Y2038]
    stamps = [k * MS for k in range(1, 30)]
    answered = stream_pairs(p, stamps)
    assert answered == stamps[MIN_RHYTHM_PAIRS - 1:] and p.jumps_discarded == 1
