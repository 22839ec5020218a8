"""Bags from the wider ROS world, made by ``rosbags.rosbag2.Writer`` (not our writer), replayed by a
real ``sm_replay`` process into a real subscriber over DDS, or refused with a one-line cause.

The suite: sqlite3; MCAP plain, chunk-compressed, message- and file-compressed; sqlite3
file-compressed; a ros2idl schema; rosbag2's ``unknown`` schema encoding (written with mcap,
rosbags cannot); topic names without the leading '/'; a ``ros2 bag record -a``-like bag with
empty topics of an uninstalled type; metadata versions 5 and 8; a bag split over two files; a
version-4 sqlite3 bag as rosbag2 Foxy wrote it (``foxy_talker_bag``), whose metadata.yaml QoS differ
from its topics table's. Also: ``sm_bag_recover`` of a version 8 bag converts the QoS to the version 9
form it writes; bags that hold fewer messages than they say, split bags whose metadata.yaml lost a
file or lists a missing one, and counts that are wrong, each give one clear line.

ROS_DOMAIN_IDs of this file's own, localhost-only discovery. Every wait is bounded.
"""

import shutil
import sqlite3
import subprocess
import sys

import pytest
import yaml

import sm_bag as bag

from support.listener import Listener
from support.processes import START_TIMEOUT, Proc, child_env, replay_argv

NS = 1_000_000_000
T0_NS = 1000 * NS
N = 10
FLOAT64 = 'std_msgs/msg/Float64'
IDL = ('=' * 80 + '\nIDL: std_msgs/msg/Float64\n'
       'module std_msgs {\n  module msg {\n    struct Float64 {\n      double data;\n    };\n  };\n};\n')


def _store():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def _qos_v8():
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)
    infinite = QosTime(sec=9223372036, nsec=854775807)
    return [Qos(history=QosHistory.KEEP_LAST, depth=5, reliability=QosReliability.RELIABLE,
                durability=QosDurability.TRANSIENT_LOCAL, deadline=infinite, lifespan=infinite,
                liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=infinite,
                avoid_ros_namespace_conventions=False)]


def rosbags_float_bag(path, storage='mcap', compression=None, version=9, topic='/qd', idl=False,
                      empty_topics=False, qos=()):
    """N std_msgs/Float64 0.0 .. N-1 on ``topic`` at T0 + i * 10 ms, written by rosbags."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
    store = _store()
    writer = Writer(path, version=version, storage_plugin=getattr(StoragePlugin, storage.upper()))
    if compression:
        writer.set_compression(getattr(CompressionMode, compression.upper()), CompressionFormat.ZSTD)
    float64 = store.types[FLOAT64]
    with writer:
        if idl:
            conn = writer.add_connection(topic, FLOAT64, msgdef=IDL, rihs01=store.hash_rihs01(FLOAT64))
        else:
            conn = writer.add_connection(topic, FLOAT64, typestore=store, offered_qos_profiles=list(qos))
        if empty_topics:    # what `ros2 bag record -a` leaves: rosbag2's own events, rcl's parameter events
            writer.add_connection('/events/write_split', 'rosbag2_interfaces/msg/WriteSplitEvent',
                                  msgdef='string closed_file\nstring opened_file\nstring node_name\n',
                                  rihs01='RIHS01_' + '1' * 64)
            writer.add_connection('/parameter_events', 'rcl_interfaces/msg/ParameterEvent', typestore=store)
        for i in range(N):
            writer.write(conn, T0_NS + i * 10_000_000, store.serialize_cdr(float64(data=float(i)), FLOAT64))
    return path


def unknown_encoding_bag(path):
    """A bare .mcap as rosbag2 writes a topic whose definition it did not find: schema encoding
    'unknown', empty schema data (rosbags cannot write this, mcap can)."""
    from mcap.writer import Writer
    store = _store()
    with open(path, 'wb') as f:
        writer = Writer(f)
        writer.start(profile='ros2', library='test')
        schema = writer.register_schema(name=FLOAT64, encoding='unknown', data=b'')
        channel = writer.register_channel(topic='/qd', message_encoding='cdr', schema_id=schema,
                                          metadata={'offered_qos_profiles': '', 'topic_type_hash': ''})
        for i in range(N):
            t = T0_NS + i * 10_000_000
            writer.add_message(channel, log_time=t, publish_time=t,
                               data=store.serialize_cdr(store.types[FLOAT64](data=float(i)), FLOAT64))
        writer.finish()
    return path


def old_version(path, version):
    """Rewrite a rosbags v8 MCAP bag's metadata.yaml as metadata version ``version`` (4-7): no
    type hashes, no files list, no ros_distro (rosbag2's older layouts)."""
    rosbags_float_bag(path, version=8, qos=_qos_v8())
    meta_path = path / 'metadata.yaml'
    meta = yaml.safe_load(meta_path.read_text())
    info = meta['rosbag2_bagfile_information']
    info['version'] = version
    for key in ('files', 'ros_distro', 'custom_data'):
        info.pop(key, None)
    for t in info['topics_with_message_count']:
        t['topic_metadata'].pop('type_description_hash', None)
    meta_path.write_text(yaml.safe_dump(meta))
    return path


def split_bag(path):
    """One bag over N .mcap files (our writer splitting after every message; rosbags cannot
    split), metadata.yaml listing them all."""
    source = rosbags_float_bag(path.parent / (path.name + '_source'))
    with bag.BagWriter(path, max_bag_size=1, fsync=False) as writer:
        writer.add_topic('/qd', FLOAT64, '')
        for m in bag.read(source, decode=False):
            writer.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
    assert len(list(path.glob('*.mcap'))) == N + 1      # the last one empty, as rosbag2 leaves it
    return path


#: rosbag2 Foxy's sqlite3 schema (rosbag2_storage_default_plugins sqlite_storage.cpp, initialize()):
#: no schema, metadata or message_definitions table; topics get ids in the order they are created.
FOXY_SQLITE_SCHEMA = '''
CREATE TABLE topics(id INTEGER PRIMARY KEY,name TEXT NOT NULL,type TEXT NOT NULL,serialization_format TEXT NOT NULL,offered_qos_profiles TEXT NOT NULL);
CREATE TABLE messages(id INTEGER PRIMARY KEY,topic_id INTEGER NOT NULL,timestamp INTEGER NOT NULL, data BLOB NOT NULL);
CREATE INDEX timestamp_idx ON messages (timestamp ASC);
'''
#: Foxy's Fast DDS reported an infinite duration as {0x7FFFFFFF, 0xFFFFFFFF} (rosbag2 foxy qos.cpp,
#: RMW_FASTRTPS_FOXY_INFINITE); the topics table keeps that, metadata.yaml may hold 0 (unspecified).
FOXY_INFINITE = (2147483647, 4294967295)
TALKER_T0_NS = 1585866235112411371
TALKER_N = 10


def _foxy_qos(durability, lifespan_s=None, infinite=True):
    """offered_qos_profiles text as rosbag2 Foxy wrote it (integers, sec/nsec durations)."""
    never = FOXY_INFINITE if infinite else (0, 0)
    life = (lifespan_s, 0) if lifespan_s is not None else never
    return ('- history: 3\n  depth: 0\n  reliability: 1\n  durability: %d\n'
            '  deadline:\n    sec: %d\n    nsec: %d\n  lifespan:\n    sec: %d\n    nsec: %d\n'
            '  liveliness: 1\n  liveliness_lease_duration:\n    sec: %d\n    nsec: %d\n'
            '  avoid_ros_namespace_conventions: false') % (durability, *never, *life, *never)


def talker_messages():
    """(topic, log time ns, CDR bytes) of the talker demo: 10 /topic String, 10 /rosout Log, alternating."""
    store = _store()
    out = []
    for i in range(TALKER_N):
        t = TALKER_T0_NS + i * 500_000_000
        log = store.types['rcl_interfaces/msg/Log'](
            stamp=store.types['builtin_interfaces/msg/Time'](sec=t // NS, nanosec=t % NS), level=20,
            name='talker', msg=f'Publishing: "Hello, world! {i}"', file='talker.cpp', function='operator()',
            line=42)
        out.append(('/rosout', t, store.serialize_cdr(log, 'rcl_interfaces/msg/Log')))
        text = store.types['std_msgs/msg/String'](data=f'Hello, world! {i}')
        out.append(('/topic', t + 200_000, store.serialize_cdr(text, 'std_msgs/msg/String')))
    return out


def foxy_talker_bag(path, topic_count=TALKER_N):
    """The layout of rosbag2's test bag rosbag2_py/test/resources/sqlite3/talker, as rosbag2 Foxy wrote
    it: metadata.yaml version 4 (Foxy's BagMetadata and yaml-cpp layout), ``talker.db3`` with Foxy's
    sqlite3 schema, topics in creation order (/rosout, /parameter_events, /topic; metadata.yaml lists
    them in another), the topics table's QoS with Foxy's infinite durations and metadata.yaml's with 0.
    ``topic_count``: the count metadata.yaml states for /topic."""
    path.mkdir(parents=True)
    db = sqlite3.connect(path / 'talker.db3')
    db.executescript(FOXY_SQLITE_SCHEMA)
    topics = [('/rosout', 'rcl_interfaces/msg/Log', _foxy_qos(1, lifespan_s=10)),
              ('/parameter_events', 'rcl_interfaces/msg/ParameterEvent', _foxy_qos(2)),
              ('/topic', 'std_msgs/msg/String', _foxy_qos(2))]
    ids = {}
    for name, type_name, qos in topics:
        cur = db.execute('INSERT INTO topics (name, type, serialization_format, offered_qos_profiles) '
                         'VALUES (?, ?, ?, ?)', (name, type_name, 'cdr', qos))
        ids[name] = cur.lastrowid
    messages = talker_messages()
    for topic, t, data in messages:
        db.execute('INSERT INTO messages (timestamp, topic_id, data) VALUES (?, ?, ?)', (t, ids[topic], data))
    db.commit()
    db.close()
    first, last = messages[0][1], messages[-1][1]

    def entry(name, type_name, durability, count, lifespan_s=None):
        qos = _foxy_qos(durability, lifespan_s, infinite=False).replace('\n', '\\n')
        return (f'    - topic_metadata:\n        name: {name}\n        type: {type_name}\n'
                f'        serialization_format: cdr\n        offered_qos_profiles: "{qos}"\n'
                f'      message_count: {count}\n')
    (path / 'metadata.yaml').write_text(
        'rosbag2_bagfile_information:\n  version: 4\n  storage_identifier: sqlite3\n'
        '  relative_file_paths:\n    - talker.db3\n'
        f'  duration:\n    nanoseconds: {last - first}\n'
        f'  starting_time:\n    nanoseconds_since_epoch: {first}\n'
        f'  message_count: {topic_count + TALKER_N}\n  topics_with_message_count:\n'
        + entry('/topic', 'std_msgs/msg/String', 2, topic_count)
        + entry('/rosout', 'rcl_interfaces/msg/Log', 1, TALKER_N, lifespan_s=10)
        + entry('/parameter_events', 'rcl_interfaces/msg/ParameterEvent', 2, 0)
        + '  compression_format: ""\n  compression_mode: ""\n')
    return path


MAKERS = {
    'sqlite3': lambda p: rosbags_float_bag(p, storage='sqlite3'),
    'sqlite3-db3-file': lambda p: next(rosbags_float_bag(p, storage='sqlite3').glob('*.db3')),
    'sqlite3-file-compressed': lambda p: rosbags_float_bag(p, storage='sqlite3', compression='file'),
    'sqlite3-v8': lambda p: rosbags_float_bag(p, storage='sqlite3', version=8, qos=_qos_v8()),
    'mcap': lambda p: rosbags_float_bag(p),
    'mcap-chunk-compressed': lambda p: rosbags_float_bag(p, compression='storage'),
    'mcap-message-compressed': lambda p: rosbags_float_bag(p, compression='message'),
    'mcap-file-compressed': lambda p: rosbags_float_bag(p, compression='file'),
    'mcap-v8': lambda p: rosbags_float_bag(p, version=8, qos=_qos_v8()),
    'mcap-v5': lambda p: old_version(p, 5),
    'ros2idl': lambda p: rosbags_float_bag(p, idl=True),
    'unknown-encoding': lambda p: unknown_encoding_bag(p.with_suffix('.mcap')),
    'no-leading-slash': lambda p: rosbags_float_bag(p, topic='qd'),
    'record-all-empty-topics': lambda p: rosbags_float_bag(p, empty_topics=True),
    'split': split_bag,
}


@pytest.fixture(scope='module')
def listener(module_ros_domain):
    lst = Listener(module_ros_domain)
    from std_msgs.msg import Float64
    lst.subscribe('/qd', Float64)
    lst.subscribe('/renamed', Float64)
    from rcl_interfaces.msg import Log
    from std_msgs.msg import String
    lst.subscribe('/topic', String)
    lst.subscribe('/rosout', Log)     # also what the processes log: the talker's are told by their name
    yield lst
    lst.close()


@pytest.mark.parametrize('kind', list(MAKERS))
def test_bag_reads_back_whole(tmp_path, kind):
    path = MAKERS[kind](tmp_path / kind)
    messages = list(bag.read(path, ['/qd']))
    assert [m.msg.data for m in messages] == [float(i) for i in range(N)]
    assert [m.log_time_ns for m in messages] == [T0_NS + i * 10_000_000 for i in range(N)]
    info = bag.bag_info(path)
    name = info.resolve('/qd')
    assert info.topics[name].message_count == N and info.topics[name].type_name == FLOAT64
    assert (info.start_ns, info.end_ns) == (T0_NS, T0_NS + (N - 1) * 10_000_000)


@pytest.mark.parametrize('kind', list(MAKERS))
def test_bag_replays_into_a_listener(tmp_path, kind, listener, module_ros_domain):
    path = MAKERS[kind](tmp_path / kind)
    listener.messages['/qd'].clear()
    extra = ['--topics', '/qd'] if kind == 'no-leading-slash' else []
    proc = Proc(tmp_path, 'replay', replay_argv(path, '--wait-for-subscribers', 1, '--timeout', 60, *extra),
                module_ros_domain)
    try:
        code = listener.spin_until_exit(proc)
        assert code == 0, proc.output
        assert [m.data for m in listener.messages['/qd']] == [float(i) for i in range(N)], proc.output
        if kind == 'record-all-empty-topics':
            assert 'skipped' in proc.output and '/events/write_split' in proc.output
            assert proc.output.count('note:') == 1, proc.output
    finally:
        proc.kill()


def test_slashless_names_in_remap_and_wait_reply(tmp_path, listener, module_ros_domain):
    path = rosbags_float_bag(tmp_path / 'noslash', topic='qd')
    listener.messages['/renamed'].clear()
    proc = Proc(tmp_path, 'replay', replay_argv(path, '--remap', '/qd:=/renamed', '--wait-for-subscribers', 1,
                                                '--timeout', 60), module_ros_domain)
    try:
        assert listener.spin_until_exit(proc) == 0, proc.output
        assert len(listener.messages['/renamed']) == N
    finally:
        proc.kill()
    # --wait-reply accepts the other spelling too (it times out here: nobody replies).
    out = subprocess.run(replay_argv(path, '--wait-reply', '/qd:/nobody_replies', '--timeout', 1, '--quiet'),
                         env=child_env(module_ros_domain), capture_output=True, text=True, timeout=START_TIMEOUT)
    assert 'is not a replayed topic' not in out.stderr, out.stderr
    assert out.returncode == 1, out.stderr


@pytest.fixture
def one_line(module_ros_domain):
    """check(argv, code): sm_replay ARGV exits ``code`` with one ``sm_replay: error:`` line, which it returns."""
    return lambda argv, code: one_line_on(module_ros_domain, argv, code)


def one_line_on(domain, argv, code):
    out = subprocess.run(replay_argv(*argv), env=child_env(domain), capture_output=True, text=True,
                         timeout=START_TIMEOUT, stdin=subprocess.DEVNULL)
    assert out.returncode == code, out.stderr
    assert 'Traceback' not in out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('sm_replay: error:'), out.stderr
    return lines[0]


def test_unreadable_bags_are_refused_with_their_cause(tmp_path, one_line):
    lz4 = rosbags_float_bag(tmp_path / 'lz4', compression='file')
    meta = lz4 / 'metadata.yaml'
    meta.write_text(meta.read_text().replace('compression_format: zstd', 'compression_format: lz4'))
    assert "compression format 'lz4'" in one_line([lz4], 2)
    other = rosbags_float_bag(tmp_path / 'other')
    meta = other / 'metadata.yaml'
    meta.write_text(meta.read_text().replace('storage_identifier: mcap', 'storage_identifier: hdf5'))
    assert "storage 'hdf5'" in one_line([other], 2)
    compressed = next(rosbags_float_bag(tmp_path / 'zst', compression='file').glob('*.zstd'))
    assert 'zstd-compressed' in one_line([compressed], 2)
    json_bag = tmp_path / 'json.mcap'
    from mcap.writer import Writer
    with open(json_bag, 'wb') as f:
        writer = Writer(f)
        writer.start(profile='ros2', library='test')
        schema = writer.register_schema(name='x', encoding='jsonschema', data=b'{}')
        channel = writer.register_channel(topic='/x', message_encoding='cdr', schema_id=schema)
        writer.add_message(channel, log_time=1, publish_time=1, data=b'\x00\x01\x00\x00')
        writer.finish()
    assert "schema encoding 'jsonschema'" in one_line([json_bag], 2)


def test_timed_out_wait_prints_no_done_line(tmp_path, module_ros_domain):
    path = rosbags_float_bag(tmp_path / 'b')
    out = subprocess.run(replay_argv(path, '--wait-for-subscribers', 2, '--timeout', 1),
                         env=child_env(module_ros_domain),
                         capture_output=True, text=True, timeout=START_TIMEOUT, stdin=subprocess.DEVNULL)
    assert out.returncode == 1, out.stderr
    lines = out.stderr.strip().splitlines()
    assert lines[-1].startswith('sm_replay: error: not every replayed topic had 2 subscriber(s)'), out.stderr
    assert 'done:' not in out.stderr and 'published' not in out.stderr, out.stderr


@pytest.mark.parametrize('kind', ['mcap-v8', 'mcap-v5', 'sqlite3-v8', 'mcap-file-compressed', 'ros2idl',
                                  'unknown-encoding'])
def test_recover_writes_version_9_with_qos_names(tmp_path, kind):
    source = MAKERS[kind](tmp_path / kind)
    out = tmp_path / 'recovered'
    proc = subprocess.run([sys.executable, '-m', 'sm_bag.cli.recover', source, '-o', out],
                          capture_output=True, text=True, timeout=START_TIMEOUT)
    assert proc.returncode == 0, proc.stderr
    info = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    (topic,) = info['topics_with_message_count']
    assert topic['message_count'] == N
    offers = topic['topic_metadata']['offered_qos_profiles']
    if kind.startswith(('mcap-v', 'sqlite3-v')):
        assert offers and offers[0]['reliability'] == 'reliable' and offers[0]['durability'] == 'transient_local'
        assert offers[0]['history'] == 'keep_last' and offers[0]['depth'] == 5
    # Self-consistent: the channel metadata says the same as metadata.yaml; rosbags reads it back.
    (file,) = out.glob('*.mcap')
    from mcap.reader import make_reader
    with open(file, 'rb') as f:
        summary = make_reader(f).get_summary()
    (channel,) = summary.channels.values()
    assert yaml.safe_load(channel.metadata['offered_qos_profiles'] or '[]') == offers
    from rosbags.rosbag2 import Reader
    with Reader(out) as reader:
        assert reader.message_count == N
    assert [m.msg.data for m in bag.read(out)] == [float(i) for i in range(N)]


def test_topic_names_select_in_both_forms(tmp_path):
    slashless = rosbags_float_bag(tmp_path / 'a', topic='qd')
    assert len(list(bag.read(slashless, ['/qd'], decode=False))) == N
    assert len(list(bag.read(slashless, ['qd'], decode=False))) == N
    assert list(bag.read_bag(slashless, ['/qd'])) == ['/qd']
    assert len(bag.read_bag(slashless, ['/qd'])['/qd']) == N
    shutil.rmtree(slashless)


def _clear(listener):
    for messages in listener.messages.values():
        messages.clear()


def _talkers(listener):
    return [m.msg for m in listener.messages['/rosout'] if m.name == 'talker']


def test_foxy_bag_is_read_whole_where_rosbags_directory_reader_finds_nothing(tmp_path):
    path = foxy_talker_bag(tmp_path / 'talker')
    from rosbags.rosbag2 import Reader
    with Reader(path) as reader:    # the fixture has what the issue met: counts listed, no message found
        assert [c.msgcount for c in reader.connections] == [TALKER_N, TALKER_N, 0]
        assert list(reader.messages(reader.connections)) == []
    for form in (path, path / 'talker.db3'):
        assert [(m.topic, m.log_time_ns, m.data) for m in bag.read(form, decode=False)] == talker_messages()
        assert [m.msg.data for m in bag.read(form, ['/topic'])] == [f'Hello, world! {i}' for i in range(TALKER_N)]
        info = bag.bag_info(form)
        assert {n: t.message_count for n, t in info.topics.items()} == {
            '/topic': TALKER_N, '/rosout': TALKER_N, '/parameter_events': 0}
        assert (info.start_ns, info.end_ns) == (talker_messages()[0][1], talker_messages()[-1][1])
        assert bag.check_counts(form, bag.count_messages(form)).mismatches == []


@pytest.mark.parametrize('form', ['directory', 'db3-file'])
def test_foxy_talker_replays_all_20_and_sm_info_agrees(tmp_path, form, listener, module_ros_domain):
    path = foxy_talker_bag(tmp_path / 'talker')
    if form == 'db3-file':
        path = path / 'talker.db3'
    info = _tool('sm_bag.cli.info', path)
    assert info.returncode == 0 and not info.stderr, info.stderr
    assert f'Messages:          {2 * TALKER_N}' in info.stdout
    for topic in ('/topic', '/rosout'):
        assert f'Topic: {topic} | ' in info.stdout and f'{topic} | Type: ' in info.stdout
    counts = {line.split('Topic: ')[1].split(' |')[0]: int(line.split('Count: ')[1].split(' |')[0])
              for line in info.stdout.splitlines() if 'Topic: ' in line}
    assert counts == {'/topic': TALKER_N, '/rosout': TALKER_N, '/parameter_events': 0}
    _clear(listener)
    proc = Proc(tmp_path, 'replay', replay_argv(path, '--wait-for-subscribers', 1, '--timeout', 60), module_ros_domain)
    try:
        assert listener.spin_until_exit(proc) == 0, proc.output
        assert [m.data for m in listener.messages['/topic']] == [f'Hello, world! {i}' for i in range(TALKER_N)]
        assert _talkers(listener) == [f'Publishing: "Hello, world! {i}"' for i in range(TALKER_N)]
        assert f'done: published {2 * TALKER_N} of {2 * TALKER_N} messages (' in proc.output, proc.output
        assert f'/topic: {TALKER_N} of {TALKER_N}' in proc.output, proc.output
        assert 'warning' not in proc.output and 'error' not in proc.output, proc.output
    finally:
        proc.kill()


def test_a_bag_holding_less_than_its_metadata_says_is_refused_or_played_with_allow_short(
        tmp_path, listener, module_ros_domain, one_line):
    path = foxy_talker_bag(tmp_path / 'short', topic_count=TALKER_N + 2)
    line = one_line([path], 1)
    assert f'/topic: {TALKER_N} messages read, metadata.yaml says {TALKER_N + 2}' in line, line
    assert 'sqlite3 storage' in line and '/rosout' not in line, line
    _clear(listener)
    proc = Proc(tmp_path, 'replay', replay_argv(path, '--allow-short', '--wait-for-subscribers', 1, '--timeout', 60),
                module_ros_domain)
    try:
        assert listener.spin_until_exit(proc) == 0, proc.output
        assert [m.data for m in listener.messages['/topic']] == [f'Hello, world! {i}' for i in range(TALKER_N)]
        assert len(_talkers(listener)) == TALKER_N
        warnings = [x for x in proc.output.splitlines() if 'warning:' in x]
        assert len(warnings) == 1 and f'metadata.yaml says {TALKER_N + 2}' in warnings[0], proc.output
        assert f'published {2 * TALKER_N} of {2 * TALKER_N} messages' in proc.output, proc.output
    finally:
        proc.kill()


def _metadata(path):
    return yaml.safe_load((path / 'metadata.yaml').read_text())


def _write_metadata(path, meta):
    (path / 'metadata.yaml').write_text(yaml.safe_dump(meta))


def _tool(module, *argv):
    return subprocess.run([sys.executable, '-m', module, *map(str, argv)],
                          capture_output=True, text=True, timeout=START_TIMEOUT)


def test_split_bag_whose_metadata_lost_a_file_names_it(tmp_path, one_line):
    path = split_bag(tmp_path / 'split')
    meta = _metadata(path)
    info = meta['rosbag2_bagfile_information']
    lost = info['relative_file_paths'].pop(2)
    info['files'] = [f for f in info['files'] if f['path'] != lost]
    _write_metadata(path, meta)
    line = one_line([path], 1)
    assert f'/qd: {N - 1} messages read, metadata.yaml says {N}' in line and lost in line, line
    assert 'not listed in metadata.yaml' in line, line
    info_run = _tool('sm_bag.cli.info', path)
    assert info_run.returncode == 1 and info_run.stderr.count('error:') == 1 and lost in info_run.stderr


def test_metadata_listing_a_missing_file_is_one_line_in_every_consumer(tmp_path, one_line):
    path = split_bag(tmp_path / 'split')
    missing = sorted(path.glob('*.mcap'))[3]
    missing.unlink()
    assert missing.name in one_line([path], 2)
    for module in ('sm_bag.cli.info', 'bringup_scripts.tools.analyze', 'sm_bag.cli.recover'):
        out = _tool(module, path, *(['--out', tmp_path / 'analysis'] if 'analyze' in module else []))
        assert out.returncode == 1, out.stderr
        lines = out.stderr.strip().splitlines()
        assert len(lines) == 1 and 'error:' in lines[0] and missing.name in lines[0], out.stderr


def test_counts_that_claim_too_few_are_one_warning(tmp_path, listener, module_ros_domain):
    path = rosbags_float_bag(tmp_path / 'few', storage='sqlite3')
    meta = _metadata(path)
    meta['rosbag2_bagfile_information']['topics_with_message_count'][0]['message_count'] = N - 3
    _write_metadata(path, meta)
    listener.messages['/qd'].clear()
    proc = Proc(tmp_path, 'replay', replay_argv(path, '--wait-for-subscribers', 1, '--timeout', 60), module_ros_domain)
    try:
        assert listener.spin_until_exit(proc) == 0, proc.output
        assert len(listener.messages['/qd']) == N
        warnings = [x for x in proc.output.splitlines() if 'warning:' in x]
        assert len(warnings) == 1 and f'/qd: {N} messages read, metadata.yaml says {N - 3}' in warnings[0], \
            proc.output
        assert 'counts are wrong' in warnings[0]
    finally:
        proc.kill()
