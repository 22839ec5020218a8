"""puma_sim.runtime: each mode's behaviour on plain data (no rclpy)."""

import numpy as np
from joint_state_cdr import JointStateData

from puma_description import kinematics
from puma_sim.parameters import SPEC
from puma_sim.runtime import ERROR, WARN, Lockstep, Realtime, runtime_class

TS_NS = 1_000_000


class Log:
    def info(self, text, **_):
        pass

    warning = info


class Timer:
    def __init__(self, callback):
        self.callback, self.canceled = callback, False

    def cancel(self):
        self.canceled = True


class Timers:
    def __init__(self):
        self.made = []

    def create(self, period, callback):
        self.made.append(Timer(callback))
        return self.made[-1]


class Outputs:
    def __init__(self):
        self.clocks, self.states, self.poses, self.markers_sent, self.diag = [], [], [], [], []
        self.missing = []

    def clock(self, stamp_ns):
        self.clocks.append(stamp_ns)

    def state(self, stamp_ns, q, q_dot):
        self.states.append((stamp_ns, np.array(q), np.array(q_dot)))

    def pose(self, stamp_ns, transform):
        self.poses.append(stamp_ns)

    def markers(self, stamp_ns, link_points, ee_path):
        self.markers_sent.append((stamp_ns, len(ee_path)))

    def diagnostics(self, level, message, key_values):
        self.diag.append((level, message, dict(key_values)))

    def holding(self):
        return False

    def hold_reason(self):
        return None

    def missing_subscribers(self):
        return self.missing


class Clock:
    ns = 0

    def __call__(self):
        return self.ns


def make(mode='lockstep', **overrides):
    values = dict(SPEC.defaults(), mode=mode, start_settle_time=0.0, **overrides)
    SPEC.check(values)
    out, clock = Outputs(), Clock()
    runtime = runtime_class(mode)(values, out, Log(), clock)
    timers = Timers()
    runtime.attach(timers)
    return runtime, out, clock, timers


def command(stamp_ns, speed=0.1):
    return JointStateData(stamp_ns, '', list(kinematics.JOINT_NAMES), np.zeros(0), np.full(6, speed), np.zeros(0))


def test_lockstep_holds_sample_0_for_the_barrier_then_advances_one_sample_per_command():
    runtime, out, clock, timers = make()
    out.missing = ['/other (0/1)']
    timers.made[0].callback()
    assert not runtime.started and out.clocks == []
    assert runtime.status() == (WARN, 'waiting for the start barrier')
    out.missing = []
    timers.made[0].callback()
    assert runtime.started and timers.made[0].canceled and out.clocks == [0]
    q0 = out.states[0][1]
    runtime.on_command(command(TS_NS))  # not the current sample's stamp: refused
    assert runtime.monitor.total == 1 and out.clocks == [0]
    runtime.on_command(command(0))
    assert out.clocks == [0, TS_NS]
    np.testing.assert_allclose(out.states[1][1], q0 + 0.1 * 1e-3, rtol=0, atol=1e-15)


def test_lockstep_without_commands_is_reported_stale_and_holds_the_plant():
    runtime, out, clock, timers = make()
    timers.made[0].callback()
    runtime.on_command(command(0))
    clock.ns = 10**10
    timers.made[1].callback()
    assert runtime.stale and runtime.status() == (ERROR, 'stale command: plant holds')
    assert runtime.plant.step_count == 1


def test_realtime_a_stale_command_stops_the_joints():
    runtime, out, clock, _ = make('realtime')
    runtime.on_tick(0)
    runtime.on_command(command(0, 0.5))
    runtime.on_tick(TS_NS)
    moved = out.states[-1][2]
    assert np.allclose(moved, 0.5)
    runtime.on_tick(10**9)  # far past command_timeout
    assert runtime.stale and not out.states[-1][2].any()


def test_realtime_a_command_from_the_future_is_refused():
    runtime, out, clock, _ = make('realtime')
    clock.ns = 5
    runtime.on_command(command(10**9))
    assert runtime.monitor.total == 1


def test_realtime_run_ticks_on_the_grid_and_integrates_skipped_samples_with_the_held_command():
    runtime, out, _, _ = make('realtime', pose_decimation=2)
    now = [0]
    runtime.monotonic_ns = lambda: now[0]
    runtime.sleep = lambda s: now.__setitem__(0, now[0] + int(s * 1e9))
    late = iter([0, 3 * TS_NS] + [0] * 10)  # the second tick comes three periods late

    def spin_once(timeout):
        now[0] += int(timeout * 1e9) + (next(late) if timeout == 0 else 0)
    runtime.run(spin_once, lambda: runtime.rt.ticks < 5)
    assert runtime.rt.ticks == 5 and runtime.plant.step_count == 5 + 3  # three periods integrated late
    assert out.poses == [s for i, (s, _, _) in enumerate(out.states) if (i + 1) % 2 == 0]
    assert isinstance(runtime, Realtime) and runtime_class('lockstep') is Lockstep
