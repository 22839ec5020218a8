"""Input watch, graceful stop and period check (sm_runtime.liveness), without rclpy."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sm_runtime.liveness import (DEFAULT_STOP_SAMPLES, InputWatch, PeriodCheck, resolve_max_deceleration,
                                 resolve_stale_timeout, stop_ramp, stopping_distance)


def test_inputs_go_stale_once_per_gap_and_come_back():
    w = InputWatch(100)
    assert not w.check(10_000)  # nothing arrived yet: waiting, not stale
    assert not w.arrived(0)
    assert not w.check(100) and w.check(101) and w.stale and w.stale_events == 1
    assert not w.check(500)  # counted once
    assert w.arrived(600) and not w.stale
    assert not w.arrived(650)
    assert w.check(800) and w.stale_events == 2


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 50), st.booleans()), max_size=60), st.integers(1, 40))
def test_stale_exactly_when_the_last_arrival_is_older_than_the_timeout(steps, timeout):
    w = InputWatch(timeout)
    now, last, events = 0, None, 0
    for dt, arrives in steps:
        now += dt
        if arrives:
            back = w.arrived(now)
            assert back == (events > 0 and was_stale)
            last = now
        became = w.check(now)
        expected = last is not None and now - last > timeout
        events += became
        was_stale = w.stale
        assert w.stale == expected and w.stale_events == events


def test_the_default_deceleration_stops_lambda_dot_d_in_the_default_number_of_samples():
    a = resolve_max_deceleration(0.0, 5.0, 1e-3)
    assert a == pytest.approx(5.0 / (DEFAULT_STOP_SAMPLES * 1e-3))
    ramp = stop_ramp(5.0, a, 1e-3)
    assert len(ramp) == DEFAULT_STOP_SAMPLES and ramp[-1] == 0.0
    assert resolve_max_deceleration(7.0, 5.0, 1e-3) == 7.0
    assert stopping_distance(5.0, a) == pytest.approx(5.0 ** 2 / (2 * a))
    assert sum(v * 1e-3 for v in ramp) <= stopping_distance(5.0, a)  # the sampled ramp travels less


def test_stale_timeout_defaults_to_ten_samples_and_must_exceed_two():
    assert resolve_stale_timeout(0.0, 4e-3) == pytest.approx(0.04)
    assert resolve_stale_timeout(0.05, 4e-3) == 0.05
    for bad in (0.008, 0.001, -1.0, float('nan')):
        with pytest.raises(ValueError, match='stale_timeout'):
            resolve_stale_timeout(bad, 4e-3)


ramp_params = dict(max_deceleration=st.floats(1e-3, 1e4), sample_time=st.floats(1e-5, 0.1),
                   lambda_dot_d=st.floats(1e-3, 100.0))


@settings(max_examples=200, deadline=None)
@given(samples=st.floats(0.0, 1000.0), **{k: v for k, v in ramp_params.items() if k != 'lambda_dot_d'})
def test_the_stop_ramp_ends_at_zero_in_bounded_steps(samples, max_deceleration, sample_time):
    lambda_dot = samples * max_deceleration * sample_time
    ramp = stop_ramp(lambda_dot, max_deceleration, sample_time)
    values = [lambda_dot] + ramp
    assert values[-1] == 0.0 and all(v >= 0.0 for v in values)
    assert all(0.0 <= a - b <= max_deceleration * sample_time * (1 + 1e-12) for a, b in zip(values, values[1:]))
    assert len(ramp) <= samples + 2  # ceil(lambda_dot / (a Ts)), one more for rounding


def test_a_period_four_times_the_sample_time_is_reported_once():
    check = PeriodCheck(1_000_000, window=10)
    stamps = [k * 4_000_000 for k in range(30)]
    verdicts = [check.add(s) for s in stamps]
    assert verdicts.index(True) == 10 and sum(verdicts) == 1  # once the window is full, once
    assert check.mismatch and check.median_ns == 4_000_000


@settings(max_examples=200, deadline=None)
@given(st.floats(0.5, 2.0), st.lists(st.integers(-50_000, 50_000), min_size=25, max_size=80))
def test_the_median_period_is_within_the_band_exactly_when_not_reported(ratio, jitter):
    ts = 1_000_000
    check = PeriodCheck(ts, window=20)
    stamp = 0
    for j in jitter:
        stamp += int(ratio * ts) + j
        check.add(stamp)
    assert check.median_ns is not None
    assert check.mismatch == (abs(check.median_ns - ts) > 0.25 * ts)


def test_a_new_consumer_holds_for_the_settle_time():
    from sm_runtime.liveness import ConsumerHold
    h = ConsumerHold(300)
    assert h.update(0, 0) == (False, False)
    assert h.update(10, 1) == (True, True)
    assert h.update(309, 1) == (False, True)
    assert h.update(310, 1) == (False, False)
    assert h.update(400, 0) == (False, False)  # one left: no hold
    assert h.update(500, 1) == (True, True)    # it (or another) matched again
