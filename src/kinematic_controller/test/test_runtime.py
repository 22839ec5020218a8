"""kinematic_controller.runtime: each mode's behaviour on plain data (no rclpy)."""

import numpy as np
import pytest
from joint_state_cdr import JointStateData

from kinematic_controller.parameters import SPEC
from kinematic_controller.runtime import ERROR, Lockstep, RealtimeEvent, RealtimeTimer, runtime_class
from puma_description import kinematics

TS = 0.001
Q0 = kinematics.ikine(np.array([0.68, -0.25, 0.19, 0.2, np.pi - 0.2, 0.1]), 'run')


class Log:
    def __init__(self):
        self.lines = []

    def info(self, text, **_):
        self.lines.append(text)

    warning = info


class Outputs:
    def __init__(self):
        self.pairs, self.zeros, self.states, self.marker_stamps, self.diag = [], [], [], [], []
        self.finished = False
        self.hold = False

    def speeds(self, stamp_ns, q_dot_d, q_dot_ds):
        self.pairs.append((stamp_ns, np.asarray(q_dot_d), np.asarray(q_dot_ds)))

    def zero_command(self, stamp_ns, zero):
        self.zeros.append((stamp_ns, zero))

    def markers(self, stamp_ns, point):
        self.marker_stamps.append(stamp_ns)

    def state(self, stamp_ns, values):
        self.states.append((stamp_ns, np.asarray(values)))

    def diagnostics(self, level, message, key_values):
        self.diag.append((level, message, dict(key_values)))

    def holding(self):
        return self.hold

    def finish(self):
        self.finished = True


class Clock:
    ns = 0

    def __call__(self):
        return self.ns


def make(mode='lockstep', trigger='timer', **overrides):
    values = dict(SPEC.defaults(), mode=mode, realtime_trigger=trigger, **overrides)
    SPEC.check(values)
    out, clock = Outputs(), Clock()
    return runtime_class(mode, trigger)(values, out, Log(), clock), out, clock


def joint_state(k, q=Q0):
    return JointStateData(k * 1_000_000, '', list(kinematics.JOINT_NAMES), np.asarray(q, dtype=float),
                          np.zeros(0), np.zeros(0))


def test_runtime_class_follows_mode_and_trigger():
    assert runtime_class('lockstep', 'event') is Lockstep
    assert runtime_class('realtime', 'event') is RealtimeEvent
    assert runtime_class('realtime', 'timer') is RealtimeTimer


def test_lockstep_sample_k_waits_for_the_kth_path_speed_and_sample_0_uses_0():
    runtime, out, _ = make()
    runtime.on_joint_states(joint_state(0))
    assert len(out.pairs) == 1 and out.states[0][1][1] == 0.0  # lambda_dot of sample 0
    runtime.on_joint_states(joint_state(1))
    assert len(out.pairs) == 1 and runtime.schedule.waiting_for() == 'path_speed'
    runtime.on_path_speed(0.5)
    assert [s for s, _, _ in out.pairs] == [0, 1_000_000] and out.states[1][1][1] == 0.5


def test_lockstep_a_rejected_path_speed_holds_the_path_and_keeps_the_count():
    runtime, out, _ = make()
    runtime.on_joint_states(joint_state(0))
    runtime.on_joint_states(joint_state(1))
    runtime.on_path_speed(float('nan'))
    assert len(out.pairs) == 2 and out.states[1][1][1] == 0.0
    assert runtime.monitor.total == 1


def test_lockstep_a_wait_is_reported_stale_only_after_the_start_and_names_the_input():
    runtime, out, clock = make()
    out.hold = True
    runtime.on_joint_states(joint_state(0))
    clock.ns = 10**10
    runtime.check_stale()
    assert runtime.stale == ''  # the start handshake holds sample 0
    out.hold = False
    runtime.check_stale()
    assert runtime.stale == 'joint_states'
    runtime.publish_diagnostics()
    assert out.diag[-1][:2] == (ERROR, 'stale joint_states')


def test_realtime_stale_joint_states_send_the_zero_command_and_hold_lambda():
    runtime, out, clock = make('realtime', 'event', path_speed_source='constant')
    runtime.on_joint_states(joint_state(0))
    lam = runtime.core.lam
    clock.ns = 10**9  # far past stale_timeout
    runtime.on_watchdog()
    assert runtime.stale == 'joint_states' and len(out.zeros) == 1 and not out.zeros[0][1].any()
    assert runtime.core.lam == lam


def test_realtime_event_answers_each_joint_state_and_counts_the_unanswered():
    runtime, out, clock = make('realtime', 'event', path_speed_source='constant')
    for k in (0, 1, 4):
        runtime.on_joint_states(joint_state(k))
    assert [s for s, _, _ in out.pairs] == [0, 1_000_000, 4_000_000] and runtime.dropped_states == 2


def test_realtime_a_stale_path_speed_ramps_lambda_dot_to_zero_in_bounded_steps():
    runtime, out, clock = make('realtime', 'timer', path_speed_stamped=False, max_deceleration=100.0)
    runtime.on_joint_states(joint_state(0))
    runtime.on_path_speed(0.5)
    used = []
    for k in range(1, 40):
        clock.ns = k * 1_000_000
        runtime.latest_state = (k * 1_000_000, Q0)
        runtime.state_fresh.touch(clock.ns)
        runtime.on_tick()
        used.append(out.states[-1][1][1])
    assert used[0] == 0.5 and used[-1] == 0.0 and runtime.stale == 'path_speed'
    steps = -np.diff(used)
    assert np.all(steps >= 0.0) and np.all(steps <= 100.0 * TS + 1e-12)


def test_realtime_answers_are_matched_to_the_pairs_they_answer():
    runtime, out, clock = make('realtime', 'timer')
    runtime.on_joint_states(joint_state(0))
    runtime.on_tick()
    answer = JointStateData(0, '', ['lambda'], np.zeros(0), np.array([0.7]), np.zeros(0))
    runtime.on_path_speed_stamped(answer)
    assert runtime.latest_speed == 0.7 and runtime.answers.answered == 1
    bad = JointStateData(0, '', ['lambda'], np.zeros(0), np.array([-1.0]), np.zeros(0))
    runtime.on_path_speed_stamped(bad)
    assert runtime.monitor.total == 1


def test_the_end_of_the_path_finishes_once():
    runtime, out, _ = make(path_speed_source='constant', lambda_end=0.002, constant_path_speed=1.0)
    for k in range(5):
        runtime.on_joint_states(joint_state(k))
    assert out.finished and runtime.done and len(out.pairs) == 2
    assert runtime.core.lam == pytest.approx(0.002)


def test_a_live_change_reaches_the_timeouts():
    runtime, _, _ = make()
    runtime.set_live({'position_limit': 1.0, 'path_speed_limit': 2.0, 'stale_timeout': 0.5,
                      'lockstep_stale_timeout': 2.0})
    assert runtime.state_fresh.timeout_ns == 500_000_000 and runtime.progress.timeout_ns == 2_000_000_000
    runtime.on_joint_states(joint_state(0, Q0 + 2.0))
    assert runtime.monitor.total == 1  # beyond the new position_limit
