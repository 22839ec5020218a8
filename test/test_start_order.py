"""The three nodes started by hand, in any order, 3 s apart, with the shipped params files: the lock-step
start handshake loses no message, and the recorded run equals the batch engine to 1e-9.

As a user would: ``sm_record`` first (sim time, the graph engine's topics), then ``puma_sim`` (its
command remapped to ``joint_speed_saturated``), ``kinematic_controller`` and ``sm_speed_supervisor`` as
separate processes with ``src/<pkg>/config/regular.yaml`` and, because the bag must hold every sample,
the graph's ``start_barrier`` (each writer waits for its readers, the recorder's included, however
long discovery takes: docs/startup.md). An observer that subscribes to path_speed and joint_states
mid-run changes no number.
"""

import itertools
import json
import os
import re
import sys
import textwrap
import time

import numpy as np
import pytest

from bringup_scripts.experiments.bag_analysis import RUN_METADATA, trace_from_bag
from bringup_scripts.experiments.batch import initial_joints, run_batch
from bringup_scripts.experiments.graph import RECORDED_TOPICS, SUPERVISOR_TOPICS, start_barrier
from bringup_scripts.experiments.scenarios import paper_case
from bringup_scripts.experiments.trace import FIELDS
from sm_bag import BagProgress
from sm_launch.runner import StallWatchdog
from support.processes import START_TIMEOUT, start_processes

pytestmark = pytest.mark.graph   # the three nodes started by hand

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NODES = ('puma_sim', 'kinematic_controller', 'sm_speed_supervisor')
OUTPUTS = {'puma_sim': ('joint_states', 'ee_pose', 'robot_markers', '/clock'),
           'kinematic_controller': ('joint_speed_desired', 'joint_speed_saturated', 'controller_state', 'reference_markers'),
           'sm_speed_supervisor': ('path_speed', 'supervisor_state')}
ORDERS = list(itertools.permutations(NODES))
#: Three orders that cover every node started first and last; the other three are in the slow tier.
QUICK = [('puma_sim', 'kinematic_controller', 'sm_speed_supervisor'),
         ('sm_speed_supervisor', 'puma_sim', 'kinematic_controller'),
         ('kinematic_controller', 'sm_speed_supervisor', 'puma_sim')]
GAP_S = 3.0          # between two starts: the scenario itself
STALL_TIMEOUT = 120.0  # no new controller sample in the bag for this long: the run is stuck (any total is fine)
PY = sys.executable

#: A stand-alone observer: subscribes to path_speed and joint_states, prints what it got at SIGINT.
OBSERVER = textwrap.dedent('''
    import json, rclpy
    from rclpy.executors import ExternalShutdownException
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64
    from sm_runtime import ros_io
    rclpy.init()
    node = rclpy.create_node('observer')
    got = {'path_speed': 0, 'joint_states': 0, 'first_joint_states_ns': None}
    def on_state(m):
        got['joint_states'] += 1
        if got['first_joint_states_ns'] is None:
            got['first_joint_states_ns'] = ros_io.stamp_to_ns(m.header.stamp)
    node.create_subscription(Float64, 'path_speed', lambda m: got.__setitem__('path_speed', got['path_speed'] + 1),
                             ros_io.STREAM_QOS)
    node.create_subscription(JointState, 'joint_states', on_state, ros_io.STREAM_QOS)
    print('observer: subscribed', flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    print('OBSERVED ' + json.dumps(got), flush=True)
''')


def node_argv(name):
    module = {'puma_sim': 'puma_sim.node', 'kinematic_controller': 'kinematic_controller.node',
              'sm_speed_supervisor': 'sm_speed_supervisor.node'}[name]
    # Each node's own outputs: the simulator holds sample 0 for the graph counts of every entry it gets.
    entries = [e for e in start_barrier(paper_case('regular', 4)) if e.rpartition(':')[0] in OUTPUTS[name]]
    barrier = ', '.join(f'"{entry}"' for entry in entries)
    argv = [PY, '-m', module, '--ros-args', '--params-file', os.path.join(ROOT, 'src', name, 'config', 'regular.yaml'),
            '-p', f'start_barrier:=[{barrier}]']
    if name == 'puma_sim':
        argv += ['-r', 'joint_speed_command:=joint_speed_saturated']
    return argv


def recorder_argv(bag_dir, config):
    # --depth above a whole run's messages per topic: a recorder stalled by the loaded machine loses none
    # (its KEEP_LAST queue overflowing is a loss this test is not about).
    argv = [PY, '-m', 'sm_bag_transport.record', '--output', str(bag_dir), '--use-sim-time', '--depth', '20000',
            '--metadata', f'{RUN_METADATA}={json.dumps({"config": json.dumps(config.to_dict())})}']
    for topic, type_name in dict(RECORDED_TOPICS, **SUPERVISOR_TOPICS).items():
        argv += ['--topic', f'{topic}:{type_name}']
    return argv


def log_text(group, name):
    with open(os.path.join(group.log_dir, f'{name}.log'), encoding='utf-8', errors='replace') as f:
        return f.read()


def wait_for_line(group, name, pattern, timeout=START_TIMEOUT):
    """Wait (bounded) until ``name``'s log has a line matching ``pattern``; returns the match."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = re.search(pattern, log_text(group, name))
        if m:
            return m
        exited = [n for n in group.procs if group.procs[n].poll() is not None]
        assert not exited, f'{exited} exited early:\n' + '\n'.join(group.log_tail(n) for n in exited)
        group.watch(0.05)
    raise AssertionError(f'{name} did not log {pattern!r} within {timeout:.0f} s:\n{group.log_tail(name)}')


def run_by_hand(tmp_path, order, domain_id, observe=False):
    """Start the recorder, then ``order`` GAP_S apart; returns (trace, {name: log text})."""
    config = paper_case('regular', 4)
    group = start_processes(tmp_path / 'logs', domain_id)
    bag_dir = tmp_path / 'bag'
    try:
        group.start('sm_record', recorder_argv(bag_dir, config))
        wait_for_line(group, 'sm_record', r'sm_record: recording')
        for i, name in enumerate(order):
            started = time.monotonic()
            group.start(name, node_argv(name))
            wait_for_line(group, name, r'\]: start: ')  # its start-up line: parameters read, endpoints made
            if i + 1 < len(order):
                exited = group.watch(max(0.0, GAP_S - (time.monotonic() - started)))
                assert not exited, f'{exited} exited during the start:\n' + '\n'.join(group.log_tail(n) for n in exited)
        if observe:
            wait_for_line(group, 'kinematic_controller', r'start: peers matched|lambda reached', timeout=STALL_TIMEOUT)
            group.start('observer', [PY, '-c', OBSERVER])
        others = [n for n in group.procs if n != 'kinematic_controller']
        group.wait_for('kinematic_controller', watch=others, watchdog=StallWatchdog(
            BagProgress(str(bag_dir), '/controller_state').poll, STALL_TIMEOUT, 'the bag\'s controller samples'))
        for name in ('observer', 'sm_speed_supervisor', 'puma_sim', 'sm_record'):
            if name in group.procs:
                assert group.stop(name, timeout=10.0) == 0, f'{name}: {group.log_tail(name)}'
    finally:
        group.stop_all(timeout=3.0)
        group.cleanup_shm()
    logs = {name: log_text(group, name) for name in group.procs}
    return trace_from_bag(str(bag_dir)), bag_dir, logs


def missing_samples(bag_dir, n):
    """{topic: sample indices of 0..n-1 (stamp k*Ts) the bag lacks}, for the failure message."""
    from sm_bag import iter_bag
    topics = ['/joint_states', '/joint_speed_desired', '/joint_speed_saturated', '/controller_state', '/path_speed']
    seen = {t: set() for t in topics}
    for item in iter_bag(str(bag_dir), topics[:4]):
        seen[item.topic].add(item.msg.header.stamp.sec * 10**9 + item.msg.header.stamp.nanosec)
    return {t: [k for k in range(n) if k * 1_000_000 not in seen[t]][:10] for t in topics[:4]}


def check_equals_batch(trace, bag_dir, logs):
    batch = run_batch(paper_case('regular', 4))
    assert len(trace) == len(batch) > 5000, (
        f'missing in the bag: {missing_samples(bag_dir, len(batch))}\n'
        + '\n'.join(line for text in logs.values() for line in text.splitlines()
                    if 'sm_record: wrote' in line or 'start: ' in line))
    for name in FIELDS:
        np.testing.assert_allclose(trace[name], batch[name], rtol=0, atol=1e-9, err_msg=name)


def check_waits_were_logged(order, logs):
    """A node that had its first message before its consumer started logged one line naming the topic and
    the role it waited for, and one when it went on (any node: at most one of each; discovery may lag)."""
    i = {name: order.index(name) for name in order}
    sim, controller, supervisor = (i[n] for n in NODES)
    expected = [('puma_sim', sim < controller, '/joint_states waits for the controller'),
                # the controller has a first message once joint_states came: after the simulator started
                ('kinematic_controller', max(sim, controller) < supervisor,
                 '/joint_speed_desired waits for the supervisor')]
    for node, must_wait, line in expected:
        holds = logs[node].count('start: holding the first message')
        assert holds <= 1 and logs[node].count('start: peers matched') == holds, logs[node]
        if must_wait:
            assert holds == 1 and line in logs[node], logs[node]


@pytest.mark.parametrize('order', [pytest.param(o, id='-'.join(n.split('_')[-1] for n in o),
                                                marks=() if o in QUICK else pytest.mark.slow) for o in ORDERS])
def test_any_start_order_records_the_batch_run(tmp_path, order, module_ros_domain):
    # One domain for all: each run's processes are stopped before the next starts.
    trace, bag_dir, logs = run_by_hand(tmp_path, order, module_ros_domain)
    check_equals_batch(trace, bag_dir, logs)
    check_waits_were_logged(order, logs)
    for name in NODES:
        assert len(re.findall(r'\]: start: (lockstep|realtime)', logs[name])) == 1, logs[name]
    # The shipped sim config solves the same IK as the batch engine: q(0) to the last bit.
    q0 = json.loads(re.search(r'q\(0\)=(\[[^\]]*\])', logs['puma_sim']).group(1))
    assert q0 == initial_joints(paper_case('regular', 4)).tolist()


@pytest.mark.slow
def test_an_observer_joining_mid_run_changes_nothing(tmp_path, module_ros_domain):
    order = ('puma_sim', 'kinematic_controller', 'sm_speed_supervisor')
    trace, bag_dir, logs = run_by_hand(tmp_path, order, module_ros_domain, observe=True)
    check_equals_batch(trace, bag_dir, logs)
    got = json.loads(re.search(r'OBSERVED (\{.*\})', logs['observer']).group(1))
    assert got['path_speed'] > 0 and got['joint_states'] > 0, got
    assert got['first_joint_states_ns'] > 0, f'the observer did not join mid-run: {got}'
