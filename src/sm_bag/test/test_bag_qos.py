"""The QoS table of sm_bag.qos: every policy value both ways, in rosbag2's integer
(metadata <= 8) and string (>= 9) forms, checked against rclpy's and rosbags' enums and through
bags written by rosbags and read back by rosbags."""

import itertools

import pytest
import yaml

import sm_bag as bag
from sm_bag import qos

NS = 1_000_000_000


def test_every_policy_value_both_ways():
    for kind, table in qos.POLICY_VALUES.items():
        assert sorted(table) == list(range(len(table)))          # rmw's values, no gap
        assert len(set(table.values())) == len(table)            # one name per value
        for value, name in table.items():
            assert qos.policy_name(kind, value) == name
            assert qos.policy_name(kind, str(value)) == name
            assert qos.policy_name(kind, name) == name
            assert qos.policy_name(kind, name.upper()) == name
            assert qos.policy_value(kind, name) == value
            assert qos.policy_value(kind, value) == value
            assert qos.POLICY_NAMES[kind][name] == value


def test_table_matches_rosbags_and_rclpy_enums():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, ReliabilityPolicy
    from rosbags.interfaces import QosDurability, QosHistory, QosLiveliness, QosReliability

    rosbags_enums = {'history': QosHistory, 'reliability': QosReliability,
                     'durability': QosDurability, 'liveliness': QosLiveliness}
    for kind, enum in rosbags_enums.items():
        assert {m.value: m.name.lower() for m in enum} == qos.POLICY_VALUES[kind], kind
    rclpy_enums = {'history': HistoryPolicy, 'reliability': ReliabilityPolicy,
                   'durability': DurabilityPolicy, 'liveliness': LivelinessPolicy}
    for kind, enum in rclpy_enums.items():
        for member in enum:
            assert qos.policy_name(kind, member) == member.name.lower(), (kind, member)
            assert qos.policy_value(kind, member) == int(member)


@pytest.mark.parametrize('kind, value', [
    ('reliability', 5), ('reliability', -1), ('history', 'sometimes'), ('durability', True),
    ('liveliness', None), ('liveliness', 2.0), ('depth', 1)])
def test_bad_policy_values_raise_qos_error(kind, value):
    with pytest.raises(bag.QosError):
        qos.policy_name(kind, value)


def _profiles():
    """Profiles that together use every value of every policy, and durations 0, odd, infinite."""
    durations = [0, 5 * NS + 7, bag.DURATION_INFINITE_NS]
    n = max(len(t) for t in qos.POLICY_VALUES.values())
    cycles = {kind: itertools.cycle(sorted(table)) for kind, table in qos.POLICY_VALUES.items()}
    out = []
    for i in range(n):
        out.append({
            'history': next(cycles['history']), 'depth': i * 3,
            'reliability': next(cycles['reliability']), 'durability': next(cycles['durability']),
            'deadline': durations[i % 3], 'lifespan': durations[(i + 1) % 3],
            'liveliness': next(cycles['liveliness']),
            'liveliness_lease_duration': durations[(i + 2) % 3],
            'avoid_ros_namespace_conventions': i % 2 == 1})
    return out


def test_profiles_round_trip_in_both_forms():
    profiles = _profiles()
    v9 = bag.qos_profiles_yaml(profiles)
    v8 = bag.qos_profiles_yaml(profiles, version=8)
    loaded9, loaded8 = yaml.safe_load(v9), yaml.safe_load(v8)
    assert all(isinstance(p[k], str) for p in loaded9 for k in qos.POLICIES)
    assert all(isinstance(p[k], int) for p in loaded8 for k in qos.POLICIES)
    for kind in qos.POLICIES:   # every value of every policy is in the texts
        assert {p[kind] for p in loaded9} == set(qos.POLICY_VALUES[kind].values())
        assert {p[kind] for p in loaded8} == set(qos.POLICY_VALUES[kind])
    parsed = bag.parse_qos_profiles(v9)
    assert parsed == bag.parse_qos_profiles(v8) == [bag.qos_dict(p) for p in profiles]
    assert bag.qos_profiles_yaml(parsed) == v9                       # text -> dicts -> same text
    assert bag.qos_profiles_yaml(parsed, version=8) == v8
    assert [list(p) for p in parsed] == [list(qos.PROFILE_KEYS)] * len(parsed)   # rosbag2's order
    for original, back in zip(profiles, parsed):
        for key in qos.DURATIONS:
            assert qos.duration_ns(back[key]) == original[key]
        for kind in qos.POLICIES:
            assert qos.policy_value(kind, back[kind]) == original[kind]


def test_our_texts_read_by_rosbags_and_rosbags_texts_read_by_us():
    from rosbags.rosbag2.metadata import dump_qos_v8, dump_qos_v9, parse_qos

    profiles = _profiles()
    theirs = parse_qos(bag.qos_profiles_yaml(profiles))
    assert parse_qos(bag.qos_profiles_yaml(profiles, version=8)) == theirs
    for ours, their in zip(profiles, theirs):
        assert their.history.value == ours['history'] and their.depth == ours['depth']
        assert their.reliability.value == ours['reliability']
        assert their.durability.value == ours['durability']
        assert their.liveliness.value == ours['liveliness']
        assert their.deadline.sec * NS + their.deadline.nsec == ours['deadline']
        assert their.avoid_ros_namespace_conventions == ours['avoid_ros_namespace_conventions']
    expected = [bag.qos_dict(p) for p in profiles]
    assert bag.parse_qos_profiles(dump_qos_v8(theirs)) == expected
    assert bag.parse_qos_profiles(dump_qos_v9(theirs)) == expected      # an already loaded list
    assert bag.parse_qos_profiles(yaml.safe_dump(dump_qos_v9(theirs))) == expected


def test_rclpy_profile_to_dict():
    from rclpy.duration import Duration
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                           ReliabilityPolicy)
    profile = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         liveliness=LivelinessPolicy.MANUAL_BY_TOPIC,
                         deadline=Duration(seconds=1, nanoseconds=5))
    assert bag.qos_dict(profile) == {
        'history': 'keep_all', 'depth': profile.depth, 'reliability': 'best_effort',
        'durability': 'transient_local', 'deadline': {'sec': 1, 'nsec': 5},
        'lifespan': {'sec': 0, 'nsec': 0}, 'liveliness': 'manual_by_topic',
        'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
        'avoid_ros_namespace_conventions': False}
    assert bag.qos_dict(profile, version=8)['reliability'] == 2


def test_profile_errors():
    good = _profiles()[1]
    with pytest.raises(bag.QosError, match='without depth'):
        bag.qos_dict({k: v for k, v in good.items() if k != 'depth'})
    for key, bad in (('depth', -1), ('depth', 'deep'), ('deadline', {'sec': 1}),
                     ('reliability', 'fast')):
        with pytest.raises(bag.QosError):
            bag.qos_dict(dict(good, **{key: bad}))
        with pytest.raises(bag.QosError):
            bag.parse_qos_profiles(yaml.safe_dump([dict(bag.qos_dict(good), **{key: bad})]))
    # Missing keys stay missing on reading (what they mean is the caller's choice).
    assert bag.parse_qos_profiles('- {reliability: 2, depth: 4}') == \
        [{'depth': 4, 'reliability': 'best_effort'}]


@pytest.mark.parametrize('version', [8, 9])
def test_bags_written_by_rosbags_in_both_forms(tmp_path, version):
    """rosbags writes v8 (integers) or v9 (names); bag_info reads the same offers from both, and
    a bag written here carries offers rosbags reads back as written."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_JAZZY)
    offers = [Qos(QosHistory.KEEP_LAST, 7, QosReliability.BEST_EFFORT,
                  QosDurability.TRANSIENT_LOCAL, QosTime(1, 2), QosTime(0, 0),
                  QosLiveliness.MANUAL_BY_TOPIC, QosTime(3, 4), False),
              Qos(QosHistory.UNKNOWN, 0, QosReliability.BEST_AVAILABLE, QosDurability.UNKNOWN,
                  QosTime(0, 0), QosTime(0, 0), QosLiveliness.SYSTEM_DEFAULT, QosTime(0, 0), True)]
    path = tmp_path / f'rosbags_v{version}'
    with Writer(path, version=version, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/x', 'std_msgs/msg/Float64', typestore=typestore,
                                     offered_qos_profiles=offers)
        msg = typestore.types['std_msgs/msg/Float64'](data=1.5)
        writer.write(conn, 10, typestore.serialize_cdr(msg, 'std_msgs/msg/Float64'))
    got = bag.bag_info(path).topics['/x'].offers
    assert got == [
        {'history': 'keep_last', 'depth': 7, 'reliability': 'best_effort',
         'durability': 'transient_local', 'deadline': {'sec': 1, 'nsec': 2},
         'lifespan': {'sec': 0, 'nsec': 0}, 'liveliness': 'manual_by_topic',
         'liveliness_lease_duration': {'sec': 3, 'nsec': 4},
         'avoid_ros_namespace_conventions': False},
        {'history': 'unknown', 'depth': 0, 'reliability': 'best_available',
         'durability': 'unknown', 'deadline': {'sec': 0, 'nsec': 0},
         'lifespan': {'sec': 0, 'nsec': 0}, 'liveliness': 'system_default',
         'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
         'avoid_ros_namespace_conventions': True}]
    assert bag.playback_qos(got) == bag.PlaybackQos('keep_last', 7, 'best_effort', 'transient_local')

    ours = tmp_path / 'ours'
    with bag.BagWriter(ours, fsync=False) as writer:
        writer.add_topic('/x', 'std_msgs/msg/Float64', bag.qos_profiles_yaml(got, version=version))
    with AnyReader([ours]) as reader:
        assert reader.connections[0].ext.offered_qos_profiles == offers
