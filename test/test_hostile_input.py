"""Hostile input on a real supervisor process: no message locks it out, a second source stops the path
gracefully, a flood does not stall its schedule, a live stale_timeout takes effect.

The supervisor is a real process over DDS (bringup's ProcessGroup, on each test's own domain); a probe
node in this process plays the controller, and a second node with its own DDS participant plays the peer.
Stamps in real time are CLOCK_MONOTONIC, the node's steady clock (as the real-time simulator's).
"""

import subprocess
import sys
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float64

from sm_launch.process import ProcessGroup, graph_environment
from sm_runtime import ros_io

from support.probe import Probe

NAMES = [f'joint_{i}' for i in range(1, 7)]
Y2038 = 2_145_000_000 * 10**9
TS = 0.01           # the probe's pairs come at 100 Hz
STALE = 0.2         # stale_timeout of these tests, s
STALL = 1.0         # a scheduler stall of this loaded shared machine, s (the figures printed are the measurement)


class Peer(Probe):
    """The supervisor's peer: its two inputs, pairs and streams of pairs; the supervisor's diagnostics and parameters."""

    def __init__(self, domain_id, name):
        super().__init__(domain_id, name, spin_timeout=0.002)
        self.inputs = [self.pub(t) for t in ('joint_speed_desired', 'joint_speed_saturated')]

    def pair(self, stamp_ns, q_dot_d=(0.1,) * 6, q_dot_ds=None, names=NAMES, junk=False):
        """``junk``: position and effort arrays of other lengths and non-finite values (only velocity is used)."""
        for pub, velocity in zip(self.inputs, (q_dot_d, q_dot_d if q_dot_ds is None else q_dot_ds)):
            msg = ros_io.joint_state(stamp_ns, names, velocity=velocity)
            if junk:
                msg.position, msg.effort = [float('nan'), 1e300, -0.0], [float('inf')] * 9
            pub.publish(msg)

    def stream(self, duration, **pair_args):
        """Pairs every TS s, stamped with the steady clock, for ``duration`` s while spinning."""
        end, next_t = time.monotonic() + duration, time.monotonic()
        while time.monotonic() < end:
            if time.monotonic() >= next_t:
                self.pair(time.monotonic_ns(), **pair_args)
                next_t += TS
            self.executor.spin_once(timeout_sec=0.001)

    def diagnostics(self):
        return super().diagnostics('speed supervisor') or {}

    def set_parameters(self, **values):
        return super().set_parameters('sm_speed_supervisor', **values)


@pytest.fixture
def supervisor(tmp_path):
    """``start(domain, **params) -> probe``: a supervisor process and the probe (the controller role)."""
    made = []

    def start(domain_id, **params):
        group = ProcessGroup(str(tmp_path / f'logs{domain_id}'), graph_environment(domain_id))
        argv = [sys.executable, '-m', 'sm_speed_supervisor.node', '--ros-args']
        for key, value in dict(dict(diagnostics_period=0.1), **params).items():
            argv += ['-p', f'{key}:={value}']
        group.start('sm_speed_supervisor', argv)
        probe = Peer(domain_id, 'hostile_probe')
        made.append((group, probe))
        probe.speeds = probe.sub('path_speed', Float64)
        probe.sub('/diagnostics', DiagnosticArray)
        probe.wait_until(lambda: all(p.get_subscription_count() for p in probe.inputs)
                         and probe.node.count_publishers('path_speed') and probe.diagnostics(),
                         what='supervisor discovery')
        probe.group = group
        return probe

    yield start
    for group, probe in made:
        probe.close()
        group.stop_all(timeout=5.0)
        group.cleanup_shm()


def realtime(**params):
    return dict(dict(mode='realtime', sample_time=TS, stale_timeout=STALE), **params)


def moving(probe, since_ns):
    return any(t > since_ns and m.data > 0.0 for t, m in probe.speeds)


def wait_moving(probe, since_ns, what):
    """Stream pairs until a path speed > 0 arrives after ``since_ns``; seconds it took from ``since_ns``."""
    deadline = time.monotonic() + STALE + STALL + 5.0   # the bound below is the assertion; this one ends the loop
    while not moving(probe, since_ns):
        assert time.monotonic() < deadline, f'no path speed > 0: {what}'
        probe.stream(TS)
    first = next(t for t, m in probe.speeds if t > since_ns and m.data > 0.0)
    return (first - since_ns) / 1e9


@pytest.mark.parametrize('trigger', ['timer', 'event'])
def test_realtime_a_2038_stamp_after_stale_inputs_is_rejected_and_pairs_flow_at_once(supervisor, trigger, ros_domain):
    """With the opt-in clock check (stamp_window): the probe stamps with the steady clock."""
    probe = supervisor(ros_domain, **realtime(realtime_trigger=trigger, stamp_window=10.0))
    wait_moving(probe, 0, 'start')
    probe.spin_for(3 * STALE)                      # stale: the stamp order restarts
    probe.wait_until(lambda: probe.diagnostics().get('stale') == 'True', what='stale')
    probe.inputs[0].publish(ros_io.joint_state(Y2038, NAMES, velocity=[0.1] * 6))
    probe.spin_for(0.05)
    resume = time.monotonic_ns()
    took = wait_moving(probe, resume, 'after the 2038 stamp')
    print(f'\n{trigger}: path speed > 0 {took * 1e3:.0f} ms after pairs resumed (a 2038 stamp before)')
    assert took <= STALL
    probe.wait_until(lambda: probe.diagnostics().get('rejected/joint_speed_desired/stamp_window') == '1',
                     timeout=5.0, what='the 2038 stamp counted')


@pytest.mark.parametrize('window', [10.0, 0.0])
def test_on_a_fresh_node_one_far_stamp_keeps_pairs_out_no_longer_than_the_stale_timeout(supervisor, window, ros_domain):
    probe = supervisor(ros_domain, **realtime(realtime_trigger='event', stamp_window=window))
    probe.inputs[0].publish(ros_io.joint_state(Y2038, NAMES, velocity=[0.1] * 6))
    probe.spin_for(0.05)
    resume = time.monotonic_ns()
    took = wait_moving(probe, resume, 'fresh node, after a 2038 stamp')
    print(f'\nstamp_window {window}: path speed > 0 {took * 1e3:.0f} ms after valid pairs began')
    assert took <= STALE + STALL
    probe.wait_until(lambda: probe.diagnostics().get('message') in ('free-running', 'limit-constrained'),
                     timeout=5.0, what='not waiting for joint speeds')
    if window == 0.0:
        assert int(probe.diagnostics()['order_restarts']) >= 1


def test_realtime_a_first_pair_of_another_shape_is_forgotten_after_the_stale_timeout(supervisor, ros_domain):
    probe = supervisor(ros_domain, **realtime(realtime_trigger='event'))
    probe.pair(time.monotonic_ns(), q_dot_d=[0.1], names=['x'])   # 1 joint named x: learnt first
    probe.spin_for(0.05)
    resume = time.monotonic_ns()
    took = wait_moving(probe, resume, 'after a pair of another shape')
    print(f'\npath speed > 0 {took * 1e3:.0f} ms after the 6-joint pairs began (a 1-joint pair first)')
    assert took <= STALE + STALL


def test_lockstep_a_2038_pair_stops_the_loop_no_longer_than_lockstep_stale_timeout(supervisor, ros_domain):
    probe = supervisor(ros_domain, lockstep_stale_timeout=0.3)
    k = 0

    def sample(stamp_ns):
        expected = len(probe.speeds) + 1
        probe.pair(stamp_ns)
        probe.wait_until(lambda: len(probe.speeds) >= expected, timeout=10.0, what=f'answer to {stamp_ns}')

    for k in range(1, 6):
        sample(k * 1_000_000)
    sample(Y2038)                                  # answered: it is a valid pair, but its stamp is absurd
    sent = time.monotonic()
    sample(6 * 1_000_000)                          # the controller's next sample, sent once
    took = time.monotonic() - sent
    print(f'\nlock-step: the sample after a 2038 pair answered after {took * 1e3:.0f} ms (timeout 300 ms)')
    assert took <= 0.3 + STALL
    for k in range(7, 10):
        sample(k * 1_000_000)


@pytest.mark.parametrize('trigger', ['timer', 'event'])
def test_a_second_publisher_is_reported_and_ramps_the_path_speed_to_zero(supervisor, trigger, ros_domain):
    deceleration = 10.0                            # 1/s^2: 0.1 per sample
    probe = supervisor(ros_domain,
                       **realtime(realtime_trigger=trigger, max_deceleration=deceleration))
    wait_moving(probe, 0, 'start')
    probe.stream(0.5)                              # unsaturated pairs: the path speed rises towards lambda_dot_d
    joined = time.monotonic_ns()
    peer = Peer(ros_domain, 'hostile_peer')
    try:
        while probe.diagnostics().get('message') != 'multiple publishers on joint_speed_desired':
            assert time.monotonic_ns() - joined < 10e9, 'the second publisher was not reported'
            probe.stream(5 * TS)                   # the controller goes on meanwhile: the stop starts while moving
        assert probe.diagnostics()['level'] == b'\x02'  # ERROR
        detected = time.monotonic_ns()
        end = time.monotonic() + 1.0
        while time.monotonic() < end:              # both publish: the peer unsaturated, far ahead of the probe
            probe.pair(time.monotonic_ns(), q_dot_ds=[0.01] * 6)
            peer.pair(time.monotonic_ns())
            peer.executor.spin_once(timeout_sec=0.0)
            probe.spin_for(TS)
        values = [m.data for t, m in probe.speeds if t > joined]
        drops = [a - b for a, b in zip(values, values[1:])]
        before = values[0]
        to_zero = values.index(0.0)
        print(f'\n{trigger}, second publisher: path speed {before:.3f} -> 0 in {to_zero} answers, largest drop '
              f'{max(drops):.4f} per answer (bound {deceleration * TS:.4f})')
        assert before > 0.5, 'the path speed was not moving when the second publisher came'
        assert max(drops) <= deceleration * TS * (1 + 1e-9), 'the path speed stepped down'
        assert to_zero >= int(before / (deceleration * TS))  # a ramp, not a step
        held = values[to_zero:]                    # then held at 0 while both publish
        assert len(held) > 20 and max(held) == 0.0, 'the second source drove the path'
        assert [m.data for t, m in probe.speeds if t > detected][-1] == 0.0
        assert int(probe.diagnostics().get('rejected/multiple_publishers', '0')) > 0
    finally:
        peer.close()
    gone = time.monotonic_ns()
    took = wait_moving(probe, gone, 'after the second publisher left')
    print(f'second publisher: path speed > 0 {took * 1e3:.0f} ms after it left')
    assert took <= 5.0   # its DDS participant leaving is seen by discovery, then one source check
    probe.wait_until(lambda: probe.diagnostics().get('message') in ('free-running', 'limit-constrained'),
                     timeout=5.0, what='back to normal')


def test_a_live_stale_timeout_change_takes_effect_in_the_event_watchdog(supervisor, ros_domain):
    probe = supervisor(ros_domain, **realtime(realtime_trigger='event', stale_timeout=6.0))
    wait_moving(probe, 0, 'start')
    assert all(r.successful for r in probe.set_parameters(stale_timeout=0.1))
    probe.stream(0.3)
    last = time.monotonic_ns()
    probe.wait_until(lambda: any(t > last and m.data == 0.0 for t, m in probe.speeds), timeout=5.0,
                     what='path speed 0 after the new stale_timeout')
    zero = next(t for t, m in probe.speeds if t > last and m.data == 0.0)
    print(f'\nlive stale_timeout 6 s -> 0.1 s: path speed 0 {(zero - last) / 1e6:.0f} ms after the last pair')
    assert (zero - last) / 1e9 <= 0.1 + STALL < 6.0


FLOOD = '''
import sys, time
import rclpy
from sensor_msgs.msg import JointState
from sm_runtime import ros_io
rclpy.init(domain_id=int(sys.argv[1]))
node = rclpy.create_node('hostile_flood')
pubs = [node.create_publisher(JointState, t, ros_io.STREAM_QOS) for t in ('joint_speed_desired', 'joint_speed_saturated')]
deadline = time.monotonic() + 10.0
while not all(p.get_subscription_count() for p in pubs):
    assert time.monotonic() < deadline, 'no supervisor'
    time.sleep(0.01)
time.sleep(0.5)
names = [f'joint_{i}' for i in range(1, 7)]
print('start', time.monotonic_ns(), flush=True)
end, sent = time.monotonic() + float(sys.argv[2]), 0
while time.monotonic() < end:
    msg = ros_io.joint_state(time.monotonic_ns(), names, velocity=[0.1] * 6)
    for p in pubs:
        p.publish(msg)
    sent += 2
print('end', time.monotonic_ns(), sent, flush=True)
'''


@pytest.mark.parametrize('trigger', ['timer', 'event'])
def test_a_one_second_flood_costs_freshness_never_the_schedule(supervisor, trigger, ros_domain):
    """Valid pairs as fast as a process can publish them for 1 s: the timer and /diagnostics keep their schedule."""
    probe = supervisor(ros_domain, **realtime(realtime_trigger=trigger, stale_timeout=0.5,
                                                                      diagnostics_period=0.1))
    wait_moving(probe, 0, 'start')
    # The flood is the only input: in the event trigger the watchdog (stale_timeout/2) keeps publishing.
    flood = subprocess.Popen([sys.executable, '-c', FLOOD, str(ros_domain), '1.0'],
                             stdout=subprocess.PIPE, text=True, env=graph_environment(ros_domain))
    try:
        probe.wait_until(lambda: flood.poll() is not None, timeout=30.0, what='the flood to end')
    finally:
        if flood.poll() is None:
            flood.kill()
    out = dict((line.split()[0], line.split()[1:]) for line in flood.stdout.read().splitlines())
    start, end, sent = int(out['start'][0]), int(out['end'][0]), int(out['end'][1])
    probe.spin_for(0.3)
    diag = [ros_io.stamp_to_ns(m.header.stamp) for _, m in probe.log['/diagnostics']]
    steady_diag = [t for t, _ in probe.log['/diagnostics']]
    during = [t for t in steady_diag if start <= t <= end]
    gaps = [(b - a) / 1e9 for a, b in zip(steady_diag, steady_diag[1:]) if b > start and a < end]
    speeds = [t for t, _ in probe.speeds if start <= t <= end]
    print(f'\n{trigger}: flood of {sent / ((end - start) / 1e9):.0f} msg/s for {(end - start) / 1e9:.2f} s: '
          f'{len(during)} /diagnostics (period 0.1 s), largest gap {max(gaps, default=0):.3f} s; '
          f'{len(speeds)} path speeds received during it')
    assert diag and max(gaps) <= 0.1 * 1.2 + 0.05
    if trigger == 'timer':
        assert len(speeds) >= 0.8 * (end - start) / 1e9 / TS


def answered(probe):
    return {ros_io.stamp_to_ns(m.header.stamp) for _, m in probe.log['path_speed_stamped']}


LIMIT = 2.0   # input_limit of the tests below, rad/s


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_one_far_future_pair_is_discarded_and_counted_and_every_pair_after_the_next_is_answered(supervisor, mode,
                                                                                                ros_domain):
    """Stamps are a sample counter from 0 (k * TS): no clock of the node is asked. After one pair stamped in
    2038, ordinary pairs, pairs at input_limit and pairs with junk position/effort arrays are all answered."""
    params = realtime(realtime_trigger='event', input_limit=LIMIT) if mode == 'realtime' else dict(
        input_limit=LIMIT, lockstep_stale_timeout=30.0)   # lock-step: no gap may be what answers them
    probe = supervisor(ros_domain, **params)
    probe.sub('path_speed_stamped')
    stamp = (lambda k: k * ros_io.seconds_to_ns(TS))
    kinds = [dict(), dict(q_dot_d=(LIMIT, -LIMIT) + (0.1,) * 4), dict(junk=True)]
    sent = []

    def sample(k, **kind):
        probe.pair(stamp(k), **kind)
        sent.append(stamp(k))
        if mode == 'lockstep':   # the controller waits for each answer
            probe.wait_until(lambda: stamp(k) in answered(probe), what=f'the answer to pair {k}')
        else:
            probe.spin_for(TS)

    for k in range(1, 11):
        sample(k)
    probe.pair(Y2038)                                  # no answer awaited: its sender is not the loop
    for k in range(11, 71):
        sample(k, **kinds[k % 3])
    after = sent[sent.index(stamp(11)) + 1:]
    probe.wait_until(lambda: set(after) <= answered(probe), timeout=10.0, what='every pair after the next answered')
    probe.wait_until(lambda: probe.diagnostics().get('stamp_jumps_discarded') == '1', timeout=10.0,
                     what='the far pair counted')
    diag = probe.diagnostics()
    assert diag['rejected/stamp_jump'] == '1' and Y2038 not in answered(probe)
    assert diag.get('rejected/magnitude', '0') == '0' and diag.get('rejected/malformed', '0') == '0'


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_with_the_defaults_any_time_base_of_the_stamps_is_answered(supervisor, mode, ros_domain):
    """A sample counter from 0, sim time far from this node's clocks, and ROS time: all paired and answered."""
    probe = supervisor(ros_domain, **(realtime(realtime_trigger='event') if mode == 'realtime' else {}))
    probe.sub('path_speed_stamped')
    ts = ros_io.seconds_to_ns(TS)
    for origin in (0, 5_000 * 10**9 + 123, time.time_ns()):   # each base after the other: the stream jumps
        stamps = [origin + k * ts for k in range(1, 21)]
        for s in stamps:
            probe.pair(s)
            if mode == 'lockstep':
                probe.wait_until(lambda: s in answered(probe) or s == stamps[0], timeout=10.0, what=f'answer {s}')
            else:
                probe.spin_for(TS)
        probe.wait_until(lambda: set(stamps[1:]) <= answered(probe), timeout=10.0, what=f'stamps from {origin}')
    assert probe.diagnostics().get('rejected', '0') == '0'


LOCKSTEP_FLOOD_PERIOD = 0.25


def test_a_lockstep_flood_keeps_diagnostics_within_three_periods(supervisor, ros_domain):
    probe = supervisor(ros_domain, diagnostics_period=LOCKSTEP_FLOOD_PERIOD)
    flood = subprocess.Popen([sys.executable, '-c', FLOOD, str(ros_domain), '1.0'], stdout=subprocess.PIPE, text=True,
                             env=graph_environment(ros_domain))
    try:
        probe.wait_until(lambda: flood.poll() is not None, timeout=60.0, what='the flood to end')
    finally:
        if flood.poll() is None:
            flood.kill()
    out = dict((line.split()[0], line.split()[1:]) for line in flood.stdout.read().splitlines())
    start, end = int(out['start'][0]), int(out['end'][0])
    probe.wait_until(lambda: probe.log['/diagnostics'][-1][0] > end + 2 * LOCKSTEP_FLOOD_PERIOD * 1e9, timeout=30.0,
                     what='/diagnostics after the flood')
    steady = [t for t, _ in probe.log['/diagnostics']]
    gaps = [(b - a) / 1e9 for a, b in zip(steady, steady[1:]) if b > start and a < end]
    print(f'\nlock-step flood {(end - start) / 1e9:.2f} s: largest /diagnostics gap {max(gaps):.3f} s '
          f'(period {LOCKSTEP_FLOOD_PERIOD} s)')
    assert max(gaps) <= 3 * LOCKSTEP_FLOOD_PERIOD
