"""sm_record and the bag helpers: real recorder processes, bags read back with mcap and rosbags.

Whole-graph tests start ``python -m sm_bag_transport.recorder`` and publish from an in-test node in
a private rclpy Context; every wait is a loop bounded by a deadline. The run has its own
a ROS_DOMAIN_ID of its own and localhost-only discovery.
"""

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

import sm_bag as bag
from sm_launch import domains

PACKAGE_DIR = Path(__file__).resolve().parents[1]
DOMAIN_ID = None   # the module's ROS domain: claimed by ros_domain when the first test that needs one runs
JOINTS = ['j1', 'j2', 'j3', 'j4', 'j5', 'j6']
SIM_T0_NS = 100 * 10**9
SIM_DT_NS = 10 * 10**6


# ------------------------------------------------------------------------------- helpers ------

@pytest.fixture(scope='module')
def ros_domain():
    """The module's ROS domain ID, held until the module ends. Claimed here, not by test/conftest.py: a
    package's tests run without the workspace's test/ (colcon test)."""
    global DOMAIN_ID
    DOMAIN_ID = domains.claim()
    yield DOMAIN_ID
    domains.release(DOMAIN_ID)
    DOMAIN_ID = None


def wait_until(predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f'timed out after {timeout} s waiting for {what}')
        time.sleep(0.01)


def spin_until(executor, predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f'timed out after {timeout} s waiting for {what}')
        executor.spin_once(timeout_sec=0.05)


def child_env():
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(DOMAIN_ID)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    env['PYTHONPATH'] = os.pathsep.join(
        [str(PACKAGE_DIR)] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
    env['PYTHONUNBUFFERED'] = '1'
    return env


class RecorderProcess:
    """One ``sm_record`` process; stderr goes to a file (no pipe to fill)."""

    def __init__(self, tmp_path, bag_dir, topics, *extra):
        cmd = [sys.executable, '-m', 'sm_bag_transport.record', '--output', str(bag_dir)]
        for topic in topics:
            cmd += ['--topic', topic]
        cmd += list(extra)
        self.stderr_path = tmp_path / f'{bag_dir.name}.stderr'
        self._stderr = open(self.stderr_path, 'w')
        self.proc = subprocess.Popen(cmd, env=child_env(), stdout=subprocess.DEVNULL,
                                     stderr=self._stderr)

    @property
    def stderr(self):
        return self.stderr_path.read_text()

    def alive(self):
        if self.proc.poll() is not None:
            pytest.fail(f'sm_record exited with {self.proc.returncode}:\n{self.stderr}')
        return True

    def stop(self, sig, timeout=15.0):
        self.proc.send_signal(sig)
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            pytest.fail(f'sm_record did not exit within {timeout} s of {sig!r}:\n{self.stderr}')
        self._stderr.close()
        return self.proc.returncode

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)
        self._stderr.close()


@pytest.fixture
def recorders(ros_domain):
    started = []
    yield started
    for rec in started:
        rec.kill()


@pytest.fixture
def ros_node(monkeypatch, ros_domain):
    """Factory for in-test nodes in a private Context on the run's domain."""
    import rclpy

    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setenv('ROS_DOMAIN_ID', str(DOMAIN_ID))
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    nodes = []

    def make(name, namespace):
        node = rclpy.create_node(name, namespace=namespace, context=context)
        nodes.append(node)
        return node

    yield make
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown(context=context)


def reliable(depth=1000):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def joint_state(i, stamp_ns):
    from sensor_msgs.msg import JointState
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10**9)
    msg.header.frame_id = 'base_link'
    msg.name = list(JOINTS)
    msg.position = [0.001 * i * (k + 1) for k in range(len(JOINTS))]
    msg.velocity = [math.sin(0.1 * i + k) for k in range(len(JOINTS))]
    msg.effort = []
    return msg


def clock_msg(t_ns):
    from rosgraph_msgs.msg import Clock
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 10**9)
    return msg


def wait_acked(*publishers):
    from rclpy.duration import Duration
    for pub in publishers:
        assert pub.wait_for_all_acked(Duration(seconds=10)), f'{pub.topic_name} not acked'


def js_tuple(m):
    """Comparable values of a JointState, whatever library decoded it."""
    return ((m.header.stamp.sec, m.header.stamp.nanosec), m.header.frame_id, list(m.name),
            [float(x) for x in m.position], [float(x) for x in m.velocity],
            [float(x) for x in m.effort])


def by_publish_time(entries):
    return [msg for _log, _pub, msg in sorted(entries, key=lambda e: e[1])]


def mcap_path(bag_dir):
    return bag_dir / f'{bag_dir.name}_0.mcap'


def check_mcap_layout(path, expected_types, expected_counts):
    """Profile, schemas, channels and the rosbag2 metadata record, with mcap's reader."""
    from mcap.reader import make_reader

    with open(path, 'rb') as f:
        reader = make_reader(f)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        schemas = summary.schemas
        channels = {c.topic: c for c in summary.channels.values()}
        assert set(channels) == set(expected_types)
        for topic, channel in channels.items():
            schema = schemas[channel.schema_id]
            assert schema.name == expected_types[topic]
            assert schema.encoding == 'ros2msg'
            assert schema.data.decode() == bag.message_definition(expected_types[topic])
            assert channel.message_encoding == 'cdr'
            assert set(channel.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
            assert channel.metadata['topic_type_hash'] == \
                bag.type_description_hash(expected_types[topic])
            assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
            assert summary.statistics.channel_message_counts.get(channel.id, 0) == \
                expected_counts[topic]
        records = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
        assert len(records) == 1
        serialized = yaml.safe_load(records[0].metadata['serialized_metadata'])
        assert serialized['version'] == 9
        assert serialized['message_count'] == sum(expected_counts.values())
    return channels


def check_metadata_yaml(bag_dir, expected_types, expected_counts):
    info = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    assert info['ros_distro'] == 'jazzy'
    assert info['compression_format'] == '' and info['compression_mode'] == ''
    assert info['relative_file_paths'] == [mcap_path(bag_dir).name]
    assert info['message_count'] == sum(expected_counts.values())
    assert info['files'][0]['path'] == mcap_path(bag_dir).name
    assert info['files'][0]['message_count'] == sum(expected_counts.values())
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert set(topics) == set(expected_types)
    for name, entry in topics.items():
        meta = entry['topic_metadata']
        assert entry['message_count'] == expected_counts[name]
        assert meta['type'] == expected_types[name]
        assert meta['serialization_format'] == 'cdr'
        assert meta['type_description_hash'] == bag.type_description_hash(meta['type'])
        assert isinstance(meta['offered_qos_profiles'], list) and meta['offered_qos_profiles']
        for qos in meta['offered_qos_profiles']:
            assert set(qos) == {
                'history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
                'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions'}
            assert set(qos['deadline']) == {'sec', 'nsec'}
    return info, topics


# ------------------------------------------------------------------ whole-graph tests ---------

def test_sigint_records_every_message_in_sim_time(tmp_path, ros_node, recorders):
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    ns = '/sm_rec_int'
    bag_dir = tmp_path / 'sim_bag'
    rec = RecorderProcess(tmp_path, bag_dir, ['joint_states:sensor_msgs/msg/JointState',
                                       'speed_scale:std_msgs/msg/Float64',
                                       '/clock:rosgraph_msgs/msg/Clock'],
                   '--use-sim-time', '--ros-args', '-r', f'__ns:={ns}')
    recorders.append(rec)
    node = ros_node('sm_rec_test_pub', ns)
    pub_js = node.create_publisher(JointState, 'joint_states', reliable())
    pub_speed = node.create_publisher(Float64, 'speed_scale', reliable())
    pub_clock = node.create_publisher(Clock, '/clock', reliable())
    # What the wire delivers, to compare the bag's bytes with (serialize_message() is no
    # reference: its alignment padding is uninitialized and its length can differ).
    wire = {f'{ns}/joint_states': [], f'{ns}/speed_scale': [], '/clock': []}
    for msg_type, topic in ((JointState, f'{ns}/joint_states'), (Float64, f'{ns}/speed_scale'),
                            (Clock, '/clock')):
        node.create_subscription(msg_type, topic, lambda data, t=topic: wire[t].append(data),
                                 reliable(), raw=True)
    # 1 + the recorder's; /clock also the recorder's TimeSource.
    wait_until(lambda: rec.alive() and pub_js.get_subscription_count() >= 2
               and pub_speed.get_subscription_count() >= 2
               and pub_clock.get_subscription_count() >= 3, 20, 'the recorder to match')

    wall_start = time.time_ns()
    sent = {f'{ns}/joint_states': [], f'{ns}/speed_scale': [], '/clock': []}
    first_clock = clock_msg(SIM_T0_NS)
    pub_clock.publish(first_clock)
    sent['/clock'].append(first_clock)
    wait_acked(pub_clock)
    n = 150
    for i in range(n):
        t_ns = SIM_T0_NS + (i + 1) * SIM_DT_NS
        msgs = [(pub_clock, '/clock', clock_msg(t_ns)),
                (pub_js, f'{ns}/joint_states', joint_state(i, t_ns)),
                (pub_speed, f'{ns}/speed_scale', Float64(data=i / n))]
        for pub, topic, msg in msgs:
            pub.publish(msg)
            sent[topic].append(msg)
    wait_acked(pub_clock, pub_js, pub_speed)
    wall_end = time.time_ns()

    assert rec.stop(signal.SIGINT) == 0, rec.stderr
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    spin_until(executor, lambda: all(len(wire[t]) == len(sent[t]) for t in sent), 10,
               "the test's own copies")
    err = rec.stderr
    assert f'sm_record: recording 3 topics to {bag_dir}' in err
    assert f'{ns}/joint_states: {n}' in err and f'/clock: {n + 1}' in err

    types = {f'{ns}/joint_states': 'sensor_msgs/msg/JointState',
             f'{ns}/speed_scale': 'std_msgs/msg/Float64', '/clock': 'rosgraph_msgs/msg/Clock'}
    counts = {topic: len(msgs) for topic, msgs in sent.items()}

    # Exact counts and values through read_bag (mcap + mcap_ros2 decoder).
    got = bag.read_bag(bag_dir)
    assert {t: len(v) for t, v in got.items()} == counts
    assert [js_tuple(m) for m in by_publish_time(got[f'{ns}/joint_states'])] == \
        [js_tuple(m) for m in sent[f'{ns}/joint_states']]
    assert [m.data for m in by_publish_time(got[f'{ns}/speed_scale'])] == \
        [m.data for m in sent[f'{ns}/speed_scale']]
    assert [(m.clock.sec, m.clock.nanosec) for m in by_publish_time(got['/clock'])] == \
        [(m.clock.sec, m.clock.nanosec) for m in sent['/clock']]

    # log_time is sim time (the first /clock came before any joint state); publish_time is the
    # publisher's source timestamp (wall clock).
    for log_ns, pub_ns, _ in got[f'{ns}/joint_states']:
        assert SIM_T0_NS <= log_ns <= SIM_T0_NS + (n + 1) * SIM_DT_NS
        assert wall_start <= pub_ns <= wall_end

    # Bytes exactly as published.
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    raw = {topic: [] for topic in counts}
    with open(mcap_path(bag_dir), 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        decoded = 0
        for _schema, channel, message, msg in reader.iter_decoded_messages():
            raw[channel.topic].append((message.publish_time, message.data))
            decoded += 1
        assert decoded == sum(counts.values())
    for topic in sent:
        assert [data for _, data in sorted(raw[topic], key=lambda e: e[0])] == wire[topic]

    channels = check_mcap_layout(mcap_path(bag_dir), types, counts)
    # Offered QoS from the discovered publisher: history unknown / depth 0 as rmw reports it.
    offered = bag.parse_qos_profiles(
        channels[f'{ns}/joint_states'].metadata['offered_qos_profiles'])
    assert len(offered) == 1
    assert offered[0]['reliability'] == 'reliable' and offered[0]['durability'] == 'volatile'
    assert offered[0]['history'] == 'unknown' and offered[0]['depth'] == 0
    assert offered[0]['deadline'] == {'sec': 9223372036, 'nsec': 854775807}

    info, _ = check_metadata_yaml(bag_dir, types, counts)
    starts = [e[0] for entries in got.values() for e in entries]
    assert info['starting_time']['nanoseconds_since_epoch'] == min(starts)
    assert info['duration']['nanoseconds'] == max(starts) - min(starts)

    # rosbags, from the bag directory, decoding with the embedded schemas only.
    from rosbags.highlevel import AnyReader
    with AnyReader([bag_dir]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == types
        assert {c.topic: c.msgcount for c in reader.connections} == counts
        seen = {topic: [] for topic in counts}
        for connection, timestamp, data in reader.messages():
            msg = reader.deserialize(data, connection.msgtype)
            seen[connection.topic].append((timestamp, msg))
    assert sorted(js_tuple(m) for _, m in seen[f'{ns}/joint_states']) == \
        sorted(js_tuple(m) for m in sent[f'{ns}/joint_states'])
    assert sorted(m.data for _, m in seen[f'{ns}/speed_scale']) == \
        sorted(m.data for m in sent[f'{ns}/speed_scale'])
    assert sorted((m.clock.sec, m.clock.nanosec) for _, m in seen['/clock']) == \
        sorted((m.clock.sec, m.clock.nanosec) for m in sent['/clock'])


@pytest.mark.parametrize('publish_time', ['source', 'receive'])
def test_sigterm_finishes_the_bag(tmp_path, ros_node, recorders, publish_time):
    """publish_time 'receive' (the EventsExecutor path) is set as a parameter, as a launch file does."""
    from sensor_msgs.msg import JointState

    ns = f'/sm_rec_term_{publish_time}'
    bag_dir = tmp_path / 'term_bag'
    rec = RecorderProcess(tmp_path, bag_dir, ['joint_states:sensor_msgs/msg/JointState',
                                       'unheard:std_msgs/msg/String'],
                   '--depth', '500', '--ros-args', '-r', f'__ns:={ns}', '-p', f'publish_time:={publish_time}')
    recorders.append(rec)
    node = ros_node('sm_rec_term_pub', ns)
    pub = node.create_publisher(JointState, 'joint_states', reliable())
    wait_until(lambda: rec.alive() and pub.get_subscription_count() >= 1, 20,
               'the recorder to match')
    wall_start = time.time_ns()
    sent = []
    for i in range(60):
        msg = joint_state(i, time.time_ns())
        pub.publish(msg)
        sent.append(msg)
    wait_acked(pub)
    wall_end = time.time_ns()

    assert rec.stop(signal.SIGTERM) == 0, rec.stderr
    assert f'{ns}/joint_states: 60' in rec.stderr and f'{ns}/unheard: 0' in rec.stderr

    types = {f'{ns}/joint_states': 'sensor_msgs/msg/JointState',
             f'{ns}/unheard': 'std_msgs/msg/String'}
    counts = {f'{ns}/joint_states': 60, f'{ns}/unheard': 0}
    got = bag.read_bag(bag_dir)
    assert {t: len(v) for t, v in got.items()} == counts
    assert [js_tuple(m) for m in by_publish_time(got[f'{ns}/joint_states'])] == \
        [js_tuple(m) for m in sent]
    for log_ns, pub_ns, _ in got[f'{ns}/joint_states']:   # wall time without sim time
        if publish_time == 'source':
            assert wall_start <= pub_ns <= log_ns <= wall_end + 10**9
        else:  # taken right after log_time, in the recorder
            assert wall_start <= log_ns <= pub_ns <= log_ns + 10**8 and pub_ns <= wall_end + 10**9

    channels = check_mcap_layout(mcap_path(bag_dir), types, counts)
    # No publisher: the subscription's own QoS.
    fallback = bag.parse_qos_profiles(channels[f'{ns}/unheard'].metadata['offered_qos_profiles'])
    assert fallback == [{
        'history': 'keep_last', 'depth': 500, 'reliability': 'reliable',
        'durability': 'volatile', 'deadline': {'sec': 0, 'nsec': 0},
        'lifespan': {'sec': 0, 'nsec': 0}, 'liveliness': 'system_default',
        'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
        'avoid_ros_namespace_conventions': False}]
    check_metadata_yaml(bag_dir, types, counts)

    from rosbags.highlevel import AnyReader
    with AnyReader([bag_dir]) as reader:
        decoded = [reader.deserialize(d, c.msgtype) for c, _, d in reader.messages()]
    assert sorted(js_tuple(m) for m in decoded) == sorted(js_tuple(m) for m in sent)


def test_bad_publish_time_parameter_is_one_line_and_exit_2(tmp_path, ros_domain):
    bag_dir = tmp_path / 'never'
    done = subprocess.run([sys.executable, '-m', 'sm_bag_transport.record', '--output', str(bag_dir),
                           '--topic', 'x:std_msgs/msg/String', '--ros-args', '-p', 'publish_time:=bogus'],
                          env=child_env(), capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "sm_record: error: parameter publish_time must be one of source, receive, got 'bogus'"]
    assert not bag_dir.exists()


# ---------------------------------------------------------------------- in-process tests ------

def test_recorder_command_line():
    from sm_bag_transport import record as recorder

    with pytest.raises(SystemExit) as exc:
        recorder.main(['--help'])
    assert exc.value.code == 0
    with pytest.raises(SystemExit) as exc:
        recorder.main(['--output', '/tmp/x', '--topic', 'bad_type:no/such/Type/here'])
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        recorder.main(['--output', '/tmp/x'])     # nothing to record
    assert exc.value.code == 2
    assert recorder.parse_topic('no_type_here') == ('no_type_here', None)   # type from the graph
    assert recorder.parse_topic('js:sensor_msgs/JointState') == \
        ('js', 'sensor_msgs/msg/JointState')
    assert recorder.parse_topic('/a/b:std_msgs/msg/Float64') == ('/a/b', 'std_msgs/msg/Float64')


def test_message_definition_as_rosbag2_builds_it():
    text = bag.message_definition('geometry_msgs/msg/PoseWithCovarianceStamped')
    delimiter = '\n' + '=' * 80 + '\nMSG: '
    parts = text.split(delimiter)
    root = (Path(os.environ.get('AMENT_PREFIX_PATH', sys.prefix).split(os.pathsep)[0])
            / 'share/geometry_msgs/msg/PoseWithCovarianceStamped.msg')
    assert parts[0] == root.read_text()
    # Sorted at each level, depth-first, each dependency once.
    assert [p.split('\n', 1)[0] for p in parts[1:]] == [
        'geometry_msgs/PoseWithCovariance', 'geometry_msgs/Pose', 'geometry_msgs/Point',
        'geometry_msgs/Quaternion', 'std_msgs/Header', 'builtin_interfaces/Time']
    assert bag.message_definition('std_msgs/msg/Float64').strip().endswith('float64 data')
    with pytest.raises(bag.BagError):
        bag.message_definition('no_such_pkg/msg/Nothing')


def _write_float_bag(bag_dir, n=200):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    with bag.BagWriter(bag_dir, chunk_size=1024) as writer:
        writer.add_topic('/x', 'std_msgs/msg/Float64', bag.qos_profiles_yaml([]), None)
        for i in range(n):
            writer.write('/x', serialize_message(Float64(data=float(i))), 1000 + i, 500 + i)
    return mcap_path(bag_dir)


def test_bag_writer_round_trip_and_truncation(tmp_path):
    path = _write_float_bag(tmp_path / 'floats')
    got = bag.read_bag(tmp_path / 'floats')
    assert [(log, pub, m.data) for log, pub, m in got['/x']] == \
        [(1000 + i, 500 + i, float(i)) for i in range(200)]
    assert bag.read_bag(path, topics=['/y']) == {'/y': []}

    # A file cut short (a crash): a clear error, or the messages before the break on request.
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(path.read_bytes()[:path.stat().st_size // 2])
    with pytest.raises(bag.BagError, match='truncated'):
        bag.read_bag(cut)
    partial = bag.read_bag(cut, allow_truncated=True)['/x']
    assert 0 < len(partial) < 200
    assert [m.data for _, _, m in partial] == [float(i) for i in range(len(partial))]

    with pytest.raises(bag.BagError, match='not an empty directory'):
        bag.BagWriter(tmp_path / 'floats')


def test_flushed_bag_survives_a_crash(tmp_path):
    """What a killed recorder leaves after its last flush() reads back completely."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    writer = bag.BagWriter(tmp_path / 'crash')
    writer.add_topic('/x', 'std_msgs/msg/Float64', bag.qos_profiles_yaml([]), None)
    for i in range(30):
        writer.write('/x', serialize_message(Float64(data=float(i))), i, i)
    writer.flush()
    left = tmp_path / 'left.mcap'
    left.write_bytes(writer.path.read_bytes())     # the file as the crash leaves it
    writer.close()
    assert [m.data for _, _, m in bag.read_bag(left, allow_truncated=True)['/x']] == \
        [float(i) for i in range(30)]


def test_read_bag_errors(tmp_path):
    with pytest.raises(bag.BagError, match='does not exist'):
        bag.read_bag(tmp_path / 'missing')
    empty = tmp_path / 'empty.mcap'
    empty.write_bytes(b'')
    with pytest.raises(bag.BagError, match='empty'):
        bag.read_bag(empty)
    text = tmp_path / 'notes.mcap'
    text.write_text('not a bag at all\n' * 10)
    with pytest.raises(bag.BagError, match='not an MCAP'):
        bag.read_bag(text)
    (tmp_path / 'nothing').mkdir()
    with pytest.raises(bag.BagError, match='no .mcap'):
        bag.read_bag(tmp_path / 'nothing')
    assert issubclass(bag.BagError, ValueError)


def test_incompatible_publisher_is_reported_once(tmp_path, ros_node):
    """A best-effort publisher cannot reach the recorder's reliable subscription: one warning per publisher."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from sm_bag_transport.recorder import Recorder
    writer = bag.BagWriter(str(tmp_path / 'bag'))
    source = ros_node('incompatible_source', '/qos_check')
    best_effort = source.create_publisher(JointState, 'best_effort', QoSProfile(
        depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    source.create_publisher(JointState, 'fine', reliable())
    recorder = Recorder(writer, [('/qos_check/best_effort', 'sensor_msgs/msg/JointState'),
                                 ('/qos_check/fine', 'sensor_msgs/msg/JointState')], context=source.context)
    try:
        deadline = time.monotonic() + 10.0
        while not all(recorder.count_publishers(f'/qos_check/{t}') for t in ('best_effort', 'fine')):
            assert time.monotonic() < deadline, 'the publishers were not discovered'
            time.sleep(0.05)
        assert best_effort.get_subscription_count() == 0
        assert recorder.check_offered_qos() == ['/qos_check/best_effort']
        assert recorder.check_offered_qos() == []
    finally:
        recorder.destroy_node()
        writer.close()
