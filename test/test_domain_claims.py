"""The test suite claims ROS domain IDs only for the tests that run (test/conftest.py).

pytest runs in a child process with a lock folder of its own (``SM_DOMAIN_LOCK_DIR``): the allocator
creates one lock file for each ID it claims, so the files left in the folder name every ID the child
claimed, whether it still held it at exit or not.
"""

import os
import subprocess
import sys

from support.paths import ROOT


def run_pytest(lock_dir, *args):
    env = dict(os.environ, SM_DOMAIN_LOCK_DIR=str(lock_dir))
    env.pop('ROS_DOMAIN_ID', None)
    return subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider', *args], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=600)


def claimed(lock_dir):
    return sorted(int(name.split('.')[0]) for name in os.listdir(lock_dir)) if lock_dir.exists() else []


def test_collecting_every_test_claims_no_domain(tmp_path):
    locks = tmp_path / 'locks'
    proc = run_pytest(locks, '--collect-only')
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert 'test_faults.py::test_kill_9_mid_run_the_others_hold_safe' in proc.stdout   # the whole suite was collected
    assert claimed(locks) == []


def test_one_test_claims_one_domain(tmp_path):
    """One test of test_faults.py (ten tests, most on a domain of their own) claims the one it uses."""
    locks = tmp_path / 'locks'
    proc = run_pytest(locks, 'test/test_faults.py::test_bad_parameters_refused_at_start', '-k', 'command_timeout')
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert '1 passed' in proc.stdout, proc.stdout[-3000:]
    assert len(claimed(locks)) == 1, claimed(locks)
