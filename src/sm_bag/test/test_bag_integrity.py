"""Damaged bags are never read as intact: chunk CRCs are checked; YAML that could hang a tool is refused at once."""

import struct
import time

import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64

import sm_bag as bag


def float_bag(bag_dir, n=200):
    writer = bag.BagWriter(bag_dir, chunk_size=1024, fsync=False)
    writer.add_topic('/path_speed', 'std_msgs/msg/Float64', bag.qos_profiles_yaml([]))
    for i in range(n):
        writer.write('/path_speed', serialize_message(Float64(data=1.0 + i)), 10**9 + i * 10**6, 10**9 + i * 10**6)
    writer.close()
    return bag_dir


def mcap_file(bag_dir):
    [path] = bag.mcap_files(bag_dir)
    return path


def test_a_flipped_bit_in_a_chunk_is_an_error_not_an_altered_message(tmp_path):
    bag_dir = float_bag(tmp_path / 'bag')
    path = mcap_file(bag_dir)
    data = bytearray(path.read_bytes())
    # The sign bit of a recorded double: 1.0 + i as little-endian float64 inside a chunk.
    value = struct.pack('<d', 1.0 + 100)
    at = bytes(data).index(value)
    data[at + 7] ^= 0x80
    path.write_bytes(bytes(data))
    with pytest.raises(bag.BagError, match='(?i)crc'):
        list(bag.read(bag_dir))


def test_an_intact_bag_reads_whole(tmp_path):
    bag_dir = float_bag(tmp_path / 'bag')
    assert [m.msg.data for m in bag.read(bag_dir)] == [1.0 + i for i in range(200)]


def test_a_yaml_alias_bomb_is_refused_at_once(tmp_path):
    bag_dir = float_bag(tmp_path / 'bag')
    lines = ['a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    lines += [f'a{i}: &a{i} [' + ', '.join([f'*a{i - 1}'] * 9) + ']' for i in range(1, 10)]
    (bag_dir / 'metadata.yaml').write_text('\n'.join(lines) + '\nrosbag2_bagfile_information: *a9\n')
    start = time.monotonic()
    with pytest.raises(bag.BagError, match='alias'):
        list(bag.read(bag_dir))
    assert time.monotonic() - start < 1.0


def test_oversized_yaml_is_refused(tmp_path):
    bag_dir = float_bag(tmp_path / 'bag')
    (bag_dir / 'metadata.yaml').write_text('rosbag2_bagfile_information:\n  x: "' + 'y' * (2 << 20) + '"\n')
    with pytest.raises(bag.BagError, match='more than'):
        list(bag.read(bag_dir))


def chunk_offsets(data):
    """Offsets of the chunk records of an intact file, walking its records."""
    offsets, pos = [], 8
    while pos < len(data) - 8:
        opcode, length = struct.unpack_from('<BQ', data, pos)
        if opcode == 0x06:
            offsets.append(pos)
        if opcode == 0x02:
            break
        pos += 9 + length
    return offsets


def run_metadata_bag(bag_dir):
    writer = bag.BagWriter(bag_dir, chunk_size=1024, fsync=False)
    writer.add_metadata('sm_speed_supervisor.run', {'config': '{"a_f": 10.0}'})
    writer.add_topic('/path_speed', 'std_msgs/msg/Float64', bag.qos_profiles_yaml([]))
    for i in range(200):
        writer.write('/path_speed', serialize_message(Float64(data=1.0 + i)), 10**9 + i * 10**6, 10**9 + i * 10**6)
    writer.close()
    return bag_dir


def test_a_damaged_record_outside_the_chunks_is_found_by_the_data_section_crc(tmp_path):
    bag_dir = run_metadata_bag(tmp_path / 'bag')
    assert bag.check_integrity(bag_dir) == []
    path = mcap_file(bag_dir)
    data = bytearray(path.read_bytes())
    data[bytes(data).index(b'10.0')] ^= 0x02        # a_f 10.0 -> 30.0: valid JSON, another run
    path.write_bytes(bytes(data))
    [problem] = bag.check_integrity(bag_dir)
    assert 'data section: CRC mismatch' in problem.what and not problem.lost


def test_a_damaged_summary_is_found_by_the_summary_crc(tmp_path):
    bag_dir = float_bag(tmp_path / 'bag')
    path = mcap_file(bag_dir)
    data = bytearray(path.read_bytes())
    at = bytes(data).rindex(b'/path_speed')         # the summary's channel record: the topic name
    data[at + 1] ^= 0x01
    path.write_bytes(bytes(data))
    problems = bag.check_integrity(bag_dir)
    assert any('summary section' in p.what and 'CRC mismatch' in p.what for p in problems)


def test_a_crash_tail_is_not_corruption_but_a_bad_chunk_before_intact_ones_is(tmp_path):
    bag_dir = float_bag(tmp_path / 'bag')
    data = mcap_file(bag_dir).read_bytes()
    offsets = chunk_offsets(data)
    assert len(offsets) >= 4
    cut = tmp_path / 'cut.mcap'
    # The last chunk before the cut damaged (a power loss): what a crash leaves.
    torn = bytearray(data[:offsets[3]])
    torn[offsets[2] + 60] ^= 0x01
    cut.write_bytes(bytes(torn))
    report = bag.ScanReport(cut)
    list(bag.scan_mcap(cut, report))
    assert report.problems and not report.corrupt
    # A middle chunk damaged, intact chunks after it: corruption, its offset named.
    torn = bytearray(data[:offsets[3]])
    torn[offsets[1] + 60] ^= 0x01
    cut.write_bytes(bytes(torn))
    report = bag.ScanReport(cut)
    list(bag.scan_mcap(cut, report))
    [bad] = report.corrupt
    assert bad.offset == offsets[1] and bad.lost and 'CRC mismatch' in bad.what


def test_a_damaged_length_field_steps_over_to_the_next_intact_chunk(tmp_path):
    """The record after a chunk (a message index) gets a length past the file end: the scan goes
    on at the next chunk, and only that record's bytes are stepped over."""
    bag_dir = float_bag(tmp_path / 'bag')
    data = bytearray(mcap_file(bag_dir).read_bytes())
    offsets = chunk_offsets(bytes(data))
    length, = struct.unpack_from('<Q', data, offsets[1] + 1)
    index_at = offsets[1] + 9 + length                  # the message index after chunk 1
    assert data[index_at] == 0x07
    data[index_at + 8] ^= 0x40
    truncated = tmp_path / 'x.mcap'
    truncated.write_bytes(bytes(data[:offsets[-1]]))    # no summary to lean on
    report = bag.ScanReport(truncated)
    values = [m.msg.data for m in bag.read(truncated, allow_truncated=True)]
    records = list(bag.scan_mcap(truncated, report))
    assert any(f'at byte {index_at}' in p.what and 'stepped over' in p.what for p in report.problems)
    assert values == [1.0 + i for i in range(len(values))] and len(records) > len(values) > 50
