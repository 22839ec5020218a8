"""The nodes' command lines in real processes: bad ROS arguments and params files end in one
``error: ...`` line and exit 2, a params file for another node is reported, --help works after
--ros-args, and SIGINT/SIGTERM at any moment after main() starts end the process with exit 0."""

import os
import random
import signal
import subprocess
import sys
import time

import pytest

from sm_launch.process import graph_environment

#: The nodes' environment, on the module's ROS domain: filled by module_environment when the module's first
#: test runs (one dict, so the helpers' ``env=ENV`` defaults see it).
ENV = {}
NODES = {'sm_speed_supervisor': 'sm_speed_supervisor.node', 'kinematic_controller': 'kinematic_controller.node',
         'puma_sim': 'puma_sim.node'}
#: Prints a line once the module is imported, then runs main(): signals before that meet Python's
#: default handlers (KeyboardInterrupt during an import), not the node's.
LAUNCHER = ('import sys; sys.argv[0] = {name!r}; from {module} import main; print("main()", flush=True); '
            'main()')


def run(node, *args, timeout=60):
    proc = subprocess.run([sys.executable, '-m', NODES[node], *args], capture_output=True, text=True,
                          timeout=timeout, env=ENV)
    return proc, [line for line in (proc.stdout + proc.stderr).splitlines() if line.strip()]


def assert_one_error(node, *args, contains=(), after_start=False):
    """Exit 2 and one ``error:`` line on stderr; ``after_start``: found once the node exists, which may
    have logged its [INFO] start-up line (the controller does) before."""
    proc, lines = run(node, *args)
    assert proc.returncode == 2, lines
    assert proc.stdout == '', lines
    errors = [line for line in lines if line.startswith('error: ')]
    others = [line for line in lines if line not in errors]
    assert len(errors) == 1, lines
    assert not others or (after_start and all(line.startswith('[INFO]') for line in others)), lines
    for text in contains:
        assert text in errors[0], errors[0]
    return errors[0]


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


PARAMS_OK = 'sm_speed_supervisor:\n  ros__parameters:\n    lambda_dot_d: 2.0\n'


@pytest.fixture(scope='module', autouse=True)
def module_environment(module_ros_domain):
    ENV.update(graph_environment(module_ros_domain))
    yield
    ENV.clear()


# bad ROS arguments and params files: one line, exit 2 --------------------------------------------------

@pytest.mark.parametrize('node', sorted(NODES))
def test_missing_params_file(node):
    assert_one_error(node, '--ros-args', '--params-file', '/nonexistent/params.yaml',
                     contains=('/nonexistent/params.yaml', 'No such file'))


def test_garbage_yaml(tmp_path):
    path = write(tmp_path, 'garbage.yaml', 'sm_speed_supervisor: [1,\n')
    assert_one_error('sm_speed_supervisor', '--ros-args', '--params-file', path,
                     contains=(path, 'not valid YAML', 'line'))


def test_yaml_list(tmp_path):
    path = write(tmp_path, 'list.yaml', '- lambda_dot_d: 2.0\n')
    assert_one_error('sm_speed_supervisor', '--ros-args', '--params-file', path, contains=(path, 'a list'))


def test_file_without_ros__parameters(tmp_path):
    path = write(tmp_path, 'flat.yaml', 'sm_speed_supervisor:\n  lambda_dot_d: 2.0\n')
    assert_one_error('sm_speed_supervisor', '--ros-args', '--params-file', path,
                     contains=(path, 'lambda_dot_d', 'outside ros__parameters'))


def test_ros__parameters_not_a_mapping(tmp_path):
    path = write(tmp_path, 'scalar.yaml', 'sm_speed_supervisor:\n  ros__parameters: 5\n')
    assert_one_error('sm_speed_supervisor', '--ros-args', '--params-file', path,
                     contains=(path, 'must be a mapping'))


def test_malformed_param_rule():
    assert_one_error('sm_speed_supervisor', '--ros-args', '-p', 'lambda_dot_d:=[1,',
                     contains=('lambda_dot_d:=[1,', 'not valid YAML'))


def test_param_rule_without_value():
    assert_one_error('sm_speed_supervisor', '--ros-args', '-p', 'lambda_dot_d', contains=('NAME:=VALUE',))


def test_rule_rcl_refuses_mixed_list():
    """PyYAML takes [1, x]; rcl refuses a list of mixed types: its reason, on one line, without rcl's log."""
    assert_one_error('sm_speed_supervisor', '--ros-args', '-p', 'joint_names:=[1, x]',
                     contains=('Sequence should be of same type',))


@pytest.mark.parametrize('names', ["[a, '', b]", '[a, b, a]'])
def test_joint_names_empty_or_repeated(tmp_path, names):
    path = write(tmp_path, 'names.yaml', f'sm_speed_supervisor:\n  ros__parameters:\n    joint_names: {names}\n')
    for args in (('-p', f'joint_names:={names}'), ('--params-file', path)):
        assert_one_error('sm_speed_supervisor', '--ros-args', *args,
                         contains=('joint_names must be distinct non-empty names',))


def test_bad_remap_rule():
    line = assert_one_error('sm_speed_supervisor', '--ros-args', '-r', 'nonsense', contains=("'-r nonsense'",))
    assert '/project/src' not in line  # rcl's source locations are dropped


def test_unknown_ros_argument():
    assert_one_error('sm_speed_supervisor', '--ros-args', '--frobnicate', contains=('unknown ROS arguments: '
                                                                                     '--frobnicate',))


def test_wrong_type_still_one_line():
    assert_one_error('sm_speed_supervisor', '--ros-args', '-p', 'lambda_dot_d:=fast', contains=('lambda_dot_d',))


# parameters the node does not have ------------------------------------------------------------------

def test_typo_under_own_key_is_an_error(tmp_path):
    path = write(tmp_path, 'typo.yaml', 'sm_speed_supervisor:\n  ros__parameters:\n    lamda_dot_d: 2.0\n')
    assert_one_error('sm_speed_supervisor', '--ros-args', '--params-file', path,
                     contains=(path, "'lamda_dot_d'", "did you mean 'lambda_dot_d'", '/sm_speed_supervisor'))


@pytest.mark.parametrize('key', ['/ur5/sm_speed_supervisor', '/**/sm_speed_supervisor', '/*/sm_speed_supervisor'])
def test_typo_under_fully_qualified_or_wildcard_node_key(tmp_path, key):
    path = write(tmp_path, 'typo.yaml', f'{key}:\n  ros__parameters:\n    lambda_dot_d: 2.0\n    sigma_tol: 1.0\n')
    assert_one_error('sm_speed_supervisor', '--ros-args', '--params-file', path, '-r', '__ns:=/ur5',
                     contains=(path, "'sigma_tol'", "did you mean 'sigma_tolerance'", '/ur5/sm_speed_supervisor'))


def test_nested_namespace_key(tmp_path):
    path = write(tmp_path, 'nested.yaml',
                 'ur5:\n  sm_speed_supervisor:\n    ros__parameters:\n      lamda_dot_d: 2.0\n')
    assert_one_error('sm_speed_supervisor', '--ros-args', '--params-file', path, '-r', '__ns:=/ur5',
                     contains=("'lamda_dot_d'", 'key /ur5/sm_speed_supervisor'))


@pytest.mark.parametrize('node', sorted(NODES))
def test_typo_in_param_rule(node):
    assert_one_error(node, '--ros-args', '-p', 'sample_tme:=0.002',
                     contains=("'sample_tme'", "did you mean 'sample_time'", f'/{node}'), after_start=True)


def stop_after_line(cmd, marker, timeout=60):
    """Start ``cmd``, wait (bounded) for a stderr/stdout line containing ``marker``, SIGINT; returns (code, lines)."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=ENV)
    lines = []
    deadline = time.monotonic() + timeout
    try:
        for line in proc.stdout:  # ends at EOF if the process exits early
            lines.append(line.rstrip('\n'))
            if marker in line:
                break
            assert time.monotonic() < deadline, f'no {marker!r} within {timeout} s: {lines}'
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    lines += [line for line in out.splitlines() if line.strip()]
    return proc.returncode, lines


def test_params_file_for_another_node_is_reported_and_the_node_runs(tmp_path):
    """Keyed for the node outside the namespace it runs in: a warning naming file, keys and the node."""
    path = write(tmp_path, 'params.yaml', PARAMS_OK + 'kinematic_controller:\n  ros__parameters:\n    a: 1\n')
    code, lines = stop_after_line([sys.executable, '-m', NODES['sm_speed_supervisor'], '--ros-args',
                                   '--params-file', path, '-r', '__ns:=/ur5'], 'has no entry')
    warning = [line for line in lines if 'has no entry' in line]
    assert len(warning) == 1 and '[WARN]' in warning[0], lines
    for text in (path, '/sm_speed_supervisor, /kinematic_controller', '/ur5/sm_speed_supervisor',
                 '/**/sm_speed_supervisor'):
        assert text in warning[0]
    assert code == 0, lines
    assert not any('Traceback' in line or line.startswith('error') for line in lines), lines


def test_shared_key_unknown_names_warn(tmp_path):
    """``/**`` holds values for every node of a launch: names this node lacks are reported, not fatal."""
    path = write(tmp_path, 'all.yaml', '/**:\n  ros__parameters:\n    use_sim_time: false\n    sample_tme: 0.002\n')
    code, lines = stop_after_line([sys.executable, '-m', NODES['sm_speed_supervisor'], '--ros-args',
                                   '--params-file', path], 'has no parameter')
    assert code == 0, lines
    warning = [line for line in lines if 'has no parameter' in line]
    assert len(warning) == 1 and "'sample_tme'" in warning[0] and 'key /**' in warning[0], lines


def test_good_params_file_and_rules_are_silent(tmp_path):
    """No warning for a file with the node's entry beside another node's; SIGINT once it runs: exit 0."""
    path = write(tmp_path, 'params.yaml', 'puma_sim:\n  ros__parameters:\n    x: 1\n' + PARAMS_OK)
    other = write(tmp_path, 'other.yaml', '/**:\n  ros__parameters:\n    use_sim_time: false\n')
    # the shared file's (known) name produces no line; a file for the controller only marks "running"
    marker = write(tmp_path, 'marker.yaml', 'kinematic_controller:\n  ros__parameters:\n    a: 1\n')
    code, lines = stop_after_line([sys.executable, '-m', NODES['sm_speed_supervisor'], '--ros-args',
                                   '--params-file', path, '--params-file', other, '-p', 'a_f:=4.0',
                                   '--params-file', marker], 'has no entry')
    assert code == 0, lines
    reported = [line for line in lines if '[WARN]' in line or 'error' in line or 'Traceback' in line]
    assert len(reported) == 1 and marker in reported[0], lines


# --help -------------------------------------------------------------------------------------------

@pytest.mark.parametrize('args', [['--help'], ['--ros-args', '--help'], ['--ros-args', '-p', 'a_f:=4.0', '-h'],
                                  ['--ros-args', '-r', '__ns:=/x', '--', '--help']])
def test_help_after_ros_args(args):
    proc, lines = run('sm_speed_supervisor', *args)
    assert proc.returncode == 0, lines
    assert lines[0].startswith('usage: sm_speed_supervisor') and 'lambda_dot_d' in proc.stdout
    assert proc.stderr == ''


# clean shutdown -----------------------------------------------------------------------------------

#: Busy timers so that a signal often lands in a callback: the case that ended in RCLError.
BUSY = {'sm_speed_supervisor': ['-p', 'mode:=realtime', '-p', 'stale_timeout:=0.003', '-p', 'diagnostics_period:=0.01'],
        'kinematic_controller': ['-p', 'mode:=realtime', '-p', 'diagnostics_period:=0.01'],
        'puma_sim': ['-p', 'mode:=realtime', '-p', 'diagnostics_period:=0.01']}


def start_and_signal(node, signum, delay, timeout=60, env=ENV):
    cmd = [sys.executable, '-c', LAUNCHER.format(name=node, module=NODES[node]), '--ros-args', *BUSY[node]]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    try:
        first = proc.stdout.readline()
        assert first.strip() == 'main()', first + proc.stdout.read()
        time.sleep(delay)  # the random moment under test, not a wait for something
        proc.send_signal(signum)
        out, _ = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, out


def assert_clean(node, signum, delay, env=ENV):
    code, out = start_and_signal(node, signum, delay, env=env)
    detail = f'{node}, {signal.Signals(signum).name} {delay:.3f} s after main(): exit {code}\n{out[-2000:]}'
    assert code == 0, detail
    # Fast DDS may log its own shared-memory port notices under load; ours and rclpy's errors are these:
    assert not [line for line in out.splitlines() if line.startswith('error') or '[ERROR]' in line
                or any(text in line for text in ('Traceback', 'RCLError', 'Exception ignored', 'context is invalid'))
                ], detail


@pytest.mark.parametrize('node', sorted(NODES))
@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_signal_while_spinning_exits_0(node, signum):
    assert_clean(node, signum, 1.5)


@pytest.mark.slow
def test_sigint_at_random_moments_exits_0(module_ros_domain, ros_domain):
    """50 starts, SIGINT (and some SIGTERM) from the first instant of main() to well into spinning; two at a time,
    each worker on its own ROS domain (both cores busy: the shutdown must be clean under load too)."""
    import concurrent.futures
    import queue
    rng = random.Random(int(os.environ.get('SM_SIGNAL_SEED', '20261215')))
    runs = [('sm_speed_supervisor', signal.SIGINT)] * 30 + [('sm_speed_supervisor', signal.SIGTERM)] * 6 + \
        [('kinematic_controller', signal.SIGINT)] * 7 + [('puma_sim', signal.SIGINT)] * 7
    delays = [rng.uniform(0.0, 1.5) for _ in runs]
    envs = queue.Queue()
    for domain_id in (module_ros_domain, ros_domain):
        envs.put(graph_environment(domain_id))

    def one(node, signum, delay):
        env = envs.get()
        try:
            assert_clean(node, signum, delay, env=env)
            return None
        except AssertionError as exc:
            return ' | '.join(str(exc).splitlines()[:4])
        finally:
            envs.put(env)
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        failures = [f for f in pool.map(lambda r: one(*r), [(n, s, d) for (n, s), d in zip(runs, delays)]) if f]
    assert not failures, f'{len(failures)} of {len(runs)} runs not clean:\n' + '\n'.join(failures)
