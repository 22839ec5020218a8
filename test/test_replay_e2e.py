"""sm_replay end to end: real ``sm_replay`` processes publishing into in-test subscribers over DDS.

* Regression replay: a lock-step run of regular case 4 (shortened path) is recorded by the graph
  engine; a FRESH supervisor process with the run's parameters gets only the recorded
  joint_speed_desired / joint_speed_saturated from sm_replay and must reproduce the recorded
  path_speed sample for sample, exactly. A different a_f must give a different sequence.
* A bag written by an external tool (``rosbags.rosbag2.Writer``, MCAP) replays, as a directory and
  as a bare .mcap file, with the recorded QoS.
* The options: --topics/--exclude, --remap, --clock with a sim-time node, --rate, --loop,
  --start-offset, paused + step from a pipe, SIGINT/SIGTERM stop, bad inputs.

ROS_DOMAIN_IDs of this file's own, localhost-only discovery. Every wait is bounded.
"""

import dataclasses
import signal
import subprocess
import sys
from pathlib import Path

import pytest

import sm_bag as bag
from support.listener import Listener
from support.processes import START_TIMEOUT, Proc, child_env, replay_argv

NS = 1_000_000_000
T0_NS = 1000 * NS          # bag time of the synthetic bags' first message


# ------------------------------------------------------------------------------- helpers ------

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
def recorded_run(tmp_path_factory, module_ros_domain):
    """A lock-step regular case 4 run (path shortened to lambda_end = 2 rad, ~2200 samples)."""
    from bringup_scripts.experiments.graph import run_graph
    from bringup_scripts.experiments.scenarios import paper_case
    out = tmp_path_factory.mktemp('replay-graph')
    config = dataclasses.replace(paper_case('regular', 4), lambda_end=2.0)
    _trace, extra = run_graph(config, str(out), domain_id=module_ros_domain)
    return Path(extra['bag'])


def supervisor_params(bag_dir, tmp_path, **changes):
    """A --params-file for a fresh supervisor: the run config stored in the bag, plus ``changes``."""
    from bringup_scripts.experiments.bag_analysis import run_config
    from bringup_scripts.experiments.graph import node_parameters, params_yaml
    config = run_config(bag_dir)
    params = {'sm_speed_supervisor': node_parameters(config, None)['sm_speed_supervisor']}
    params['sm_speed_supervisor'].update(changes)
    path = tmp_path / f'supervisor-{len(list(tmp_path.glob("supervisor-*")))}.yaml'
    path.write_text(params_yaml(params))
    return path, config


def replay_into_fresh_supervisor(bag_dir, tmp_path, procs, listener_factory, domain, **changes):
    """path_speed of a new supervisor process fed the bag's q_dot_d / q_dot_ds by sm_replay.

    The test is part of the lock-step loop: it answers each path_speed on /replay_ack, and sm_replay
    waits for that answer (--wait-reply), so the test never falls behind the supervisor's queue.
    The answer's type is not in the bag: sm_replay takes it from the test's publisher.
    """
    from std_msgs.msg import Empty, Float64
    params, _ = supervisor_params(bag_dir, tmp_path, **changes)
    lst = listener_factory(domain)
    ack = lst.node.create_publisher(Empty, '/replay_ack', 1000)
    lst.subscribe('/path_speed', Float64, then=lambda _msg: ack.publish(Empty()))
    sup = procs('supervisor', [sys.executable, '-m', 'sm_speed_supervisor.node', '--ros-args',
                               '--params-file', str(params)], domain)
    lst.spin_until(lambda: lst.matched['/path_speed'] >= 1, START_TIMEOUT, 'the supervisor\'s path_speed', sup)
    rep = procs('replay', replay_argv(bag_dir, '--topics', '/joint_speed_desired', '/joint_speed_saturated',
                                      '--order', 'publish', '--wait-for-subscribers', 1,
                                      '--wait-reply', '/joint_speed_saturated:/replay_ack',
                                      '--rate', 1000, '--timeout', 60), domain)
    code = lst.spin_until_exit(rep)
    assert code == 0, rep.output
    assert sup.proc.poll() is None, f'the supervisor died:\n{sup.output}'
    sup.stop(signal.SIGINT)
    values = [m.data for m in lst.messages['/path_speed']]
    lst.close()
    return values, rep.output


@pytest.mark.graph
def test_replay_into_fresh_supervisor_reproduces_path_speed_exactly(recorded_run, tmp_path, procs, listener_factory,
                                                                   ros_domain):
    recorded = [m.data for _, _, m in bag.read_bag(recorded_run, ['/path_speed'])['/path_speed']]
    pairs = len(bag.read_bag(recorded_run, ['/joint_speed_saturated'])['/joint_speed_saturated'])
    assert len(recorded) == pairs > 2000
    assert min(recorded) < 0.5 * max(recorded), 'the run never slowed down: nothing to check'

    replayed, output = replay_into_fresh_supervisor(recorded_run, tmp_path, procs, listener_factory, ros_domain)
    assert f'/joint_speed_saturated: {pairs}' in output
    assert len(replayed) == len(recorded)
    assert replayed == recorded   # exact: same inputs, same core, lock-step

    # The check can fail: new supervisor parameters give another path speed from the same data.
    _, config = supervisor_params(recorded_run, tmp_path)
    other, _ = replay_into_fresh_supervisor(recorded_run, tmp_path, procs, listener_factory, ros_domain,
                                      a_f=2.0 * config.a_f)
    assert len(other) == len(recorded)
    assert other != recorded


# ------------------------------------------------------------- a bag from another tool -------

def rosbags_bag(path, unknown_type=False):
    """A rosbag2 MCAP bag written by ``rosbags`` (not our writer), 30 Strings and 30 PointStamped.

    /chatter offers reliable + transient_local with the discovery trap (history unknown, depth 0);
    /points offers best_effort + volatile, keep_last 7.
    """
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    infinite = QosTime(sec=9223372036, nsec=854775807)

    def qos(history, depth, reliability, durability):
        return Qos(history=history, depth=depth, reliability=reliability, durability=durability,
                   deadline=infinite, lifespan=infinite, liveliness=QosLiveliness.AUTOMATIC,
                   liveliness_lease_duration=infinite, avoid_ros_namespace_conventions=False)
    string = store.types['std_msgs/msg/String']
    point = store.types['geometry_msgs/msg/PointStamped']
    header = store.types['std_msgs/msg/Header']
    stamp = store.types['builtin_interfaces/msg/Time']
    vector = store.types['geometry_msgs/msg/Point']
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        chatter = writer.add_connection('/chatter', 'std_msgs/msg/String', typestore=store, offered_qos_profiles=[
            qos(QosHistory.UNKNOWN, 0, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL)])
        points = writer.add_connection('/points', 'geometry_msgs/msg/PointStamped', typestore=store,
                                       offered_qos_profiles=[qos(QosHistory.KEEP_LAST, 7, QosReliability.BEST_EFFORT,
                                                                 QosDurability.VOLATILE)])
        if unknown_type:
            custom = writer.add_connection('/custom', 'no_such_msgs/msg/Thing', msgdef='int32 x\n',
                                           rihs01='RIHS01_' + '0' * 64)
            writer.write(custom, T0_NS, b'\x00\x01\x00\x00\x05\x00\x00\x00')
        for i in range(30):
            t = T0_NS + i * 20_000_000
            writer.write(chatter, t, store.serialize_cdr(string(data=f'hello {i}'), 'std_msgs/msg/String'))
            msg = point(header=header(stamp=stamp(sec=t // NS, nanosec=t % NS), frame_id='map'),
                        point=vector(x=float(i), y=-0.5 * i, z=1e-3 * i))
            writer.write(points, t + 1, store.serialize_cdr(msg, 'geometry_msgs/msg/PointStamped'))
    return path


@pytest.mark.parametrize('as_file', [False, True], ids=['directory', 'bare-mcap'])
def test_bag_written_by_rosbags_replays_with_its_qos(tmp_path, procs, listener_factory, as_file, ros_domain):
    from geometry_msgs.msg import PointStamped
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    bag_dir = rosbags_bag(tmp_path / 'external')
    target = next(bag_dir.glob('*.mcap')) if as_file else bag_dir
    lst = listener_factory(ros_domain)
    lst.subscribe('/chatter', String)
    lst.subscribe('/points', PointStamped, QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT,
                                                      durability=DurabilityPolicy.VOLATILE))
    rep = procs('replay', replay_argv(target, '--wait-for-subscribers', 1), ros_domain)
    lst.spin_until(lambda: lst.node.count_publishers('/points') >= 1, START_TIMEOUT, 'sm_replay\'s publishers', rep)
    offered = {t: lst.node.get_publishers_info_by_topic(t)[0].qos_profile for t in ('/chatter', '/points')}
    assert lst.spin_until_exit(rep) == 0, rep.output
    assert texts(lst, '/chatter') == [f'hello {i}' for i in range(30)]
    points = lst.messages['/points']
    assert [(p.point.x, p.point.y, p.point.z) for p in points] == [(float(i), -0.5 * i, 1e-3 * i) for i in range(30)]
    assert [p.header.frame_id for p in points] == ['map'] * 30
    assert points[3].header.stamp.sec == (T0_NS + 3 * 20_000_000) // NS
    assert points[3].header.stamp.nanosec == (T0_NS + 3 * 20_000_000) % NS
    # The recorded QoS, made valid: reliable transient_local from an 'unknown'/0 offer; best effort.
    assert offered['/chatter'].reliability == ReliabilityPolicy.RELIABLE
    assert offered['/chatter'].durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert offered['/points'].reliability == ReliabilityPolicy.BEST_EFFORT
    assert offered['/points'].durability == DurabilityPolicy.VOLATILE


def test_qos_override_and_unknown_type_error(tmp_path, procs, listener_factory, ros_domain):
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    from std_msgs.msg import String

    bag_dir = rosbags_bag(tmp_path / 'external', unknown_type=True)
    bad = subprocess.run(replay_argv(bag_dir), env=child_env(ros_domain), capture_output=True, text=True,
                         timeout=START_TIMEOUT)
    assert bad.returncode == 2
    assert 'Traceback' not in bad.stderr
    lines = bad.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('sm_replay: error:'), bad.stderr
    assert '/custom (no_such_msgs/msg/Thing)' in lines[0] and '/chatter' not in lines[0]

    lst = listener_factory(ros_domain)
    lst.subscribe('/chatter', String)
    rep = procs('replay', replay_argv(bag_dir, '--exclude', '/custom', '--topics', '/chatter', '/custom',
                                      '--qos-durability', 'volatile', '--qos-reliability', 'reliable',
                                      '--wait-for-subscribers', 1), ros_domain)
    lst.spin_until(lambda: lst.node.count_publishers('/chatter') >= 1, START_TIMEOUT, 'the publisher', rep)
    info = lst.node.get_publishers_info_by_topic('/chatter')[0].qos_profile
    assert lst.spin_until_exit(rep) == 0, rep.output
    assert info.durability == DurabilityPolicy.VOLATILE and info.reliability == ReliabilityPolicy.RELIABLE
    assert len(texts(lst, '/chatter')) == 30


# --------------------------------------------------------------------------- options -------

def test_topics_exclude_and_remap(tmp_path, procs, listener_factory, ros_domain):
    from std_msgs.msg import String

    bag_dir = string_bag(tmp_path / 'abc', topics=('/a', '/b', '/c', '/d'), n=10, period_ns=10_000_000)
    lst = listener_factory(ros_domain)
    for topic in ('/a', '/b', '/c', '/d', '/renamed'):
        lst.subscribe(topic, String)
    # --topics picks a, b, c; the regex drops b and c... except that the exact name /c is remapped? No:
    # excluded topics are not replayed under any name. /a goes out as /renamed.
    rep = procs('replay', replay_argv(bag_dir, '--topics', 'a', '/b', '/c', '--exclude', '/[bc]',
                                      '--remap', 'a:=renamed', '--wait-for-subscribers', 1), ros_domain)
    assert lst.spin_until_exit(rep) == 0, rep.output
    assert texts(lst, '/renamed') == [f'/a {i}' for i in range(10)]
    assert texts(lst, '/a') == texts(lst, '/b') == texts(lst, '/c') == texts(lst, '/d') == []

    # --exclude by exact name (no regex meaning needed), all others replayed.
    rep = procs('replay', replay_argv(bag_dir, '--exclude', 'd', '--wait-for-subscribers', 1), ros_domain)
    assert lst.spin_until_exit(rep) == 0, rep.output
    for topic in ('/a', '/b', '/c'):
        assert texts(lst, topic) == [f'{topic} {i}' for i in range(10)]
    assert texts(lst, '/d') == []


def test_clock_drives_a_sim_time_node(tmp_path, procs, listener_factory, ros_domain):
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    bag_dir = string_bag(tmp_path / 'timed', topics=('/a',), n=15, period_ns=100_000_000)
    lst = listener_factory(ros_domain, use_sim_time=True)
    lst.subscribe('/a', String)
    lst.subscribe('/clock', Clock)
    assert lst.node.get_clock().now().nanoseconds == 0   # sim time, no /clock yet
    rep = procs('replay', replay_argv(bag_dir, '--clock', 100, '--wait-for-subscribers', 1), ros_domain)
    assert lst.spin_until_exit(rep) == 0, rep.output
    assert texts(lst, '/a') == [f'/a {i}' for i in range(15)]
    now = lst.now_at['/a']
    end = T0_NS + 14 * 100_000_000
    # now() follows the bag's time (not wall time, not 0): inside the bag's range, non-decreasing,
    # and at the end it stands at the last message's time (a final /clock).
    assert now == sorted(now)
    assert all(T0_NS <= t <= end for t in now), [t - T0_NS for t in now]
    assert now[-1] - now[0] > NS // 2
    assert lst.node.get_clock().now().nanoseconds == end
    clocks = lst.messages['/clock']
    stamps = [c.clock.sec * NS + c.clock.nanosec for c in clocks]
    assert stamps == sorted(stamps) and stamps[0] == T0_NS and stamps[-1] == end
    # --clock ticks between the messages too (not a count per second: that is the machine's speed).
    between = set(stamps) - {T0_NS + i * 100_000_000 for i in range(15)}
    assert between and all(T0_NS < t < end for t in between), stamps


def test_rate_scales_the_wall_time(tmp_path, procs, listener_factory, ros_domain):
    from std_msgs.msg import String

    bag_dir = string_bag(tmp_path / 'timed', topics=('/a',), n=21, period_ns=100_000_000)   # 2 s of bag
    lst = listener_factory(ros_domain)
    lst.subscribe('/a', String)
    spans, gaps = {}, {}
    for rate in (4.0, 1.0):
        lst.sent_at['/a'].clear()
        lst.messages['/a'].clear()
        rep = procs('replay', replay_argv(bag_dir, '--rate', rate, '--wait-for-subscribers', 1), ros_domain)
        assert lst.spin_until_exit(rep) == 0, rep.output
        assert len(lst.messages['/a']) == 21
        # Judged by the publisher's own clock (each message's source timestamp), not by arrival here: the
        # transport's delays and this process's scheduling are not part of sm_replay's schedule.
        sent = [t / NS for t in lst.sent_at['/a']]
        spans[rate] = sent[-1] - sent[0]
        gaps[rate] = sorted(b - a for a, b in zip(sent, sent[1:]))[len(sent) // 2]   # the median gap
    # Never early: the schedule is a lower bound on any machine (a slow one only publishes later).
    assert spans[4.0] >= 0.5 - 0.05 and spans[1.0] >= 2.0 - 0.05, spans
    # Faster by the rate: the median gap is the bag's 100 ms / rate. A late message stretches one gap and
    # shortens the next, so the median stays; no bound on how late a message may be (not a timing test).
    assert gaps[4.0] < 0.5 * gaps[1.0], gaps


def test_loop_repeats_until_sigint(tmp_path, procs, listener_factory, ros_domain):
    from std_msgs.msg import String

    bag_dir = string_bag(tmp_path / 'loop', topics=('/a',), n=5, period_ns=20_000_000)
    lst = listener_factory(ros_domain)
    lst.subscribe('/a', String)
    rep = procs('replay', replay_argv(bag_dir, '--loop', '--rate', 2, '--wait-for-subscribers', 1), ros_domain)
    lst.spin_until(lambda: len(lst.messages['/a']) >= 17, START_TIMEOUT, 'three passes of the bag', rep)
    assert rep.stop(signal.SIGINT) == 0, rep.output
    got = texts(lst, '/a')
    assert got[:15] == [f'/a {i}' for i in range(5)] * 3
    assert 'stopped' in rep.output and 'passes' in rep.output


def test_start_offset_skips_the_beginning(tmp_path, procs, listener_factory, ros_domain):
    from std_msgs.msg import String

    bag_dir = string_bag(tmp_path / 'offset', topics=('/a', '/b'), n=20, period_ns=100_000_000)
    lst = listener_factory(ros_domain)
    lst.subscribe('/a', String)
    lst.subscribe('/b', String)
    rep = procs('replay', replay_argv(bag_dir, '--start-offset', 1.5, '--rate', 5, '--wait-for-subscribers', 1,
                                      '--wait-acked'),
                ros_domain)
    assert lst.spin_until_exit(rep) == 0, rep.output
    assert texts(lst, '/a') == [f'/a {i}' for i in range(15, 20)]
    assert texts(lst, '/b') == [f'/b {i}' for i in range(15, 20)]


def test_start_paused_step_and_resume_from_a_pipe(tmp_path, procs, listener_factory, ros_domain):
    from std_msgs.msg import String

    bag_dir = string_bag(tmp_path / 'paused', topics=('/a',), n=8, period_ns=10_000_000)
    lst = listener_factory(ros_domain)
    lst.subscribe('/a', String)
    rep = procs('replay', replay_argv(bag_dir, '--start-paused', '--control', 'stdin', '--wait-for-subscribers', 1),
                ros_domain, stdin='pipe')
    lst.spin_until(lambda: lst.matched['/a'] >= 1, START_TIMEOUT, 'sm_replay\'s publisher', rep)
    lst.spin_for(1.0)                                     # (an absence: the longer, the stricter)
    assert texts(lst, '/a') == []                         # paused: nothing goes out
    rep.write(b's')
    lst.spin_until(lambda: len(lst.messages['/a']) >= 1, 20, 'one step', rep)
    rep.write(b'ss')
    lst.spin_until(lambda: len(lst.messages['/a']) >= 3, 20, 'two more steps', rep)
    lst.spin_for(0.5)
    assert texts(lst, '/a') == ['/a 0', '/a 1', '/a 2']  # exactly one message per step
    rep.write(b' ')                                        # resume: the rest
    assert lst.spin_until_exit(rep) == 0, rep.output
    assert texts(lst, '/a') == [f'/a {i}' for i in range(8)]


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_stops_cleanly(tmp_path, procs, listener_factory, sig, ros_domain):
    from std_msgs.msg import String

    bag_dir = string_bag(tmp_path / 'long', topics=('/a',), n=200, period_ns=50_000_000)   # 10 s
    lst = listener_factory(ros_domain)
    lst.subscribe('/a', String)
    rep = procs('replay', replay_argv(bag_dir, '--wait-for-subscribers', 1), ros_domain)
    lst.spin_until(lambda: len(lst.messages['/a']) >= 5, START_TIMEOUT, 'the first messages', rep)
    assert rep.stop(sig) == 0, rep.output
    lst.spin_until_quiet()
    got = texts(lst, '/a')
    assert 5 <= len(got) < 200   # stopped by the signal, not by the end of the 10 s bag (how soon: not a timing test)
    assert got == [f'/a {i}' for i in range(len(got))]   # whole messages, in order, no gap
    assert 'Traceback' not in rep.output
    assert f'stopped: published {len(got)} of 200 messages' in rep.output


@pytest.fixture
def one_line_error(ros_domain):
    """check(argv, code=2): sm_replay ARGV exits ``code`` with one ``error:`` line, which it returns."""
    return lambda argv, code=2: one_line_error_on(ros_domain, argv, code)


def one_line_error_on(domain, argv, code):
    proc = subprocess.run(replay_argv(*argv), env=child_env(domain), capture_output=True, text=True,
                          timeout=START_TIMEOUT, stdin=subprocess.DEVNULL)
    assert proc.returncode == code, proc.stderr
    assert 'Traceback' not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines and 'error:' in lines[-1], proc.stderr
    return lines[-1]


def test_bad_inputs_give_one_line_errors(tmp_path, one_line_error):
    bag_dir = string_bag(tmp_path / 'good', topics=('/a',), n=3)
    mcap_file = next(bag_dir.glob('*.mcap'))
    text_file = tmp_path / 'notes.mcap'
    text_file.write_text('not an mcap file\n')
    truncated = tmp_path / 'truncated.mcap'
    truncated.write_bytes(mcap_file.read_bytes()[:-40])
    assert 'does not exist' in one_line_error([tmp_path / 'missing'])
    assert 'not an MCAP file' in one_line_error([text_file])
    assert 'truncated' in one_line_error([truncated])
    assert 'not in the bag: /nope' in one_line_error([bag_dir, '--topics', '/nope'])
    assert '/a' in one_line_error([bag_dir, '--topics', '/nope'])   # lists what the bag has
    assert 'not in the bag' in one_line_error([bag_dir, '--remap', '/zzz:=/b'])
    assert 'every topic is excluded' in one_line_error([bag_dir, '--exclude', '.*'])
    assert 'past the end' in one_line_error([bag_dir, '--start-offset', 100])
    assert 'control input' in one_line_error([bag_dir, '--start-paused'])
    assert '--rate' in one_line_error([bag_dir, '--rate', 0])
    assert 'OLD:=NEW' in one_line_error([bag_dir, '--remap', 'nothing'])
    # A flow-control wait that cannot be satisfied: exit 1, one line.
    line = one_line_error([bag_dir, '--wait-for-subscribers', 1, '--timeout', 1, '--quiet'], code=1)
    assert 'subscriber' in line


def test_help_documents_every_option():
    from sm_bag_transport.options import build_parser
    proc = subprocess.run(replay_argv('--help'), capture_output=True, text=True, timeout=START_TIMEOUT)
    assert proc.returncode == 0
    for action in build_parser()._actions:
        for option in action.option_strings:
            assert option in proc.stdout
        assert action.help, action.dest
