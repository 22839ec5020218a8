"""Which topics sm_record takes: rosbag2's rules for names, regexes, exclusions and hidden topics."""

from sm_bag_transport.record import parse_regex
from sm_bag_transport.recorder import TopicFilter, topic_is_hidden


def test_topic_filter_follows_rosbag2():
    assert topic_is_hidden('/_private') and topic_is_hidden('/ns/_x/y') and not topic_is_hidden('/a_b')
    every = TopicFilter(record_all=True)
    assert every.wants('/a') and not every.wants('/_hidden')
    assert TopicFilter(record_all=True, include_hidden=True).wants('/_hidden')
    some = TopicFilter(regexes=[parse_regex('joint')], excludes=[parse_regex('speed')],
                       exclude_names=['/joint_x'])
    assert some.wants('/robot/joint_states')           # re.search: anywhere in the name
    assert not some.wants('/joint_speed_desired') and not some.wants('/joint_x')
    assert not some.wants('/clock')
    named = TopicFilter(names=['/wanted'], excludes=[parse_regex('.')])
    assert named.wants('/wanted') and not named.wants('/other')   # a named topic is not excluded
    assert not TopicFilter().discovers and named.discovers
