"""The README's commands work as written, and the files in examples/ work as the README says.

Every command in README.md's ```sh blocks is accounted for in ``CHECKED_BY`` (the test that runs
it, read from the README word for word), ``NEEDS_SYSTEM_ROS`` (``ros2 run`` and ROS setup lines:
this machine has ROS 2 from PyPI wheels, no ``ros2`` command; each ``ros2 run`` line has a
``tools/run`` twin with the same arguments that is run here) or ``LONG`` (``make demo`` and
``make test``, which take minutes and are covered as said there). A new README command fails
``test_every_readme_command_is_accounted_for`` until it is given a test or a reason.
"""

import json
import os
import re
import shlex
import subprocess
import sys
import time

import numpy as np
import pytest
from support.paths import load_script
from support.processes import start_processes

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLES = os.path.join(ROOT, 'examples')
README = os.path.join(ROOT, 'README.md')


def readme_blocks(language):
    """The bodies of README.md's fenced blocks of ``language`` ('' = no language), in order."""
    blocks, current, current_language = [], None, None
    with open(README) as f:
        for line in f:
            if line.startswith('```'):
                if current is None:  # an opening fence
                    current, current_language = [], line[3:].strip()
                else:
                    if current_language == language:
                        blocks.append(''.join(current))
                    current = None
            elif current is not None:
                current.append(line)
    return blocks


def readme_commands():
    """Every command of the ```sh blocks: continuation lines joined, blank and comment lines left out."""
    commands = []
    for block in readme_blocks('sh'):
        for line in block.replace('\\\n', ' ').splitlines():
            line = ' '.join(line.split())
            if line and not line.startswith('#'):
                commands.append(line)
    return commands


def readme_command(start):
    """The one README command that starts with ``start``, exactly as written."""
    found = [c for c in readme_commands() if c.startswith(start)]
    assert len(found) == 1, f'README.md: {len(found)} commands start with {start!r}: {found}'
    return found[0]


def argv_of(command):
    """``command`` split as the shell would (no variables or pipes in these), its comment left out."""
    return shlex.split(command, comments=True)


#: README command prefix -> the test that runs that command as written.
CHECKED_BY = {
    'tools/run puma_sim ': 'test_readme_three_nodes_by_hand_complete_the_path',
    'tools/run sm_speed_supervisor --ros-args --params-file src/': 'test_readme_three_nodes_by_hand_complete_the_path',
    'tools/run kinematic_controller ': 'test_readme_three_nodes_by_hand_complete_the_path',
    'source .venv/bin/activate': 'test_readme_venv_commands',
    'export ROS_AUTOMATIC_DISCOVERY_RANGE=': 'test_readme_venv_commands',
    'sm_speed_supervisor --help': 'test_readme_venv_commands',
    'tools/run sm_paper --engine batch': 'test_readme_sm_paper_batch_gives_table_1',
    'tools/run sm_launch bringup_scripts paper.launch.yaml': 'test_readme_launch_file_runs_the_paper_graph',
    'tools/run python -m sm_speed_supervisor.node ': 'test_readme_worked_example_prints_what_the_readme_shows',
    'tools/run python examples/planar_arm_node.py ': 'test_readme_worked_example_prints_what_the_readme_shows',
    'tools/run python examples/use_from_python.py': 'test_readme_use_from_python_commands',
}
#: Lines that need a system ROS 2 Jazzy (/opt/ros/jazzy): ``ros2`` and its setup scripts.
#: ``colcon build`` itself is run by test/test_colcon_build.py (in a temporary directory).
NEEDS_SYSTEM_ROS = ('source /opt/ros/jazzy/setup.bash', 'colcon build', 'source install/setup.bash', 'ros2 run ',
                    'ros2 launch ')
#: Commands that take minutes; what covers them.
LONG = {
    # The whole suite; .ci/run runs exactly this on a clean clone.
    'make test': 'CI (.ci/run)',
    # ~2+ min: sm_paper --out out/paper, i.e. the eight paper cases through run_graph.
    # test_make_demo_runs_sm_paper checks the recipe; test/test_graph_e2e.py runs run_graph on
    # regular case 4 (graph == batch to 1e-9, sm_analyze from the bag) and
    # test_readme_sm_paper_batch_gives_table_1 runs sm_paper's table for every case.
    'make demo': 'test_make_demo_runs_sm_paper + test/test_graph_e2e.py',
}


def test_every_readme_command_is_accounted_for():
    commands = readme_commands()
    assert commands, 'no ```sh blocks found in README.md'
    prefixes = [*CHECKED_BY, *NEEDS_SYSTEM_ROS, *LONG]
    for command in commands:
        owners = [p for p in prefixes if command == p or command.startswith(p)]
        assert len(owners) == 1, f'README command {command!r}: matched by {owners}; give it a test (CHECKED_BY) or a reason'
    for prefix in prefixes:  # no stale entries
        assert any(c == prefix or c.startswith(prefix) for c in commands), f'{prefix!r} is no README command any more'
    for test_name in CHECKED_BY.values():
        assert callable(globals().get(test_name)), f'{test_name} is not a test of this module'


def test_readme_ros2_run_lines_have_a_tools_run_twin():
    """Each ``ros2 run PKG EXE ARGS`` names PKG's own executable and is ``tools/run EXE ARGS`` here."""
    commands = readme_commands()
    ros2_runs = [c for c in commands if c.startswith('ros2 run ')]
    assert ros2_runs
    for command in ros2_runs:
        _, _, pkg, exe, *args = argv_of(command)
        with open(os.path.join(ROOT, 'src', pkg, 'setup.py')) as f:
            assert re.search(rf"'{exe} = ", f.read()), f'{pkg} has no executable {exe}'
        twin = ' '.join(['tools/run', exe, *map(shlex.quote, args)])
        assert twin in [' '.join(['tools/run', *map(shlex.quote, argv_of(c)[1:])]) for c in commands
                        if c.startswith('tools/run ')], f'no tools/run twin of {command!r}'
        for arg in args:
            if arg.endswith('.yaml'):
                assert os.path.isfile(os.path.join(ROOT, arg)), arg


def test_make_demo_runs_sm_paper():
    # A clean environment: under `make test` the nested make would print its directory.
    env = {k: v for k, v in os.environ.items() if k not in ('MAKEFLAGS', 'MAKELEVEL', 'MFLAGS')}
    proc = subprocess.run(['make', '--no-print-directory', '-n', 'demo'], cwd=ROOT, capture_output=True, text=True,
                          timeout=60, env=env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ['./tools/run', 'sm_paper', '--out', 'out/paper']


def test_readme_params_file_is_the_example_file():
    with open(os.path.join(EXAMPLES, 'supervisor.yaml')) as f:
        shipped = ''.join(line for line in f if not line.startswith('#'))
    assert shipped in readme_blocks('yaml'), 'README.md shows another examples/supervisor.yaml'


def test_readme_use_from_python_commands():
    commands = [c for c in readme_commands() if c.startswith('tools/run python examples/use_from_python.py')]
    assert len(commands) == 2, commands
    for command in commands:
        proc = subprocess.run(argv_of(command), cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        printed = '; '.join(proc.stdout.strip().splitlines())
        error_mm = float(re.search(r'largest path error ([0-9.]+) mm', printed).group(1))
        if '--no-supervisor' in command:  # the README: clipping alone leaves the line by 487 mm
            assert round(error_mm) == 487, printed
        else:  # the figures the README's worked example prints from the node
            assert printed == readme_output('lambda reached'), printed


def test_readme_sm_paper_batch_gives_table_1(tmp_path):
    argv = argv_of(readme_command('tools/run sm_paper --engine batch'))
    argv[0] = os.path.join(ROOT, argv[0])  # run in tmp_path: --out is relative
    proc = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    largest = re.search(r'largest relative difference: ([0-9.]+)% over 28 entries', proc.stdout)
    assert largest and float(largest.group(1)) < 1.5, proc.stdout
    out = argv[argv.index('--out') + 1]
    with open(tmp_path / out / 'results.json') as f:
        results = json.load(f)
    assert sorted((r['scenario'], r['case']) for r in results) == [
        (s, c) for s in ('regular', 'singular') for c in (1, 2, 3, 4)]


def test_readme_venv_commands():
    lines = [c for c in readme_commands() if c.startswith(('source .venv/', 'export ROS_AUTOMATIC_DISCOVERY_RANGE=',
                                                           'sm_speed_supervisor --help'))]
    assert len(lines) == 3
    if os.path.isfile('/opt/ros/jazzy/setup.bash'):  # a system ROS: the venv sees its packages
        lines.insert(0, 'source /opt/ros/jazzy/setup.bash')
    env = {'PATH': '/usr/local/bin:/usr/bin:/bin', 'HOME': os.environ.get('HOME', '/tmp')}  # nothing of ours
    proc = subprocess.run(['bash', '-ec', '\n'.join(lines)], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert 'a_f = ' in proc.stdout and 'joint_speed_desired' in proc.stdout


def run_example(*args):
    proc = subprocess.run([sys.executable, os.path.join(EXAMPLES, 'use_from_python.py'), *args],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    return proc


def test_use_from_python_keeps_joints_within_limits_and_reaches_the_end():
    proc = run_example('--json')
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    limit = np.array(result['limit'])
    assert result['final_lambda'] == pytest.approx(1.0, abs=1e-9)
    assert np.all(np.array(result['max_abs_q_dot_ds']) <= limit + 1e-12)
    # The clipping does act (the line at lambda_dot_d = 1 is too fast) ...
    assert np.all(np.array(result['max_abs_q_dot_ds']) == pytest.approx(limit, abs=1e-9))
    # ... but only within eq. (23)'s chattering band: q_dot_d stays at the limit, so the path holds.
    assert np.all(np.array(result['max_excess_over_band']) <= 1e-9)
    assert result['max_path_error_m'] < 2e-3
    assert result['mean_lambda_dot'] < 0.8  # it was slowed (lambda_dot_d = 1)


def test_use_from_python_without_supervisor_leaves_the_path():
    """The same loop with clipping alone: the check above would fail."""
    proc = run_example('--json', '--no-supervisor')
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result['max_path_error_m'] > 0.05
    assert max(result['max_excess_over_band']) > 0.5


def test_use_from_python_slow_path_never_saturates():
    proc = run_example('--json', '--lambda-dot-d', '0.2')
    result = json.loads(proc.stdout)
    assert result['final_lambda'] == pytest.approx(1.0, abs=1e-9)
    assert max(result['max_excess_q_dot_d']) < 0.0
    assert result['mean_lambda_dot'] == pytest.approx(0.2, rel=0.05)


def test_use_from_python_help_and_bad_input():
    proc = run_example('--help')
    assert proc.returncode == 0 and '2-joint planar arm' in proc.stdout
    proc = run_example('--lambda-dot-d', '-1')
    assert proc.returncode == 2
    assert proc.stderr.strip().startswith('error: lambda_dot_d') and 'Traceback' not in proc.stderr


# ----------------------------------------------------------------------------------------------
# Real processes started with the README's commands: the worked example (the supervisor node with
# examples/supervisor.yaml beside examples/planar_arm_node.py) and the three nodes by hand.
# ----------------------------------------------------------------------------------------------

def readme_output(start):
    """The README's plain ``` block that starts with ``start`` (what a command prints)."""
    found = [b.strip() for b in readme_blocks('') if b.startswith(start)]
    assert len(found) == 1, f'README.md: {len(found)} output blocks start with {start!r}'
    return found[0]


def run_worked_example(tmp_path, domain_id, arm_options=()):
    """Both README commands of the worked example; ``arm_options`` go after the script's path. Returns its output."""
    supervisor = argv_of(readme_command('tools/run python -m sm_speed_supervisor.node '))
    arm = argv_of(readme_command('tools/run python examples/planar_arm_node.py '))
    arm[3:3] = arm_options
    group = start_processes(tmp_path, domain_id)
    cwd = os.getcwd()
    os.chdir(ROOT)  # the README's relative paths
    try:
        group.start('sm_speed_supervisor', supervisor)
        group.start('planar_arm', arm)
        group.wait_for('planar_arm', timeout=180.0, watch=['sm_speed_supervisor'])
        assert group.procs['sm_speed_supervisor'].poll() is None
    finally:
        os.chdir(cwd)
        group.stop_all()
        group.cleanup_shm()
    return group.log_tail('planar_arm', 50).splitlines()


@pytest.mark.graph
def test_readme_worked_example_prints_what_the_readme_shows(tmp_path, ros_domain):
    lines = run_worked_example(tmp_path, ros_domain)
    assert lines[-1] == readme_output('lambda reached'), lines


@pytest.mark.graph
def test_planar_arm_node_beside_the_supervisor_node_gives_the_python_example_numbers(tmp_path, ros_domain):
    """The worked example's commands with ``--json``: the numbers of the one-process loop to 1e-12."""
    example = load_script(os.path.join(EXAMPLES, 'use_from_python.py'))
    run, summary = example.run, example.summary
    line = [ln for ln in run_worked_example(tmp_path, ros_domain, ['--json']) if ln.startswith('{')][-1]
    over_ros = json.loads(line)
    # Lock-step: the same loop, the same parameters (those of the params file, not the node's
    # defaults a_f = 5, Ts = 0.001, lambda_dot_d = 5), hence the same numbers as in one process.
    in_process = summary(run(1.0))
    assert over_ros.keys() == in_process.keys()
    for key, value in in_process.items():
        np.testing.assert_allclose(over_ros[key], value, rtol=0, atol=1e-12, err_msg=key)
    assert over_ros['final_lambda'] == pytest.approx(1.0, abs=1e-9)
    assert np.all(np.array(over_ros['max_abs_q_dot_ds']) <= np.array(over_ros['limit']) + 1e-12)


@pytest.mark.slow
@pytest.mark.graph
def test_readme_three_nodes_by_hand_complete_the_path(tmp_path, ros_domain):
    """The README's three ``tools/run`` node commands as three processes, started 2 s apart in an order
    where the first messages would be lost without the start handshake (simulator, controller,
    supervisor): the controller completes regular case 4 (5213 samples, as the batch engine) and
    exits 0, the other two stop cleanly on Ctrl-C (SIGINT)."""
    names = ('puma_sim', 'kinematic_controller', 'sm_speed_supervisor')
    group = start_processes(tmp_path, ros_domain)
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        for i, name in enumerate(names):
            if i:
                time.sleep(2.0)  # the gap between terminals is the scenario, not a wait for a condition
            group.start(name, argv_of(readme_command(f'tools/run {name} ')))
        group.wait_for('kinematic_controller', timeout=300.0, watch=['puma_sim', 'sm_speed_supervisor'])
        codes = {name: group.stop(name) for name in ('puma_sim', 'sm_speed_supervisor')}
    finally:
        os.chdir(cwd)
        group.stop_all()
        group.cleanup_shm()
    assert 'lambda reached 6.283185 after 5213 samples: done' in group.log_tail('kinematic_controller')
    assert codes == {'puma_sim': 0, 'sm_speed_supervisor': 0}, {n: group.log_tail(n) for n in codes}


def test_planar_arm_node_help_and_missing_supervisor(tmp_path, ros_domain):
    proc = subprocess.run([sys.executable, os.path.join(EXAMPLES, 'planar_arm_node.py'), '--help'],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and 'ROS 2 node' in proc.stdout
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    proc = subprocess.run([sys.executable, os.path.join(EXAMPLES, 'planar_arm_node.py'), '--timeout', '1',
                           '--ros-args', '-r', '__ns:=/nobody_here'], capture_output=True, text=True, timeout=60,
                          env=env)
    assert proc.returncode == 1
    assert 'error: no supervisor' in proc.stderr and 'Traceback' not in proc.stderr


@pytest.mark.slow
@pytest.mark.graph
def test_readme_launch_file_runs_the_paper_graph(tmp_path, ros_domain):
    """The README's sm_launch command as written (in a scratch folder): the controller completes regular
    case 4 and ends the launch (exit 0), the bag holds every sample; the ros2 launch twin has the same arguments."""
    command = readme_command('tools/run sm_launch bringup_scripts paper.launch.yaml')
    argv = argv_of(command)
    twin = readme_command('ros2 launch bringup_scripts paper.launch.yaml')
    assert argv_of(twin)[2:] == argv[2:]
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    proc = subprocess.run([os.path.join(ROOT, argv[0])] + argv[1:], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    bag = tmp_path / 'out' / 'launch' / 'regular'
    from bringup_scripts.experiments.bag_analysis import trace_from_bag
    from bringup_scripts.experiments.scenarios import paper_case
    assert len(trace_from_bag(str(bag), paper_case('regular', 4))) == 5213


# ----------------------------------------------------------------------------------------------
# The real-time example: examples/scara_realtime_node.py (a SCARA of its own on a wall-clock timer)
# beside the real supervisor node with examples/scara_realtime.yaml, started with the two commands
# its docstring (and docs/dropin.md) shows.
# ----------------------------------------------------------------------------------------------

SCARA = os.path.join(EXAMPLES, 'scara_realtime_node.py')


def scara_commands():
    """The ``tools/run`` commands of the example's docstring, continuation lines joined."""
    import ast
    with open(SCARA) as f:
        doc = ast.get_docstring(ast.parse(f.read()))
    joined = doc.replace('\\\n', ' ')
    return [' '.join(line.split()) for line in joined.splitlines() if line.strip().startswith('tools/run ')]


@pytest.mark.parametrize('stamps', ['steady', 'counter', 'sim'])
@pytest.mark.graph
def test_the_scara_example_runs_in_real_time_beside_the_supervisor_node(tmp_path, stamps, ros_domain):
    """With the example's params file (no clock check): stamps from CLOCK_MONOTONIC, a sample counter from 0, or
    sim time the supervisor has no /clock for, all answered; the path completes within the tube."""
    with open(os.path.join(ROOT, 'docs', 'dropin.md')) as f:
        dropin = ' '.join(f.read().replace('\\\n', ' ').split())
    assert all(c in dropin for c in scara_commands()), 'docs/dropin.md shows other commands than the example'
    supervisor, arm = (argv_of(c) for c in scara_commands())
    assert supervisor[3:5] == ['sm_speed_supervisor.node', '--ros-args'] and arm[2].endswith('scara_realtime_node.py')
    arm[3:3] = ['--json', '--timeout', '60', '--stamps', stamps]
    group = start_processes(tmp_path, ros_domain)
    cwd = os.getcwd()
    os.chdir(ROOT)  # the docstring's relative paths
    try:
        group.start('sm_speed_supervisor', supervisor)
        group.start('scara', arm)
        group.wait_for('scara', timeout=120.0, watch=['sm_speed_supervisor'])
        assert group.procs['sm_speed_supervisor'].poll() is None
        supervisor_code = group.stop('sm_speed_supervisor')
    finally:
        os.chdir(cwd)
        group.stop_all()
        group.cleanup_shm()
    result = json.loads([ln for ln in group.log_tail('scara', 50).splitlines() if ln.startswith('{')][-1])
    alone = json.loads(subprocess.run([sys.executable, SCARA, '--no-supervisor', '--json'], capture_output=True,
                                      text=True, timeout=60, check=True).stdout)
    print(f"\nSCARA in real time: lambda 1 in {result['time_s']:.2f} s, lambda_dot in [{result['lambda_dot_min']:.3f}, "
          f"{result['lambda_dot_max']:.3f}] (mean {result['mean_lambda_dot']:.3f}), path error "
          f"{result['max_path_error_m'] * 1e3:.2f} mm (scaling alone at lambda_dot_d: "
          f"{alone['max_path_error_m'] * 1e3:.1f} mm), answers on time {result['answers_on_time']}, late "
          f"{result['answers_late']}")
    lambda_dot_d = 1.0   # examples/scara_realtime.yaml
    assert result['final_lambda'] == pytest.approx(1.0, abs=1e-12)   # moving: lambda_dot > 0 only from answers
    assert 0.0 <= result['lambda_dot_min'] and result['lambda_dot_max'] <= lambda_dot_d
    # Slowed by the limits: lambda_dot_d is too fast for this circle (scaling alone leaves it), so no
    # run follows it at 0.9 lambda_dot_d on average; late answers or stale ramps only slow it further.
    # (No lower bound: how much a loaded machine slows it is the machine's speed, not the supervisor's.)
    assert 0.0 < result['mean_lambda_dot'] < 0.9 * lambda_dot_d
    assert np.all(np.array(result['max_abs_q_dot_ds']) <= np.array(result['limit']) + 1e-12)
    # Nearer the path than the scaling alone, however late the answers: late ones still slow the path
    # whenever it saturates (only later, which widens the band), stale ones ramp lambda_dot down, which
    # brings the arm closer. Measured: 3.4 mm with two busy loops on both cores, 7.7 mm with the test's
    # processes in 60 % of one core, 14.9 mm in 30 %, against 109 mm for the scaling alone.
    assert result['max_path_error_m'] < 0.5 * alone['max_path_error_m']
    # Every sample after the first is counted once, as answered in time or late; how many are in time
    # is the machine's speed (a slow one answers most samples late), so it is printed, not asserted.
    assert result['answers_on_time'] + result['answers_late'] == result['samples'] - 1, result
    assert supervisor_code == 0


def test_the_scara_example_alone_leaves_the_path_and_refuses_bad_options():
    alone = json.loads(subprocess.run([sys.executable, SCARA, '--no-supervisor', '--json'], capture_output=True,
                                      text=True, timeout=60, check=True).stdout)
    assert alone['max_path_error_m'] > 0.05          # 109 mm: the scaling alone at lambda_dot_d = 1
    slow = json.loads(subprocess.run([sys.executable, SCARA, '--no-supervisor', '--json', '--lambda-dot-d', '0.5'],
                                     capture_output=True, text=True, timeout=60, check=True).stdout)
    assert slow['max_path_error_m'] < 2e-3            # a feasible speed: on the path
    proc = subprocess.run([sys.executable, SCARA, '--sample-time', '0'], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stderr.startswith('error: --sample-time') and 'Traceback' not in proc.stderr
