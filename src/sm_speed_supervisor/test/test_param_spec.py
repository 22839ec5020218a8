"""params_check.Param / ParamSpec: one spec per parameter checks values and writes --help and the tables (no rclpy)."""

import math

import pytest

from sm_runtime import params_check
from sm_runtime.params_check import MODE, START_BARRIER, Param, ParamSpec
from sm_speed_supervisor.parameters import SPEC as SUPERVISOR

def test_the_defaults_pass_their_own_spec():
    SUPERVISOR.check(SUPERVISOR.defaults())
    assert SUPERVISOR.by_name['mode'] is MODE and SUPERVISOR.by_name['start_barrier'] is START_BARRIER


@pytest.mark.parametrize('values, says', [
    ({'mode': 'fast'}, "mode must be one of ('lockstep', 'realtime')"),
    ({'realtime_trigger': 'tick'}, 'realtime_trigger must be one of'),
    ({'a_f': math.nan}, 'a_f must be in'),
    ({'a_f': 200.0, 'sample_time': 0.01}, 'a_f * sample_time must be < 1'),
    ({'stale_timeout': 0.0015}, 'stale_timeout must be > 2 x sample_time'),
    ({'joint_names': ['a', 'a']}, 'joint_names must be distinct non-empty names'),
    ({'start_barrier': ['x']}, "start_barrier entry 'x' is not 'topic:N'"),
])
def test_a_value_the_spec_refuses_is_named_with_what_is_allowed(values, says):
    with pytest.raises(ValueError) as info:
        SUPERVISOR.check(dict(SUPERVISOR.defaults(), **values))
    assert says in str(info.value)


def test_live_is_every_parameter_that_is_not_read_only():
    assert SUPERVISOR.live == ('a_f', 'lambda_dot_d', 'sigma_tolerance', 'stale_timeout', 'max_deceleration',
                               'override_acceleration',
                               'lockstep_stale_timeout', 'stamp_window', 'input_limit')


def test_type_range_and_choices_are_consistent_at_construction():
    assert Param('n', 1, 'n', range=(0, 3)).type == 'integer'
    assert Param('f', [0.0], 'f').type == 'double_array'
    assert Param('b', True, 'b').type == 'bool'
    with pytest.raises(TypeError):
        Param('s', 'a', 's', range=(0, 1))
    with pytest.raises(ValueError):
        Param('s', 'c', 's', choices=('a', 'b'))
    with pytest.raises(ValueError):
        ParamSpec([MODE, MODE])


def test_help_and_table_show_every_parameter_with_its_notes():
    table = SUPERVISOR.table().splitlines()
    assert table[:2] == ['| parameter | default | description |', '|---|---|---|']
    assert len(table) == 2 + len(SUPERVISOR.params)
    row = next(r for r in table if r.startswith('| `joint_names`'))
    assert "| `['']` |" in row and row.endswith('(read-only) |')
    row = next(r for r in table if r.startswith('| `stamp_jump`'))
    assert 'range [2, 1000000000], read-only' in row
    help_lines = '\n'.join(SUPERVISOR.help_lines())
    assert "  mode = 'lockstep' (one of 'lockstep', 'realtime', read-only)" in help_lines
    assert "  realtime_trigger = 'event' (one of 'event', 'timer', read-only)" in help_lines
    assert "  a_f = 5.0 (range [1e-09, 1e+06], live)" in help_lines


def test_value_text_quotes_strings_in_lists():
    assert params_check.value_text(['']) == "['']"
    assert params_check.value_text([0.5, 1.0]) == '[0.5, 1]'
    assert params_check.value_text('lockstep') == 'lockstep'
