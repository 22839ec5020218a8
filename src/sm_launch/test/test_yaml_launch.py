"""launcher.yaml_launch: the YAML launch format (launch_yaml / launch_ros, Jazzy) read and evaluated without launch.

Every tag, attribute, substitution and condition of the subset, the command line launch_ros builds,
the parameters files, and the one-line errors. The shipped launch files are loaded from the sources.
"""

import glob
import os
import re
import stat
import textwrap

import pytest
import yaml

from sm_launch import jazzy_names
from sm_launch.yaml_launch import (
    SCHEMA, SUBSTITUTIONS, LaunchFileError, Substitution, find_launch_file, load, parse_launch_arguments,
    parse_substitutions)

SRC = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture
def prefix(tmp_path):
    """An install prefix with lib/demo/{talker,listener} and share/demo/{launch,config}."""
    root = tmp_path / 'install'
    for exe in ('talker', 'listener'):
        path = root / 'lib' / 'demo' / exe
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text('#!/bin/sh\n')
        path.chmod(path.stat().st_mode | stat.S_IXUSR)
    (root / 'share' / 'demo' / 'config').mkdir(parents=True)
    (root / 'share' / 'demo' / 'config' / 'talker.yaml').write_text('/**/talker:\n  ros__parameters: {a: 1}\n')
    (root / 'share' / 'demo' / 'launch' / 'sub').mkdir(parents=True)
    return root


def evaluate(tmp_path, prefix, text, arguments=None, environ=None):
    path = tmp_path / 'test.launch.yaml'
    path.write_text(textwrap.dedent(text))

    def package_prefix(pkg):
        if pkg != 'demo':
            raise LookupError(f"package '{pkg}' not found")
        return str(prefix)

    return load(path).evaluate(arguments, environ={} if environ is None else environ,
                               params_dir=str(tmp_path / 'params'), package_prefix=package_prefix,
                               package_share=lambda pkg: os.path.join(package_prefix(pkg), 'share', pkg))


def error_of(tmp_path, prefix, text, arguments=None, environ=None):
    with pytest.raises(LaunchFileError) as info:
        evaluate(tmp_path, prefix, text, arguments, environ)
    message = str(info.value)
    assert '\n' not in message
    return message


def params_of(argv):
    """The params files of a command line, loaded."""
    return [yaml.safe_load(open(argv[i + 1])) for i, word in enumerate(argv) if word == '--params-file']


# --- substitutions ------------------------------------------------------------------------------

def test_substitution_grammar():
    assert parse_substitutions('plain text') == ('plain text',)
    assert parse_substitutions('') == ('',)
    assert parse_substitutions('a$(var b)c') == ('a', Substitution('var', (('b',),)), 'c')
    assert parse_substitutions('$(var x default)') == (Substitution('var', (('x',), ('default',))),)
    # a quoted argument keeps its spaces; '' is an empty argument
    assert parse_substitutions("$(env HOME 'a b')") == (Substitution('env', (('HOME',), ('a b',))),)
    assert parse_substitutions("$(env HOME '')") == (Substitution('env', (('HOME',), ())),)
    # nested, also inside quotes and inside an argument's text
    inner = Substitution('var', (('n',),))
    assert parse_substitutions('$(var x_$(var n))') == (Substitution('var', (('x_', inner),)),)
    assert parse_substitutions('$(equals "$(var n)" b)') == (Substitution('equals', ((inner,), ('b',))),)
    assert parse_substitutions('$(dirname)/x') == (Substitution('dirname', ()), '/x')
    # escapes: \$( is text; $ without ( is text; a backslash takes the next character literally
    assert parse_substitutions(r'cost \$(var x) $5') == ('cost $(var x) $5',)
    assert parse_substitutions(r'$(var a\)b)') == (Substitution('var', (('a)b',),)),)


@pytest.mark.parametrize('text, message', [
    ('$(nope x)', "unknown substitution 'nope', not one of Jazzy's launch"),
    ('$(if-else a b c)', "unknown substitution 'if-else' (Jazzy's launch has 'if')"),
    ('$(find_pkg_share x)', "unknown substitution 'find_pkg_share' (Jazzy's launch has 'find-pkg-share')"),
    ('$(eval 1)', "substitution 'eval' is Jazzy's (launch/launch/substitutions/python_expression.py) but not in"),
    ('$(var)', 'takes 1 to 2 argument'),
    ('$(var a b c)', 'takes 1 to 2 argument'),
    ('$(dirname x)', 'takes 0 argument'),
    ('$(var x', 'expected ")"'),
    ("$(var 'x)", "unterminated '"),
    ('$(var  x)', 'empty substitution argument'),
    ('$(var a(b)', "unexpected '('"),
])
def test_substitution_errors(text, message):
    with pytest.raises(ValueError, match=message.replace('(', r'\(').replace(')', r'\)').replace('$', r'\$')):
        parse_substitutions(text)


def test_var_env_dirname_equals_if(tmp_path, prefix):
    procs = evaluate(tmp_path, prefix, """
        launch:
        - arg: {name: robot, default: arm}
        - arg: {name: enabled, default: 'True'}
        - let: {name: topic, value: '$(var robot)_state'}
        - node:
            pkg: demo
            exec: talker
            args: >-
              $(var topic) $(var unset fallback) $(env HOME) $(env NOPE 'none here') $(env NOPE '')x
              $(dirname) $(equals $(var robot) arm) $(equals 1 true) $(equals 2.0 2) $(equals a b)
              $(if $(var enabled) yes no) $(if 0 yes no) $(if false yes)z
        """, environ={'HOME': '/home/me'})
    assert procs[0].argv[1:-1] == ['arm_state', 'fallback', '/home/me', 'none here', 'x', str(tmp_path),
                                   'true', 'true', 'true', 'false', 'yes', 'no', 'z']


def test_missing_var_and_env_are_errors(tmp_path, prefix):
    assert "launch argument 'x' is not set" in error_of(tmp_path, prefix, """
        launch:
        - node: {pkg: demo, exec: talker, args: '$(var x)'}
        """)
    assert "environment variable 'NOPE' is not set" in error_of(tmp_path, prefix, """
        launch:
        - node: {pkg: demo, exec: talker, args: '$(env NOPE)'}
        """)
    assert "is not a bool" in error_of(tmp_path, prefix, """
        launch:
        - node: {pkg: demo, exec: talker, args: '$(if maybe a b)'}
        """)


# --- arg, let, if/unless, group ---------------------------------------------------------------------

def test_arg_default_choices_required_and_cli_values(tmp_path, prefix):
    text = """
        launch:
        - arg: {name: mode, default: fast, choice: [{value: fast}, {value: slow}], description: how}
        - arg: {name: needed}
        - node: {pkg: demo, exec: talker, args: '$(var mode) $(var needed)'}
        """
    assert evaluate(tmp_path, prefix, text, {'needed': 'n'})[0].argv[1:3] == ['fast', 'n']
    assert evaluate(tmp_path, prefix, text, {'needed': 'n', 'mode': 'slow'})[0].argv[1:3] == ['slow', 'n']
    assert "launch argument 'needed' is required (pass needed:=VALUE)" in error_of(tmp_path, prefix, text)
    assert "'medium' is not one of ['fast', 'slow']" in error_of(tmp_path, prefix, text,
                                                                   {'needed': 'n', 'mode': 'medium'})
    assert "argument 'other' is not declared" in error_of(tmp_path, prefix, text, {'needed': 'n', 'other': '1'})
    declared = load(tmp_path / 'test.launch.yaml').declared_arguments()
    assert [(a.name, a.default, a.description, a.choices) for a in declared] == [
        ('mode', 'fast', 'how', ['fast', 'slow']), ('needed', None, '', None)]


def test_if_unless(tmp_path, prefix):
    text = """
        launch:
        - arg: {name: a, default: 'true'}
        - node: {pkg: demo, exec: talker, if: '$(var a)'}
        - node: {pkg: demo, exec: listener, unless: '$(var a)'}
        """
    for value, expected in (('true', ['talker']), ('1', ['talker']), ('FALSE', ['listener']), ('0', ['listener'])):
        assert [p.name for p in evaluate(tmp_path, prefix, text, {'a': value})] == expected
    assert "'if' must be true/false/1/0, got 'yes'" in error_of(tmp_path, prefix, text, {'a': 'yes'})
    assert "'if' and 'unless' cannot be used together" in error_of(tmp_path, prefix, """
        launch:
        - node: {pkg: demo, exec: talker, if: 'true', unless: 'true'}
        """)


def test_group_scoping_forwarding_keep_and_conditions(tmp_path, prefix):
    procs = evaluate(tmp_path, prefix, """
        launch:
        - let: {name: x, value: outer}
        - group:
            children:
            - let: {name: x, value: inner}
            - node: {pkg: demo, exec: talker, exec_name: scoped_in, args: '$(var x)'}
        - node: {pkg: demo, exec: talker, exec_name: scoped_out, args: '$(var x)'}
        - group:
            scoped: false
            children:
            - let: {name: x, value: leaked}
        - node: {pkg: demo, exec: talker, exec_name: after_unscoped, args: '$(var x)'}
        - group:
            forwarding: false
            keep: [{name: y, value: kept}]
            children:
            - node: {pkg: demo, exec: talker, exec_name: not_forwarded, args: '$(var x none) $(var y)'}
        - group:
            if: 'false'
            children:
            - node: {pkg: demo, exec: listener}
        - group:
          - node: {pkg: demo, exec: listener, exec_name: list_form}
        """)
    assert {p.name: p.argv[1:-1] for p in procs} == {
        'scoped_in': ['inner'], 'scoped_out': ['outer'], 'after_unscoped': ['leaked'],
        'not_forwarded': ['none', 'kept'], 'list_form': []}


# --- node --------------------------------------------------------------------------------------

def test_node_command_line_as_launch_ros_builds_it(tmp_path, prefix):
    procs = evaluate(tmp_path, prefix, """
        launch:
        - arg: {name: ns, default: robot}
        - node:
            pkg: demo
            exec: talker
            name: chatter
            namespace: $(var ns)
            args: --count 3 --label "a b" $(var ns)
            ros_args: --log-level debug
            remap: [{from: out, to: '$(var ns)_out'}, {from: in, to: /abs}]
            env: [{name: EXTRA, value: '$(var ns)'}]
            output: screen
            launch-prefix: nice -n 5
            on_exit: shutdown
        """)
    p = procs[0]
    exe = str(prefix / 'lib' / 'demo' / 'talker')
    assert p.argv == ['nice', '-n', '5', exe, '--count', '3', '--label', 'a b', 'robot',
                      '--ros-args', '--log-level', 'debug',
                      '--ros-args', '-r', '__node:=chatter', '-r', '__ns:=/robot', '-r', 'out:=robot_out',
                      '-r', 'in:=/abs']
    assert (p.name, p.env, p.output, p.shutdown_on_exit, p.node_name) == (
        'chatter', {'EXTRA': 'robot'}, 'screen', True, '/robot/chatter')


def test_node_without_package_name_or_namespace(tmp_path, prefix):
    procs = evaluate(tmp_path, prefix, """
        launch:
        - node: {exec: /bin/echo}
        - node: {exec: /bin/echo, namespace: ''}
        - node: {pkg: demo, exec: talker, namespace: /a/b/}
        """)
    assert [p.argv for p in procs] == [['/bin/echo', '--ros-args'], ['/bin/echo', '--ros-args', '-r', '__ns:=/'],
                                       [str(prefix / 'lib/demo/talker'), '--ros-args', '-r', '__ns:=/a/b']]
    assert [p.name for p in procs] == ['echo', 'echo-2', 'talker']  # labels stay unique
    assert procs[0].output == 'log' and not procs[0].shutdown_on_exit


def test_a_substitution_with_spaces_stays_one_argument(tmp_path, prefix):
    procs = evaluate(tmp_path, prefix, """
        launch:
        - arg: {name: meta, default: 'run={"a": 1, "b": "x y"}'}
        - node: {pkg: demo, exec: talker, args: '--metadata $(var meta) --out=$(var meta)!'}
        """)
    assert procs[0].argv[1:4] == ['--metadata', 'run={"a": 1, "b": "x y"}', '--out=run={"a": 1, "b": "x y"}!']


def test_parameters_files_values_and_keys(tmp_path, prefix):
    procs = evaluate(tmp_path, prefix, """
        launch:
        - arg: {name: gain, default: '2.5'}
        - node:
            pkg: demo
            exec: talker
            name: talker
            namespace: ns
            param:
            - from: $(find-pkg-share demo)/config/talker.yaml
            - {name: gain, value: $(var gain)}
            - {name: flag, value: '$(equals a a)'}
            - {name: text, value: 'true'}
            - {name: kept_text, value: $(var gain), type: str}
            - {name: count, value: 3}
            - {name: joints, value: [0.1, 0.2]}
            - name: group
              param:
              - {name: inner, value: 1}
            - from: $(find-pkg-share demo)/config/talker.yaml
        - node:
            pkg: demo
            exec: listener
            param: [{name: x, value: 1}]
        """)
    talker, listener = procs
    share = str(prefix / 'share' / 'demo' / 'config' / 'talker.yaml')
    files = [talker.argv[i + 1] for i, w in enumerate(talker.argv) if w == '--params-file']
    assert files[0] == files[2] == share                   # files as given, in order
    assert list(params_of(talker.argv)[1]) == ['/ns/talker']  # the fully qualified node name
    values = params_of(talker.argv)[1]['/ns/talker']['ros__parameters']
    assert values['gain'] == 2.5 and values['flag'] is True            # substituted: YAML rules
    assert values['text'] == 'true' and values['kept_text'] == '2.5'   # plain text / type: str stays a string
    assert values['count'] == 3 and values['joints'] == [0.1, 0.2] and values['group.inner'] == 1
    # without a fully known name, the values go to every node ('/**'), as launch_ros writes them
    assert params_of(listener.argv) == [{'/**': {'ros__parameters': {'x': 1}}}]


def test_parameter_errors(tmp_path, prefix):
    assert 'is not a file' in error_of(tmp_path, prefix, """
        launch:
        - node: {pkg: demo, exec: talker, param: [{from: /no/such/file.yaml}]}
        """)
    assert 'list items must all have one type' in error_of(tmp_path, prefix, """
        launch:
        - node: {pkg: demo, exec: talker, param: [{name: x, value: [1, 2.5]}]}
        """)
    assert "the list items are not of one type" in error_of(tmp_path, prefix, """
        launch:
        - node: {pkg: demo, exec: talker, param: [{name: x, value: ['$(env G)', '3.5']}]}
        """, environ={'G': '2.5'})
    assert "param: attribute 'allow_substs' is Jazzy's" in error_of(tmp_path, prefix, """
        launch:
        - node: {pkg: demo, exec: talker, param: [{from: x.yaml, allow_substs: true}]}
        """)
    assert "needs 'value'" in error_of(tmp_path, prefix, """
        launch:
        - node: {pkg: demo, exec: talker, param: [{name: x}]}
        """)


@pytest.mark.parametrize('text, message', [
    ('launch:\n- nodes: {exec: x}\n', "unknown tag 'nodes'"),
    ('launch:\n- node: {exec: x, respawn: "true"}\n', "node: attribute 'respawn' is Jazzy's"),
    ('launch:\n- node: {exec: x, parameters: []}\n',
     "node: unknown attribute 'parameters' (Jazzy's launch has 'param')"),
    ('launch:\n- include: {file: x}\n',
     "tag 'include' is Jazzy's (launch/launch/actions/include_launch_description.py)"),
    ('launch:\n- node: {pkg: demo}\n', "node: missing attribute 'exec'"),
    ('launch:\n- arg: {name: a, default: true}\n', "attribute 'default' must be a string (quote it: 'True')"),
    ('launch:\n- arg: {name: a, default: c, choice: [{value: a}, {value: b}]}\n', "default 'c' is not one of"),
    ('launch:\n- node: {exec: x, remap: [{from: a}]}\n', "node remap: missing attribute 'to'"),
    ('launch:\n- node: {exec: x, on_exit: restart}\n', "on_exit must be 'shutdown'"),
    ('launch:\n- group: {scoped: "false", children: []}\n', "'scoped' must be true or false"),
    ('launch:\n- node: {exec: "$(bogus)"}\n', "unknown substitution 'bogus'"),
    ('nodes: []\n', "expected one root key 'launch'"),
    ('launch:\n- node: {exec: x\n', 'not YAML'),
])
def test_file_errors_are_one_line_with_the_line_number(tmp_path, text, message):
    path = tmp_path / 'bad.launch.yaml'
    path.write_text(text)
    with pytest.raises(LaunchFileError) as info:
        load(path)
    assert message in str(info.value) and '\n' not in str(info.value)
    assert str(info.value).startswith(str(path))
    if 'root key' not in message:
        assert f'{path}:' in str(info.value)  # with a line number


def test_unknown_package_executable_and_output(tmp_path, prefix):
    for node, message in (('{pkg: nope, exec: x}', "package 'nope' not found"),
                          ('{pkg: demo, exec: ghost}', "executable 'ghost' not found in"),
                          ('{pkg: demo, exec: talker, output: tty}', 'output must be one of')):
        assert message in error_of(tmp_path, prefix, f'launch:\n- node: {node}\n')


def test_launch_arguments_and_finding_files(prefix):
    assert parse_launch_arguments(['a:=1', 'b:=x:=y', 'c:=']) == {'a': '1', 'b': 'x:=y', 'c': ''}
    with pytest.raises(LaunchFileError, match='expected NAME:=VALUE'):
        parse_launch_arguments(['a=1'])
    share = lambda pkg: str(prefix / 'share' / pkg)  # noqa: E731
    (prefix / 'share/demo/launch/top.launch.yaml').write_text('launch: []\n')
    (prefix / 'share/demo/launch/sub/deep.launch.yaml').write_text('launch: []\n')
    assert find_launch_file('demo', 'top.launch.yaml', share).endswith('share/demo/launch/top.launch.yaml')
    assert find_launch_file('demo', 'deep.launch.yaml', share).endswith('launch/sub/deep.launch.yaml')
    with pytest.raises(LaunchFileError, match="file 'none.launch.yaml' not found in package 'demo'"):
        find_launch_file('demo', 'none.launch.yaml', share)


# --- Jazzy's names ----------------------------------------------------------------------------------

def test_the_names_table_cites_a_jazzy_source_for_every_name():
    tables = [(n, s.source) for n, s in jazzy_names.SUBSTITUTIONS.items()]
    tables += list(jazzy_names.JAZZY_ONLY_SUBSTITUTIONS.items()) + list(jazzy_names.JAZZY_ONLY_TAGS.items())
    for tag in [*jazzy_names.TAGS.values(), *jazzy_names.SUB_ENTITIES.values(), jazzy_names.ROOT,
                jazzy_names.PARAM_FILE, jazzy_names.PARAM_VALUE]:
        tables += [('tag', tag.source), *tag.attributes.items(), *tag.jazzy_only.items()]
        assert tag.required <= set(tag.attributes) and not set(tag.attributes) & set(tag.jazzy_only)
    for name, source in tables:
        assert source.split('/')[0] in ('launch', 'launch_yaml', 'launch_ros') and source.endswith('.py'), name
    assert not set(jazzy_names.SUBSTITUTIONS) & set(jazzy_names.JAZZY_ONLY_SUBSTITUTIONS)
    assert not set(jazzy_names.TAGS) & set(jazzy_names.JAZZY_ONLY_TAGS)
    # the launcher reads its vocabulary from the table, nowhere else
    assert SUBSTITUTIONS is jazzy_names.SUBSTITUTIONS and SCHEMA is jazzy_names.TAGS


def names_outside_jazzy(path):
    """Strict Jazzy mode, read apart from the launcher: every tag, attribute and ``$(name`` of the
    raw YAML that Jazzy's launch (jazzy_names.all_jazzy_names) does not have."""
    jazzy = jazzy_names.all_jazzy_names()
    with open(path, encoding='utf-8') as f:
        text = f.read()
    outside = [('substitution', name) for name in re.findall(r'(?<!\\)\$\(([A-Za-z][\w-]*)', text)
               if name not in jazzy['substitution']]

    def attributes(owner, body):
        for key, value in body.items():
            if key not in jazzy['attribute'][owner]:
                outside.append(('attribute', f'{owner}.{key}'))
            elif key == 'children':
                entities(value)
            elif isinstance(value, list) and value and isinstance(value[0], dict):
                for entry in value:
                    attributes(key, entry)

    def entities(items):
        for item in items or []:
            (tag, body), = item.items()
            if tag not in jazzy['tag']:
                outside.append(('tag', tag))
            elif isinstance(body, list):
                entities(body)
            elif tag in jazzy['attribute']:
                attributes(tag, body)

    root = yaml.safe_load(text)['launch']
    if isinstance(root, dict):
        attributes('launch', root)
    else:
        entities(root)
    return outside


SHIPPED = sorted(glob.glob(os.path.join(SRC, '*', 'launch', '*.launch.yaml')))


def test_every_shipped_launch_file_is_found():
    assert [os.path.relpath(p, SRC) for p in SHIPPED] == [
        'bringup_scripts/launch/fleet.launch.yaml', 'bringup_scripts/launch/paper.launch.yaml',
        'sm_speed_supervisor/launch/supervisor.launch.yaml']


@pytest.mark.parametrize('path', SHIPPED, ids=os.path.basename)
def test_shipped_launch_files_use_only_jazzy_names(path):
    load(path)  # the launcher accepts nothing outside the table
    assert names_outside_jazzy(path) == []


def test_the_strict_check_finds_names_outside_jazzy(tmp_path):
    path = tmp_path / 'foreign.launch.yaml'
    path.write_text(textwrap.dedent("""\
        launch:
        - arg: {name: a, default: '$(if-else $(var b) x y)'}
        - nodes: {exec: x}
        - node: {exec: x, parameters: [], remap: [{from: a, to: b, when: c}]}
        - group: [{let: {name: c, value: '$(optenv C) \\$(escaped)'}}]
        """))
    assert names_outside_jazzy(path) == [('substitution', 'if-else'), ('substitution', 'optenv'), ('tag', 'nodes'),
                                         ('attribute', 'node.parameters'), ('attribute', 'remap.when')]


def test_refusals_name_the_line_and_jazzys_spelling(tmp_path):
    path = tmp_path / 'old.launch.yaml'
    path.write_text("launch:\n- arg:\n    name: a\n    description: x\n    default: $(if-else $(var b) x y)\n")
    with pytest.raises(LaunchFileError) as info:
        load(path)
    assert str(info.value) == (f"{path}:5: arg: attribute 'default': unknown substitution 'if-else' "
                               "(Jazzy's launch has 'if')")


# --- the shipped launch files ------------------------------------------------------------------------

def shipped(tmp_path, pkg, name, arguments=None):
    lf = load(os.path.join(SRC, pkg, 'launch', name))

    def package_prefix(package):  # the venv prefix (bootstrap.sh links share/ and lib/ there)
        from ament_index_python.packages import get_package_prefix
        return get_package_prefix(package)

    return lf.evaluate(arguments, params_dir=str(tmp_path), package_prefix=package_prefix,
                       package_share=lambda package: os.path.join(SRC, package))


def test_paper_launch_defaults_and_cases_1_to_3(tmp_path):
    procs = shipped(tmp_path, 'bringup_scripts', 'paper.launch.yaml')
    assert [p.name for p in procs] == ['sm_record', 'puma_sim', 'sm_speed_supervisor', 'kinematic_controller']
    assert [p.shutdown_on_exit for p in procs] == [False, False, False, True]
    sim = procs[1].argv
    assert sim[sim.index('--params-file') + 1] == os.path.join(SRC, 'puma_sim', 'config', 'regular.yaml')
    assert sim[-2:] == ['-r', 'joint_speed_command:=joint_speed_saturated']
    record = procs[0].argv
    assert record[record.index('--output') + 1] == 'bags/paper-regular'
    assert params_of(record) == [{'/sm_record': {'ros__parameters': {'use_sim_time': True, 'wall_clock_origin': True,
                                                                          'publish_time': 'receive'}}}]
    controller = params_of(procs[3].argv)
    assert controller[1]['/kinematic_controller']['ros__parameters'] == {
        'mode': 'lockstep', 'saturation': 'directional', 'path_speed_source': 'topic'}

    procs = shipped(tmp_path, 'bringup_scripts', 'paper.launch.yaml',
                    {'scenario': 'singular', 'supervisor': 'false', 'saturation': 'direct', 'record': 'false',
                     'mode': 'realtime', 'namespace': '/r1'})
    assert [p.name for p in procs] == ['puma_sim', 'kinematic_controller']
    values = params_of(procs[1].argv)[1]['/r1/kinematic_controller']['ros__parameters']
    assert values == {'mode': 'realtime', 'saturation': 'direct', 'path_speed_source': 'constant'}
    assert os.path.join(SRC, 'kinematic_controller', 'config', 'singular.yaml') in procs[1].argv


def test_supervisor_launch_remaps_and_params_file(tmp_path):
    (procs,) = shipped(tmp_path, 'sm_speed_supervisor', 'supervisor.launch.yaml')
    assert procs.argv[-10:] == ['--params-file', os.path.join(SRC, 'sm_speed_supervisor', 'config', 'regular.yaml'),
                                '-r', 'joint_speed_desired:=joint_speed_desired',
                                '-r', 'joint_speed_saturated:=joint_speed_saturated', '-r', 'path_speed:=path_speed',
                                '-r', 'path_speed_stamped:=path_speed_stamped']
    (procs,) = shipped(tmp_path, 'sm_speed_supervisor', 'supervisor.launch.yaml',
                       {'namespace': '/arm', 'params_file': '/etc/hostname', 'desired_topic': 'qd',
                        'saturated_topic': 'qs', 'path_speed_topic': 'rate', 'path_speed_stamped_topic': 'rate_st'})
    assert procs.argv[-12:] == ['-r', '__ns:=/arm', '--params-file', '/etc/hostname', '-r', 'joint_speed_desired:=qd',
                                '-r', 'joint_speed_saturated:=qs', '-r', 'path_speed:=rate',
                                '-r', 'path_speed_stamped:=rate_st']


def test_graph_environment_gives_the_fastdds_profile_unless_one_is_set():
    import xml.etree.ElementTree as ET

    from sm_launch.process import FASTDDS_PROFILES_VARIABLE, graph_environment
    env = graph_environment(7, base={'PATH': '/bin'})
    assert env['ROS_DOMAIN_ID'] == '7' and env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    profile = env[FASTDDS_PROFILES_VARIABLE]
    ns = {'dds': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    writer = ET.parse(profile).getroot().find('dds:profiles/dds:data_writer', ns)
    assert writer.get('is_default_profile') == 'true'
    period = writer.find('dds:times/dds:heartbeatPeriod', ns)
    assert (period.find('dds:sec', ns).text, period.find('dds:nanosec', ns).text) == ('0', '50000000')
    for variable in (FASTDDS_PROFILES_VARIABLE, 'FASTDDS_DEFAULT_PROFILES_FILE'):   # the caller's own profiles win
        env = graph_environment(7, base={variable: '/mine.xml'})
        assert env[variable] == '/mine.xml' and (variable == FASTDDS_PROFILES_VARIABLE) == (
            FASTDDS_PROFILES_VARIABLE in env)
