"""The shared input check (validation.py): every reason, and fuzzing with random and adversarial input."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sm_runtime.validation import (REASONS, Freshness, InputMonitor, Rejection, check_names,
                                   check_positive, check_vector)

NAMES = [f'j{i}' for i in range(6)]
GOOD = [0.1, -0.2, 0.3, 0.0, 5.0, -1e3]


def reason(*args, **kwargs):
    r = check_vector(*args, **kwargs)
    return None if r is None else r.reason


def test_accepts_a_good_message():
    assert check_vector(GOOD, NAMES, 10, expected_names=NAMES, bound=1e6, last_stamp_ns=9) is None
    assert check_vector(GOOD, [], None) is None  # unnamed, no stamp, no expectation


@pytest.mark.parametrize('kwargs, expected', [
    (dict(values=[], names=[]), 'empty'),
    (dict(values=GOOD[:5], names=NAMES[:5], expected_names=NAMES), 'length'),
    (dict(values=GOOD, names=NAMES[:5]), 'length'),
    (dict(values=GOOD, names=NAMES[::-1], expected_names=NAMES), 'names'),
    (dict(values=GOOD, names=[], expected_names=NAMES), 'names'),
    (dict(values=GOOD[:5] + [math.nan], names=NAMES), 'non_finite'),
    (dict(values=GOOD[:5] + [-math.inf], names=NAMES), 'non_finite'),
    (dict(values=GOOD[:5] + [2e6], names=NAMES, bound=1e6), 'magnitude'),
    (dict(values=GOOD, names=NAMES, stamp_ns=5, last_stamp_ns=5), 'stamp_repeated'),
    (dict(values=GOOD, names=NAMES, stamp_ns=4, last_stamp_ns=5), 'stamp_backwards'),
    (dict(values=GOOD, names=NAMES, stamp_ns=6, last_stamp_ns=5, expected_stamp_ns=7), 'stamp_unexpected'),
])
def test_each_reason(kwargs, expected):
    r = check_vector(kwargs.pop('values'), kwargs.pop('names'), kwargs.pop('stamp_ns', None), **kwargs)
    assert isinstance(r, Rejection) and r.reason == expected and r.reason in REASONS
    assert '\n' not in r.detail and 0 < len(r.detail) < 200


def test_repeat_allowed_when_asked():
    assert check_vector(GOOD, NAMES, 5, last_stamp_ns=5, allow_repeat=True) is None
    assert reason(GOOD, NAMES, 4, last_stamp_ns=5, allow_repeat=True) == 'stamp_backwards'


def test_parameter_checks_say_what_is_allowed():
    check_positive('a', 1.0)
    check_positive('a', 0.0, strict=False)
    import numpy as np
    check_positive('a', np.float32(2.0))  # numpy scalars are numbers too
    for bad in (0.0, -1.0, math.nan, math.inf, True, 'x'):
        with pytest.raises(ValueError, match='a must be a finite number > 0'):
            check_positive('a', bad)
    with pytest.raises(ValueError, match='< 1'):
        check_positive('a', 1.0, upper=1.0)
    check_names('n', ['a', 'b'], 2)
    for bad in (['a'], ['a', 'a'], ['a', '']):
        with pytest.raises(ValueError, match='n must be 2 distinct non-empty names'):
            check_names('n', bad, 2)


def test_monitor_counts_every_rejection_and_rate_limits_the_log():
    lines, now = [], [0.0]
    monitor = InputMonitor(lines.append, throttle_s=1.0, clock=lambda: now[0])
    for i in range(100):
        now[0] = i * 0.05  # 5 s in all
        monitor.reject('topic_a', Rejection('non_finite', 'x'))
    monitor.reject('topic_b', Rejection('names', 'y'))
    assert monitor.counts == {('topic_a', 'non_finite'): 100, ('topic_b', 'names'): 1}
    assert monitor.total == 101
    a_lines = [line for line in lines if line.startswith('topic_a')]
    assert len(a_lines) == 5  # once a second
    assert a_lines[0] == 'topic_a: message rejected (non_finite): x'
    assert '(19 more since the last report)' in a_lines[1]
    assert any(line.startswith('topic_b: message rejected (names)') for line in lines)
    kv = dict(monitor.key_values())
    assert kv['rejected'] == '101' and kv['rejected/non_finite'] == '100' and kv['rejected/empty'] == '0'
    assert kv['rejected/topic_a/non_finite'] == '100' and kv['rejected/topic_b/names'] == '1'
    assert all(f'rejected/{r}' in kv for r in REASONS)


def test_freshness():
    f = Freshness(100)
    assert not f.stale(10**9) and f.age_ns(5) is None  # never arrived: waiting, not stale
    assert Freshness(100, stale_before_first=True).stale(0)
    f.touch(1000)
    assert not f.stale(1100) and f.stale(1101) and f.age_ns(1101) == 101


# Fuzzing -----------------------------------------------------------------------------------------
floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
adversarial = st.sampled_from([0.0, -0.0, 1e6, -1e6, 1e6 + 1e-6, 5e-324, 1.7976931348623157e308, math.nan,
                               -math.inf, math.inf])
values = st.lists(st.one_of(floats, adversarial), max_size=10)
names = st.one_of(st.just(NAMES), st.lists(st.sampled_from(NAMES + ['', 'x', 'j0']), max_size=8))
stamps = st.one_of(st.none(), st.integers(min_value=-2**63, max_value=2**63))


@settings(max_examples=3000, deadline=None)
@given(values, names, stamps, stamps, st.booleans(), st.floats(min_value=1e-6, max_value=1e300))
def test_fuzz_accepted_means_safe(vals, msg_names, stamp, last, allow_repeat, bound):
    """Whatever comes in: never raises; accepted means the right length and names, all finite within
    the bound, and stamps in order; a rejection has a known reason and a one-line detail."""
    r = check_vector(vals, msg_names, stamp, expected_names=NAMES, bound=bound, last_stamp_ns=last,
                     allow_repeat=allow_repeat)
    if r is None:
        assert len(vals) == 6 and list(msg_names) == NAMES
        assert all(math.isfinite(v) and abs(v) <= bound for v in vals)
        if stamp is not None and last is not None:
            assert stamp > last or (allow_repeat and stamp == last)
    else:
        assert r.reason in REASONS and '\n' not in r.detail and len(r.detail) < 400


@settings(max_examples=1000, deadline=None)
@given(values, st.lists(st.text(max_size=4), max_size=10), stamps)
def test_fuzz_no_expectation(vals, msg_names, stamp):
    r = check_vector(vals, msg_names, stamp)
    if r is None:
        assert vals and all(math.isfinite(v) for v in vals) and (not msg_names or len(msg_names) == len(vals))
