"""The load tier (``make test-load``, not part of ``make test``): lock-step results under starvation.

Regular case 4 and the acceleration-limited case (q̈_max 5 rad/s²) through ``sm_paper --engine graph``,
as a user runs it:

* with every process of the run in a CPU quota of 30 % of one core (a cgroup v1 ``cpu`` group, as root;
  where the machine refuses one, the run is pinned to one core beside two busy processes on it), and
* with each of the three nodes and the recorder stopped (SIGSTOP) for 3 s at a random moment of the
  run, then continued,

three runs each. Every run equals the batch engine to 1e-9 in every array, and its bag holds every
sample of every topic (counted from the MCAP summary with the ``mcap`` library). The random
moments come from ``SM_LOAD_SEED`` (printed; set it to replay a run).
"""

import os
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from bringup_scripts.experiments.bag_analysis import run_config, trace_from_bag
from bringup_scripts.experiments.batch import run_batch
from bringup_scripts.experiments.trace import FIELDS
from sm_launch import domains
from sm_launch.process import child_pids, cmdline

pytestmark = pytest.mark.load

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CASES = {'regular-case4': [], 'regular-case4-qdd5': ['--qddot-max', '5']}
STOPPED = ('puma_sim', 'kinematic_controller', 'sm_speed_supervisor', 'sm_record')
RUNS = 3
STOP_S = 3.0
QUOTA = 0.30
SEED = int(os.environ.get('SM_LOAD_SEED', random.SystemRandom().randrange(10 ** 6)))
print(f'test_load: SM_LOAD_SEED={SEED}', file=sys.stderr)
#: Per-sample topics and how many messages a run of N samples puts on each (the simulator sends sample N too).
SAMPLE_TOPICS = {'/joint_states': 1, '/ee_pose': 1, '/clock': 1, '/joint_speed_desired': 0,
                 '/joint_speed_saturated': 0, '/controller_state': 0, '/path_speed': 0, '/supervisor_state': 0}
MARKER_TOPICS = {'/robot_markers': 1, '/reference_markers': 0}
MARKER_DECIMATION = 20


def descendants(pid):
    """PIDs of every process below ``pid`` (this test's own children only)."""
    out = []
    for child in child_pids(pid):
        out += [child] + descendants(child)
    return out


def find_child(top, name):
    """The descendant of ``top`` whose executable (one of its first three arguments) is ``name``, or None."""
    for pid in descendants(top):
        if any(os.path.basename(a) == name for a in cmdline(pid).split(' ')[:3]):
            return pid
    return None


def sm_paper(out_dir, case_args, domain_id, preexec=None, cpus=None):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    argv = [os.path.join(ROOT, 'tools', 'run'), 'sm_paper', '--engine', 'graph', '--scenario', 'regular', '--case', '4',
            '--no-plots', '--out', str(out_dir), *case_args]
    if cpus is not None:
        argv = ['taskset', '-c', cpus] + argv
    log = open(str(out_dir) + '.log', 'w')
    return subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=env, preexec_fn=preexec), log


def finish(proc, log, out_dir):
    code = proc.wait()
    log.close()
    with open(str(out_dir) + '.log', encoding='utf-8', errors='replace') as f:
        text = f.read()
    assert code == 0, f'sm_paper exited {code}:\n{text[-3000:]}'
    bags = os.path.join(str(out_dir), 'bags')
    (name,) = os.listdir(bags)
    return os.path.join(bags, name)


def mcap_counts(bag_dir):
    """{topic: messages} from the MCAP summary (the mcap library, not our reader)."""
    from mcap.reader import make_reader
    counts = {}
    for name in os.listdir(bag_dir):
        if name.endswith('.mcap'):
            with open(os.path.join(bag_dir, name), 'rb') as f:
                summary = make_reader(f).get_summary()
            for channel_id, n in summary.statistics.channel_message_counts.items():
                topic = summary.channels[channel_id].topic
                counts[topic] = counts.get(topic, 0) + n
    return counts


def check_run(bag_dir, what):
    config = run_config(bag_dir)
    batch = run_batch(config)
    n = len(batch)
    counts = mcap_counts(bag_dir)
    expected = {t: n + extra for t, extra in SAMPLE_TOPICS.items()}
    expected.update({t: -(-(n + extra) // MARKER_DECIMATION) for t, extra in MARKER_TOPICS.items()})
    assert {t: counts.get(t) for t in expected} == expected, f'{what}: the bag misses messages'
    trace = trace_from_bag(bag_dir)
    assert len(trace) == n > 5000, what
    for name in FIELDS:
        np.testing.assert_allclose(trace[name], batch[name], rtol=0, atol=1e-9, err_msg=f'{what}: {name}')


class CpuQuota:
    """A cgroup v1 ``cpu`` group of this test's own; ``join()`` (in a child before exec) puts the child in it."""

    ROOT = '/sys/fs/cgroup/cpu'

    def __init__(self, share):
        self.path = os.path.join(self.ROOT, f'sm_load_{os.getpid()}')
        os.mkdir(self.path)
        period = 100_000
        with open(os.path.join(self.path, 'cpu.cfs_period_us'), 'w') as f:
            f.write(str(period))
        with open(os.path.join(self.path, 'cpu.cfs_quota_us'), 'w') as f:
            f.write(str(int(share * period)))

    def join(self):
        with open(os.path.join(self.path, 'cgroup.procs'), 'w') as f:
            f.write(str(os.getpid()))

    def remove(self):
        for _ in range(50):  # the run's last processes may still be leaving
            try:
                os.rmdir(self.path)
                return
            except OSError:
                time.sleep(0.1)


def cpu_quota_or_none():
    try:
        return CpuQuota(QUOTA), ''
    except OSError as exc:
        return None, f'no cgroup v1 cpu group ({exc}): pinned to one core beside two busy processes instead'


@pytest.mark.parametrize('case', list(CASES))
def test_lockstep_equals_batch_in_a_cpu_quota(tmp_path, case):
    domain_id = domains.claim()
    quota, fallback = cpu_quota_or_none()
    busy = []
    try:
        if fallback:
            print(fallback, file=sys.stderr)
            busy = [subprocess.Popen(['taskset', '-c', '0', sys.executable, '-c', 'while True: pass'])
                    for _ in range(2)]
        for run in range(RUNS):
            out = tmp_path / f'run{run}'
            proc, log = sm_paper(out, CASES[case], domain_id, preexec=quota.join if quota else None,
                                 cpus='0' if fallback else None)
            check_run(finish(proc, log, out), f'{case}, run {run} in a CPU quota')
    finally:
        for p in busy:
            p.kill()
            p.wait()
        if quota is not None:
            quota.remove()
        domains.release(domain_id)


@pytest.mark.parametrize('case', list(CASES))
@pytest.mark.parametrize('target', STOPPED)
def test_lockstep_equals_batch_with_a_process_stopped_for_3_s(tmp_path, case, target):
    rng = random.Random(f'{SEED}-{case}-{target}')
    domain_id = domains.claim()
    try:
        # The run's length on this machine bounds the random moments (it shapes when the stop comes, no result).
        started = time.monotonic()
        proc, log = sm_paper(tmp_path / 'unstopped', CASES[case], domain_id)
        check_run(finish(proc, log, tmp_path / 'unstopped'), f'{case}, unstopped')
        length = time.monotonic() - started
        for run in range(RUNS):
            out = tmp_path / f'run{run}'
            proc, log = sm_paper(out, CASES[case], domain_id)
            delay = rng.uniform(0.1, 0.6) * length
            deadline = time.monotonic() + delay
            pid = None
            while proc.poll() is None and (pid is None or time.monotonic() < deadline):
                time.sleep(0.02)
                pid = find_child(proc.pid, target)  # looked up afresh: a short-lived process may match early
            assert pid is not None and proc.poll() is None, f'{target} was not seen running ({case}, run {run})'
            os.kill(pid, signal.SIGSTOP)
            try:
                time.sleep(STOP_S)
            finally:
                os.kill(pid, signal.SIGCONT)
            print(f'{case} run {run}: {target} stopped {STOP_S} s at {delay:.2f} s', file=sys.stderr)
            check_run(finish(proc, log, out), f'{case}, run {run}, {target} stopped at {delay:.2f} s')
    finally:
        domains.release(domain_id)
