"""sm_replay end to end: real ``sm_replay`` processes publishing into in-test subscribers over DDS.

* Regression replay: a lock-step run of regular case 4 (shortened path) is recorded by the graph
  engine; a FRESH supervisor process with the run's parameters gets only the recorded
  joint_speed_desired / joint_speed_saturated from sm_replay and must reproduce the recorded
  path_speed sample for sample, exactly. A different a_f must give a different sequence.
* A bag written by an external tool (``rosbags.rosbag2.Writer``, MCAP) replays, as a directory and
  as a bare .mcap file, with the recorded QoS.
* The options: --topics/--exclude, --remap, --clock with a sim-time node, --rate, --loop,
  --start-offset, paused + step from a pipe, SIGINT/SIGTERM stop, bad inputs.

ROS_DOMAIN_ID 140..149 (this file's own), localhost-only discovery. Every wait is bounded.
"""

import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from bringup_scripts import bag

DOMAIN_GRAPH = 140
DOMAIN_REGRESSION = 141
DOMAIN_EXTERNAL = 142
DOMAIN_OPTIONS = 143
NS = 1_000_000_000
T0_NS = 1000 * NS          # bag time of the synthetic bags' first message
START_TIMEOUT = 60.0       # process start-up under load


# ------------------------------------------------------------------------------- helpers ------

def child_env(domain):
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_LOCALHOST_ONLY', None)
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    env['PYTHONUNBUFFERED'] = '1'
    return env


class Proc:
    """A process of this test; stderr (and stdout) to a file, killed at teardown if still alive."""

    def __init__(self, tmp_path, name, argv, domain, stdin=None):
        self.log_path = tmp_path / f'{name}-{time.monotonic_ns()}.log'
        self._log = open(self.log_path, 'w')
        self.proc = subprocess.Popen(argv, env=child_env(domain), stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.PIPE if stdin == 'pipe' else subprocess.DEVNULL)

    @property
    def output(self):
        return self.log_path.read_text()

    def write(self, data: bytes):
        self.proc.stdin.write(data)
        self.proc.stdin.flush()

    def wait(self, timeout=START_TIMEOUT):
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            pytest.fail(f'process did not exit within {timeout} s:\n{self.output}')

    def stop(self, sig=signal.SIGINT, timeout=20.0):
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        return self.wait(timeout)

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)
        if self.proc.stdin:
            try:
                self.proc.stdin.close()
            except OSError:
                pass
        self._log.close()


@pytest.fixture
def procs(tmp_path):
    started = []

    def start(name, argv, domain, stdin=None):
        p = Proc(tmp_path, name, argv, domain, stdin)
        started.append(p)
        return p
    yield start
    for p in started:
        p.kill()


def replay_argv(*args):
    return [sys.executable, '-m', 'bringup_scripts.replay', *[str(a) for a in args]]


class Listener:
    """In-test node in a private Context: subscribes, counts matched publishers, keeps messages."""

    def __init__(self, domain, use_sim_time=False):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter

        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        overrides = [Parameter('use_sim_time', Parameter.Type.BOOL, True)] if use_sim_time else []
        self.node = rclpy.create_node('replay_listener', context=self.context, parameter_overrides=overrides)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.messages = {}     # topic -> [msg]
        self.now_at = {}       # topic -> [node clock ns when each message arrived]
        self.arrival = {}      # topic -> [monotonic s]
        self.matched = {}

    def subscribe(self, topic, msg_type, qos=None):
        from rclpy.event_handler import SubscriptionEventCallbacks
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        qos = qos or QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.VOLATILE)
        self.messages[topic], self.now_at[topic], self.arrival[topic] = [], [], []
        self.matched[topic] = 0

        def on_message(msg):
            self.messages[topic].append(msg)
            self.now_at[topic].append(self.node.get_clock().now().nanoseconds)
            self.arrival[topic].append(time.monotonic())

        def on_matched(status):
            self.matched[topic] = status.current_count
        self.node.create_subscription(msg_type, topic, on_message, qos,
                                      event_callbacks=SubscriptionEventCallbacks(matched=on_matched))

    def spin_until(self, predicate, timeout, what, proc=None):
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                extra = f'\nprocess output:\n{proc.output}' if proc is not None else ''
                pytest.fail(f'timed out after {timeout} s waiting for {what}{extra}')
            self.executor.spin_once(timeout_sec=0.02)

    def spin_for(self, seconds):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)

    def spin_until_exit(self, proc, timeout=START_TIMEOUT + 60):
        self.spin_until(lambda: proc.proc.poll() is not None, timeout, 'sm_replay to finish', proc)
        self.spin_for(0.3)  # what is still in flight
        return proc.proc.returncode

    def close(self):
        import rclpy
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def listener_factory():
    made = []

    def make(domain, use_sim_time=False):
        lst = Listener(domain, use_sim_time)
        made.append(lst)
        return lst
    yield make
    for lst in made:
        lst.close()


def string_bag(path, topics=('/a', '/b', '/c'), n=20, period_ns=100_000_000, t0=T0_NS):
    """Our BagWriter: ``n`` std_msgs/String per topic, '<topic> <i>', at t0 + i * period."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    with bag.BagWriter(path) as writer:
        for topic in topics:
            writer.add_topic(topic, 'std_msgs/msg/String', bag.qos_profiles_yaml([
                {'history': 'unknown', 'depth': 0, 'reliability': 'reliable', 'durability': 'volatile',
                 'deadline': 0, 'lifespan': 0, 'liveliness': 'automatic', 'liveliness_lease_duration': 0,
                 'avoid_ros_namespace_conventions': False}]))
        for i in range(n):
            for topic in topics:
                t = t0 + i * period_ns
                writer.write(topic, serialize_message(String(data=f'{topic} {i}')), t, t)
    return path


def texts(listener, topic):
    return [m.data for m in listener.messages[topic]]


# ------------------------------------------------------------------ regression replay -------

@pytest.fixture(scope='module')
def recorded_run(tmp_path_factory):
    """A lock-step regular case 4 run (path shortened to lambda_end = 2 rad, ~2200 samples)."""
    from bringup_scripts.graph import run_graph
    from bringup_scripts.scenarios import paper_case
    out = tmp_path_factory.mktemp('replay-graph')
    config = dataclasses.replace(paper_case('regular', 4), lambda_end=2.0)
    _trace, extra = run_graph(config, str(out), domain_id=DOMAIN_GRAPH)
    return Path(extra['bag'])


def supervisor_params(bag_dir, tmp_path, **changes):
    """A --params-file for a fresh supervisor: the run config stored in the bag, plus ``changes``."""
    from bringup_scripts.bag_analysis import run_config
    from bringup_scripts.graph import node_parameters, params_yaml
    config = run_config(bag_dir)
    params = {'sm_speed_supervisor': node_parameters(config, None)['sm_speed_supervisor']}
    params['sm_speed_supervisor'].update(changes)
    path = tmp_path / f'supervisor-{len(list(tmp_path.glob("supervisor-*")))}.yaml'
    path.write_text(params_yaml(params))
    return path, config


def replay_into_fresh_supervisor(bag_dir, tmp_path, procs, listener_factory, **changes):
    """path_speed of a new supervisor process fed the bag's q_dot_d / q_dot_ds by sm_replay."""
    from std_msgs.msg import Float64
    params, _ = supervisor_params(bag_dir, tmp_path, **changes)
    lst = listener_factory(DOMAIN_REGRESSION)
    lst.subscribe('/path_speed', Float64)
    sup = procs('supervisor', [sys.executable, '-m', 'sm_speed_supervisor.node', '--ros-args',
                               '--params-file', str(params)], DOMAIN_REGRESSION)
    lst.spin_until(lambda: lst.matched['/path_speed'] >= 1, START_TIMEOUT, 'the supervisor\'s path_speed', sup)
    rep = procs('replay', replay_argv(bag_dir, '--topics', '/joint_speed_desired', '/joint_speed_saturated',
                                      '--order', 'publish', '--wait-for-subscribers', 1,
                                      '--wait-reply', '/joint_speed_saturated:/path_speed',
                                      '--rate', 1000, '--timeout', 60), DOMAIN_REGRESSION)
    code = lst.spin_until_exit(rep)
    assert code == 0, rep.output
    assert sup.proc.poll() is None, f'the supervisor died:\n{sup.output}'
    sup.stop(signal.SIGINT)
    values = [m.data for m in lst.messages['/path_speed']]
    lst.close()
    return values, rep.output


def test_replay_into_fresh_supervisor_reproduces_path_speed_exactly(recorded_run, tmp_path, procs, listener_factory):
    recorded = [m.data for _, _, m in bag.read_bag(recorded_run, ['/path_speed'])['/path_speed']]
    pairs = len(bag.read_bag(recorded_run, ['/joint_speed_saturated'])['/joint_speed_saturated'])
    assert len(recorded) == pairs > 2000
    assert min(recorded) < 0.5 * max(recorded), 'the run never slowed down: nothing to check'

    replayed, output = replay_into_fresh_supervisor(recorded_run, tmp_path, procs, listener_factory)
    assert f'/joint_speed_saturated: {pairs}' in output
    assert len(replayed) == len(recorded)
    assert replayed == recorded   # exact: same inputs, same core, lock-step

    # The check can fail: new supervisor parameters give another path speed from the same data.
    _, config = supervisor_params(recorded_run, tmp_path)
    other, _ = replay_into_fresh_supervisor(recorded_run, tmp_path, procs, listener_factory, a_f=2.0 * config.a_f)
    assert len(other) == len(recorded)
    assert other != recorded
