"""The shipped launch files run with ``sm_launch`` (real processes over DDS), and sm_launch's process handling.

* ``paper.launch.yaml``: regular case 4 to completion (the controller's ``on_exit: shutdown`` ends
  the launch), recorded; the bag's trace equals the batch engine's to 1e-9.
* ``supervisor.launch.yaml``: the supervisor alone, its topics remapped by launch arguments, beside
  ``examples/planar_arm_node.py`` (a foreign controller): path_speed flows and, lock-step, the arm's
  numbers equal the same loop in one process; Ctrl-C (SIGINT) to sm_launch stops it, exit 0.
* A process that dies: sm_launch stops the others and exits 1 with a report; SIGTERM stops everything.
"""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from sm_launch.process import ProcessGroup, graph_environment

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLES = os.path.join(ROOT, 'examples')
SM_LAUNCH = [sys.executable, '-m', 'sm_launch.cli']
from support.paths import load_script


def children(pid):
    try:
        with open(f'/proc/{pid}/task/{pid}/children') as f:
            return [int(p) for p in f.read().split()]
    except OSError:
        return []


def wait_until(condition, timeout, what):
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError(f'{what} not within {timeout:.0f} s')
        time.sleep(0.05)


def test_sm_launch_help_show_args_print_and_bad_input(tmp_path):
    proc = subprocess.run(SM_LAUNCH + ['--help'], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and 'on_exit: shutdown' in proc.stdout
    proc = subprocess.run(SM_LAUNCH + ['sm_speed_supervisor', 'supervisor.launch.yaml', '--show-args'],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "'path_speed_topic':" in proc.stdout and "(default: 'path_speed')" in proc.stdout
    proc = subprocess.run(SM_LAUNCH + ['bringup_scripts', 'paper.launch.yaml', '--print', 'record:=false',
                                       '--log-dir', str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0
    assert [line.split(':')[0] for line in proc.stdout.splitlines()] == [
        'puma_sim', 'sm_speed_supervisor', 'kinematic_controller']
    for argv, message in ((['bringup_scripts', 'paper.launch.yaml', 'scenario:=moon'], "'moon' is not one of"),
                          (['bringup_scripts', 'paper.launch.yaml', 'typo:=1'], "argument 'typo' is not declared"),
                          (['bringup_scripts', 'nope.launch.yaml'], "file 'nope.launch.yaml' not found"),
                          (['no_such_package', 'x.launch.yaml'], "package 'no_such_package' not found"),
                          (['bringup_scripts'], 'without a launch file name')):
        proc = subprocess.run(SM_LAUNCH + argv + ['--log-dir', str(tmp_path)], capture_output=True, text=True,
                              timeout=60)
        assert proc.returncode == 2, (argv, proc.stderr)
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith('sm_launch: error: ') and message in lines[0], proc.stderr


def test_sm_launch_refuses_a_substitution_jazzy_does_not_have(tmp_path):
    # $(if-else) is not Jazzy's ($(if) is): ros2 launch fails on it, so sm_launch must too, before any start
    path = tmp_path / 'old.launch.yaml'
    path.write_text("launch:\n- arg:\n    name: a\n    default: $(if-else $(var b) x y)\n"
                    "- node: {pkg: sm_speed_supervisor, exec: sm_speed_supervisor}\n")
    proc = subprocess.run(SM_LAUNCH + [str(path), '--log-dir', str(tmp_path / 'logs')], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2 and proc.stdout == ''
    assert proc.stderr.splitlines() == [f"sm_launch: error: {path}:4: arg: attribute 'default': "
                                        "unknown substitution 'if-else' (Jazzy's launch has 'if')"]


@pytest.mark.slow
@pytest.mark.graph
def test_paper_launch_runs_regular_case4_equal_to_the_batch_engine(tmp_path, ros_domain):
    from bringup_scripts.experiments.bag_analysis import trace_from_bag
    from bringup_scripts.experiments.batch import initial_joints, run_batch
    from bringup_scripts.experiments.graph import launch_arguments, node_parameters, params_yaml, start_barrier
    from bringup_scripts.experiments.scenarios import paper_case
    from bringup_scripts.experiments.trace import FIELDS

    config = paper_case('regular', 4)
    params = node_parameters(config, initial_joints(config))
    params['puma_sim']['start_barrier'] = start_barrier(config)  # every recorded topic matched before sample 0
    params_file = tmp_path / 'params.yaml'
    params_file.write_text(params_yaml(params))
    bag = tmp_path / 'bag'
    # Only what a user passes by hand: the scenario's shipped configs do the rest.
    metadata = launch_arguments(config, 'lockstep', params_file, bag, True)['record_metadata']
    env = graph_environment(ros_domain)
    argv = SM_LAUNCH + ['bringup_scripts', 'paper.launch.yaml', 'scenario:=regular', f'params_file:={params_file}',
                        f'bag:={bag}', f'record_metadata:={metadata}', '--log-dir', str(tmp_path / 'logs')]
    launch = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:  # ~20 s on an idle machine; sm_launch, like ros2 launch, has no deadline of its own
        stdout, stderr = launch.communicate(timeout=300)
    except subprocess.TimeoutExpired:
        launch.send_signal(signal.SIGINT)  # sm_launch stops its children
        stdout, stderr = launch.communicate(timeout=60)
        logs = {p.name: p.read_text()[-500:] for p in (tmp_path / 'logs').glob('*.log')}
        pytest.fail(f'the launch did not end within 300 s; logs: {logs}')
    proc = subprocess.CompletedProcess(argv, launch.returncode, stdout, stderr)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert 'kinematic_controller exited (on_exit: shutdown)' in proc.stderr
    assert '[kinematic_controller]' in proc.stdout and 'lambda reached' in proc.stdout  # output: screen
    for name in ('sm_record', 'puma_sim', 'sm_speed_supervisor', 'kinematic_controller'):
        assert (tmp_path / 'logs' / f'{name}.log').is_file()
    trace = trace_from_bag(str(bag))
    batch = run_batch(config)
    assert trace.finished and len(trace) == len(batch) > 5000
    for name in FIELDS:
        np.testing.assert_allclose(trace[name], batch[name], rtol=0, atol=1e-9, err_msg=name)


@pytest.mark.graph
def test_supervisor_launch_beside_a_foreign_controller(tmp_path, ros_domain):
    example = load_script(os.path.join(EXAMPLES, 'use_from_python.py'))
    run, summary = example.run, example.summary
    group = ProcessGroup(str(tmp_path / 'group'), graph_environment(ros_domain))
    try:
        launcher = group.start('sm_launch', SM_LAUNCH + [
            'sm_speed_supervisor', 'supervisor.launch.yaml', 'namespace:=/arm',
            f'params_file:={os.path.join(EXAMPLES, "supervisor.yaml")}', 'desired_topic:=qd_desired',
            'saturated_topic:=qd_clipped', 'path_speed_topic:=lambda_rate', '--log-dir', str(tmp_path / 'logs')])
        group.start('planar_arm', [sys.executable, os.path.join(EXAMPLES, 'planar_arm_node.py'), '--json',
                                   '--ros-args', '-r', '__ns:=/arm'])
        group.wait_for('planar_arm', timeout=180.0, watch=['sm_launch'])
        supervisor = children(launcher.pid)
        assert len(supervisor) == 1, 'sm_launch runs the supervisor as its one child'
        launcher.send_signal(signal.SIGINT)    # Ctrl-C
        assert launcher.wait(30.0) == 0, group.log_tail('sm_launch', 40)
        wait_until(lambda: not os.path.exists(f'/proc/{supervisor[0]}'), 10.0, 'the supervisor gone')
    finally:
        group.stop_all()
    line = [ln for ln in group.log_tail('planar_arm', 50).splitlines() if ln.startswith('{')][-1]
    over_ros = json.loads(line)
    # Lock-step with examples/supervisor.yaml's parameters: the same numbers as the loop in one process,
    # which holds only if every path_speed came from the launched supervisor on the remapped topics.
    in_process = summary(run(1.0))
    for key, value in in_process.items():
        np.testing.assert_allclose(over_ros[key], value, rtol=0, atol=1e-12, err_msg=key)
    assert over_ros['final_lambda'] == pytest.approx(1.0, abs=1e-9) and over_ros['mean_lambda_dot'] < 0.8
    assert 'SIGINT received' in group.log_tail('sm_launch', 40)
    assert (tmp_path / 'logs' / 'sm_speed_supervisor.log').is_file()


DYING = """
launch:
- node: {exec: sh, exec_name: sleeper, args: "-c 'echo sleeping; exec sleep 60'", output: screen}
- node: {exec: sh, exec_name: quitter, args: "-c 'echo bye; sleep 1; exit 0'"}
- node: {exec: sh, exec_name: crasher, args: "-c 'echo about to fail; sleep 2; exit 3'"}
"""


def test_a_dying_process_stops_the_launch_with_a_report(tmp_path):
    path = tmp_path / 'dying.launch.yaml'
    path.write_text(DYING)
    proc = subprocess.run(SM_LAUNCH + [str(path), '--log-dir', str(tmp_path / 'logs'), '--sigkill-timeout', '2'],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1, proc.stderr
    assert 'sm_launch: quitter (pid' in proc.stderr and 'exited, exit code 0' in proc.stderr  # exit 0: not a failure
    assert 'crasher (pid' in proc.stderr and 'exit code 3' in proc.stderr and 'about to fail' in proc.stderr
    assert 'now stopped (SIGINT, then SIGKILL after 2 s): sleeper: killed by SIGINT' in proc.stderr
    assert '[sleeper] sleeping' in proc.stdout and 'bye' not in proc.stdout  # output: log stays in the log
    assert (tmp_path / 'logs' / 'quitter.log').read_text() == 'bye\n'


def test_sigterm_stops_every_process(tmp_path):
    path = tmp_path / 'sleepers.launch.yaml'
    path.write_text(DYING.split('- node: {exec: sh, exec_name: quitter')[0])
    proc = subprocess.Popen(SM_LAUNCH + [str(path), '--log-dir', str(tmp_path / 'logs')], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        wait_until(lambda: (tmp_path / 'logs' / 'sleeper.log').is_file()
                   and 'sleeping' in (tmp_path / 'logs' / 'sleeper.log').read_text(), 30.0, 'the sleeper up')
        sleeper = children(proc.pid)
        assert len(sleeper) == 1
        proc.send_signal(signal.SIGTERM)
        _out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert 'SIGTERM received; every process was stopped' in err
    assert not os.path.exists(f'/proc/{sleeper[0]}') or open(f'/proc/{sleeper[0]}/stat').read().split()[2] == 'Z'
