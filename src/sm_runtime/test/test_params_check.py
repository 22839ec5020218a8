"""params_check: ROS argument splitting, params files read as rcl does, node key matching (no rclpy)."""

import pytest

from sm_runtime import params_check as pc
from sm_runtime.params_check import ParamsError


def write(tmp_path, text, name='params.yaml'):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


# split_ros_args ---------------------------------------------------------------------------------

def test_split_collects_files_and_rules_of_every_ros_section():
    ros = pc.split_ros_args(['--ros-args', '--params-file', 'a.yaml', '-p', 'x:=1', '--', 'user',
                             '--ros-args', '--param', 'y:=2', '-r', '__ns:=/n', '--params-file', 'b.yaml'])
    assert ros.params_files == ['a.yaml', 'b.yaml']
    assert ros.param_rules == ['x:=1', 'y:=2']
    assert not ros.wants_help


def test_split_outside_ros_args_takes_nothing():
    ros = pc.split_ros_args(['--params-file', 'a.yaml', '-p', 'x:=1'])
    assert ros.params_files == [] and ros.param_rules == []


@pytest.mark.parametrize('argv', [['--help'], ['-h'], ['--ros-args', '--help'], ['--ros-args', '-p', 'a:=1', '-h'],
                                  ['--ros-args', '-r', 'a:=b', '--', '--help']])
def test_help_anywhere_as_its_own_argument(argv):
    assert pc.split_ros_args(argv).wants_help


def test_help_as_a_flag_value_is_no_help():
    assert not pc.split_ros_args(['--ros-args', '-r', '--help']).wants_help


def test_trailing_flag_without_value_is_left_for_rcl():
    ros = pc.split_ros_args(['--ros-args', '--params-file'])
    assert ros.params_files == []


# read_params_file -----------------------------------------------------------------------------------

def test_entries_with_nested_namespaces_and_dotted_names(tmp_path):
    path = write(tmp_path, 'ur5:\n  sm_speed_supervisor:\n    ros__parameters:\n      a_f: 5.0\n      group:\n'
                           '        x: 1\n/**:\n  ros__parameters:\n    use_sim_time: true\n'
                           '/arm/ctrl:\n  ros__parameters:\n    l: [1, 2]\n    empty: {}\n')
    entries = pc.read_params_file(path)
    assert [(e.key, e.params) for e in entries] == [
        ('/ur5/sm_speed_supervisor', {'a_f': 5.0, 'group.x': 1}),
        ('/**', {'use_sim_time': True}),
        ('/arm/ctrl', {'l': [1, 2], 'empty': {}})]


def test_every_yaml_document_counts_and_empty_ones_are_nothing(tmp_path):
    path = write(tmp_path, 'a:\n  ros__parameters:\n    x: 1\n---\n---\nb:\n  ros__parameters:\n    y: 2\n')
    assert [e.key for e in pc.read_params_file(path)] == ['/a', '/b']
    assert pc.read_params_file(write(tmp_path, '', 'empty.yaml')) == []


@pytest.mark.parametrize('text, expected', [
    ('a: [1,\n', 'not valid YAML'),
    ('- 1\n- 2\n', 'got a list'),
    ('42\n', 'got the value 42'),
    ('node:\n  x: 1\n', 'x under node holds the value 1 outside ros__parameters'),
    ('node: 5\n', 'node holds the value 5 outside ros__parameters'),
    ('node:\n  ros__parameters:\n', 'must be a mapping of parameter names to values, got nothing'),
    ('node:\n  ros__parameters: [1]\n', 'got a list'),
    ('ros__parameters:\n  x: 1\n', 'needs a node name above it'),
    ('node:\n  ros__parameters:\n    x: 1\n  other: 2\n', 'has ros__parameters and also other'),
])
def test_files_rcl_refuses_name_the_file_and_the_problem(tmp_path, text, expected):
    path = write(tmp_path, text)
    with pytest.raises(ParamsError) as err:
        pc.read_params_file(path)
    message = str(err.value)
    assert message.startswith(f'params file {path}: ') and expected in message
    assert '\n' not in message


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(ParamsError, match='No such file or directory'):
        pc.read_params_file(str(tmp_path / 'nope.yaml'))
    with pytest.raises(ParamsError, match='Is a directory'):
        pc.read_params_file(str(tmp_path))
    binary = tmp_path / 'bin.yaml'
    binary.write_bytes(b'\xff\xfe\x00garbage')
    with pytest.raises(ParamsError, match='params file'):
        pc.read_params_file(str(binary))


# parse_param_rule -----------------------------------------------------------------------------------

def test_param_rules():
    rule = pc.parse_param_rule('lambda_dot_d:=2.5')
    assert (rule.key, rule.name, rule.value) == ('/**', 'lambda_dot_d', 2.5)
    rule = pc.parse_param_rule('joint_names:=[a, b]')
    assert rule.value == ['a', 'b']
    rule = pc.parse_param_rule('ur5/sm_speed_supervisor:a_f:=3')
    assert (rule.key, rule.name, rule.value) == ('/ur5/sm_speed_supervisor', 'a_f', 3)


@pytest.mark.parametrize('rule, expected', [('lambda_dot_d', 'NAME:=VALUE'), (':=1', 'NAME:=VALUE'),
                                            ('node::=1', 'NAME:=VALUE'), ('a:=[1,', 'not valid YAML')])
def test_bad_param_rules(rule, expected):
    with pytest.raises(ParamsError, match=expected):
        pc.parse_param_rule(rule)


# key_matches, check_against_node --------------------------------------------------------------------------

@pytest.mark.parametrize('key, fqn, matches', [
    ('sm_speed_supervisor', '/sm_speed_supervisor', True),
    ('/sm_speed_supervisor', '/sm_speed_supervisor', True),
    ('sm_speed_supervisor', '/ur5/sm_speed_supervisor', False),
    ('/ur5/sm_speed_supervisor', '/ur5/sm_speed_supervisor', True),
    ('/**', '/ur5/a/sm_speed_supervisor', True),
    ('/**/sm_speed_supervisor', '/sm_speed_supervisor', True),
    ('/**/sm_speed_supervisor', '/ur5/a/sm_speed_supervisor', True),
    ('/*/sm_speed_supervisor', '/ur5/sm_speed_supervisor', True),
    ('/*/sm_speed_supervisor', '/sm_speed_supervisor', False),
    ('/ur5/*', '/ur5/sm_speed_supervisor', True),
    ('/ur5/*', '/ur5/a/sm_speed_supervisor', False),
    ('/sm_speed_super', '/sm_speed_supervisor', False),
    ('/(bad', '/x', False),
])
def test_key_matches_as_rclpy(key, fqn, matches):
    assert pc.key_matches(key, fqn) is matches


DECLARED = ['a_f', 'lambda_dot_d', 'sample_time', 'use_sim_time']


def entries(key, **params):
    return [pc.NodeEntry(key, params)]


def test_own_key_typo_is_an_error_with_a_suggestion():
    errors, warnings = pc.check_against_node([('f.yaml', entries('/sup', lamda_dot_d=1.0, a_f=2.0))], [],
                                             '/sup', DECLARED)
    assert warnings == []
    assert errors == ["params file f.yaml, key /sup: /sup has no parameter 'lamda_dot_d' (did you mean "
                      "'lambda_dot_d'?)"]


def test_wildcard_with_node_name_is_the_nodes_own_key():
    errors, _ = pc.check_against_node([('f.yaml', entries('/**/sup', zzz=1))], [], '/ns/sup', DECLARED)
    assert errors == ["params file f.yaml, key /**/sup: /ns/sup has no parameter 'zzz'"]


def test_shared_key_unknown_names_only_warn():
    errors, warnings = pc.check_against_node([('f.yaml', entries('/**', use_sim_time=True, other=1))], [],
                                             '/sup', DECLARED)
    assert errors == [] and warnings == ["params file f.yaml, key /**: /sup has no parameter 'other'"]


def test_file_without_the_nodes_key_warns_with_its_keys_and_the_node():
    files = [('f.yaml', entries('/sup', a_f=1.0) + entries('/ctrl', x=1)), ('g.yaml', [])]
    errors, warnings = pc.check_against_node(files, [], '/ur5/sup', DECLARED)
    assert errors == []
    assert warnings == [
        'params file f.yaml has no entry for /ur5/sup (its keys: /sup, /ctrl) (/**/sup matches it in any '
        'namespace): none of its values apply to this node',
        'params file g.yaml has no entry for /ur5/sup (its keys: none): none of its values apply to this node']


def test_param_rules_against_the_node():
    rules = [pc.parse_param_rule(r) for r in ('a_f:=1.0', 'sample_tme:=0.1', 'other:x:=1', 'sup:zz:=1')]
    errors, warnings = pc.check_against_node([], rules, '/sup', DECLARED)
    assert errors == ["-p 'sample_tme:=0.1': /sup has no parameter 'sample_tme' (did you mean 'sample_time'?)",
                      "-p 'sup:zz:=1': /sup has no parameter 'zz'"]
    assert warnings == ["-p 'other:x:=1': /other does not match /sup: not applied"]


def test_rcl_message_on_one_line_without_source_locations():
    text = ("failed to initialize rcl: Couldn't parse params file: '--params-file g.yaml'. Error: Sequences "
            "can only be values and not keys in params. Error at line 1\n, at /project/src/parse.c:841, at "
            "/project/src/rcl/arguments.c:415")
    assert pc.rcl_message(text) == ("Couldn't parse params file: '--params-file g.yaml'. Error: Sequences can "
                                    "only be values and not keys in params. Error at line 1")
