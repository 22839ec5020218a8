"""override: the operator's factor s, its rate limit, stamped commands and the pause (no rclpy)."""

import math

import pytest
from hypothesis import given, strategies as st

from sm_speed_supervisor.override import SpeedOverride, check_override, override_step


@pytest.mark.parametrize('value, reason', [(-0.01, 'magnitude'), (1.5, 'magnitude'), (math.nan, 'non_finite'),
                                           (math.inf, 'non_finite'), ('x', 'non_finite')])
def test_out_of_range_or_non_finite_values_are_rejected_with_a_reason(value, reason):
    assert check_override(value).reason == reason


@pytest.mark.parametrize('value', [0.0, 0.3, 1.0])
def test_values_in_the_unit_interval_are_accepted(value):
    assert check_override(value) is None


@given(st.floats(0, 1), st.lists(st.floats(0, 1), min_size=1, max_size=200),
       st.floats(1e-4, 0.5), st.floats(1e-4, 0.5))
def test_s_never_steps_beyond_the_bounds_and_reaches_each_target(s0, targets, down, up):
    override = SpeedOverride(s0)
    for target in targets:
        override.command(target)
        before = override.s
        s = override.step(0, down, up)
        assert -down - 1e-15 <= s - before <= up + 1e-15
        assert 0.0 <= s <= 1.0
    for _ in range(int(1 / min(down, up)) + 2):
        override.step(0, down, up)
    assert override.s == targets[-1]


def test_override_step_moves_toward_the_target_and_stops_on_it():
    assert override_step(1.0, 0.3, 0.25, 0.1) == 0.75
    assert override_step(0.4, 0.3, 0.25, 0.1) == 0.3
    assert override_step(0.0, 1.0, 0.25, 0.1) == 0.1
    assert override_step(0.95, 1.0, 0.25, 0.1) == 1.0


def test_a_stamped_command_is_in_force_from_the_first_answer_at_or_after_its_stamp():
    override = SpeedOverride()
    override.command(0.3, stamp_ns=5_000)
    override.command(0.0, stamp_ns=9_000)
    in_force = []
    for stamp in range(1_000, 12_000, 1_000):
        override.step(stamp, 1.0, 1.0)  # steps large enough to follow at once
        in_force.append((stamp, override.s))
    assert in_force == [(1000, 1.0), (2000, 1.0), (3000, 1.0), (4000, 1.0), (5000, 0.3), (6000, 0.3), (7000, 0.3),
                        (8000, 0.3), (9000, 0.0), (10000, 0.0), (11000, 0.0)]
    assert override.applied == 2 and not override.pending and override.late == 0


def test_a_stamped_command_for_an_answered_pair_is_late_counted_and_applied_next():
    override = SpeedOverride()
    override.command(0.5, stamp_ns=3_000, answered_stamp_ns=4_000)
    assert override.late == 1
    override.step(5_000, 1.0, 1.0)
    assert override.s == 0.5


def test_an_unstamped_command_applies_at_the_next_answer_before_later_stamped_ones():
    override = SpeedOverride()
    override.command(0.2, stamp_ns=10_000)
    override.command(0.6)
    override.step(1_000, 1.0, 1.0)
    assert override.s == 0.6 and override.commanded == 0.6
    override.step(10_000, 1.0, 1.0)
    assert override.s == 0.2


def test_pause_ramps_to_zero_and_resume_returns_to_the_commanded_value():
    override = SpeedOverride()
    override.command(0.8)
    override.step(0, 0.1, 0.1)
    override.pause(True)
    values = [override.step(0, 0.1, 0.05) for _ in range(12)]
    assert values[-1] == 0.0 and all(b < a or b == 0.0 for a, b in zip(values, values[1:]))
    override.pause(False)
    values = [override.step(0, 0.1, 0.05) for _ in range(20)]
    assert values[-1] == pytest.approx(0.8) and override.commanded == 0.8
    kv = dict(override.key_values())
    assert kv['paused'] is False and kv['speed_override'] == pytest.approx(0.8)
