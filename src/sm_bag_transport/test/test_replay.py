"""sm_replay's pure parts: arguments, remaps, the publisher QoS from offered_qos_profiles, topic
selection, the schedule and playback clock, keys, progress, and its message source on real MCAP
files."""

import os
from pathlib import Path

import pytest

import sm_bag as bag
from sm_bag_transport import control_input, options, playback_clock, playback_source, replay

NS = 1_000_000_000


# ----------------------------------------------------------------------------- arguments ----

def test_defaults():
    args = options.parse_args(['some_bag'])
    assert args.bag == 'some_bag'
    assert args.rate == 1.0 and not args.loop and args.start_offset == 0.0 and args.clock is None
    assert args.topics is None and args.exclude == [] and args.remap == []
    assert args.order == 'log' and args.control == 'auto' and not args.start_paused
    assert args.wait_for_subscribers == 0 and not args.wait_acked and args.wait_reply is None
    assert args.timeout == options.DEFAULT_TIMEOUT
    assert (args.qos_reliability, args.qos_durability, args.qos_history, args.qos_depth) == (None,) * 4


def test_options_parse():
    args = options.parse_args([
        'b', '--rate', '2.5', '--loop', '--start-offset', '1.5', '--clock', '--topics', 'a', '/b',
        '--exclude', '/c', '--exclude', '/d.*', '--remap', 'a:=/x', '--remap', '/b:=y',
        '--qos-reliability', 'best_effort', '--qos-durability', 'transient_local', '--qos-depth', '5',
        '--wait-for-subscribers', '2', '--wait-acked', '--wait-reply', 'q:/r', '--timeout', '3',
        '--order', 'publish', '--control', 'none', '--quiet'])
    assert args.rate == 2.5 and args.loop and args.start_offset == 1.5
    assert args.clock == options.DEFAULT_CLOCK_HZ
    assert args.topics == ['/a', '/b']
    assert args.exclude == ['/c', '/d.*']
    assert args.remap == [('/a', '/x'), ('/b', '/y')]
    assert (args.qos_reliability, args.qos_durability, args.qos_depth) == ('best_effort', 'transient_local', 5)
    assert args.wait_for_subscribers == 2 and args.wait_acked and args.wait_reply == ('/q', '/r')
    assert args.timeout == 3.0 and args.order == 'publish' and args.control == 'none' and args.quiet
    assert options.parse_args(['b', '--clock', '10']).clock == 10.0


@pytest.mark.parametrize('argv', [
    [], ['b', '--rate', '0'], ['b', '--rate', '-1'], ['b', '--rate', 'fast'], ['b', '--start-offset', '-1'],
    ['b', '--clock', '0'], ['b', '--remap', 'a=b'], ['b', '--remap', ':=b'], ['b', '--qos-depth', '0'],
    ['b', '--qos-reliability', 'maybe'], ['b', '--wait-reply', 'only'], ['b', '--order', 'random'],
    ['b', '--wait-for-subscribers', '-2'], ['b', '--topics', '/'],
])
def test_bad_arguments_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        options.parse_args(argv)
    assert exc.value.code == 2
    assert 'error:' in capsys.readouterr().err


def test_remap_and_topic_names():
    assert options.parse_remap('joint_states:=robot/joint_states') == ('/joint_states', '/robot/joint_states')
    assert options.parse_remap('/a:=/b') == ('/a', '/b')
    assert options.normalize_topic(' x ') == '/x'
    assert options.parse_wait_reply('/joint_speed_saturated:path_speed') == ('/joint_speed_saturated', '/path_speed')
    for bad in ('a:=', 'a', ':=b'):
        with pytest.raises(Exception):
            options.parse_remap(bad)


# --------------------------------------------------------------------------------- QoS ------

def test_qos_from_our_recorder_yaml_with_the_discovery_trap():
    # What sm_record writes for a discovered publisher: history unknown, depth 0.
    offered = bag.qos_profiles_yaml([{
        'history': 'unknown', 'depth': 0, 'reliability': 'reliable', 'durability': 'volatile',
        'deadline': bag.DURATION_INFINITE_NS, 'lifespan': bag.DURATION_INFINITE_NS, 'liveliness': 'automatic',
        'liveliness_lease_duration': bag.DURATION_INFINITE_NS, 'avoid_ros_namespace_conventions': False}])
    qos = bag.playback_qos(bag.parse_qos_profiles(offered), default_depth=options.DEFAULT_DEPTH)
    assert qos == bag.PlaybackQos('keep_last', options.DEFAULT_DEPTH, 'reliable', 'volatile')
    profile = playback_source.rclpy_qos(qos)     # rclpy accepts it (it would reject history unknown / depth 0)
    assert profile.depth == options.DEFAULT_DEPTH


def test_qos_from_rosbags_v8_and_v9():
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
    from rosbags.rosbag2.metadata import dump_qos_v8, dump_qos_v9
    import yaml
    zero = QosTime(0, 0)
    offers = [Qos(QosHistory.KEEP_LAST, 7, QosReliability.BEST_EFFORT, QosDurability.TRANSIENT_LOCAL,
                  zero, zero, QosLiveliness.AUTOMATIC, zero, False)]
    v8 = dump_qos_v8(offers)                       # integers
    v9 = yaml.safe_dump(dump_qos_v9(offers))       # names
    assert 'best_effort' not in v8 and 'best_effort' in v9
    for text in (v8, v9):
        assert bag.playback_qos(bag.parse_qos_profiles(text)) == \
            bag.PlaybackQos('keep_last', 7, 'best_effort', 'transient_local')


def test_qos_disagreeing_offers_overrides_and_keep_all():
    offers = [{'history': 'keep_last', 'depth': 5, 'reliability': 'reliable', 'durability': 'transient_local'},
              {'history': 'keep_last', 'depth': 20, 'reliability': 'best_effort', 'durability': 'volatile'}]
    assert bag.playback_qos(offers) == bag.PlaybackQos('keep_last', 20, 'reliable', 'volatile')
    assert bag.playback_qos(offers, reliability='best_effort', durability='transient_local', depth=3) == \
        bag.PlaybackQos('keep_last', 3, 'best_effort', 'transient_local')
    keep_all = [{'history': 'keep_all', 'depth': 0, 'reliability': 'system_default', 'durability': 'unknown'}]
    assert bag.playback_qos(keep_all, default_depth=7) == bag.PlaybackQos('keep_all', 7, 'reliable', 'volatile')
    assert bag.playback_qos([]) == bag.PlaybackQos('keep_last', options.DEFAULT_DEPTH, 'reliable', 'volatile')
    assert bag.playback_qos(keep_all, history='keep_last').history == 'keep_last'


def test_parse_offered_qos_rejects_garbage():
    assert bag.parse_qos_profiles('') == []
    assert bag.parse_qos_profiles(None) == []
    for bad in ('{a: [', 'just text', '- 1\n- 2', '- {reliability: 9}'):
        with pytest.raises(bag.QosError):
            bag.parse_qos_profiles(bad)


def test_concrete_policy_names():
    from sm_bag.qos import concrete_policy
    assert concrete_policy('reliability', 1) == 'reliable'
    assert concrete_policy('reliability', '2') == 'best_effort'
    assert concrete_policy('durability', 'TRANSIENT_LOCAL') == 'transient_local'
    assert concrete_policy('history', 'unknown') is None
    assert concrete_policy('reliability', 'best_available') is None
    assert concrete_policy('reliability', True) is None


# ---------------------------------------------------------------------- topic selection ------

TOPICS = ['/clock', '/joint_states', '/joint_speed_desired', '/joint_speed_saturated', '/path_speed']


def test_select_all_and_topics():
    sel = playback_source.select_topics(TOPICS)
    assert list(sel.outputs) == TOPICS and sel.excluded == []
    sel = playback_source.select_topics(TOPICS, ['/path_speed', '/joint_states'])
    assert list(sel.outputs) == ['/joint_states', '/path_speed']   # bag order


def test_select_exclude_names_and_regex():
    sel = playback_source.select_topics(TOPICS, exclude=['/clock', '/joint_speed_.*'])
    assert list(sel.outputs) == ['/joint_states', '/path_speed']
    sel = playback_source.select_topics(TOPICS, exclude=['path_speed'])   # a name without the leading /
    assert '/path_speed' not in sel.outputs
    sel = playback_source.select_topics(TOPICS, exclude=['/joint'])       # whole-name match only
    assert list(sel.outputs) == TOPICS
    assert any("matches no selected topic" in n for n in sel.notes)
    with pytest.raises(options.ReplayError, match='regular expression'):
        playback_source.select_topics(TOPICS, exclude=['/a('])


def test_select_remap_and_errors():
    sel = playback_source.select_topics(TOPICS, remaps=[('/path_speed', '/robot/path_speed')])
    assert sel.outputs['/path_speed'] == '/robot/path_speed'
    with pytest.raises(options.ReplayError, match='not in the bag: /nope'):
        playback_source.select_topics(TOPICS, ['/nope'])
    with pytest.raises(options.ReplayError, match='not in the bag'):
        playback_source.select_topics(TOPICS, remaps=[('/nope', '/x')])
    with pytest.raises(options.ReplayError, match='both be published as /path_speed'):
        playback_source.select_topics(TOPICS, remaps=[('/joint_states', '/path_speed')])
    with pytest.raises(options.ReplayError, match='every topic is excluded'):
        playback_source.select_topics(TOPICS, exclude=['.*'])


def test_select_clock_replaces_the_bags_clock():
    sel = playback_source.select_topics(TOPICS, clock=True)
    assert '/clock' not in sel.outputs and sel.excluded == ['/clock']
    with pytest.raises(options.ReplayError, match='--clock'):
        playback_source.select_topics(TOPICS, clock=True, remaps=[('/path_speed', '/clock')])


# ------------------------------------------------------------------- schedule and clock ------

def test_schedule():
    times = [10 * NS, 10 * NS + NS // 2, 12 * NS]
    assert playback_clock.schedule(times, 1.0, 10 * NS) == [0.0, 0.5, 2.0]
    assert playback_clock.schedule(times, 2.0, 10 * NS) == [0.0, 0.25, 1.0]
    assert playback_clock.schedule(times, 0.5, 11 * NS) == [-2.0, -1.0, 2.0]


def test_playback_clock_matches_the_schedule():
    clock = playback_clock.PlaybackClock(10 * NS, 2.0, wall=100.0)
    times = [10 * NS, 11 * NS, 13 * NS]
    assert [clock.due(t) - 100.0 for t in times] == playback_clock.schedule(times, 2.0, 10 * NS)
    assert clock.bag_time(100.5) == 11 * NS


def test_playback_clock_pause_step_hold_resume():
    clock = playback_clock.PlaybackClock(0, 1.0, wall=0.0)
    clock.pause(2.0)
    assert clock.paused and clock.bag_time(5.0) == 2 * NS and clock.due(3 * NS) == float('inf')
    clock.jump(4 * NS, 6.0)             # a step to the message at 4 s
    assert clock.bag_time(100.0) == 4 * NS
    clock.resume(10.0)
    assert clock.bag_time(11.0) == 5 * NS and clock.due(6 * NS) == 12.0
    clock.hold(11.0)                     # a flow-control wait from 11 to 14
    clock.toggle(12.0)                   # the user pauses meanwhile ...
    clock.release(14.0)
    assert clock.frozen and clock.bag_time(20.0) == 5 * NS   # ... so it stays paused
    clock.toggle(20.0)
    assert not clock.frozen and clock.bag_time(21.0) == 6 * NS


def test_keys_and_progress():
    assert playback_clock.parse_keys(b' s\nxSq') == [playback_clock.TOGGLE, playback_clock.STEP, playback_clock.TOGGLE, playback_clock.STEP, playback_clock.QUIT]
    text = playback_clock.progress_text('playing', 11 * NS, 10 * NS, 14 * NS, 5, 9, 2.0, loop=1)
    assert '[playing]' in text and '1.000 / 4.000 s' in text and '25.0 %' in text
    assert 'msgs 5 / 9' in text and 'rate 2x' in text and 'loop 2' in text
    assert 'bag time' in playback_clock.progress_text('paused', 0, 0, None, 0, None, 1.0)


def test_control_from_a_fifo(tmp_path):
    fifo = tmp_path / 'keys'
    os.mkfifo(fifo)
    control = control_input.ControlInput(str(fifo))
    try:
        assert control.read() == []
        writer = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
        os.write(writer, b's ')
        os.close(writer)                 # a writer leaving is not the end of the controls
        assert control.read() == [playback_clock.STEP, playback_clock.TOGGLE]
        writer = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
        os.write(writer, b'q')
        os.close(writer)
        assert control.read() == [playback_clock.QUIT]
    finally:
        control.close()
    assert control_input.ControlInput('none').fd is None
    with pytest.raises(options.ReplayError, match='not a FIFO'):
        control_input.ControlInput(str(tmp_path))
    with pytest.raises(options.ReplayError):
        control_input.ControlInput(str(tmp_path / 'missing'))


# --------------------------------------------------------------------------- real files ------

def write_bag(path):
    """/x and /y (std_msgs/String): log time order differs from publish time order on purpose."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    with bag.BagWriter(path) as writer:
        writer.add_topic('/x', 'std_msgs/msg/String', '')
        writer.add_topic('/y', 'std_msgs/msg/String', bag.qos_profiles_yaml([
            {'history': 'keep_last', 'depth': 3, 'reliability': 'best_effort', 'durability': 'volatile',
             'deadline': 0, 'lifespan': 0, 'liveliness': 'automatic', 'liveliness_lease_duration': 0,
             'avoid_ros_namespace_conventions': False}]))
        # (topic, text, log time, publish time): y1 was sent before x1 but received after it.
        for topic, text, log, pub in [('/x', 'x0', 10, 1), ('/x', 'x1', 20, 5), ('/y', 'y1', 20, 4),
                                      ('/y', 'y2', 30, 6)]:
            writer.write(topic, serialize_message(String(data=text)), log * NS, pub * NS)
    return path


def decode(messages):
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import String
    return [(m.topic, deserialize_message(m.data, String).data, m.time_ns // NS) for m in messages]


def test_open_bag_and_sources(tmp_path):
    path = write_bag(tmp_path / 'b')
    for target in (path, next(Path(path).glob('*.mcap'))):
        info = bag.bag_info(target)
        assert list(info.topics) == ['/x', '/y']
        assert info.topics['/x'].type_name == 'std_msgs/msg/String' and info.topics['/x'].message_count == 2
        assert info.topics['/y'].offers[0]['depth'] == 3
        assert (info.start_ns, info.end_ns) == (10 * NS, 30 * NS)
        log = playback_source.MessageSource(info, ['/x', '/y'], 'log')
        assert decode(log.iter()) == [('/x', 'x0', 10), ('/x', 'x1', 20), ('/y', 'y1', 20), ('/y', 'y2', 30)]
        assert decode(log.iter(10 * NS)) == [('/x', 'x1', 20), ('/y', 'y1', 20), ('/y', 'y2', 30)]
        publish = playback_source.MessageSource(info, ['/x', '/y'], 'publish')
        assert (publish.start_ns, publish.end_ns) == (1 * NS, 6 * NS)
        assert decode(publish.iter()) == [('/x', 'x0', 1), ('/y', 'y1', 4), ('/x', 'x1', 5), ('/y', 'y2', 6)]
        assert decode(publish.iter(4 * NS)) == [('/x', 'x1', 5), ('/y', 'y2', 6)]
        assert decode(playback_source.MessageSource(info, ['/y']).iter()) == [('/y', 'y1', 20), ('/y', 'y2', 30)]


def test_check_types(tmp_path):
    info = bag.bag_info(write_bag(tmp_path / 'b'))
    playback_source.check_types(info, ['/x', '/y'])
    broken = info._replace(topics=dict(info.topics, **{
        '/x': info.topics['/x']._replace(type_name='no_such_msgs/msg/Thing'),
        '/y': info.topics['/y']._replace(message_encoding='json')}))
    with pytest.raises(options.ReplayError) as exc:
        playback_source.check_types(broken, ['/x', '/y'])
    assert '2 topic(s)' in str(exc.value)
    assert '/x (no_such_msgs/msg/Thing)' in str(exc.value) and "/y: message encoding 'json'" in str(exc.value)


def test_bag_info_errors(tmp_path):
    with pytest.raises(bag.BagError, match='does not exist'):
        bag.bag_info(tmp_path / 'missing')
    text = tmp_path / 'x.mcap'
    text.write_text('hello')
    with pytest.raises(bag.BagError, match='not an MCAP'):
        bag.bag_info(text)


def test_a_recorded_qos_that_is_not_rosbag2s_is_bad_input(tmp_path, capsys):
    from mcap.writer import Writer
    path = tmp_path / 'bad_qos.mcap'
    with open(path, 'wb') as f:
        w = Writer(f)
        w.start(profile='ros2', library='test')
        schema = w.register_schema('std_msgs/msg/Float64', 'ros2msg', b'float64 data')
        channel = w.register_channel('/x', 'cdr', schema, {'offered_qos_profiles': '- {reliability: 9}'})
        w.add_message(channel, 1, bytes(12), 1)
        w.finish()
    assert replay.main([str(path), '--control', 'none']) == options.EXIT_USAGE
    err = capsys.readouterr().err
    assert err.startswith('sm_replay: error: topic /x: ') and 'reliability' in err
