"""supervision and modes: each mode's behaviour on plain data (no rclpy): answers, stale ramps, shutdown, consumers, sources."""

import numpy as np
import pytest
from joint_state_cdr import JointStateData

from sm_speed_supervisor.parameters import SPEC
from sm_speed_supervisor.modes import Lockstep, RealtimeEvent, RealtimeTimer, runtime_class
from sm_speed_supervisor.supervision import ERROR, ConsumerCount

TS = 0.001
NAMES = ['a', 'b']


class Log:
    def __init__(self):
        self.lines = []

    def info(self, text, **_):
        self.lines.append(('info', text))

    warning = error = info


class Timer:
    """A steady-clock timer the test fires by hand."""

    def __init__(self, period, callback):
        self.timer_period_ns, self.callback, self.canceled = int(round(period * 1e9)), callback, False

    def cancel(self):
        self.canceled = True

    def reset(self):
        self.canceled = False

    def is_canceled(self):
        return self.canceled


class Timers:
    def __init__(self):
        self.made = []

    def create(self, period, callback):
        self.made.append(Timer(period, callback))
        return self.made[-1]

    def destroy(self, timer):
        self.made.remove(timer)


class Outputs:
    """The node's side: what was published, and a graph the test sets."""

    def __init__(self):
        self.speeds, self.states, self.diag = [], [], []
        self.readers, self.writers = set(), set()

    def path_speed(self, lambda_dot, stamp_ns, stamped_first):
        self.speeds.append((lambda_dot, stamp_ns))

    def state(self, stamp_ns, names, values):
        self.states.append((stamp_ns, list(names), np.asarray(values)))

    def diagnostics(self, level, message, key_values):
        self.diag.append((level, message, dict(key_values)))

    def holding(self):
        return False

    def clocks(self, steady_ns):
        return [('the steady clock', steady_ns)]

    def subscribers(self):
        return len(self.readers)

    def consumer_endpoints(self):
        return self.readers, self.writers

    def flush(self, lockstep):
        self.flushed = lockstep


class Clock:
    def __init__(self):
        self.ns = 0

    def __call__(self):
        return self.ns


def make(mode='lockstep', trigger='event', **overrides):
    values = dict(SPEC.defaults(), mode=mode, realtime_trigger=trigger, sample_time=TS, a_f=100.0,
                  lambda_dot_d=2.0, joint_names=NAMES, **overrides)
    SPEC.check(values)
    out, clock, log = Outputs(), Clock(), Log()
    runtime = runtime_class(mode, trigger)(values, out, log, clock)
    timers = Timers()
    runtime.attach(timers)
    return runtime, out, clock, timers


def pair(runtime, k, desired=(0.1, 0.2), saturated=None):
    stamp = k * 1_000_000
    for index, v in enumerate((desired, desired if saturated is None else saturated)):
        runtime.on_input(JointStateData(stamp, '', NAMES, np.zeros(0), np.asarray(v, dtype=float), np.zeros(0)), index)


def test_runtime_class_follows_mode_and_trigger():
    assert runtime_class('lockstep', 'timer') is Lockstep
    assert runtime_class('realtime', 'event') is RealtimeEvent
    assert runtime_class('realtime', 'timer') is RealtimeTimer


def test_lockstep_answers_every_pair_with_its_stamp_and_the_filter_of_eq_22():
    runtime, out, _, _ = make()
    for k in range(5):
        pair(runtime, k)
    assert [s for _, s in out.speeds] == [k * 1_000_000 for k in range(5)]
    f_sm = 0.0
    for lambda_dot, _ in out.speeds:  # sigma = 0: u = 1 every sample, f_SM rises by eq. (22)
        f_sm = (1 - 100.0 * TS) * f_sm + 100.0 * TS
        assert lambda_dot == pytest.approx(2.0 * f_sm, rel=1e-12)
    assert [names for _, names, _ in out.states][0] == ['f_sm', 'u', 'lambda_dot', 'sigma/a', 'sigma/b']


def test_lockstep_pause_is_reported_and_changes_nothing():
    runtime, out, clock, timers = make()
    pair(runtime, 0)
    f_sm, answers = runtime.core.f_sm, len(out.speeds)
    clock.ns += 2_000_000_000  # past lockstep_stale_timeout
    timers.made[0].callback()
    assert runtime.stale and runtime.status() == (ERROR, 'stale input')
    assert runtime.core.f_sm == f_sm and len(out.speeds) == answers
    pair(runtime, 1)
    assert not runtime.stale and len(out.speeds) == answers + 1


def test_realtime_stale_inputs_ramp_the_path_speed_to_zero_within_max_deceleration():
    runtime, out, clock, timers = make('realtime', max_deceleration=100.0, consumer_settle_time=0.0)
    for k in range(300):
        clock.ns = k * 1_000_000
        pair(runtime, k)
    before = runtime.core.lambda_dot
    assert before > 1.0
    watchdog, stop = timers.made
    assert stop.is_canceled()
    clock.ns += 1_000_000_000
    watchdog.callback()
    assert runtime.stale and not stop.is_canceled()
    values = [before]
    while not stop.is_canceled():
        stop.callback()
        values.append(out.speeds[-1][0])
    assert values[-1] == 0.0
    steps = np.diff(values)
    assert np.all(steps <= 0.0) and np.all(-steps <= 100.0 * TS + 1e-12)
    clock.ns += 1_000_000
    pair(runtime, 10_000)  # back: eq. (22) continues from 0 (the stamp order started afresh)
    assert not runtime.stale and stop.is_canceled() and 0.0 < out.speeds[-1][0] < before


def test_realtime_shutdown_ramps_to_zero_one_value_per_sample():
    runtime, out, clock, _ = make('realtime', consumer_settle_time=0.0)
    for k in range(300):
        pair(runtime, k)
    slept, now = [], [0]

    def sleep(s):
        slept.append(s)
        now[0] += int(s * 1e9)
    runtime.sleep, runtime.monotonic_ns = sleep, lambda: now[0]
    start = len(out.speeds)
    runtime.close()
    ramp = [v for v, _ in out.speeds[start:]]
    assert ramp[-1] == 0.0 and all(a >= b for a, b in zip(ramp, ramp[1:]))
    assert len(slept) == len(ramp) and sum(slept) == pytest.approx(len(ramp) * TS)
    assert out.flushed is False


def test_a_new_consumer_holds_the_path_speed_at_zero_then_f_sm_ramps_from_zero():
    runtime, out, clock, _ = make('realtime', consumer_settle_time=0.01)
    pair(runtime, 0)
    out.readers, out.writers = {('/', 'controller'), ('/', 'monitor')}, {('/', 'controller')}
    held = []
    for k in range(1, 30):
        clock.ns = k * 1_000_000
        pair(runtime, k)
        held.append(out.speeds[-1][0] == 0.0)
    assert all(held[:9]) and not any(held[11:])  # 10 ms settle at 1 ms per pair


def test_a_monitor_is_no_consumer():
    count = ConsumerCount()
    assert count.count(0, 1, 0, lambda: ({('/', 'echo')}, {('/', 'controller')})) == 0
    assert count.count(1, 2, 0, lambda: ({('/', 'echo'), ('/', 'c')}, {('/', 'c')})) == 1


def test_two_publishers_on_an_input_ramp_the_path_speed_to_zero_and_are_an_error():
    runtime, out, _, _ = make()
    for k in range(200):
        pair(runtime, k)
    before = out.speeds[-1][0]
    runtime.set_publishers({'joint_speed_desired': 2, 'joint_speed_saturated': 1},
                           {'joint_speed_desired': '/jsd', 'joint_speed_saturated': '/jss'})
    for k in range(200, 400):
        pair(runtime, k)
    ramp = [v for v, _ in out.speeds[-200:]]
    assert ramp[0] < before and ramp[-1] == 0.0 and all(a >= b for a, b in zip(ramp, ramp[1:]))
    assert runtime.status() == (ERROR, 'multiple publishers on joint_speed_desired')


def test_timer_trigger_applies_eq_22_once_per_tick_to_the_newest_pair():
    runtime, out, clock, timers = make('realtime', 'timer', consumer_settle_time=0.0)
    for k in range(10):  # a burst between two ticks
        pair(runtime, k)
    assert out.speeds == []
    timers.made[0].callback()
    assert runtime.pairs == 1 and out.speeds[-1] == (pytest.approx(2.0 * 100.0 * TS), 9_000_000)


def test_a_live_change_reaches_the_core_and_the_watchdog():
    runtime, _, _, timers = make('realtime')
    live = {name: value for name, value in dict(SPEC.defaults(), sample_time=TS).items() if name in SPEC.live}
    runtime.set_live(dict(live, a_f=50.0, stale_timeout=0.5))
    assert runtime.core.a_f == 50.0
    assert [t.timer_period_ns for t in timers.made] == [1_000_000, 250_000_000]


# the operator's speed override ---------------------------------------------------------------
def override_message(stamp_ns, value, names=('speed_override',)):
    return JointStateData(stamp_ns, '', list(names), np.asarray([value], dtype=float), np.zeros(0), np.zeros(0))


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_the_override_scales_the_path_speed_within_the_rate_bounds(mode):
    runtime, out, _, _ = make(mode, max_deceleration=50.0, override_acceleration=10.0)
    for k in range(200):
        pair(runtime, k)
    assert out.speeds[-1][0] == pytest.approx(2.0, rel=1e-6)  # f_SM at 1, s = 1
    runtime.on_override(0.3)
    for k in range(200, 400):
        pair(runtime, k)
    speeds = [v for v, _ in out.speeds]
    steps = np.diff(speeds[199:])
    assert steps.min() >= -50.0 * TS - 1e-12 and speeds[-1] == pytest.approx(0.6, rel=1e-6)
    runtime.on_override(1.0)
    for k in range(400, 800):
        pair(runtime, k)
    steps = np.diff([v for v, _ in out.speeds][399:])
    assert steps.max() <= 10.0 * TS + 1e-12 and out.speeds[-1][0] == pytest.approx(2.0, rel=1e-6)
    runtime.publish_diagnostics()
    assert out.diag[-1][2]['speed_override'] == pytest.approx(1.0)


def test_lockstep_override_by_stamp_gives_the_same_numbers_whenever_the_message_arrives():
    def run(arrival_k):
        runtime, out, _, _ = make()
        for k in range(300):
            if k == arrival_k:
                runtime.on_override_stamped(override_message(150 * 1_000_000, 0.3))
            pair(runtime, k)
        return [v for v, _ in out.speeds]
    early, late = run(0), run(149)
    assert early == late and early[149] > early[150] and early[-1] == pytest.approx(0.6, rel=1e-6)


def test_bad_override_values_are_rejected_counted_and_change_nothing():
    runtime, out, _, _ = make()
    for value in (1.2, -0.1, float('nan')):
        runtime.on_override(value)
    runtime.on_override_stamped(override_message(0, 0.5, names=('other',)))
    runtime.on_override_stamped(override_message(0, float('inf')))
    for k in range(100):
        pair(runtime, k)
    assert runtime.override.s == 1.0 and runtime.monitor.total == 5
    kv = dict(runtime.monitor.key_values())
    assert kv['rejected/speed_override/magnitude'] == '2' and kv['rejected/speed_override_stamped/names'] == '1'


def test_pause_ramps_the_path_speed_to_zero_and_resume_brings_it_back():
    runtime, out, _, _ = make()
    for k in range(100):
        pair(runtime, k)
    runtime.set_paused(True)
    for k in range(100, 300):
        pair(runtime, k)
    assert out.speeds[-1][0] == 0.0 and runtime.status()[1] == 'paused'
    runtime.set_paused(False)
    for k in range(300, 3000):
        pair(runtime, k)
    assert out.speeds[-1][0] == pytest.approx(2.0, rel=1e-6) and runtime.status()[1] != 'paused'


def test_inactive_answers_zero_activate_rises_from_zero_deactivate_ramps_down_and_holds():
    runtime, out, _, _ = make()
    runtime.set_active(False, at_once=True)
    for k in range(10):
        pair(runtime, k)
    assert [v for v, _ in out.speeds] == [0.0] * 10
    runtime.set_active(True)
    for k in range(10, 400):
        pair(runtime, k)
    rising = [v for v, _ in out.speeds[10:]]
    assert 0.0 < rising[0] and all(b > a for a, b in zip(rising, rising[1:]))
    runtime.set_active(False)
    for k in range(400, 450):
        pair(runtime, k)
    falling = [v for v, _ in out.speeds[399:]]
    down = runtime.max_deceleration() * TS
    assert min(b - a for a, b in zip(falling, falling[1:])) >= -down - 1e-12
    assert falling[-1] == 0.0 and falling.index(0.0) < 30
