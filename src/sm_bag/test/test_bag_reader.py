"""bag.read, the one reader: decoded messages and raw CDR bytes agree with rosbags on bags
written here and on bags written by rosbags; orders, filters, truncated files, error classes."""

import shutil

import numpy as np
import pytest

import sm_bag as bag

NS = 1_000_000_000
JS = 'sensor_msgs/msg/JointState'


@pytest.fixture(scope='module')
def typestore():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def joint_state(ts, i):
    t = ts.types
    stamp = t['builtin_interfaces/msg/Time'](sec=i, nanosec=i * 1000)
    return t[JS](header=t['std_msgs/msg/Header'](stamp=stamp, frame_id=f'f{i}'),
                 name=['a', 'b'], position=np.array([float(i), -float(i)]),
                 velocity=np.array([0.5 * i, 0.0]), effort=np.array([], dtype=float))


def messages(ts):
    """(topic, type, msg, log time, publish time): log order differs from publish order."""
    out = []
    for i in range(40):
        out.append(('/js', JS, joint_state(ts, i), (100 + 2 * i) * NS, (50 + 2 * i) * NS))
        if i % 4 == 0:
            out.append(('/f', 'std_msgs/msg/Float64', ts.types['std_msgs/msg/Float64'](data=i / 3),
                        (101 + 2 * i) * NS, (50 + 2 * i) * NS - 1))
        if i % 10 == 0:
            out.append(('/s', 'std_msgs/msg/String', ts.types['std_msgs/msg/String'](data=f'é{i}'),
                        (101 + 2 * i) * NS, 1))
    return out


def write_ours(path, ts, chunk_size=1024):
    writer = bag.BagWriter(path, chunk_size=chunk_size, fsync=False)
    for topic, type_name in (('/js', JS), ('/f', 'std_msgs/msg/Float64'),
                             ('/s', 'std_msgs/msg/String')):
        writer.add_topic(topic, type_name, bag.qos_profiles_yaml([]))
    for topic, type_name, msg, log, pub in messages(ts):
        writer.write(topic, ts.serialize_cdr(msg, type_name), log, pub)
        if log % (10 * NS) == 0:
            writer.flush()
    return writer


def with_rosbags(path):
    """[(topic, log time, raw bytes, decoded)] in rosbags' order (log time)."""
    from rosbags.highlevel import AnyReader
    with AnyReader([path]) as reader:
        return [(c.topic, t, bytes(raw), reader.deserialize(raw, c.msgtype))
                for c, t, raw in reader.messages()]


def same_fields(ours, theirs):
    """Decoded by mcap_ros2 (ours) and by rosbags: the same field values."""
    for name in theirs.__dataclass_fields__:
        if name == '__msgtype__':
            continue
        a, b = getattr(ours, name), getattr(theirs, name)
        if hasattr(b, '__dataclass_fields__'):
            same_fields(a, b)
        elif isinstance(b, np.ndarray):
            np.testing.assert_array_equal(np.asarray(a), b)
        else:
            assert a == b, name


@pytest.mark.parametrize('writer', ['ours', 'rosbags'])
def test_decoded_and_raw_agree_with_rosbags(tmp_path, typestore, writer):
    path = tmp_path / 'b'
    if writer == 'ours':
        write_ours(path, typestore).close()
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer
        with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
            conns = {}
            for topic, type_name, msg, log, _ in messages(typestore):
                if topic not in conns:
                    conns[topic] = w.add_connection(topic, type_name, typestore=typestore)
                w.write(conns[topic], log, typestore.serialize_cdr(msg, type_name))
    theirs = with_rosbags(path)
    decoded = list(bag.read(path))
    raw = list(bag.read(path, decode=False))
    assert len(theirs) == len(decoded) == len(raw) == len(messages(typestore))
    types = {topic: type_name for topic, type_name, *_ in messages(typestore)}
    for (topic, log, data, msg), d, r in zip(theirs, decoded, raw):
        assert (d.topic, d.log_time_ns, d.data) == (r.topic, r.log_time_ns, r.data) == \
            (topic, log, data)
        assert d.type_name == r.type_name == types[topic]
        assert d.publish_time_ns == r.publish_time_ns and r.msg is None
        same_fields(d.msg, msg)
    if writer == 'ours':     # the publish times as written
        assert sorted((m.topic, m.publish_time_ns) for m in raw) == \
            sorted((t, p) for t, _, _, _, p in messages(typestore))
    info = bag.bag_info(path)
    assert {t: i.type_name for t, i in info.topics.items()} == types
    assert {t: i.message_count for t, i in info.topics.items()} == \
        {t: sum(1 for m in theirs if m[0] == t) for t in types}
    assert (info.start_ns, info.end_ns) == (theirs[0][1], max(m[1] for m in theirs))
    if writer == 'ours':
        assert all(i.type_hash == bag.type_description_hash(i.type_name)
                   for i in info.topics.values())
    assert 'float64[] position' in info.topics['/js'].definition


def test_orders_filters_and_start(tmp_path, typestore):
    path = tmp_path / 'b'
    write_ours(path, typestore).close()
    log = list(bag.read(path, decode=False))
    assert [m.log_time_ns for m in log] == sorted(m.log_time_ns for m in log)
    publish = list(bag.read(path, decode=False, order='publish'))
    assert [m.publish_time_ns for m in publish] == sorted(m.publish_time_ns for m in log)
    assert publish[0].topic == '/s' and publish[1].topic == '/s'      # published at 1 ns
    assert sorted(publish) == sorted(log)
    assert sorted(bag.read(path, decode=False, order='file')) == sorted(log)
    only = list(bag.read(path, ['/f', '/s'], decode=False))
    assert only == [m for m in log if m.topic in ('/f', '/s')]
    late = list(bag.read(path, decode=False, start_ns=150 * NS))
    assert late == [m for m in log if m.log_time_ns >= 150 * NS] and 0 < len(late) < len(log)
    assert list(bag.read(path, ['/nothing'])) == []
    with pytest.raises(bag.BagError, match='order must be one of'):
        list(bag.read(path, order='random'))
    # read_bag and iter_bag are conveniences over read.
    assert [(m.log_time_ns, m.publish_time_ns) for m in bag.iter_bag(path, ['/f'])] == \
        [(t, p) for t, p, _ in bag.read_bag(path)['/f']]


def test_truncated_file_reads_up_to_the_break(tmp_path, typestore):
    writer = write_ours(tmp_path / 'b', typestore)
    data = writer.path.read_bytes()         # flushed chunks, no summary: what a crash leaves
    writer.close()
    full = list(bag.read(tmp_path / 'b', decode=False, order='file'))
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) * 2 // 3])
    with pytest.raises(bag.TruncatedBagError, match='sm_bag_recover'):
        list(bag.read(cut))
    raw = list(bag.read(cut, decode=False, allow_truncated=True))
    decoded = list(bag.read(cut, allow_truncated=True, start_ns=120 * NS))
    assert 0 < len(raw) < len(full) and raw == full[:len(raw)]
    assert [m._replace(msg=None) for m in decoded] == [m for m in raw if m.log_time_ns >= 120 * NS]
    assert [m.msg.data for m in decoded if m.topic == '/f'] == \
        [msg.data for t, _, msg, log, _ in messages(typestore)
         if t == '/f' and 120 * NS <= log <= raw[-1].log_time_ns]


def test_error_classes(tmp_path, typestore):
    writer = write_ours(tmp_path / 'good', typestore)
    writer.close()
    data = writer.path.read_bytes()
    (tmp_path / 'empty.mcap').write_bytes(b'')
    (tmp_path / 'text.mcap').write_text('not a bag')
    (tmp_path / 'cut.mcap').write_bytes(data[:len(data) // 2])
    (tmp_path / 'empty_dir').mkdir()
    shutil.copytree(tmp_path / 'good', tmp_path / 'bad_meta')
    (tmp_path / 'bad_meta' / 'metadata.yaml').write_text('[not, rosbag2')
    garbage = bytearray(data)
    garbage[len(data) // 3:len(data) // 3 + 64] = b'\xff' * 64
    (tmp_path / 'garbage.mcap').write_bytes(bytes(garbage))
    from mcap.writer import Writer
    with open(tmp_path / 'json.mcap', 'wb') as f:
        w = Writer(f)
        w.start(profile='', library='test')
        w.add_message(w.register_channel('/j', 'json', w.register_schema('T', 'jsonschema', b'{}')),
                      1, b'{}', 1)
        w.finish()
    cases = {
        'missing': bag.BagNotFoundError, 'empty_dir': bag.BagNotFoundError,
        'empty.mcap': bag.NotMcapError, 'text.mcap': bag.NotMcapError,
        'cut.mcap': bag.TruncatedBagError, 'bad_meta': bag.CorruptBagError,
        'garbage.mcap': bag.CorruptBagError, 'json.mcap': bag.NotRos2BagError,
    }
    for name, error in cases.items():
        for decode in (True, False):
            with pytest.raises(error):
                list(bag.read(tmp_path / name, decode=decode))
    for error in cases.values():
        assert issubclass(error, bag.BagError) and issubclass(error, ValueError)
    with pytest.raises(bag.MessageTypeError):
        bag.message_class('no_such_msgs/msg/Thing')
    with pytest.raises(bag.BagWriteError, match='not an empty directory'):
        bag.BagWriter(tmp_path / 'good')
    with pytest.raises(bag.QosError):
        bag.BagWriter(tmp_path / 'w', fsync=False).add_topic('/x', 'std_msgs/msg/Float64', 'just text')


def test_the_library_runs_without_rclpy(tmp_path):
    """Write, read (decoded and raw), inspect and recover a bag in a process that never imports
    rclpy: the bag library needs no ROS context."""
    import subprocess
    import sys
    script = f'''
import sys
import sm_bag as bag
with bag.BagWriter({str(tmp_path / 'b')!r}, fsync=False) as w:
    w.add_topic('/f', 'std_msgs/msg/Float64', bag.qos_profiles_yaml([]))
    w.write('/f', bytes([0, 1, 0, 0]) + bytes(8), 1, 1)
assert [m.msg.data for m in bag.read({str(tmp_path / 'b')!r})] == [0.0]
assert len(list(bag.read({str(tmp_path / 'b')!r}, decode=False))) == 1
assert bag.bag_info({str(tmp_path / 'b')!r}).topics['/f'].message_count == 1
assert bag.recover({str(tmp_path / 'b')!r}).counts == {{'/f': 1}}
assert 'rclpy' not in sys.modules, 'rclpy was imported'
print('ok')
'''
    proc = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == 'ok', proc.stderr


def test_writer_splits_by_log_time_span_and_the_bag_reads_back_whole(tmp_path):
    import yaml
    from rosbags.rosbag2 import Reader
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    out = tmp_path / 'spans'
    with bag.BagWriter(out, fsync=False, max_bag_duration_ns=1_000_000_000) as writer:
        writer.add_topic('/a', 'std_msgs/msg/Float64', '')
        for i in range(25):         # 0.0 .. 2.4 s: files of 0-1.0, 1.1-2.1, 2.2-2.4 s
            writer.write('/a', serialize_message(Float64(data=float(i))), i * 100_000_000, i)
        assert writer.files == ['spans_0.mcap', 'spans_1.mcap', 'spans_2.mcap']
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['relative_file_paths'] == ['spans_0.mcap', 'spans_1.mcap', 'spans_2.mcap']
    assert [f['message_count'] for f in meta['files']] == [11, 11, 3]
    assert [f['starting_time']['nanoseconds_since_epoch'] for f in meta['files']] == \
        [0, 1_100_000_000, 2_200_000_000]
    assert [m.msg.data for m in bag.read(out)] == [float(i) for i in range(25)]
    with Reader(out) as reader:
        assert reader.message_count == 25
        assert len(list(reader.messages())) == 25
    info = bag.bag_info(out)
    assert info.topics['/a'].message_count == 25 and (info.start_ns, info.end_ns) == (0, 2_400_000_000)
