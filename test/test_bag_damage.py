"""Damaged bags on a real recording: every tool detects a flipped bit anywhere in a chunk,
recovery keeps every intact message, a recovered cut run is analyzed as partial, and YAML that
could hang a tool is refused at once.

One lock-step graph run (real processes over DDS, recorded by sm_record) is made once for the
module; each test damages copies of its bag. Counts are checked with mcap's and rosbags' own
readers on the undamaged original. The tools run in-process (``main(argv)``) for the sweeps and
as real commands for the exit status and the one-line output.
"""

import dataclasses
import json
import os
import random
import shutil
import struct
import subprocess
from pathlib import Path

import pytest

import sm_bag as bag
from bringup_scripts.experiments.graph import run_graph
from bringup_scripts.experiments.scenarios import paper_case
from bringup_scripts.tools import analyze
from sm_bag.cli import info, recover
from sm_bag_transport import replay

pytestmark = pytest.mark.graph   # every test damages a bag recorded from a graph run

TOOLS = {'sm_analyze': analyze.main, 'sm_bag_recover': recover.main, 'sm_replay': replay.main}


@pytest.fixture(scope='module')
def run_bag(tmp_path_factory, module_ros_domain):
    """A short regular-case-1 run (160 samples, 250 kB in a few chunks) recorded by the graph engine."""
    out = tmp_path_factory.mktemp('graph')
    config = dataclasses.replace(paper_case('regular', 1), lambda_end=0.5)
    _trace, extra = run_graph(config, str(out), domain_id=module_ros_domain)
    path = Path(extra['bag'])
    [mcap_file] = bag.mcap_files(path)
    return path, mcap_file, mcap_file.read_bytes()


def mcap_counts(path):
    """topic -> messages, by mcap's reader (complete file; no CRC involved in counting)."""
    from mcap.reader import make_reader
    counts = {}
    with open(path, 'rb') as f:
        for _schema, channel, _message in make_reader(f).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def rosbags_counts(bag_dir):
    from rosbags.highlevel import AnyReader
    with AnyReader([Path(bag_dir)]) as reader:
        counts = {}
        for connection, _t, _raw in reader.messages():
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
    return counts


def chunk_indexes(data):
    from io import BytesIO
    from mcap.reader import make_reader
    return sorted(make_reader(BytesIO(data)).get_summary().chunk_indexes,
                  key=lambda c: c.chunk_start_offset)


def damaged_copy(run_bag, tmp_path, flips, data=None):
    """A copy of the run's bag directory with bits flipped: {offset: mask}."""
    path, mcap_file, original = run_bag
    copy = tmp_path / 'damaged'
    if copy.exists():
        shutil.rmtree(copy)
    shutil.copytree(path, copy)
    damaged = bytearray(original if data is None else data)
    for offset, mask in flips.items():
        damaged[offset] ^= mask
    (copy / mcap_file.name).write_bytes(bytes(damaged))
    return copy


def run_tool(name, argv, capsys):
    capsys.readouterr()
    code = TOOLS[name](argv)
    out, err = capsys.readouterr()
    return code, out, err


def tool_argv(name, bag_dir, tmp_path):
    if name == 'sm_analyze':
        return [str(bag_dir), '--out', str(tmp_path / 'analysis'), '--no-plots']
    if name == 'sm_bag_recover':
        return [str(bag_dir), '--output', str(tmp_path / 'recovered'), '--force']
    return [str(bag_dir), '--quiet', '--control', 'none']


def chunk_positions(index, rng):
    """Byte offsets covering every field of a chunk record, and some of its records."""
    o = index.chunk_start_offset
    name = len(index.compression)
    fields = [o, o + 1, o + 8,                          # opcode, record length (low, high byte)
              o + 9 + 3, o + 9 + 8 + 5,                 # message_start_time, message_end_time
              o + 9 + 16, o + 9 + 24, o + 9 + 28,       # uncompressed_size, CRC, compression length
              o + 9 + 32 + name]                        # records length
    records = o + 9 + 40 + name
    end = o + index.chunk_length
    return fields + [records, end - 1] + [rng.randrange(records, end) for _ in range(3)]


def test_a_flipped_bit_anywhere_in_a_chunk_is_detected_by_all_three_tools(run_bag, tmp_path, capsys):
    path, _mcap_file, original = run_bag
    indexes = chunk_indexes(original)
    assert len(indexes) >= 4
    rng = random.Random(15)
    cases = 0
    for index in indexes:
        for offset in chunk_positions(index, rng):
            mask = 1 << rng.randrange(8)
            damaged = damaged_copy(run_bag, tmp_path, {offset: mask})
            where = f'chunk at byte {index.chunk_start_offset}'
            for name in TOOLS:
                code, out, err = run_tool(name, tool_argv(name, damaged, tmp_path), capsys)
                context = f'{name}: bit 0x{mask:02x} of byte {offset} ({offset - index.chunk_start_offset} into the chunk)'
                if name == 'sm_bag_recover':
                    # Always written, and it says where the damage was (a lost chunk: one warning line).
                    assert code == 0 and where in out + err and 'no damage found' not in out, context
                    assert len(err.splitlines()) <= 1, (context, err)
                    continue
                lines = err.strip().splitlines()
                assert code != 0 and len(lines) == 1, (context, code, err)
                assert lines[0].startswith(f'{name}: error: ') and where in lines[0], (context, lines)
                assert 'topics in it: /' in lines[0] and '--ignore-crc' in lines[0], (context, lines)
            cases += 1
    assert cases == len(indexes) * 14


def test_flipped_chunk_opcode_keeps_every_message(run_bag, tmp_path, capsys):
    """The issue's two cases: a flipped opcode of a chunk in the middle, and of the first chunk
    (it holds the first Schema and Channel records of the topics)."""
    path, mcap_file, original = run_bag
    expected = mcap_counts(mcap_file)
    indexes = chunk_indexes(original)
    for index in (indexes[len(indexes) // 2], indexes[0]):
        damaged = damaged_copy(run_bag, tmp_path, {index.chunk_start_offset: 0x10})
        out_dir = tmp_path / 'recovered'
        code, out, err = run_tool('sm_bag_recover', [str(damaged), '--output', str(out_dir), '--force'], capsys)
        assert code == 0, err
        assert 'no damage found' not in out
        assert f'chunk at byte {index.chunk_start_offset}: opcode 0x16' in out
        assert rosbags_counts(out_dir) == expected
        assert mcap_counts(bag.mcap_files(out_dir)[0]) == expected


def first_chunk_messages(data, index):
    """topic -> messages in one chunk, and its channel records, read with mcap from the chunk itself."""
    from io import BytesIO
    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Chunk, Message
    from mcap.stream_reader import breakup_chunk
    body = data[index.chunk_start_offset + 9:index.chunk_start_offset + index.chunk_length]
    records = breakup_chunk(Chunk.read(ReadDataStream(BytesIO(body))))
    channels = {r.id: r.topic for r in records if isinstance(r, Channel)}
    return channels, [r.channel_id for r in records if isinstance(r, Message)]


def truncated_counts(data):
    """topic -> messages of a file cut short, by mcap's streaming reader."""
    from io import BytesIO
    from mcap.reader import NonSeekingReader
    counts = {}
    try:
        for _s, channel, _m in NonSeekingReader(BytesIO(data)).iter_messages(log_time_order=False):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    except Exception:   # the end of the cut file
        pass
    return counts


def test_a_lost_first_chunk_leaves_its_channels_to_the_summary_or_metadata_yaml(run_bag, tmp_path, capsys):
    path, mcap_file, original = run_bag
    indexes = chunk_indexes(original)
    first = indexes[0]
    channels, messages = first_chunk_messages(original, first)
    assert channels, 'the first chunk holds channel records'
    topics = {c.id: c.topic for c in _summary_channels(original)}
    lost = {}
    for channel_id in messages:
        lost[topics[channel_id]] = lost.get(topics[channel_id], 0) + 1

    def less_lost(counts):
        return {t: n - lost.get(t, 0) for t, n in counts.items() if n - lost.get(t, 0)}

    last_byte = first.chunk_start_offset + first.chunk_length - 1      # in a message: CRC fails
    damaged = damaged_copy(run_bag, tmp_path, {last_byte: 0x01})
    out_dir = tmp_path / 'recovered'
    code, out, err = run_tool('sm_bag_recover', [str(damaged), '--output', str(out_dir)], capsys)
    assert code == 0 and err.startswith('sm_bag_recover: warning: ') and len(err.splitlines()) == 1
    assert f'chunk at byte {first.chunk_start_offset}: CRC mismatch' in out and f'byte {first.chunk_start_offset}' in err
    # Every topic is there (its channel from the summary), less the lost chunk's messages.
    assert rosbags_counts(out_dir) == less_lost(mcap_counts(mcap_file))

    # The file cut before its last chunk (a crash: no summary), metadata.yaml beside it: a
    # channel whose only record was in the lost chunk is matched to metadata.yaml's topic.
    cut = original[:indexes[-1].chunk_start_offset]
    truncated = bytearray(cut)
    truncated[last_byte] ^= 0x01
    damaged = damaged_copy(run_bag, tmp_path, {}, data=bytes(truncated))
    code, out, err = run_tool('sm_bag_recover', [str(damaged), '--output', str(out_dir), '--force',
                                                 '--ignore-crc'], capsys)
    assert code == 0, err
    assert rosbags_counts(out_dir) == less_lost(truncated_counts(cut))
    orphans = {topics[c] for c in set(messages) | set(channels) if c in channels}
    assert any(f'the channel record of {t} is lost' in out for t in orphans), out


def _summary_channels(data):
    from io import BytesIO
    from mcap.reader import make_reader
    return make_reader(BytesIO(data)).get_summary().channels.values()


def test_a_garbage_metadata_yaml_recovers_from_the_mcap(run_bag, tmp_path, capsys):
    path, mcap_file, _original = run_bag
    damaged = damaged_copy(run_bag, tmp_path, {})
    (damaged / 'metadata.yaml').write_text('rosbag2_bagfile_information: [unclosed\n\x00')
    out_dir = tmp_path / 'recovered'
    code, out, err = run_tool('sm_bag_recover', [str(damaged), '--output', str(out_dir)], capsys)
    assert code == 0, err
    assert 'metadata.yaml is unreadable' in out and 'recovering from the .mcap files' in out
    assert rosbags_counts(out_dir) == mcap_counts(mcap_file)


def _child_env(domain_id):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return env


def clock_byte(data, index):
    """File offset of the top byte of the first /clock message's nanosec in an uncompressed
    chunk: a flipped bit there changes a value, the message still decodes."""
    topics = {c.id: c.topic for c in _summary_channels(data)}
    records = index.chunk_start_offset + 9 + 40 + len(index.compression)
    pos, end = records, index.chunk_start_offset + index.chunk_length
    while pos < end:
        opcode, length = struct.unpack_from('<BQ', data, pos)
        if opcode == 0x05 and topics[struct.unpack_from('<H', data, pos + 9)[0]] == '/clock':
            return pos + 9 + length - 1
        pos += 9 + length
    return None


def test_the_commands_refuse_a_damaged_bag_in_one_line_and_ignore_crc_proceeds(run_bag, tmp_path, module_ros_domain):
    path, _mcap_file, original = run_bag
    index = next(i for i in chunk_indexes(original)[1:] if clock_byte(original, i) is not None)
    damaged = damaged_copy(run_bag, tmp_path, {clock_byte(original, index): 0x01})
    for name, code in (('sm_analyze', 1), ('sm_replay', 2)):   # sm_bag_recover: test_recover_* below
        p = subprocess.run([name] + tool_argv(name, damaged, tmp_path), capture_output=True, text=True,
                           env=_child_env(module_ros_domain), timeout=60)
        assert p.returncode == code and len(p.stderr.splitlines()) == 1, (name, p.stderr)
        assert p.stderr.startswith(f'{name}: error: ') and f'chunk at byte {index.chunk_start_offset}: CRC mismatch' in p.stderr
    for name in TOOLS:
        argv = tool_argv(name, damaged, tmp_path) + ['--ignore-crc']
        if name == 'sm_replay':
            argv += ['--rate', '10']
        p = subprocess.run([name] + argv, capture_output=True, text=True, env=_child_env(module_ros_domain), timeout=60)
        assert p.returncode == 0, (name, p.stderr)
        warnings = [line for line in p.stderr.splitlines() if 'warning:' in line]
        assert len(warnings) == 1 and warnings[0].startswith(f'{name}: warning: '), (name, p.stderr)


def rewritten_with_split_samples(run_bag, tmp_path, every=10):
    """The run's bag rewritten with each sample's messages (same header stamp) in topic-name order
    (/controller_state first: the recorder's receive order across topics varies), the chunk closed right after the
    /controller_state of every ``every``-th sample. Returns the file's bytes and the file sizes
    at those flushes: a recorder killed there leaves that sample split."""
    path, _mcap_file, _original = run_bag
    source_info = bag.bag_info(path)
    writer = bag.BagWriter(tmp_path / 'split', fsync=False)
    for name, values in bag.iter_metadata(path):
        if name != 'rosbag2':
            writer.add_metadata(name, values)
    for name, t in source_info.topics.items():
        writer.add_topic(name, t.type_name, t.offered_qos_profiles, t.type_hash, t.definition,
                         t.schema_encoding)
    def sample_order(m):
        header = getattr(m.msg, 'header', None)
        stamp = m.log_time_ns if header is None else header.stamp.sec * 10**9 + header.stamp.nanosec
        return stamp, m.topic

    cuts, states = [], 0
    for m in sorted(bag.read(path, order='file'), key=sample_order):
        writer.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
        if m.topic == '/controller_state':
            states += 1
            if states % every == 0:
                writer.flush()
                cuts.append(writer.path.stat().st_size)
    file = writer.path
    writer.close()
    return file.read_bytes(), cuts


def test_a_recovered_cut_run_is_analyzed_as_partial(run_bag, tmp_path, capsys):
    """A recorder killed where a sample is split: the recovered bag's run is reported, its
    incomplete last sample dropped and said so in one line, results.json marks it partial."""
    data, cuts = rewritten_with_split_samples(run_bag, tmp_path)
    assert len(cuts) >= 8
    cut_file = tmp_path / 'cut' / 'cut.mcap'
    cut_file.parent.mkdir()
    for n, cut in enumerate(cuts, start=1):
        cut_file.write_bytes(data[:cut])
        bag.recover(cut_file, tmp_path / 'rec', force=True)
        code, _out, err = run_tool('sm_analyze', [str(tmp_path / 'rec'), '--out', str(tmp_path / 'an'),
                                                  '--no-plots'], capsys)
        assert code == 0, err
        notes = [line for line in err.splitlines() if line]
        assert len(notes) == 1 and notes[0].startswith('sm_analyze: note: '), err
        assert f'a partial run of {10 * n - 1} samples' in notes[0] and 'incomplete last sample (1) dropped' in notes[0], notes
        [result] = json.loads((tmp_path / 'an' / 'results.json').read_text())
        assert result['partial'] is True and result['samples'] == 10 * n - 1
    # The whole bag, not recovered: a complete run, not partial.
    (tmp_path / 'whole').mkdir()
    (tmp_path / 'whole' / 'whole.mcap').write_bytes(data)
    code, _out, err = run_tool('sm_analyze', [str(tmp_path / 'whole'), '--out', str(tmp_path / 'an'), '--no-plots'], capsys)
    assert code == 0 and 'note:' not in err
    [result] = json.loads((tmp_path / 'an' / 'results.json').read_text())
    assert result['partial'] is False


ALIAS_BOMB = '\n'.join(['a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x"]'] +
                       [f'a{i}: &a{i} [' + ', '.join([f'*a{i - 1}'] * 9) + ']' for i in range(1, 10)] +
                       ['rosbag2_bagfile_information: *a9', ''])


def test_a_yaml_alias_bomb_is_refused_by_every_tool_with_bounded_work(run_bag, tmp_path, capsys):
    assert len(ALIAS_BOMB) < 1024
    damaged = damaged_copy(run_bag, tmp_path, {})
    (damaged / 'metadata.yaml').write_text(ALIAS_BOMB)
    for name, main in (('sm_analyze', analyze.main), ('sm_replay', replay.main), ('sm_info', info.main)):
        argv = tool_argv(name, damaged, tmp_path) if name != 'sm_info' else [str(damaged)]
        capsys.readouterr()
        code, calls = within_call_budget(main, argv)
        err = capsys.readouterr().err
        assert code != 0 and calls <= CALL_BUDGET, (name, code, calls)
        assert err.count('\n') == 1 and 'alias' in err, (name, err)
    # sm_bag_recover reads the .mcap instead (a garbage metadata.yaml is no reason to lose the data).
    result, calls = within_call_budget(run_tool, 'sm_bag_recover', tool_argv('sm_bag_recover', damaged, tmp_path),
                                       capsys)
    assert calls <= CALL_BUDGET, calls
    code, out, _err = result
    assert code == 0 and 'aliases are not accepted' in out


def chunk_contents(data):
    """[(chunk offset, [(topic, log_time, data)])] by mcap's chunk-level reading of an intact file."""
    from io import BytesIO
    from mcap.reader import SeekingReader
    reader = SeekingReader(BytesIO(data))
    summary = reader.get_summary()
    topics = {c.id: c.topic for c in summary.channels.values()}
    out = []
    from mcap.records import Message
    for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        import mcap.reader as mr
        stream = BytesIO(data)
        stream.seek(index.chunk_start_offset)
        chunk = next(mr.StreamReader(stream, skip_magic=True, emit_chunks=True).records)
        records = mr.breakup_chunk(chunk)
        out.append((index.chunk_start_offset, [(topics[m.channel_id], m.log_time, bytes(m.data))
                                               for m in records if isinstance(m, Message)]))
    return out


def recovered_messages(bag_dir):
    """Counter of (topic, log_time, data) in a bag, by mcap's reader and, the same, by rosbags'."""
    from collections import Counter
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    [file] = bag.mcap_files(bag_dir)
    with open(file, 'rb') as f:
        by_mcap = Counter((c.topic, m.log_time, bytes(m.data)) for _s, c, m in make_reader(f).iter_messages())
    with AnyReader([Path(bag_dir)]) as reader:
        by_rosbags = Counter((c.topic, t, bytes(raw)) for c, t, raw in reader.messages())
    assert by_mcap == by_rosbags
    return by_mcap


def test_recover_a_flipped_bit_in_each_of_10_random_chunks_keeps_every_other_chunk(run_bag, tmp_path,
                                                                                  module_ros_domain):
    """The run's messages rewritten in small chunks; one bit flipped in one random chunk at a time (content, CRC
    field or framing): exit 0, every message of every other chunk present and byte-identical, the chunk named."""
    from collections import Counter
    path, _mcap_file, _original = run_bag
    source = bag.bag_info(path)
    writer = bag.BagWriter(tmp_path / 'small', fsync=False, chunk_size=16_000)
    for name, values in bag.iter_metadata(path):
        if name != 'rosbag2':
            writer.add_metadata(name, values)
    for name, t in source.topics.items():
        writer.add_topic(name, t.type_name, t.offered_qos_profiles, t.type_hash, t.definition, t.schema_encoding)
    for m in bag.read(path, order='file'):
        writer.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
    file = writer.path
    writer.close()
    original = file.read_bytes()
    chunks = chunk_contents(original)
    assert len(chunks) >= 10
    whole = Counter(item for _offset, items in chunks for item in items)
    assert recovered_messages(tmp_path / 'small') == whole
    rng = random.Random(20)
    for offset, items in rng.sample(chunks, 10):
        index = next(i for i in chunk_indexes(original) if i.chunk_start_offset == offset)
        byte = rng.choice(chunk_positions(index, rng))
        damaged = bytearray(original)
        damaged[byte] ^= 1 << rng.randrange(8)
        bag_dir = tmp_path / 'damaged'
        shutil.rmtree(bag_dir, ignore_errors=True)
        shutil.copytree(tmp_path / 'small', bag_dir)
        (bag_dir / file.name).write_bytes(bytes(damaged))
        out_dir = tmp_path / 'recovered'
        p = subprocess.run(['sm_bag_recover', str(bag_dir), '--output', str(out_dir), '--force'], capture_output=True,
                           text=True, env=_child_env(module_ros_domain), timeout=120)
        context = f'byte {byte} ({byte - offset} into the chunk at {offset})'
        assert p.returncode == 0, (context, p.stderr)
        assert f'chunk at byte {offset}' in p.stdout + p.stderr, (context, p.stdout)
        assert len(p.stderr.splitlines()) <= 1, (context, p.stderr)
        got = recovered_messages(out_dir)
        others = whole - Counter(items)
        assert not others - got, (context, sum((others - got).values()))       # every other chunk, byte-identical
        assert not got - whole, context                                      # nothing altered slipped in
        if p.stderr:
            assert p.stderr.startswith('sm_bag_recover: warning: ') and f'byte {offset} (' in p.stderr, p.stderr


def test_recover_keeps_unverified_records_only_when_asked_and_marks_them(run_bag, tmp_path, capsys):
    path, _mcap_file, original = run_bag
    index = chunk_indexes(original)[1]
    crc_field = index.chunk_start_offset + 9 + 24                     # the CRC itself: the data is intact
    damaged = damaged_copy(run_bag, tmp_path, {crc_field: 0x01})
    out_dir = tmp_path / 'recovered'
    code, _out, err = run_tool('sm_bag_recover', [str(damaged), '--output', str(out_dir), '--force'], capsys)
    assert code == 0 and 'messages lost' in err and '--keep-unverified' in err
    without = sum(rosbags_counts(out_dir).values())
    code, out, err = run_tool('sm_bag_recover', [str(damaged), '--output', str(out_dir), '--force',
                                                 '--keep-unverified'], capsys)
    assert code == 0 and 'kept unverified' in err
    assert rosbags_counts(out_dir) == rosbags_counts(path) and sum(rosbags_counts(out_dir).values()) > without
    meta = dict(bag.iter_metadata(out_dir))['sm_bag_recover']
    assert f'chunk at byte {index.chunk_start_offset}' in meta['unverified']


#: The work a refusal may cost, in Python function calls (the same count on any machine; a time limit
#: would fail a slow machine and pass a fast one that expands a little). Expanding the bomb is 9 ** 10
#: (3.5e9) nodes, far beyond; reading the bag and printing one line is well below.
CALL_BUDGET = 1_000_000


def within_call_budget(function, *args):
    """``(function(*args), calls)``; the profiler stops the call as soon as it makes more than CALL_BUDGET
    Python calls (then ``calls`` says so), so a tool that expands the bomb fails at once instead of hanging."""
    import sys
    calls = 0

    def count(_frame, event, _arg):
        nonlocal calls
        if event == 'call':
            calls += 1
            if calls > CALL_BUDGET:
                sys.setprofile(None)
                raise MemoryError(f'more than {CALL_BUDGET} Python calls: the aliases are being expanded')
    sys.setprofile(count)
    try:
        return function(*args), calls
    except MemoryError:
        if calls <= CALL_BUDGET:
            raise
        return None, calls
    finally:
        sys.setprofile(None)
