"""What a bag says it holds against what is read from it (``bag.check_counts``), and the shortfall
line of sm_info and sm_bag_recover (sm_analyze's: bringup_scripts' test_bag_faults.py; sm_replay's,
with a real subscriber: test/test_foreign_bags.py).

Bags are written with the real BagWriter (MCAP) and rosbags' writer (sqlite3); their metadata.yaml
is then edited to state other counts, as a bag whose metadata is wrong would.
"""

import pytest
import yaml

import sm_bag as bag
from sm_bag.cli import info as info_cli
from sm_bag.cli import recover as recover_cli

N = 12
FLOAT64 = 'std_msgs/msg/Float64'


def _store():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def _float(store, value):
    return store.serialize_cdr(store.types[FLOAT64](data=value), FLOAT64)


def mcap_bag(path):
    """N Float64 on /a and N // 3 on /b, written by BagWriter (metadata.yaml and summary agree)."""
    store = _store()
    with bag.BagWriter(path, fsync=False) as writer:
        writer.add_topic('/a', FLOAT64, '')
        writer.add_topic('/b', FLOAT64, '')
        for i in range(N):
            writer.write('/a', _float(store, float(i)), 10**9 + i * 10**6, 10**9 + i * 10**6)
            if i % 3 == 0:
                writer.write('/b', _float(store, float(i)), 10**9 + i * 10**6, 10**9 + i * 10**6)
    return path


def sqlite3_bag(path):
    """N Float64 on /a, written by rosbags."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    store = _store()
    with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        conn = writer.add_connection('/a', FLOAT64, typestore=store)
        for i in range(N):
            writer.write(conn, 10**9 + i * 10**6, _float(store, float(i)))
    return path


MAKERS = {'mcap': mcap_bag, 'sqlite3': sqlite3_bag}


def claim(path, topic, count):
    """Make metadata.yaml say ``count`` messages on ``topic``."""
    meta_path = path / 'metadata.yaml'
    meta = yaml.safe_load(meta_path.read_text())
    for entry in meta['rosbag2_bagfile_information']['topics_with_message_count']:
        if entry['topic_metadata']['name'] == topic:
            entry['message_count'] = count
    meta_path.write_text(yaml.safe_dump(meta))


def error_lines(capsys, prog):
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith(f'{prog}: error:')]
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize('kind', list(MAKERS))
def test_a_bag_that_holds_what_it_says_has_no_mismatch(tmp_path, kind):
    path = MAKERS[kind](tmp_path / kind)
    held = bag.count_messages(path)
    assert held['/a'] == N
    check = bag.check_counts(path, held)
    assert check.mismatches == [] and check.unlisted == [] and check.short_line() == ''
    claims = bag.claimed_counts(path)
    assert claims['metadata.yaml']['/a'] == N
    assert ('the MCAP summary statistics' in claims) == (kind == 'mcap')


@pytest.mark.parametrize('kind', list(MAKERS))
def test_metadata_claiming_more_is_a_shortfall_naming_topic_counts_and_storage(tmp_path, kind):
    path = MAKERS[kind](tmp_path / kind)
    claim(path, '/a', N + 5)
    check = bag.check_counts(path, bag.count_messages(path))
    assert [(m.topic, m.claimed, m.held, m.claim) for m in check.short] == [('/a', N + 5, N, 'metadata.yaml')]
    line = check.short_line()
    assert f'/a: {N} messages read, metadata.yaml says {N + 5}' in line and f'({kind} storage)' in line
    assert check.surplus == []


def test_metadata_claiming_fewer_is_a_warning_not_a_shortfall(tmp_path):
    path = mcap_bag(tmp_path / 'b')
    claim(path, '/a', N - 2)
    check = bag.check_counts(path, bag.count_messages(path))
    assert check.short == [] and [m.topic for m in check.surplus] == ['/a']
    (line,) = check.warning_lines()
    assert 'counts are wrong' in line and f'/a: {N} messages read, metadata.yaml says {N - 2}' in line


def test_the_mcap_summary_statistics_are_a_claim_too(tmp_path):
    path = mcap_bag(tmp_path / 'b')
    check = bag.check_counts(path, {'/a': N - 1, '/b': N // 3})
    claims = sorted(m.claim for m in check.short)
    assert claims == ['metadata.yaml', 'the MCAP summary statistics'], check
    assert bag.check_counts(path, {'/a': N - 1, '/b': N // 3}, topics=['/b']).mismatches == []   # only /b asked


@pytest.mark.parametrize('kind', list(MAKERS))
def test_sm_info_prints_the_storage_counts_then_one_error_line(tmp_path, kind, capsys):
    path = MAKERS[kind](tmp_path / kind)
    claim(path, '/a', N + 5)
    assert info_cli.main([str(path)]) == 1
    out = capsys.readouterr()
    assert f'Topic: /a | Type: {FLOAT64} | Count: {N} |' in out.out
    lines = out.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('sm_info: error:'), out.err
    assert f'/a: {N} messages read, metadata.yaml says {N + 5}' in lines[0]
    claim(path, '/a', N)
    assert info_cli.main([str(path)]) == 0
    assert capsys.readouterr().err == ''



@pytest.mark.parametrize('kind', list(MAKERS))
def test_sm_bag_recover_writes_what_is_there_and_reports_the_shortfall(tmp_path, kind, capsys):
    path = MAKERS[kind](tmp_path / kind)
    claim(path, '/a', N + 5)
    out = tmp_path / 'recovered'
    assert recover_cli.main([str(path), '--output', str(out)]) == 1
    line = error_lines(capsys, 'sm_bag_recover')
    assert f'/a: {N} messages read, metadata.yaml says {N + 5}' in line
    assert [m.msg.data for m in bag.read(out, ['/a'])] == [float(i) for i in range(N)]
    assert bag.check_counts(out, bag.count_messages(out)).mismatches == []
    claim(path, '/a', N)
    assert recover_cli.main([str(path), '--output', str(out), '--force']) == 0
    assert 'error' not in capsys.readouterr().err
