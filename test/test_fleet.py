"""A fleet: three paper graphs at once in /robot_1 ... /robot_3 on one ROS domain (fleet.launch.yaml).

Each robot runs its own case (regular case 4, singular case 4, regular case 4 with another a_f), its
own clock (``<robot>/clock``) and bag, on a stretch of the path. In lock-step each robot's bag equals
its batch run to 1e-9: nothing of one robot reaches another. Also when robot_2's controller is
stopped (SIGSTOP) for 3 s once its bag holds sample 300: the stopped robot holds, the others go on,
and every number is still the batch engine's.
"""

import dataclasses
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from bringup_scripts.experiments.batch import run_batch
from bringup_scripts.experiments.fleet import run_fleet
from bringup_scripts.experiments.scenarios import paper_case
from bringup_scripts.experiments.trace import FIELDS
from sm_bag import BagProgress

pytestmark = pytest.mark.graph   # whole paper graphs, three at once
CONFIGS = (dataclasses.replace(paper_case('regular', 4), lambda_end=1.5),
           dataclasses.replace(paper_case('singular', 4), lambda_end=2.0),
           dataclasses.replace(paper_case('regular', 4), lambda_end=1.5, a_f=10.0))
#: robot_2 is stopped once its bag holds this controller sample.
STALL_SAMPLE = 300
STALL_S = 3.0


def test_fleet_launch_gives_each_robot_its_namespace_clock_and_bag(tmp_path):
    from sm_launch import yaml_launch
    from bringup_scripts.experiments.fleet import fleet_launch_file
    procs = yaml_launch.load(fleet_launch_file()).evaluate(
        {'robots': '2', 'bag': str(tmp_path / 'bags'), 'robot_2_scenario': 'singular'}, params_dir=str(tmp_path))
    assert [p.name for p in procs] == [f'robot_{i}.{node}' for i in (1, 2) for node in (
        'sm_record', 'puma_sim', 'sm_speed_supervisor', 'kinematic_controller')]
    assert not any(p.shutdown_on_exit for p in procs)  # the first controller to finish must not end the others
    for p in procs:
        robot, node = p.name.split('.')
        assert f'__ns:=/{robot}' in p.argv
        assert ('/clock:=clock' in p.argv) == (node in ('sm_record', 'puma_sim')), p.argv
        if node == 'sm_record':
            assert p.argv[p.argv.index('--output') + 1] == str(tmp_path / 'bags' / robot)
        if node == 'puma_sim':
            scenario = 'singular' if robot == 'robot_2' else 'regular'
            assert any(a.endswith(f'puma_sim/config/{scenario}.yaml') for a in p.argv), p.argv
    assert len(yaml_launch.load(fleet_launch_file()).evaluate({'robots': '1'}, params_dir=str(tmp_path))) == 4


def assert_each_equals_its_batch_run(results):
    assert sorted(results) == ['robot_1', 'robot_2', 'robot_3']
    for name, (robot, trace) in results.items():
        batch = run_batch(robot.config)
        assert trace.finished and len(trace) == len(batch) > 900, name
        assert trace.incomplete['count'] == 0, (name, trace.incomplete)
        for field in FIELDS:
            np.testing.assert_allclose(trace[field], batch[field], rtol=0, atol=1e-9, err_msg=f'{name} {field}')


@pytest.mark.slow
def test_three_robots_at_once_each_equal_to_its_batch_run(tmp_path, ros_domain):
    results = run_fleet(CONFIGS, str(tmp_path), domain_id=ros_domain)
    assert_each_equals_its_batch_run(results)
    # Each robot's bag holds its own clock and topics only (and the shared /diagnostics).
    from sm_bag import bag_topics
    for name in results:
        topics = bag_topics(str(tmp_path / 'bags' / name))
        assert f'/{name}/clock' in topics and '/clock' not in topics
        assert all(t.startswith(f'/{name}/') or t == '/diagnostics' for t in topics), (name, sorted(topics))


class StallRobot2:
    """SIGSTOP robot_2's controller once its bag holds sample STALL_SAMPLE; SIGCONT STALL_S later."""

    def __init__(self, bag_dir, sample_time):
        self.progress = BagProgress(bag_dir, '/robot_2/controller_state')
        self.stall_ns = int(round(STALL_SAMPLE * sample_time * 1e9))
        self.stopped_at = self.continued = None
        self.next_poll = 0.0

    def __call__(self, group):
        proc = group.procs['robot_2.kinematic_controller']
        now = time.monotonic()
        if self.stopped_at is None and now >= self.next_poll:
            self.next_poll = now + 0.1
            latest = self.progress.poll()
            if latest is not None and latest >= self.stall_ns and proc.poll() is None:
                os.kill(proc.pid, signal.SIGSTOP)
                self.stopped_at = now
        elif self.stopped_at is not None and self.continued is None and now - self.stopped_at >= STALL_S:
            os.kill(proc.pid, signal.SIGCONT)
            self.continued = now


@pytest.mark.slow
def test_a_robot_stalled_for_3_s_changes_no_number(tmp_path, ros_domain):
    stall = StallRobot2(str(tmp_path / 'bags' / 'robot_2'), CONFIGS[1].sample_time)
    results = run_fleet(CONFIGS, str(tmp_path), domain_id=ros_domain, while_running=stall)
    assert stall.stopped_at is not None and stall.continued is not None
    assert_each_equals_its_batch_run(results)


def test_sm_fleet_help_and_bad_input(tmp_path):
    command = [sys.executable, '-m', 'bringup_scripts.experiments.fleet']
    proc = subprocess.run(command + ['--help'], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and '--robots' in proc.stdout and '--scenario' in proc.stdout
    (tmp_path / 'old').mkdir()
    (tmp_path / 'old' / 'results.json').write_text('{}')
    for argv, message in ((['--robots', '4'], '--robots must be 1 to 3'),
                          (['--robots', '2', '--scenario', 'regular'], '--scenario given 1 times for 2 robots'),
                          (['--stall-timeout', 'nan'], '--stall-timeout must be'),
                          (['--out', str(tmp_path / 'old')], 'holds the results of an earlier run'),
                          (['--scenario', 'moon'], "invalid choice: 'moon'")):
        proc = subprocess.run(command + argv, capture_output=True, text=True, timeout=60)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and message in lines[-1] and 'error: ' in lines[-1], (argv, proc.stderr)
        assert not [line for line in lines if 'error' in line and line is not lines[-1]], proc.stderr
