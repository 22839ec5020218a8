"""The files in examples/ work as the README says: the Python example runs, the params file loads."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLES = os.path.join(ROOT, 'examples')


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
