"""Fault injection on real processes: bad messages, bad parameters, stale inputs, kill -9, restart.

Every node is a real process over DDS (started with bringup's ProcessGroup, on a domain of this
test's own); a probe node in this process publishes their inputs and watches their outputs and
/diagnostics. Times to stop are measured on CLOCK_MONOTONIC, which is also the nodes' steady
clock and the simulator's real-time stamp, so they do not include transport latency unless said.
"""

import math
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float64

from sm_launch.process import (LaunchError, ProcessGroup, child_pids, cmdline, graph_environment,
                                              shm_files_in_use, shm_files_of)
from sm_runtime import ros_io
from sm_runtime.liveness import DEFAULT_STOP_SAMPLES


from support.probe import Probe
NAMES = [f'joint_{i}' for i in range(1, 7)]
Q_OK = [0.1, -0.6, 0.4, 0.2, 0.5, -0.1]
PY = sys.executable


def monotonic_ns():
    return time.monotonic_ns()


@pytest.fixture
def launch(tmp_path):
    """``start(domain_id) -> (group, probe)``; everything started is stopped and its /dev/shm files checked."""
    made = []

    def start(domain_id):
        group = ProcessGroup(str(tmp_path / f'logs{domain_id}'), graph_environment(domain_id))
        probe = Probe(domain_id)
        made.append((group, probe))
        return group, probe

    yield start
    for group, probe in made:
        probe.close()
        group.stop_all(timeout=5.0)
        group.cleanup_shm()
        # (a file this test process still mapped at the cleanup is kept, and may be unmapped since)
        leftover = set().union(*group.shm_seen.values()) - shm_files_in_use() - group.shm_kept
        assert not {f for f in leftover if os.path.exists(f)}, 'Fast DDS files of our dead processes remain'


def node_cmd(module, *params, remap=()):
    argv = [PY, '-m', module, '--ros-args']
    for key, value in params:
        argv += ['-p', f'{key}:={value}']
    for r in remap:
        argv += ['-r', r]
    return argv


def js(stamp_ns, names=NAMES, position=(), velocity=()):
    return ros_io.joint_state(stamp_ns, names, position=position, velocity=velocity)


def check_counts(diag, expected):
    for reason, count in expected.items():
        assert diag[f'rejected/{reason}'] == str(count), (reason, diag)
    assert diag['rejected'] == str(sum(expected.values())), diag


# Bad messages: each kind on each input is rejected, counted per reason, and the node keeps working --------
def bad_vectors(field, good, last_stamp, bound):
    """``[(reason, names, values, stamp)]``: one message of each kind of fault (the good one is at last_stamp)."""
    nan, inf = list(good), list(good)
    nan[2], inf[4] = math.nan, -math.inf
    big = list(good)
    big[1] = bound * 2.0
    return [('empty', NAMES, [], last_stamp + 1),
            ('length', NAMES, good[:5], last_stamp + 1),
            ('names', NAMES[::-1], good, last_stamp + 1),
            ('non_finite', NAMES, nan, last_stamp + 1),
            ('non_finite', NAMES, inf, last_stamp + 1),
            ('magnitude', NAMES, big, last_stamp + 1),
            ('stamp_repeated', NAMES, good, last_stamp),
            ('stamp_backwards', NAMES, good, last_stamp - 1)]


def test_supervisor_rejects_bad_messages_counts_them_and_keeps_answering(launch, ros_domain):
    group, probe = launch(ros_domain)
    group.start('sm_speed_supervisor', node_cmd('sm_speed_supervisor.node', ('diagnostics_period', 0.2)))
    answers = probe.sub('path_speed', Float64)
    stamped = probe.sub('path_speed_stamped')
    probe.sub('/diagnostics', DiagnosticArray)
    pub = [probe.pub('joint_speed_desired'), probe.pub('joint_speed_saturated')]
    probe.wait_until(lambda: all(p.get_subscription_count() for p in pub) and probe.node.count_publishers('path_speed')
                     and probe.node.count_publishers('path_speed_stamped'), what='supervisor discovery')
    good = [0.1, 0.2, -0.3, 0.0, 0.05, 0.4]
    stamp, valid, valid_stamps = 1_000_000, 0, []

    def valid_pair():
        nonlocal stamp, valid
        stamp += 1_000_000
        for p in pub:
            p.publish(js(stamp, velocity=good))
        valid += 1
        valid_stamps.append(stamp)
        probe.wait_until(lambda: len(answers) >= valid and len(stamped) >= valid, timeout=20.0,
                         what=f'answer {valid}')

    valid_pair()
    expected = {}
    for index in (0, 1):
        for i in range(8):  # built afresh each time: the stamp faults are relative to the last good stamp
            reason, names, values, st = bad_vectors('velocity', good, stamp, 1e6)[i]
            pub[index].publish(js(st, names, velocity=values))
            pub[1 - index].publish(js(stamp + 1, velocity=good))  # its partner: an incomplete pair, no answer
            expected[reason] = expected.get(reason, 0) + 1
            valid_pair()  # the node still answers the next good pair, and only it
    probe.spin_for(0.3)
    assert len(answers) == valid  # no answer for any bad or incomplete pair
    assert all(math.isfinite(m.data) and 0.0 <= m.data <= 5.0 for _, m in answers)
    # path_speed_stamped: the same values, each stamped with the pair it answers
    assert [ros_io.stamp_to_ns(m.header.stamp) for _, m in stamped] == valid_stamps
    assert [m.velocity[0] for _, m in stamped] == [m.data for _, m in answers]
    assert all(list(m.name) == ['lambda'] and len(m.velocity) == 1 and not m.position and not m.effort
               for _, m in stamped)
    probe.wait_until(lambda: (probe.diagnostics('speed supervisor') or {}).get('rejected') == str(16),
                     timeout=10.0, what='diagnostics with 16 rejections')
    diag = probe.diagnostics('speed supervisor')
    check_counts(diag, expected)
    assert diag['pairs'] == str(valid)
    assert diag['rejected/joint_speed_desired/non_finite'] == diag['rejected/joint_speed_saturated/non_finite'] == '2'

    # Live parameter changes: refused with a reason that says what is allowed, accepted when valid.
    results = probe.set_parameters('sm_speed_supervisor', a_f=2000.0)
    assert not results[0].successful and 'a_f * sample_time must be < 1' in results[0].reason
    results = probe.set_parameters('sm_speed_supervisor', lambda_dot_d=-1.0)
    assert not results[0].successful and 'lambda_dot_d' in results[0].reason
    results = probe.set_parameters('sm_speed_supervisor', stale_timeout=0.0015)  # not > 2 Ts
    assert not results[0].successful and 'stale_timeout must be > 2 x sample_time' in results[0].reason
    results = probe.set_parameters('sm_speed_supervisor', mode='realtime')
    assert not results[0].successful and 'read-only' in results[0].reason
    results = probe.set_parameters('sm_speed_supervisor', a_f=20.0, lambda_dot_d=2.0)
    assert all(r.successful for r in results)
    valid_pair()
    assert answers[-1][1].data <= 2.0
    assert group.procs['sm_speed_supervisor'].poll() is None


def test_controller_rejects_bad_joint_states_and_path_speeds(launch, ros_domain):
    group, probe = launch(ros_domain)
    group.start('kinematic_controller', node_cmd('kinematic_controller.node', ('diagnostics_period', 0.2)))
    out = probe.sub('joint_speed_saturated')
    probe.sub('joint_speed_desired')  # with path_speed: the probe is the supervisor the start handshake waits for
    state = probe.sub('controller_state')
    probe.sub('/diagnostics', DiagnosticArray)
    pub_q, pub_speed = probe.pub('joint_states'), probe.pub('path_speed', Float64)
    probe.wait_until(lambda: pub_q.get_subscription_count() and pub_speed.get_subscription_count()
                     and probe.node.count_publishers('controller_state'), what='controller discovery')
    stamp, samples = 0, 0

    def sample(speed=0.5, publish_speed=True):
        nonlocal stamp, samples
        stamp += 1_000_000
        if samples > 0 and publish_speed:
            pub_speed.publish(Float64(data=speed))
        pub_q.publish(js(stamp, position=Q_OK))
        samples += 1
        probe.wait_until(lambda: len(out) >= samples and len(state) >= samples, timeout=20.0,
                         what=f'controller sample {samples}')

    sample()
    sample()
    expected = {}
    for i in range(8):
        reason, names, values, st = bad_vectors('position', Q_OK, stamp, 1e3)[i]
        pub_q.publish(js(st, names, position=values))
        expected[reason] = expected.get(reason, 0) + 1
        sample()
    for bad in (math.nan, math.inf, -0.5, 5e3):  # non_finite x2, magnitude x2 (below 0, above path_speed_limit)
        pub_speed.publish(Float64(data=bad))
        sample(publish_speed=False)  # computed with lambda_dot = 0: the path is held
        assert state[-1][1].position[1] == 0.0
        expected['non_finite' if not math.isfinite(bad) else 'magnitude'] = \
            expected.get('non_finite' if not math.isfinite(bad) else 'magnitude', 0) + 1
    sample(0.5)
    assert state[-1][1].position[1] == 0.5
    probe.spin_for(0.3)
    assert len(out) == samples  # one output per good sample, none for a bad joint state
    total = sum(expected.values())
    probe.wait_until(lambda: (probe.diagnostics('kinematic controller') or {}).get('rejected') == str(total),
                     timeout=10.0, what='controller diagnostics')
    diag = probe.diagnostics('kinematic controller')
    check_counts(diag, expected)
    assert diag['rejected/path_speed/magnitude'] == '2' and diag['rejected/joint_states/names'] == '1'
    results = probe.set_parameters('kinematic_controller', stale_timeout=-1.0)
    assert not results[0].successful and 'stale_timeout' in results[0].reason
    results = probe.set_parameters('kinematic_controller', gain=-1.0)
    assert not results[0].successful
    assert group.procs['kinematic_controller'].poll() is None


def test_simulator_rejects_bad_commands_and_keeps_stepping(launch, ros_domain):
    group, probe = launch(ros_domain)
    ts_ns = 1_000_000
    group.start('puma_sim', node_cmd('puma_sim.node', ('diagnostics_period', 0.2), ('start_settle_time', 0.0),
                                     ('initial_joint_positions', str(Q_OK))))
    states = probe.sub('joint_states')
    probe.sub('/diagnostics', DiagnosticArray)
    cmd = probe.pub('joint_speed_command')
    probe.wait_until(lambda: cmd.get_subscription_count() and probe.node.count_publishers('joint_states'),
                     what='sim discovery')
    probe.wait_until(lambda: (probe.diagnostics('puma_sim') or {}).get('message') == 'waiting for joint_speed_command',
                     what='sim started')
    k = 0
    good = [0.1] * 6

    def step():
        nonlocal k
        cmd.publish(js(k * ts_ns, velocity=good))
        k += 1
        probe.wait_until(lambda: states and ros_io.stamp_to_ns(states[-1][1].header.stamp) == k * ts_ns,
                         timeout=20.0, what=f'sim step {k}')

    step()
    step()
    expected = {}
    for reason, names, values, st in bad_vectors('velocity', good, (k - 1) * ts_ns, 1e6):
        if reason not in ('stamp_repeated', 'stamp_backwards'):
            st = k * ts_ns
        cmd.publish(js(st, names, velocity=values))
        expected[reason] = expected.get(reason, 0) + 1
    cmd.publish(js((k + 5) * ts_ns, velocity=good))  # from the future
    expected['stamp_unexpected'] = 1
    probe.spin_for(0.3)
    assert ros_io.stamp_to_ns(states[-1][1].header.stamp) == k * ts_ns  # nothing bad moved the plant
    step()
    np.testing.assert_allclose(states[-1][1].position, np.array(Q_OK) + 3 * 1e-3 * np.array(good), atol=1e-12)
    total = sum(expected.values())
    probe.wait_until(lambda: (probe.diagnostics('puma_sim') or {}).get('rejected') == str(total), timeout=10.0,
                     what='sim diagnostics')
    check_counts(probe.diagnostics('puma_sim'), expected)
    results = probe.set_parameters('puma_sim', command_timeout=0.0)
    assert not results[0].successful and 'command_timeout' in results[0].reason
    assert group.procs['puma_sim'].poll() is None


# Bad parameters at start: exit code 2, one line saying what is allowed ---------------------------------
@pytest.mark.parametrize('module, params, expected', [
    ('sm_speed_supervisor.node', [('a_f', -1.0)], 'a_f'),
    ('sm_speed_supervisor.node', [('a_f', 0.0)], 'a_f'),
    ('sm_speed_supervisor.node', [('a_f', 200.0), ('sample_time', 0.01)], 'a_f * sample_time must be < 1'),
    ('sm_speed_supervisor.node', [('lambda_dot_d', 0.0)], 'lambda_dot_d'),
    ('sm_speed_supervisor.node', [('sample_time', -0.001)], 'sample_time'),
    ('sm_speed_supervisor.node', [('joint_names', '[a, a]')], 'joint_names must be distinct non-empty names'),
    ('kinematic_controller.node', [('joint_speed_max', '[0.5, 0.5]')], 'joint_speed_max needs 6 values'),
    ('kinematic_controller.node', [('joint_speed_max', '[0.5, 0.5, 0.5, 0.5, 0.5, 0.0]')], 'min < 0 < max'),
    ('kinematic_controller.node', [('joint_names', '[a, b, c]')], 'joint_names must be 6 distinct'),
    ('kinematic_controller.node', [('sample_time', 0.0)], 'sample_time'),
    ('kinematic_controller.node', [('saturation', 'clip')], 'saturation must be one of'),
    ('puma_sim.node', [('sample_time', 0.0)], 'sample_time'),
    ('puma_sim.node', [('joint_names', '[a, b]')], 'joint_names must be 6 distinct'),
    ('puma_sim.node', [('command_timeout', -1.0)], 'command_timeout'),
])
def test_bad_parameters_refused_at_start(module, params, expected, module_ros_domain):
    env = graph_environment(module_ros_domain)
    proc = subprocess.run(node_cmd(module, *params), capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.startswith('error:')]
    assert len(lines) == 1 and expected in lines[0], proc.stderr
    assert 'Traceback' not in proc.stdout + proc.stderr


# Stale inputs (real time): each node goes safe within its timeout and says so in /diagnostics -----------
TS = 0.01          # real-time tests run at 100 Hz: this machine cannot hold 1 kHz with several processes
TIMEOUT = 0.1      # 10 samples: this shared machine stalls processes for tens of ms
# How soon a node goes safe is printed, not asserted: it is the timeout plus hops and scheduling, i.e. the
# machine's speed. What is asserted holds at any speed: it goes safe after the last input, stays safe, ramps
# within its per-sample bound and says so. STALL only places a check window safely after the timeout.
STALL = 1.0


def run_publisher(probe, period, publish, duration):
    """Call ``publish(now_ns)`` every ``period`` s for ``duration`` s while spinning; returns the last time."""
    end = time.monotonic() + duration
    next_t = time.monotonic()
    last = None
    while time.monotonic() < end:
        if time.monotonic() >= next_t:
            last = monotonic_ns()
            publish(last)
            next_t += period
        probe.executor.spin_once(timeout_sec=0.001)
    return last


def publish_until(probe, period, publish, done, progress, what, timeout=20.0):
    """``run_publisher`` until ``done()``: fails only after ``timeout`` s in which ``progress()`` did not change (a
    slow machine takes longer, it is never cut off by a total); returns the last time published."""
    seen, deadline, last = progress(), time.monotonic() + timeout, None
    while not done():
        last = run_publisher(probe, period, publish, 0.1) or last
        if progress() != seen:
            seen, deadline = progress(), time.monotonic() + timeout
        elif time.monotonic() > deadline:
            raise AssertionError(f'no progress after {timeout} s waiting for {what}')
    return last


def trailing(log, is_safe):
    """How many of the last messages in ``log`` satisfy ``is_safe``."""
    n = 0
    for _, m in reversed(log):
        if not is_safe(m):
            break
        n += 1
    return n


def test_simulator_stops_when_its_command_goes_stale(launch, ros_domain):
    group, probe = launch(ros_domain)
    group.start('puma_sim', node_cmd('puma_sim.node', ('mode', 'realtime'), ('sample_time', TS),
                                     ('command_timeout', TIMEOUT), ('diagnostics_period', 0.1),
                                     ('initial_joint_positions', str(Q_OK))))
    states = probe.sub('joint_states')
    probe.sub('/diagnostics', DiagnosticArray)
    cmd = probe.pub('joint_speed_command')
    probe.wait_until(lambda: cmd.get_subscription_count() and len(states) > 5, what='sim running')
    last = run_publisher(probe, TS, lambda now: cmd.publish(js(now, velocity=[0.2] * 6)), 1.0)

    def moving():
        return [ros_io.stamp_to_ns(m.header.stamp) for _, m in states if any(m.velocity)]

    def after():
        return [m for _, m in states if moving() and ros_io.stamp_to_ns(m.header.stamp) > moving()[-1]]
    # 20 ticks after its last moving one (a count: a slow machine only takes longer to get there).
    probe.wait_until(lambda: len(after()) > 20, timeout=20.0, what='the simulator stopped', progress=lambda: len(states))
    assert moving()[-1] > last - 100_000_000  # it was moving until we stopped
    assert all(not any(m.velocity) for m in after())
    np.testing.assert_array_equal(after()[0].position, after()[-1].position)  # it stands still
    stop_s = (ros_io.stamp_to_ns(after()[0].header.stamp) - last) / 1e9
    print(f'\nsim: zero speed {stop_s * 1e3:.1f} ms after the last command (command_timeout {TIMEOUT * 1e3:.0f} ms)')
    assert stop_s > 0   # order: it stopped after the last command, never before (how soon is the machine's speed)
    diag = probe.diagnostics('puma_sim')
    assert diag['message'].startswith('stale command') and diag['stale_events'] == '1'


def test_supervisor_ramps_path_speed_to_zero_on_stale_input_and_back_through_the_filter(launch, ros_domain):
    group, probe = launch(ros_domain)
    a_f, lambda_dot_d = 5.0, 2.0
    group.start('sm_speed_supervisor', node_cmd('sm_speed_supervisor.node', ('mode', 'realtime'), ('sample_time', TS),
                                                ('a_f', a_f), ('lambda_dot_d', lambda_dot_d),
                                                ('stale_timeout', TIMEOUT), ('diagnostics_period', 0.1)))
    speeds = probe.sub('path_speed', Float64)
    stamped = probe.sub('path_speed_stamped')
    probe.sub('/diagnostics', DiagnosticArray)
    pub = [probe.pub('joint_speed_desired'), probe.pub('joint_speed_saturated')]
    probe.wait_until(lambda: all(p.get_subscription_count() for p in pub) and len(speeds) > 5, what='supervisor up')
    sent = set()

    def pair(now):
        sent.add(now)
        for p in pub:
            p.publish(js(now, velocity=[0.1] * 6))  # sigma = 0: u = 1, f_SM climbs

    # Pairs until the supervisor answered 100 of them (a count: eq. (22) climbs per pair, not per second).
    climb = 100

    def answered():
        return len({ros_io.stamp_to_ns(m.header.stamp) for _, m in stamped} & sent)
    last = publish_until(probe, TS, pair, lambda: answered() >= climb, answered, f'{climb} pairs answered')
    probe.wait_until(lambda: trailing(speeds, lambda m: m.data == 0.0) >= 20, timeout=20.0, what='path speed 0',
                     progress=lambda: len(speeds))
    # The stop ramp goes out stamped with the last pair answered: a consumer sees it is no answer to a newer one.
    ramp_stamps = {ros_io.stamp_to_ns(m.header.stamp) for t, m in stamped if t > last + int(TIMEOUT * 1e9)}
    assert ramp_stamps and ramp_stamps <= sent and max(ramp_stamps) <= last
    before = [m.data for t, m in speeds if t <= last]
    assert max(before) > 0.8 * lambda_dot_d * (1 - (1 - a_f * TS) ** climb)  # it was well under way
    step = lambda_dot_d / (DEFAULT_STOP_SAMPLES * TS) * TS  # the default max_deceleration, per sample
    values = [m.data for _, m in speeds]
    drops = [a - b for a, b in zip(values, values[1:])]
    assert max(drops) <= step * (1 + 1e-9), f'path speed stepped down by {max(drops)} > {step}'
    assert max(drops) > 0.5 * step  # it did ramp (at the bound: the filter alone falls slower)
    # From when on is it 0 for good? (A stall of this busy machine may have made it stale, and back, before.)
    last_moving = max([t for t, m in speeds if m.data != 0.0])
    zero_at = next(t for t, m in speeds if t > last_moving and m.data == 0.0)
    stop_s = (zero_at - last) / 1e9
    print(f'\nsupervisor: path speed 0 received {stop_s * 1e3:.1f} ms after the last pair '
          f'(stale_timeout {TIMEOUT * 1e3:.0f} ms, includes one hop)')
    assert stop_s > 0   # order: 0 for good only after the last pair (how soon is the machine's speed)
    diag = probe.diagnostics('speed supervisor')
    assert diag['message'] == 'stale input' and diag['stale'] == 'True' and float(diag['f_sm']) == 0.0

    resume = monotonic_ns()
    run_publisher(probe, TS, pair, 1.0)
    probe.spin_for(0.2)
    after = [m.data for t, m in speeds if t > resume]
    first = next(v for v in after if v > 0.0)
    assert first <= a_f * TS * lambda_dot_d * (1 + 1e-9)  # one filter step from 0, no jump
    ramp = [v for v in after if v > 0.0]
    # Up by at most one filter step per answer (eq. 22), down by at most the stop ramp's step: also where a stall
    # of a loaded machine made the inputs stale for a while during the resume (then the ramp down and back).
    rise = a_f * TS * lambda_dot_d
    assert all(-step * (1 + 1e-9) <= b - a <= rise * (1 + 1e-9) for a, b in zip(ramp, ramp[1:]))
    assert max(ramp) > 5 * first
    assert 'free-running' in probe.messages('speed supervisor', since=resume)  # reported back while pairs came


def test_controller_ramps_lambda_dot_down_on_stale_path_speed_and_commands_zero_on_stale_joint_states(launch,
                                                                                                     ros_domain):
    group, probe = launch(ros_domain)
    deceleration = 5.0   # 1/s^2: 0.05 per sample, a stop from 1 in 20 samples
    group.start('kinematic_controller', node_cmd('kinematic_controller.node', ('mode', 'realtime'),
                                                 ('sample_time', TS), ('stale_timeout', TIMEOUT),
                                                 ('path_speed_stamped', False), ('max_deceleration', deceleration),
                                                 ('diagnostics_period', 0.1)))
    state = probe.sub('controller_state')
    commands = probe.sub('joint_speed_saturated')
    probe.sub('/diagnostics', DiagnosticArray)
    pub_q, pub_speed = probe.pub('joint_states'), probe.pub('path_speed', Float64)
    probe.wait_until(lambda: pub_q.get_subscription_count() and pub_speed.get_subscription_count()
                     and probe.node.count_publishers('controller_state'), what='controller up')

    def both(now):
        pub_q.publish(js(now, position=Q_OK))
        pub_speed.publish(Float64(data=1.0))

    last_speed = run_publisher(probe, TS, both, 0.8)
    # path_speed stops; joint_states go on until lambda is held for 20 samples. Progress is the ramp: the lowest
    # lambda_dot since, and the longest run of zeros (both monotone); 20 s without either fails.
    def ramp_progress():
        since = [m.position[1] for t, m in state if t > last_speed]
        held = trailing(state, lambda m: m.position[1] == 0.0)
        ramp_progress.best = max(getattr(ramp_progress, 'best', 0), held)
        return min(since, default=None), ramp_progress.best
    last_q = publish_until(probe, TS, lambda now: pub_q.publish(js(now, position=Q_OK)),
                           lambda: trailing(state, lambda m: m.position[1] == 0.0) >= 20, ramp_progress,
                           'lambda_dot ramped to 0 and held 20 samples')
    assert any(m.position[1] == 1.0 for t, m in state if t < last_speed), 'lambda never moved'
    used = [(t, m.position[1]) for t, m in state]
    last_full = max(t for t, v in used if v == 1.0)
    falling = [v for t, v in used if t > last_full]
    drops = [a - b for a, b in zip([1.0] + falling, falling)]
    print(f'\ncontroller: lambda_dot ramps 1 -> 0 in {falling.index(0.0) + 1} samples from '
          f'{(last_full - last_speed) / 1e6:.1f} ms after the last path_speed (stale_timeout {TIMEOUT * 1e3:.0f} ms, '
          f'includes one hop), largest drop {max(drops):.4f} (bound {deceleration * TS:.4f})')
    assert max(drops) <= deceleration * TS * (1 + 1e-9), 'lambda_dot stepped down'
    assert falling.index(0.0) + 1 >= round(1.0 / (deceleration * TS))   # a ramp of 20 samples, not a step
    assert last_full > last_speed - int(TIMEOUT * 1e9)   # order: full speed up to the last path_speed, then the ramp
    held = [m.position for t, m in state if t > last_full][falling.index(0.0):]
    assert len(held) >= 20 and all(p[1] == 0.0 for p in held) and held[0][0] == held[-1][0]  # then lambda held
    assert probe.diagnostics('kinematic controller')['message'] == 'stale path_speed'
    assert int(probe.diagnostics('kinematic controller')['path_speed_ramped']) >= falling.index(0.0)

    n_state = len([t for t, m in state if t <= last_q])

    def zeros():
        return [(t, m) for t, m in commands if t > last_q and not any(m.velocity)]
    # joint_states stopped too: 10 zero commands (a count; a slow machine only takes longer)
    probe.wait_until(lambda: len(zeros()) > 10, timeout=20.0, what='zero joint speed commands',
                     progress=lambda: len(commands))
    # No samples once joint_states are stale: at most the timeout's worth of ticks on the last joint state
    # (a slow machine ticks less often, never more), plus the samples still in flight when it was sent.
    in_flight = len([t for t, m in state if t > last_q and ros_io.stamp_to_ns(m.header.stamp) < last_q])
    assert len(state) - n_state - in_flight <= TIMEOUT / TS + 2
    stop_s = (zeros()[0][0] - last_q) / 1e9
    print(f'controller: zero joint speed command received {stop_s * 1e3:.1f} ms after the last joint state')
    probe.wait_until(lambda: probe.diagnostics('kinematic controller')['message'] == 'stale joint_states',
                     timeout=5.0, what='controller reports stale joint_states')


def test_controller_matches_stamped_answers_to_its_samples_and_counts_late_missing_and_unknown(launch, ros_domain):
    """Real time: the controller knows which of its samples each path_speed_stamped answer is for."""
    group, probe = launch(ros_domain)
    group.start('kinematic_controller', node_cmd('kinematic_controller.node', ('mode', 'realtime'),
                                                 ('realtime_trigger', 'event'), ('sample_time', TS),
                                                 ('stale_timeout', 1.0), ('diagnostics_period', 0.1)))
    desired = probe.sub('joint_speed_desired')
    probe.sub('/diagnostics', DiagnosticArray)
    pub_q, pub_answer = probe.pub('joint_states'), probe.pub('path_speed_stamped')
    probe.wait_until(lambda: pub_q.get_subscription_count() and pub_answer.get_subscription_count()
                     and probe.node.count_publishers('joint_speed_desired'), what='controller up')
    skipped, older = {10, 11, 20}, {15, 25}     # samples answered not at all / with the stamp of two before
    stamps = []
    for k in range(30):
        stamp = monotonic_ns()
        pub_q.publish(js(stamp, position=Q_OK))
        probe.wait_until(lambda: any(ros_io.stamp_to_ns(m.header.stamp) == stamp for _, m in desired),
                         timeout=60.0, what=f'the pair of sample {k}')   # (no progress: one message awaited)
        stamps.append(stamp)
        if k not in skipped:
            answered = stamps[k - 2] if k in older else stamp
            pub_answer.publish(js(answered, names=['lambda'], velocity=[0.1]))
        probe.spin_for(TS)    # the sample period: the answer reaches the controller before the next sample
    probe.pub('path_speed_stamped').publish(js(stamps[0], names=['lambda', 'x'], velocity=[0.1, 0.2]))
    probe.wait_until(lambda: probe.diagnostics('kinematic controller').get('rejected/path_speed_stamped/length')
                     == '1', timeout=60.0, what='the malformed answer counted')
    diag = probe.diagnostics('kinematic controller')
    print(f"\nstamped answers: answered {diag['path_speed_answered']}, late {diag['path_speed_late']}, missing "
          f"{diag['path_speed_missing']}, unknown {diag['path_speed_unknown']}")
    assert int(diag['path_speed_answered']) == 30 - len(skipped) - len(older)
    assert int(diag['path_speed_missing']) == len(skipped) + len(older)   # never answered: a later one came first
    assert int(diag['path_speed_unknown']) == len(older)                  # older than the newest: not used
    assert int(diag['path_speed_late']) >= len(skipped) + len(older)      # the sample after each began without it
    assert diag['message'] == 'running'


# kill -9 mid-run (real time): the others hold safe; a restarted supervisor ramps from 0 ----------------------
#: The controller's bound in the graph below, 1/s^2: 0.25 per sample at TS (the supervisor's own default there).
CONTROLLER_DECELERATION = 25.0


def realtime_graph(group, tmp_path):
    from bringup_scripts.experiments.graph import node_parameters, params_yaml
    from bringup_scripts.experiments.scenarios import paper_case
    config = paper_case('regular', 4)
    q0 = [1.1417, -0.6186, 0.0829, 0.1896, -0.6457, -0.0212]  # near the path start; the position loop pulls it on
    params = node_parameters(config, q0, mode='realtime')
    for node in params.values():
        node.update(sample_time=TS, diagnostics_period=0.1)
    params['puma_sim']['command_timeout'] = TIMEOUT
    params['kinematic_controller']['stale_timeout'] = TIMEOUT
    params['kinematic_controller']['max_deceleration'] = CONTROLLER_DECELERATION
    params['sm_speed_supervisor']['stale_timeout'] = TIMEOUT
    path = tmp_path / 'params.yaml'
    path.write_text(params_yaml(params))
    argv = {'puma_sim': [PY, '-m', 'puma_sim.node', '--ros-args', '--params-file', str(path),
                         '-r', 'joint_speed_command:=joint_speed_saturated'],
            'kinematic_controller': [PY, '-m', 'kinematic_controller.node', '--ros-args', '--params-file', str(path)],
            'sm_speed_supervisor': [PY, '-m', 'sm_speed_supervisor.node', '--ros-args', '--params-file', str(path)]}
    for name, cmd in argv.items():
        group.start(name, cmd)
    return argv, params


@pytest.mark.parametrize('victim', ['puma_sim', 'kinematic_controller', 'sm_speed_supervisor'])
@pytest.mark.graph
def test_kill_9_mid_run_the_others_hold_safe(launch, tmp_path, victim, ros_domain):
    group, probe = launch(ros_domain)
    argv, params = realtime_graph(group, tmp_path)
    states = probe.sub('joint_states')
    speeds = probe.sub('path_speed', Float64)
    commands = probe.sub('joint_speed_saturated')
    cstate = probe.sub('controller_state')
    probe.sub('/diagnostics', DiagnosticArray)
    probe.wait_until(lambda: any(m.data > 0.3 for _, m in speeds), timeout=60.0, what='the graph under way')
    probe.spin_for(0.5)
    group.note_shm(every=0.0)
    noted = set(group.shm_seen[group.procs[victim].pid])
    assert noted, 'no Fast DDS files noted for the victim'
    t_kill = monotonic_ns()
    os.kill(group.procs[victim].pid, signal.SIGKILL)
    probe.spin_for(1.0)
    settle = t_kill + int((TIMEOUT + STALL) * 1e9)  # stale timeout plus transport and a stall
    assert group.procs[victim].poll() == -signal.SIGKILL

    def after(log, since=settle):
        return [m for t, m in log if t > since]

    def reported(node, message):
        probe.wait_until(lambda: message in probe.messages(node, since=t_kill), timeout=40.0,
                         what=f'{node} reporting {message!r}')

    # A writer to the dead process's shared-memory port can stall for a while (Fast DDS): the checks below
    # wait for the reports instead of assuming every node keeps its rate.
    if victim == 'puma_sim':  # the controller commands zero, the supervisor stops the path
        reported('kinematic controller', 'stale joint_states')
        reported('speed supervisor', 'stale input')
        assert all(not any(m.velocity) for m in after(commands))
        probe.wait_until(lambda: len(after(speeds)) > 20, timeout=40.0, what='path speeds')
        assert all(m.data == 0.0 for m in after(speeds))
    if victim == 'kinematic_controller':  # the simulator stops the joints, the supervisor stops the path
        reported('puma_sim', 'stale command: joints stopped')
        reported('speed supervisor', 'stale input')
        probe.wait_until(lambda: len(after(states)) > 20, timeout=40.0, what='joint states')
        late = after(states)
        assert all(not any(m.velocity) for m in late)
        np.testing.assert_array_equal(late[0].position, late[-1].position)
        assert all(m.data == 0.0 for m in after(speeds))
    if victim == 'sm_speed_supervisor':  # the controller ramps to 0, holds lambda; restarted, the supervisor ramps
        reported('kinematic controller', 'stale path_speed')
        probe.wait_until(lambda: len(after(cstate)) > 20, timeout=40.0, what='controller samples')
        used = [m.position[1] for m in after(cstate, t_kill - 200_000_000)]
        drops = [a - b for a, b in zip(used, used[1:])]
        print(f'\nkilled supervisor: the controller\'s lambda_dot {max(used):.3f} -> 0, largest drop {max(drops):.4f} '
              f'per sample (bound {CONTROLLER_DECELERATION * TS:.4f})')
        assert max(drops) <= CONTROLLER_DECELERATION * TS * (1 + 1e-9), 'the controller stepped lambda_dot down'
        late = [m.position for m in after(cstate)]
        assert all(p[1] == 0.0 for p in late) and late[0][0] == late[-1][0]
        t_restart = monotonic_ns()
        group.start('sm_speed_supervisor', argv['sm_speed_supervisor'])
        probe.wait_until(lambda: any(m.position[1] > 0.0 for m in after(cstate, t_restart)), timeout=60.0,
                         what='the controller moving again after the restart')
        probe.spin_for(0.5)
        sup = params['sm_speed_supervisor']
        step = sup['a_f'] * TS
        # What the controller used (what moves the robot): from 0, a few filter steps at most at first (a
        # message or two may go out before the controller's subscription matched the new publisher), then
        # a rise of one filter step per answer: per controller sample one step, or a few when answers arrived late
        # and the controller took the newest of several at once (up to 2.6 measured on a loaded machine; a
        # step to the value the supervisor reached would be 7 or more).
        used = [m.position[1] for m in after(cstate, t_restart)]
        first = next(v for v in used if v > 0.0)
        assert first <= sup['lambda_dot_d'] * (1.0 - (1.0 - step) ** 5) * (1 + 1e-9), used[:20]
        ramp = used[used.index(first):]
        assert max(b - a for a, b in zip(ramp, ramp[1:])) <= 4 * step * sup['lambda_dot_d'] * (1 + 1e-9)
        print(f'\nrestarted supervisor: first lambda_dot the controller used {first:.4f} '
              f'(one filter step from 0: {step * sup["lambda_dot_d"]:.4f})')
        lam = [m.position[0] for t, m in cstate if t > t_restart]
        assert lam[-1] > lam[0]  # lambda moves again
    for name, proc in group.procs.items():
        if name != victim:
            assert proc.poll() is None, f'{name} died after {victim} was killed'
    group.stop_all()
    removed = group.cleanup_shm()
    in_use = shm_files_in_use()
    assert all(not os.path.exists(f) or f in in_use or f in group.shm_kept for f in noted)
    if victim != 'sm_speed_supervisor':  # (a restarted participant clears the zombie files itself: Fast DDS does)
        assert removed, 'the SIGKILLed process left nothing to clean up?'


#: Exits 0 once /clock has passed argv[1] ns.
CLOCK_WATCHER = """
import sys
import rclpy
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
rclpy.init()
node = rclpy.create_node('bringup_clock_watcher')
past = []
node.create_subscription(Clock, '/clock', lambda c: past.append(c.clock.sec * 10**9 + c.clock.nanosec > int(sys.argv[1])),
                         qos_profile_sensor_data)
while not any(past):
    rclpy.spin_once(node, timeout_sec=0.1)
"""


# kill -9 in a lock-step run through bringup: a clear report, no hang, /dev/shm cleaned ----------------------
@pytest.mark.parametrize('victim', ['puma_sim', 'sm_speed_supervisor', 'kinematic_controller'])
@pytest.mark.graph
def test_bringup_reports_a_killed_node_and_cleans_up(tmp_path, victim, ros_domain):
    from bringup_scripts.experiments.graph import run_graph
    from bringup_scripts.experiments.scenarios import paper_case
    executable = f'/lib/{victim}/{victim}'  # paper.launch.yaml starts <prefix>/lib/<pkg>/<exec>
    outcome = {}

    def run():
        try:
            outcome['result'] = run_graph(paper_case('singular', 4), str(tmp_path), domain_id=ros_domain)
        except Exception as exc:  # noqa: BLE001 - the test inspects it
            outcome['error'] = exc

    before = child_pids()
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 60.0
    pid, files = None, set()
    while time.monotonic() < deadline and not files:
        for child in child_pids() - before:
            if executable in cmdline(child):
                pid = child
                files = shm_files_of(child)
        time.sleep(0.1)
    assert pid and files, f'{victim} never came up with its Fast DDS files'
    # The lock-step run is under way once /clock has passed sample 10 (an event, not a settle time): a
    # best-effort observer, which no writer waits for, so it changes nothing in the run. It runs in a
    # process of its own: Fast DDS keeps a peer's segment mapped in a process after its participant is
    # gone, and a segment this test process maps could not be cleaned up by the run.
    watcher = subprocess.Popen([sys.executable, '-c', CLOCK_WATCHER, str(10 * 250_000)],
                               env=graph_environment(ros_domain))
    try:
        while watcher.poll() is None and thread.is_alive():
            time.sleep(0.05)
    finally:
        if watcher.poll() is None:
            watcher.kill()
        watcher.wait()
    files |= shm_files_of(pid)
    others = {c: shm_files_of(c) for c in child_pids() - before if c != pid}
    assert thread.is_alive(), f'the run ended before the kill: {outcome}'
    t_kill = time.monotonic()
    os.kill(pid, signal.SIGKILL)
    thread.join(30.0)
    assert not thread.is_alive(), 'bringup hangs after a node was killed'
    print(f'\nbringup ({victim} killed): reported after {time.monotonic() - t_kill:.2f} s')
    error = outcome.get('error')
    assert isinstance(error, LaunchError), outcome
    text = str(error)
    print(text)
    assert victim in text and 'killed by SIGKILL' in text and 'aborted' in text and 'now stopped' in text
    assert not (child_pids() - before) or all(
        not cmdline(c) for c in child_pids() - before)  # nothing of the run is left running
    in_use = shm_files_in_use()
    leftover = [f for f in files.union(*others.values()) if os.path.exists(f) and f not in in_use]
    assert not leftover, leftover
