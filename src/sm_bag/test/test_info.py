"""Pure parts of sm_info: rosbag2's number and time formats and its info layout."""

import time

import sm_bag as bag
from sm_bag.cli import info as sm_info


def test_file_sizes_and_seconds_as_rosbag2_prints_them():
    assert sm_info.format_file_size(0) == '0 B'
    assert sm_info.format_file_size(1023) == '1023 B'
    assert sm_info.format_file_size(1024) == '1.0 KiB'
    assert sm_info.format_file_size(1536) == '1.5 KiB'
    assert sm_info.format_file_size(5 * 1024 ** 3) == '5.0 GiB'
    assert sm_info.format_seconds(1_000_000_001) == '1.000000001'
    assert sm_info.format_seconds(0) == '0.000000000'


def test_time_point_is_local_time_with_nanoseconds():
    ns = 1_797_321_600_123_456_789
    local = time.localtime(ns // 1_000_000_000)
    text = sm_info.format_time_point(ns)
    assert text.endswith(' (1797321600.123456789)')
    assert text.startswith(time.strftime('%b %e %Y %H:%M:%S', local) + '.123456789')


def _topic(name, type_name, count):
    return bag.TopicInfo(name, type_name, 'cdr', 'ros2msg', '', '', '', count)


def test_layout_sorts_topics_and_counts_services_apart():
    topics = {t.name: t for t in (
        _topic('/z', 'std_msgs/msg/Float64', 3), _topic('/a', 'std_msgs/msg/String', 2),
        _topic('/srv/_service_event', 'example_interfaces/srv/AddTwoInts_Event', 4))}
    info = bag.BagInfo('b', ['b/b_0.mcap', 'b/b_1.mcap'], topics, 1_000_000_000, 3_500_000_000,
                       ros_distro='jazzy')
    text = sm_info.format_info(info, [1024, 1024])
    lines = text.split('\n')
    assert lines[0] == ''
    assert lines[1] == 'Files:             b_0.mcap'
    assert lines[2] == ' ' * 19 + 'b_1.mcap'
    assert 'Bag size:          2.0 KiB' in lines
    assert 'Duration:          2.500000000s' in lines
    assert 'Messages:          5' in lines       # service events are not counted
    i = lines.index('Topic information: Topic: /a | Type: std_msgs/msg/String | Count: 2 | '
                    'Serialization Format: cdr')
    assert lines[i + 1] == ' ' * 19 + 'Topic: /z | Type: std_msgs/msg/Float64 | Count: 3 | ' \
        'Serialization Format: cdr'
    assert lines[i + 2] == 'Service:           1'
    assert lines[i + 3] == ('Service information: Service: /srv | Type: example_interfaces/srv/AddTwoInts | '
                            'Event Count: 4 | Serialization Format: cdr')
