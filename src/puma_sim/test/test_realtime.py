"""The real-time tick schedule and tick record (puma_sim.realtime), without rclpy."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from puma_sim.realtime import RealtimeStats, TickSchedule


def test_on_time_ticks_integrate_one_sample_each():
    schedule = TickSchedule(1_000_000, 5_000)
    assert schedule.remaining(0) == 5_000
    assert schedule.tick(5_000) == 1 and schedule.deadline_ns == 1_005_000
    assert schedule.tick(1_005_100) == 1 and schedule.deadline_ns == 2_005_000  # 100 ns late: still one
    assert schedule.tick(4_500_000) == 3 and schedule.deadline_ns == 5_005_000  # 2 periods overrun: 2 skipped
    with pytest.raises(ValueError):
        TickSchedule(0, 0)


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 10_000_000), st.integers(0, 10**12),
       st.lists(st.integers(0, 50_000_000), min_size=1, max_size=40))
def test_deadlines_stay_on_the_grid_and_every_period_is_integrated(period, start, lateness):
    """Whatever the lateness of each tick, deadlines stay on start + k*Ts, the next one is after now, and
    the samples integrated add up to the grid points passed."""
    schedule = TickSchedule(period, start)
    total = 0
    for late in lateness:
        now = schedule.deadline_ns + late
        steps = schedule.tick(now)
        total += steps
        assert steps == 1 + late // period
        assert (schedule.deadline_ns - start) % period == 0
        assert now < schedule.deadline_ns <= now + period
        assert total == (schedule.deadline_ns - start) // period


def test_stats_count_misses_and_skips_from_the_first_command_and_drop_the_tail():
    stats = RealtimeStats()
    stats.tick(0, False, 0, False)
    for k in range(1, 6):
        stats.tick(k * 1_000_000, k != 2, 1 if k == 4 else 0, True)
    stats.tick(6_000_000, False, 3, True)  # after the last on-time tick: left out
    s = stats.summary()
    assert s['ticks'] == 5 and s['deadline_misses'] == 1 and s['skipped_samples'] == 1
    assert s['period_max_s'] == pytest.approx(1e-3)


def test_timer_slack_is_set_for_this_thread_on_linux():
    import sys
    from puma_sim.realtime import set_timer_slack_ns
    if not sys.platform.startswith('linux'):
        set_timer_slack_ns(1)  # elsewhere: nothing, and no error
        return
    set_timer_slack_ns(1)
    with open('/proc/self/timerslack_ns') as f:  # the main thread's, which pytest runs this on
        assert f.read().strip() == '1'
