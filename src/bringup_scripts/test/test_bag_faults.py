"""Damaged and wrong bags: the readers raise BagError only; sm_bag_recover keeps every complete chunk.

Bags are written with the real BagWriter (CDR from rclpy's serializer), damaged the way a crash,
a power loss or a bad disk damages them, and read back with bag.py, mcap and rosbags.
"""

import json
import shutil
from pathlib import Path

import pytest

import sm_bag as bag
from bringup_scripts.experiments import bag_analysis
from sm_bag import recovery
from sm_bag.cli import recover as recover_cli
from sm_bag import BagError
from bringup_scripts.experiments.scenarios import paper_case

JOINTS = ['j1', 'j2', 'j3', 'j4', 'j5', 'j6']
JS = 'sensor_msgs/msg/JointState'


def _typestore():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


TYPESTORE = _typestore()


def cdr(type_name, **fields):
    """CDR bytes as a publisher sends them (rclpy's serialize_message leaves padding
    uninitialized and its length can differ, which rosbags rejects)."""
    return TYPESTORE.serialize_cdr(TYPESTORE.types[type_name](**fields), type_name)


def joint_state_cdr(i):
    import numpy as np
    t = TYPESTORE.types
    stamp = t['builtin_interfaces/msg/Time'](sec=i // 1000, nanosec=(i % 1000) * 1_000_000)
    return cdr(JS, header=t['std_msgs/msg/Header'](stamp=stamp, frame_id=''), name=JOINTS,
               position=np.array([float(i)] + [0.5] * 5), velocity=np.array([], dtype=float),
               effort=np.array([], dtype=float))


def write_bag(bag_dir, n=300, chunk_size=2048, flush_every=40, run_metadata=True,
              topic='/joint_states', type_name=JS, payload=joint_state_cdr, fsync=False):
    """A bag with ``n`` messages on ``topic`` (sequence i in position[0]) and a slow /tick."""
    writer = bag.BagWriter(bag_dir, chunk_size=chunk_size, fsync=fsync)
    if run_metadata:
        writer.add_metadata(bag_analysis.RUN_METADATA,
                            {'config': json.dumps(paper_case('regular', 4).to_dict())})
    writer.add_topic(topic, type_name, bag.qos_profiles_yaml([]))
    writer.add_topic('/tick', 'std_msgs/msg/Int64', bag.qos_profiles_yaml([]))
    for i in range(n):
        writer.write(topic, payload(i), 10**9 + i * 10**6, 10**9 + i * 10**6)
        if i % 10 == 0:
            writer.write('/tick', cdr('std_msgs/msg/Int64', data=i // 10), 10**9 + i * 10**6, 0)
        if flush_every and i % flush_every == flush_every - 1:
            writer.flush()
    return writer


def closed_bag(bag_dir, **kwargs):
    writer = write_bag(bag_dir, **kwargs)
    writer.close()
    return writer.path


def sequence(messages):
    return [int(m.position[0]) for _, _, m in messages]


def open_with_rosbags_and_mcap(bag_dir):
    """Counts per topic from rosbags (AnyReader) and from mcap (make_reader + ros2 decoder)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader
    counts_rosbags, counts_mcap = {}, {}
    with AnyReader([Path(bag_dir)]) as reader:
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            counts_rosbags[connection.topic] = counts_rosbags.get(connection.topic, 0) + 1
    with open(next(Path(bag_dir).glob('*.mcap')), 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_summary() is not None
        for _, channel, _, _ in reader.iter_decoded_messages():
            counts_mcap[channel.topic] = counts_mcap.get(channel.topic, 0) + 1
    assert counts_rosbags == counts_mcap
    return counts_mcap


# ------------------------------------------------------------------- recovery ------------------

def test_recover_a_complete_bag_keeps_everything(tmp_path):
    closed_bag(tmp_path / 'src')
    result = bag.recover(tmp_path / 'src', tmp_path / 'out')
    assert not result.damaged and result.counts == {'/joint_states': 300, '/tick': 30}
    got = bag.read_bag(tmp_path / 'out')
    assert sequence(got['/joint_states']) == list(range(300))
    assert [m.data for _, _, m in got['/tick']] == list(range(30))
    assert got['/joint_states'] == [(t, p, m) for t, p, m in got['/joint_states']]
    orig = bag.read_bag(tmp_path / 'src')
    assert [(t, p) for t, p, _ in got['/joint_states']] == \
        [(t, p) for t, p, _ in orig['/joint_states']]
    records = dict(bag.iter_metadata(tmp_path / 'out'))
    assert bag_analysis.RUN_METADATA in records and 'rosbag2' in records
    assert records[recovery.RECOVER_METADATA]['complete'] == 'true'
    assert bag_analysis.run_config(tmp_path / 'out') == paper_case('regular', 4)
    assert open_with_rosbags_and_mcap(tmp_path / 'out') == {'/joint_states': 300, '/tick': 30}
    # The schema, channel metadata and metadata.yaml match the source's.
    assert bag.bag_topics(tmp_path / 'out') == bag.bag_topics(tmp_path / 'src')


def test_recover_at_every_cut_keeps_each_complete_chunk(tmp_path):
    """A file cut at any byte: the recovered messages are exactly a prefix, all flushed chunks."""
    src = tmp_path / 'src'
    writer = write_bag(src, n=200, chunk_size=1500, flush_every=25)
    writer.flush()
    data = writer.path.read_bytes()     # what a SIGKILL after the last flush leaves
    writer.close()
    import struct
    header_end = 8 + 9 + struct.unpack_from('<Q', data, 9)[0]
    previous, previous_checked, checked_independently = 0, 0, 0
    cut_file = tmp_path / 'cut' / 'cut.mcap'
    cut_file.parent.mkdir()
    step = len(data) // 60 + 1
    for cut in sorted(set(list(range(0, 200, 7)) + list(range(200, len(data), step)) + [len(data)])):
        cut_file.write_bytes(data[:cut])
        out = tmp_path / 'out'
        if cut < header_end:   # not even the MCAP header: nothing to recover
            with pytest.raises(BagError):
                bag.recover(cut_file, out, force=True)
            continue
        result = bag.recover(cut_file, out, force=True)
        assert result.damaged and result.files[0].report.damage_offset <= cut
        seq = sequence(bag.read_bag(out).get('/joint_states', []))
        assert seq == list(range(len(seq)))             # a prefix, in order, no gap
        assert len(seq) >= previous                      # more bytes never give fewer messages
        previous = len(seq)
        # The streaming read of the damaged file gives the same messages.
        assert sequence(bag.read_bag(cut_file, allow_truncated=True).get('/joint_states', [])) == seq
        if len(seq) > previous_checked + 40 or cut == len(data):
            previous_checked = len(seq)
            open_with_rosbags_and_mcap(out)
            checked_independently += 1
    assert previous == 200               # the whole flushed file: every message
    assert checked_independently > 3


def test_recover_zero_filled_tail_and_bad_chunk(tmp_path):
    src = tmp_path / 'src'
    writer = write_bag(src, n=200, chunk_size=1500, flush_every=25)
    writer.flush()
    data = writer.path.read_bytes()
    writer.close()
    import struct
    offsets = []        # of the chunk records
    pos = 8
    while pos < len(data):
        opcode, length = struct.unpack_from('<BQ', data, pos)
        if opcode == 0x06:
            offsets.append(pos)
        pos += 9 + length
    assert len(offsets) >= 5
    # A power loss can leave the file's new length with zeros instead of the data: at a record
    # boundary, and inside a chunk (its CRC fails, the scan goes on and stops at the zeros).
    for cut, damage in ((offsets[3], 'zero bytes'), (offsets[3] + 100, f'chunk at byte {offsets[3]}: CRC mismatch')):
        zeros = tmp_path / 'zeros.mcap'
        zeros.write_bytes(data[:cut] + b'\0' * 4096)
        result = bag.recover(zeros, tmp_path / 'z_out', force=True)
        assert result.files[0].report.damage.startswith(damage)
        assert result.files[0].report.damage_offset == offsets[3]
        seq = sequence(bag.read_bag(tmp_path / 'z_out')['/joint_states'])
        (tmp_path / 'three.mcap').write_bytes(data[:offsets[3]])     # the first three chunks
        three = bag.read_bag(tmp_path / 'three.mcap', allow_truncated=True)['/joint_states']
        assert seq == list(range(len(three))) and len(seq) > 10

    # One byte flipped inside a middle chunk's data: that chunk only is left out (CRC), and said.
    bad = bytearray(data)
    bad[offsets[2] + 9 + 60] ^= 0xFF
    flipped = tmp_path / 'flipped.mcap'
    flipped.write_bytes(bytes(bad))
    result = bag.recover(flipped, tmp_path / 'f_out')
    report = result.files[0].report
    assert report.bad_chunks == 1 and report.damage_offset == offsets[2]
    assert 'CRC mismatch' in report.damage and len(result.warnings) == 1
    assert f'byte {offsets[2]} (/joint_states' in result.warnings[0] and 'messages lost' in result.warnings[0]
    seq = sequence(bag.read_bag(tmp_path / 'f_out')['/joint_states'])
    assert seq == sorted(seq) and len(set(seq)) == len(seq)
    assert 0 < 200 - len(seq) <= 40 and seq[-1] == 199


def test_recover_output_rules(tmp_path):
    closed_bag(tmp_path / 'src')
    assert recovery.default_output(tmp_path / 'src') == tmp_path / 'src_recovered'
    assert recovery.default_output(tmp_path / 'src' / 'src_0.mcap') == \
        tmp_path / 'src' / 'src_0_recovered'
    bag.recover(tmp_path / 'src')
    assert (tmp_path / 'src_recovered' / 'metadata.yaml').is_file()
    with pytest.raises(BagError, match='--force'):
        bag.recover(tmp_path / 'src')
    bag.recover(tmp_path / 'src', force=True)
    with pytest.raises(BagError, match='overwrite the source'):
        bag.recover(tmp_path / 'src', tmp_path / 'src', force=True)
    foreign = tmp_path / 'foreign'
    foreign.mkdir()
    (foreign / 'notes.txt').write_text('keep me')
    with pytest.raises(BagError, match='not removing'):
        bag.recover(tmp_path / 'src', foreign, force=True)
    assert (foreign / 'notes.txt').read_text() == 'keep me'
    (tmp_path / 'plain').write_text('x')
    with pytest.raises(BagError, match='not a directory'):
        bag.recover(tmp_path / 'src', tmp_path / 'plain')


def test_recover_cli(tmp_path, capsys):
    writer = write_bag(tmp_path / 'src', n=100, flush_every=30)
    writer.flush()
    crashed = tmp_path / 'crashed'
    crashed.mkdir()
    (crashed / 'crashed_0.mcap').write_bytes(writer.path.read_bytes())
    writer.close()
    assert recover_cli.main([str(crashed)]) == 0
    out = capsys.readouterr().out
    assert 'damage starts at byte' in out and 'the file ends without a footer' in out
    assert '  /joint_states: 100' in out and '  /tick: 10' in out
    assert recover_cli.main([str(crashed)]) == 1
    assert capsys.readouterr().err.startswith('sm_bag_recover: error: output ')
    with pytest.raises(SystemExit) as exc:
        recover_cli.main(['--help'])
    assert exc.value.code == 0


# --------------------------------------------------------------- reader errors -----------------

def _bad_bags(tmp_path):
    """name -> path of a bag that no reader function may read (BagError, nothing else)."""
    good = closed_bag(tmp_path / 'good')
    data = good.read_bytes()
    cases = {}
    cases['missing'] = tmp_path / 'missing'
    (tmp_path / 'empty.mcap').write_bytes(b'')
    cases['empty file'] = tmp_path / 'empty.mcap'
    (tmp_path / 'text.mcap').write_text('hello, not a bag\n' * 20)
    cases['not MCAP'] = tmp_path / 'text.mcap'
    (tmp_path / 'cut.mcap').write_bytes(data[:len(data) // 2])
    cases['truncated'] = tmp_path / 'cut.mcap'
    (tmp_path / 'magic_only.mcap').write_bytes(data[:5])
    cases['cut in the magic'] = tmp_path / 'magic_only.mcap'
    (tmp_path / 'empty_dir').mkdir()
    cases['empty directory'] = tmp_path / 'empty_dir'
    (tmp_path / 'no_mcap').mkdir()
    (tmp_path / 'no_mcap' / 'README').write_text('no bag here')
    cases['directory without .mcap'] = tmp_path / 'no_mcap'
    meta = tmp_path / 'bad_meta'
    shutil.copytree(tmp_path / 'good', meta)
    (meta / 'metadata.yaml').write_text('[just, a, list')
    cases['broken metadata.yaml'] = meta
    middle = bytearray(data)
    middle[len(data) // 3:len(data) // 3 + 64] = b'\xff' * 64
    (tmp_path / 'middle.mcap').write_bytes(bytes(middle))
    cases['garbage in the middle'] = tmp_path / 'middle.mcap'
    return cases


def _json_bag(path):
    """An MCAP file that is not a ROS 2 bag: JSON messages, jsonschema."""
    from mcap.writer import Writer
    with open(path, 'wb') as f:
        w = Writer(f)
        w.start(profile='', library='test')
        schema = w.register_schema('Thing', 'jsonschema', b'{"type": "object"}')
        channel = w.register_channel('/controller_state', 'json', schema)
        w.add_message(channel, 1, b'{"a": 1}', 1)
        w.finish()
    return path


READERS = {
    'read_bag': lambda p: bag.read_bag(p),
    'iter_bag': lambda p: list(bag.iter_bag(p)),
    'read': lambda p: list(bag.read(p)),
    'read raw': lambda p: list(bag.read(p, decode=False)),
    'bag_info': lambda p: bag.bag_info(p),
    'bag_topics': lambda p: bag.bag_topics(p),
    'iter_metadata': lambda p: list(bag.iter_metadata(p)),
    'run_config': lambda p: bag_analysis.run_config(p),
    'trace_from_bag': lambda p: bag_analysis.trace_from_bag(p),
}


#: Readers that read only the summary and metadata: damage among the messages is not theirs.
SUMMARY_ONLY = ('bag_info', 'bag_topics', 'iter_metadata', 'run_config')


@pytest.mark.parametrize('reader', sorted(READERS))
def test_every_reader_raises_bag_error_only(tmp_path, reader):
    cases = _bad_bags(tmp_path)
    cases['not ROS 2 (json)'] = _json_bag(tmp_path / 'json.mcap')
    for name, path in cases.items():
        if name == 'garbage in the middle' and reader in SUMMARY_ONLY:
            continue
        if name == 'not ROS 2 (json)' and reader == 'iter_metadata':
            continue    # metadata records do not depend on the message encoding
        try:
            READERS[reader](path)
        except BagError as exc:
            text = str(exc)
        else:
            pytest.fail(f'{reader} read the bag {name!r}')
        assert text and '\n' not in text, (name, text)
    assert 'sm_bag_recover' in _message(READERS[reader], cases['truncated'])
    assert 'does not exist' in _message(READERS[reader], cases['missing'])
    assert 'empty' in _message(READERS[reader], cases['empty file'])
    assert 'empty' in _message(READERS[reader], cases['empty directory'])
    assert 'not an MCAP' in _message(READERS[reader], cases['not MCAP'])


def _message(func, path):
    with pytest.raises(BagError) as exc:
        func(path)
    return str(exc.value)


def test_truncated_read_and_wrong_topic_type(tmp_path):
    good = closed_bag(tmp_path / 'good')
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(good.read_bytes()[:good.stat().st_size // 2])
    seq = sequence(bag.read_bag(cut, allow_truncated=True)['/joint_states'])
    assert 0 < len(seq) < 300 and seq == list(range(len(seq)))
    names = [n for n, _ in bag.iter_metadata(cut, allow_truncated=True)]
    # the rosbag2 record comes at close only; each channel is announced as it is registered
    assert names == [bag_analysis.RUN_METADATA, bag.CHANNEL_METADATA, bag.CHANNEL_METADATA]

    # A run bag whose controller_state is a Float64: the analysis says so.
    closed_bag(tmp_path / 'wrong', topic='/controller_state', type_name='std_msgs/msg/Float64',
               payload=lambda i: cdr('std_msgs/msg/Float64', data=float(i)))
    with pytest.raises(BagError, match='has type std_msgs/msg/Float64, expected'):
        bag_analysis.trace_from_bag(tmp_path / 'wrong')
    # A bag without the run's configuration.
    closed_bag(tmp_path / 'norun', run_metadata=False)
    with pytest.raises(BagError, match='not recorded by sm_paper'):
        bag_analysis.run_config(tmp_path / 'norun')
    # recover accepts it (it is a valid ROS 2 bag), the JSON one it refuses.
    assert bag.recover(tmp_path / 'norun', tmp_path / 'norun_out').counts['/joint_states'] == 300
    with pytest.raises(BagError, match='not a ROS 2 bag'):
        bag.recover(_json_bag(tmp_path / 'json.mcap'), tmp_path / 'json_out')
    assert not (tmp_path / 'json_out').exists()


def test_writer_flush_closes_the_chunk_and_syncs(tmp_path):
    writer = write_bag(tmp_path / 'w', n=5, chunk_size=1 << 20, flush_every=0, fsync=True)
    # Nothing flushed yet: the chunk is in memory, the file has no message.
    assert bag.read_bag(writer.path, allow_truncated=True).get('/joint_states', []) == []
    before = writer.path.stat().st_size
    writer.flush()
    assert writer.path.stat().st_size > before
    assert sequence(bag.read_bag(writer.path, allow_truncated=True)['/joint_states']) == \
        list(range(5))
    import time
    deadline = time.monotonic() + 10
    while writer.sync_stats[0] < 1 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert writer.sync_stats[0] >= 1
    # Syncs requested earlier (the start-up flush, then this one) may still be running: let them settle.
    settled = writer.sync_stats[0]
    while time.monotonic() < deadline:
        time.sleep(0.2)
        if writer.sync_stats[0] == settled:
            break
        settled = writer.sync_stats[0]
    writer.flush()      # nothing new: no extra sync requested
    syncs = writer.sync_stats[0]
    time.sleep(0.05)
    assert writer.sync_stats[0] == syncs
    writer.close()
    assert write_bag(tmp_path / 'n', n=1, fsync=False).sync_stats == (0, 0.0)


def _bag_without_its_first_chunk(tmp_path, name, announce_channels):
    """Four channels announced in the first chunk, all with the same message count, and a fifth,
    /late, announced in the second; then the first chunk fails its CRC and the file is cut before
    its last chunk (no summary), metadata.yaml beside it. Returns (the broken bag, topic -> type)."""
    from io import BytesIO

    from mcap.reader import make_reader
    from rosbags.typesys import Stores, get_typestore
    t = get_typestore(Stores.ROS2_JAZZY).types
    # (A Clock of a small sec would also read as a String of that length: types of one size are
    # ambiguous, and an orphan of one then stays unrecovered.)
    stamp = t['builtin_interfaces/msg/Time'](sec=100000, nanosec=0)
    header = t['std_msgs/msg/Header'](stamp=stamp, frame_id='base')
    payloads = {
        '/js': (JS, lambda i: joint_state_cdr(i)),
        '/pose': ('geometry_msgs/msg/PoseStamped', lambda i: cdr(
            'geometry_msgs/msg/PoseStamped', header=header, pose=t['geometry_msgs/msg/Pose'](
                position=t['geometry_msgs/msg/Point'](x=float(i), y=0.0, z=0.0),
                orientation=t['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)))),
        '/clock': ('rosgraph_msgs/msg/Clock', lambda i: cdr('rosgraph_msgs/msg/Clock', clock=stamp)),
        '/count': ('std_msgs/msg/String', lambda i: cdr('std_msgs/msg/String', data=f'count {i}')),
    }
    src = tmp_path / f'{name}_src'
    # chunks end at flush() only
    writer = bag.BagWriter(src, chunk_size=1 << 20, fsync=False, announce_channels=announce_channels)
    for topic, (type_name, _) in payloads.items():
        writer.add_topic(topic, type_name, bag.qos_profiles_yaml([]))
    k = 0
    for chunk in range(4):
        if chunk == 1:
            writer.add_topic('/late', JS, bag.qos_profiles_yaml([]))
        for _ in range(10):
            for topic, (_, payload) in payloads.items():
                writer.write(topic, payload(k), 10**9 + k, 10**9 + k)
            if chunk >= 1:
                writer.write('/late', joint_state_cdr(k), 10**9 + k, 10**9 + k)
            k += 1
        writer.flush()
    writer.close()
    data = writer.path.read_bytes()
    chunks = sorted(make_reader(BytesIO(data)).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(chunks) == 4
    first = chunks[0]
    damaged = bytearray(data[:chunks[-1].chunk_start_offset])           # cut: no summary, no footer
    damaged[first.chunk_start_offset + first.chunk_length - 1] ^= 0x01   # in a message: the CRC fails
    broken = tmp_path / name
    broken.mkdir()
    (broken / writer.path.name).write_bytes(bytes(damaged))
    (broken / 'metadata.yaml').write_bytes((src / 'metadata.yaml').read_bytes())
    return broken, dict({topic: type_name for topic, (type_name, _) in payloads.items()}, **{'/late': JS})


@pytest.mark.parametrize('announce_channels', [True, False])
def test_recover_when_the_first_chunk_with_every_channel_record_is_lost(tmp_path, announce_channels):
    """Our writer announces each channel outside the chunks: its messages keep their topic. Without
    the announcements (other writers), the four are told apart by their first message's type, as
    metadata.yaml lists the topics; /late keeps its type from the schema record written again
    beside its channel."""
    broken, types = _bag_without_its_first_chunk(tmp_path, 'broken', announce_channels)
    result = bag.recover(broken, tmp_path / 'out', ignore_crc=True)
    expected = {topic: 20 for topic in types}
    assert result.counts == expected
    assert open_with_rosbags_and_mcap(tmp_path / 'out') == expected
    assert bag.bag_topics(tmp_path / 'out') == types
    source = 'its announcement' if announce_channels else 'metadata.yaml'
    for topic in set(types) - {'/late'}:
        assert any(f'the channel record of {topic} is lost' in n and f'the type {source} gives' in n
                   for n in result.notes), result.notes
    assert sequence(bag.read_bag(tmp_path / 'out')['/late']) == list(range(10, 30))
    # The source's announcements are not copied: the recovered bag has its writer's own, one per channel.
    announced = [v['topic'] for name, v in bag.iter_metadata(tmp_path / 'out') if name == bag.CHANNEL_METADATA]
    assert sorted(announced) == sorted(types)

    (broken / 'metadata.yaml').unlink()  # no metadata.yaml: only the announcements can name the four
    result = bag.recover(broken, tmp_path / 'out2', ignore_crc=True)
    assert result.counts == (expected if announce_channels else {'/late': 20})


def test_sm_analyze_refuses_a_bag_holding_fewer_messages_than_it_says(tmp_path, capsys):
    import yaml
    from bringup_scripts.tools import analyze as analyze_cli
    path = tmp_path / 'b'
    closed_bag(path, n=60)
    meta_path = path / 'metadata.yaml'
    meta = yaml.safe_load(meta_path.read_text())
    for entry in meta['rosbag2_bagfile_information']['topics_with_message_count']:
        if entry['topic_metadata']['name'] == '/joint_states':
            entry['message_count'] = 65     # what a bag whose metadata counts are wrong says
    meta_path.write_text(yaml.safe_dump(meta))
    assert analyze_cli.main([str(path), '--out', str(tmp_path / 'analysis'), '--no-plots']) == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('sm_analyze: error:'), lines
    assert '/joint_states: 60 messages read, metadata.yaml says 65' in lines[0] and 'mcap storage' in lines[0]
    assert '/tick' not in lines[0]
    assert not (tmp_path / 'analysis').exists()
