"""The supervisor beside an independent controller process (test/support/robot_controller.py), real processes over DDS.

Observers never change the motion (monitors subscribing to path_speed mid-run, lock-step and real
time), the graceful stop (the PUMA graph's controller frozen with SIGSTOP for 50, 200 and 1000 ms,
supervisor stopped with SIGINT: the path speed never falls faster than max_deceleration per sample,
the arm stays on its path) and the sample_time check.
"""

import os
import signal
import sys
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from kinematic_controller.path import HelixPath
from sm_launch.process import ProcessGroup, graph_environment
from sm_runtime import ros_io
from sm_runtime.liveness import DEFAULT_STOP_SAMPLES, PERIOD_WINDOW
from sm_speed_supervisor.supervisor import SlidingModeSupervisor
from support import robot_controller  # the controller's own law, for the lock-step reference
from support.waits import spin_until_progress

pytestmark = pytest.mark.graph   # the supervisor in a loop with a controller process

PY = sys.executable
CONTROLLER = robot_controller.__file__
TS = 0.01          # 100 Hz: this shared machine cannot hold 250 Hz with several Python processes
A_F, LAMBDA_DOT_D = 5.0, 1.0
STEP = LAMBDA_DOT_D / (DEFAULT_STOP_SAMPLES * TS) * TS   # the default max_deceleration, per sample
MONITOR = ('import rclpy, sys; from std_msgs.msg import Float64; from sm_runtime import ros_io; '
           'rclpy.init(); n = rclpy.create_node(sys.argv[1]); '
           "n.create_subscription(Float64, 'path_speed', lambda m: None, ros_io.STREAM_QOS); rclpy.spin(n)")


class Probe:
    def __init__(self, domain_id):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('robot_probe', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.log = {}

    def sub(self, topic, msg_type, depth=None):
        """Record ``topic``; ``depth``: the reader's queue (a deeper one loses nothing while the probe is busy)."""
        self.log[topic] = []
        qos = ros_io.DIAGNOSTICS_QOS if topic == '/diagnostics' else ros_io.STREAM_QOS
        if depth is not None:
            qos = QoSProfile(reliability=qos.reliability, durability=qos.durability, history=qos.history, depth=depth)
        self.node.create_subscription(msg_type, topic, lambda m: self.log[topic].append((time.monotonic(), m)), qos)
        return self.log[topic]

    def received(self):
        return sum(len(log) for log in self.log.values())

    def wait_until(self, condition, timeout=60.0, what='condition', progress=None):
        """Spin until ``condition()``. Fails after ``timeout`` s; with ``progress`` (a function), after ``timeout``
        s in which ``progress()`` did not change: a slow run that advances is never cut off by a total."""
        spin_until_progress(self.executor, condition, timeout, what, progress)

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        self.wait_until(lambda: time.monotonic() > end)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def launch(tmp_path, ros_domain):
    made = []

    def start(index):
        group = ProcessGroup(str(tmp_path / f'logs{index}'), graph_environment(ros_domain))
        probe = Probe(ros_domain)
        made.append((group, probe))
        return group, probe

    yield start
    for group, probe in made:
        probe.close()
        group.stop_all(timeout=5.0)
        group.cleanup_shm()


def supervisor(*params):
    argv = [PY, '-m', 'sm_speed_supervisor.node', '--ros-args']
    for key, value in params:
        argv += ['-p', f'{key}:={value}']
    return argv


def realtime_pair(group, probe, sample_time=TS, *extra):
    """Supervisor (real time, default trigger) + controller at TS; returns the supervisor_state log once sliding."""
    group.start('sm_speed_supervisor', supervisor(('mode', 'realtime'), ('sample_time', sample_time), ('a_f', A_F),
                                                  ('lambda_dot_d', LAMBDA_DOT_D), ('diagnostics_period', 0.2),
                                                  *extra))
    group.start('controller', [PY, CONTROLLER, '--sample-time', str(TS)])
    return probe.sub('supervisor_state', JointState)


def lambda_dots(states, since=0.0):
    return [m.position[2] for t, m in states if t >= since]


def start_monitors(group, probe, before):
    for i in range(3):
        group.start(f'monitor{i}', [PY, '-c', MONITOR, f'monitor{i}'])
    probe.wait_until(lambda: probe.node.count_subscribers('path_speed') >= before + 3, what='three monitors')


def test_monitors_joining_mid_run_leave_the_realtime_path_speed_alone(launch):
    group, probe = launch(0)
    states = realtime_pair(group, probe, TS, ('stale_timeout', 0.5))  # the test is about monitors, not stalls
    probe.wait_until(lambda: len(lambda_dots(states)) > 300 and max(lambda_dots(states)[-100:]) > 0.7,
                     what='the path speed riding on the limit')
    probe.spin_for(1.0)
    before = lambda_dots(states, time.monotonic() - 1.0)
    joined = time.monotonic()
    start_monitors(group, probe, probe.node.count_subscribers('path_speed'))
    # 100 answers once the monitors matched (a count, not a second: a slow machine just takes longer).
    matched_at = len(states)
    probe.wait_until(lambda: len(states) >= matched_at + 100, what='100 answers beside the monitors',
                     progress=lambda: len(states))
    during = lambda_dots(states, joined)
    print(f'\nrealtime: lambda_dot in [{min(before):.4f}, {max(before):.4f}] before, '
          f'[{min(during):.4f}, {max(during):.4f}] while 3 monitors joined ({len(during)} samples)')
    assert len(during) >= 100
    # Every answer is eq. (22) steps from the one this probe saw before it: nothing held or reset f_SM
    # meanwhile. Pair stamps one sample apart: exactly one step with the answer's own u. Further apart
    # (a slow machine: the supervisor's tick took only the newest of several pairs, or this probe's queue
    # dropped a state), n steps of unknown u: f lies in [(1 - step)^n f_prev, (1 - step)^n f_prev + 1 - (1 - step)^n].
    f_u = [(ros_io.stamp_to_ns(m.header.stamp), m.position[0], m.position[1]) for t, m in states if t >= joined - 0.5]
    step = A_F * TS
    exact, outside = [], []
    for (t0, f_prev, _), (t1, f, u) in zip(f_u, f_u[1:]):
        n = max(1, round((t1 - t0) / ros_io.seconds_to_ns(TS)))
        if n == 1:
            exact.append(abs(f - ((1 - step) * f_prev + step * u)))
        else:
            low = (1 - step) ** n * f_prev
            if not low - 1e-12 <= f <= low + 1 - (1 - step) ** n + 1e-12:
                outside.append((n, f_prev, f))
    assert exact and max(exact) < 1e-12, 'an answer is not the filter step of its pair'
    assert not outside, f'answers not reachable by eq. (22) from the one before: {outside[:5]}'
    # A monitor taken for a consumer would hold f_SM at 0 (the path stops); how far the band widens while
    # three Python processes start beside it is the machine's speed (printed above), not asserted.
    assert min(during) > 0.0, 'a monitor held the path speed at 0'


@pytest.mark.slow
def test_monitors_joining_mid_run_leave_the_lockstep_answers_unchanged(launch):
    group, probe = launch(1)
    samples = 6000
    states = probe.sub('supervisor_state', JointState, depth=samples)  # the probe's own queue never overflows
    group.start('sm_speed_supervisor', supervisor(('sample_time', TS), ('a_f', A_F), ('lambda_dot_d', LAMBDA_DOT_D)))
    group.start('controller', [PY, CONTROLLER, '--lockstep', '--samples', str(samples), '--sample-time', str(TS)])
    probe.wait_until(lambda: len(states) > 300, what='lock-step under way')
    start_monitors(group, probe, probe.node.count_subscribers('path_speed'))
    joined_at = len(states)
    probe.wait_until(lambda: group.procs['controller'].poll() is not None, timeout=60.0, what='the run to end',
                     progress=lambda: len(states))
    probe.spin_for(0.5)
    assert group.procs['controller'].returncode == 0
    assert joined_at < samples - 100, 'the monitors joined only after the run'
    core = SlidingModeSupervisor(A_F, TS, LAMBDA_DOT_D)
    lambda_dot, expected = 0.0, []
    for _ in range(samples):
        lambda_dot = core.update(*robot_controller.pair(lambda_dot))
        expected.append(lambda_dot)
    # Lock-step writers run at most their acknowledgement window ahead of any reader and the probe's queue
    # holds the run: from its first state on (its reader may be discovered after the first answers), the
    # probe has every one, to the last.
    got = sorted((round(ros_io.stamp_to_ns(m.header.stamp) / ros_io.seconds_to_ns(TS)), m.position[2]) for _, m in states)
    ks = [k for k, _ in got]
    assert ks == list(range(ks[0], samples)) and ks[0] < joined_at, (ks[:3], ks[-3:], len(ks), joined_at)
    np.testing.assert_allclose([v for _, v in got], [expected[k] for k, _ in got], rtol=0, atol=1e-12)
    assert min(expected[joined_at:]) < 0.85 * LAMBDA_DOT_D  # the monitors joined while it slides on the limit


# The PUMA graph in real time with its controller frozen (SIGSTOP) 50, 200 and 1000 ms: one run, three freezes ---
FREEZES = (0.05, 0.2, 1.0)          # s
GRAPH_STALE = 0.1                   # s: stale_timeout / command_timeout of the graph's nodes (10 samples)
SAMPLES = 50                        # samples of normal motion judged before the first freeze, and before/after each


def graph_argv(tmp_path, joint_speed_max=None):
    """argv of the three PUMA nodes at TS in real time: the paper's regular case 4, the arm starting on the path
    (``joint_speed_max``: the controller's limit instead of the paper's, rad/s)."""
    import dataclasses
    from bringup_scripts.experiments.batch import initial_joints
    from bringup_scripts.experiments.graph import node_parameters, params_yaml
    from bringup_scripts.experiments.scenarios import paper_case
    config = paper_case('regular', 4)
    config = dataclasses.replace(config, robot_start=config.path_start)
    params = node_parameters(config, initial_joints(config), mode='realtime')
    for node in params.values():
        node.update(sample_time=TS, diagnostics_period=0.2)
    params['puma_sim']['command_timeout'] = GRAPH_STALE
    params['kinematic_controller'].update(stale_timeout=GRAPH_STALE)
    params['sm_speed_supervisor'].update(stale_timeout=GRAPH_STALE)
    if joint_speed_max is not None:
        params['kinematic_controller']['joint_speed_max'] = [joint_speed_max] * 6
    path = tmp_path / 'params.yaml'
    path.write_text(params_yaml(params))
    argv = {'puma_sim': [PY, '-m', 'puma_sim.node', '--ros-args', '--params-file', str(path),
                         '-r', 'joint_speed_command:=joint_speed_saturated'],
            'sm_speed_supervisor': [PY, '-m', 'sm_speed_supervisor.node', '--ros-args', '--params-file', str(path)],
            'kinematic_controller': [PY, '-m', 'kinematic_controller.node', '--ros-args', '--params-file', str(path)]}
    return argv, params


def distance_to_path(controller_params, states):
    """Distance of the end effector (p = p_ref - e from controller_state) to the helix, m, per message."""
    c = controller_params
    path = HelixPath(c['path_start'], c['path_orientation'], lambda_end=c['lambda_end'])
    grid = np.array([path.f(lam)[:3] for lam in np.linspace(0.0, c['lambda_end'], 20001)])
    p = np.array([np.array(m.position[4:7]) - np.array(m.position[10:13]) for m in states])
    return np.array([np.min(np.linalg.norm(grid - point, axis=1)) for point in p])


@pytest.fixture(scope='module')
def frozen_run(tmp_path_factory, module_ros_domain):
    """One real-time run; the controller is frozen FREEZES[i] s each, 1 s apart; it must still finish its path."""
    tmp_path = tmp_path_factory.mktemp('frozen')
    group = ProcessGroup(str(tmp_path / 'logs'), graph_environment(module_ros_domain))
    probe = Probe(module_ros_domain)
    try:
        # Half the paper's joint speed limit: the path takes ~9 s, so the three freezes fit even when a loaded
        # machine is slow to start the probe.
        argv, params = graph_argv(tmp_path, joint_speed_max=0.25)
        speeds = probe.sub('path_speed', Float64)
        cstate = probe.sub('controller_state', JointState)
        jstates = probe.sub('joint_states', JointState)   # the simulator's applied command per tick (velocity)
        for name, cmd in argv.items():
            group.start(name, cmd)
        probe.wait_until(lambda: any(m.position[1] > 0.3 for _, m in cstate), timeout=60.0, what='the arm moving')
        # A count, not a time: SAMPLES controller samples and path speeds before the first freeze and after each.
        mark = [len(speeds), len(cstate)]

        def new_samples():  # the lesser count since ``mark``: each stream must advance
            return min(len(speeds) - mark[0], len(cstate) - mark[1])
        probe.wait_until(lambda: new_samples() >= SAMPLES, what=f'{SAMPLES} samples of normal motion',
                         progress=new_samples)
        controller = group.procs['kinematic_controller']
        windows = []
        lambda_end = params['kinematic_controller']['lambda_end']
        for seconds in FREEZES:
            assert controller.poll() is None and cstate[-1][1].position[0] < lambda_end - 0.5, \
                'the path ended before the freezes'
            start = tuple(max(0, len(log) - SAMPLES) for log in (speeds, cstate, jstates))
            frozen = time.monotonic()
            os.kill(controller.pid, signal.SIGSTOP)
            probe.spin_for(seconds)   # the freeze itself: the one duration this test is about
            os.kill(controller.pid, signal.SIGCONT)
            resumed = time.monotonic()
            mark[:] = [len(speeds), len(cstate)]
            probe.wait_until(lambda: new_samples() >= SAMPLES or controller.poll() is not None,
                             what=f'{SAMPLES} samples after the freeze', progress=new_samples)
            windows.append(dict(seconds=seconds, frozen=frozen, resumed=resumed, start=start,
                                end=(len(speeds), len(cstate), len(jstates))))
        probe.wait_until(lambda: controller.poll() is not None, timeout=60.0, what='the controller to finish the path')
        probe.spin_for(0.2)
        yield dict(speeds=speeds, cstate=cstate, jstates=jstates, windows=windows, params=params,
                   returncode=controller.returncode)
    finally:
        probe.close()
        group.stop_all(timeout=5.0)
        group.cleanup_shm()


def held_commands(jstates):
    """(applied s at most, velocity) of each run of received ticks that applied one and the same nonzero command,
    from the simulator's joint_states (velocity = the command applied at that tick, integrated over every sample
    period since the tick before, skipped ones too). The run is bounded by the received ticks either side of it,
    so a tick the probe lost only lengthens it: at most stamp(next) - stamp(previous) + Ts, measured from the
    simulator's own stamps whatever stalled."""
    stamps = [ros_io.stamp_to_ns(m.header.stamp) / 1e9 for m in jstates]
    out, i = [], 1
    while i < len(jstates):
        j = i
        while j + 1 < len(jstates) and list(jstates[j + 1].velocity) == list(jstates[i].velocity):
            j += 1
        if any(jstates[i].velocity):
            end = stamps[j + 1] if j + 1 < len(jstates) else stamps[j] + TS
            out.append((end - stamps[i - 1] + TS, np.array(jstates[i].velocity)))
        i = j + 1
    return out


@pytest.mark.parametrize('seconds', FREEZES)
def test_a_frozen_controller_stops_the_path_gracefully_and_the_run_goes_on(frozen_run, seconds):
    run = frozen_run
    w = next(w for w in run['windows'] if w['seconds'] == seconds)
    frozen, resumed = w['frozen'], w['resumed']
    sup = run['params']['sm_speed_supervisor']
    step = sup['lambda_dot_d'] / DEFAULT_STOP_SAMPLES      # the default max_deceleration times Ts: 0.25 per sample
    # The window is counted: SAMPLES path speeds and controller samples before the freeze, SAMPLES after it.
    speeds = [m.data for _, m in run['speeds'][w['start'][0]:w['end'][0]]]
    samples = [m for _, m in run['cstate'][w['start'][1]:w['end'][1]]]
    jstates = [m for _, m in run['jstates'][w['start'][2]:w['end'][2]]]
    used = [m.position[1] for m in samples]   # the lambda_dot the controller moved the arm with
    assert len(speeds) >= 2 * SAMPLES and len(samples) >= 2 * SAMPLES, 'the path ended before the window did'
    supervisor_drop = max(a - b for a, b in zip(speeds, speeds[1:]))
    controller_drop = max(a - b for a, b in zip(used, used[1:]))
    first = run['windows'][0]['start'][1]
    normal = [m for _, m in run['cstate'][first:first + SAMPLES]]   # the SAMPLES before the first freeze
    band = float(np.max(distance_to_path(run['params']['kinematic_controller'], normal)))
    worst = float(np.max(distance_to_path(run['params']['kinematic_controller'], samples)))
    before = [m.data for t, m in run['speeds'] if t < frozen][-1]
    during = [m.data for t, m in run['speeds'] if frozen <= t <= resumed + 0.05]
    print(f'\nSIGSTOP {seconds * 1e3:.0f} ms: supervisor path speed {before:.3f} -> {min(during, default=before):.3f}, '
          f'largest drop per answer {supervisor_drop:.4f}, the controller\'s {controller_drop:.4f} (bound {step:.4f}); '
          f'distance to the path {worst * 1e3:.2f} mm (before the freezes up to {band * 1e3:.2f} mm)')
    assert supervisor_drop <= step * (1 + 1e-9), 'the supervisor stepped the path speed down'
    assert controller_drop <= step * (1 + 1e-9), 'the controller stepped its lambda_dot down'
    # While the controller is frozen the simulator's drives hold its last command until command_timeout on its
    # steady clock, plus however long the simulator itself was stalled then: the arm runs on along the tangent,
    # s = v * hold, and leaves the helix (radius R) by s^2 / (2 R). The hold is not assumed (GRAPH_STALE + some
    # stall) but measured in this run: the longest one command was applied, from the simulator's own
    # joint_states stamps (held_commands). That, on top of the band before the freezes, is the arm's normal band.
    c = run['params']['kinematic_controller']
    helix = HelixPath(c['path_start'], c['path_orientation'])
    speed = before * float(np.linalg.norm(helix.df_dlambda(0.0)[:3]))
    holds = held_commands(jstates)
    assert holds, 'no joint_states with a nonzero command in the window'
    hold = max(h for h, _ in holds)
    limit = band + (speed * hold) ** 2 / (2 * helix.radius) + 0.5e-3
    print(f'  (limit {limit * 1e3:.2f} mm: the last command held {hold * 1e3:.0f} ms at {speed:.3f} m/s, measured)')
    assert worst <= limit, 'the arm left its normal band around the path'
    if seconds > GRAPH_STALE + 0.05:    # the supervisor saw stale input: it ramped (in steps of at most `step`)
        assert min(during) < before - 2 * step
    if seconds >= 1.0:
        assert min(during) == 0.0
        assert any(not any(m.velocity) for m in jstates), 'the simulator never stopped the arm during the freeze'
    assert run['returncode'] == 0, 'the controller did not finish the path'


def test_sigint_ramps_the_path_speed_to_zero_before_the_supervisor_exits(launch):
    group, probe = launch(3)
    realtime_pair(group, probe)
    speeds = probe.sub('path_speed', Float64)
    probe.wait_until(lambda: len(speeds) > 200 and max(m.data for _, m in speeds[-50:]) > 0.7,
                     what='the path speed riding on the limit')
    proc = group.procs['sm_speed_supervisor']
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    # Exit follows the ramp's answers: the wait fails only when nothing arrives and the process stays.
    probe.wait_until(lambda: proc.poll() is not None, timeout=20.0, what='the supervisor to exit',
                     progress=lambda: len(speeds))
    exited = time.monotonic() - sent
    # The ramp's last answer (0) was acknowledged before the exit (close() waits for it): take what is queued.
    probe.wait_until(lambda: speeds[-1][1].data == 0.0, timeout=20.0, what='the ramp\'s final 0',
                     progress=lambda: len(speeds))
    values = [m.data for _, m in speeds]
    drops = [a - b for a, b in zip(values, values[1:])]
    print(f'\nSIGINT: exit after {exited:.2f} s, last path speed {values[-1]}, largest drop {max(drops):.4f}')
    assert proc.returncode == 0   # how soon it exits is the machine's speed: the ramp is asserted below
    assert values[-1] == 0.0
    assert max(drops) <= STEP * (1 + 1e-9)
    assert 'shutdown: path speed ramped to 0' in open(os.path.join(group.log_dir, 'sm_speed_supervisor.log')).read()


def test_a_sample_time_four_times_off_is_reported_within_one_period_window(launch):
    group, probe = launch(4)
    diags = probe.sub('/diagnostics', DiagnosticArray)
    states = realtime_pair(group, probe, 4 * TS)

    def warned():
        return [t for t, m in diags for s in m.status if 'speed supervisor' in s.name
                and s.message == 'sample_time mismatch' and s.level == s.WARN]

    probe.wait_until(lambda: warned(), timeout=60.0, what='the sample_time WARN')
    first_pair = states[0][0] if states else None
    delay = warned()[0] - first_pair
    first = next(s for t, m in diags for s in m.status if s.message == 'sample_time mismatch')
    values = {kv.key: kv.value for kv in first.values}
    print(f'\nsample_time 4x off: WARN {delay:.2f} s after the first answer, after {values["pairs"]} answered pairs, '
          f'input_period_s {values["input_period_s"]}, sample_time_s {values["sample_time_s"]}')
    # Not before a window of periods (PERIOD_WINDOW + 1 advancing pair stamps). How many pairs were answered by
    # then is not asserted: a pair whose stamp does not advance (a starved controller) is answered but adds no
    # period, so on a loaded machine the window fills later, counted in pairs as in seconds.
    assert int(values['pairs']) >= PERIOD_WINDOW
    # The period it reports is the one it measured on the pair stamps (the controller's 10 ms timer), not the
    # configured 40 ms: nearer the first (a median of stamps; only a controller that could not hold half its
    # rate would move it, and then its sample time would not be 4x off).
    assert float(values['sample_time_s']) == 4 * TS
    assert float(values['input_period_s']) < 2 * TS, values
    probe.spin_for(0.5)
    log = open(os.path.join(group.log_dir, 'sm_speed_supervisor.log')).read()
    assert log.count('check sample_time') == 1
